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
