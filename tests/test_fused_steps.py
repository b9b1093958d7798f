"""The compiled arm components run inside the FMU stepper's call (``CompiledStep.step_batch``).

Three paths of the same scenario: fused (the default: the compiled controllers,
references and monitors as kernels of the FMU stepper, ``hf_fused_output`` /
``hf_fused_advance`` in ``_arm_kernel.c``), unfused (``HFCOSIM_FMU_STEPPER=off``: each
compiled step one ctypes call from its own ``output`` / ``advance``) and the Python
reference (``HFCOSIM_KERNEL=python``).  Fused and unfused must agree bit for bit (the
same C functions on the same states, in the same order), fused and Python to 1e-9; a
nonzero status of a fused kernel must raise the exception the component raises on the
other two paths; a wrapper set on a component's method keeps it out of the stepper.
"""

import ctypes

import pytest

from hfcosim.control import _arm_kernel
from hfcosim.cosim.builder import build_system
from hfcosim.fmu import stepper

from _runs import MODES, assert_close, assert_same, fused_names, set_mode
from _runs import short as _short
from conftest import ROOT

needs_c = pytest.mark.skipif(_arm_kernel.load() is None or stepper.load() is None,
                             reason="no C compiler: the compiled steps or the stepper are not built")

SCENARIOS = [ROOT / "configs" / "impedance_wall.toml", *sorted((ROOT / "configs" / "ch4").glob("*.toml"))]
TOL = 1e-9


def short(path, seconds=0.6, **ctrl):
    return _short(path, seconds, **ctrl)


def run(cfg, mode, monkeypatch, hook=None):
    """(result, batches, {compiled component: its state}) of one run on path ``mode``."""
    set_mode(mode, monkeypatch)
    with build_system(cfg) as system:
        if hook is not None:
            hook(system)
        result = system.run()
        state = {}
        for c in system.components:
            if isinstance(c, _arm_kernel.CompiledStep):
                c._sync()
                state[c.name] = {k: repr(v) for k, v in vars(c).items()
                                 if k in ("_k", "S", "tau", "qd3", "energy", "max_force", "_sum_sq", "_n")}
    return result, system.batches, state


@needs_c
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_fused_equals_unfused_and_python(path, monkeypatch):
    cfg = short(path)
    fused, batches, state = run(cfg, "fused", monkeypatch)
    unfused, none, unfused_state = run(cfg, "unfused", monkeypatch)
    python, _, _ = run(cfg, "python", monkeypatch)
    assert none == []
    assert fused.status == "complete", fused.error
    # every compiled component runs inside the stepper's call with the FMUs
    assert set(state) <= fused_names(batches, "output"), (state, batches)
    assert "ctrl" in state
    assert_same(fused, unfused)
    assert state == unfused_state   # also what the results do not show (a monitor's grid index)
    assert_close(fused, python, TOL, 100)


@needs_c
@pytest.mark.parametrize("what, ctrl, message", [
    # the straight arm (q2 = 0) at t = 0: the impedance controller's Jacobian is singular
    ("impedance_wall", None, "component 'ctrl': arm Jacobian singular at q = (0.0000, 0.0000) rad"),
    # E_bar below the field's kinetic energy once the arm moves: PVFC's ConfigError naming the key
    ("pvfc_circle", {"E_bar": 0.05}, "components.ctrl.E_bar: E_bar = 0.05 J is below the field's kinetic energy"),
], ids=["jacobian-singular", "ebar-below-field"])
def test_a_failing_fused_kernel_raises_the_components_exception(what, ctrl, message, monkeypatch):
    if what == "impedance_wall":
        cfg = short(SCENARIOS[0])
        arm = cfg["components"]["arm"]
        arm["parameters"] = {**arm["parameters"], "q2_0": 0.0}
    else:
        cfg = short(ROOT / "configs" / "ch4" / f"{what}.toml", **ctrl)
    results = {mode: run(cfg, mode, monkeypatch) for mode in MODES}
    fused, batches, _ = results["fused"]
    assert "ctrl" in fused_names(batches, "output")
    assert fused.status == "failed"
    assert message in fused.error, fused.error
    assert_same(fused, results["unfused"][0])
    assert (results["python"][0].status, results["python"][0].error) == (fused.status, fused.error)


@needs_c
def test_a_wrapped_method_keeps_the_component_out_of_the_stepper(monkeypatch):
    calls = []

    def wrap(system):
        ctrl = system["ctrl"]
        original = ctrl.output

        def output(t):
            calls.append(t)
            original(t)
        ctrl.output = output

    cfg = short(SCENARIOS[0])
    wrapped, batches, _ = run(cfg, "fused", monkeypatch, wrap)
    assert len(calls) == wrapped.steps + 1
    assert "ctrl" not in fused_names(batches, "output") and "centre" in fused_names(batches, "output")
    assert_same(wrapped, run(cfg, "unfused", monkeypatch)[0])


@needs_c
def test_the_kernel_of_an_unknown_struct_reports_a_status():
    lib = _arm_kernel.load()
    fused = _arm_kernel.Fused(None, 99, 0)
    assert lib.hf_fused_output(ctypes.addressof(fused), None, None, 0.0, 1e-3) == _arm_kernel.UNKNOWN_KIND
    assert lib.hf_fused_advance(ctypes.addressof(fused), None, None, 0.0, 1e-3) == _arm_kernel.UNKNOWN_KIND
    assert fused.outputs == 0

