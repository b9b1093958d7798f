<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="BouncingBall"
  guid="@GUID@"
  description="A ball bouncing on the ground: state events (bounces), a time event (release), Integer and Boolean ports; Model Exchange only"
  generationTool="hfcosim.fmubuild"
  variableNamingConvention="structured"
  numberOfEventIndicators="1">
  <ModelExchange
    modelIdentifier="BouncingBall"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Phase">
      <Enumeration>
        <Item name="held" value="1" description="before release_time or while held"/>
        <Item name="falling" value="2"/>
        <Item name="rising" value="3"/>
        <Item name="resting" value="4" description="on the ground for good"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="life cycle: instantiation, initialization, reset, termination"/>
    <Category name="logStatusError" description="errors: invalid calls, value references and parameters (always reported)"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="g" valueReference="0" causality="parameter" variability="fixed"
      description="gravity">
      <Real unit="m/s2" min="0" start="9.81"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="e" valueReference="1" causality="parameter" variability="fixed"
      description="coefficient of restitution">
      <Real min="0" max="1" start="0.7"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="h0" valueReference="2" causality="parameter" variability="fixed"
      description="initial height">
      <Real unit="m" min="0" start="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="release_time" valueReference="3" causality="parameter" variability="fixed"
      description="the ball is held still until this time (a time event)">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="integrator_step" valueReference="4" causality="parameter" variability="fixed"
      description="unused (Model Exchange only); kept for the framework">
      <Real unit="s" min="0" start="0.001"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="held" valueReference="5" causality="input" variability="discrete"
      description="the ball is held still while true">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="max_bounces" valueReference="6" causality="input" variability="discrete"
      description="the ball rests on the ground after this many bounces">
      <Integer min="0" start="1000000"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="h" valueReference="7" causality="output" variability="continuous" initial="calculated"
      description="height above the ground">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="v" valueReference="8" causality="output" variability="continuous" initial="calculated"
      description="vertical velocity, up">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="bounces" valueReference="9" causality="output" variability="discrete" initial="calculated"
      description="number of bounces so far">
      <Integer/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="resting" valueReference="10" causality="output" variability="discrete" initial="calculated"
      description="true once the ball lies on the ground">
      <Boolean/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="phase" valueReference="11" causality="output" variability="discrete" initial="calculated"
      description="what the ball is doing">
      <Enumeration declaredType="Phase"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="der(h)" valueReference="12" causality="local" variability="continuous" initial="calculated"
      description="derivative of h">
      <Real unit="m/s" derivative="8"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="der(v)" valueReference="13" causality="local" variability="continuous" initial="calculated"
      description="derivative of v">
      <Real unit="m/s2" derivative="9"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies="6 9"/>
    </Outputs>
    <Derivatives>
      <Unknown index="13" dependencies="6 9"/>
      <Unknown index="14" dependencies="6"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="8" dependencies="3"/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies="4 6"/>
      <Unknown index="13" dependencies="4 6"/>
      <Unknown index="14" dependencies="1 4 6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
