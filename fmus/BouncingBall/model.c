/* model.c - BouncingBall: a ball falling under gravity and bouncing on the ground h = 0. */
#include "model.h"

#define V_MIN 1e-6  /* a bounce slower than this (m/s) leaves the ball resting */

void setStartValues(ModelInstance *comp)
{
    M(g) = 9.81;
    M(e) = 0.7;
    M(h0) = 1.0;
    M(release_time) = 0.0;
    M(integrator_step) = 1e-3;
    M(held) = 0;
    M(max_bounces) = 1000000;
    M(bounces) = 0;
    M(resting) = 0;
    M(released) = 0;
}

fmi2Status calculateValues(ModelInstance *comp)
{
    if (comp->state == modelInitializationMode) {
        if (!(M(g) > 0.0 && M(e) >= 0.0 && M(e) <= 1.0 && M(h0) >= 0.0)) {
            logError(comp, "need g > 0 m/s2, 0 <= e <= 1 and h0 >= 0 m, got g = %g, e = %g, h0 = %g",
                     M(g), M(e), M(h0));
            return fmi2Error;
        }
        comp->x[0] = M(h0);
        comp->x[1] = 0.0;
        M(bounces) = 0;
        M(resting) = 0;
        M(released) = comp->time >= M(release_time);
    }
    return fmi2OK;
}

static int moving(const ModelInstance *comp)
{
    return M(released) && !M(held) && !M(resting);
}

void getDerivatives(const ModelInstance *comp, const fmi2Real x[], fmi2Real dx[])
{
    dx[0] = moving(comp) ? x[1] : 0.0;
    dx[1] = moving(comp) ? -M(g) : 0.0;
}

void getEventIndicators(const ModelInstance *comp, fmi2Real z[])
{
    /* the height while the ball moves; constant while it rests */
    z[0] = M(resting) ? 1.0 : comp->x[0];
}

fmi2Status eventUpdate(ModelInstance *comp, fmi2EventInfo *eventInfo)
{
    if (!M(released) && comp->time >= M(release_time) - 1e-12) {
        M(released) = 1;
    }
    if (!M(resting) && comp->x[0] <= 0.0 && comp->x[1] < 0.0) {
        M(bounces) += 1;
        comp->x[0] = 0.0;
        comp->x[1] = -M(e) * comp->x[1];
        if (M(bounces) >= M(max_bounces) || comp->x[1] < V_MIN) {
            M(resting) = 1;
            comp->x[1] = 0.0;
        }
        eventInfo->valuesOfContinuousStatesChanged = fmi2True;
    }
    if (!M(released)) {
        eventInfo->nextEventTimeDefined = fmi2True;
        eventInfo->nextEventTime = M(release_time);
    }
    return fmi2OK;
}

fmi2Status getReal(const ModelInstance *comp, ValueReference vr, fmi2Real *value)
{
    fmi2Real dx[NX];

    switch (vr) {
    case vr_g:               *value = M(g); break;
    case vr_e:               *value = M(e); break;
    case vr_h0:              *value = M(h0); break;
    case vr_release_time:    *value = M(release_time); break;
    case vr_integrator_step: *value = M(integrator_step); break;
    case vr_h:               *value = comp->x[0]; break;
    case vr_v:               *value = comp->x[1]; break;
    case vr_der_h:
    case vr_der_v:
        getDerivatives(comp, comp->x, dx);
        *value = dx[vr == vr_der_h ? 0 : 1];
        break;
    default:
        logError(comp, "getReal: value reference %u is not a Real variable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status setReal(ModelInstance *comp, ValueReference vr, fmi2Real value)
{
    switch (vr) {
    case vr_g:               M(g) = value; break;
    case vr_e:               M(e) = value; break;
    case vr_h0:              M(h0) = value; break;
    case vr_release_time:    M(release_time) = value; break;
    case vr_integrator_step: M(integrator_step) = value; break;
    default:
        logError(comp, "setReal: value reference %u is not a settable Real variable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

static Phase phase(const ModelInstance *comp)
{
    if (M(resting)) {
        return phaseResting;
    }
    if (!moving(comp)) {
        return phaseHeld;
    }
    return comp->x[1] > 0.0 ? phaseRising : phaseFalling;
}

fmi2Status getInteger(const ModelInstance *comp, ValueReference vr, fmi2Integer *value)
{
    switch (vr) {
    case vr_max_bounces: *value = M(max_bounces); break;
    case vr_bounces:     *value = M(bounces); break;
    case vr_phase:       *value = (fmi2Integer)phase(comp); break;
    default:
        logError(comp, "getInteger: value reference %u is not an Integer variable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status setInteger(ModelInstance *comp, ValueReference vr, fmi2Integer value)
{
    if (vr != vr_max_bounces) {
        logError(comp, "setInteger: value reference %u is not a settable Integer variable", (unsigned)vr);
        return fmi2Error;
    }
    if (value < 0) {
        logError(comp, "max_bounces must be >= 0, got %d", (int)value);
        return fmi2Error;
    }
    M(max_bounces) = value;
    return fmi2OK;
}

fmi2Status getBoolean(const ModelInstance *comp, ValueReference vr, fmi2Boolean *value)
{
    switch (vr) {
    case vr_held:    *value = M(held) ? fmi2True : fmi2False; break;
    case vr_resting: *value = M(resting) ? fmi2True : fmi2False; break;
    default:
        logError(comp, "getBoolean: value reference %u is not a Boolean variable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status setBoolean(ModelInstance *comp, ValueReference vr, fmi2Boolean value)
{
    if (vr != vr_held) {
        logError(comp, "setBoolean: value reference %u is not a settable Boolean variable", (unsigned)vr);
        return fmi2Error;
    }
    M(held) = value != fmi2False;
    return fmi2OK;
}
