/*
 * twolink_model.h - the model.c part that every arm FMU shares (TwoLinkArm, CableArm):
 * the arm's start values and parameter checks, its initial states, its end-effector
 * outputs, and getReal/setReal of the variables every arm model has.
 *
 * Included by an arm model's model.c after model.h. The model's config.h provides:
 *   - value references vr_m1, vr_m2, vr_L1, vr_L2, vr_lc1, vr_lc2, vr_I1, vr_I2,
 *     vr_gravity, vr_damping, vr_integrator_step, vr_q1_0, vr_q2_0, vr_qd1_0, vr_qd2_0,
 *     vr_fx, vr_fy, vr_q1, vr_q2, vr_qd1, vr_qd2, vr_x, vr_y, vr_xd, vr_yd,
 *     vr_kinetic_energy (their numbers are the model's own);
 *   - states state_q1, state_q2, state_qd1, state_qd2;
 *   - ModelData members arm (TwoLinkParameters), integrator_step, q1_0, q2_0, qd1_0,
 *     qd2_0, fx, fy, x, y, xd, yd, kinetic_energy.
 * The model's own variables (joint torques or cables, its derivatives) stay in its
 * model.c, which calls these helpers first.
 */
#ifndef TWOLINK_MODEL_H
#define TWOLINK_MODEL_H

#include "model.h"

/* Start values of the shared parameters and of the end-effector force. */
static inline void twolinkSetStartValues(ModelInstance *comp)
{
    M(arm.m1) = 1.0;
    M(arm.m2) = 1.0;
    M(arm.L1) = 1.0;
    M(arm.L2) = 1.0;
    M(arm.lc1) = 0.5;
    M(arm.lc2) = 0.5;
    M(arm.I1) = 1.0 / 12.0;
    M(arm.I2) = 1.0 / 12.0;
    M(arm.gravity) = 0.0;
    M(arm.damping) = 0.0;
    M(integrator_step) = 1e-4;
    M(q1_0) = 0.0;
    M(q2_0) = 0.0;
    M(qd1_0) = 0.0;
    M(qd2_0) = 0.0;
    M(fx) = 0.0;
    M(fy) = 0.0;
}

/* Arm parameters for which M(q) is positive definite for every q: det M >= (m1 lc1^2 + I1) M22. */
static inline fmi2Status twolinkCheckParameters(const ModelInstance *comp)
{
    const TwoLinkParameters *p = &M(arm);

    if (!(p->m1 > 0.0 && p->m2 > 0.0 && p->L1 > 0.0 && p->L2 > 0.0)) {
        logError(comp, "m1, m2 (kg), L1, L2 (m) must be > 0, got %g, %g, %g, %g", p->m1, p->m2,
                 p->L1, p->L2);
        return fmi2Error;
    }
    if (!(p->I1 >= 0.0 && p->I2 >= 0.0 && p->damping >= 0.0)) {
        logError(comp, "I1, I2 (kg m^2) and damping (N m s/rad) must be >= 0, got %g, %g, %g",
                 p->I1, p->I2, p->damping);
        return fmi2Error;
    }
    if (!(p->m1 * p->lc1 * p->lc1 + p->I1 > 0.0 && p->m2 * p->lc2 * p->lc2 + p->I2 > 0.0)) {
        logError(comp, "each link needs inertia about its joint: m1 lc1^2 + I1 and "
                 "m2 lc2^2 + I2 must be > 0");
        return fmi2Error;
    }
    return fmi2OK;
}

/* The joint states from their initial-value parameters (Initialization Mode). */
static inline void twolinkInitializeStates(ModelInstance *comp)
{
    comp->x[state_q1] = M(q1_0);
    comp->x[state_q2] = M(q2_0);
    comp->x[state_qd1] = M(qd1_0);
    comp->x[state_qd2] = M(qd2_0);
}

/* End-effector position and velocity (world frame) and the kinetic energy at comp->x. */
static inline void twolinkCalculateOutputs(ModelInstance *comp)
{
    double position[2], J[2][2];
    const double *q = &comp->x[state_q1], *qd = &comp->x[state_qd1];

    twolink_forward_kinematics(&M(arm), q, position);
    M(x) = position[0];
    M(y) = position[1];
    twolink_jacobian(&M(arm), q, J);
    M(xd) = J[0][0] * qd[0] + J[0][1] * qd[1];
    M(yd) = J[1][0] * qd[0] + J[1][1] * qd[1];
    M(kinetic_energy) = twolink_kinetic_energy(&M(arm), q, qd);
}

/* *value = variable vr if it is one of the shared ones: returns 1, else 0 (not touched). */
static inline int twolinkGetReal(const ModelInstance *comp, ValueReference vr, fmi2Real *value)
{
    switch (vr) {
    case vr_m1:              *value = M(arm.m1); break;
    case vr_m2:              *value = M(arm.m2); break;
    case vr_L1:              *value = M(arm.L1); break;
    case vr_L2:              *value = M(arm.L2); break;
    case vr_lc1:             *value = M(arm.lc1); break;
    case vr_lc2:             *value = M(arm.lc2); break;
    case vr_I1:              *value = M(arm.I1); break;
    case vr_I2:              *value = M(arm.I2); break;
    case vr_gravity:         *value = M(arm.gravity); break;
    case vr_damping:         *value = M(arm.damping); break;
    case vr_integrator_step: *value = M(integrator_step); break;
    case vr_q1_0:            *value = M(q1_0); break;
    case vr_q2_0:            *value = M(q2_0); break;
    case vr_qd1_0:           *value = M(qd1_0); break;
    case vr_qd2_0:           *value = M(qd2_0); break;
    case vr_fx:              *value = M(fx); break;
    case vr_fy:              *value = M(fy); break;
    case vr_q1:              *value = comp->x[state_q1]; break;
    case vr_q2:              *value = comp->x[state_q2]; break;
    case vr_qd1:             *value = comp->x[state_qd1]; break;
    case vr_qd2:             *value = comp->x[state_qd2]; break;
    case vr_x:               *value = M(x); break;
    case vr_y:               *value = M(y); break;
    case vr_xd:              *value = M(xd); break;
    case vr_yd:              *value = M(yd); break;
    case vr_kinetic_energy:  *value = M(kinetic_energy); break;
    default:
        return 0;
    }
    return 1;
}

/* Set the shared parameter or input vr: returns 1, or 0 if vr is not one of them. */
static inline int twolinkSetReal(ModelInstance *comp, ValueReference vr, fmi2Real value)
{
    switch (vr) {
    case vr_m1:              M(arm.m1) = value; break;
    case vr_m2:              M(arm.m2) = value; break;
    case vr_L1:              M(arm.L1) = value; break;
    case vr_L2:              M(arm.L2) = value; break;
    case vr_lc1:             M(arm.lc1) = value; break;
    case vr_lc2:             M(arm.lc2) = value; break;
    case vr_I1:              M(arm.I1) = value; break;
    case vr_I2:              M(arm.I2) = value; break;
    case vr_gravity:         M(arm.gravity) = value; break;
    case vr_damping:         M(arm.damping) = value; break;
    case vr_integrator_step: M(integrator_step) = value; break;
    case vr_q1_0:            M(q1_0) = value; break;
    case vr_q2_0:            M(q2_0) = value; break;
    case vr_qd1_0:           M(qd1_0) = value; break;
    case vr_qd2_0:           M(qd2_0) = value; break;
    case vr_fx:              M(fx) = value; break;
    case vr_fy:              M(fy) = value; break;
    default:
        return 0;
    }
    return 1;
}

#endif /* TWOLINK_MODEL_H */
