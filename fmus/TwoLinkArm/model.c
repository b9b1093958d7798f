/* model.c - TwoLinkArm: planar 2-link arm driven by joint torques and an end-effector force. */
#include "model.h"
#include "twolink_model.h"

void setStartValues(ModelInstance *comp)
{
    twolinkSetStartValues(comp);
    M(tau1) = 0.0;
    M(tau2) = 0.0;
}

fmi2Status calculateValues(ModelInstance *comp)
{
    if (comp->state == modelInitializationMode) {
        if (twolinkCheckParameters(comp) != fmi2OK) {
            return fmi2Error;
        }
        twolinkInitializeStates(comp);
    }
    twolinkCalculateOutputs(comp);
    getDerivatives(comp, comp->x, M(derivatives));
    return fmi2OK;
}

void getDerivatives(const ModelInstance *comp, const fmi2Real x[], fmi2Real dx[])
{
    const double tau[2] = {M(tau1), M(tau2)}, f[2] = {M(fx), M(fy)};

    dx[state_q1] = x[state_qd1];
    dx[state_q2] = x[state_qd2];
    twolink_forward_dynamics(&M(arm), &x[state_q1], &x[state_qd1], tau, f, &dx[state_qd1]);
}

fmi2Status getReal(const ModelInstance *comp, ValueReference vr, fmi2Real *value)
{
    if (twolinkGetReal(comp, vr, value)) {
        return fmi2OK;
    }
    switch (vr) {
    case vr_tau1:            *value = M(tau1); break;
    case vr_tau2:            *value = M(tau2); break;
    case vr_der_q1:          *value = M(derivatives[state_q1]); break;
    case vr_der_q2:          *value = M(derivatives[state_q2]); break;
    case vr_der_qd1:         *value = M(derivatives[state_qd1]); break;
    case vr_der_qd2:         *value = M(derivatives[state_qd2]); break;
    default:
        logError(comp, "getReal: unhandled value reference %u", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status setReal(ModelInstance *comp, ValueReference vr, fmi2Real value)
{
    if (twolinkSetReal(comp, vr, value)) {
        return fmi2OK;
    }
    switch (vr) {
    case vr_tau1:            M(tau1) = value; break;
    case vr_tau2:            M(tau2) = value; break;
    default:
        logError(comp, "setReal: value reference %u is not settable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}
