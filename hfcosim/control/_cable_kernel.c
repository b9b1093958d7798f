/*
 * Compiled hot path of hfcosim.control.cable_pvfc.CablePVFCController.step (thesis 5.3).
 *
 * One control step of the cable PVFC: the controller's arm terms (TwoLinkArm.terms), the
 * joint-space circle field (CircleField.joint_field), the affine torque parts tau_G,
 * tau_R (torque_parts, with the midpoint sampling correction), the structure matrix
 * (CableArm.structure_rows), (A A^T)^-1 (pinv_rows), the closed-form tensions, the gamma
 * intervals of rules a, b, c (gamma_intervals), choose_gamma, the flagged (saturated)
 * branch, saturate and violation.  Every expression is evaluated in the order the Python
 * reference evaluates it, so the results agree to rounding (the only libm functions are
 * sqrt, exp, sin, cos and hypot).
 *
 * Below it, the step of hfcosim.control.cable_baselines.CableComputedTorqueController
 * (hf_ct_step: computed torque on the same arm terms and field, and the tension QP
 * hf_tension_qp by exact active-set methods, or the clipped closed form).
 *
 * Plain C99, no global state: the parameters are a struct filled once at setup, the step
 * reads the state and writes its results into a struct (hf_cable_out below).
 * Build: cc -std=c99 -O2 -fPIC -shared -Wall -Wextra -Werror -o k.so _cable_kernel.c -lm
 */

#include <math.h>
#include <stddef.h>
#include <string.h>

#define HF_MAX_CABLES 16

/* status codes (the Python wrapper maps them to exceptions) */
#define HF_OK 0
#define HF_FIELD_AT_CENTRE 1   /* "the velocity field is undefined at the circle centre" */
#define HF_JACOBIAN_SINGULAR 2 /* "arm Jacobian singular" */
#define HF_EBAR_BELOW_FIELD 3  /* margin E_bar - 1/2 V^T M V <= 0 */
#define HF_RANK_LOST 4         /* det A A^T zero to rounding */
#define HF_NONFINITE 5         /* a commanded tension is not finite */
#define HF_BAD_SIZE 6          /* n outside [3, HF_MAX_CABLES] */

/* gamma rules */
#define HF_RULE_FIXED 0
#define HF_RULE_A 1
#define HF_RULE_B 2
#define HF_RULE_C 3

#define HF_ROUNDING_TOLERANCE_N 1e-9
#define HF_EMPTY (-1.0)

typedef struct {
    /* the controller's arm model */
    double m1, m2, L1, L2, lc1, lc2, I1, I2, gravity;
    /* the task field */
    double centre_x, centre_y, radius, sigma, speed, normal_gain;
    int direction;
    /* cables */
    int n, nv;
    int from_body[HF_MAX_CABLES], to_body[HF_MAX_CABLES];
    double from_x[HF_MAX_CABLES], from_y[HF_MAX_CABLES];
    double to_x[HF_MAX_CABLES], to_y[HF_MAX_CABLES];
    /* tension box */
    double T_min[HF_MAX_CABLES], T_max[HF_MAX_CABLES], T0[HF_MAX_CABLES], r;
    /* gamma */
    double gamma_min, gamma_max, gamma_nominal;
    int rule;
    /* law */
    double E_bar, mf, h;
    int midpoint;
} hf_cable_params;

/*
 * The results of one step, written by hf_cable_step (n cables, nv = n - 2: the first n
 * elements of T and the first nv of tau_v are used).  tau1 ... contour_error are the
 * controller's outputs after T1 ... Tn, in its port order.  Mirrored member by member by
 * hfcosim.control._kernel.Outputs; hf_cable_out_field lists the members with their
 * offsets and sizes so that the mirror is checked against this declaration.
 */
typedef struct {
    double T[HF_MAX_CABLES];  /* commanded tensions, N */
    double tau1, tau2;        /* requested joint torque incl. gravity, N m */
    double gamma;             /* applied gamma */
    double gamma_lo, gamma_hi;  /* interval of the active rule (HF_EMPTY, HF_EMPTY if empty) */
    double gamma_a_lo, gamma_a_hi, gamma_b_lo, gamma_b_hi, gamma_c_lo, gamma_c_hi;
    double saturated;         /* 1 on a flagged step, else 0 */
    double tension_violation; /* largest violation of the box, N */
    double virtual_energy;    /* 1/2 m_f qdv^T qdv, J */
    double contour_error;     /* signed distance from the circle, m */
    double x, y;              /* end effector, m */
    double margin;            /* E_bar - 1/2 V^T M V, J (also on HF_EBAR_BELOW_FIELD) */
    int rule_empty[3];        /* rules a, b, c: 1 if the interval is empty */
    int active_rule;          /* 0 a, 1 b, 2 c */
    double rank_det;          /* det A A^T on HF_RANK_LOST, else 0 */
    double tau_v[HF_MAX_CABLES];  /* virtual torques */
} hf_cable_out;

/* One member of a struct: its name, byte offset and size (for the layout check). */
typedef struct {
    const char *name;
    int offset, size;
} hf_field;

#define HF_MEMBER(type, m) {#m, (int)offsetof(type, m), (int)sizeof(((type *)0)->m)}

static const hf_field hf_out_fields[] = {
    HF_MEMBER(hf_cable_out, T), HF_MEMBER(hf_cable_out, tau1), HF_MEMBER(hf_cable_out, tau2),
    HF_MEMBER(hf_cable_out, gamma), HF_MEMBER(hf_cable_out, gamma_lo),
    HF_MEMBER(hf_cable_out, gamma_hi), HF_MEMBER(hf_cable_out, gamma_a_lo),
    HF_MEMBER(hf_cable_out, gamma_a_hi), HF_MEMBER(hf_cable_out, gamma_b_lo),
    HF_MEMBER(hf_cable_out, gamma_b_hi), HF_MEMBER(hf_cable_out, gamma_c_lo),
    HF_MEMBER(hf_cable_out, gamma_c_hi), HF_MEMBER(hf_cable_out, saturated),
    HF_MEMBER(hf_cable_out, tension_violation), HF_MEMBER(hf_cable_out, virtual_energy),
    HF_MEMBER(hf_cable_out, contour_error), HF_MEMBER(hf_cable_out, x),
    HF_MEMBER(hf_cable_out, y), HF_MEMBER(hf_cable_out, margin),
    HF_MEMBER(hf_cable_out, rule_empty), HF_MEMBER(hf_cable_out, active_rule),
    HF_MEMBER(hf_cable_out, rank_det), HF_MEMBER(hf_cable_out, tau_v),
};

static const hf_field hf_params_fields[] = {
    HF_MEMBER(hf_cable_params, m1), HF_MEMBER(hf_cable_params, m2),
    HF_MEMBER(hf_cable_params, L1), HF_MEMBER(hf_cable_params, L2),
    HF_MEMBER(hf_cable_params, lc1), HF_MEMBER(hf_cable_params, lc2),
    HF_MEMBER(hf_cable_params, I1), HF_MEMBER(hf_cable_params, I2),
    HF_MEMBER(hf_cable_params, gravity), HF_MEMBER(hf_cable_params, centre_x),
    HF_MEMBER(hf_cable_params, centre_y), HF_MEMBER(hf_cable_params, radius),
    HF_MEMBER(hf_cable_params, sigma), HF_MEMBER(hf_cable_params, speed),
    HF_MEMBER(hf_cable_params, normal_gain), HF_MEMBER(hf_cable_params, direction),
    HF_MEMBER(hf_cable_params, n), HF_MEMBER(hf_cable_params, nv),
    HF_MEMBER(hf_cable_params, from_body), HF_MEMBER(hf_cable_params, to_body),
    HF_MEMBER(hf_cable_params, from_x), HF_MEMBER(hf_cable_params, from_y),
    HF_MEMBER(hf_cable_params, to_x), HF_MEMBER(hf_cable_params, to_y),
    HF_MEMBER(hf_cable_params, T_min), HF_MEMBER(hf_cable_params, T_max),
    HF_MEMBER(hf_cable_params, T0), HF_MEMBER(hf_cable_params, r),
    HF_MEMBER(hf_cable_params, gamma_min), HF_MEMBER(hf_cable_params, gamma_max),
    HF_MEMBER(hf_cable_params, gamma_nominal), HF_MEMBER(hf_cable_params, rule),
    HF_MEMBER(hf_cable_params, E_bar), HF_MEMBER(hf_cable_params, mf),
    HF_MEMBER(hf_cable_params, h), HF_MEMBER(hf_cable_params, midpoint),
};

/*
 * Member i of the struct `which` (0: hf_cable_params, 1: hf_cable_out): its name, with
 * its byte offset and size in *offset and *size; NULL past the last member.
 */
const char *hf_cable_field(int which, int i, int *offset, int *size)
{
    const hf_field *fields = which == 0 ? hf_params_fields : hf_out_fields;
    const int count = which == 0 ? (int)(sizeof hf_params_fields / sizeof hf_params_fields[0])
                                 : (int)(sizeof hf_out_fields / sizeof hf_out_fields[0]);
    if (i < 0 || i >= count) return 0;
    *offset = fields[i].offset;
    *size = fields[i].size;
    return fields[i].name;
}

int hf_cable_out_size(void) { return (int)sizeof(hf_cable_out); }

int hf_cable_params_size(void) { return (int)sizeof(hf_cable_params); }

int hf_cable_max_cables(void) { return HF_MAX_CABLES; }

/* The controller's arm terms (TwoLinkArm.terms) and the angles' sines and cosines. */
typedef struct {
    double M11, M12, M22, h, g1, g2, x, y, J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22;
    double c1, s1, c12, s12;
} hf_arm_terms;

static void apply(const hf_cable_params *p, const double *qdv, double u1, double u2,
                  const double *uv, double P1, double P2, double Pv, double w1, double w2,
                  double wv, double p1, double p2, double k, double *tG, double *tR)
{
    int j, nv = p->nv;
    double suv = 0.0, dot = 0.0, Pu, wu, pu, a, c;
    for (j = 0; j < nv; ++j) suv += uv[j];
    for (j = 0; j < nv; ++j) dot += qdv[j] * uv[j];
    Pu = P1 * u1 + P2 * u2 + Pv * suv;
    wu = w1 * u1 + w2 * u2 + wv * suv;
    pu = p1 * u1 + p2 * u2 + p->mf * dot;
    a = k * Pu;
    c = k * wu;
    tG[0] = a * w1 - c * P1;
    tG[1] = a * w2 - c * P2;
    tR[0] = pu * P1 - Pu * p1;
    tR[1] = pu * P2 - Pu * p2;
    for (j = 0; j < nv; ++j) {
        tG[2 + j] = a * wv - c * Pv;
        tR[2 + j] = pu * Pv - Pu * p->mf * qdv[j];
    }
}

static int clip(double lo, double hi, double gmin, double gmax, double *olo, double *ohi)
{
    if (gmin > lo) lo = gmin;
    if (gmax < hi) hi = gmax;
    if (lo <= hi) {
        *olo = lo;
        *ohi = hi;
        return 1;
    }
    *olo = HF_EMPTY;
    *ohi = HF_EMPTY;
    return 0;
}


/* ---- TwoLinkArm.terms ---- */
static void arm_terms(const hf_cable_params *p, double q1, double q2, double qd1, double qd2,
                      hf_arm_terms *t)
{
    const double m2 = p->m2, L1 = p->L1, L2 = p->L2, lc2 = p->lc2;
    const double c1 = cos(q1), s1 = sin(q1), c2 = cos(q2), s2 = sin(q2);
    const double c12 = cos(q1 + q2), s12 = sin(q1 + q2);
    const double am = m2 * L1 * lc2;
    const double grav = p->gravity;
    const double w12 = qd1 + qd2;

    t->c1 = c1;
    t->s1 = s1;
    t->c12 = c12;
    t->s12 = s12;
    t->M22 = m2 * lc2 * lc2 + p->I2;
    t->M12 = t->M22 + am * c2;
    t->M11 = p->m1 * (p->lc1 * p->lc1) + p->I1 + m2 * L1 * L1 + t->M22 + 2.0 * am * c2;
    t->h = -am * s2;
    t->g2 = m2 * lc2 * grav * c12;
    t->g1 = (p->m1 * p->lc1 + m2 * L1) * grav * c1 + t->g2;
    t->x = L1 * c1 + L2 * c12;
    t->y = L1 * s1 + L2 * s12;
    t->J12 = -L2 * s12;
    t->J22 = L2 * c12;
    t->J11 = -L1 * s1 + t->J12;
    t->J21 = L1 * c1 + t->J22;
    t->Jd12 = -L2 * c12 * w12;
    t->Jd22 = -L2 * s12 * w12;
    t->Jd11 = -L1 * c1 * qd1 + t->Jd12;
    t->Jd21 = -L1 * s1 * qd1 + t->Jd22;
}

/*
 * ---- CircleField.value_and_jacobian and CircleField.joint_field ----
 * V = (V1, V2, Vd1, Vd2): the joint-space field (rad/s) and its time derivative.
 */
static int joint_field(const hf_cable_params *p, const hf_arm_terms *t, double qd1, double qd2,
                       double V[4])
{
    const double J11 = t->J11, J12 = t->J12, J21 = t->J21, J22 = t->J22;
    const double vx = J11 * qd1 + J12 * qd2, vy = J21 * qd1 + J22 * qd2;
    const double ex = t->x - p->centre_x, ey = t->y - p->centre_y;
    const double r = sqrt(ex * ex + ey * ey);
    if (r < 1e-9) return HF_FIELD_AT_CENTRE;
    const double nx = ex / r, ny = ey / r;
    const double s = (double)p->direction;
    const double tx = s * ny, ty = -s * nx;
    const double d = r - p->radius;
    const double inv_s2 = 1.0 / (p->sigma * p->sigma);
    const double P = exp(-d * d * inv_s2);
    const double lam = p->normal_gain, v0 = p->speed;
    const double aw = -2.0 * lam * d * inv_s2;
    const double bx = aw * nx + tx, by = aw * ny + ty;
    const double Vx = v0 * P * bx, Vy = v0 * P * by;
    const double gP = -2.0 * d * inv_s2 * P;
    const double ga = -2.0 * lam * inv_s2;
    const double n11 = (1.0 - nx * nx) / r, n12 = -nx * ny / r, n22 = (1.0 - ny * ny) / r;
    const double t11 = s * n12, t12 = s * n22, t21 = -s * n11, t22 = -s * n12;
    const double b11 = nx * ga * nx + aw * n11 + t11;
    const double b12 = nx * ga * ny + aw * n12 + t12;
    const double b21 = ny * ga * nx + aw * n12 + t21;
    const double b22 = ny * ga * ny + aw * n22 + t22;
    const double A11 = v0 * (bx * gP * nx + P * b11);
    const double A12 = v0 * (bx * gP * ny + P * b12);
    const double A21 = v0 * (by * gP * nx + P * b21);
    const double A22 = v0 * (by * gP * ny + P * b22);

    const double det = J11 * J22 - J12 * J21;
    if (fabs(det) < 1e-9) return HF_JACOBIAN_SINGULAR;
    const double V1 = (J22 * Vx - J12 * Vy) / det;
    const double V2 = (-J21 * Vx + J11 * Vy) / det;
    const double rx = A11 * vx + A12 * vy - (t->Jd11 * V1 + t->Jd12 * V2);
    const double ry = A21 * vx + A22 * vy - (t->Jd21 * V1 + t->Jd22 * V2);
    V[0] = V1;
    V[1] = V2;
    V[2] = (J22 * rx - J12 * ry) / det;
    V[3] = (-J21 * rx + J11 * ry) / det;
    return HF_OK;
}

/*
 * ---- CablePVFCController.torque_parts ----
 * The affine parts tG, tR of the augmented torque (n elements: real joints, then virtual)
 * with the midpoint sampling correction; *margin = E_bar - 1/2 V^T M V.
 */
static int torque_parts(const hf_cable_params *p, const hf_arm_terms *t, const double V[4],
                        double qd1, double qd2, const double *qdv, double gamma_pred,
                        double *tG, double *tR, double *margin)
{
    const int nv = p->nv;
    int j;
    const double M11 = t->M11, M12 = t->M12, M22 = t->M22, hc = t->h;
    const double V1 = V[0], V2 = V[1], Vd1 = V[2], Vd2 = V[3];
    const double mf = p->mf, E_bar = p->E_bar;
    const double nvmf = (double)nv * mf;
    const double P1 = M11 * V1 + M12 * V2;
    const double P2 = M12 * V1 + M22 * V2;
    double uv[HF_MAX_CABLES];

    *margin = E_bar - 0.5 * (V1 * P1 + V2 * P2);
    if (*margin <= 0.0) return HF_EBAR_BELOW_FIELD;
    const double rho = sqrt(2.0 * *margin / nvmf);
    const double MVd1 = M11 * Vd1 + M12 * Vd2;
    const double MVd2 = M12 * Vd1 + M22 * Vd2;
    const double dK = V1 * MVd1 + V2 * MVd2 + hc * qd2 * V1 * (V1 + V2);
    const double rho_dot = -dK / (nvmf * rho);
    const double w1 = MVd1 + hc * qd2 * V1 + hc * (qd1 + qd2) * V2;
    const double w2 = MVd2 - hc * qd1 * V1;
    const double wv = mf * rho_dot;
    const double Pv = mf * rho;
    const double p1 = M11 * qd1 + M12 * qd2;
    const double p2 = M12 * qd1 + M22 * qd2;
    const double k = 0.5 / E_bar;

    apply(p, qdv, qd1, qd2, qdv, P1, P2, Pv, w1, w2, wv, p1, p2, k, tG, tR);
    if (p->midpoint) {
        const double gam = gamma_pred;
        const double half = 0.5 * p->h;
        const double r1 = tG[0] + gam * tR[0] - (hc * qd2 * qd1 + hc * (qd1 + qd2) * qd2);
        const double r2 = tG[1] + gam * tR[1] + hc * qd1 * qd1;
        const double detM = M11 * M22 - M12 * M12;
        const double a1 = (M22 * r1 - M12 * r2) / detM;
        const double a2 = (-M12 * r1 + M11 * r2) / detM;
        for (j = 0; j < nv; ++j) uv[j] = qdv[j] + half * (tG[2 + j] + gam * tR[2 + j]) / mf;
        apply(p, qdv, qd1 + half * a1, qd2 + half * a2, uv, P1, P2, Pv, w1, w2, wv, p1, p2,
              k, tG, tR);
    }
    return HF_OK;
}

/* ---- CableArm.structure_rows: the two rows of A(q), one element per cable ---- */
static void structure_rows(const hf_cable_params *p, const hf_arm_terms *t, double *row1,
                           double *row2)
{
    const double c1 = t->c1, s1 = t->s1, c12 = t->c12, s12 = t->s12;
    const double exl = p->L1 * c1, eyl = p->L1 * s1;
    int i;

    for (i = 0; i < p->n; ++i) {
        double pax, pay, d1ax, d1ay, d2ax, d2ay, pbx, pby, d1bx, d1by, d2bx, d2by;
        double ax = p->from_x[i], ay = p->from_y[i], bxp = p->to_x[i], byp = p->to_y[i];
        if (p->from_body[i] == 0) {
            pax = ax;
            pay = ay;
            d1ax = d1ay = d2ax = d2ay = 0.0;
        } else {
            pax = c1 * ax - s1 * ay;
            pay = s1 * ax + c1 * ay;
            d1ax = -pay;
            d1ay = pax;
            d2ax = 0.0;
            d2ay = 0.0;
        }
        if (p->to_body[i] == 1) {
            pbx = c1 * bxp - s1 * byp;
            pby = s1 * bxp + c1 * byp;
            d1bx = -pby;
            d1by = pbx;
            d2bx = 0.0;
            d2by = 0.0;
        } else {
            double rxx = c12 * bxp - s12 * byp, ryy = s12 * bxp + c12 * byp;
            pbx = exl + rxx;
            pby = eyl + ryy;
            d1bx = -pby;
            d1by = pbx;
            d2bx = -ryy;
            d2by = rxx;
        }
        {
            double dx = pbx - pax, dy = pby - pay;
            double length = hypot(dx, dy);
            double ux = dx / length, uy = dy / length;
            row1[i] = -(ux * (d1bx - d1ax) + uy * (d1by - d1ay));
            row2[i] = -(ux * (d2bx - d2ax) + uy * (d2by - d2ay));
        }
    }
}

/*
 * ---- pinv_rows and the closed-form tensions, affine in gamma ----
 * T(gamma) = TG + gamma tRt; *det_out = det A A^T when it is zero to rounding.
 */
static int affine_tensions(const hf_cable_params *p, const double *row1, const double *row2,
                           const double *tG, const double *tR, double g1, double g2,
                           double *TG, double *tRt, double *det_out)
{
    const int n = p->n;
    int i;
    double a11 = 0.0, a12 = 0.0, a22 = 0.0;

    for (i = 0; i < n; ++i) {
        a11 += row1[i] * row1[i];
        a12 += row1[i] * row2[i];
        a22 += row2[i] * row2[i];
    }
    const double detA = a11 * a22 - a12 * a12;
    const double tr = a11 + a22;
    if (!(detA > 1e-18 * (tr * tr))) {
        *det_out = detA;
        return HF_RANK_LOST;
    }
    const double inv = 1.0 / detA;
    const double s11 = a22 * inv, sx = -a12 * inv, s22 = a11 * inv;
    double e1 = tG[0] + g1, e2 = tG[1] + g2;
    for (i = 0; i < n; ++i) {
        e1 -= row1[i] * p->T0[i];
        e2 -= row2[i] * p->T0[i];
    }
    const double y1 = s11 * e1 + sx * e2, y2 = sx * e1 + s22 * e2;
    const double z1 = s11 * tR[0] + sx * tR[1], z2 = sx * tR[0] + s22 * tR[1];
    for (i = 0; i < n; ++i) {
        TG[i] = p->T0[i] + row1[i] * y1 + row2[i] * y2;
        tRt[i] = row1[i] * z1 + row2[i] * z2;
    }
    return HF_OK;
}

/* ---- gamma_intervals: rules a, b, c (lo, hi; ok 0 when empty) ---- */
static void gamma_intervals(const hf_cable_params *p, const double *TG, const double *tRt,
                            double lo[3], double hi[3], int ok[3])
{
    const double gmin = p->gamma_min, gmax = p->gamma_max, rr = p->r;
    double ww = 0.0, wvv = 0.0, vv = 0.0, lo_c = gmin, hi_c = gmax;
    int i;

    for (i = 0; i < p->n; ++i) {
        const double tg = TG[i], trr = tRt[i], tmin = p->T_min[i], tmax = p->T_max[i];
        const double v = p->T0[i] - tg;
        double a, b;
        ww += trr * trr;
        wvv += trr * v;
        vv += v * v;
        if (trr > 0.0) {
            a = (tmin - tg) / trr;
            b = (tmax - tg) / trr;
        } else if (trr < 0.0) {
            a = (tmax - tg) / trr;
            b = (tmin - tg) / trr;
        } else {
            if (tg < tmin - HF_ROUNDING_TOLERANCE_N || tg > tmax + HF_ROUNDING_TOLERANCE_N) {
                lo_c = 1.0;
                hi_c = 0.0;
            }
            continue;
        }
        if (a > lo_c) lo_c = a;
        if (b < hi_c) hi_c = b;
    }
    if (ww > 0.0) {
        const double nw = sqrt(ww), nvv = sqrt(vv);
        const double disc = wvv * wvv - ww * (vv - rr * rr);
        ok[0] = clip((nvv - rr) / nw, (nvv + rr) / nw, gmin, gmax, &lo[0], &hi[0]);
        if (disc >= 0.0) {
            const double root = sqrt(disc);
            ok[1] = clip((wvv - root) / ww, (wvv + root) / ww, gmin, gmax, &lo[1], &hi[1]);
        } else {
            ok[1] = 0;
            lo[1] = hi[1] = HF_EMPTY;
        }
    } else {
        if (vv <= rr * rr) {
            ok[0] = clip(gmin, gmax, gmin, gmax, &lo[0], &hi[0]);
        } else {
            ok[0] = 0;
            lo[0] = hi[0] = HF_EMPTY;
        }
        ok[1] = ok[0];
        lo[1] = lo[0];
        hi[1] = hi[0];
    }
    ok[2] = clip(lo_c, hi_c, gmin, gmax, &lo[2], &hi[2]);
}

/*
 * ---- choose_gamma, the flagged step and saturate ----
 * Writes T = TG + gamma tRt (saturated to the box on a flagged step); returns gamma.
 */
static double apply_gamma(const hf_cable_params *p, const double *TG, const double *tRt,
                          const double lo[3], const double hi[3], const int ok[3], int active,
                          double *T, int *saturated)
{
    const int n = p->n;
    const double nominal = p->gamma_nominal;
    double gamma;
    int i;

    *saturated = 0;
    if (p->rule == HF_RULE_FIXED) {
        gamma = nominal;
    } else if (ok[active]) {
        const double l = lo[active], u = hi[active];
        gamma = nominal < l ? l : nominal > u ? u : nominal;
    } else {
        double sw = 0.0, sv = 0.0;
        for (i = 0; i < n; ++i) sw += tRt[i] * tRt[i];
        for (i = 0; i < n; ++i) sv += tRt[i] * (p->T0[i] - TG[i]);
        gamma = sw > 0 ? sv / sw : nominal;
        if (p->gamma_min > gamma) gamma = p->gamma_min;
        if (p->gamma_max < gamma) gamma = p->gamma_max;
        *saturated = 1;
    }
    for (i = 0; i < n; ++i) T[i] = TG[i] + gamma * tRt[i];
    if (*saturated) {
        for (i = 0; i < n; ++i) {
            if (T[i] < p->T_min[i]) T[i] = p->T_min[i];
            else if (T[i] > p->T_max[i]) T[i] = p->T_max[i];
        }
    }
    return gamma;
}

/* ---- violation: the largest one (N); rounding-size ones are put back on the limit ---- */
static double violation(const hf_cable_params *p, double *T)
{
    double worst = 0.0;
    int i;

    for (i = 0; i < p->n; ++i) {
        const double t = T[i], tmin = p->T_min[i], tmax = p->T_max[i];
        if (t < tmin) {
            if (tmin - t <= HF_ROUNDING_TOLERANCE_N) T[i] = tmin;
            else if (tmin - t > worst) worst = tmin - t;
        } else if (t > tmax) {
            if (t - tmax <= HF_ROUNDING_TOLERANCE_N) T[i] = tmax;
            else if (t - tmax > worst) worst = t - tmax;
        }
    }
    return worst;
}

int hf_cable_step(const hf_cable_params *p, double q1, double q2, double qd1, double qd2,
                  const double *qdv, double gamma_pred, hf_cable_out *out)
{
    const int n = p->n, nv = p->nv;
    int i, j, status, saturated;
    hf_arm_terms t;
    double V[4], tG[HF_MAX_CABLES], tR[HF_MAX_CABLES], TG[HF_MAX_CABLES], tRt[HF_MAX_CABLES];
    double row1[HF_MAX_CABLES], row2[HF_MAX_CABLES], lo[3], hi[3], gamma, e = 0.0;
    int ok[3];

    if (n < 3 || n > HF_MAX_CABLES || nv != n - 2) return HF_BAD_SIZE;
    out->rank_det = 0.0;
    arm_terms(p, q1, q2, qd1, qd2, &t);
    out->x = t.x;
    out->y = t.y;
    status = joint_field(p, &t, qd1, qd2, V);
    if (status != HF_OK) return status;
    status = torque_parts(p, &t, V, qd1, qd2, qdv, gamma_pred, tG, tR, &out->margin);
    if (status != HF_OK) return status;
    structure_rows(p, &t, row1, row2);
    status = affine_tensions(p, row1, row2, tG, tR, t.g1, t.g2, TG, tRt, &out->rank_det);
    if (status != HF_OK) return status;
    gamma_intervals(p, TG, tRt, lo, hi, ok);

    const int active = p->rule == HF_RULE_FIXED ? 2 : p->rule - 1;
    gamma = apply_gamma(p, TG, tRt, lo, hi, ok, active, out->T, &saturated);
    out->tension_violation = violation(p, out->T);
    out->tau1 = tG[0] + gamma * tR[0] + t.g1;
    out->tau2 = tG[1] + gamma * tR[1] + t.g2;
    out->gamma = gamma;
    out->gamma_lo = lo[active];
    out->gamma_hi = hi[active];
    out->gamma_a_lo = lo[0];
    out->gamma_a_hi = hi[0];
    out->gamma_b_lo = lo[1];
    out->gamma_b_hi = hi[1];
    out->gamma_c_lo = lo[2];
    out->gamma_c_hi = hi[2];
    for (j = 0; j < 3; ++j) out->rule_empty[j] = !ok[j];
    out->saturated = saturated ? 1.0 : 0.0;
    for (j = 0; j < nv; ++j) e += qdv[j] * qdv[j];
    out->virtual_energy = 0.5 * p->mf * e;
    out->contour_error = hypot(t.x - p->centre_x, t.y - p->centre_y) - p->radius;
    out->active_rule = active;
    for (j = 0; j < nv; ++j) out->tau_v[j] = tG[2 + j] + gamma * tR[2 + j];
    for (i = 0; i < n; ++i)
        if (!isfinite(out->T[i])) return HF_NONFINITE;
    return HF_OK;
}

/*
 * ---- The whole step of the controller, for the FMU stepper (hfcosim.fmu.stepper) ----
 *
 * hf_cable_fused holds what CablePVFCController keeps between steps on its compiled path
 * (virtual velocities, the gamma of the previous step, the accounting of _account and the
 * first step's intervals), so that hf_cable_fused_output / hf_cable_fused_advance do what
 * its output() / advance() do, in the stepper's kernel signature
 * int kernel(void *context, const double *u, double *y, double t, double h).
 * Mirrored by hfcosim.control._kernel.Fused (member by member, hf_cable_field(2, ...)).
 */
#define HF_KINETIC_ABOVE_EBAR 7 /* the initial kinetic energy exceeds E_bar */

typedef struct {
    const hf_cable_params *params;
    hf_cable_out out;              /* the last step */
    hf_cable_out first;            /* the first step (its intervals: gamma_at_t0_interval) */
    double qdv[HF_MAX_CABLES];     /* virtual velocities */
    double qdv0[HF_MAX_CABLES];    /* their initial values */
    double gamma_prev;             /* gamma of the previous step (the midpoint prediction) */
    double speed0;                 /* virtual_speed0 when has_speed0 */
    double kinetic0;               /* the initial kinetic energy on HF_KINETIC_ABOVE_EBAR */
    double max_violation, gamma_lo_applied, gamma_hi_applied, min_margin;
    long steps, infeasible_steps, adapted_steps;
    int has_speed0;
    int initialised;               /* 1 once qdv is set (the first output) */
    int have_first;
} hf_cable_fused;

static const hf_field hf_fused_fields[] = {
    HF_MEMBER(hf_cable_fused, params), HF_MEMBER(hf_cable_fused, out),
    HF_MEMBER(hf_cable_fused, first), HF_MEMBER(hf_cable_fused, qdv),
    HF_MEMBER(hf_cable_fused, qdv0), HF_MEMBER(hf_cable_fused, gamma_prev),
    HF_MEMBER(hf_cable_fused, speed0), HF_MEMBER(hf_cable_fused, kinetic0),
    HF_MEMBER(hf_cable_fused, max_violation), HF_MEMBER(hf_cable_fused, gamma_lo_applied),
    HF_MEMBER(hf_cable_fused, gamma_hi_applied), HF_MEMBER(hf_cable_fused, min_margin),
    HF_MEMBER(hf_cable_fused, steps), HF_MEMBER(hf_cable_fused, infeasible_steps),
    HF_MEMBER(hf_cable_fused, adapted_steps), HF_MEMBER(hf_cable_fused, has_speed0),
    HF_MEMBER(hf_cable_fused, initialised), HF_MEMBER(hf_cable_fused, have_first),
};

const char *hf_cable_fused_field(int i, int *offset, int *size)
{
    if (i < 0 || i >= (int)(sizeof hf_fused_fields / sizeof hf_fused_fields[0])) return 0;
    *offset = hf_fused_fields[i].offset;
    *size = hf_fused_fields[i].size;
    return hf_fused_fields[i].name;
}

int hf_cable_fused_size(void) { return (int)sizeof(hf_cable_fused); }

/* CablePVFCController.output: u = (q1, q2, qd1, qd2), y = (T1 ... Tn, tau1 ... contour_error). */
int hf_cable_fused_output(void *context, const double *u, double *y, double t, double h)
{
    hf_cable_fused *f = (hf_cable_fused *)context;
    const hf_cable_params *p = f->params;
    const double q1 = u[0], q2 = u[1], qd1 = u[2], qd2 = u[3];
    const int n = p->n, nv = p->nv;
    hf_cable_out *o = &f->out;
    int i, status;
    double g;

    (void)t;
    (void)h;
    if (!f->initialised) { /* _init_virtual */
        if (f->has_speed0) {
            for (i = 0; i < nv; ++i) f->qdv[i] = f->speed0;
        } else {
            hf_arm_terms a;
            double kin, spare, v;

            arm_terms(p, q1, q2, qd1, qd2, &a);
            kin = 0.5 * (a.M11 * qd1 * qd1 + 2.0 * a.M12 * qd1 * qd2 + a.M22 * qd2 * qd2);
            spare = p->E_bar - kin;
            if (spare < 0.0) {
                f->kinetic0 = kin;
                return HF_KINETIC_ABOVE_EBAR;
            }
            v = sqrt(2.0 * spare / ((double)nv * p->mf));
            for (i = 0; i < nv; ++i) f->qdv[i] = v;
        }
        for (i = 0; i < nv; ++i) f->qdv0[i] = f->qdv[i];
        f->initialised = 1;
    }
    status = hf_cable_step(p, q1, q2, qd1, qd2, f->qdv, f->gamma_prev, o);
    if (status != HF_OK) return status;
    for (i = 0; i < n; ++i) y[i] = o->T[i];
    /* tau1 ... contour_error: the controller's outputs after the tensions, in port order */
    memcpy(y + n, &o->tau1, offsetof(hf_cable_out, x) - offsetof(hf_cable_out, tau1));
    if (!f->have_first) {
        f->first = *o;
        f->have_first = 1;
    }
    /* _account */
    f->steps += 1;
    if (o->tension_violation > f->max_violation) f->max_violation = o->tension_violation;
    if (o->saturated != 0.0) f->infeasible_steps += 1;
    g = o->gamma;
    if (g != p->gamma_nominal) f->adapted_steps += 1;
    if (g < f->gamma_lo_applied) f->gamma_lo_applied = g;
    if (g > f->gamma_hi_applied) f->gamma_hi_applied = g;
    if (o->margin < f->min_margin) f->min_margin = o->margin;
    return HF_OK;
}

/* CablePVFCController.advance: the virtual coordinates under the held tau_v. */
int hf_cable_fused_advance(void *context, const double *u, double *y, double t, double h)
{
    hf_cable_fused *f = (hf_cable_fused *)context;
    const hf_cable_params *p = f->params;
    const double inv = h / p->mf;
    int i;

    (void)u;
    (void)y;
    (void)t;
    for (i = 0; i < p->nv; ++i) f->qdv[i] = f->qdv[i] + inv * f->out.tau_v[i];
    f->gamma_prev = f->out.gamma;
    return HF_OK;
}

/*
 * ==== Computed torque with the QP or the closed-form tension distribution ====
 * (hfcosim.control.cable_baselines.CableComputedTorqueController.step)
 *
 * tau = M(q) (V_dot + Kv (V - qd)) + C(q, qd) qd + g(q) on the controller's model and
 * field (arm_terms, joint_field above), A(q) by structure_rows, then
 *
 * - distribution qp: min ||T - T0||^2 s.t. A T = tau, T_min <= T <= T_max by an exact dual
 *   active-set method (Goldfarb-Idnani, specialised to an identity Hessian, two equality
 *   rows and bounds: hf_qp_equality_box); when no tension in the box gives tau (the
 *   method proves it), the relaxed problem min w ||A T - tau||^2 + ||T - T0||^2 over the
 *   box by an exact primal active-set method (hf_qp_relaxed) and the step is flagged, as the
 *   Python reference (hfcosim.control.tension.qp_tensions, quadprog) does;
 * - distribution closed_form: Pott's closed form clipped to the box (flagged when clipped).
 *
 * Both methods end when the KKT conditions hold exactly up to the rounding of their own
 * arithmetic (no iteration tolerance); the unique minimiser is what quadprog computes.
 */
#define HF_QP_FAILED 8           /* the active-set method did not end (iteration cap) */
#define HF_DIST_QP 0
#define HF_DIST_CLOSED_FORM 1
#define HF_QP_MAX_ITERATIONS 500
#define HF_QP_FEASIBILITY_N 1e-12 /* a bound overshoot below this is met (rounding) */
#define HF_QP_DEPENDENT 1e-12     /* det A_F A_F^T / tr^2 below this: rank < 2 */

typedef struct {
    hf_cable_params cable;  /* model, field, routing and box (the PVFC members are unused) */
    double Kv;              /* velocity-field error gain, 1/s */
    double relax_weight;    /* weight w of the relaxed problem */
    int distribution;       /* HF_DIST_QP or HF_DIST_CLOSED_FORM */
} hf_ct_params;

/* One step; tau1 ... contour_error are the controller's outputs after T1 ... Tn, in port order. */
typedef struct {
    double T[HF_MAX_CABLES];
    double tau1, tau2, saturated, tension_violation, torque_error, virtual_energy, contour_error;
    double x, y;            /* end effector, m */
    double rank_det;        /* det A A^T on HF_RANK_LOST, else 0 */
    int iterations;         /* active-set iterations of the step (both problems) */
    int feasible;           /* qp: 1 when A T = tau was met inside the box */
} hf_ct_out;

/* What CableComputedTorqueController keeps between steps (its accounting). */
typedef struct {
    const hf_ct_params *params;
    hf_ct_out out;
    double max_violation, max_torque_error;
    long steps, saturated_steps;
} hf_ct_fused;

static const hf_field hf_ct_params_fields[] = {
    HF_MEMBER(hf_ct_params, cable), HF_MEMBER(hf_ct_params, Kv),
    HF_MEMBER(hf_ct_params, relax_weight), HF_MEMBER(hf_ct_params, distribution),
};

static const hf_field hf_ct_out_fields[] = {
    HF_MEMBER(hf_ct_out, T), HF_MEMBER(hf_ct_out, tau1), HF_MEMBER(hf_ct_out, tau2),
    HF_MEMBER(hf_ct_out, saturated), HF_MEMBER(hf_ct_out, tension_violation),
    HF_MEMBER(hf_ct_out, torque_error), HF_MEMBER(hf_ct_out, virtual_energy),
    HF_MEMBER(hf_ct_out, contour_error), HF_MEMBER(hf_ct_out, x), HF_MEMBER(hf_ct_out, y),
    HF_MEMBER(hf_ct_out, rank_det), HF_MEMBER(hf_ct_out, iterations),
    HF_MEMBER(hf_ct_out, feasible),
};

static const hf_field hf_ct_fused_fields[] = {
    HF_MEMBER(hf_ct_fused, params), HF_MEMBER(hf_ct_fused, out),
    HF_MEMBER(hf_ct_fused, max_violation), HF_MEMBER(hf_ct_fused, max_torque_error),
    HF_MEMBER(hf_ct_fused, steps), HF_MEMBER(hf_ct_fused, saturated_steps),
};

/* Member i of hf_ct_params (which = 0), hf_ct_out (1) or hf_ct_fused (2); NULL past the last. */
const char *hf_ct_field(int which, int i, int *offset, int *size)
{
    const hf_field *fields;
    int count;
    if (which == 0) {
        fields = hf_ct_params_fields;
        count = (int)(sizeof hf_ct_params_fields / sizeof hf_ct_params_fields[0]);
    } else if (which == 1) {
        fields = hf_ct_out_fields;
        count = (int)(sizeof hf_ct_out_fields / sizeof hf_ct_out_fields[0]);
    } else {
        fields = hf_ct_fused_fields;
        count = (int)(sizeof hf_ct_fused_fields / sizeof hf_ct_fused_fields[0]);
    }
    if (i < 0 || i >= count) return 0;
    *offset = fields[i].offset;
    *size = fields[i].size;
    return fields[i].name;
}

/* sizeof hf_ct_params (which = 0), hf_ct_out (1), hf_ct_fused (2). */
int hf_ct_size(int which)
{
    return which == 0 ? (int)sizeof(hf_ct_params)
                      : which == 1 ? (int)sizeof(hf_ct_out) : (int)sizeof(hf_ct_fused);
}

/*
 * The minimiser of ||T - ref||^2 over A T = tau with the bounds in `state` held
 * (state[i] = +1: T_i = lo_i, -1: T_i = hi_i, 0: free), its equality multipliers y and
 * the bounds' multipliers u (>= 0 at an optimum).  0 when A restricted to the free
 * cables lost rank.
 */
static int qp_subspace(int n, const double *r1, const double *r2, double tau1, double tau2,
                       const double *ref, const double *lo, const double *hi, const int *state,
                       double *T, double y[2], double *u)
{
    double m11 = 0.0, m12 = 0.0, m22 = 0.0, e1 = tau1, e2 = tau2, det, tr;
    int i, nf = 0;

    for (i = 0; i < n; ++i) {
        if (state[i]) {
            const double b = state[i] > 0 ? lo[i] : hi[i];
            e1 -= r1[i] * b;
            e2 -= r2[i] * b;
        } else {
            ++nf;
            m11 += r1[i] * r1[i];
            m12 += r1[i] * r2[i];
            m22 += r2[i] * r2[i];
            e1 -= r1[i] * ref[i];
            e2 -= r2[i] * ref[i];
        }
    }
    det = m11 * m22 - m12 * m12;
    tr = m11 + m22;
    if (nf < 2 || !(det > 1e-18 * (tr * tr))) return 0;
    y[0] = (m22 * e1 - m12 * e2) / det;
    y[1] = (-m12 * e1 + m11 * e2) / det;
    for (i = 0; i < n; ++i) {
        const double g = r1[i] * y[0] + r2[i] * y[1];
        if (state[i]) {
            const double b = state[i] > 0 ? lo[i] : hi[i];
            const double m = (double)state[i] * (b - ref[i] - g);
            T[i] = b;
            u[i] = m > 0.0 ? m : 0.0;
        } else {
            T[i] = ref[i] + g;
            u[i] = 0.0;
        }
    }
    return 1;
}

/*
 * min ||T - ref||^2 s.t. A T = tau (rows r1, r2), lo <= T <= hi: the dual active-set
 * method of Goldfarb and Idnani with an identity Hessian.  It starts from the minimiser
 * on A T = tau alone and adds a violated bound p at a time; along the step its multiplier
 * t grows from 0 (primal direction z, the bounds' multipliers change by du), a held bound
 * whose multiplier reaches 0 is released (partial step), and p is held when it is met
 * (full step).  When p's normal depends on the held constraints (z = 0) and no multiplier
 * can reach 0, no T in the box gives tau: infeasible.
 * Returns 1 (solved), 0 (infeasible), -1 (A lost rank on the free cables: not expected,
 * the held set stays independent) or -2 (iteration cap); *iterations counts the steps.
 */
static int hf_qp_equality_box(int n, const double *r1, const double *r2, double tau1,
                              double tau2, const double *ref, const double *lo,
                              const double *hi, double *T, int *iterations)
{
    int state[HF_MAX_CABLES], i, p;
    double u[HF_MAX_CABLES], y[2];

    for (i = 0; i < n; ++i) state[i] = 0;
    if (!qp_subspace(n, r1, r2, tau1, tau2, ref, lo, hi, state, T, y, u)) return -1;
    for (;;) {
        double worst = 0.0, bp;
        int sp;
        p = -1;
        for (i = 0; i < n; ++i) {
            if (state[i]) continue;
            if (lo[i] - T[i] > HF_QP_FEASIBILITY_N && lo[i] - T[i] > worst) {
                worst = lo[i] - T[i];
                p = i;
            } else if (T[i] - hi[i] > HF_QP_FEASIBILITY_N && T[i] - hi[i] > worst) {
                worst = T[i] - hi[i];
                p = i;
            }
        }
        if (p < 0) return 1;
        sp = T[p] < lo[p] ? 1 : -1;
        bp = sp > 0 ? lo[p] : hi[p];
        for (;;) {
            double m11 = 0.0, m12 = 0.0, m22 = 0.0, det, tr, dy1, dy2, primal, t1, t2;
            double n11, n12, n22, dep;
            int nf;
            double z[HF_MAX_CABLES], du[HF_MAX_CABLES];
            int k = -1;

            if (++*iterations > HF_QP_MAX_ITERATIONS) return -2;
            for (i = 0; i < n; ++i) {
                if (state[i]) continue;
                m11 += r1[i] * r1[i];
                m12 += r1[i] * r2[i];
                m22 += r2[i] * r2[i];
            }
            det = m11 * m22 - m12 * m12;
            tr = m11 + m22;
            if (!(det > 1e-18 * (tr * tr))) return -1;
            /* (A_F A_F^T) dy = -sp a_p */
            /* p depends on the held constraints iff A restricted to F \ {p} has rank < 2:
               fewer than two columns, or det below HF_QP_DEPENDENT relative (about 1e4
               times its rounding); else ||z||^2 = det(F \ {p}) / det(F) */
            n11 = n12 = n22 = 0.0;
            nf = 0;
            for (i = 0; i < n; ++i) {
                if (state[i] || i == p) continue;
                n11 += r1[i] * r1[i];
                n12 += r1[i] * r2[i];
                n22 += r2[i] * r2[i];
                ++nf;
            }
            dep = n11 * n22 - n12 * n12;
            dy1 = -(double)sp * (m22 * r1[p] - m12 * r2[p]) / det;
            dy2 = -(double)sp * (-m12 * r1[p] + m11 * r2[p]) / det;
            for (i = 0; i < n; ++i) {
                const double g = r1[i] * dy1 + r2[i] * dy2;
                if (state[i]) {
                    z[i] = 0.0;
                    du[i] = -(double)state[i] * g;
                } else {
                    z[i] = g;
                    du[i] = 0.0;
                }
            }
            z[p] += (double)sp;
            primal = dep / det; /* = ||z||^2 = z^T n_p */
            t2 = nf >= 2 && dep > HF_QP_DEPENDENT * ((n11 + n22) * (n11 + n22))
                     ? (double)sp * (bp - T[p]) / primal : INFINITY;
            t1 = INFINITY;
            for (i = 0; i < n; ++i) {
                if (state[i] && du[i] < 0.0) {
                    const double r = u[i] / -du[i];
                    if (r < t1) {
                        t1 = r;
                        k = i;
                    }
                }
            }
            if (t1 == INFINITY && t2 == INFINITY) return 0;
            if (t2 <= t1) { /* full step: hold p at its bound */
                state[p] = sp;
                if (!qp_subspace(n, r1, r2, tau1, tau2, ref, lo, hi, state, T, y, u)) return -1;
                break;
            }
            /* partial step: release k (its multiplier reaches 0), p's multiplier grows */
            for (i = 0; i < n; ++i) {
                if (t2 != INFINITY) T[i] += t1 * z[i];
                if (state[i]) u[i] += t1 * du[i];
            }
            y[0] += t1 * dy1;
            y[1] += t1 * dy2;
            state[k] = 0;
            u[k] = 0.0;
        }
    }
}

/*
 * min w ||A x - tau||^2 + ||x - ref||^2 over lo <= x <= hi (the relaxed problem): the primal
 * active-set method from the box centre.  Each iteration minimises over the free variables
 * F with the held ones fixed, x_F = ref_F + A_F^T s with (A_F A_F^T + I / w) s =
 * tau - A_W x_W - A_F ref_F (a 2 x 2 system, positive definite), and steps towards it up to
 * the first bound met (which is then held); at the minimiser of the free subspace the held
 * bound with the most negative multiplier, beyond the rounding bound of its gradient
 * w a_i.(A x - tau) + x_i - ref_i, is released; none: optimal.  Returns 1, or -2
 * (iteration cap).
 */
static int hf_qp_relaxed(int n, const double *r1, const double *r2, double tau1, double tau2,
                         const double *ref, const double *lo, const double *hi, double w,
                         double *x, int *iterations)
{
    int state[HF_MAX_CABLES], i;
    double xs[HF_MAX_CABLES];
    const double eps = 2.220446049250313e-16, inv_w = 1.0 / w;

    for (i = 0; i < n; ++i) {
        state[i] = 0; /* +1 held at lo, -1 held at hi */
        x[i] = 0.5 * (lo[i] + hi[i]);
    }
    for (;;) {
        int block = -1, block_state = 0, drop = -1;
        double alpha = 1.0, most = 0.0, m11 = inv_w, m12 = 0.0, m22 = inv_w, e1 = tau1, e2 = tau2;
        double det, s1, s2, f1 = 0.0, f2 = 0.0, b1 = 0.0, b2 = 0.0;

        if (++*iterations > HF_QP_MAX_ITERATIONS) return -2;
        for (i = 0; i < n; ++i) {
            if (state[i]) {
                e1 -= r1[i] * x[i];
                e2 -= r2[i] * x[i];
            } else {
                m11 += r1[i] * r1[i];
                m12 += r1[i] * r2[i];
                m22 += r2[i] * r2[i];
                e1 -= r1[i] * ref[i];
                e2 -= r2[i] * ref[i];
            }
        }
        det = m11 * m22 - m12 * m12;
        s1 = (m22 * e1 - m12 * e2) / det;
        s2 = (-m12 * e1 + m11 * e2) / det;
        for (i = 0; i < n; ++i) {
            double d;
            if (state[i]) continue;
            xs[i] = ref[i] + r1[i] * s1 + r2[i] * s2;
            d = xs[i] - x[i];
            if (xs[i] < lo[i] && d < 0.0) {
                const double r = (lo[i] - x[i]) / d;
                if (r < alpha) {
                    alpha = r;
                    block = i;
                    block_state = 1;
                }
            } else if (xs[i] > hi[i] && d > 0.0) {
                const double r = (hi[i] - x[i]) / d;
                if (r < alpha) {
                    alpha = r;
                    block = i;
                    block_state = -1;
                }
            }
        }
        if (block >= 0) {
            for (i = 0; i < n; ++i)
                if (!state[i]) x[i] += alpha * (xs[i] - x[i]);
            x[block] = block_state > 0 ? lo[block] : hi[block];
            state[block] = block_state;
            continue;
        }
        for (i = 0; i < n; ++i)
            if (!state[i]) x[i] = xs[i];
        /* multipliers of the held bounds: +-(w A^T (A x - tau) + x - ref)_i must be >= 0 */
        f1 = -tau1;
        f2 = -tau2;
        b1 = fabs(tau1);
        b2 = fabs(tau2);
        for (i = 0; i < n; ++i) {
            f1 += r1[i] * x[i];
            f2 += r2[i] * x[i];
            b1 += fabs(r1[i] * x[i]);
            b2 += fabs(r2[i] * x[i]);
        }
        for (i = 0; i < n; ++i) {
            double g, bound;
            if (!state[i]) continue;
            g = (double)state[i] * (w * (r1[i] * f1 + r2[i] * f2) + (x[i] - ref[i]));
            bound = w * (fabs(r1[i]) * b1 + fabs(r2[i]) * b2) + fabs(x[i]) + fabs(ref[i]);
            if (g < -64.0 * eps * bound && g < most) {
                most = g;
                drop = i;
            }
        }
        if (drop < 0) return 1;
        state[drop] = 0;
    }
}

/*
 * The tension QP of qp_tensions: min ||T - ref||^2 s.t. A T = tau, lo <= T <= hi, and when
 * infeasible the relaxed problem min w ||A T - tau||^2 + ||T - ref||^2 over the box
 * (clipped to the box).  n <= HF_MAX_CABLES.  Returns 1 (A T = tau met), 0 (relaxed) or
 * a negative failure: -1 (A lost rank on the free cables), -2 (iteration cap),
 * -3 (n out of range); *iterations counts the active-set steps.
 */
int hf_tension_qp(int n, const double *r1, const double *r2, double tau1, double tau2,
                  const double *ref, const double *lo, const double *hi, double w, double *T,
                  int *iterations)
{
    int i, status;

    *iterations = 0;
    if (n < 1 || n > HF_MAX_CABLES) return -3;
    status = hf_qp_equality_box(n, r1, r2, tau1, tau2, ref, lo, hi, T, iterations);
    if (status != 0) return status;
    status = hf_qp_relaxed(n, r1, r2, tau1, tau2, ref, lo, hi, w, T, iterations);
    if (status != 1) return status;
    for (i = 0; i < n; ++i) {
        if (T[i] < lo[i]) T[i] = lo[i];
        else if (T[i] > hi[i]) T[i] = hi[i];
    }
    return 0;
}

/* CableComputedTorqueController.step: the torque, the tensions, the flags. */
int hf_ct_step(const hf_ct_params *cp, double q1, double q2, double qd1, double qd2,
               hf_ct_out *out)
{
    const hf_cable_params *p = &cp->cable;
    const int n = p->n;
    hf_arm_terms t;
    double V[4], row1[HF_MAX_CABLES], row2[HF_MAX_CABLES], a1, a2, tau1, tau2, e1, e2;
    double a11 = 0.0, a12 = 0.0, a22 = 0.0, detA;
    int i, status, saturated = 0;

    if (n < 3 || n > HF_MAX_CABLES) return HF_BAD_SIZE;
    out->rank_det = 0.0;
    out->iterations = 0;
    out->feasible = 1;
    arm_terms(p, q1, q2, qd1, qd2, &t);
    out->x = t.x;
    out->y = t.y;
    status = joint_field(p, &t, qd1, qd2, V);
    if (status != HF_OK) return status;
    a1 = V[2] + cp->Kv * (V[0] - qd1);
    a2 = V[3] + cp->Kv * (V[1] - qd2);
    tau1 = t.M11 * a1 + t.M12 * a2 + t.h * qd2 * qd1 + t.h * (qd1 + qd2) * qd2 + t.g1;
    tau2 = t.M12 * a1 + t.M22 * a2 - t.h * qd1 * qd1 + t.g2;
    structure_rows(p, &t, row1, row2);
    for (i = 0; i < n; ++i) { /* pinv_rows' rank check */
        a11 += row1[i] * row1[i];
        a12 += row1[i] * row2[i];
        a22 += row2[i] * row2[i];
    }
    detA = a11 * a22 - a12 * a12;
    if (!(detA > 1e-18 * ((a11 + a22) * (a11 + a22)))) {
        out->rank_det = detA;
        return HF_RANK_LOST;
    }
    if (cp->distribution == HF_DIST_QP) {
        status = hf_tension_qp(n, row1, row2, tau1, tau2, p->T0, p->T_min, p->T_max,
                               cp->relax_weight, out->T, &out->iterations);
        if (status < 0) return HF_QP_FAILED;
        out->feasible = status;
        saturated = !status;
    } else {
        const double inv = 1.0 / detA;
        const double s11 = a22 * inv, sx = -a12 * inv, s22 = a11 * inv;
        double d1 = 0.0, d2 = 0.0, y1, y2;
        for (i = 0; i < n; ++i) d1 += row1[i] * p->T0[i];
        for (i = 0; i < n; ++i) d2 += row2[i] * p->T0[i];
        d1 = tau1 - d1;
        d2 = tau2 - d2;
        y1 = s11 * d1 + sx * d2;
        y2 = sx * d1 + s22 * d2;
        for (i = 0; i < n; ++i) {
            double v = p->T0[i] + row1[i] * y1 + row2[i] * y2;
            if (v < p->T_min[i]) {
                v = p->T_min[i];
                saturated = 1;
            } else if (v > p->T_max[i]) {
                v = p->T_max[i];
                saturated = 1;
            }
            out->T[i] = v;
        }
    }
    out->tension_violation = violation(p, out->T);
    e1 = 0.0;
    e2 = 0.0;
    for (i = 0; i < n; ++i) e1 += row1[i] * out->T[i];
    for (i = 0; i < n; ++i) e2 += row2[i] * out->T[i];
    out->tau1 = tau1;
    out->tau2 = tau2;
    out->saturated = saturated ? 1.0 : 0.0;
    out->torque_error = hypot(e1 - tau1, e2 - tau2);
    out->virtual_energy = 0.0;
    out->contour_error = hypot(t.x - p->centre_x, t.y - p->centre_y) - p->radius;
    for (i = 0; i < n; ++i)
        if (!isfinite(out->T[i])) return HF_NONFINITE;
    return HF_OK;
}

/* CableComputedTorqueController.output in the FMU stepper's kernel signature. */
int hf_ct_fused_output(void *context, const double *u, double *y, double t, double h)
{
    hf_ct_fused *f = (hf_ct_fused *)context;
    const int n = f->params->cable.n;
    hf_ct_out *o = &f->out;
    int i, status;

    (void)t;
    (void)h;
    status = hf_ct_step(f->params, u[0], u[1], u[2], u[3], o);
    if (status != HF_OK) return status;
    for (i = 0; i < n; ++i) y[i] = o->T[i];
    memcpy(y + n, &o->tau1, offsetof(hf_ct_out, x) - offsetof(hf_ct_out, tau1));
    f->steps += 1;
    if (o->tension_violation > f->max_violation) f->max_violation = o->tension_violation;
    if (o->saturated != 0.0) f->saturated_steps += 1;
    if (o->torque_error > f->max_torque_error) f->max_torque_error = o->torque_error;
    return HF_OK;
}
