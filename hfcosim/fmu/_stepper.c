/* _stepper.c - the FMU side of one co-simulation phase in one call (hfcosim.fmu.stepper).
 *
 * The master hands over a run of consecutive co-simulation FMUs of one phase as a list of
 * operations. Each operation copies connection values inside the master's signal array
 * (signals[dst[i]] = signals[src[i]]) and then makes the FMI calls of one FMU that the
 * Python path of hfcosim.fmu.component.FMUComponent makes, in the same order:
 *
 *   output phase:  [copies] [set the inputs (direct feedthrough only)] get the outputs
 *   advance phase: [copies] set the inputs, do the step
 *
 * An input set is skipped when the inputs are bit for bit the values last set (the Python
 * path does the same). An operation may instead call a compiled component's kernel,
 * kernel(context, u, y, t, h) (hf_kernel_t), in the phase it belongs to; a nonzero return
 * stops the run like a failed FMI call, except the operation's hand-back status: that one
 * stops the run so that the caller runs the component's Python path for this step and
 * then resumes the run at the next operation (hf_stepper_run's start). Every status is
 * checked as the Python path checks it: the first one above Warning (1) stops the run,
 * and the plan says which operation, which call and which status, so that the caller
 * raises the error the Python path raises. FMI 3.0 doStep's terminateSimulation stops the
 * run the same way.
 *
 * The FMI functions are called through the pointers the FMU's library exports (fmpy loads
 * the library, instantiates, initialises and terminates). */
#ifdef HF_PYTHON_MODULE
#define PY_SSIZE_T_CLEAN
#include <Python.h> /* first, as the Python documentation asks */
#endif
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef int (*fmi2_set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi2_get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_do_step_t)(void *, double, double, int);
typedef int (*fmi3_set_float64_t)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*fmi3_get_float64_t)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*fmi3_do_step_t)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* What an operation does (bits of hf_op.what) and which call failed (hf_plan.failed_call). */
#define HF_SET 1
#define HF_GET 2
#define HF_STEP 4
#define HF_TERMINATE 8 /* failed_call only: fmi3DoStep asked to terminate */
#define HF_KERNEL 16   /* call op->kernel */
#define HF_HANDBACK 32 /* failed_call only: the kernel handed its step back to Python */

/* A compiled component's step: its inputs u and outputs y in the master's signal array. */
typedef int (*hf_kernel_t)(void *context, const double *u, double *y, double t, double h);

/* One FMU instance (mirrored by hfcosim.fmu.stepper.Fmu). */
typedef struct {
    void *instance;
    void *set_real, *get_real, *do_step;
    const unsigned int *vr_in, *vr_out;
    double *u, *y;   /* its inputs and outputs in the master's signal array */
    double *last;    /* the inputs last set (n_in doubles) */
    int64_t n_in, n_out;
    int32_t fmi3;
    int32_t have_last; /* 0 until the first successful input set */
} hf_fmu;

/* One operation (mirrored by hfcosim.fmu.stepper.Op). */
typedef struct {
    hf_fmu *fmu;              /* NULL: copies only, or a kernel */
    const int64_t *src, *dst; /* copies made before the calls */
    int64_t n_copy;
    int32_t what;             /* HF_SET | HF_GET | HF_STEP, or HF_KERNEL */
    int32_t handback;         /* HF_KERNEL: the nonzero status that hands the step back (0: none) */
    void *kernel, *context;   /* HF_KERNEL: kernel(context, u, y, t, h) */
    double *u, *y;
} hf_op;

/* A run of operations (mirrored by hfcosim.fmu.stepper.Plan). */
typedef struct {
    hf_op *ops;
    double *signals;
    int64_t n_ops;
    int64_t failed_op;     /* out: the operation whose call failed (or handed its step back) */
    int32_t failed_call;   /* out: HF_SET, HF_GET, HF_STEP, HF_TERMINATE, HF_KERNEL or HF_HANDBACK */
    int32_t failed_status; /* out: the FMI status returned */
} hf_plan;

static int set_inputs(hf_fmu *f)
{
    int status;
    size_t n = (size_t)f->n_in;

    if (f->have_last && memcmp(f->last, f->u, n * sizeof(double)) == 0) {
        return 0;
    }
    if (f->fmi3) {
        status = ((fmi3_set_float64_t)f->set_real)(f->instance, f->vr_in, n, f->u, n);
    } else {
        status = ((fmi2_set_real_t)f->set_real)(f->instance, f->vr_in, n, f->u);
    }
    if (status <= 1) {
        memcpy(f->last, f->u, n * sizeof(double));
        f->have_last = 1;
    }
    return status;
}

static int get_outputs(hf_fmu *f)
{
    size_t n = (size_t)f->n_out;

    if (f->fmi3) {
        return ((fmi3_get_float64_t)f->get_real)(f->instance, f->vr_out, n, f->y, n);
    }
    return ((fmi2_get_real_t)f->get_real)(f->instance, f->vr_out, n, f->y);
}

#define FAIL(k, call, st)                \
    do {                                 \
        plan->failed_op = (k);           \
        plan->failed_call = (call);      \
        plan->failed_status = (st);      \
        return 1;                        \
    } while (0)

/* Run operations start .. n_ops - 1 of the plan at communication point t with step h (h is
 * used by HF_STEP and the kernels only). Returns 0; 1 with failed_op, failed_call and
 * failed_status set after a failure; 2 when operation failed_op handed its step back
 * (failed_call HF_HANDBACK): the caller runs that component's Python path and resumes at
 * failed_op + 1. */
int hf_stepper_run(hf_plan *plan, int64_t start, double t, double h)
{
    double *s = plan->signals;
    int64_t k, i;
    int status;

    for (k = start; k < plan->n_ops; k++) {
        const hf_op *op = &plan->ops[k];
        hf_fmu *f = op->fmu;

        for (i = 0; i < op->n_copy; i++) {
            s[op->dst[i]] = s[op->src[i]];
        }
        if (op->what & HF_KERNEL) {
            status = ((hf_kernel_t)op->kernel)(op->context, op->u, op->y, t, h);
            if (status != 0) {
                if (status == op->handback) {
                    plan->failed_op = k;
                    plan->failed_call = HF_HANDBACK;
                    plan->failed_status = status;
                    return 2;
                }
                FAIL(k, HF_KERNEL, status);
            }
            continue;
        }
        if (f == NULL) {
            continue;
        }
        if ((op->what & HF_SET) && f->n_in > 0) {
            status = set_inputs(f);
            if (status > 1) {
                FAIL(k, HF_SET, status);
            }
        }
        if ((op->what & HF_GET) && f->n_out > 0) {
            status = get_outputs(f);
            if (status > 1) {
                FAIL(k, HF_GET, status);
            }
        }
        if (op->what & HF_STEP) {
            if (f->fmi3) {
                bool event = false, terminate = false, early = false;
                double last_time = 0.0;

                status = ((fmi3_do_step_t)f->do_step)(f->instance, t, h, true, &event, &terminate,
                                                       &early, &last_time);
                if (status > 1) {
                    FAIL(k, HF_STEP, status);
                }
                if (terminate) {
                    FAIL(k, HF_TERMINATE, status);
                }
            } else {
                status = ((fmi2_do_step_t)f->do_step)(f->instance, t, h, 1);
                if (status > 1) {
                    FAIL(k, HF_STEP, status);
                }
            }
        }
    }
    return 0;
}

/* Whole steps of the master in one call (mirrored by hfcosim.fmu.stepper.Loop): when every
 * component of a system is in the output plan and in the advance plan, the master's step is
 *
 *   t = t0 + k h; run the output plan at t; record (every `every` steps); run the advance plan
 *
 * and hf_stepper_steps runs steps k .. stop - 1 of it, the master deciding the stop so that
 * every step at which Python has something to do (a buffer flush, the periodic finiteness
 * check and progress report, the last step) is still run by the master itself. A kernel
 * that hands its step back stops the loop too (failed 4 or 5, k the step): the caller
 * finishes that step and goes on. */
typedef struct {
    hf_plan *output, *advance;
    const int64_t *rec_idx; /* the recorded signals */
    double *rec;            /* the recorder's rows (row-major, n_rec columns) */
    double *times;          /* the recorder's times */
    double t0, h;
    int64_t n_rec;
    int64_t rows;           /* the rows of the buffers: a row past them is never written */
    int64_t every;          /* record when k % every == 0 */
    int64_t k;              /* out: the step reached (the failed step after a failure) */
    int64_t row;            /* out: the next row of the buffers */
    int32_t failed;         /* out: 0, 1 (the output plan failed), 2 (the advance plan), 3 (no row left),
                             * 4 (a hand-back in the output plan), 5 (in the advance plan) */
    int32_t reserved;
} hf_loop;

/* Run steps k .. stop - 1, recording into row `row` on; returns loop->failed. */
int hf_stepper_steps(hf_loop *loop, int64_t k, int64_t stop, int64_t row)
{
    const double *s = loop->output->signals;
    const int64_t *idx = loop->rec_idx;
    int64_t n_rec = loop->n_rec, every = loop->every, i;
    int ran;

    loop->failed = 0;
    for (; k < stop; k++) {
        double t = loop->t0 + (double)k * loop->h; /* as the master computes it: t0 + k * h */

        ran = hf_stepper_run(loop->output, 0, t, 0.0);
        if (ran) {
            loop->failed = ran == 2 ? 4 : 1;
            break;
        }
        if (k % every == 0) {
            double *r = loop->rec + row * n_rec;

            if (row >= loop->rows) { /* the caller's stop is wrong: stop before writing */
                loop->failed = 3;
                break;
            }
            for (i = 0; i < n_rec; i++) {
                r[i] = s[idx[i]];
            }
            loop->times[row] = t;
            row++;
        }
        ran = hf_stepper_run(loop->advance, 0, t, loop->h);
        if (ran) {
            loop->failed = ran == 2 ? 5 : 2;
            break;
        }
    }
    loop->k = k;
    loop->row = row;
    return loop->failed;
}

/* Layout checks for the ctypes mirrors: sizes of the four structs. */
int hf_stepper_sizes(int which)
{
    switch (which) {
    case 0: return (int)sizeof(hf_fmu);
    case 1: return (int)sizeof(hf_op);
    case 2: return (int)sizeof(hf_plan);
    case 3: return (int)sizeof(hf_loop);
    default: return -1;
    }
}

#ifdef HF_PYTHON_MODULE
/* The same run as a CPython extension function (built with -DHF_PYTHON_MODULE): a call costs
 * about a tenth of a ctypes call. run(plan_address, fail, t[, h]): None after a run that
 * succeeded; after a failure it calls fail(t, h), which raises the component's error; after a
 * hand-back it calls fail(t, h), which runs the component's Python path and returns, and
 * resumes the run at the next operation. */
static PyObject *py_run(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    hf_plan *plan;
    double t, h = 0.0;
    int64_t start = 0;
    int failed;

    (void)self;
    if (nargs != 3 && nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "run(plan_address, fail, t[, h])");
        return NULL;
    }
    plan = (hf_plan *)PyLong_AsVoidPtr(args[0]);
    t = PyFloat_AsDouble(args[2]);
    if (nargs == 4) {
        h = PyFloat_AsDouble(args[3]);
    }
    if (PyErr_Occurred()) {
        return NULL;
    }
    for (;;) {
        PyObject *result;

        /* other Python threads run meanwhile (as during a ctypes call): a CAN reader, a pacer */
        Py_BEGIN_ALLOW_THREADS
        failed = hf_stepper_run(plan, start, t, h);
        Py_END_ALLOW_THREADS
        if (!failed) {
            Py_RETURN_NONE;
        }
        result = PyObject_CallFunction(args[1], "dd", t, h);
        if (result == NULL) {
            return NULL;
        }
        Py_DECREF(result);
        if (failed != 2) {
            PyErr_SetString(PyExc_RuntimeError, "an FMU call failed and fail() raised nothing");
            return NULL;
        }
        start = plan->failed_op + 1;
    }
}

static PyMethodDef methods[] = {
    {"run", (PyCFunction)(void (*)(void))py_run, METH_FASTCALL, "Run a plan of FMU calls."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "hfcosim_fmu_stepper", NULL, -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_hfcosim_fmu_stepper(void);

PyMODINIT_FUNC PyInit_hfcosim_fmu_stepper(void)
{
    return PyModule_Create(&module);
}
#endif
