"""The compiled per-step paths (hfcosim/control/_arm_kernel.c) against the Python steps.

The reference is each component's Python step (``kernel = "python"``).  The compiled step
must give the same outputs to 1e-9 on random inputs over many steps (so that the state
kept in C evolves as the Python state does), the same metrics, the same exceptions, the
same results.csv in every chapter-4, chapter-5 and impedance_wall scenario, and fall back
to the Python step (with one line saying so) when no compiler is found.  A user's own
component (a subclass, or any Component) keeps its Python step beside compiled ones.
"""

import ctypes
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.control import _arm_kernel
from hfcosim.control.impedance import ImpedanceController
from hfcosim.control.observer import ImpedanceReference
from hfcosim.control.pic import CentrePath, PassiveImpedanceController
from hfcosim.control.pric import ObserverPassiveImpedanceController
from hfcosim.control.pvfc import PassiveVelocityFieldController
from hfcosim.control.references import Ramp2D
from hfcosim.control.rpic import RobustPassiveImpedanceController
from hfcosim.control.velocity_field import CircleField
from hfcosim.cosim.builder import build_system, load_config
from hfcosim.cosim.component import Component
from hfcosim.errors import CompilerNotFoundError, ConfigError, SimulationError
from hfcosim.experiments.run import run_scenario
from hfcosim.models import TwoLinkArm
from hfcosim.monitors.contact import ContactMonitor
from hfcosim.monitors.energy import AugmentedEnergyMonitor, PassivityMonitor

LIB = _arm_kernel.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler: the compiled steps are not built")

ROOT = Path(__file__).resolve().parents[1]
ARM = TwoLinkArm(m1=5.0, m2=4.0, lc1=0.45, lc2=0.55, I1=0.4, I2=0.3, gravity=9.81)
MD, DD, KD = (1.0, 1.5), (10.0, 8.0), (25.0, 30.0)
TOL = 1e-9
H = 1e-3


def close(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TOL * np.maximum(1.0, np.abs(b))))


def arm_state(rng):
    """Joint state away from the singular arm (q2 in [0.4, 2.6] rad)."""
    return [rng.uniform(-1.0, 1.0), rng.uniform(0.4, 2.6), *rng.uniform(-1.5, 1.5, 2)]


# one factory per component: (make(kernel), inputs(rng, k)); every one is built twice
def _pic(cls, **kw):
    def make(kernel):
        path = CentrePath(None, (1.3, 1.1), 0.2, 0.5)     # starts at the measured position
        return cls("ctrl", ARM.scaled(0.8, 1.1), MD, DD, KD, path, S0=0.05, gamma_S=2.0,
                   kernel=kernel, **kw)
    return make


def _pvfc(correction):
    field = CircleField((0.8, 0.8), 0.5, sigma=0.3, speed=0.5, normal_gain=0.5)
    return lambda kernel: PassiveVelocityFieldController(
        "pvfc", ARM, field, 1.0, 200.0, 0.3, sampling_correction=correction, kernel=kernel)


def force_inputs(rng, k):
    return [*arm_state(rng), *rng.uniform(-3.0, 3.0, 2)]


def walk_inputs():
    """Inputs along a random walk of the arm (a trajectory, so that x - x_r stays small and
    the observer moves in and out of its force limit); restarts at k = 0."""
    state = {}

    def inputs(rng, k):
        if k == 0:
            state["x"] = np.array([*arm_state(rng)[:2], 0.0, 0.0, 0.0, 0.0])
        x = state["x"]
        x[2:4] = np.clip(x[2:4] + rng.normal(0.0, 0.05, 2), -1.0, 1.0)
        x[0:2] += H * x[2:4]
        x[1] = min(max(x[1], 0.4), 2.6)
        x[4:6] = np.clip(x[4:6] + rng.normal(0.0, 0.3, 2), -3.0, 3.0)
        return list(x)
    return inputs


CASES = {
    "impedance": (lambda kernel: ImpedanceController("ctrl", ARM, MD, DD, KD, kernel=kernel),
                  lambda rng, k: [*force_inputs(rng, k), *rng.uniform(0.5, 1.5, 2)]),
    "ramp": (lambda kernel: Ramp2D("ramp", (1.0, 1.0), (1.3, 0.8), 0.05, 0.2, kernel=kernel),
             lambda rng, k: []),
    "contact": (lambda kernel: ContactMonitor("contact", 0.05, kernel=kernel),
                lambda rng, k: [*rng.uniform(-20, 20, 4), rng.uniform(0.0, 0.01)]),
    "pic_smooth": (_pic(PassiveImpedanceController), force_inputs),
    "pic_clip": (_pic(PassiveImpedanceController, alpha_rule="clip"), force_inputs),
    "rpic": (_pic(RobustPassiveImpedanceController), force_inputs),
    "rpic_thesis": (_pic(RobustPassiveImpedanceController, force_feedback="thesis_4_3_4"),
                    force_inputs),
    "pric": (_pic(ObserverPassiveImpedanceController, T=1e-4, b=0.02), force_inputs),
    "pric_walk": (_pic(ObserverPassiveImpedanceController, T=1e-4, b=0.02), walk_inputs()),
    "pric_limited_late": (_pic(ObserverPassiveImpedanceController, T=1e-3, b=0.05, fc_max=16.0,
                               observer_start=0.03, observer_leak=0.1), walk_inputs()),
    "pvfc_midpoint": (_pvfc("midpoint"), lambda rng, k: arm_state(rng)),
    "pvfc_none": (_pvfc("none"), lambda rng, k: arm_state(rng)),
    "passivity": (lambda kernel: PassivityMonitor("energy", MD, KD, kernel=kernel),
                  lambda rng, k: list(rng.uniform(-2, 2, 9))),
    "passivity_plant": (lambda kernel: PassivityMonitor("energy", MD, KD, "plant", settle_window=0.02,
                                                        kernel=kernel),
                        lambda rng, k: list(rng.uniform(-2, 2, 10))),
    "augmented": (lambda kernel: AugmentedEnergyMonitor("energy", kernel=kernel),
                  lambda rng, k: list(rng.uniform(0, 2, 2)) + list(rng.uniform(-5, 5, 4))),
    "augmented_free": (lambda kernel: AugmentedEnergyMonitor("energy", contact=False, kernel=kernel),
                       lambda rng, k: list(rng.uniform(0, 2, 2))),
    "reference": (lambda kernel: ImpedanceReference("reference", MD, DD, KD, kernel=kernel),
                  lambda rng, k: list(rng.uniform(-2, 2, 8))),
}


def started(make, kernel):
    c = make(kernel)
    c.bind(np.zeros(len(c.inputs)), np.zeros(len(c.outputs)))
    c.setup(0.0, H)
    return c


@needs_c
@pytest.mark.parametrize("case", sorted(CASES))
def test_compiled_step_equals_python_step_over_random_inputs(case):
    """300 steps of random inputs: every output of every step and the metrics agree."""
    make, inputs = CASES[case]
    c, p = started(make, "c"), started(make, "python")
    assert c.compiled and not p.compiled
    rng = np.random.default_rng(sum(map(ord, case)))
    for k in range(300):
        t = k * H
        u = np.array(inputs(rng, k), dtype=float)
        if k % 7 == 0:
            c.u = u.copy()          # a new input array: the C step follows it
            p.u = u.copy()
        else:
            c.u[:] = u
            p.u[:] = u
        c.output(t)
        p.output(t)
        assert close(c.y, p.y), (case, k, c.y, p.y)
        c.advance(t, H)
        p.advance(t, H)
    mc, mp = c.metrics(), p.metrics()
    assert mc.keys() == mp.keys() and (mp or case in ("impedance", "ramp"))
    if case == "pric_limited_late":     # the force limit was hit on some steps, not all
        assert 0 < mp["observer_saturated_steps"] < 270
    for key, value in mp.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            assert close(mc[key], value), (case, key)
        else:
            assert mc[key] == value, (case, key)


@needs_c
def test_the_state_moves_between_the_steps():
    """The C state copied back into Python continues the run as the Python step does."""
    make, inputs = CASES["pric_limited_late"]
    c, p = started(make, "c"), started(make, "python")
    rng = np.random.default_rng(3)
    for k in range(200):
        u = np.array(inputs(rng, k))
        c.u[:] = u
        p.u[:] = u
        if k == 100:                    # float32: not readable in place by the C step
            c.u = u.astype(np.float32)  # back to Python, with the state
            p.u = u.astype(np.float32)
            assert not c.compiled
        c.output(k * H)
        p.output(k * H)
        assert close(c.y, p.y), k
        c.advance(k * H, H)
        p.advance(k * H, H)
    mc, mp = c.metrics(), p.metrics()
    assert mc.keys() == mp.keys()
    for key, value in mp.items():
        assert mc[key] == value if isinstance(value, (str, bool, type(None))) else close(mc[key], value)


def same_error(make, u):
    errors = []
    for kernel in ("c", "python"):
        c = started(make, kernel)
        c.u[:] = u
        with pytest.raises((ConfigError, SimulationError)) as exc:
            c.output(0.25)
        errors.append(exc.value)
    assert type(errors[0]) is type(errors[1]) and str(errors[0]) == str(errors[1])
    return str(errors[1])


@needs_c
def test_error_paths_raise_the_same_exceptions():
    imp = CASES["impedance"][0]
    assert "Jacobian singular" in same_error(imp, [0.3, 0.0, 0.1, 0.1, 0, 0, 1.0, 1.0])
    assert "non-finite torque at t = 0.25 s" in same_error(imp, [0.3, 1.0, 0.1, 0.1, math.inf, 0,
                                                                 1.0, 1.0])
    for case in ("pic_smooth", "rpic", "pric"):
        assert "non-finite torque" in same_error(CASES[case][0], [0.3, 1.0, math.nan, 0.1, 0, 0])
    assert "Jacobian singular" in same_error(CASES["pric"][0], [0.3, 0.0, 0.1, 0.1, 0, 0])
    low = CircleField((0.8, 0.8), 0.5, sigma=0.3, speed=0.5, normal_gain=0.5)
    pvfc = lambda kernel: PassiveVelocityFieldController("pvfc", ARM, low, 1.0, 0.05, 0.3,  # noqa: E731
                                                         kernel=kernel)
    assert "E_bar" in same_error(pvfc, [0.3166, 1.405, 0.0, 0.0])
    assert "Jacobian singular" in same_error(pvfc, [0.3, 0.0, 0.0, 0.0])


# ---------------------------------------------------------------- scenarios

COMPILED_TYPES = {"impedance", "ramp", "contact_monitor", "pic", "rpic", "pric", "pvfc",
                  "passivity_monitor", "augmented_energy_monitor", "impedance_reference",
                  "cable_pvfc", "cable_computed_torque"}
SCENARIOS = sorted((ROOT / "configs" / "ch4").glob("*.toml")) + sorted(
    (ROOT / "configs" / "ch5").glob("*.toml")) + [ROOT / "configs" / "impedance_wall.toml"]


def short(path, kernel, stop=1.5):
    cfg = load_config(path)
    cfg["scenario"]["stop_time"] = min(stop, cfg["scenario"]["stop_time"])
    count = 0
    for table in cfg["components"].values():
        if table["type"] in COMPILED_TYPES:
            table["kernel"] = kernel
            count += 1
    return cfg, count


@needs_c
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_gives_the_same_results(path, tmp_path):
    """results.csv of a 1.5 s run to 1e-9, and metrics.json, compiled against Python."""
    data, metrics = {}, {}
    for kernel in ("c", "python"):
        cfg, count = short(path, kernel)
        assert count >= 1
        out = tmp_path / kernel
        outcome = run_scenario(cfg, out, plots=False)
        assert outcome.status == "complete", outcome.error
        text = (out / "results.csv").read_text().splitlines()
        data[kernel] = (text[0], np.loadtxt(text[1:], delimiter=",", ndmin=2))
        metrics[kernel] = json.loads((out / "metrics.json").read_text())
    assert data["c"][0] == data["python"][0]
    assert data["c"][1].shape == data["python"][1].shape and len(data["c"][1]) > 100
    assert close(data["c"][1], data["python"][1]), path.stem

    def numbers(m, prefix=""):
        for key, value in m.items():
            if isinstance(value, dict):
                yield from numbers(value, f"{prefix}{key}.")
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                yield f"{prefix}{key}", value

    c, p = dict(numbers(metrics["c"])), dict(numbers(metrics["python"]))
    assert c.keys() == p.keys()
    for key in p:
        if key in ("wall_time_s", "cpu_time_s", "realtime_factor", "us_per_step", "results_write_s"):
            continue   # timing figures
        assert close(c[key], p[key]), (path.stem, key)


# ---------------------------------------------------------------- choosing the path

def impedance_wall(stop=0.6):
    cfg = load_config(ROOT / "configs" / "impedance_wall.toml")
    cfg["scenario"]["stop_time"] = stop
    return cfg


def run_system(cfg):
    with build_system(cfg) as system:
        result = system.run()
        flags = {c.name: getattr(c, "compiled", None) for c in system.components}
    assert result.status == "complete", result.error
    return result, flags


def test_fallback_without_a_compiler_says_so_once_and_gives_the_same_results(monkeypatch, capsys):
    reference, flags = run_system(impedance_wall_python())   # (the FMUs are built by now)
    assert not any(flags[n] for n in ("ctrl", "centre", "contact"))

    def no_compiler():
        raise CompilerNotFoundError("no compiler")

    monkeypatch.setattr(_arm_kernel, "compile_library", no_compiler)
    monkeypatch.setattr(_arm_kernel, "_TRIED", False)
    monkeypatch.setattr(_arm_kernel, "_LIBRARY", None)
    monkeypatch.setattr(_arm_kernel, "_NOTICED", False)
    monkeypatch.setattr(_arm_kernel, "_WHY", "")
    capsys.readouterr()
    result, flags = run_system(impedance_wall())
    result2, _ = run_system(impedance_wall())
    err = capsys.readouterr().err.splitlines()
    lines = [line for line in err if "Python steps" in line]
    assert len(lines) == 1 and "no C compiler found" in lines[0]
    assert not any(flags[n] for n in ("ctrl", "centre", "contact"))
    np.testing.assert_array_equal(result.data, reference.data)
    np.testing.assert_array_equal(result2.data, reference.data)
    cfg = impedance_wall()
    cfg["components"]["ctrl"]["kernel"] = "c"
    with pytest.raises(ConfigError) as exc:
        run_system_raising(cfg)
    assert "components.ctrl.kernel" in str(exc.value) and "no C compiler" in str(exc.value)


def impedance_wall_python():
    cfg = impedance_wall()
    for name in ("ctrl", "centre", "contact"):
        cfg["components"][name]["kernel"] = "python"
    return cfg


def run_system_raising(cfg):
    with build_system(cfg) as system:
        for c in system.order:
            c.setup(system.start_time, system.step)


@needs_c
def test_auto_uses_c_and_the_environment_variable_forces_python(monkeypatch):
    _, flags = run_system(impedance_wall())
    assert flags["ctrl"] and flags["centre"] and flags["contact"]
    assert flags["arm"] is None                          # FMUs are not touched
    monkeypatch.setenv(_arm_kernel.ENV_VAR, "python")
    _, flags = run_system(impedance_wall())
    assert not flags["ctrl"] and not flags["centre"] and not flags["contact"]


def test_kernel_key_is_checked_naming_it():
    cfg = impedance_wall()
    cfg["components"]["ctrl"]["kernel"] = "gpu"
    with pytest.raises(ConfigError) as exc:
        build_system(cfg).close()
    assert "components.ctrl.kernel" in str(exc.value)
    with pytest.raises(ConfigError, match="kernel"):
        ImpedanceController("ctrl", ARM, MD, DD, KD, kernel="fortran")


class OffsetImpedance(ImpedanceController):
    """A user's controller: the impedance law plus a constant joint torque."""

    def torque(self, *args):
        tau1, tau2 = super().torque(*args)
        return tau1 + 0.25, tau2 - 0.25


class UserRamp(Component):
    """A user's reference source written from scratch (the ramp of Ramp2D, in its own code)."""

    config_schema = {k: v for k, v in Ramp2D.config_schema.items() if k != "kernel"}
    stateful = False

    def __init__(self, name, start, end, t_start, duration):
        super().__init__(name, [], ["x", "y", "vx", "vy"], feedthrough=False)
        self.start, self.end, self.t_start, self.duration = start, end, t_start, duration

    @classmethod
    def from_config(cls, name, cfg, context):
        return cls(name, cfg["start"], cfg["end"], cfg["t_start"], cfg["duration"])

    def output(self, t):
        tau = min(max((t - self.t_start) / self.duration, 0.0), 1.0)
        s = 0.5 * (1.0 - math.cos(math.pi * tau))
        ds = 0.5 * math.pi * math.sin(math.pi * tau) / self.duration if 0.0 < tau < 1.0 else 0.0
        (x0, y0), (x1, y1) = self.start, self.end
        self.y[:] = (x0 + s * (x1 - x0), y0 + s * (y1 - y0), ds * (x1 - x0), ds * (y1 - y0))


@needs_c
def test_a_users_python_components_run_unchanged_beside_compiled_ones():
    from hfcosim.cosim.registry import register_component_type
    register_component_type("test_offset_impedance", OffsetImpedance, replace=True)
    register_component_type("test_user_ramp", UserRamp, replace=True)
    results = {}
    for kernel in ("auto", "python"):
        cfg = impedance_wall()
        cfg["components"]["ctrl"]["type"] = "test_offset_impedance"
        cfg["components"]["ctrl"]["kernel"] = kernel
        cfg["components"]["centre"]["type"] = "test_user_ramp"
        cfg["components"]["contact"]["kernel"] = kernel
        result, flags = run_system(cfg)
        assert not flags["ctrl"]                          # a subclass keeps its Python step
        assert flags["centre"] is None                    # a plain Component: untouched
        assert flags["contact"] == (kernel == "auto")     # the monitor beside them compiled
        results[kernel] = result
    np.testing.assert_array_equal(results["auto"].data, results["python"].data)
    # the override is in effect: the torques differ from the plain controller's by 0.25 N m
    plain, _ = run_system(impedance_wall())
    assert not np.allclose(results["auto"].column("ctrl.tau1"), plain.column("ctrl.tau1"))
    assert results["auto"].column("ctrl.tau1")[0] == pytest.approx(plain.column("ctrl.tau1")[0] + 0.25)


@needs_c
def test_pric_with_a_measurement_filter_keeps_the_python_step():
    make = _pic(ObserverPassiveImpedanceController, T=1e-4, b=0.02, measurement_filter_hz=20.0)
    assert not started(make, "auto").compiled
    with pytest.raises(ConfigError, match="kernel"):
        started(make, "c")


@needs_c
def test_pric_with_the_encoder_estimator_keeps_the_python_step():
    """The C step has no encoder estimator: such a PRIC must not run it (it would skip the estimate)."""
    make = _pic(ObserverPassiveImpedanceController, T=1e-4, b=0.02, encoder_counts_per_rev=2 ** 17,
                velocity_noise=1e-4)
    assert not started(make, "auto").compiled
    with pytest.raises(ConfigError, match="kernel"):
        started(make, "c")


# ---------------------------------------------------------------- C structs and their mirrors

def compiled_unchecked():
    try:
        lib = _arm_kernel.compile_library()
    except CompilerNotFoundError:
        pytest.skip("no C compiler: the compiled steps are not built")
    assert lib is not None, "_arm_kernel.c does not compile"
    return lib


def test_ctypes_mirrors_match_the_c_structs():
    lib = compiled_unchecked()
    assert _arm_kernel.layout_mismatches(lib) == []
    for which, mirror in enumerate(_arm_kernel.STRUCTS):
        assert [n for n, _, _ in _arm_kernel.c_layout(lib, which)] == [n for n, _ in mirror._fields_]


def test_a_wrong_mirror_is_detected():
    lib = compiled_unchecked()
    fields = list(_arm_kernel.PIC._fields_)
    fields[1], fields[2] = fields[2], fields[1]          # Md and Dd swapped

    class Swapped(ctypes.Structure):
        _fields_ = fields

    class Short(ctypes.Structure):
        _fields_ = list(_arm_kernel.PVFC._fields_)[:-1]  # one member missing

    structs = list(_arm_kernel.STRUCTS)
    structs[structs.index(_arm_kernel.PIC)] = Swapped
    assert any("member 1" in p for p in _arm_kernel.layout_mismatches(lib, tuple(structs)))
    structs = list(_arm_kernel.STRUCTS)
    structs[structs.index(_arm_kernel.PVFC)] = Short
    assert _arm_kernel.layout_mismatches(lib, tuple(structs))
