"""The chapter-3 components run inside the FMU stepper's call, handing back what their C step leaves.

The F/T sensors, Kalman filters, contact and CoG estimators hand their compiled steps to the
stepper (``hf_*_fused`` in ``_ch3_kernel.c``, :func:`hfcosim.estimation._kernel.stepper_kernel`).
Whatever the C step does not make (an invalid estimate, a new noise block, the filter's
first sample or full smoother logs) the stepper hands back: it stops, the component's
Python path makes the step, the call resumes at the next operation.  The paths of the same
scenario must agree bit for bit: whole steps in C (the default), one call per phase through
the extension or through ctypes, and each component's own ``output`` calling its C step
(``HFCOSIM_FMU_STEPPER=off``); the Python path (``kernel = "python"``) to 1e-12.
"""

import copy
import json

import numpy as np
import pytest

from hfcosim.cosim.builder import build_system, load_config
from hfcosim.estimation import _kernel
from hfcosim.estimation.components import CogEstimator, ContactEstimator, WrenchFilter
from hfcosim.estimation.sensor import ForceTorqueSensor
from hfcosim.experiments.kinds import ch3 as ch3_kind
from hfcosim.fmu import stepper

from _runs import assert_same, wrap_output
from conftest import ROOT

needs_c = pytest.mark.skipif(_kernel.load() is None or stepper.load() is None,
                             reason="no C compiler: the chapter-3 kernel or the stepper is not built")

CONFIGS = sorted((ROOT / "configs" / "ch3").glob("*.toml"))
CH3 = (ForceTorqueSensor, WrenchFilter, ContactEstimator, CogEstimator)
TOL = 1e-12
#: The stepper's paths: the environment of each, and whether the extension's run is used.
PATHS = {"steps": ({}, True), "phases": ({stepper.ENV: stepper.PHASES}, True),
         "phases-ctypes": ({stepper.ENV: stepper.PHASES}, False), "unfused": ({stepper.ENV: "off"}, True),
         "python": ({stepper.ENV: "off"}, True)}


def short(path, seconds):
    cfg = load_config(path)
    cfg["scenario"]["stop_time"] = cfg["scenario"]["start_time"] + seconds
    return cfg


def python_path(cfg):
    """``cfg`` with every chapter-3 component on its Python path (``kernel = "python"``)."""
    for comp in cfg["components"].values():
        if comp["type"] in ("ft_sensor", "wrench_filter", "contact_estimator", "cog_estimator"):
            comp["kernel"] = "python"
    return cfg


def run(cfg, path, monkeypatch, hook=None):
    """(result, kind metrics, system) of one run of ``cfg`` on the stepper's path ``path``."""
    env, extension = PATHS[path]
    monkeypatch.delenv(stepper.ENV, raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    stepper.load()
    saved = stepper._STATE.get("extension")
    if not extension:
        monkeypatch.setitem(stepper._STATE, "extension", None)
    if path == "python":
        cfg = python_path(copy.deepcopy(cfg))
    try:
        system = build_system(cfg)
        with system:
            if hook is not None:
                hook(system)
            result = system.run()
            metrics = ch3_kind.metrics(cfg, system, result) if result.status == "complete" else {}
    finally:
        stepper._STATE["extension"] = saved
    return result, metrics, system


def assert_close(a, b, tol=TOL):
    assert (a.status, a.steps, a.names) == (b.status, b.steps, b.names)
    for name in a.names:
        np.testing.assert_allclose(a.column(name), b.column(name), rtol=tol, atol=tol, err_msg=name)


def ch3_names(system):
    return {c.name for c in system.components if isinstance(c, CH3)}


def batch_names(system, phase):
    return {n for p, names in system.batches if p == phase for n in names}


def flickering(path, seconds):
    """The config with the raw contact estimators' threshold at the noise-free contact force: the noisy
    estimate is valid on some steps and not on others (and the raw CoG with it)."""
    cfg = short(path, seconds)
    probe = short(path, 0.01)
    with build_system(probe) as system:
        system.run()
        for side in "RL":  # the total contact force of each arm
            force = float(np.linalg.norm(system[f"ideal_{side}"].y[:3]))
            cfg["components"][f"contact_raw_{side}"]["min_force"] = force
    return cfg


@needs_c
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_ch3_scenario_runs_in_the_stepper_and_equals_the_other_paths(path, monkeypatch):
    cfg = short(path, 1.2)  # past the first refill of the sensors' noise blocks (1024 samples)
    steps, steps_metrics, system = run(cfg, "steps", monkeypatch)
    assert steps.status == "complete", steps.error
    # every chapter-3 component in the output call with the plant, and whole steps in C
    assert ch3_names(system) <= batch_names(system, "output"), system.batches
    assert system.loop_steps > 0.9 * steps.steps
    # the hand-backs happened: the filters' first samples, the sensors' new noise blocks
    assert all(c.python_steps >= 1 for c in system.components if isinstance(c, WrenchFilter))
    noisy = [c for c in system.components if isinstance(c, ForceTorqueSensor) and c.model.sigma.any()]
    assert noisy and all(c.samples > c.model.block for c in noisy)
    for other in ("phases", "unfused"):
        result, metrics, other_system = run(cfg, other, monkeypatch)
        assert_same(steps, result)
        assert json.dumps(metrics, sort_keys=True, default=repr) == \
            json.dumps(steps_metrics, sort_keys=True, default=repr)
        if other == "unfused":
            assert other_system.batches == []
        else:
            assert ch3_names(system) <= batch_names(other_system, "output") and other_system.loop_steps == 0
    python, python_metrics, _ = run(cfg, "python", monkeypatch)
    assert_close(steps, python)
    for key, value in python_metrics.items():
        if isinstance(value, float):
            assert abs(value - steps_metrics[key]) <= TOL * max(1.0, abs(value)), key


@needs_c
@pytest.mark.parametrize("path", ["steps", "phases", "phases-ctypes"])
def test_estimates_that_come_and_go_are_handed_back_on_every_path(path, monkeypatch):
    """Raw contacts valid on some steps only: the Python path names each invalid sample, the C step
    makes each valid one, and the run is the same as with every component calling its own step.
    Full smoother logs hand back too."""
    monkeypatch.setattr(_kernel, "LOG_ROWS", 97)
    cfg = flickering(ROOT / "configs" / "ch3" / "dual.toml", 0.8)
    fused, fused_metrics, system = run(cfg, path, monkeypatch)
    unfused, unfused_metrics, _ = run(cfg, "unfused", monkeypatch)
    assert fused.status == "complete", fused.error
    assert ch3_names(system) <= batch_names(system, "output")
    assert (system.loop_steps > 0) == (path == "steps")
    assert_same(fused, unfused)
    assert json.dumps(fused_metrics, sort_keys=True, default=repr) == \
        json.dumps(unfused_metrics, sort_keys=True, default=repr)
    steps = fused.steps + 1
    for name in ("contact_raw_R", "contact_raw_L", "cog_raw"):
        invalid = fused.metrics[f"{name}.invalid_samples"]
        assert 0.1 * steps < invalid < 0.9 * steps, (name, invalid)
        comp = system[name]
        assert fused.metrics[f"{name}.samples"] == steps
        assert 0 < comp.kernel_steps == steps - invalid
    smoothing = [c for c in system.components if isinstance(c, WrenchFilter) and c.smoother == "rts"]
    assert smoothing and all(c.python_steps > steps // 97 for c in smoothing)


@needs_c
def test_the_python_path_agrees_where_estimates_come_and_go(monkeypatch):
    cfg = flickering(ROOT / "configs" / "ch3" / "dual_lift.toml", 0.6)
    fused, fused_metrics, _ = run(cfg, "steps", monkeypatch)
    python, python_metrics, _ = run(cfg, "python", monkeypatch)
    assert_close(fused, python)
    assert fused.metrics["cog_raw.invalid_samples"] == python.metrics["cog_raw.invalid_samples"] > 0
    assert fused.metrics["cog_raw.invalid_reasons"] == python.metrics["cog_raw.invalid_reasons"]
    assert fused.metrics["contact_raw_R.first_invalid"] == python.metrics["contact_raw_R.first_invalid"]


@needs_c
@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
@pytest.mark.parametrize("path", ["steps", "phases"])
def test_an_error_in_a_handed_back_step_is_the_components_and_keeps_the_record(path, error, monkeypatch):
    """An exception (or Ctrl-C) in a step handed back in the middle of the stepper's call ends the run as it
    ends when the component makes its own call: same status, message, steps and recorded rows."""
    cfg = flickering(ROOT / "configs" / "ch3" / "dual.toml", 0.8)
    inner = ContactEstimator._python_output

    def failing(self, t):
        if self.name == "contact_raw_L" and t >= 0.3:
            raise error("no estimate")
        return inner(self, t)

    monkeypatch.setattr(ContactEstimator, "_python_output", failing)
    fused, _, system = run(cfg, path, monkeypatch)
    unfused, _, _ = run(cfg, "unfused", monkeypatch)
    assert "contact_raw_L" in batch_names(system, "output")
    if error is RuntimeError:
        assert fused.status == "failed"
        assert "RuntimeError in component 'contact_raw_L' at t = 0.3" in fused.error, fused.error
    else:
        assert fused.status == "interrupted"
    assert 0.3 <= fused.time[-1] + 1e-3 < 0.32   # the steps before the failing one are kept
    assert_same(fused, unfused)


class AdvancingSensor(ForceTorqueSensor):
    """The F/T sensor with its sample taken in the advance phase (a stateful kernel of the stepper):
    the hand-back of a new noise block then stops the advance call."""

    stateful = True

    def output(self, t):
        pass

    def advance(self, t, h):
        ForceTorqueSensor.output(self, t)

    def step_batch(self):
        ck = self._ck
        if ck is None or not stepper.enabled() or stepper.load() is None:
            return None
        import ctypes
        fused = _kernel.Fused(ck.params.ctypes.data, ck.noise.ctypes.data, None, None, 0)
        address = ctypes.cast(_kernel.load().hf_ft_fused, ctypes.c_void_p).value
        handle = stepper.Kernel(self, None, address, ctypes.addressof(fused), None,
                                handback=(_kernel.PYTHON, lambda phase, t, h: self._handback(phase, t, h)))
        handle.keep = fused
        return handle


@needs_c
def test_a_hand_back_in_the_advance_call(monkeypatch):
    cfg = short(ROOT / "configs" / "ch3" / "single_u010.toml", 2.2)
    cfg["components"]["sensor_R"]["type"] = "test_ch3_fused:AdvancingSensor"
    blocks = []

    def count(system):
        sensor = system["sensor_R"]
        inner = sensor._handback

        def handback(phase, t, h):
            blocks.append(phase)
            inner(phase, t, h)
        sensor._handback = handback

    fused, _, system = run(cfg, "steps", monkeypatch, count)
    assert fused.status == "complete", fused.error
    assert "sensor_R" in batch_names(system, "advance") and system.loop_steps > 0
    assert blocks == ["advance"] * 3   # 2201 samples: the first block of 1024 and two more
    unfused, _, _ = run(cfg, "unfused", monkeypatch)
    assert_same(fused, unfused)


@needs_c
def test_a_wrapped_output_keeps_an_estimator_out_of_the_stepper(monkeypatch):
    calls = []
    cfg = short(ROOT / "configs" / "ch3" / "single_u025.toml", 0.3)
    wrapped, _, system = run(cfg, "steps", monkeypatch, lambda system: wrap_output(system, "cog_kf", calls))
    assert len(calls) == wrapped.steps + 1
    assert "cog_kf" not in batch_names(system, "output") and "cog_raw" in batch_names(system, "output")
    assert system.loop_steps == 0
    assert_same(wrapped, run(cfg, "unfused", monkeypatch)[0])


def test_a_hand_back_status_must_be_nonzero():
    with pytest.raises(ValueError, match="nonzero"):
        stepper.Kernel(None, None, None, None, None, handback=(0, lambda phase, t, h: None))

