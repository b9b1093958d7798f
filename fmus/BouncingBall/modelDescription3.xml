<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BouncingBall" instantiationToken="@GUID@" description="FMI 3.0 build: a ball bouncing on the ground: state events (bounces), a time event (release), Integer and Boolean ports; Model Exchange only" generationTool="hfcosim.fmubuild" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="BouncingBall" needsCompletedIntegratorStep="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" canSerializeFMUState="false" />
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1" />
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1" />
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2" />
    </Unit>
    <Unit name="s">
      <BaseUnit s="1" />
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Phase">
      <Item name="held" value="1" description="before release_time or while held" />
      <Item name="falling" value="2" />
      <Item name="rising" value="3" />
      <Item name="resting" value="4" description="on the ground for good" />
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="life cycle: instantiation, initialization, reset, termination" />
    <Category name="logStatusError" description="errors: invalid calls, value references and parameters (always reported)" />
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01" />
  <ModelVariables>
    <Float64 name="time" valueReference="14" causality="independent" variability="continuous" description="simulation time" />
    <Float64 name="g" valueReference="0" causality="parameter" variability="fixed" description="gravity" unit="m/s2" min="0" start="9.81" />
    <Float64 name="e" valueReference="1" causality="parameter" variability="fixed" description="coefficient of restitution" min="0" max="1" start="0.7" />
    <Float64 name="h0" valueReference="2" causality="parameter" variability="fixed" description="initial height" unit="m" min="0" start="1" />
    <Float64 name="release_time" valueReference="3" causality="parameter" variability="fixed" description="the ball is held still until this time (a time event)" unit="s" start="0" />
    <Float64 name="integrator_step" valueReference="4" causality="parameter" variability="fixed" description="unused (Model Exchange only); kept for the framework" unit="s" min="0" start="0.001" />
    <Boolean name="held" valueReference="5" causality="input" variability="discrete" description="the ball is held still while true" start="false" />
    <Int32 name="max_bounces" valueReference="6" causality="input" variability="discrete" description="the ball rests on the ground after this many bounces" min="0" start="1000000" />
    <Float64 name="h" valueReference="7" causality="output" variability="continuous" initial="calculated" description="height above the ground" unit="m" />
    <Float64 name="v" valueReference="8" causality="output" variability="continuous" initial="calculated" description="vertical velocity, up" unit="m/s" />
    <Int32 name="bounces" valueReference="9" causality="output" variability="discrete" initial="calculated" description="number of bounces so far" />
    <Boolean name="resting" valueReference="10" causality="output" variability="discrete" initial="calculated" description="true once the ball lies on the ground" />
    <Enumeration name="phase" valueReference="11" causality="output" variability="discrete" initial="calculated" description="what the ball is doing" declaredType="Phase" />
    <Float64 name="der(h)" valueReference="12" causality="local" variability="continuous" initial="calculated" description="derivative of h" unit="m/s" derivative="7" />
    <Float64 name="der(v)" valueReference="13" causality="local" variability="continuous" initial="calculated" description="derivative of v" unit="m/s2" derivative="8" />
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="7" dependencies="" />
    <Output valueReference="8" dependencies="" />
    <Output valueReference="9" dependencies="" />
    <Output valueReference="10" dependencies="" />
    <Output valueReference="11" dependencies="5 8" />
    <ContinuousStateDerivative valueReference="12" dependencies="5 8" />
    <ContinuousStateDerivative valueReference="13" dependencies="5" />
    <InitialUnknown valueReference="7" dependencies="2" />
    <InitialUnknown valueReference="8" dependencies="" />
    <InitialUnknown valueReference="9" dependencies="" />
    <InitialUnknown valueReference="10" dependencies="" />
    <InitialUnknown valueReference="11" dependencies="3 5" />
    <InitialUnknown valueReference="12" dependencies="3 5" />
    <InitialUnknown valueReference="13" dependencies="0 3 5" />
    <EventIndicator valueReference="7" />
  </ModelStructure>
</fmiModelDescription>
