"""The compiled cable PVFC step (hfcosim/control/_cable_kernel.c) against the Python step.

The reference is :meth:`CablePVFCController.step` (plain Python).  The C kernel must give
the same tensions, torques, gamma, intervals (same emptiness), flags and margins to
1e-9 relative on thousands of states, drive every chapter-5 scenario to the same
metrics, and raise the same exceptions.
"""

import ctypes
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.cosim.builder import load_config
from hfcosim.config import validate_table
from hfcosim.control import _kernel
from hfcosim.control.cable_pvfc import CablePVFCController
from hfcosim.control.tension import TensionLimits
from hfcosim.control.velocity_field import CircleField
from hfcosim.errors import CompilerNotFoundError, ConfigError, SimulationError
from hfcosim.models import TwoLinkArm
from hfcosim.models.cables import DEFAULT_ROUTING, CableArm, circle_path
from hfcosim.experiments.run import run_scenario

LIB = _kernel.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler: the C kernel is not built")

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "ch5"
ARM = TwoLinkArm(m1=0.5, m2=0.5, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=0.5 / 12, I2=0.5 / 12)
FIELD = CircleField((0.8, 0.8), 0.5, 0.2, 0.5, 0.2, 1)
PATH = circle_path(ARM, FIELD.centre, FIELD.radius, 720)
REL = 1e-9


def controller(rule="c", gamma=1.0, correction="midpoint", E_bar=2.0, routing=DEFAULT_ROUTING,
               kernel="auto", arm=ARM):
    limits = TensionLimits(0.0, 5.0, len(routing))
    c = CablePVFCController("ctrl", arm, CableArm(arm, routing), limits, FIELD, 0.1, E_bar,
                            gamma, rule, sampling_correction=correction, kernel=kernel)
    return c.prepare(1e-3)


def states(count, seed):
    """On/near the task circle: a third with qd along the field (mostly admissible gamma),
    a third with large random velocities, a third close to a multiple of the augmented
    field V_bar (tau_R nearly 0: rules a and b are then empty unless T_G is in the ball)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        q = PATH[rng.integers(len(PATH))] + rng.normal(scale=0.03, size=2)
        t = ARM.terms(q[0], q[1], 0.0, 0.0)
        V1, V2, _, _ = FIELD.joint_field(t.x, t.y, 0.0, 0.0, t.J11, t.J12, t.J21, t.J22,
                                         0.0, 0.0, 0.0, 0.0)
        qdv = list(rng.uniform(0.5, 3.0, 4))
        if i % 3 == 1:
            qd = rng.uniform(0.0, 1.5) * np.array([V1, V2]) + rng.normal(scale=0.1, size=2)
        elif i % 3 == 2:
            qd = rng.normal(scale=1.5, size=2)
        else:  # close to s V_bar: tau_R ~ 0, rules a and b all or nothing
            M = ARM.M(q)
            rho = math.sqrt(2.0 * (2.0 - 0.5 * (V1 * (M[0, 0] * V1 + M[0, 1] * V2)
                                                + V2 * (M[0, 1] * V1 + M[1, 1] * V2))) / 0.4)
            s = rng.uniform(0.5, 3.0)
            qd = s * np.array([V1, V2]) * (1.0 + rng.normal(scale=1e-3, size=2))
            qdv = list(s * rho * (1.0 + rng.normal(scale=1e-3, size=4)))
        out.append((float(q[0]), float(q[1]), float(qd[0]), float(qd[1]), qdv,
                    float(rng.uniform(0.0, 8.0))))
    return out


def close(a, b):
    return abs(a - b) <= REL * max(1.0, abs(a), abs(b))


def assert_same(p, c, where):
    assert len(p["T"]) == len(c["T"]) and len(p["tau_v"]) == len(c["tau_v"]), where
    for key in ("T", "tau", "tau_v"):
        for a, b in zip(p[key], c[key]):
            assert close(a, b), (where, key, p[key], c[key])
    for key in ("gamma", "violation", "x", "y", "margin"):
        assert close(p[key], c[key]), (where, key, p[key], c[key])
    assert p["saturated"] == c["saturated"], where
    for key in ("a", "b", "c"):
        pi, ci = p["intervals"][key], c["intervals"][key]
        assert (pi is None) == (ci is None), (where, key, pi, ci)
        if pi is not None:
            assert close(pi[0], ci[0]) and close(pi[1], ci[1]), (where, key, pi, ci)
    assert (p["interval"] is None) == (c["interval"] is None), where
    if p["interval"] is not None:
        assert close(p["interval"][0], c["interval"][0]), where
        assert close(p["interval"][1], c["interval"][1]), where


@needs_c
@pytest.mark.parametrize("rule", ["fixed", "a", "b", "c"])
def test_c_step_equals_python_step(rule):
    """4 rules x 2 nominal gammas x 2 sampling corrections x 160 states = 2560 states."""
    saturated = unsaturated = empty = 0
    for seed, (gamma, correction) in enumerate([(1.0, "midpoint"), (1.0, "none"),
                                                 (5.0, "midpoint"), (5.0, "none")]):
        c = controller(rule, gamma, correction)
        k = _kernel.CableKernel(c, LIB)
        for i, (q1, q2, qd1, qd2, qdv, gp) in enumerate(states(160, seed=100 + seed)):
            p = c.step(q1, q2, qd1, qd2, qdv, gp)
            assert_same(p, k.step(q1, q2, qd1, qd2, qdv, gp), (rule, gamma, correction, i))
            saturated += p["saturated"]
            unsaturated += not p["saturated"]
            empty += p["intervals"]["c"] is None
        # gamma_pred omitted: the nominal gamma in both
        assert_same(c.step(q1, q2, qd1, qd2, qdv), k.step(q1, q2, qd1, qd2, qdv), rule)
    assert unsaturated > 100
    assert empty > 50                      # states without an admissible gamma occur
    if rule == "fixed":
        assert saturated == 0              # fixed never saturates
    else:
        assert saturated > 30              # the saturated branch is exercised


@needs_c
def test_output_and_accounting_equal():
    """output() with the C kernel writes the same y and the same metrics as Python."""
    for rule, gamma in (("c", 5.0), ("a", 5.0), ("fixed", 1.0), ("b", 1.0)):
        cc, cp = controller(rule, gamma, kernel="c"), controller(rule, gamma, kernel="python")
        assert cc._kernel is not None and cp._kernel is None
        for q1, q2, qd1, qd2, _, _ in states(200, seed=11):
            ys = []
            for c in (cc, cp):
                c.u = np.array([q1, q2, qd1, qd2])
                c.output(0.0)
                ys.append(c.y.copy())
                c.advance(0.0, 1e-3)
            np.testing.assert_allclose(ys[0], ys[1], rtol=REL, atol=REL)
        assert cc.qdv == pytest.approx(cp.qdv, rel=REL)
        mc, mp = cc.metrics(), cp.metrics()
        assert mc.keys() == mp.keys()
        for key in ("gamma_infeasible_steps", "gamma_adapted_steps", "control_steps",
                    "gamma_nominal_admissible_at_t0"):
            assert mc[key] == mp[key], key
        for key in ("max_tension_violation_N", "gamma_min_applied", "gamma_max_applied",
                    "min_field_energy_margin_J", "virtual_energy_initial_J"):
            assert close(mc[key], mp[key]), key
        for key, v in mp["gamma_at_t0_interval"].items():
            w = mc["gamma_at_t0_interval"][key]
            assert (v is None) == (w is None)
            if v is not None:
                assert close(v[0], w[0]) and close(v[1], w[1])


def pvfc_configs():
    out = []
    for path in sorted(CONFIGS.glob("*.toml")):
        if load_config(path)["components"]["ctrl"]["type"] == "cable_pvfc":
            out.append(path)
    return out


@needs_c
def test_every_ch5_scenario_gives_the_same_metrics(tmp_path):
    paths = pvfc_configs()
    assert len(paths) == 6
    for path in paths:
        metrics = {}
        for kernel in ("c", "python"):
            cfg = load_config(path)
            cfg["components"]["ctrl"]["kernel"] = kernel
            out = tmp_path / f"{path.stem}_{kernel}"
            outcome = run_scenario(cfg, out, plots=False)
            assert outcome.status == "complete", outcome.error
            metrics[kernel] = json.loads((out / "metrics.json").read_text())
        c, p = metrics["c"], metrics["python"]
        for key in ("max_tension_violation_N", "contour_error_final_m",
                    "gamma_infeasible_steps"):
            assert abs(c[key] - p[key]) <= REL * max(1.0, abs(p[key])), (path.name, key)
            assert close(c[key], p[key]), (path.name, key)
        assert c["gamma_adapted_steps"] == p["gamma_adapted_steps"], path.name


def same_error(c, k, state):
    q1, q2, qd1, qd2, qdv = state
    with pytest.raises((ConfigError, SimulationError)) as py:
        c.step(q1, q2, qd1, qd2, qdv, 1.0)
    with pytest.raises(py.type) as cc:
        k.step(q1, q2, qd1, qd2, qdv, 1.0)
    assert str(cc.value) == str(py.value)
    return str(py.value)


@needs_c
def test_error_paths_map_to_the_same_exceptions():
    c = controller()
    k = _kernel.CableKernel(c, LIB)
    # end effector at the circle centre (0.8, 0.8): the field is undefined
    x = y = 0.8
    c2 = (x * x + y * y - 2.0) / 2.0
    q2 = math.acos(c2)
    q1 = math.atan2(y, x) - math.atan2(math.sin(q2), 1.0 + math.cos(q2))
    assert "undefined at the circle centre" in same_error(c, k, (q1, q2, 0.1, 0.0, [1.0] * 4))
    # stretched arm: singular Jacobian
    assert "arm Jacobian singular" in same_error(c, k, (0.3, 0.0, 0.0, 0.0, [1.0] * 4))
    # E_bar below the field's kinetic energy
    low = controller(E_bar=1e-4)
    msg = same_error(low, _kernel.CableKernel(low, LIB), (*PATH[5], 0.0, 0.0, [0.01] * 4))
    assert "raise E_bar" in msg
    # all cables over the shoulder: A(q) has rank 1
    shoulder = [[0, -0.15, 0.45, 1, 0.45, 0.0], [0, -0.15, -0.45, 1, 0.45, 0.0],
                [0, 0.1, 0.5, 1, 0.3, 0.0]]
    rank = controller(routing=shoulder)
    msg = same_error(rank, _kernel.CableKernel(rank, LIB), (*PATH[5], 0.0, 0.0, [1.0]))
    assert "lost rank" in msg


@needs_c
def test_non_finite_tension_in_output_is_the_same_error():
    msgs = []
    for kernel in ("c", "python"):
        c = controller(kernel=kernel)
        c.u = np.array([*PATH[3], 0.0, 0.0])
        c.qdv = [math.inf] * 4
        with pytest.raises(SimulationError) as exc:
            c.output(0.25)
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1] and "non-finite tension at t = 0.25 s" in msgs[0]


def test_auto_falls_back_to_python_without_a_compiler(monkeypatch):
    import hfcosim.fmu.compiler as compiler

    def no_compiler():
        raise CompilerNotFoundError("no compiler")

    monkeypatch.setattr(compiler, "find_compiler", no_compiler)
    assert _kernel._build() is None                    # no crash, no library
    monkeypatch.setattr(_kernel, "load", lambda: None)
    c = controller(kernel="auto")
    assert c._kernel is None
    c.u = np.array([*PATH[3], 0.1, 0.0])
    c.output(0.0)                                      # the Python path runs
    ref = controller(kernel="python")
    ref.u = c.u.copy()
    ref.output(0.0)
    np.testing.assert_array_equal(c.y, ref.y)
    with pytest.raises(ConfigError, match="kernel"):
        controller(kernel="c")


def test_kernel_config_key():
    cfg = {"E_bar": 2.0, "tension_min": [0.0], "tension_max": [5.0],
           "routing": DEFAULT_ROUTING.rows(), "model": {}}
    schema = CablePVFCController.config_schema
    assert validate_table(dict(cfg), schema, "components.ctrl")["kernel"] == "auto"
    with pytest.raises(ConfigError) as exc:
        validate_table({**cfg, "kernel": "gpu"}, schema, "components.ctrl")
    assert "components.ctrl.kernel" in str(exc.value)


@needs_c
def test_auto_uses_c_when_it_builds():
    assert controller(kernel="auto")._kernel is not None
    assert controller(kernel="python")._kernel is None


# ---------------------------------------------------------------- C structs and their mirrors

def compiled_unchecked():
    """The kernel library without the layout check of load(); skip without a compiler."""
    try:
        lib = _kernel.compile_library()
    except CompilerNotFoundError:
        pytest.skip("no C compiler: the C kernel is not built")
    assert lib is not None, "the C kernel does not compile"
    return lib


def test_ctypes_mirrors_match_the_c_structs():
    """Every member of hf_cable_params and hf_cable_out: same name, offset and size."""
    lib = compiled_unchecked()
    assert _kernel.layout_mismatches(lib) == []
    names = [name for name, _, _ in _kernel.c_layout(lib, 1)]
    assert names[1:1 + len(_kernel.PORT_FIELDS)] == list(_kernel.PORT_FIELDS)
    assert len(_kernel.c_layout(lib, 0)) == len(_kernel.Params._fields_)


def test_a_wrong_mirror_is_detected():
    lib = compiled_unchecked()
    fields = list(_kernel.Outputs._fields_)
    fields[1], fields[2] = fields[2], fields[1]          # tau1 and tau2 swapped

    class Swapped(ctypes.Structure):
        _fields_ = fields

    class Short(ctypes.Structure):
        _fields_ = list(_kernel.Params._fields_)[:-1]    # one member missing

    assert any("member 1" in p for p in _kernel.layout_mismatches(lib, outputs=Swapped))
    assert _kernel.layout_mismatches(lib, params=Short)


def test_port_block_is_the_controllers_outputs_after_the_tensions():
    c = controller(kernel="python")
    assert list(c.outputs[c.n:]) == list(_kernel.PORT_FIELDS)
