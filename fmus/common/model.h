/*
 * model.h - interface between the shared FMI 2.0 framework (fmi2.c) and one model.
 *
 * Every model folder provides config.h and model.c; fmi2.c implements the whole
 * FMI 2.0 API (Model Exchange and Co-Simulation) on top of the functions declared
 * at the end of this file. See docs/fmus.md.
 *
 * config.h must define:
 *   MODEL_IDENTIFIER     the model identifier as a string literal ("TwoLinkArm")
 *   NX                   number of continuous states, a preprocessor integer (may be 0)
 *   ValueReference       enum of all value references, in this order: parameters,
 *                        inputs, calculated variables (outputs and locals), ending
 *                        with NUMBER_OF_VARIABLES
 *   VR_FIRST_INPUT       first input value reference (= number of parameters)
 *   VR_FIRST_CALCULATED  first calculated value reference (outputs, locals)
 *   ModelData            struct of all parameters, inputs and calculated variables;
 *                        when NX > 0 it has a member `double integrator_step` (s),
 *                        the largest RK4 step used by fmi2DoStep.
 *
 * config.h may define (all optional):
 *   NZ                   number of event indicators (default 0); then the model implements
 *                        getEventIndicators
 *   HAS_EVENTS           the model implements eventUpdate (fmi2NewDiscreteStates: state and
 *                        time events of Model Exchange); such a model offers only Model
 *                        Exchange, whose master handles the events
 *   HAS_INTEGER          the model has Integer variables: getInteger and setInteger
 *   HAS_BOOLEAN          the model has Boolean variables: getBoolean and setBoolean
 */
#ifndef MODEL_H
#define MODEL_H

#include "fmi2Functions.h"
#include "config.h"

#ifdef __GNUC__
#define MODEL_PRINTF_FORMAT(f, a) __attribute__((format(printf, f, a)))
#else
#define MODEL_PRINTF_FORMAT(f, a)
#endif

/* States of the FMI 2.0 state machine, as bits so that a set of them is a mask. */
typedef enum {
    modelInstantiated       = 1 << 0,
    modelInitializationMode = 1 << 1,
    modelEventMode          = 1 << 2,  /* Model Exchange */
    modelContinuousTimeMode = 1 << 3,  /* Model Exchange */
    modelStepComplete       = 1 << 4,  /* Co-Simulation */
    modelTerminated         = 1 << 5
} ModelState;

/* Storage for the continuous states; at least one element so that NX = 0 compiles. */
#define NX_STORAGE (NX > 0 ? NX : 1)

/* One FMU instance: everything is per instance, allocated in fmi2Instantiate. */
typedef struct {
    fmi2Real time;                      /* independent variable, s */
    char *instanceName;
    fmi2Type type;                      /* fmi2ModelExchange or fmi2CoSimulation */
    fmi2CallbackLogger logger;          /* may be NULL */
    fmi2ComponentEnvironment environment;
    fmi2Boolean logEvents;              /* debug category "logEvents" enabled */
    ModelState state;
    fmi2Real x[NX_STORAGE];             /* continuous states, order of ModelStructure/Derivatives */
    ModelData modelData;
} ModelInstance;

/* Member v of the model data of the instance `comp` in scope. */
#define M(v) (comp->modelData.v)

/* Report an error through the logger (category "logStatusError"); always reported. */
void logError(const ModelInstance *comp, const char *format, ...) MODEL_PRINTF_FORMAT(2, 3);

/* ---- implemented by each model in model.c ---- */

/* Set all parameters and inputs to the start values of modelDescription.xml. */
void setStartValues(ModelInstance *comp);

/*
 * Compute the calculated variables (outputs, locals) from the parameters, inputs
 * and comp->x. In Initialization Mode it first checks the parameters (logError and
 * fmi2Error if invalid) and sets comp->x to the initial states.
 */
fmi2Status calculateValues(ModelInstance *comp);

#if NX > 0
/* State derivatives dx = f(x, inputs, parameters); x and dx have NX elements. */
void getDerivatives(const ModelInstance *comp, const fmi2Real x[], fmi2Real dx[]);
#endif

/* Value of the variable vr (valid, < NUMBER_OF_VARIABLES) after calculateValues. */
fmi2Status getReal(const ModelInstance *comp, ValueReference vr, fmi2Real *value);

/* Set the parameter or input vr (< VR_FIRST_CALCULATED); the framework checked when. */
fmi2Status setReal(ModelInstance *comp, ValueReference vr, fmi2Real value);

#ifndef NZ
#define NZ 0
#endif

#if NZ > 0
/* Event indicators z (NZ elements) from the current states, inputs and parameters. */
void getEventIndicators(const ModelInstance *comp, fmi2Real z[]);
#endif

#ifdef HAS_EVENTS
/* In Event Mode: update the discrete states, fill eventInfo (the framework has set every field
 * to false and nextEventTime to 0). */
fmi2Status eventUpdate(ModelInstance *comp, fmi2EventInfo *eventInfo);
#endif

#ifdef HAS_INTEGER
fmi2Status getInteger(const ModelInstance *comp, ValueReference vr, fmi2Integer *value);
fmi2Status setInteger(ModelInstance *comp, ValueReference vr, fmi2Integer value);
#endif

#ifdef HAS_BOOLEAN
fmi2Status getBoolean(const ModelInstance *comp, ValueReference vr, fmi2Boolean *value);
fmi2Status setBoolean(ModelInstance *comp, ValueReference vr, fmi2Boolean value);
#endif

#endif /* MODEL_H */
