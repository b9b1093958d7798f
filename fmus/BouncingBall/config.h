/* config.h - BouncingBall: value references and model data (see README.md). */
#ifndef CONFIG_H
#define CONFIG_H

#define MODEL_IDENTIFIER "BouncingBall"

#define NX 2          /* height h, velocity v */
#define NZ 1          /* event indicator: the height while falling */
#define HAS_EVENTS    /* bounces (state events) and the release (a time event) */
#define HAS_INTEGER   /* max_bounces, bounces, phase (an Enumeration: accessed as Integer) */
#define HAS_BOOLEAN   /* held, resting */

/* Items of the enumeration Phase (TypeDefinitions of modelDescription.xml). */
typedef enum { phaseHeld = 1, phaseFalling = 2, phaseRising = 3, phaseResting = 4 } Phase;

/* Value references, equal to those in modelDescription.xml. */
typedef enum {
    /* parameters */
    vr_g, vr_e, vr_h0, vr_release_time, vr_integrator_step,
    /* inputs */
    vr_held, vr_max_bounces,
    /* calculated: outputs, then the derivatives */
    vr_h, vr_v, vr_bounces, vr_resting, vr_phase, vr_der_h, vr_der_v,
    NUMBER_OF_VARIABLES
} ValueReference;

#define VR_FIRST_INPUT vr_held
#define VR_FIRST_CALCULATED vr_h

typedef struct {
    double g;               /* gravity, m/s2 */
    double e;               /* coefficient of restitution, 0..1 */
    double h0;              /* initial height, m */
    double release_time;    /* the ball is held still until this time, s */
    double integrator_step; /* unused by Model Exchange; kept for the framework's check, s */
    int held;               /* input: the ball is held still while true */
    int max_bounces;        /* input: the ball rests on the ground after this many bounces */
    int bounces;            /* number of bounces so far */
    int resting;            /* true once the ball lies on the ground */
    int released;           /* discrete state: release_time has passed */
} ModelData;

#endif /* CONFIG_H */
