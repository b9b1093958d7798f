"""Comparisons of two runs of the same system (``RunResult``), shared by the tests of the compiled paths."""

import json
import math

import numpy as np

from hfcosim.control import _arm_kernel
from hfcosim.cosim.builder import load_config
from hfcosim.fmu import stepper

#: The three paths of a compiled scenario: the environment of each.
MODES = {"fused": {}, "unfused": {stepper.ENV: "off"},
         "python": {stepper.ENV: "off", _arm_kernel.ENV_VAR: "python"}}


def short(path, seconds, arm=None, **ctrl):
    """The config at ``path``, ``seconds`` long, with ``ctrl`` (and the arm's ``arm``) parameters set."""
    cfg = load_config(path)
    cfg["scenario"]["stop_time"] = cfg["scenario"]["start_time"] + seconds
    cfg["components"]["ctrl"].update(ctrl)
    if arm:
        cfg["components"]["arm"]["parameters"].update(arm)
    return cfg


def wrap_output(system, name, calls):
    """Wrap the ``output`` of component ``name`` on its instance, recording each call's time in
    ``calls`` (a wrapped output keeps the component out of the stepper's batches)."""
    comp = next(c for c in system.components if c.name == name)
    inner = comp.output

    def output(t):
        calls.append(t)
        return inner(t)
    comp.output = output


def set_mode(mode, monkeypatch):
    """Put the environment of path ``mode`` (a key of :data:`MODES`) in place."""
    for key in (stepper.ENV, _arm_kernel.ENV_VAR):
        monkeypatch.delenv(key, raising=False)
    for key, value in MODES[mode].items():
        monkeypatch.setenv(key, value)

#: Metrics that measure the machine, not the run.
TIMING = ("wall_time_s", "cpu_time_s", "realtime_factor", "us_per_step", "cpu_us_per_step", "results_write_s")


def strip_timing(metrics):
    return {k: v for k, v in metrics.items() if k not in TIMING}


def assert_same(a, b):
    """Bit for bit: status, steps, names, every recorded value and every metric but the timing ones."""
    assert (a.status, a.error, a.steps, a.names) == (b.status, b.error, b.steps, b.names)
    assert np.array_equal(a.time, b.time) and np.array_equal(a.data, b.data, equal_nan=True)
    assert json.dumps(strip_timing(a.metrics), sort_keys=True, default=repr) == \
        json.dumps(strip_timing(b.metrics), sort_keys=True, default=repr)


def assert_close(a, b, tol, min_rows):
    """To ``tol`` (relative, absolute below 1), with at least ``min_rows`` recorded rows."""
    assert (a.status, a.error, a.steps, a.names) == (b.status, b.error, b.steps, b.names)
    assert a.data.shape == b.data.shape and len(a.data) > min_rows
    assert np.all(np.abs(a.data - b.data) <= tol * np.maximum(1.0, np.abs(b.data)))
    for key, value in strip_timing(b.metrics).items():
        if isinstance(value, float) and math.isfinite(value):
            assert abs(a.metrics[key] - value) <= tol * max(1.0, abs(value)), key


def fused_names(batches, phase):
    """The components of the batches of ``phase`` that also drive the FMU ('arm')."""
    return {n for p, names in batches if p == phase and "arm" in names for n in names}


def hil_session(path, outdir, stop_time, overrides=None, u_value=None):
    """A lockstep :class:`~hfcosim.hil.session.InProcessSession` of the HIL config at ``path`` started
    without a master: ``(session, u)``, ``u`` the sampled plant outputs it reads (one per
    (component, port) the devices sample, :meth:`HILConfig.sampled_signals`; ``u_value``
    everywhere, else 0.1 ... 0.5)."""
    from hfcosim.hil.config import load_hil_config
    from hfcosim.hil.session import InProcessSession
    cfg = load_hil_config(path, stop_time=stop_time, overrides=overrides)
    index = {s: i for i, s in enumerate(cfg.sampled_signals())}
    u = np.full(len(index), u_value) if u_value is not None else np.linspace(0.1, 0.5, len(index))
    session = InProcessSession(cfg, "lockstep", outdir)
    session.start(session.t0, session.h, u, index)
    return session, u


def snapshot(obj, depth=0):
    """The plain values of an object's attributes (and of its tracks and containers of them)."""
    import enum
    plain = (int, float, bool, str, bytes, type(None), enum.Enum)
    out = {}
    names = list(getattr(obj, "__dict__", {})) + list(getattr(type(obj), "__slots__", ()))
    for name in names:
        value = getattr(obj, name, None)
        if isinstance(value, plain):
            out[name] = value
        elif isinstance(value, (tuple, list)) and all(isinstance(v, plain) for v in value):
            out[name] = tuple(value)
        elif isinstance(value, dict) and all(isinstance(v, plain) or isinstance(v, tuple) and
                                             all(isinstance(x, plain) for x in v) for v in value.values()):
            out[name] = dict(value)
        elif isinstance(value, (set, frozenset)) and all(isinstance(v, plain) for v in value):
            out[name] = sorted(map(str, value))
        elif name == "_tracks" and depth == 0:
            out[name] = [snapshot(t, 1) for t in value]
    return out
