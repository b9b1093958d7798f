/*
 * Compiled per-step paths of the two-link-arm controllers, references and monitors.
 *
 * One C function per phase (output, advance) of each component does the whole step:
 * it reads the component's inputs from the master's signal array (u), updates the state
 * kept in the component's struct and writes the outputs (y).  The Python classes stay the
 * reference and the fallback:
 *
 *   hf_imp      hfcosim.control.impedance.ImpedanceController (eq. 2.4.2)
 *   hf_ramp     hfcosim.control.references.Ramp2D
 *   hf_contact  hfcosim.monitors.contact.ContactMonitor
 *   hf_pic      hfcosim.control.pic / rpic / pric (PIC, RPIC, PRIC with its reference
 *               impedance and disturbance observer; variant 0, 1, 2)
 *   hf_pvfc     hfcosim.control.pvfc.PassiveVelocityFieldController
 *   hf_passive  hfcosim.monitors.energy.PassivityMonitor
 *   hf_augm     hfcosim.monitors.energy.AugmentedEnergyMonitor
 *   hf_impref   hfcosim.control.observer.ImpedanceReference
 *
 * Every expression is evaluated in the order the Python reference evaluates it, so the
 * results agree to rounding (libm: sin, cos, exp, expm1 is not used, pow, sqrt, hypot).
 *
 * Every entry point takes the struct alone (hf_X_output(s), hf_X_advance(s)): a call with
 * one pointer argument is the cheapest ctypes call.  The time of an output (Ramp2D, PIC)
 * is the member t and the step of an advance the member step, both written by the caller.
 * hf_fused_output and hf_fused_advance (at the end) are the same steps in the signature of
 * the FMU stepper's kernels (hfcosim/fmu/_stepper.c, hf_kernel_t), so that the stepper
 * runs them inside its one call per phase beside the FMUs (CompiledStep.step_batch).
 *
 * Each struct is declared once by an X-macro list of its members; the same list gives the
 * table of (name, offset, size) that hf_arm_field returns, so that the ctypes mirrors in
 * hfcosim/control/_arm_kernel.py are checked member by member before use.
 *
 * Plain C99, no global state, no allocation: buffers (the settle window of the force
 * average) are owned by Python and passed as pointers.
 * Build: cc -std=c99 -O2 -fPIC -shared -Wall -Wextra -Werror -o k.so _arm_kernel.c -lm
 */

#include <math.h>
#include <stddef.h>

#define HF_PI 3.141592653589793

/* status codes (the Python wrapper maps them to the exceptions of the Python path) */
#define HF_OK 0
#define HF_JACOBIAN_SINGULAR 1 /* "arm Jacobian singular" */
#define HF_NONFINITE 2         /* a torque is not finite */
#define HF_FIELD_AT_CENTRE 3   /* "the velocity field is undefined at the circle centre" */
#define HF_EBAR_BELOW_FIELD 4  /* E_bar - 1/2 V^T M V <= 0 */
#define HF_UNKNOWN_KIND 5      /* hf_fused.kind names no component struct */

/* hf_fused.kind: the index of the component's struct in hf_tables */
#define HF_KIND_IMP 2
#define HF_KIND_RAMP 3
#define HF_KIND_CONTACT 4
#define HF_KIND_PIC 5
#define HF_KIND_PVFC 6
#define HF_KIND_PASSIVE 7
#define HF_KIND_AUGM 8
#define HF_KIND_IMPREF 9

/* ------------------------------------------------------------------ member lists */

#define HF_ARM_MEMBERS(X) \
    X(double, m1, ) X(double, m2, ) X(double, L1, ) X(double, L2, ) X(double, lc1, ) \
    X(double, lc2, ) X(double, I1, ) X(double, I2, ) X(double, gravity, )

/* force statistics shared by the monitors (hfcosim.monitors.energy._ContactStats) */
#define HF_STATS_MEMBERS(X) \
    X(double, h, ) X(double, energy, ) X(double, power, ) X(int, has_power, ) \
    X(int, hypot_force, ) X(double, max_force, ) X(double *, recent, ) X(int, window, ) \
    X(int, count, ) X(int, pos, )

#define HF_IMP_MEMBERS(X) \
    X(hf_arm, arm, ) X(double, Md, [2]) X(double, Dd, [2]) X(double, Kd, [2]) \
    X(const double *, u, ) X(double *, y, )

#define HF_RAMP_MEMBERS(X) \
    X(double, t, ) X(double, x0, ) X(double, y0, ) X(double, x1, ) X(double, y1, ) \
    X(double, t_start, ) X(double, duration, ) X(double *, y, )

#define HF_CONTACT_MEMBERS(X) \
    X(hf_stats, stats, ) X(double, max_penetration, ) X(const double *, u, ) X(double *, y, )

#define HF_PIC_MEMBERS(X) \
    X(double, t, ) X(double, step, ) X(hf_arm, arm, ) X(double, Md, [2]) X(double, Dd, [2]) X(double, Kd, [2]) \
    X(int, variant, ) X(int, force_feedback, ) X(int, clip, ) X(double, sharpness, ) \
    X(double, gamma_h, ) \
    X(int, started, ) X(double, path_start, [2]) X(double, path_end, [2]) \
    X(double, t_start, ) X(double, duration, ) \
    X(double, tau, ) X(double, S, ) X(double, centre, [4]) X(double, alpha, ) \
    X(double, Sdot, ) X(double, alpha_min, ) X(double, S_min, ) X(double, last_t, ) \
    X(double, eig, ) X(double, min_eig, ) \
    X(double, ref_step, [2][8]) X(double, ref, [4]) X(int, ref_started, ) \
    X(double, obs_a1, [2]) X(double, obs_a2, [2]) X(double, obs_b1, [2]) \
    X(double, obs_b2, [2]) X(double, obs_c1, [2]) X(double, obs_c2, [2]) \
    X(double, obs_d, [2]) X(double, obs_limit, [2]) X(double, obs_s1, [2]) \
    X(double, obs_s2, [2]) X(double, obs_xe, [2]) X(int, obs_frozen, [2]) \
    X(double, h, ) X(double, t_on, ) X(int, active, ) X(double, sum_sq, ) X(long, n, ) \
    X(double, max_e2, ) X(double, max_fc, ) X(long, saturated_steps, ) \
    X(const double *, u, ) X(double *, y, )

#define HF_PVFC_MEMBERS(X) \
    X(double, step, ) X(hf_arm, arm, ) X(double, centre, [2]) X(double, radius, ) X(double, sigma, ) \
    X(double, speed, ) X(double, normal_gain, ) X(int, direction, ) X(double, MF, ) \
    X(double, E_bar, ) X(double, gamma, ) X(int, midpoint, ) X(double, h, ) \
    X(double, qd3, ) X(double, tau3, ) X(double, min_margin, ) X(double, margin, ) \
    X(const double *, u, ) X(double *, y, )

#define HF_PASSIVE_MEMBERS(X) \
    X(hf_stats, stats, ) X(double, Md, [2]) X(double, Kd, [2]) X(int, plant, ) \
    X(int, has_E0, ) X(double, E0, ) X(double, S0, ) X(double, max_storage, ) \
    X(double, storage, ) X(double, min_S, ) X(double, min_Em, ) X(double, work_m, ) \
    X(double, max_work_m, ) X(const double *, u, ) X(double *, y, )

#define HF_AUGM_MEMBERS(X) \
    X(hf_stats, stats, ) X(int, contact, ) X(int, has_K0, ) X(double, K0, ) \
    X(double, K_max, ) X(double, max_dev, ) X(double, max_balance, ) \
    X(const double *, u, ) X(double *, y, )

#define HF_IMPREF_MEMBERS(X) \
    X(double, ref_step, [2][8]) X(double, ref, [4]) X(int, started, ) X(double, sum_sq, ) \
    X(long, n, ) X(double, max_e2, ) X(const double *, u, ) X(double *, y, )

/* a component handed to the FMU stepper (hfcosim.fmu.stepper.Kernel): its struct, which
 * struct it is (HF_KIND_*: its index in the tables below) and the outputs made so far */
#define HF_FUSED_MEMBERS(X) \
    X(void *, state, ) X(int, kind, ) X(long, outputs, )

#define HF_DECLARE(type, name, dims) type name dims;

typedef struct { HF_ARM_MEMBERS(HF_DECLARE) } hf_arm;
typedef struct { HF_STATS_MEMBERS(HF_DECLARE) } hf_stats;
typedef struct { HF_IMP_MEMBERS(HF_DECLARE) } hf_imp;
typedef struct { HF_RAMP_MEMBERS(HF_DECLARE) } hf_ramp;
typedef struct { HF_CONTACT_MEMBERS(HF_DECLARE) } hf_contact;
typedef struct { HF_PIC_MEMBERS(HF_DECLARE) } hf_pic;
typedef struct { HF_PVFC_MEMBERS(HF_DECLARE) } hf_pvfc;
typedef struct { HF_PASSIVE_MEMBERS(HF_DECLARE) } hf_passive;
typedef struct { HF_AUGM_MEMBERS(HF_DECLARE) } hf_augm;
typedef struct { HF_IMPREF_MEMBERS(HF_DECLARE) } hf_impref;
typedef struct { HF_FUSED_MEMBERS(HF_DECLARE) } hf_fused;

/* ------------------------------------------------------------------ layout tables */

typedef struct {
    const char *name;
    int offset, size;
} hf_field;

#define HF_TABLE(S, LIST)                                                       \
    static const hf_field S##_fields[] = {                                      \
        LIST(HF_ROW_##S) {0, 0, 0}                                              \
    };

#define HF_ROW(S, name) {#name, (int)offsetof(S, name), (int)sizeof(((S *)0)->name)},
#define HF_ROW_hf_arm(type, name, dims) HF_ROW(hf_arm, name)
#define HF_ROW_hf_stats(type, name, dims) HF_ROW(hf_stats, name)
#define HF_ROW_hf_imp(type, name, dims) HF_ROW(hf_imp, name)
#define HF_ROW_hf_ramp(type, name, dims) HF_ROW(hf_ramp, name)
#define HF_ROW_hf_contact(type, name, dims) HF_ROW(hf_contact, name)
#define HF_ROW_hf_pic(type, name, dims) HF_ROW(hf_pic, name)
#define HF_ROW_hf_pvfc(type, name, dims) HF_ROW(hf_pvfc, name)
#define HF_ROW_hf_passive(type, name, dims) HF_ROW(hf_passive, name)
#define HF_ROW_hf_augm(type, name, dims) HF_ROW(hf_augm, name)
#define HF_ROW_hf_impref(type, name, dims) HF_ROW(hf_impref, name)
#define HF_ROW_hf_fused(type, name, dims) HF_ROW(hf_fused, name)

HF_TABLE(hf_arm, HF_ARM_MEMBERS)
HF_TABLE(hf_stats, HF_STATS_MEMBERS)
HF_TABLE(hf_imp, HF_IMP_MEMBERS)
HF_TABLE(hf_ramp, HF_RAMP_MEMBERS)
HF_TABLE(hf_contact, HF_CONTACT_MEMBERS)
HF_TABLE(hf_pic, HF_PIC_MEMBERS)
HF_TABLE(hf_pvfc, HF_PVFC_MEMBERS)
HF_TABLE(hf_passive, HF_PASSIVE_MEMBERS)
HF_TABLE(hf_augm, HF_AUGM_MEMBERS)
HF_TABLE(hf_impref, HF_IMPREF_MEMBERS)
HF_TABLE(hf_fused, HF_FUSED_MEMBERS)

static const hf_field *const hf_tables[] = {
    hf_arm_fields, hf_stats_fields, hf_imp_fields, hf_ramp_fields, hf_contact_fields,
    hf_pic_fields, hf_pvfc_fields, hf_passive_fields, hf_augm_fields, hf_impref_fields,
    hf_fused_fields,
};
static const int hf_sizes[] = {
    (int)sizeof(hf_arm), (int)sizeof(hf_stats), (int)sizeof(hf_imp), (int)sizeof(hf_ramp),
    (int)sizeof(hf_contact), (int)sizeof(hf_pic), (int)sizeof(hf_pvfc),
    (int)sizeof(hf_passive), (int)sizeof(hf_augm), (int)sizeof(hf_impref), (int)sizeof(hf_fused),
};
#define HF_N_STRUCTS ((int)(sizeof hf_sizes / sizeof hf_sizes[0]))

/* Number of structs, in the order hf_arm, hf_stats, hf_imp, hf_ramp, hf_contact, hf_pic,
 * hf_pvfc, hf_passive, hf_augm, hf_impref, hf_fused. */
int hf_arm_structs(void) { return HF_N_STRUCTS; }

/* Size in bytes of struct `which` (-1 if there is none). */
int hf_arm_struct_size(int which) { return which >= 0 && which < HF_N_STRUCTS ? hf_sizes[which] : -1; }

/*
 * Member i of struct `which`: its name, with its byte offset and size in *offset and
 * *size; NULL past the last member.
 */
const char *hf_arm_field(int which, int i, int *offset, int *size)
{
    const hf_field *f;
    int k;
    if (which < 0 || which >= HF_N_STRUCTS || i < 0) return 0;
    f = hf_tables[which];
    for (k = 0; k < i; ++k)
        if (!f[k].name) return 0;
    if (!f[i].name) return 0;
    *offset = f[i].offset;
    *size = f[i].size;
    return f[i].name;
}

/* ------------------------------------------------------------------ the arm model */

typedef struct {
    double M11, M12, M22, h, g1, g2, x, y, J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22;
} hf_terms;

/* hfcosim.models.TwoLinkArm.terms */
static void arm_terms(const hf_arm *m, double q1, double q2, double qd1, double qd2, hf_terms *t)
{
    const double m2 = m->m2, L1 = m->L1, L2 = m->L2, lc2 = m->lc2;
    const double c1 = cos(q1), s1 = sin(q1);
    const double c2 = cos(q2), s2 = sin(q2);
    const double c12 = cos(q1 + q2), s12 = sin(q1 + q2);
    const double a = m2 * L1 * lc2;
    const double grav = m->gravity;
    double w12;
    t->M22 = m2 * lc2 * lc2 + m->I2;
    t->M12 = t->M22 + a * c2;
    t->M11 = m->m1 * (m->lc1 * m->lc1) + m->I1 + m2 * L1 * L1 + t->M22 + 2.0 * a * c2;
    t->h = -a * s2;
    t->g2 = m2 * lc2 * grav * c12;
    t->g1 = (m->m1 * m->lc1 + m2 * L1) * grav * c1 + t->g2;
    t->x = L1 * c1 + L2 * c12;
    t->y = L1 * s1 + L2 * s12;
    t->J12 = -L2 * s12;
    t->J22 = L2 * c12;
    t->J11 = -L1 * s1 + t->J12;
    t->J21 = L1 * c1 + t->J22;
    w12 = qd1 + qd2;
    t->Jd12 = -L2 * c12 * w12;
    t->Jd22 = -L2 * s12 * w12;
    t->Jd11 = -L1 * c1 * qd1 + t->Jd12;
    t->Jd21 = -L1 * s1 * qd1 + t->Jd22;
}

/* hfcosim.control.common.impedance_torque; HF_JACOBIAN_SINGULAR at a singular J */
static int impedance_torque(const hf_terms *t, double qd1, double qd2, double vx, double vy,
                            double ex, double ey, double fx, double fy, const double *Md,
                            const double *Dd, double fcx, double fcy, double *tau1, double *tau2)
{
    const double ax = (-Dd[0] * vx - ex + fx + fcx) / Md[0] - (t->Jd11 * qd1 + t->Jd12 * qd2);
    const double ay = (-Dd[1] * vy - ey + fy + fcy) / Md[1] - (t->Jd21 * qd1 + t->Jd22 * qd2);
    const double det = t->J11 * t->J22 - t->J12 * t->J21;
    double a1, a2;
    if (fabs(det) < 1e-9) return HF_JACOBIAN_SINGULAR;
    a1 = (t->J22 * ax - t->J12 * ay) / det;
    a2 = (-t->J21 * ax + t->J11 * ay) / det;
    *tau1 = t->M11 * a1 + t->M12 * a2 + t->h * qd2 * qd1 + t->h * (qd1 + qd2) * qd2 + t->g1
            - (t->J11 * fx + t->J21 * fy);
    *tau2 = t->M12 * a1 + t->M22 * a2 - t->h * qd1 * qd1 + t->g2 - (t->J12 * fx + t->J22 * fy);
    return HF_OK;
}

static int finite2(double a, double b) { return isfinite(a) && isfinite(b); }

/* ------------------------------------------------------------------ impedance (2.4.2) */

int hf_imp_output(hf_imp *s)
{
    const double *u = s->u;
    const double q1 = u[0], q2 = u[1], qd1 = u[2], qd2 = u[3];
    hf_terms m;
    double tau1, tau2;
    int status;
    arm_terms(&s->arm, q1, q2, qd1, qd2, &m);
    status = impedance_torque(&m, qd1, qd2, m.J11 * qd1 + m.J12 * qd2, m.J21 * qd1 + m.J22 * qd2,
                              s->Kd[0] * (m.x - u[6]), s->Kd[1] * (m.y - u[7]), u[4], u[5],
                              s->Md, s->Dd, 0.0, 0.0, &tau1, &tau2);
    if (status) return status;
    if (!finite2(tau1, tau2)) return HF_NONFINITE;
    s->y[0] = tau1;
    s->y[1] = tau2;
    return HF_OK;
}

/* ------------------------------------------------------------------ Ramp2D */

int hf_ramp_output(hf_ramp *s)
{
    double tau = (s->t - s->t_start) / s->duration, sv, ds;
    double *y = s->y;
    if (0.0 > tau) tau = 0.0;   /* max(tau, 0.0) */
    if (1.0 < tau) tau = 1.0;   /* min(tau, 1.0) */
    sv = 0.5 * (1.0 - cos(HF_PI * tau));
    ds = (0.0 < tau && tau < 1.0) ? 0.5 * HF_PI * sin(HF_PI * tau) / s->duration : 0.0;
    y[0] = s->x0 + sv * (s->x1 - s->x0);
    y[1] = s->y0 + sv * (s->y1 - s->y0);
    y[2] = ds * (s->x1 - s->x0);
    y[3] = ds * (s->y1 - s->y0);
    return HF_OK;
}

/* ------------------------------------------------------------------ force statistics */

static void stats_add(hf_stats *c, double fx, double fy, double vx, double vy)
{
    const double power = -(fx * vx + fy * vy);
    const double force = c->hypot_force ? hypot(fx, fy) : sqrt(fx * fx + fy * fy);
    if (c->has_power) c->energy += 0.5 * (c->power + power) * c->h;
    c->power = power;
    c->has_power = 1;
    if (force > c->max_force) c->max_force = force;
    c->recent[c->pos] = force;
    c->pos = c->pos + 1 == c->window ? 0 : c->pos + 1;
    if (c->count < c->window) c->count += 1;
}

/* ------------------------------------------------------------------ ContactMonitor */

int hf_contact_output(hf_contact *s)
{
    const double *u = s->u;
    stats_add(&s->stats, u[0], u[1], u[2], u[3]);
    if (u[4] > s->max_penetration) s->max_penetration = u[4];
    s->y[0] = s->stats.energy;
    return HF_OK;
}

/* ------------------------------------------------------------------ PIC, RPIC, PRIC */

/* CentrePath.at */
static void path_at(const hf_pic *s, double tau, double *out)
{
    const double x0 = s->path_start[0], y0 = s->path_start[1];
    const double x1 = s->path_end[0], y1 = s->path_end[1];
    const double v = (tau - s->t_start) / s->duration;
    double sv, ds;
    if (v <= 0.0) {
        out[0] = x0; out[1] = y0; out[2] = 0.0; out[3] = 0.0;
        return;
    }
    if (v >= 1.0) {
        out[0] = x1; out[1] = y1; out[2] = 0.0; out[3] = 0.0;
        return;
    }
    sv = 0.5 * (1.0 - cos(HF_PI * v));
    ds = 0.5 * HF_PI * sin(HF_PI * v) / s->duration;
    out[0] = x0 + sv * (x1 - x0);
    out[1] = y0 + sv * (y1 - y0);
    out[2] = ds * (x1 - x0);
    out[3] = ds * (y1 - y0);
}

/* alpha_rule for z < 0 */
static double alpha_rule(const hf_pic *s, double z, double w)
{
    double r;
    if (w <= 0.0) return 0.0;
    r = -z / w;
    if (s->clip) return r <= 1.0 ? 1.0 : 1.0 / r;
    return pow(1.0 + pow(r, s->sharpness), -1.0 / s->sharpness);
}

/* AxisObserver.output */
static double observer_output(hf_pic *s, int i, double xe)
{
    const double q = s->obs_c1[i] * s->obs_s1[i] + s->obs_c2[i] * s->obs_s2[i] + s->obs_d[i] * xe;
    const double limit = s->obs_limit[i];
    s->obs_xe[i] = xe;
    if (q > limit) {
        s->obs_frozen[i] = 1;
        return -limit;
    }
    if (q < -limit) {
        s->obs_frozen[i] = 1;
        return limit;
    }
    s->obs_frozen[i] = 0;
    return -q;
}

static void observer_reset(hf_pic *s)
{
    int i;
    for (i = 0; i < 2; ++i) {
        s->obs_s1[i] = s->obs_s2[i] = 0.0;
        s->obs_xe[i] = 0.0;
        s->obs_frozen[i] = 0;
    }
}

static void ref_reset(hf_pic *s, double x, double y, double vx, double vy)
{
    s->ref[0] = x;
    s->ref[1] = y;
    s->ref[2] = vx;
    s->ref[3] = vy;
}

int hf_pic_output(hf_pic *s)
{
    const double t = s->t;
    const double *u = s->u;
    const double q1 = u[0], q2 = u[1], qd1 = u[2], qd2 = u[3], fx = u[4], fy = u[5];
    double *y = s->y;
    hf_terms m;
    double vx, vy, xc, yc, Vx, Vy, ex, ey, z, diss, alpha, tau1, tau2;
    double fcx = 0.0, fcy = 0.0;
    int status;
    arm_terms(&s->arm, q1, q2, qd1, qd2, &m);
    vx = m.J11 * qd1 + m.J12 * qd2;
    vy = m.J21 * qd1 + m.J22 * qd2;
    if (!s->started) {
        s->path_start[0] = m.x;
        s->path_start[1] = m.y;
        s->started = 1;
        path_at(s, s->tau, s->centre);
    }
    xc = s->centre[0];
    yc = s->centre[1];
    Vx = s->centre[2];
    Vy = s->centre[3];
    ex = s->Kd[0] * (m.x - xc);
    ey = s->Kd[1] * (m.y - yc);
    z = Vx * ex + Vy * ey;
    diss = s->Dd[0] * vx * vx + s->Dd[1] * vy * vy;
    alpha = z >= 0.0 ? 1.0 : alpha_rule(s, z, s->gamma_h * s->S + diss);
    s->alpha = alpha;
    s->Sdot = diss + alpha * z;
    if (alpha < s->alpha_min) s->alpha_min = alpha;
    s->last_t = t;
    if (s->variant == 1) {  /* RPIC: -J^T (Dd x_dot + Kd (x - xd)) + g_hat */
        const double a11 = m.M11 - (s->Md[0] * m.J11 * m.J11 + s->Md[1] * m.J21 * m.J21);
        const double a12 = m.M12 - (s->Md[0] * m.J11 * m.J12 + s->Md[1] * m.J21 * m.J22);
        const double a22 = m.M22 - (s->Md[0] * m.J12 * m.J12 + s->Md[1] * m.J22 * m.J22);
        const double half = 0.5 * (a11 + a22);
        double disc = half * half - (a11 * a22 - a12 * a12), Fx, Fy;
        if (0.0 > disc) disc = 0.0;
        s->eig = half - sqrt(disc);
        if (s->eig < s->min_eig) s->min_eig = s->eig;
        Fx = s->Dd[0] * vx + ex + 0.0;
        Fy = s->Dd[1] * vy + ey + 0.0;
        if (s->force_feedback) {
            Fx += fx;
            Fy += fy;
        }
        tau1 = -(m.J11 * Fx + m.J21 * Fy) + m.g1;
        tau2 = -(m.J12 * Fx + m.J22 * Fy) + m.g2;
    } else {
        if (s->variant == 2) {  /* PRIC: reference impedance and observer */
            double rex, rey, e2;
            if (!s->ref_started) {
                ref_reset(s, m.x, m.y, vx, vy);
                s->ref_started = 1;
            }
            if (!s->active && t >= s->t_on - 0.5 * s->h) {
                s->active = 1;
                ref_reset(s, m.x, m.y, vx, vy);
                observer_reset(s);
            }
            /* x_e = x - x_r.  A measurement filter on x_e (PRIC's measurement_filter_hz)
             * would act here, between x_e and observer_output, with its state beside
             * obs_s1/obs_s2; until it is implemented such a PRIC runs its Python step
             * (ObserverPassiveImpedanceController._c_supported). */
            rex = m.x - s->ref[0];
            rey = m.y - s->ref[1];
            e2 = rex * rex + rey * rey;
            s->sum_sq += e2;
            s->n += 1;
            if (e2 > s->max_e2) s->max_e2 = e2;
            if (s->active) {
                double fc;
                fcx = observer_output(s, 0, rex);
                fcy = observer_output(s, 1, rey);
                if (s->obs_frozen[0] || s->obs_frozen[1]) s->saturated_steps += 1;
                fc = fabs(fcx);
                if (fabs(fcy) > fc) fc = fabs(fcy);
                if (fc > s->max_fc) s->max_fc = fc;
            }
        }
        status = impedance_torque(&m, qd1, qd2, vx, vy, ex, ey, fx, fy, s->Md, s->Dd, fcx, fcy,
                                  &tau1, &tau2);
        if (status) return status;
    }
    if (!finite2(tau1, tau2)) return HF_NONFINITE;
    y[0] = tau1;
    y[1] = tau2;
    y[2] = xc;
    y[3] = yc;
    y[4] = alpha;
    y[5] = s->S;
    if (s->variant == 1) {
        y[6] = s->eig;
    } else if (s->variant == 2) {
        y[6] = s->ref[0];
        y[7] = s->ref[1];
        y[8] = fcx;
        y[9] = fcy;
    }
    return HF_OK;
}

/* ReferenceImpedance.step of both axes: state ref = (x, y, vx, vy), centre c, force fe */
static void ref_step(const double (*k)[8], double *ref, const double *c, const double *fe)
{
    int i;
    for (i = 0; i < 2; ++i) {
        const double x = ref[i], v = ref[2 + i];
        ref[i] = k[i][0] * x + k[i][1] * v + k[i][2] * c[i] + k[i][3] * fe[i];
        ref[2 + i] = k[i][4] * x + k[i][5] * v + k[i][6] * c[i] + k[i][7] * fe[i];
    }
}

int hf_pic_advance(hf_pic *s)
{
    const double h = s->step;
    const double xc = s->centre[0], yc = s->centre[1];
    const double S = s->S + h * s->Sdot;
    s->S = S;
    if (S < s->S_min) s->S_min = S;
    s->tau += h * s->alpha;
    path_at(s, s->tau, s->centre);
    if (s->variant == 2) {
        const double fe[2] = {s->u[4], s->u[5]};
        const double c[2] = {xc, yc};
        int i;
        if (s->active) {
            for (i = 0; i < 2; ++i) {  /* AxisObserver.advance */
                const double xe = s->obs_xe[i];
                if (!s->obs_frozen[i]) s->obs_s1[i] = s->obs_a1[i] * s->obs_s1[i] + s->obs_b1[i] * xe;
                s->obs_s2[i] = s->obs_a2[i] * s->obs_s2[i] + s->obs_b2[i] * xe;
            }
        }
        ref_step((const double (*)[8])s->ref_step, s->ref, c, fe);
    }
    return HF_OK;
}

/* ------------------------------------------------------------------ PVFC */

/* CircleField.value_and_jacobian; HF_FIELD_AT_CENTRE at the centre */
static int field_value(const hf_pvfc *s, double x, double y, double *V)
{
    const double ex = x - s->centre[0], ey = y - s->centre[1];
    const double r = sqrt(ex * ex + ey * ey);
    double nx, ny, sd, tx, ty, d, inv_s2, P, lam, v0, a, bx, by, gP, ga, n11, n12, n22;
    double t11, t12, t21, t22, b11, b12, b21, b22;
    if (r < 1e-9) return HF_FIELD_AT_CENTRE;
    nx = ex / r;
    ny = ey / r;
    sd = (double)s->direction;
    tx = sd * ny;
    ty = -sd * nx;
    d = r - s->radius;
    inv_s2 = 1.0 / (s->sigma * s->sigma);
    P = exp(-d * d * inv_s2);
    lam = s->normal_gain;
    v0 = s->speed;
    a = -2.0 * lam * d * inv_s2;
    bx = a * nx + tx;
    by = a * ny + ty;
    V[0] = v0 * P * bx;
    V[1] = v0 * P * by;
    gP = -2.0 * d * inv_s2 * P;
    ga = -2.0 * lam * inv_s2;
    n11 = (1.0 - nx * nx) / r;
    n12 = -nx * ny / r;
    n22 = (1.0 - ny * ny) / r;
    t11 = sd * n12;
    t12 = sd * n22;
    t21 = -sd * n11;
    t22 = -sd * n12;
    b11 = nx * ga * nx + a * n11 + t11;
    b12 = nx * ga * ny + a * n12 + t12;
    b21 = ny * ga * nx + a * n12 + t21;
    b22 = ny * ga * ny + a * n22 + t22;
    V[2] = v0 * (bx * gP * nx + P * b11);
    V[3] = v0 * (bx * gP * ny + P * b12);
    V[4] = v0 * (by * gP * nx + P * b21);
    V[5] = v0 * (by * gP * ny + P * b22);
    return HF_OK;
}

typedef struct {
    double w1, w2, w3, P1, P2, P3, p1, p2, p3, k, gam;
} hf_law;

/* (G + gamma R) u of PassiveVelocityFieldController._law.apply */
static void law_apply(const hf_law *L, double u1, double u2, double u3, double *t)
{
    const double Pu = L->P1 * u1 + L->P2 * u2 + L->P3 * u3;
    const double wu = L->w1 * u1 + L->w2 * u2 + L->w3 * u3;
    const double pu = L->p1 * u1 + L->p2 * u2 + L->p3 * u3;
    const double a = L->k * Pu, c = L->gam * pu - L->k * wu;
    t[0] = a * L->w1 + c * L->P1 - L->gam * Pu * L->p1;
    t[1] = a * L->w2 + c * L->P2 - L->gam * Pu * L->p2;
    t[2] = a * L->w3 + c * L->P3 - L->gam * Pu * L->p3;
}

int hf_pvfc_output(hf_pvfc *s)
{
    const double *u = s->u;
    const double q1 = u[0], q2 = u[1], qd1 = u[2], qd2 = u[3], qd3 = s->qd3;
    const double MF = s->MF, E_bar = s->E_bar;
    double *y = s->y;
    hf_terms m;
    hf_law L;
    double F[6], det, V1, V2, rx, ry, Vd1, Vd2, vx, vy, margin, V3, MVd1, MVd2, VMdV, Vd3;
    double tau[3], dist;
    int status;
    arm_terms(&s->arm, q1, q2, qd1, qd2, &m);
    vx = m.J11 * qd1 + m.J12 * qd2;
    vy = m.J21 * qd1 + m.J22 * qd2;
    status = field_value(s, m.x, m.y, F);
    if (status) return status;
    det = m.J11 * m.J22 - m.J12 * m.J21;
    if (fabs(det) < 1e-9) return HF_JACOBIAN_SINGULAR;
    V1 = (m.J22 * F[0] - m.J12 * F[1]) / det;
    V2 = (-m.J21 * F[0] + m.J11 * F[1]) / det;
    rx = F[2] * vx + F[3] * vy - (m.Jd11 * V1 + m.Jd12 * V2);
    ry = F[4] * vx + F[5] * vy - (m.Jd21 * V1 + m.Jd22 * V2);
    Vd1 = (m.J22 * rx - m.J12 * ry) / det;
    Vd2 = (-m.J21 * rx + m.J11 * ry) / det;
    L.P1 = m.M11 * V1 + m.M12 * V2;
    L.P2 = m.M12 * V1 + m.M22 * V2;
    margin = E_bar - 0.5 * (V1 * L.P1 + V2 * L.P2);
    s->margin = margin;
    if (margin < s->min_margin) s->min_margin = margin;
    if (margin <= 0.0) return HF_EBAR_BELOW_FIELD;
    V3 = sqrt(2.0 * margin / MF);
    MVd1 = m.M11 * Vd1 + m.M12 * Vd2;
    MVd2 = m.M12 * Vd1 + m.M22 * Vd2;
    VMdV = 2.0 * m.h * qd2 * V1 * (V1 + V2);
    Vd3 = -(2.0 * (V1 * MVd1 + V2 * MVd2) + VMdV) / (2.0 * MF * V3);
    L.w1 = MVd1 + m.h * qd2 * V1 + m.h * (qd1 + qd2) * V2;
    L.w2 = MVd2 - m.h * qd1 * V1;
    L.w3 = MF * Vd3;
    L.P3 = MF * V3;
    L.p1 = m.M11 * qd1 + m.M12 * qd2;
    L.p2 = m.M12 * qd1 + m.M22 * qd2;
    L.p3 = MF * qd3;
    L.k = 0.5 / E_bar;
    L.gam = s->gamma;
    law_apply(&L, qd1, qd2, qd3, tau);
    if (s->midpoint) {
        const double half = 0.5 * s->h;
        const double r1 = tau[0] - (m.h * qd2 * qd1 + m.h * (qd1 + qd2) * qd2);
        const double r2 = tau[1] + m.h * qd1 * qd1;
        const double dm = m.M11 * m.M22 - m.M12 * m.M12;
        const double a1 = (m.M22 * r1 - m.M12 * r2) / dm;
        const double a2 = (-m.M12 * r1 + m.M11 * r2) / dm;
        law_apply(&L, qd1 + half * a1, qd2 + half * a2, qd3 + half * tau[2] / MF, tau);
    }
    dist = hypot(m.x - s->centre[0], m.y - s->centre[1]) - s->radius;
    tau[0] += m.g1;
    tau[1] += m.g2;
    if (!(isfinite(tau[0]) && isfinite(tau[1]) && isfinite(tau[2]))) return HF_NONFINITE;
    s->tau3 = tau[2];
    y[0] = tau[0];
    y[1] = tau[1];
    y[2] = qd3;
    y[3] = 0.5 * MF * qd3 * qd3;
    y[4] = dist;
    return HF_OK;
}

int hf_pvfc_advance(hf_pvfc *s)
{
    s->qd3 += s->step * s->tau3 / s->MF;
    return HF_OK;
}

/* ------------------------------------------------------------------ PassivityMonitor */

int hf_passive_output(hf_passive *s)
{
    const double *u = s->u;
    const double x = u[0], yy = u[1], vx = u[2], vy = u[3], xc = u[4], yc = u[5], S = u[6];
    const double ex = x - xc, ey = yy - yc;
    const double kin_d = 0.5 * (s->Md[0] * vx * vx + s->Md[1] * vy * vy);
    double kin, E, storage, work;
    double *y = s->y;
    if (s->plant) {
        const double Em = u[9] - kin_d;
        kin = u[9];
        if (Em < s->min_Em) s->min_Em = Em;
    } else {
        kin = kin_d;
    }
    E = kin + 0.5 * (s->Kd[0] * ex * ex + s->Kd[1] * ey * ey);
    storage = E + S;
    if (!s->has_E0) {
        s->has_E0 = 1;
        s->E0 = E;
        s->S0 = S;
    }
    s->storage = storage;
    if (storage > s->max_storage) s->max_storage = storage;
    if (S < s->min_S) s->min_S = S;
    stats_add(&s->stats, u[7], u[8], vx, vy);
    work = storage - (s->E0 + s->S0) + s->stats.energy;
    s->work_m = work;
    if (work > s->max_work_m) s->max_work_m = work;
    y[0] = E;
    y[1] = storage;
    y[2] = s->stats.energy;
    y[3] = work;
    return HF_OK;
}

/* ------------------------------------------------------------------ AugmentedEnergyMonitor */

int hf_augm_output(hf_augm *s)
{
    const double *u = s->u;
    const double K = u[0] + u[1];
    double dev, env = 0.0, bal;
    if (!s->has_K0) {
        s->has_K0 = 1;
        s->K0 = K;
    }
    if (K > s->K_max) s->K_max = K;
    dev = fabs(K - s->K0);
    if (dev > s->max_dev) s->max_dev = dev;
    if (s->contact) {
        stats_add(&s->stats, u[2], u[3], u[4], u[5]);
        env = s->stats.energy;
    }
    bal = fabs(K - s->K0 + env);
    if (bal > s->max_balance) s->max_balance = bal;
    s->y[0] = K;
    s->y[1] = env;
    return HF_OK;
}

/* ------------------------------------------------------------------ ImpedanceReference */

int hf_impref_output(hf_impref *s)
{
    const double *u = s->u;
    double ex, ey, e2;
    if (!s->started) {
        s->ref[0] = u[0];
        s->ref[1] = u[1];
        s->ref[2] = u[2];
        s->ref[3] = u[3];
        s->started = 1;
    }
    ex = u[0] - s->ref[0];
    ey = u[1] - s->ref[1];
    e2 = ex * ex + ey * ey;
    s->sum_sq += e2;
    s->n += 1;
    if (e2 > s->max_e2) s->max_e2 = e2;
    s->y[0] = s->ref[0];
    s->y[1] = s->ref[1];
    s->y[2] = ex;
    s->y[3] = ey;
    return HF_OK;
}

int hf_impref_advance(hf_impref *s)
{
    const double fe[2] = {s->u[4], s->u[5]};
    const double c[2] = {s->u[6], s->u[7]};
    ref_step((const double (*)[8])s->ref_step, s->ref, c, fe);
    return HF_OK;
}

/* ------------------------------------------------------------------ the FMU stepper's kernels */

/*
 * The step functions above in the signature of the FMU stepper's kernels
 * (hf_kernel_t in hfcosim/fmu/_stepper.c): kernel(context, u, y, t, h) with context an
 * hf_fused.  They do what the component's Python method does around its compiled call:
 * the output writes the time into the struct of Ramp2D and PIC/RPIC/PRIC (member t)
 * and counts the outputs (a monitor's grid index); the advance writes the step of
 * PIC/RPIC/PRIC and PVFC (member step).  u and y are the component's arrays, which the
 * struct points at already (CompiledStep._repoint keeps them so): they are not used.
 */
int hf_fused_output(void *context, const double *u, double *y, double t, double h)
{
    hf_fused *f = (hf_fused *)context;
    int status;
    (void)u;
    (void)y;
    (void)h;
    switch (f->kind) {
    case HF_KIND_IMP: status = hf_imp_output((hf_imp *)f->state); break;
    case HF_KIND_RAMP:
        ((hf_ramp *)f->state)->t = t;
        status = hf_ramp_output((hf_ramp *)f->state);
        break;
    case HF_KIND_CONTACT: status = hf_contact_output((hf_contact *)f->state); break;
    case HF_KIND_PIC:
        ((hf_pic *)f->state)->t = t;
        status = hf_pic_output((hf_pic *)f->state);
        break;
    case HF_KIND_PVFC: status = hf_pvfc_output((hf_pvfc *)f->state); break;
    case HF_KIND_PASSIVE: status = hf_passive_output((hf_passive *)f->state); break;
    case HF_KIND_AUGM: status = hf_augm_output((hf_augm *)f->state); break;
    case HF_KIND_IMPREF: status = hf_impref_output((hf_impref *)f->state); break;
    default: return HF_UNKNOWN_KIND;
    }
    if (status == HF_OK) f->outputs += 1;
    return status;
}

int hf_fused_advance(void *context, const double *u, double *y, double t, double h)
{
    hf_fused *f = (hf_fused *)context;
    (void)u;
    (void)y;
    (void)t;
    switch (f->kind) {
    case HF_KIND_PIC:
        ((hf_pic *)f->state)->step = h;
        return hf_pic_advance((hf_pic *)f->state);
    case HF_KIND_PVFC:
        ((hf_pvfc *)f->state)->step = h;
        return hf_pvfc_advance((hf_pvfc *)f->state);
    case HF_KIND_IMPREF: return hf_impref_advance((hf_impref *)f->state);
    default: return HF_UNKNOWN_KIND;
    }
}
