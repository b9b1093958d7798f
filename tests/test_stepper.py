"""The compiled FMU stepper (hfcosim.fmu.stepper) against the Python path it replaces.

The Python path (``HFCOSIM_FMU_STEPPER=off``) is the reference: on every shipped scenario
that drives FMUs, a short run with the stepper must give exactly the same recorded arrays;
a failing FMU call must give exactly the same error; Python components between FMUs, an
FMU with a wrapper on its step method and the Jacobi algorithm keep their behaviour; without
a compiler the run falls back to the Python path with one line saying so.
"""

import ctypes
import json
import logging
import math

import numpy as np
import pytest

from hfcosim.cosim.builder import build_system, load_config
from hfcosim.cosim.component import Component
from hfcosim.cosim.master import Connection, System
from hfcosim.errors import CompilerNotFoundError, SimulationError
from hfcosim.fmu import stepper
from hfcosim.fmu.component import FMUComponent

from conftest import ROOT

LIB = stepper.load()
needs_c = pytest.mark.skipif(LIB is None, reason="no C compiler: the stepper is not built")

SCENARIOS = sorted(p for p in (ROOT / "configs").rglob("*.toml")
                   if "hil" not in p.parts and "sweeps" not in p.parts and 'type = "fmu"' in p.read_text())


@pytest.fixture(params=["extension", "ctypes"])
def call_path(request, monkeypatch):
    """The stepper called as a CPython extension (when Python's headers were found) or through ctypes."""
    if request.param == "extension" and stepper._STATE.get("extension") is None:
        pytest.skip("the stepper was not built as a CPython extension (no Python.h)")
    if request.param == "ctypes":
        monkeypatch.setitem(stepper._STATE, "extension", None)
    return request.param


def short(config, seconds=0.2, **scenario):
    sc = {**config["scenario"], **scenario}
    sc["stop_time"] = sc["start_time"] + seconds
    return {**config, "scenario": sc}


def run(config, mode, monkeypatch, hook=None):
    """(result, batches) of one run with HFCOSIM_FMU_STEPPER=mode."""
    monkeypatch.setenv(stepper.ENV, mode)
    with build_system(config) as system:
        if hook is not None:
            hook(system)
        result = system.run(progress=getattr(system, "progress_hook", None), progress_every=0.0)
    return result, system.batches


def assert_same(a, b):
    """Same status, error, recorded arrays (bit for bit) and metrics (the monitors' figures too)."""
    assert a.status == b.status and a.error == b.error and a.steps == b.steps
    assert a.names == b.names
    assert np.array_equal(a.time, b.time)
    assert a.data.shape == b.data.shape and np.array_equal(a.data, b.data, equal_nan=True)
    assert json.dumps(a.metrics, sort_keys=True, default=repr) == json.dumps(b.metrics, sort_keys=True, default=repr)


def test_every_shipped_fmu_scenario_is_covered():
    kinds = {load_config(p)["scenario"]["kind"] for p in SCENARIOS}
    assert {"impedance_wall", "ch3", "ch4", "ch5"} <= kinds, kinds


@needs_c
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_stepper_results_equal_python_path(path, monkeypatch):
    config = short(load_config(path))
    reference, none = run(config, "off", monkeypatch)
    fused, batches = run(config, "auto", monkeypatch)
    assert none == []
    assert batches, "no FMU was driven by the stepper"
    assert reference.status == "complete", reference.error
    assert_same(fused, reference)


@needs_c
@pytest.mark.parametrize("variant", ["fmi3", "jacobi", "fmi3_jacobi"])
def test_stepper_fmi3_and_jacobi_equal_python_path(variant, call_path, monkeypatch):
    config = short(load_config(ROOT / "configs" / "impedance_wall.toml"), 0.5,
                   **({"algorithm": "jacobi"} if "jacobi" in variant else {}))
    if "fmi3" in variant:
        comps = {name: ({**table, "fmi_version": 3} if table.get("type") == "fmu" else table)
                 for name, table in config["components"].items()}
        config = {**config, "components": comps}
    reference, _ = run(config, "off", monkeypatch)
    fused, batches = run(config, "auto", monkeypatch)
    # the compiled ramp, controller and monitor run inside the FMUs' call (CompiledStep.step_batch)
    assert ("output", ["arm", "wall", "centre", "ctrl", "contact"]) in batches
    assert ("advance", ["arm", "wall"]) in batches
    assert reference.status == "complete", reference.error
    assert_same(fused, reference)


def _jump_wall(system):
    """At the first progress report, step the wall FMU once behind the master's back: its next
    fmi2DoStep gets a communication point the FMU is not at and returns fmi2Error."""
    wall = system["wall"]

    def progress(fraction, t):
        if not getattr(system, "jumped", False):
            system.jumped = True
            wall._fmu.doStep(currentCommunicationPoint=t, communicationStepSize=system.step)
    system.progress_hook = progress


def _terminate(name, after=0.0):
    """At the first progress report after ``after`` s, terminate FMU ``name`` behind the master's
    back: its next fmi2SetReal or fmi2DoStep returns fmi2Error (fmi2GetReal is allowed after
    fmi2Terminate)."""
    def hook(system):
        def progress(fraction, t):
            if t > after and not getattr(system, "stopped", False):
                system.stopped = True
                system[name]._fmu.terminate()
        system.progress_hook = progress
    return hook


@needs_c
@pytest.mark.parametrize("hook, call, fmu, t", [
    (_jump_wall, "fmi2DoStep", "wall", 0.256),
    # the output phase, the arm moving (the ramp starts at 0.5 s): the wall's x has changed
    (_terminate("wall", 0.6), "fmi2SetReal", "wall", 0.768),
    # the arm at rest, its torque unchanged since the last step: the set is skipped, doStep fails
    (_terminate("arm"), "fmi2DoStep", "arm", 0.256)], ids=["doStep", "setReal", "unchanged-input"])
def test_failing_call_raises_the_same_error(hook, call, fmu, t, call_path, monkeypatch):
    config = short(load_config(ROOT / "configs" / "impedance_wall.toml"), 1.0)
    reference, _ = run(config, "off", monkeypatch, hook)
    fused, batches = run(config, "auto", monkeypatch, hook)
    assert batches
    assert reference.status == "failed"
    assert reference.error.startswith(f"{call} of {fmu} failed (Error) at t = {t}"), reference.error
    assert_same(fused, reference)
    assert 0 < len(fused.time) < 1001


class Filter(Component):
    """A user's own Python component: first-order low-pass y' = (u - y) / tau, output the state."""

    def __init__(self, name, n, tau=0.01):
        ports = [f"p{i}" for i in range(n)]
        super().__init__(name, ports, [f"q{i}" for i in range(n)], feedthrough=False)
        self.tau = tau

    def setup(self, t0, h):
        self.state = np.array([1.0, 1.0, 0.0, 0.0][:len(self.inputs)])

    def output(self, t):
        self.y[:] = self.state

    def advance(self, t, h):
        self.state = self.state + h * (self.u - self.state) / self.tau


class Torque(Component):
    stateful = False

    def __init__(self):
        super().__init__("torque", [], ["tau1", "tau2"], feedthrough=False)

    def output(self, t):
        self.y[0] = 0.5 * math.sin(3 * t)
        self.y[1] = -0.2


def _split_system(fmu_paths, wrap=False):
    """arm -> filter (Python, stateful) -> wall -> arm: the stepper's runs are split by the filter."""
    arm = FMUComponent("arm", fmu_paths["TwoLinkArm"], {"gravity": 0.0, "q2_0": 1.2})
    wall = FMUComponent("wall", fmu_paths["Wall"], {"c": 1.05})
    filt, torque = Filter("filter", 4), Torque()
    if wrap:  # a wrapper on the instance, as an instrumented run sets it: that FMU stays in Python
        original = wall.advance
        wall.calls = 0

        def advance(t, h):
            wall.calls += 1
            original(t, h)
        wall.advance = advance
    conns = [Connection(("torque", "tau1"), ("arm", "tau1")), Connection(("torque", "tau2"), ("arm", "tau2")),
             Connection(("wall", "fx"), ("arm", "fx")), Connection(("wall", "fy"), ("arm", "fy"))]
    conns += [Connection(("arm", a), ("filter", f"p{i}")) for i, a in enumerate(("x", "y", "xd", "yd"))]
    conns += [Connection(("filter", f"q{i}"), ("wall", w)) for i, w in enumerate(("x", "y", "xd", "yd"))]
    return System([arm, filt, wall, torque], conns, 0.0, 0.5, 1e-3)


@needs_c
@pytest.mark.parametrize("wrap", [False, True])
def test_python_components_between_fmus_keep_working(fmu_paths, wrap, monkeypatch):
    results = {}
    for mode in ("off", "auto"):
        monkeypatch.setenv(stepper.ENV, mode)
        with _split_system(fmu_paths, wrap) as system:
            results[mode] = system.run()
            batches = system.batches
            if wrap:
                assert system["wall"].calls == 500
    assert results["off"].status == "complete", results["off"].error
    assert_same(results["auto"], results["off"])
    names = [n for _, group in batches for n in group]
    assert "arm" in names and "filter" not in names
    assert ("wall" in names) is not wrap
    # the wall is reached in the run: the filter's output crosses x = 1.05
    assert np.max(results["auto"].column("wall.penetration")) > 0.0


def test_feedthrough_component_with_a_held_input(fmu_paths, monkeypatch):
    """The wall's y is held at a given value, its other inputs are connected (the output phase
    copies only the connected ones): with and without the stepper."""
    out = {}
    for mode in ("off", "auto"):
        monkeypatch.setenv(stepper.ENV, mode)
        arm = FMUComponent("arm", fmu_paths["TwoLinkArm"], {"gravity": 0.0, "q2_0": 1.2})
        wall = FMUComponent("wall", fmu_paths["Wall"], {"c": 1.05})
        conns = [Connection(("wall", "fx"), ("arm", "fx")), Connection(("wall", "fy"), ("arm", "fy"))]
        conns += [Connection(("arm", a), ("wall", a)) for a in ("x", "xd", "yd")]
        held = {("arm", "tau1"): 0.3, ("arm", "tau2"): 0.0, ("wall", "y"): 0.25}
        with System([arm, wall], conns, 0.0, 0.3, 1e-3, input_values=held) as system:
            out[mode] = system.run()
        assert out[mode].status == "complete", out[mode].error
        # the wall sees the arm's x at the same step (feedthrough x -> penetration)
        x, pen = out[mode].column("arm.x"), out[mode].column("wall.penetration")
        assert np.allclose(pen, np.maximum(x - 1.05, 0.0), atol=1e-12)
    assert_same(out["auto"], out["off"])


def test_no_compiler_falls_back_with_one_line(monkeypatch, caplog):
    import hfcosim.fmu.compiler as compiler

    def no_compiler():
        raise CompilerNotFoundError("no compiler")

    monkeypatch.setattr(stepper, "_STATE", {})  # as in a fresh process
    monkeypatch.setenv(stepper.ENV, "auto")
    config = short(load_config(ROOT / "configs" / "impedance_wall.toml"), 0.05)
    results = []
    with caplog.at_level(logging.WARNING, logger="hfcosim"):
        for _ in range(2):
            with build_system(config) as system:  # the FMUs are built (and cached) first
                with monkeypatch.context() as patch:
                    patch.setattr(compiler, "find_compiler", no_compiler)
                    results.append(system.run())
            assert system.batches == []
    lines = [r.getMessage() for r in caplog.records if r.name == "hfcosim"]
    assert len(lines) == 1 and "\n" not in lines[0]
    assert "no C compiler found" in lines[0] and "Python" in lines[0]
    assert results[0].status == "complete"
    assert_same(results[1], results[0])


@needs_c
def test_stepper_layout_matches_mirrors():
    assert stepper.layout_mismatches(LIB) == []


# -- the C stepper against fake FMUs: FMI functions written as ctypes callbacks -------------

_D, _U = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_uint)
_SET2 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _U, ctypes.c_size_t, _D)
_STEP2 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)
_SET3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _U, ctypes.c_size_t, _D, ctypes.c_size_t)
_B = ctypes.POINTER(ctypes.c_bool)
_STEP3 = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool,
                          _B, _B, _B, _D)


class FakeFMU:
    """What stepper.Unit reads from an FMUComponent, with FMI functions that log their calls.

    ``status[call]`` is what the next ``set``, ``get`` or ``step`` returns; the FMU's outputs
    are 10 x its inputs as last set; ``terminate`` makes fmi3DoStep ask to terminate.
    """

    def __init__(self, signals, i0, n_in, o0, n_out, feed=True, fmi3=False):
        self.fmi3, self._feed, self._n_in, self._n_out = fmi3, feed, n_in, n_out
        self.u, self.y = signals[i0:i0 + n_in], signals[o0:o0 + n_out]
        self._vr_in = (ctypes.c_uint * n_in)(*range(n_in))
        self._vr_out = (ctypes.c_uint * n_out)(*range(n_out))
        self._c = 12345
        self.calls, self.status, self.state, self.terminate = [], {}, [0.0] * n_in, False

        def set_real(c, vr, n, values, *rest):
            self.calls.append(("set", tuple(values[i] for i in range(n))))
            status = self.status.pop("set", 0)
            if status <= 1:
                self.state = [values[i] for i in range(n)]
            return status

        def get_real(c, vr, n, values, *rest):
            self.calls.append(("get",))
            for i in range(n):
                values[i] = 10.0 * self.state[i % len(self.state)]
            return self.status.pop("get", 0)

        def step2(c, t, h, flag):
            self.calls.append(("step", t, h))
            return self.status.pop("step", 0)

        def step3(c, t, h, flag, event, terminate, early, last):
            self.calls.append(("step", t, h))
            terminate[0] = self.terminate
            return self.status.pop("step", 0)

        s, g = (_SET3, _SET3) if fmi3 else (_SET2, _SET2)
        self._set_real, self._get_real = s(set_real), g(get_real)
        self._do_step = _STEP3(step3) if fmi3 else _STEP2(step2)
        self.failures = []

    def _fail(self, function, status):
        self.failures.append((function, status, self._time))
        return RuntimeError(f"{function} failed with {status}")

    def _terminated_by_fmu(self, t):
        self.failures.append(("terminate", t))
        return RuntimeError("terminated")


@needs_c
@pytest.mark.parametrize("fmi3", [False, True])
def test_stepper_calls_skips_and_copies_like_the_python_path(fmi3, call_path):
    signals = np.zeros(8)
    fmu = FakeFMU(signals, 0, 2, 2, 2, feed=True, fmi3=fmi3)
    unit = stepper.Unit(fmu)
    # output phase: copy signals[6:8] -> inputs, set, get; then a copy-only item after it
    output = stepper.fuse("output", [(unit, np.array([0, 1]), np.array([6, 7])),
                                     (None, np.array([4, 5]), np.array([2, 3]))], signals)
    advance = stepper.fuse("advance", [(unit, None, None)], signals)
    signals[6:8] = [1.5, -2.0]
    output(0.0)
    assert fmu.calls == [("set", (1.5, -2.0)), ("get",)]
    assert list(signals) == [1.5, -2.0, 15.0, -20.0, 15.0, -20.0, 1.5, -2.0]
    advance(0.0, 0.1)  # inputs unchanged since the last set: no set
    assert fmu.calls[2:] == [("step", 0.0, 0.1)]
    signals[6] = 0.0
    output(0.1)
    signals[0] = -0.0  # the input (as the master's advance copy leaves it): equal as a number,
    advance(0.1, 0.1)  # different bits: set again, as the Python path does
    assert [c[0] for c in fmu.calls[3:]] == ["set", "get", "set", "step"]
    assert math.copysign(1.0, fmu.state[0]) == -1.0
    signals[6] = math.nan
    output(0.2)
    output(0.2)  # NaN with the same bits: unchanged
    assert [c[0] for c in fmu.calls[7:]] == ["set", "get", "get"]
    # a Warning passes; a Discard stops the run naming the call, at the time of the phase
    fmu.status["set"] = 1
    signals[7] = 3.0
    output(0.3)
    fmu.status["step"] = 2
    with pytest.raises(RuntimeError, match="DoStep failed with 2"):
        advance(0.3, 0.1)
    assert fmu.failures == [(("fmi3" if fmi3 else "fmi2") + "DoStep", 2, 0.3)]
    # a failed set is not recorded as set: the next phase sets again
    fmu.status["set"] = 3
    signals[7] = 4.0
    n = len(fmu.calls)
    with pytest.raises(RuntimeError, match=("SetFloat64" if fmi3 else "SetReal") + " failed with 3"):
        output(0.4)
    assert len(fmu.calls) == n + 1 and fmu.calls[n][0] == "set"  # no get after the failed set
    assert fmu.calls[n][1][1] == 4.0
    advance(0.4, 0.1)
    assert [c[0] for c in fmu.calls[n + 1:]] == ["set", "step"]


@needs_c
def test_stepper_fmi3_terminate_request(call_path):
    signals = np.zeros(4)
    first = FakeFMU(signals, 0, 1, 1, 1, fmi3=True)
    second = FakeFMU(signals, 2, 1, 3, 1, fmi3=True)
    advance = stepper.fuse("advance", [(stepper.Unit(first), None, None), (stepper.Unit(second), None, None)],
                           signals)
    advance(0.0, 0.5)
    first.terminate = True
    with pytest.raises(RuntimeError, match="terminated"):
        advance(0.5, 0.5)
    assert first.failures == [("terminate", 1.0)]
    assert [c[0] for c in second.calls] == ["set", "step"]  # the run stopped at the first FMU


class KernelFilter(Filter):
    """The Filter with its step handed to the stepper as kernels (ctypes callbacks standing in
    for compiled C): the same arithmetic, run inside the FMUs' calls."""

    def __init__(self, *args, fail_at=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.fail_at = fail_at

    def step_batch(self):
        if not stepper.enabled() or stepper.load() is None:  # the reference: the Python path
            return None
        n = len(self.inputs)

        def output(context, u, y, t, h):
            for i in range(n):
                y[i] = self.state[i]
            return 0

        def advance(context, u, y, t, h):
            if self.fail_at is not None and t >= self.fail_at:
                return 7
            self.state = self.state + h * (np.ctypeslib.as_array(u, (n,)) - self.state) / self.tau
            return 0

        self._kernels = (stepper.KERNEL_TYPE(output), stepper.KERNEL_TYPE(advance))
        address = [ctypes.cast(k, ctypes.c_void_p).value for k in self._kernels]
        return stepper.Kernel(self, address[0], address[1], None, self.error)

    def error(self, status, t, h):
        return SimulationError(f"component {self.name!r}: state update failed (status {status}) at t = {t}")

    def advance(self, t, h):
        if self.fail_at is not None and t >= self.fail_at:
            raise self.error(7, t, h)
        super().advance(t, h)


@needs_c
@pytest.mark.parametrize("fail_at", [None, 0.25])
def test_a_compiled_component_runs_inside_the_fmus_call(fmu_paths, fail_at, call_path, monkeypatch):
    results = {}
    for mode in ("off", "auto"):
        monkeypatch.setenv(stepper.ENV, mode)
        system = _split_system(fmu_paths)
        filt = KernelFilter("filter", 4, fail_at=fail_at)
        system = System([system["arm"], filt, system["wall"], system["torque"]], system.connections,
                        0.0, 0.5, 1e-3)
        with system:
            results[mode] = system.run()
            batches = system.batches
    if fail_at is None:
        assert results["off"].status == "complete", results["off"].error
        assert np.max(results["off"].column("wall.penetration")) > 0.0
    else:
        assert results["off"].status == "failed"
        assert results["off"].error == "component 'filter': state update failed (status 7) at t = 0.25"
    assert_same(results["auto"], results["off"])
    assert ("advance", ["arm", "filter", "wall"]) in batches
    assert any(phase == "output" and "filter" in names and len(names) > 1 for phase, names in batches)


@needs_c
def test_fuse_refuses_copies_outside_the_signals():
    signals = np.zeros(4)
    with pytest.raises(ValueError, match="outside the 4 signals"):
        stepper.fuse("output", [(None, np.array([1]), np.array([4]))], signals)
    with pytest.raises(ValueError, match="float64"):
        stepper.fuse("output", [], np.zeros(4, dtype=np.float32))


# -- whole steps in one call (stepper.steps): every component in the stepper's calls ---------

def _master_steps(n, every, rows):
    """The steps the master makes itself (the master's docstring, "Batches"): the first and the
    last, each one after which it checks the signals (k + 1 a multiple of 256), each one that
    records the last row of the recorder's buffers of ``rows`` rows."""
    own = {0, n} | {k for k in range(n) if (k + 1) % 256 == 0}
    return own | {k for k in range(0, n + 1, every) if (k // every) % rows == rows - 1}


def _run_with(config, mode, monkeypatch, recorder=None):
    monkeypatch.setenv(stepper.ENV, mode)
    with build_system(config) as system:
        result = system.run(recorder=recorder)
    return result, system.loop_steps


@needs_c
@pytest.mark.parametrize("every, chunk", [(1, None), (3, None), (3, 5), (1, 7)])
def test_whole_steps_in_one_call_equal_the_python_path(every, chunk, tmp_path, monkeypatch):
    """impedance_wall, 0.7 s (700 steps; with every 3rd recorded the last step records no row):
    whole steps in one call, one call per phase and the Python path give the same arrays bit
    for bit, in memory and streamed in chunks of ``chunk`` rows (a flush inside the runs)."""
    from hfcosim.cosim.recorder import StreamRecorder

    config = short(load_config(ROOT / "configs" / "impedance_wall.toml"), 0.7, output_interval=every * 1e-3)
    results, loops = {}, {}
    for mode in ("off", stepper.PHASES, "auto"):
        recorder = None if chunk is None else StreamRecorder(tmp_path / f"{mode}.csv", chunk_rows=chunk)
        results[mode], loops[mode] = _run_with(config, mode, monkeypatch, recorder)
    reference = results["off"]
    assert reference.status == "complete", reference.error
    assert reference.steps == 700 and len(reference.time) == 700 // every + 1
    assert loops["off"] == loops[stepper.PHASES] == 0
    rows = chunk or len(reference.time)
    assert loops["auto"] == 701 - len(_master_steps(700, every, rows))
    for mode in (stepper.PHASES, "auto"):
        assert_same(results[mode], reference)
    for r in results.values():
        r.record.close()


@needs_c
@pytest.mark.parametrize("fail_at", [None, 0.3, 0.511])
def test_a_kernel_failing_inside_whole_steps_raises_the_same_error(fmu_paths, fail_at, call_path, monkeypatch):
    """arm, a compiled filter and the wall, the torques held: every component is in the stepper's
    calls, so whole steps run in one call; the filter's kernel failing at 0.3 s (inside a run of
    steps) or at 0.511 s (a step the master makes) gives the error and the rows of the Python path."""
    results, loops = {}, {}
    for mode in ("off", stepper.PHASES, "auto"):
        monkeypatch.setenv(stepper.ENV, mode)
        base = _split_system(fmu_paths)
        filt = KernelFilter("filter", 4, fail_at=fail_at)
        conns = [c for c in base.connections if c.source[0] != "torque"]
        held = {("arm", "tau1"): 0.4, ("arm", "tau2"): -0.1}
        with System([base["arm"], filt, base["wall"]], conns, 0.0, 0.8, 1e-3, input_values=held) as system:
            results[mode] = system.run()
            loops[mode] = system.loop_steps
            batches = system.batches
    reference = results["off"]
    if fail_at is None:
        assert reference.status == "complete", reference.error
        assert np.max(reference.column("wall.penetration")) > 0.0
        assert loops["auto"] == 801 - len(_master_steps(800, 1, 801))
    else:
        assert reference.status == "failed"
        assert reference.error == f"component 'filter': state update failed (status 7) at t = {fail_at}"
        assert loops["auto"] > 0
    assert batches == [("output", ["arm", "filter", "wall"]), ("advance", ["arm", "filter", "wall"])]
    assert loops[stepper.PHASES] == 0
    for mode in (stepper.PHASES, "auto"):
        assert_same(results[mode], reference)


@needs_c
def test_buffers_the_call_cannot_fill_keep_one_call_per_phase(monkeypatch):
    """A recorder whose buffers are column-major: the call for whole steps is not made (the
    master fills the rows itself), with the same results."""
    from hfcosim.cosim.recorder import Recorder

    class ColumnMajor(Recorder):
        def _buffers(self):
            self._data = np.asfortranarray(np.empty((self.capacity, len(self.names))))
            self._time = np.empty(self.capacity)
            return self._data, self._time

    config = short(load_config(ROOT / "configs" / "impedance_wall.toml"), 0.4)
    reference, _ = _run_with(config, "auto", monkeypatch)
    result, loop = _run_with(config, "auto", monkeypatch, ColumnMajor())
    assert loop == 0 and not result.data.flags.c_contiguous
    assert_same(result, reference)


@needs_c
def test_steps_call_records_fails_and_never_writes_past_the_buffers():
    """stepper.steps on a fake FMU: the steps' times are t0 + k*h as the master computes them, a row
    every ``every`` steps, a failed call returns its step and its error, and a stop past the
    buffers' rows stops before writing outside them."""
    from hfcosim.errors import FMUError

    signals = np.zeros(6)
    fmu = FakeFMU(signals, 0, 2, 2, 2)
    unit = stepper.Unit(fmu)
    output = stepper.fuse("output", [(unit, np.array([0, 1]), np.array([4, 5]))], signals)
    advance = stepper.fuse("advance", [(unit, None, None)], signals)
    rec, times = np.full((3, 2), -1.0), np.full(3, -1.0)
    call = stepper.steps(output, advance, rec, times, np.array([3, 2]), 2, 0.5, 0.1)
    signals[4:6] = [1.5, -2.0]
    assert call(1, 6, 0) == (6, 2, None)
    assert [c for c in fmu.calls if c[0] == "step"] == [("step", 0.5 + k * 0.1, 0.1) for k in range(1, 6)]
    assert [c[0] for c in fmu.calls[:2]] == ["set", "get"] and ("set",) not in [c[:1] for c in fmu.calls[2:]]
    assert times[:2].tolist() == [0.5 + 2 * 0.1, 0.5 + 4 * 0.1] and rec[:2].tolist() == [[-20.0, 15.0]] * 2
    fmu.status["step"] = 3  # step 6 records its row, then its doStep fails
    k, row, error = call(6, 9, 2)
    assert (k, row) == (6, 3) and isinstance(error, RuntimeError) and "DoStep failed with 3" in str(error)
    assert fmu.failures == [("fmi2DoStep", 3, 0.5 + 6 * 0.1)]
    with pytest.raises(FMUError, match="past the recorder's 3 rows at step 8"):
        call(7, 20, 3)  # step 8 would record a fourth row
    assert rec[2].tolist() == [-20.0, 15.0] and times[2] == 0.5 + 6 * 0.1
    assert [c for c in fmu.calls if c[0] == "step"][-1] == ("step", 0.5 + 7 * 0.1, 0.1)
    # buffers the call cannot fill: none
    assert stepper.steps(output, advance, np.asfortranarray(rec), times, np.array([3, 2]), 2, 0.5, 0.1) is None
    assert stepper.steps(output, advance, rec[:, :1], times, np.array([3, 2]), 2, 0.5, 0.1) is None
