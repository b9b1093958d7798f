/* model.c - CableArm: planar 2-link arm driven by 6 cables and an end-effector force. */
#include <math.h>

#include "model.h"
#include "twolink_model.h"

/* Default routing: hfcosim.models.cables.DEFAULT_ROUTING (see README.md). */
static const double defaultRouting[NCABLES][ROUTING_COLUMNS] = {
    {0.0, -0.15, 0.45, 1.0, 0.45, 0.0},
    {0.0, -0.15, -0.45, 1.0, 0.45, 0.0},
    {1.0, 0.55, 0.2, 2.0, 0.35, 0.0},
    {1.0, 0.55, -0.2, 2.0, -0.2, 0.0},
    {0.0, 0.35, 0.45, 2.0, 0.45, 0.0},
    {0.0, 0.35, -0.45, 2.0, -0.15, -0.1},
};

void setStartValues(ModelInstance *comp)
{
    int i, j;

    twolinkSetStartValues(comp);
    M(tension_0) = 0.0;
    for (i = 0; i < NCABLES; i++) {
        M(lag[i]) = 0.0;
        M(T[i]) = 0.0;
        for (j = 0; j < ROUTING_COLUMNS; j++) {
            M(routing[i][j]) = defaultRouting[i][j];
        }
    }
}

/* cos and sin of q1 and q1 + q2: computed once per configuration and shared by the cables
 * (the same libm calls on the same arguments as per cable, so the same values). */
typedef struct {
    double c1, s1, c12, s12;
} Trig;

static void trigOf(const double q[2], Trig *t)
{
    /* the angles in locals: the compiler may then pair each cos with its sin (one sincos
     * call, whose values are those of the two calls) */
    const double q1 = q[0], q12 = q[0] + q[1];

    t->c1 = cos(q1);
    t->s1 = sin(q1);
    t->c12 = cos(q12);
    t->s12 = sin(q12);
}

/*
 * World position of a point (u, v) given in the frame of `body` (0 base, 1 link 1,
 * 2 link 2) and its derivatives with respect to q1 and q2.
 */
static inline void bodyPoint(const TwoLinkParameters *p, const Trig *t, int body, double u,
                      double v, double pos[2], double d1[2], double d2[2])
{
    if (body == 0) {
        pos[0] = u;
        pos[1] = v;
        d1[0] = d1[1] = d2[0] = d2[1] = 0.0;
    } else if (body == 1) {
        const double c1 = t->c1, s1 = t->s1;

        pos[0] = c1 * u - s1 * v;
        pos[1] = s1 * u + c1 * v;
        d1[0] = -pos[1];
        d1[1] = pos[0];
        d2[0] = d2[1] = 0.0;
    } else {
        const double c12 = t->c12, s12 = t->s12;
        const double rx = c12 * u - s12 * v, ry = s12 * u + c12 * v;

        pos[0] = p->L1 * t->c1 + rx;
        pos[1] = p->L1 * t->s1 + ry;
        d1[0] = -pos[1];
        d1[1] = pos[0];
        d2[0] = -ry;
        d2[1] = rx;
    }
}

/*
 * twolink_forward_dynamics (common/twolink.h) with the sines and cosines of t: the same
 * expressions in the same order (twolink_mass_matrix, _coriolis, _gravity, _jacobian), so
 * the same values, with 2 libm calls instead of 8 (t holds q1 and q1 + q2's).
 */
static void forwardDynamics(const TwoLinkParameters *p, const Trig *t, const double q[2],
                            const double qd[2], const double tau[2], const double f[2],
                            double qdd[2])
{
    const double c2 = cos(q[1]), s2 = sin(q[1]);
    const double h = -p->m2 * p->L1 * p->lc2 * s2;
    double M[2][2], C[2][2], J[2][2], g[2], rhs[2], det;
    int i;

    M[0][0] = p->m1 * p->lc1 * p->lc1 + p->I1
              + p->m2 * (p->L1 * p->L1 + p->lc2 * p->lc2 + 2.0 * p->L1 * p->lc2 * c2) + p->I2;
    M[0][1] = p->m2 * (p->lc2 * p->lc2 + p->L1 * p->lc2 * c2) + p->I2;
    M[1][0] = M[0][1];
    M[1][1] = p->m2 * p->lc2 * p->lc2 + p->I2;
    C[0][0] = h * qd[1];
    C[0][1] = h * (qd[0] + qd[1]);
    C[1][0] = -h * qd[0];
    C[1][1] = 0.0;
    g[0] = (p->m1 * p->lc1 + p->m2 * p->L1) * p->gravity * t->c1
           + p->m2 * p->lc2 * p->gravity * t->c12;
    g[1] = p->m2 * p->lc2 * p->gravity * t->c12;
    J[0][0] = -p->L1 * t->s1 - p->L2 * t->s12;
    J[0][1] = -p->L2 * t->s12;
    J[1][0] = p->L1 * t->c1 + p->L2 * t->c12;
    J[1][1] = p->L2 * t->c12;
    for (i = 0; i < 2; i++) {
        rhs[i] = tau[i] + J[0][i] * f[0] + J[1][i] * f[1]
                 - (C[i][0] * qd[0] + C[i][1] * qd[1]) - g[i] - p->damping * qd[i];
    }
    det = M[0][0] * M[1][1] - M[0][1] * M[1][0];
    qdd[0] = (M[1][1] * rhs[0] - M[0][1] * rhs[1]) / det;
    qdd[1] = (M[0][0] * rhs[1] - M[1][0] * rhs[0]) / det;
}

/* Length of cable i (m) and its derivative dl/dq (m/rad) at the configuration of t. */
static inline double cableLengthAt(const ModelInstance *comp, const Trig *t, int i, double dl[2])
{
    const double *r = M(routing[i]);
    double pa[2], pb[2], a1[2], a2[2], b1[2], b2[2], dx, dy, length;

    bodyPoint(&M(arm), t, (int)r[from_body], r[from_x], r[from_y], pa, a1, a2);
    bodyPoint(&M(arm), t, (int)r[to_body], r[to_x], r[to_y], pb, b1, b2);
    dx = pb[0] - pa[0];
    dy = pb[1] - pa[1];
    length = hypot(dx, dy);
    if (length > 1e-12) {
        dl[0] = (dx * (b1[0] - a1[0]) + dy * (b1[1] - a1[1])) / length;
        dl[1] = (dx * (b2[0] - a2[0]) + dy * (b2[1] - a2[1])) / length;
    } else {
        dl[0] = dl[1] = 0.0;
    }
    return length;
}

/* Length of cable i (m) and its derivative dl/dq (m/rad) at q. */
static double cableLength(const ModelInstance *comp, const double q[2], int i, double dl[2])
{
    Trig t;

    trigOf(q, &t);
    return cableLengthAt(comp, &t, i, dl);
}

static int isBody(double value)
{
    return value == 0.0 || value == 1.0 || value == 2.0;
}

static fmi2Status checkParameters(ModelInstance *comp)
{
    const double q[2] = {M(q1_0), M(q2_0)};
    double dl[2];
    int i;

    if (twolinkCheckParameters(comp) != fmi2OK) {
        return fmi2Error;
    }
    if (!(M(tension_0) >= 0.0)) {
        logError(comp, "tension_0 must be >= 0 N (cables only pull), got %g", M(tension_0));
        return fmi2Error;
    }
    for (i = 0; i < NCABLES; i++) {
        const double *r = M(routing[i]);

        if (!(M(lag[i]) >= 0.0)) {
            logError(comp, "lag%d must be >= 0 s (0: ideal tension), got %g", i + 1, M(lag[i]));
            return fmi2Error;
        }
        if (!isBody(r[from_body]) || !isBody(r[to_body]) || !(r[from_body] < r[to_body])) {
            logError(comp, "cable%d_from_body = %g and cable%d_to_body = %g: bodies are 0 (base), "
                     "1 (link 1), 2 (link 2), from_body < to_body", i + 1, r[from_body], i + 1,
                     r[to_body]);
            return fmi2Error;
        }
        if (!(cableLength(comp, q, i, dl) > 1e-9)) {
            logError(comp, "cable %d has zero length at the initial configuration", i + 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status calculateValues(ModelInstance *comp)
{
    double dl[2];
    Trig trig;
    int i;

    if (comp->state == modelInitializationMode) {
        if (checkParameters(comp) != fmi2OK) {
            return fmi2Error;
        }
        twolinkInitializeStates(comp);
        for (i = 0; i < NCABLES; i++) {
            comp->x[state_Ta1 + i] = M(tension_0);
        }
    }
    twolinkCalculateOutputs(comp);
    trigOf(&comp->x[state_q1], &trig);
    for (i = 0; i < NCABLES; i++) {
        M(length[i]) = cableLengthAt(comp, &trig, i, dl);
    }
    getDerivatives(comp, comp->x, M(derivatives));
    return fmi2OK;
}

/* max(0, x), NaN -> 0, as fmax(0.0, x) gives in getDerivatives (a -0.0 for 0.0 changes
 * no sum there), without the library call. */
static inline double positivePart(double x)
{
    return x > 0.0 ? x : 0.0;
}

void getDerivatives(const ModelInstance *comp, const fmi2Real x[], fmi2Real dx[])
{
    const double f[2] = {M(fx), M(fy)};
    double tau[2] = {0.0, 0.0}, dl[2], applied;
    Trig trig;
    int i;

    trigOf(&x[state_q1], &trig);
    for (i = 0; i < NCABLES; i++) {
        /* the applied tension: lagged or ideal, and never pushing */
        applied = positivePart(M(lag[i]) > 0.0 ? x[state_Ta1 + i] : M(T[i]));
        cableLengthAt(comp, &trig, i, dl);
        tau[0] -= applied * dl[0];
        tau[1] -= applied * dl[1];
        dx[state_Ta1 + i] = M(lag[i]) > 0.0 ? (M(T[i]) - x[state_Ta1 + i]) / M(lag[i]) : 0.0;
    }
    dx[state_q1] = x[state_qd1];
    dx[state_q2] = x[state_qd2];
    forwardDynamics(&M(arm), &trig, &x[state_q1], &x[state_qd1], tau, f, &dx[state_qd1]);
}

fmi2Status getReal(const ModelInstance *comp, ValueReference vr, fmi2Real *value)
{
    if (twolinkGetReal(comp, vr, value)) {
        return fmi2OK;
    }
    if (vr >= vr_lag1 && vr <= vr_lag6) {
        *value = M(lag[vr - vr_lag1]);
        return fmi2OK;
    }
    if (vr >= vr_cable1_from_body && vr <= vr_cable6_to_y) {
        *value = M(routing[(vr - vr_cable1_from_body) / ROUTING_COLUMNS]
                          [(vr - vr_cable1_from_body) % ROUTING_COLUMNS]);
        return fmi2OK;
    }
    if (vr >= vr_T1 && vr <= vr_T6) {
        *value = M(T[vr - vr_T1]);
        return fmi2OK;
    }
    if (vr >= vr_l1 && vr <= vr_l6) {
        *value = M(length[vr - vr_l1]);
        return fmi2OK;
    }
    if (vr >= vr_Ta1 && vr <= vr_Ta6) {
        *value = comp->x[state_Ta1 + (vr - vr_Ta1)];
        return fmi2OK;
    }
    if (vr >= vr_der_q1 && vr <= vr_der_Ta6) {
        *value = M(derivatives[vr - vr_der_q1]);
        return fmi2OK;
    }
    switch (vr) {
    case vr_tension_0:       *value = M(tension_0); break;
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
    if (vr >= vr_lag1 && vr <= vr_lag6) {
        M(lag[vr - vr_lag1]) = value;
        return fmi2OK;
    }
    if (vr >= vr_cable1_from_body && vr <= vr_cable6_to_y) {
        M(routing[(vr - vr_cable1_from_body) / ROUTING_COLUMNS]
                 [(vr - vr_cable1_from_body) % ROUTING_COLUMNS]) = value;
        return fmi2OK;
    }
    if (vr >= vr_T1 && vr <= vr_T6) {
        M(T[vr - vr_T1]) = value;
        return fmi2OK;
    }
    switch (vr) {
    case vr_tension_0:       M(tension_0) = value; break;
    default:
        logError(comp, "setReal: value reference %u is not settable", (unsigned)vr);
        return fmi2Error;
    }
    return fmi2OK;
}
