/* c_floor.c - the impedance_wall loop driven from C: the floor of the co-simulation cost.
 *
 * The same two FMU binaries the master drives (TwoLinkArm and Wall, FMI 2.0 co-simulation),
 * loaded with dlopen and called through their fmi2 functions; the ramp of the impedance
 * centre and the impedance controller (thesis eq. 2.4.2) in C, with the operations in the
 * order of hfcosim.control.references.Ramp2D and hfcosim.control.common.impedance_torque,
 * so that the trajectory equals the master's. One step, as the master's Gauss-Seidel step:
 *
 *   arm: get outputs; wall: set (x, y, xd, yd), get outputs; ramp; controller;
 *   arm: set (tau1, tau2, fx, fy), do step; wall: do step.
 *
 * No monitor, no recording. Built and run by benchmarks/bench_cosim.py, which writes the
 * specification to stdin (whitespace-separated):
 *
 *   for arm, then wall: library guid resource_uri n_params (vr value){n_params}
 *                       n_out vr{n_out} n_in vr{n_in}
 *   controller model: m1 m2 L1 L2 lc1 lc2 I1 I2 gravity; Md1 Md2 Dd1 Dd2 Kd1 Kd2
 *   ramp: x0 y0 x1 y1 t_start duration
 *   h steps
 *
 * and reads stdout: "us_per_step <the loop, wall clock>", "cpu_us_per_step <the loop, CPU time>",
 * "controller_us_per_step <ramp and controller, timed in a loop of their own after the run>",
 * then "arm <outputs after the last step>" and "wall <outputs>" (%.17g) for the check against
 * the master. The arm's outputs must start q1 q2 qd1 qd2 x y xd yd and its inputs be
 * tau1 tau2 fx fy; the wall's inputs x y xd yd and its outputs start fx fy. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#define MAXV 64
#define PI 3.141592653589793 /* Python's math.pi */

#ifndef C_FLOOR_KERNELS /* the driver; the kernels build (-DC_FLOOR_KERNELS) has no main */
typedef struct {
    void *lib;
    fmi2Component c;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2ValueReference vr_out[MAXV], vr_in[MAXV];
    size_t n_out, n_in;
    double y[MAXV], u[MAXV];
} fmu_t;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;

    (void)env;
    (void)category;
    if (status <= fmi2Warning) {
        return;
    }
    fprintf(stderr, "%s: ", name);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fprintf(stderr, "\n");
}

static void die(const char *what, const char *detail)
{
    fprintf(stderr, "c_floor: %s%s%s\n", what, detail ? ": " : "", detail ? detail : "");
    exit(2);
}

static void check(fmi2Status status, const char *what)
{
    if (status > fmi2Warning) {
        die(what, "failed");
    }
}

static void *symbol(void *lib, const char *name)
{
    void *f = dlsym(lib, name);

    if (f == NULL) {
        die("missing symbol", name);
    }
    return f;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void load(fmu_t *f, const char *name, double h_start)
{
    char path[4096], guid[256], uri[4096];
    size_t n, i, vr;
    double value;
    fmi2InstantiateTYPE *instantiate;

    if (scanf("%4095s %255s %4095s %zu", path, guid, uri, &n) != 4) {
        die("bad specification", name);
    }
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        die("dlopen", dlerror());
    }
    instantiate = (fmi2InstantiateTYPE *)symbol(f->lib, "fmi2Instantiate");
    f->set_real = (fmi2SetRealTYPE *)symbol(f->lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)symbol(f->lib, "fmi2GetReal");
    f->do_step = (fmi2DoStepTYPE *)symbol(f->lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)symbol(f->lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)symbol(f->lib, "fmi2FreeInstance");
    f->c = instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (f->c == NULL) {
        die("fmi2Instantiate failed", name);
    }
    check(((fmi2SetupExperimentTYPE *)symbol(f->lib, "fmi2SetupExperiment"))(
              f->c, fmi2False, 0.0, h_start, fmi2False, 0.0), "fmi2SetupExperiment");
    for (i = 0; i < n; i++) {
        fmi2ValueReference r;

        if (scanf("%zu %lf", &vr, &value) != 2) {
            die("bad parameter", name);
        }
        r = (fmi2ValueReference)vr;
        check(f->set_real(f->c, &r, 1, &value), "fmi2SetReal (parameter)");
    }
    check(((fmi2EnterInitializationModeTYPE *)symbol(f->lib, "fmi2EnterInitializationMode"))(f->c),
          "fmi2EnterInitializationMode");
    check(((fmi2ExitInitializationModeTYPE *)symbol(f->lib, "fmi2ExitInitializationMode"))(f->c),
          "fmi2ExitInitializationMode");
    if (scanf("%zu", &f->n_out) != 1 || f->n_out > MAXV) {
        die("bad outputs", name);
    }
    for (i = 0; i < f->n_out; i++) {
        if (scanf("%zu", &vr) != 1) {
            die("bad output", name);
        }
        f->vr_out[i] = (fmi2ValueReference)vr;
    }
    if (scanf("%zu", &f->n_in) != 1 || f->n_in > MAXV) {
        die("bad inputs", name);
    }
    for (i = 0; i < f->n_in; i++) {
        if (scanf("%zu", &vr) != 1) {
            die("bad input", name);
        }
        f->vr_in[i] = (fmi2ValueReference)vr;
    }
}

#endif /* C_FLOOR_KERNELS */

typedef struct {
    double m1, m2, L1, L2, lc1, lc2, I1, I2, gravity;
    double md1, md2, dd1, dd2, kd1, kd2;
    double x0, y0, x1, y1, t_start, duration;
} ctrl_t;

/* Ramp2D.output: the impedance centre (x, y) at t. */
static void ramp(const ctrl_t *p, double t, double *xc, double *yc)
{
    double tau = fmin(fmax((t - p->t_start) / p->duration, 0.0), 1.0);
    double s = 0.5 * (1.0 - cos(PI * tau));

    *xc = p->x0 + s * (p->x1 - p->x0);
    *yc = p->y0 + s * (p->y1 - p->y0);
}

/* TwoLinkArm.terms and impedance_torque (eq. 2.4.2). Returns 1 at a singular Jacobian. */
static int torque(const ctrl_t *p, double q1, double q2, double qd1, double qd2, double fx, double fy,
                  double xc, double yc, double *tau1, double *tau2)
{
    double c1 = cos(q1), s1 = sin(q1), c2 = cos(q2), s2 = sin(q2);
    double c12 = cos(q1 + q2), s12 = sin(q1 + q2);
    double a = p->m2 * p->L1 * p->lc2;
    double M22 = p->m2 * p->lc2 * p->lc2 + p->I2;
    double M12 = M22 + a * c2;
    double M11 = p->m1 * pow(p->lc1, 2.0) + p->I1 + p->m2 * p->L1 * p->L1 + M22 + 2.0 * a * c2;
    double h = -a * s2;
    double g2 = p->m2 * p->lc2 * p->gravity * c12;
    double g1 = (p->m1 * p->lc1 + p->m2 * p->L1) * p->gravity * c1 + g2;
    double x = p->L1 * c1 + p->L2 * c12, y = p->L1 * s1 + p->L2 * s12;
    double J12 = -p->L2 * s12, J22 = p->L2 * c12;
    double J11 = -p->L1 * s1 + J12, J21 = p->L1 * c1 + J22;
    double w12 = qd1 + qd2;
    double Jd12 = -p->L2 * c12 * w12, Jd22 = -p->L2 * s12 * w12;
    double Jd11 = -p->L1 * c1 * qd1 + Jd12, Jd21 = -p->L1 * s1 * qd1 + Jd22;
    double vx = J11 * qd1 + J12 * qd2, vy = J21 * qd1 + J22 * qd2;
    double ex = p->kd1 * (x - xc), ey = p->kd2 * (y - yc);
    double ax = (-p->dd1 * vx - ex + fx + 0.0) / p->md1 - (Jd11 * qd1 + Jd12 * qd2);
    double ay = (-p->dd2 * vy - ey + fy + 0.0) / p->md2 - (Jd21 * qd1 + Jd22 * qd2);
    double det = J11 * J22 - J12 * J21, a1, a2;

    if (fabs(det) < 1e-9) {
        return 1;
    }
    a1 = (J22 * ax - J12 * ay) / det;
    a2 = (-J21 * ax + J11 * ay) / det;
    *tau1 = M11 * a1 + M12 * a2 + h * qd2 * qd1 + h * (qd1 + qd2) * qd2 + g1 - (J11 * fx + J21 * fy);
    *tau2 = M12 * a1 + M22 * a2 - h * qd1 * qd1 + g2 - (J12 * fx + J22 * fy);
    return 0;
}

/* The ramp and the controller as stepper kernels (hfcosim.fmu.stepper.KERNEL_TYPE), for the
 * benchmark's variant of the master with them compiled: u and y are the component's ports. */
int c_floor_ramp_output(void *context, const double *u, double *y, double t, double h)
{
    const ctrl_t *p = (const ctrl_t *)context;
    double tau = fmin(fmax((t - p->t_start) / p->duration, 0.0), 1.0);
    double ds = (0.0 < tau && tau < 1.0) ? 0.5 * PI * sin(PI * tau) / p->duration : 0.0;

    (void)u;
    (void)h;
    ramp(p, t, &y[0], &y[1]);
    y[2] = ds * (p->x1 - p->x0);
    y[3] = ds * (p->y1 - p->y0);
    return 0;
}

/* ImpedanceController.output: u = q1 q2 qd1 qd2 fx fy xc yc, y = tau1 tau2; 1 at a singular
 * Jacobian, 2 at a non-finite torque (the Python path's two errors). */
int c_floor_impedance_output(void *context, const double *u, double *y, double t, double h)
{
    double tau1, tau2;

    (void)t;
    (void)h;
    if (torque((const ctrl_t *)context, u[0], u[1], u[2], u[3], u[4], u[5], u[6], u[7], &tau1, &tau2)) {
        return 1;
    }
    if (!(isfinite(tau1) && isfinite(tau2))) {
        return 2;
    }
    y[0] = tau1;
    y[1] = tau2;
    return 0;
}

#ifndef C_FLOOR_KERNELS
static double clock_s(clockid_t clock)
{
    struct timespec ts;

    clock_gettime(clock, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now(void)
{
    return clock_s(CLOCK_MONOTONIC);
}

int main(void)
{
    fmu_t arm, wall;
    ctrl_t p;
    double h, start, cpu_start, ctrl_time, elapsed, cpu, c0;
    volatile double sink = 0.0; /* keeps the controller-only loop from being optimised away */
    long steps, k;
    size_t i;

    memset(&arm, 0, sizeof arm);
    memset(&wall, 0, sizeof wall);
    load(&arm, "arm", 0.0);
    load(&wall, "wall", 0.0);
    if (arm.n_out < 8 || arm.n_in != 4 || wall.n_in != 4 || wall.n_out < 2) {
        die("unexpected ports", NULL);
    }
    if (scanf("%lf %lf %lf %lf %lf %lf %lf %lf %lf", &p.m1, &p.m2, &p.L1, &p.L2, &p.lc1, &p.lc2,
              &p.I1, &p.I2, &p.gravity) != 9 ||
        scanf("%lf %lf %lf %lf %lf %lf", &p.md1, &p.md2, &p.dd1, &p.dd2, &p.kd1, &p.kd2) != 6 ||
        scanf("%lf %lf %lf %lf %lf %lf", &p.x0, &p.y0, &p.x1, &p.y1, &p.t_start, &p.duration) != 6 ||
        scanf("%lf %ld", &h, &steps) != 2 || steps < 1) {
        die("bad specification", "controller, ramp or run");
    }
    start = now();
    cpu_start = clock_s(CLOCK_PROCESS_CPUTIME_ID);
    for (k = 0; k < steps; k++) {
        double t = (double)k * h, xc, yc, tau1, tau2;

        check(arm.get_real(arm.c, arm.vr_out, arm.n_out, arm.y), "arm fmi2GetReal");
        for (i = 0; i < 4; i++) {
            wall.u[i] = arm.y[4 + i]; /* x, y, xd, yd */
        }
        check(wall.set_real(wall.c, wall.vr_in, 4, wall.u), "wall fmi2SetReal");
        check(wall.get_real(wall.c, wall.vr_out, wall.n_out, wall.y), "wall fmi2GetReal");
        ramp(&p, t, &xc, &yc);
        if (torque(&p, arm.y[0], arm.y[1], arm.y[2], arm.y[3], wall.y[0], wall.y[1], xc, yc,
                   &tau1, &tau2)) {
            die("arm Jacobian singular", NULL);
        }
        arm.u[0] = tau1;
        arm.u[1] = tau2;
        arm.u[2] = wall.y[0];
        arm.u[3] = wall.y[1];
        check(arm.set_real(arm.c, arm.vr_in, 4, arm.u), "arm fmi2SetReal");
        check(arm.do_step(arm.c, t, h, fmi2True), "arm fmi2DoStep");
        check(wall.do_step(wall.c, t, h, fmi2True), "wall fmi2DoStep");
    }
    elapsed = now() - start;
    cpu = clock_s(CLOCK_PROCESS_CPUTIME_ID) - cpu_start;
    /* the ramp and the controller alone, timed in a loop of their own (a clock read around
     * each call in the loop above would add about as much as they cost): the same number of
     * calls at the same times, on the arm's and the wall's outputs at the end */
    c0 = now();
    for (k = 0; k < steps; k++) {
        double xc, yc, tau1, tau2;

        ramp(&p, (double)k * h, &xc, &yc);
        torque(&p, arm.y[0], arm.y[1], arm.y[2], arm.y[3], wall.y[0], wall.y[1], xc, yc, &tau1, &tau2);
        sink += tau1 + tau2;
    }
    ctrl_time = now() - c0;
    /* the outputs at the end of the run, t = steps * h */
    check(arm.get_real(arm.c, arm.vr_out, arm.n_out, arm.y), "arm fmi2GetReal");
    for (i = 0; i < 4; i++) {
        wall.u[i] = arm.y[4 + i];
    }
    check(wall.set_real(wall.c, wall.vr_in, 4, wall.u), "wall fmi2SetReal");
    check(wall.get_real(wall.c, wall.vr_out, wall.n_out, wall.y), "wall fmi2GetReal");
    printf("us_per_step %.6f\n", 1e6 * elapsed / (double)steps);
    printf("cpu_us_per_step %.6f\n", 1e6 * cpu / (double)steps);
    printf("controller_us_per_step %.6f\n", 1e6 * ctrl_time / (double)steps);
    printf("arm");
    for (i = 0; i < arm.n_out; i++) {
        printf(" %.17g", arm.y[i]);
    }
    printf("\nwall");
    for (i = 0; i < wall.n_out; i++) {
        printf(" %.17g", wall.y[i]);
    }
    printf("\n");
    arm.terminate(arm.c);
    wall.terminate(wall.c);
    arm.free_instance(arm.c);
    wall.free_instance(wall.c);
    return 0;
}
#endif /* C_FLOOR_KERNELS */
