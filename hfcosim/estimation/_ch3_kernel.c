/* Compiled per-step path of the chapter-3 estimators (hfcosim/estimation/_kernel.py).
 *
 * hf_contact_step: ContactEstimator.output for a valid sample: the sensor wrench moved to
 * the flexion frame H (3.1.1) with the poses cached in the parameters, one contact
 * (estimate_contact, 3.1.5-3.1.27) or two (estimate_two_contacts, 3.1.28-3.1.33), the
 * result in the origin frame (3.1.34).
 * hf_cog_step: CogEstimator.output for two valid arms (estimate_cog, 3.1.34-3.1.36).
 * hf_ft_step, hf_kf_step: ForceTorqueSensor.output and WrenchFilter.output.
 * hf_*_fused (at the end): the same four steps in the kernel signature of the FMU stepper
 * (hfcosim/fmu/_stepper.c), which runs them in its one call per phase beside the FMUs.
 *
 * Every expression is evaluated in the order of the Python code (hfcosim/estimation/
 * contact.py, cog.py, components.py), without -ffast-math and with FMA
 * contraction off, so the results agree with the Python path to rounding.  The kernel
 * never decides that an estimate is invalid: any condition under which the Python code
 * returns valid = False (or a reason) gives HF_PYTHON, and the caller runs the Python
 * path, which names the reason.  The parameters are flat arrays of doubles; their
 * layout is the HF_* indices below, mirrored in _kernel.py and checked there through
 * hf_ch3_layout().
 */
#ifdef __clang__
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

#include <math.h>
#include <stdint.h>

#define HF_OK 0
#define HF_INPUT_INVALID 1 /* the input's valid flag is below 0.5 */
#define HF_POSES 2         /* the joint angles differ from the cached poses */
#define HF_PYTHON 3        /* let the Python path decide (invalid, or not finite) */

/* contact parameters */
#define C_CONTACTS 0
#define C_RADIUS 1
#define C_OBJECT_RADIUS 2
#define C_MIN_FORCE 3
#define C_AXIAL_TOL 4
#define C_NA 5
#define C_NB 8
#define C_Q 11
#define C_HAVE_POSES 16
#define C_R_HS 17
#define C_P_HS 26
#define C_R_OH 29
#define C_P_OH 38
#define C_SIZE 41

/* CoG parameters */
#define G_CONTACTS 0
#define G_RADIUS 1
#define G_MASS 2
#define G_HAS_MASS 3
#define G_LENGTH 4
#define G_HAS_LENGTH 5
#define G_DISTANCE 6
#define G_HAS_DISTANCE 7
#define G_GRAVITY 8
#define G_MIN_FORCE 11
#define G_MIN_SEPARATION 12
#define G_SIZE 13

/* F/T sensor parameters and state (hf_ft_step) */
#define S_SIGMA 0      /* 6 */
#define S_BIAS 6       /* 6 */
#define S_LSB 12       /* 6 */
#define S_RATED 18     /* 6 */
#define S_LO 24
#define S_HI 25
#define S_QUANTISE 26
#define S_NOISY 27
#define S_PASS 28
#define S_T0 29
#define S_RATE 30
#define S_HAVE_INDEX 31
#define S_INDEX 32
#define S_SAMPLES 33
#define S_ERRORS 34
#define S_SATURATED 35
#define S_NEXT 36      /* next row of the noise block */
#define S_ROWS 37      /* rows in the noise block */
#define S_HELD 38      /* 9: the held outputs */
#define S_SIZE 47

/* Kalman filter parameters and state (hf_kf_step) */
#define K_N 0
#define K_DT 1
#define K_MODE 2       /* 0: the Python path, 1: precomputed gains, 2: steady gains */
#define K_K 3
#define K_SEQ_LEN 4
#define K_HAVE_SEQ 5
#define K_LAST_SEQ 6
#define K_UPDATES 7
#define K_X 8          /* 6 */
#define K_V 14         /* 6 */
#define K_STEADY 20    /* 12: k0, k1 per channel */
#define K_OUT 32       /* 7 */
#define K_RTS 39       /* 1: log the samples and the grid for the smoother */
#define K_TOTAL 40     /* samples logged so far (the Python list and the pending ones) */
#define K_PENDING 41   /* samples in zlog not yet taken over by the Python list */
#define K_GRID 42      /* grid entries in glog not yet taken over */
#define K_CAP 43       /* rows of zlog and entries of glog */
#define K_SIZE 44
#define HF_NOISE 4     /* the noise block is used up: refill it and call again */

/* One estimator's step as a kernel of the FMU stepper (mirrored by _kernel.Fused). */
typedef struct {
    double *p;           /* the parameter and state array of the component's step */
    const double *aux;   /* contact: the arm's constants (hf_contact_poses); sensor: the noise
                          * block; filter: the gain sequence */
    double *zlog, *glog; /* filter: the smoother's logs */
    int64_t ok;          /* contact, CoG: steps made here since the component last counted them */
} hf_ch3_fused;

/* which = 0: the size of the contact parameters, 1: of the CoG parameters, 2: the
 * first pose index, 3: the first CoG gravity index, 4, 5: the sensor's and the filter's
 * sizes, 6: the size of hf_ch3_fused in bytes (the Python mirror checks them). */
int hf_ch3_layout(int which) {
    switch (which) {
    case 0: return C_SIZE;
    case 1: return G_SIZE;
    case 2: return C_R_HS;
    case 3: return G_GRAVITY;
    case 4: return S_SIZE;
    case 5: return K_SIZE;
    case 6: return (int)sizeof(hf_ch3_fused);
    default: return -1;
    }
}

/* _mv of components.py: m (row-major 3x3) times v */
static void mv(const double *m, const double *v, double *out) {
    out[0] = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    out[1] = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    out[2] = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
}

/* _contact_values of contact.py; 0 when valid */
static int contact_one(const double *f, const double *m, double r, double fmin, double atol, double *p,
                       double *residual) {
    double fx = f[0], fy = f[1], fz = f[2], mx = m[0], my = m[1], mz = m[2];
    double ff = fx * fx + fy * fy + fz * fz, fn, sf2, ax, ay, az, t, hx, hy, hz, d2, r2;
    double px, py, pz, lam, ex, ey, ez, res;
    if (ff == INFINITY) return 1;
    fn = sqrt(ff);
    if (!(fn > fmin)) return 1;
    sf2 = fx * fx + fy * fy;
    if (sf2 == 0.0 || sf2 <= atol * atol * ff) return 1;
    ax = (fy * mz - fz * my) / ff;
    ay = (fz * mx - fx * mz) / ff;
    az = (fx * my - fy * mx) / ff;
    t = -(ax * fx + ay * fy) / sf2;
    hx = ax + t * fx;
    hy = ay + t * fy;
    hz = az + t * fz;
    d2 = hx * hx + hy * hy;
    r2 = r * r;
    if (d2 <= r2) {
        double s = sqrt((r2 - d2) / sf2);
        px = hx - s * fx;
        py = hy - s * fy;
        pz = hz - s * fz;
        lam = 0.0;
    } else {
        double d = sqrt(d2), k = r / d;
        px = k * hx;
        py = k * hy;
        pz = hz;
        lam = ff * (d / r - 1.0);
    }
    ex = fy * pz - fz * py + mx;
    ey = fz * px - fx * pz + my;
    ez = fx * py - fy * px + mz;
    res = sqrt(ex * ex + ey * ey + ez * ez);
    if (!(isfinite(px) && isfinite(py) && isfinite(pz) && isfinite(res) && isfinite(lam))) return 1;
    p[0] = px;
    p[1] = py;
    p[2] = pz;
    *residual = res;
    return 0;
}

static double objective(const double *f, const double *m, const double *p) {
    double ex = f[1] * p[2] - f[2] * p[1] + m[0];
    double ey = f[2] * p[0] - f[0] * p[2] + m[1];
    double ez = f[0] * p[1] - f[1] * p[0] + m[2];
    return ex * ex + ey * ey + ez * ez;
}

static double best_height(const double *f, const double *m, double qx, double qy) {
    double fx = f[0], fy = f[1], fz = f[2];
    double wx = -fz * qy + m[0];
    double wy = fz * qx + m[1];
    return -(fy * wx - fx * wy) / (fx * fx + fy * fy);
}

/* _solve_cylinder of contact.py: p (3) of the global minimiser; 0 when found */
static int solve_cylinder(const double *f, const double *m, double r, const double *g, double *p) {
    double fx = f[0], fy = f[1], fz = f[2], gx = g[0], gy = g[1];
    double ff = fx * fx + fy * fy + fz * fz;
    double sf2 = fx * fx + fy * fy;
    double ax = (fy * m[2] - fz * m[1]) / ff;
    double ay = (fz * m[0] - fx * m[2]) / ff;
    double az = (fx * m[1] - fy * m[0]) / ff;
    double t = -(ax * fx + ay * fy) / sf2;
    double h0 = ax + t * fx, h1 = ay + t * fy, h2 = az + t * fz;
    double d2 = h0 * h0 + h1 * h1;
    double r2 = r * r;
    double sg = sqrt(gx * gx + gy * gy);
    double tol = 1e-12 * r * sg;
    double nx, ny, best_obj = 0.0, best_c = 0.0, best[3] = {0.0, 0.0, 0.0};
    int have = 0, sign_i;
    if (d2 <= r2) {
        double s = sqrt((r2 - d2) / sf2);
        double c1[3] = {h0 - s * fx, h1 - s * fy, h2 - s * fz};
        double c2[3] = {h0 + s * fx, h1 + s * fy, h2 + s * fz};
        double k1 = c1[0] * gx + c1[1] * gy, k2 = c2[0] * gx + c2[1] * gy;
        int f1 = k1 <= tol, f2 = k2 <= tol;
        if (f1 || f2) {
            const double *q = (f1 && (!f2 || !(k2 < k1))) ? c1 : c2;
            if (isnan(k1) || isnan(k2)) return 1;
            p[0] = q[0];
            p[1] = q[1];
            p[2] = q[2];
            return 0;
        }
    }
    if (d2 > 0.0) {
        double d = sqrt(d2);
        nx = h0 / d;
        ny = h1 / d;
    } else {
        double sfn = sqrt(sf2);
        nx = -fy / sfn;
        ny = fx / sfn;
    }
    for (sign_i = 0; sign_i < 2; sign_i++) {
        double sign = sign_i == 0 ? 1.0 : -1.0;
        double qx = sign * r * nx, qy = sign * r * ny;
        double c = qx * gx + qy * gy;
        if (c <= tol) {
            double q[3] = {qx, qy, 0.0}, obj;
            q[2] = best_height(f, m, qx, qy);
            obj = objective(f, m, q);
            if (isnan(obj) || isnan(c)) return 1;
            if (!have || obj < best_obj || (obj == best_obj && c < best_c)) {
                best_obj = obj;
                best_c = c;
                best[0] = q[0];
                best[1] = q[1];
                best[2] = q[2];
                have = 1;
            }
        }
    }
    if (sg > 0.0 && fabs(fx * gy - fy * gx) > 1e-12 * sg * sqrt(sf2)) {
        double bx = -gy / sg, by = gx / sg;
        for (sign_i = 0; sign_i < 2; sign_i++) {
            double sign = sign_i == 0 ? 1.0 : -1.0;
            double qx = sign * r * bx, qy = sign * r * by;
            double q[3] = {qx, qy, 0.0}, obj;
            q[2] = best_height(f, m, qx, qy);
            obj = objective(f, m, q);
            if (isnan(obj)) return 1;
            if (!have || obj < best_obj || (obj == best_obj && 0.0 < best_c)) {
                best_obj = obj;
                best_c = 0.0;
                best[0] = q[0];
                best[1] = q[1];
                best[2] = q[2];
                have = 1;
            }
        }
    }
    if (!have) return 1;
    p[0] = best[0];
    p[1] = best[1];
    p[2] = best[2];
    return 0;
}

/* _two_contact_values of contact.py: out = p_a, p_b, force_a, force_b (12); 0 when valid */
static int contact_two(const double *f, const double *m, double r, double big_r, const double *na,
                       const double *nb, double fmin, double atol, double *out, double *residual) {
    double fx = f[0], fy = f[1], fz = f[2];
    double ff = fx * fx + fy * fy + fz * fz, fn, sf2, c, det, fa_proj, fb_proj, mag_a, mag_b;
    double force_a[3], force_b[3], chord[3], mred[3], p_a[3], p_b[3], ma[3], mb[3];
    double ex, ey, ez, res, dfx, dfy, dfz, fres;
    int i;
    if (ff == INFINITY) return 1;
    fn = sqrt(ff);
    if (!(fn > fmin)) return 1;
    sf2 = fx * fx + fy * fy;
    if (sf2 == 0.0 || sf2 <= atol * atol * ff) return 1;
    c = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2];
    det = 1.0 - c * c;
    if (!(det > 1e-9)) return 1;
    fa_proj = fx * na[0] + fy * na[1] + fz * na[2];
    fb_proj = fx * nb[0] + fy * nb[1] + fz * nb[2];
    mag_a = (fa_proj - c * fb_proj) / det;
    mag_b = (fb_proj - c * fa_proj) / det;
    if (mag_a < -fmin || mag_b < -fmin) return 1;
    if (isnan(mag_a) || isnan(mag_b)) return 1;
    for (i = 0; i < 3; i++) {
        force_a[i] = mag_a * na[i];
        force_b[i] = mag_b * nb[i];
        chord[i] = big_r * (na[i] - nb[i]);
    }
    mred[0] = m[0] - (chord[1] * force_a[2] - chord[2] * force_a[1]);
    mred[1] = m[1] - (chord[2] * force_a[0] - chord[0] * force_a[2]);
    mred[2] = m[2] - (chord[0] * force_a[1] - chord[1] * force_a[0]);
    if (solve_cylinder(f, mred, r, force_b, p_b)) return 1;
    for (i = 0; i < 3; i++) p_a[i] = p_b[i] + chord[i];
    ma[0] = p_a[1] * force_a[2] - p_a[2] * force_a[1];
    ma[1] = p_a[2] * force_a[0] - p_a[0] * force_a[2];
    ma[2] = p_a[0] * force_a[1] - p_a[1] * force_a[0];
    mb[0] = p_b[1] * force_b[2] - p_b[2] * force_b[1];
    mb[1] = p_b[2] * force_b[0] - p_b[0] * force_b[2];
    mb[2] = p_b[0] * force_b[1] - p_b[1] * force_b[0];
    ex = m[0] - ma[0] - mb[0];
    ey = m[1] - ma[1] - mb[1];
    ez = m[2] - ma[2] - mb[2];
    res = sqrt(ex * ex + ey * ey + ez * ez);
    dfx = f[0] - force_a[0] - force_b[0];
    dfy = f[1] - force_a[1] - force_b[1];
    dfz = f[2] - force_a[2] - force_b[2];
    fres = sqrt(dfx * dfx + dfy * dfy + dfz * dfz);
    for (i = 0; i < 3; i++) {
        if (!(isfinite(p_a[i]) && isfinite(p_b[i]) && isfinite(force_a[i]) && isfinite(force_b[i]))) return 1;
        out[i] = p_a[i];
        out[3 + i] = p_b[i];
        out[6 + i] = force_a[i];
        out[9 + i] = force_b[i];
    }
    if (!(isfinite(res) && isfinite(fres))) return 1;
    *residual = res;
    return 0;
}

/* u: fx fy fz mx my mz valid qA qB qD qE qH; y: the point(s) and force(s) in the origin
 * frame, valid, residual (ContactEstimator port order). */
/* _rot_t of components.py: Rot(axis, angle)^T, row-major */
static void rot_t(int axis, double angle, double *r) {
    double c = cos(angle), s = sin(angle);
    if (axis == 0) { r[0] = 1.0; r[1] = 0.0; r[2] = 0.0; r[3] = 0.0; r[4] = c; r[5] = s; r[6] = 0.0; r[7] = -s; r[8] = c; }
    else if (axis == 1) { r[0] = c; r[1] = 0.0; r[2] = -s; r[3] = 0.0; r[4] = 1.0; r[5] = 0.0; r[6] = s; r[7] = 0.0; r[8] = c; }
    else { r[0] = c; r[1] = s; r[2] = 0.0; r[3] = -s; r[4] = c; r[5] = 0.0; r[6] = 0.0; r[7] = 0.0; r[8] = 1.0; }
}

/* _matmul of components.py */
static void matmul(const double *a, const double *b, double *out) {
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            out[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
}

/* ContactEstimator._poses with _chain_floats (components.py) for the joint angles u[7..11]: the pose
 * block C_Q ... C_P_OH.  kin: sign, the six link lengths, sign * shoulder offset (rad), sensor roll. */
void hf_contact_poses(double *P, const double *u, const double *kin) {
    static const int axes[6] = {2, 0, 2, 2, 2, 1};
    double angles[6], rot[9], pos[3], rd[9] = {0}, rs[9] = {0}, ps[3] = {0}, r[9], tmp[9], d[3], rho[9];
    int f, i, j;
    angles[0] = u[7];
    angles[1] = u[8] + kin[7];
    angles[2] = u[9];
    angles[3] = kin[8];
    angles[4] = u[10];
    angles[5] = u[11];
    for (i = 0; i < 9; i++) rot[i] = (i % 4 == 0) ? 1.0 : 0.0;
    pos[0] = pos[1] = pos[2] = 0.0;
    for (f = 0; f < 6; f++) {
        double z = kin[0] * kin[1 + f];
        pos[0] = pos[0] + (rot[0] * 0.0 + rot[1] * 0.0 + rot[2] * z);
        pos[1] = pos[1] + (rot[3] * 0.0 + rot[4] * 0.0 + rot[5] * z);
        pos[2] = pos[2] + (rot[6] * 0.0 + rot[7] * 0.0 + rot[8] * z);
        if (f == 4) for (i = 0; i < 9; i++) rot[i] = rd[i];  /* E is oriented relative to D */
        rot_t(axes[f], angles[f], r);
        matmul(rot, r, tmp);
        for (i = 0; i < 9; i++) rot[i] = tmp[i];
        if (f == 2) for (i = 0; i < 9; i++) rd[i] = rot[i];
        if (f == 3) { for (i = 0; i < 9; i++) rs[i] = rot[i]; ps[0] = pos[0]; ps[1] = pos[1]; ps[2] = pos[2]; }
    }
    /* rot, pos: oR_h, o p_h */
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) rho[3 * i + j] = rot[3 * j + i];
    d[0] = ps[0] - pos[0];
    d[1] = ps[1] - pos[1];
    d[2] = ps[2] - pos[2];
    for (i = 0; i < 5; i++) P[C_Q + i] = u[7 + i];
    P[C_HAVE_POSES] = 1.0;
    matmul(rho, rs, P + C_R_HS);
    mv(rho, d, P + C_P_HS);
    for (i = 0; i < 9; i++) P[C_R_OH + i] = rot[i];
    for (i = 0; i < 3; i++) P[C_P_OH + i] = pos[i];
}

int hf_contact_step(const double *P, const double *u, double *y) {
    const double *r_hs = P + C_R_HS, *p_hs = P + C_P_HS, *r_oh = P + C_R_OH, *p_oh = P + C_P_OH;
    double f_h[3], m_h[3], m0[3], residual = 0.0;
    int i;
    if (u[6] < 0.5) return HF_INPUT_INVALID;
    if (!isfinite(u[7] + u[8] + u[9] + u[10] + u[11])) return HF_PYTHON;
    if (P[C_HAVE_POSES] != 1.0) return HF_POSES;
    for (i = 0; i < 5; i++)
        if (u[7 + i] != P[C_Q + i]) return HF_POSES;
    mv(r_hs, u, f_h);
    mv(r_hs, u + 3, m0);
    m_h[0] = m0[0] + p_hs[1] * f_h[2] - p_hs[2] * f_h[1];
    m_h[1] = m0[1] + p_hs[2] * f_h[0] - p_hs[0] * f_h[2];
    m_h[2] = m0[2] + p_hs[0] * f_h[1] - p_hs[1] * f_h[0];
    if (!isfinite(f_h[0] + f_h[1] + f_h[2] + m_h[0] + m_h[1] + m_h[2])) return HF_PYTHON;
    if (P[C_CONTACTS] == 1.0) {
        double p[3], po[3];
        if (contact_one(f_h, m_h, P[C_RADIUS], P[C_MIN_FORCE], P[C_AXIAL_TOL], p, &residual)) return HF_PYTHON;
        mv(r_oh, p, po);
        y[0] = po[0] + p_oh[0];
        y[1] = po[1] + p_oh[1];
        y[2] = po[2] + p_oh[2];
        mv(r_oh, f_h, y + 3);
        y[6] = 1.0;
        y[7] = residual;
        return HF_OK;
    } else {
        double out[12], po[3];
        int j;
        if (contact_two(f_h, m_h, P[C_RADIUS], P[C_OBJECT_RADIUS], P + C_NA, P + C_NB, P[C_MIN_FORCE],
                        P[C_AXIAL_TOL], out, &residual))
            return HF_PYTHON;
        for (j = 0; j < 2; j++) { /* A then B: point, force */
            mv(r_oh, out + 3 * j, po);
            y[6 * j + 0] = po[0] + p_oh[0];
            y[6 * j + 1] = po[1] + p_oh[1];
            y[6 * j + 2] = po[2] + p_oh[2];
            mv(r_oh, out + 6 + 3 * j, y + 6 * j + 3);
        }
        y[12] = 1.0;
        y[13] = residual;
        return HF_OK;
    }
}

/* _arm of cog.py for k contacts at v (point, force per contact); 0 when valid */
static int cog_arm(const double *v, int k, double radius, double fmin, double *centres, double *centre,
                   double *total, double *load) {
    double sx = 0.0, sy = 0.0, sz = 0.0, tx = 0.0, ty = 0.0, tz = 0.0, wsum = 0.0;
    int j;
    for (j = 0; j < k; j++) {
        const double *p = v + 6 * j, *f = v + 6 * j + 3;
        double fx = f[0], fy = f[1], fz = f[2];
        double mag = sqrt(fx * fx + fy * fy + fz * fz);
        double cx, cy, cz;
        if (!(mag > fmin)) return 1;
        cx = p[0] - radius * fx / mag;
        cy = p[1] - radius * fy / mag;
        cz = p[2] - radius * fz / mag;
        centres[3 * j] = cx;
        centres[3 * j + 1] = cy;
        centres[3 * j + 2] = cz;
        sx += mag * cx;
        sy += mag * cy;
        sz += mag * cz;
        wsum += mag;
        tx += fx;
        ty += fy;
        tz += fz;
    }
    centre[0] = sx / wsum;
    centre[1] = sy / wsum;
    centre[2] = sz / wsum;
    total[0] = tx;
    total[1] = ty;
    total[2] = tz;
    *load = sqrt(tx * tx + ty * ty + tz * tz);
    if (!(*load > fmin)) return 1;
    return 0;
}

/* u: right points and forces (6k), r_valid, left (6k), l_valid; y: CogEstimator port order. */
int hf_cog_step(const double *P, const double *u, double *y) {
    int k = P[G_CONTACTS] == 2.0 ? 2 : 1, n = 6 * k + 1, i, j, o;
    const double *right = u, *left = u + n;
    double c_r[6], c_l[6], a_r[3], a_l[3], tot_r[3], tot_l[3], w_r, w_l;
    double dx, dy, dz, sep, ux, uy, uz, l_rl, lever_r, lever_l, by_r[3], by_l[3], g[3];
    double mx = 0.0, my = 0.0, mz = 0.0, mres, fres = 0.0, out[31];
    double fmin = P[G_MIN_FORCE];
    if (u[n - 1] < 0.5 || u[2 * n - 1] < 0.5) return HF_INPUT_INVALID;
    for (i = 0; i < 6 * k; i++)
        if (!(isfinite(right[i]) && isfinite(left[i]))) return HF_PYTHON;
    if (cog_arm(right, k, P[G_RADIUS], fmin, c_r, a_r, tot_r, &w_r)) return HF_PYTHON;
    if (cog_arm(left, k, P[G_RADIUS], fmin, c_l, a_l, tot_l, &w_l)) return HF_PYTHON;
    for (i = 0; i < 3; i++)
        if (!(isfinite(a_r[i]) && isfinite(a_l[i]))) return HF_PYTHON;
    if (!isfinite(w_r + w_l)) return HF_PYTHON;
    dx = a_l[0] - a_r[0];
    dy = a_l[1] - a_r[1];
    dz = a_l[2] - a_r[2];
    sep = sqrt(dx * dx + dy * dy + dz * dz);
    if (!(sep > P[G_MIN_SEPARATION])) return HF_PYTHON;
    ux = dx / sep;
    uy = dy / sep;
    uz = dz / sep;
    l_rl = P[G_HAS_DISTANCE] == 1.0 ? P[G_DISTANCE] : sep;
    lever_r = w_l / (w_r + w_l) * l_rl;
    lever_l = w_r / (w_r + w_l) * l_rl;
    by_r[0] = a_r[0] + lever_r * ux;
    by_r[1] = a_r[1] + lever_r * uy;
    by_r[2] = a_r[2] + lever_r * uz;
    by_l[0] = a_l[0] - lever_l * ux;
    by_l[1] = a_l[1] - lever_l * uy;
    by_l[2] = a_l[2] - lever_l * uz;
    g[0] = 0.5 * (by_r[0] + by_l[0]);
    g[1] = 0.5 * (by_r[1] + by_l[1]);
    g[2] = 0.5 * (by_r[2] + by_l[2]);
    for (j = 0; j < 2; j++) {
        const double *side = j == 0 ? right : left;
        for (i = 0; i < k; i++) {
            const double *p = side + 6 * i, *f = side + 6 * i + 3;
            double rx = p[0] - g[0], ry = p[1] - g[1], rz = p[2] - g[2];
            mx += ry * f[2] - rz * f[1];
            my += rz * f[0] - rx * f[2];
            mz += rx * f[1] - ry * f[0];
        }
    }
    mres = sqrt(mx * mx + my * my + mz * mz);
    if (P[G_HAS_MASS] == 1.0) {
        double mass = P[G_MASS];
        const double *gr = P + G_GRAVITY;
        double ex = tot_r[0] + tot_l[0] - mass * gr[0];
        double ey = tot_r[1] + tot_l[1] - mass * gr[1];
        double ez = tot_r[2] + tot_l[2] - mass * gr[2];
        fres = sqrt(ex * ex + ey * ey + ez * ez);
        if (!isfinite(fres)) return HF_PYTHON;
    }
    if (!isfinite(mres)) return HF_PYTHON;
    for (i = 0; i < 3; i++)
        if (!(isfinite(g[i]) && isfinite(by_r[i]) && isfinite(by_l[i]))) return HF_PYTHON;
    if (P[G_HAS_LENGTH] == 1.0) {
        double half = 0.5 * P[G_LENGTH];
        if ((lever_r > lever_l ? lever_r : lever_l) > half * (1.0 + 1e-9)) return HF_PYTHON;
        if (isnan(lever_r) || isnan(lever_l)) return HF_PYTHON;
    }
    /* every output is computed and checked before y is written: on HF_PYTHON, y still holds
     * the last valid estimate (the held outputs) */
    for (i = 0; i < 3; i++) {
        out[i] = g[i];
        out[3 + i] = by_r[i];
        out[6 + i] = by_l[i];
    }
    o = 9;
    if (k == 2) {
        for (i = 0; i < 2; i++) { /* per-contact estimates: right A, B */
            out[o++] = c_r[3 * i] + lever_r * ux;
            out[o++] = c_r[3 * i + 1] + lever_r * uy;
            out[o++] = c_r[3 * i + 2] + lever_r * uz;
        }
        for (i = 0; i < 2; i++) { /* then left A, B */
            out[o++] = c_l[3 * i] - lever_l * ux;
            out[o++] = c_l[3 * i + 1] - lever_l * uy;
            out[o++] = c_l[3 * i + 2] - lever_l * uz;
        }
        for (i = 9; i < o; i++)
            if (!isfinite(out[i])) return HF_PYTHON;
    }
    out[o++] = lever_r;
    out[o++] = lever_l;
    out[o++] = w_r;
    out[o++] = w_l;
    out[o++] = mres;
    out[o++] = fres;
    for (i = 0; i < o; i++) y[i] = out[i];
    y[o] = 1.0;
    return HF_OK;
}

/* ForceTorqueSensor.output (hfcosim/estimation/sensor.py) with FTSensorModel.measure_values
 * (hal/ftmodel.py): the same expressions in the same order; noise: the block of standard
 * normals drawn by the model's generator, six per sample in axis order. */
int hf_ft_step(double *p, const double *u, double *y, const double *noise, double t) {
    int i;
    double index = floor((t - p[S_T0]) * p[S_RATE] + 1e-9);
    if (!(p[S_HAVE_INDEX] != 0.0 && index == p[S_INDEX])) {
        double out[6];
        int error = 0, saturated = 0;
        double sum = u[0] + u[1] + u[2] + u[3] + u[4] + u[5];
        if (p[S_PASS] != 0.0 && isfinite(sum)) {
            for (i = 0; i < 6; i++) out[i] = u[i] + 0.0;
        } else {
            const double *n = 0;
            if (p[S_NOISY] != 0.0) {
                if (p[S_NEXT] >= p[S_ROWS]) return HF_NOISE;
                n = noise + 6 * (long)p[S_NEXT];
                p[S_NEXT] += 1.0;
            }
            for (i = 0; i < 6; i++) {
                double v = u[i], m;
                if (!isfinite(v)) { error = 1; break; }
                m = v + p[S_BIAS + i] + (n ? n[i] : 0.0) * p[S_SIGMA + i];
                if (fabs(m) > p[S_RATED + i]) saturated = 1;
                if (p[S_QUANTISE] != 0.0) {
                    double c = nearbyint(m / p[S_LSB + i]);
                    if (c < p[S_LO]) { c = p[S_LO]; saturated = 1; }
                    else if (c > p[S_HI]) { c = p[S_HI]; saturated = 1; }
                    out[i] = c * p[S_LSB + i];
                } else {
                    out[i] = m;
                }
            }
            if (error) { for (i = 0; i < 6; i++) out[i] = 0.0; saturated = 0; }
        }
        p[S_HAVE_INDEX] = 1.0;
        p[S_INDEX] = index;
        p[S_SAMPLES] += 1.0;
        p[S_ERRORS] += error;
        p[S_SATURATED] += saturated;
        for (i = 0; i < 6; i++) p[S_HELD + i] = out[i];
        p[S_HELD + 6] = error ? 0.0 : 1.0;
        p[S_HELD + 7] = p[S_SAMPLES];
        p[S_HELD + 8] = saturated ? 1.0 : 0.0;
    }
    for (i = 0; i < 9; i++) y[i] = p[S_HELD + i];
    return HF_OK;
}

/* WrenchFilter.output (hfcosim/estimation/components.py) for a held sample or the next valid
 * one while the bank (hfcosim/estimation/kalman.py, KalmanBank.update) reads its gain from the
 * precomputed sequence (not its last entry) or runs at the steady gain; anything else gives
 * HF_PYTHON.  seq: the (6, n) gains per sample of the precomputed sequence.  With the smoother,
 * the valid samples go to zlog and the grid's sample indices to glog (taken over by the
 * component's lists on its Python path); full logs give HF_PYTHON. */
int hf_kf_step(double *p, const double *u, double *y, const double *seq, double *zlog, double *glog) {
    int i, mode = (int)p[K_MODE];
    double s = u[7];
    int rts = p[K_RTS] != 0.0;
    if (rts && !(p[K_GRID] < p[K_CAP] && p[K_PENDING] < p[K_CAP])) return HF_PYTHON;  /* the logs are full */
    if (p[K_HAVE_SEQ] != 0.0 && s == p[K_LAST_SEQ]) {
        if (rts) { glog[(long)p[K_GRID]] = p[K_TOTAL] - 1.0; p[K_GRID] += 1.0; }
        for (i = 0; i < 7; i++) y[i] = p[K_OUT + i];
        return HF_OK;
    }
    if (mode == 0 || p[K_HAVE_SEQ] == 0.0 || s - p[K_LAST_SEQ] != 1.0 || !(u[6] >= 0.5)
        || !isfinite(u[0] + u[1] + u[2] + u[3] + u[4] + u[5]))
        return HF_PYTHON;
    {
        const double *g;
        int n = (int)p[K_N];
        double *x = p + K_X, *v = p + K_V, dt = p[K_DT];
        if (mode == 1) {
            if (!(p[K_K] + 1.0 < p[K_SEQ_LEN])) return HF_PYTHON;  /* the end of the sequence */
            g = seq + (long)p[K_K] * 6 * n;
        } else {
            g = p + K_STEADY;
        }
        p[K_K] += 1.0;
        if (n == 1) {
            for (i = 0; i < 6; i++) x[i] += g[i] * (u[i] - x[i]);
        } else {
            for (i = 0; i < 6; i++) {
                double xp = x[i] + dt * v[i];
                double innovation = u[i] - xp;
                x[i] = xp + g[2 * i] * innovation;
                v[i] += g[2 * i + 1] * innovation;
            }
        }
    }
    p[K_LAST_SEQ] = s;
    p[K_UPDATES] += 1.0;
    if (rts) {
        double *row = zlog + 6 * (long)p[K_PENDING];
        for (i = 0; i < 6; i++) row[i] = u[i];
        p[K_PENDING] += 1.0;
        p[K_TOTAL] += 1.0;
        glog[(long)p[K_GRID]] = p[K_TOTAL] - 1.0;
        p[K_GRID] += 1.0;
    }
    for (i = 0; i < 6; i++) p[K_OUT + i] = p[K_X + i];
    p[K_OUT + 6] = 1.0;
    for (i = 0; i < 7; i++) y[i] = p[K_OUT + i];
    return HF_OK;
}

/* The four steps as kernels of the FMU stepper: int kernel(context, u, y, t, h), the context
 * an hf_ch3_fused.  Each makes what the component's output makes when its compiled step
 * succeeds (the contact estimator: with the poses of new joint angles) and returns 0;
 * everything else returns HF_PYTHON, the hand-back status (hfcosim.fmu.stepper.Kernel):
 * the stepper stops, the component's Python path makes the step, the stepper goes on. */
int hf_contact_fused(void *context, const double *u, double *y, double t, double h) {
    hf_ch3_fused *c = (hf_ch3_fused *)context;
    int rc = hf_contact_step(c->p, u, y);
    (void)t;
    (void)h;
    if (rc == HF_POSES) {
        hf_contact_poses(c->p, u, c->aux);
        rc = hf_contact_step(c->p, u, y);
    }
    if (rc != HF_OK) return HF_PYTHON;
    c->ok += 1;
    return 0;
}

int hf_cog_fused(void *context, const double *u, double *y, double t, double h) {
    hf_ch3_fused *c = (hf_ch3_fused *)context;
    (void)t;
    (void)h;
    if (hf_cog_step(c->p, u, y) != HF_OK) return HF_PYTHON;
    c->ok += 1;
    return 0;
}

int hf_ft_fused(void *context, const double *u, double *y, double t, double h) {
    hf_ch3_fused *c = (hf_ch3_fused *)context;
    (void)h;
    return hf_ft_step(c->p, u, y, c->aux, t) == HF_OK ? 0 : HF_PYTHON;
}

int hf_kf_fused(void *context, const double *u, double *y, double t, double h) {
    hf_ch3_fused *c = (hf_ch3_fused *)context;
    (void)t;
    (void)h;
    return hf_kf_step(c->p, u, y, c->aux, c->zlog, c->glog) == HF_OK ? 0 : HF_PYTHON;
}
