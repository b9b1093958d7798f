"""The compiled computed-torque step with the QP tensions (``hf_ct_step``, ``hf_tension_qp``).

References: :func:`hfcosim.control.tension.qp_tensions` (quadprog) and
:meth:`CableComputedTorqueController.step` (the Python step), and, independently of both,
the KKT conditions of the two problems checked in exact rational arithmetic.  The QP has
6 (3 to 16) tensions, two equality rows and box bounds; the states are drawn so that
bounds are active (up to all six) and that some have no tension in the box producing the
torque (the relaxed problem).
"""

import ctypes
import math
from fractions import Fraction

import numpy as np
import pytest

from hfcosim.config import validate_table
from hfcosim.control import _kernel
from hfcosim.control.cable_baselines import CableComputedTorqueController
from hfcosim.control.tension import TensionLimits, qp_tensions
from hfcosim.control.velocity_field import CircleField
from hfcosim.cosim.builder import build_system, load_config
from hfcosim.errors import CompilerNotFoundError, ConfigError, SimulationError
from hfcosim.fmu import stepper
from hfcosim.models import TwoLinkArm
from hfcosim.models.cables import DEFAULT_ROUTING, CableArm, circle_path

from _runs import assert_close, assert_same, fused_names, wrap_output
from conftest import ROOT

LIB = _kernel.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler: the C kernel is not built")

ARM = TwoLinkArm(m1=0.5, m2=0.5, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=0.5 / 12, I2=0.5 / 12)
FIELD = CircleField((0.8, 0.8), 0.5, 0.2, 0.5, 0.2, 1)
PATH = circle_path(ARM, FIELD.centre, FIELD.radius, 720)
W = CableComputedTorqueController.relax_weight
REL = 1e-9
#: Relaxed steps (no tension in the box gives tau): the minimiser of w ||A T - tau||^2 +
#: ||T - T0||^2 with w = 1e6 moves by about w eps |A T - tau| ~ 1e-9 N when the data move
#: by one rounding, so two correct float solvers agree only to a few 1e-9 N; both are
#: checked against the exact rational solution (measured: quadprog and C within 2.1e-9 N).
RELAXED_ABS = 1e-8


def controller(distribution="qp", Kv=5.0, kernel="auto", routing=DEFAULT_ROUTING, limits=(0.0, 5.0)):
    c = CableComputedTorqueController("ctrl", ARM, CableArm(ARM, routing),
                                      TensionLimits(*limits, len(routing)), FIELD, Kv, distribution,
                                      kernel=kernel)
    c.setup(0.0, 1e-3)
    return c


def states(count, seed):
    """Near the task circle, joint speeds of three scales (small ones: mostly interior
    tensions; large ones: bounds active, often no tension in the box for tau)."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        q = PATH[rng.integers(len(PATH))] + rng.normal(scale=0.05, size=2)
        qd = rng.normal(scale=(0.3, 1.0, 3.0)[i % 3], size=2)
        yield float(q[0]), float(q[1]), float(qd[0]), float(qd[1])


def exact_solution(r1, r2, tau, lo, hi, ref, T, relaxed):
    """The exact minimiser for the active set of ``T`` (held: T_i on a bound), in rationals,
    and whether it satisfies every KKT condition exactly (feasible, multipliers >= 0).

    Equality problem: T_F = ref_F + A_F^T y, (A_F A_F^T) y = tau - A_W b_W - A_F ref_F,
    multiplier of a held bound s_i (T_i - ref_i - a_i.y) >= 0.  Relaxed problem: the same
    with A_F A_F^T + I/w, multiplier s_i (w a_i.(A T - tau) + T_i - ref_i) >= 0.
    """
    n = len(T)
    F = Fraction
    A = [[F(v) for v in r1], [F(v) for v in r2]]
    state = [1 if T[i] == lo[i] else -1 if T[i] == hi[i] else 0 for i in range(n)]
    free = [i for i in range(n) if not state[i]]
    x = [F(T[i]) if state[i] else None for i in range(n)]
    e = [F(tau[k]) - sum(A[k][i] * x[i] for i in range(n) if state[i])
         - sum(A[k][i] * F(ref[i]) for i in free) for k in range(2)]
    eps = 1 / F(W) if relaxed else F(0)
    m11 = eps + sum(A[0][i] ** 2 for i in free)
    m12 = sum(A[0][i] * A[1][i] for i in free)
    m22 = eps + sum(A[1][i] ** 2 for i in free)
    det = m11 * m22 - m12 * m12
    if det == 0:
        return None, False
    y1, y2 = (m22 * e[0] - m12 * e[1]) / det, (-m12 * e[0] + m11 * e[1]) / det
    for i in free:
        x[i] = F(ref[i]) + A[0][i] * y1 + A[1][i] * y2
    ok = all(F(lo[i]) <= x[i] <= F(hi[i]) for i in free)
    res = [sum(A[k][i] * x[i] for i in range(n)) - F(tau[k]) for k in range(2)]
    for i in range(n):
        if state[i]:
            if relaxed:
                g = F(W) * (A[0][i] * res[0] + A[1][i] * res[1]) + x[i] - F(ref[i])
            else:
                g = x[i] - F(ref[i]) - A[0][i] * y1 - A[1][i] * y2
            ok = ok and state[i] * g >= 0
    return np.array([float(v) for v in x]), ok


def random_problem(rng, k):
    n = 6 if k % 2 == 0 else int(rng.integers(3, 9))
    A = rng.normal(size=(2, n))
    if k % 5 == 0:  # two parallel columns (cables 1 and 2 of the routing act on joint 1 only)
        A[:, 1] = A[:, 0] * rng.uniform(0.5, 2.0)
    lo = rng.uniform(0.0, 1.0, n)
    hi = lo + rng.uniform(0.1, 5.0, n)
    tau = A @ rng.uniform(lo, hi) * rng.uniform(0.5, 2.5)   # from inside the box, scaled out
    ref = 0.5 * (lo + hi) if k % 3 else rng.uniform(-2.0, 8.0, n)
    return A, tau, lo, hi, ref


@needs_c
def test_tension_qp_equals_quadprog_and_the_exact_kkt_solution():
    rng = np.random.default_rng(2024)
    held = {}
    relaxed_checked = 0
    for k in range(3000):
        A, tau, lo, hi, ref = random_problem(rng, k)
        limits = TensionLimits(list(lo), list(hi), len(lo))
        Tq, feasible = qp_tensions(A, tau, limits, T_ref=ref)
        Tc, status, iterations = _kernel.tension_qp(LIB, A[0], A[1], tau, lo, hi, ref)
        assert status == int(feasible), (k, status, feasible)
        assert np.all(Tc >= lo) and np.all(Tc <= hi), k
        active = int(np.sum((Tc == lo) | (Tc == hi)))
        held[(status, active)] = held.get((status, active), 0) + 1
        if status == 1:
            assert np.all(np.abs(Tc - Tq) <= REL * np.maximum(1.0, np.abs(Tq))), (k, Tc, Tq)
            assert np.all(np.abs(A @ Tc - tau) <= 1e-9 * np.maximum(1.0, np.abs(tau))), k
        else:
            assert np.all(np.abs(Tc - Tq) <= RELAXED_ABS), (k, Tc, Tq)
        if status == 1 or relaxed_checked < 300:
            relaxed_checked += status == 0
            X, ok = exact_solution(A[0], A[1], tau, lo, hi, ref, Tc, relaxed=status == 0)
            assert ok, (k, status, Tc)        # the active set of T is the optimal one
            assert np.all(np.abs(Tc - X) <= (REL if status else RELAXED_ABS) * np.maximum(1.0, np.abs(X))), k
    # the cases that matter occur: interior, several bounds held with A T = tau, relaxed
    assert held.get((1, 0), 0) > 100
    assert sum(v for (s, a), v in held.items() if s == 1 and a >= 3) > 100
    assert sum(v for (s, a), v in held.items() if s == 0) > 300


@needs_c
def test_tension_qp_rejects_bad_sizes():
    with pytest.raises(ValueError, match="1 to 16"):
        _kernel.tension_qp(LIB, [1.0] * 17, [1.0] * 17, [0.0, 0.0], [0.0] * 17, [1.0] * 17, [0.5] * 17)


def close(a, b, tol):
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


@needs_c
@pytest.mark.parametrize("distribution", ["qp", "closed_form"])
def test_c_step_equals_python_step(distribution):
    counts = {}
    for Kv, seed in ((5.0, 1), (50.0, 2)):
        py = controller(distribution, Kv, kernel="python")
        k = _kernel.ComputedTorqueKernel(py, LIB)
        for i, s in enumerate(states(1000, seed)):
            p, c = py.step(*s), k.step(*s)
            assert p["saturated"] == c["saturated"], (Kv, i)
            relaxed = distribution == "qp" and p["saturated"]
            for a, b in zip(p["T"], c["T"]):
                assert abs(a - b) <= RELAXED_ABS if relaxed else close(a, b, REL), (Kv, i, p["T"], c["T"])
            for key in ("x", "y"):
                assert close(p[key], c[key], REL), (Kv, i, key)
            for a, b in zip(p["tau"], c["tau"]):
                assert close(a, b, REL), (Kv, i)
            assert p["violation"] == c["violation"] == 0.0
            if not p["saturated"]:   # |A T - tau| is rounding on an unflagged step
                assert c["torque_error"] < 1e-9 and p["torque_error"] < 1e-9, (Kv, i)
            if relaxed:
                assert close(p["torque_error"], c["torque_error"], 1e-6), (Kv, i)
            active = sum(t in (0.0, 5.0) for t in p["T"])
            counts[(p["saturated"], active)] = counts.get((p["saturated"], active), 0) + 1
    assert counts.get((False, 0), 0) > 100
    if distribution == "qp":
        # A T = tau met with bounds held, and no tension in the box for tau (relaxed)
        assert sum(v for (sat, a), v in counts.items() if not sat and a >= 1) > 80
        assert sum(v for (sat, a), v in counts.items() if not sat and a >= 2) > 25
        assert sum(v for (sat, a), v in counts.items() if sat) > 100
    else:
        assert sum(v for (sat, a), v in counts.items() if sat) > 100


def fixed_cable():
    """Cable 6 with T_min = T_max: quadprog gives up on such a box, the C step does not."""
    routing = DEFAULT_ROUTING
    c = CableComputedTorqueController("ctrl", ARM, CableArm(ARM, routing),
                                      TensionLimits([0.0] * 6, [5.0] * 5 + [0.0], 6), FIELD, 5.0, "qp")
    c.setup(0.0, 1e-3)
    return c


@needs_c
def test_errors_are_the_python_steps_exceptions():
    c = controller(kernel="python")
    k = _kernel.ComputedTorqueKernel(c, LIB)
    x = y = 0.8   # the circle centre: the field is undefined
    q2 = math.acos((x * x + y * y - 2.0) / 2.0)
    q1 = math.atan2(y, x) - math.atan2(math.sin(q2), 1.0 + math.cos(q2))
    shoulder = [[0, -0.15, 0.45, 1, 0.45, 0.0], [0, -0.15, -0.45, 1, 0.45, 0.0],
                [0, 0.1, 0.5, 1, 0.3, 0.0]]   # every cable over the shoulder: A(q) has rank 1
    rank = controller(kernel="python", routing=shoulder)
    cases = [(c, k, (q1, q2, 0.1, 0.0), "undefined at the circle centre"),
             (c, k, (0.3, 0.0, 0.0, 0.0), "arm Jacobian singular"),
             (rank, _kernel.ComputedTorqueKernel(rank, LIB), (*PATH[5], 0.0, 0.0), "lost rank")]
    for ctrl, kern, state, text in cases:
        with pytest.raises(SimulationError) as py:
            ctrl.step(*state)
        with pytest.raises(SimulationError) as cc:
            kern.step(*state)
        assert str(py.value) == str(cc.value) and text in str(py.value)


@needs_c
def test_a_fixed_tension_fails_clearly_in_python_and_is_solved_in_c():
    c = fixed_cable()
    state = (0.3027411640038264, 1.2220822417554356, -6.313398030256681, -1.7420991164683695)
    with pytest.raises(SimulationError, match="component 'ctrl': the tension QP \\(quadprog\\) failed"):
        CableComputedTorqueController.step(c, *state)
    k = _kernel.ComputedTorqueKernel(c, LIB)
    s = k.step(*state)
    assert s["T"][5] == 0.0 and s["violation"] == 0.0
    row1, row2, _ = c.cables.structure_rows(*state[:2])
    X, ok = exact_solution(row1, row2, s["tau"], [0.0] * 6, [5.0] * 5 + [0.0], c.limits.T0, s["T"],
                           relaxed=s["saturated"])
    assert ok and np.all(np.abs(np.array(s["T"]) - X) <= RELAXED_ABS)


@needs_c
def test_output_and_accounting_equal():
    cc, cp = controller(Kv=50.0, kernel="c"), controller(Kv=50.0, kernel="python")
    assert cc._kernel is not None and cp._kernel is None
    for s in states(300, 7):
        ys = []
        for c in (cc, cp):
            c.u = np.array(s)
            c.output(0.0)
            ys.append(c.y.copy())
        np.testing.assert_allclose(ys[0], ys[1], rtol=0, atol=RELAXED_ABS)
    mc, mp = cc.metrics(), cp.metrics()
    assert mc.keys() == mp.keys()
    assert (mc["saturated_steps"], mc["control_steps"]) == (mp["saturated_steps"], mp["control_steps"])
    assert mc["saturated_steps"] > 20 and mc["control_steps"] == 300
    assert mc["max_tension_violation_N"] == mp["max_tension_violation_N"] == 0.0
    assert close(mc["max_torque_error_Nm"], mp["max_torque_error_Nm"], 1e-6)


SCENARIO = ROOT / "configs" / "ch5" / "qp_baseline.toml"
MODES = {"fused": {}, "unfused": {stepper.ENV: "off"}, "python": {stepper.ENV: "off", "HFCOSIM_KERNEL": "python"}}


def run(mode, monkeypatch, cfg=None):
    for key in (stepper.ENV, "HFCOSIM_KERNEL"):
        monkeypatch.delenv(key, raising=False)
    for key, value in MODES[mode].items():
        monkeypatch.setenv(key, value)
    with build_system(cfg or load_config(SCENARIO)) as system:
        result = system.run()
    return result, system.batches


@needs_c
def test_the_whole_qp_baseline_scenario_agrees(monkeypatch):
    if stepper.load() is None:
        pytest.skip("no C compiler: the FMU stepper is not built")
    fused, batches = run("fused", monkeypatch)
    unfused, _ = run("unfused", monkeypatch)
    python, _ = run("python", monkeypatch)
    assert fused.status == "complete", fused.error
    assert "ctrl" in fused_names(batches, "output")     # inside the stepper's call with the FMU
    assert fused.steps == 8000
    assert_same(fused, unfused)
    assert_close(fused, python, REL, 1500)
    assert fused.metrics["control_steps"] == python.metrics["control_steps"] == 8001


@needs_c
def test_a_failing_fused_step_raises_the_python_steps_exception(monkeypatch):
    cfg = load_config(SCENARIO)
    cfg["scenario"]["stop_time"] = 0.2
    cfg["components"]["ctrl"]["routing"] = [[0.0, -0.15, 0.45, 1.0, 0.45, 0.0]] * 2 + [
        [0.0, 0.1, 0.5, 1.0, 0.3, 0.0]] * 4   # the controller's model: A(q) of rank 1
    results = {mode: run(mode, monkeypatch, cfg)[0] for mode in MODES}
    assert results["fused"].status == "failed"
    assert "structure matrix A(q) lost rank" in results["fused"].error
    for mode in ("unfused", "python"):
        assert (results[mode].status, results[mode].error) == (results["fused"].status, results["fused"].error)


@needs_c
def test_a_wrapped_output_keeps_the_controller_out_of_the_stepper(monkeypatch):
    if stepper.load() is None:
        pytest.skip("no C compiler: the FMU stepper is not built")
    cfg = load_config(SCENARIO)
    cfg["scenario"]["stop_time"] = 0.1
    for key in (stepper.ENV, "HFCOSIM_KERNEL"):
        monkeypatch.delenv(key, raising=False)
    calls = []
    with build_system(cfg) as system:
        wrap_output(system, "ctrl", calls)
        wrapped = system.run()
        batches = system.batches
    assert "ctrl" not in fused_names(batches, "output")
    assert len(calls) == wrapped.steps + 1
    plain, plain_batches = run("fused", monkeypatch, load_config(SCENARIO) | {"scenario": cfg["scenario"]})
    assert "ctrl" in fused_names(plain_batches, "output")
    assert_same(wrapped, plain)


@needs_c
def test_the_environment_variable_selects_the_python_step(monkeypatch):
    monkeypatch.setenv("HFCOSIM_KERNEL", "python")
    assert controller(kernel="auto")._kernel is None
    assert controller(kernel="c")._kernel is not None     # an explicit "c" is kept
    monkeypatch.delenv("HFCOSIM_KERNEL")
    assert controller(kernel="auto")._kernel is not None


def test_auto_falls_back_to_python_without_a_compiler(monkeypatch, capsys):
    import hfcosim.fmu.compiler as compiler
    from hfcosim.control import _arm_kernel

    def no_compiler():
        raise CompilerNotFoundError("no compiler")

    monkeypatch.setattr(compiler, "find_compiler", no_compiler)
    assert _kernel._build() is None                    # no crash, no library
    monkeypatch.setattr(_kernel, "load", lambda: None)
    monkeypatch.setattr(_arm_kernel, "_NOTICED", False)
    capsys.readouterr()
    c = controller(kernel="auto")
    controller(kernel="auto")
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "using the Python steps" in err[0]   # said once, in one line
    assert c._kernel is None and c.step_batch() is None
    c.u = np.array([*PATH[3], 0.4, -0.2])
    c.output(0.0)                                      # the Python path runs
    ref = controller(kernel="python")
    ref.u = c.u.copy()
    ref.output(0.0)
    np.testing.assert_array_equal(c.y, ref.y)
    with pytest.raises(ConfigError, match="components.ctrl.kernel"):
        controller(kernel="c")


def test_kernel_config_key():
    cfg = {"tension_min": [0.0], "tension_max": [5.0], "routing": DEFAULT_ROUTING.rows(), "model": {}}
    schema = CableComputedTorqueController.config_schema
    assert validate_table(dict(cfg), schema, "components.ctrl")["kernel"] == "auto"
    with pytest.raises(ConfigError) as exc:
        validate_table({**cfg, "kernel": "gpu"}, schema, "components.ctrl")
    assert "components.ctrl.kernel" in str(exc.value)


def test_ct_mirrors_match_the_c_structs():
    try:
        lib = _kernel.compile_library()
    except CompilerNotFoundError:
        pytest.skip("no C compiler: the C kernel is not built")
    assert _kernel.layout_mismatches(lib) == []
    names = [name for name, _, _ in _kernel.c_layout(lib, 4)]
    assert names[1:1 + len(_kernel.CT_PORT_FIELDS)] == list(_kernel.CT_PORT_FIELDS)

    class Swapped(ctypes.Structure):   # one member moved: the check must see it
        _fields_ = [(n, t) for n, t in _kernel.CTFused._fields_ if n != "steps"] + [("steps", ctypes.c_long)]
    assert _kernel.layout_mismatches(lib, ct_fused=Swapped)
    assert list(controller(kernel="python").outputs[6:]) == list(_kernel.CT_PORT_FIELDS)
