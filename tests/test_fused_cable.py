"""The cable PVFC step runs inside the FMU stepper's call (``CablePVFCController.step_batch``),
and so does the computed-torque baseline's (``CableComputedTorqueController.step_batch``).

Three paths of each chapter-5 scenario: fused (the default: ``hf_cable_fused_output`` /
``hf_cable_fused_advance`` of ``_cable_kernel.c`` as a kernel of the FMU stepper, beside
the CableArm FMU and the compiled monitor), unfused (``HFCOSIM_FMU_STEPPER=off``: the
cable kernel one ctypes call from ``output``, the state in Python) and the Python
reference (``HFCOSIM_KERNEL=python``).  Fused and unfused must agree bit for bit (the same
C step on the same states, the same initialisation and accounting), fused and Python to
1e-9; a nonzero status of the fused kernel must raise the exception the controller raises
on the other two paths; a wrapper set on the controller keeps it out of the stepper.
"""

import ctypes
import math

import numpy as np
import pytest

from hfcosim.control import _kernel
from hfcosim.control.cable_pvfc import CablePVFCController
from hfcosim.cosim.builder import build_system, load_config
from hfcosim.fmu import stepper

from _runs import MODES, assert_close, assert_same, fused_names, set_mode, wrap_output
from _runs import short as _short
from conftest import ROOT

needs_c = pytest.mark.skipif(_kernel.load() is None or stepper.load() is None,
                             reason="no C compiler: the cable kernel or the stepper is not built")

SCENARIOS = sorted((ROOT / "configs" / "ch5").glob("*.toml"))
PVFC_SCENARIOS = [p for p in SCENARIOS if load_config(p)["components"]["ctrl"]["type"] == "cable_pvfc"]
TOL = 1e-9


def short(path, seconds=0.4, arm=None, **ctrl):
    return _short(path, seconds, arm, **ctrl)


def run(cfg, mode, monkeypatch, hook=None):
    """(result, batches, controller state) of one run on path ``mode``."""
    set_mode(mode, monkeypatch)
    with build_system(cfg) as system:
        if hook is not None:
            hook(system)
        result = system.run()
        ctrl = next(c for c in system.components if c.name == "ctrl")
        state = {}
        if isinstance(ctrl, CablePVFCController):
            ctrl._sync()
            state = {k: repr(getattr(ctrl, k)) for k in ("qdv", "_gamma_prev", "steps", "virtual_energy0")}
    return result, system.batches, state


@needs_c
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_fused_equals_unfused_and_python(path, monkeypatch):
    cfg = short(path)
    fused, batches, state = run(cfg, "fused", monkeypatch)
    unfused, none, unfused_state = run(cfg, "unfused", monkeypatch)
    python, _, python_state = run(cfg, "python", monkeypatch)
    assert none == []
    assert fused.status == "complete", fused.error
    # every chapter-5 controller (the cable PVFC, the computed-torque baseline) runs inside the
    # stepper's call with the FMU
    assert "ctrl" in fused_names(batches, "output"), batches
    if path in PVFC_SCENARIOS:
        assert "ctrl" in fused_names(batches, "advance"), batches
        assert int(state["steps"]) == fused.steps + 1   # the outputs at t0 and after every step
        assert fused.metrics["gamma_at_t0_interval"] == python.metrics["gamma_at_t0_interval"] or \
            all(abs(a - b) <= TOL for k in "abc" for a, b in zip(fused.metrics["gamma_at_t0_interval"][k] or (),
                                                                python.metrics["gamma_at_t0_interval"][k] or ()))
    assert_same(fused, unfused)
    assert state == unfused_state   # also what the results do not show (the virtual velocities)
    assert_close(fused, python, TOL, 50)


def centre_start(cfg):
    """Arm parameters that start the end effector exactly at the task circle's centre."""
    arm = cfg["components"]["arm"]["parameters"]
    cx, cy = cfg["components"]["ctrl"]["centre"]
    L1, L2 = arm["L1"], arm["L2"]
    q2 = math.acos((cx * cx + cy * cy - L1 * L1 - L2 * L2) / (2 * L1 * L2))
    q1 = math.atan2(cy, cx) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return {"q1_0": q1, "q2_0": q2}


@needs_c
@pytest.mark.parametrize("case, message", [
    # the arm starts faster than E_bar allows: the virtual velocities cannot be initialised
    ("kinetic", "components.ctrl.E_bar: the arm's initial kinetic energy"),
    # the end effector starts at the circle centre, where the field is undefined
    ("centre", "component 'ctrl': the velocity field is undefined at the circle centre"),
], ids=["initial-kinetic-above-ebar", "field-at-centre"])
def test_a_failing_fused_kernel_raises_the_controllers_exception(case, message, monkeypatch):
    path = ROOT / "configs" / "ch5" / "gamma1.toml"
    cfg = short(path)
    cfg["components"]["arm"]["parameters"].update({"qd1_0": 10.0} if case == "kinetic" else centre_start(cfg))
    results = {mode: run(cfg, mode, monkeypatch) for mode in MODES}
    fused, batches, _ = results["fused"]
    assert "ctrl" in fused_names(batches, "output")
    assert fused.status == "failed"
    assert message in fused.error, fused.error
    assert_same(fused, results["unfused"][0])
    assert (results["python"][0].status, results["python"][0].error) == (fused.status, fused.error)


@needs_c
def test_a_wrapped_output_keeps_the_controller_out_of_the_stepper(monkeypatch):
    cfg = short(ROOT / "configs" / "ch5" / "gamma1.toml", seconds=0.1)
    calls = []

    wrapped, batches, state = run(cfg, "fused", monkeypatch, hook=lambda system: wrap_output(system, "ctrl", calls))
    assert "ctrl" not in fused_names(batches, "output")
    assert len(calls) == wrapped.steps + 1
    plain, _, plain_state = run(cfg, "fused", monkeypatch)
    assert_same(wrapped, plain)
    assert state == plain_state


@needs_c
def test_fused_struct_mirror_matches_the_compiled_layout():
    lib = _kernel.load()
    assert _kernel.layout_mismatches(lib) == []

    class Shifted(ctypes.Structure):  # one member moved: the check must see it
        _fields_ = [(n, t) for n, t in _kernel.Fused._fields_ if n != "qdv0"] + [("qdv0", ctypes.c_double * 16)]
    assert _kernel.layout_mismatches(lib, fused=Shifted)


# ------------------------------------------ the CableArm FMU's shared sines and cosines

REFERENCE_C = """
#include "twolink.h"
void reference_dynamics(const double *par, const double *q, const double *qd, const double *f, double *qdd)
{
    const TwoLinkParameters p = {par[0], par[1], par[2], par[3], par[4], par[5], par[6], par[7], par[8], par[9]};
    const double tau[2] = {0.0, 0.0};
    twolink_forward_dynamics(&p, q, qd, tau, f, qdd);
}
"""


@pytest.fixture(scope="module")
def reference_dynamics(tmp_path_factory):
    """``twolink_forward_dynamics`` of fmus/common/twolink.h, compiled on its own."""
    from hfcosim.fmu import compiler
    from hfcosim.errors import CompilerNotFoundError
    folder = tmp_path_factory.mktemp("twolink")
    source = folder / "reference.c"
    source.write_text(REFERENCE_C)
    try:
        lib_path = compiler.cached_library("twolink_reference", [source], folder,
                                           include_dirs=[ROOT / "fmus" / "common"])
    except CompilerNotFoundError:
        pytest.skip("no C compiler")
    assert lib_path is not None
    lib = ctypes.CDLL(str(lib_path))
    lib.reference_dynamics.restype = None
    lib.reference_dynamics.argtypes = [ctypes.POINTER(ctypes.c_double)] * 5
    return lib.reference_dynamics


def test_cable_arm_dynamics_equal_the_shared_twolink_code_bit_for_bit(reference_dynamics, tmp_path):
    """CableArm evaluates the arm with the sines and cosines it shares with the cables: the
    accelerations must be those of twolink_forward_dynamics exactly (zero tensions, any
    force, gravity and damping), not only close."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from hfcosim.fmu import build as fmubuild
    folder = extract(str(fmubuild.fmu_path("CableArm")), str(tmp_path / "cablearm"))
    md = read_model_description(folder)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    params = {"m1": 0.7, "m2": 0.4, "L1": 1.1, "L2": 0.9, "lc1": 0.45, "lc2": 0.5, "I1": 0.06,
              "I2": 0.03, "gravity": 9.81, "damping": 0.2}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="a")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([refs[k] for k in params] + [refs["q2_0"]], [*params.values(), 1.0])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    par = (ctypes.c_double * 10)(*params.values())
    rng = np.random.default_rng(11)
    differing = 0
    for _ in range(200):
        q, qd, f = rng.uniform(-3, 3, 2), rng.uniform(-4, 4, 2), rng.uniform(-5, 5, 2)
        fmu.setReal([refs[f"T{i}"] for i in range(1, 7)] + [refs["fx"], refs["fy"]], [0.0] * 6 + list(f))
        fmu.setContinuousStates((ctypes.c_double * 10)(*q, *qd, *[0.0] * 6), 10)
        der = (ctypes.c_double * 10)()
        fmu.getDerivatives(der, 10)
        qdd = (ctypes.c_double * 2)()
        reference_dynamics(par, (ctypes.c_double * 2)(*q), (ctypes.c_double * 2)(*qd),
                           (ctypes.c_double * 2)(*f), qdd)
        differing += (der[2], der[3]) != (qdd[0], qdd[1])
    fmu.terminate()
    fmu.freeInstance()
    assert differing == 0
