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
