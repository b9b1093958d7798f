"""The per-frame fast paths of hal's emulators and drivers against the paths they shortcut.

* An emulator without faults encodes and sends with the frame's id and codec looked up once
  (``Emulator._emit_plain``); with faults configured every frame goes through
  :meth:`hal.faults.DeviceFaults.filter`.  A run with faults that never become active takes
  the general path and must write the same results.csv, events.csv and CAN log.
* The drivers' ``state`` sets the fields of the frozen state at once instead of through the
  dataclass ``__init__``: the object must equal the one the constructor builds, field by field,
  and stay frozen.
"""

from __future__ import annotations

import dataclasses
import math
import uuid
from pathlib import Path

import numpy as np
import pytest

from hal.devices import FTState, HardwareInterface, MotorState
from hal.emulators import build_emulators
from hfcosim.hil import run_hil

ROOT = Path(__file__).resolve().parents[1]
H = 1e-3


def _inert_faults(devices):
    """One drop fault per device that starts after the short run ends: the general send path, no fault."""
    return {"enabled": True, "seed": 0,
            "inject": [{"kind": "drop", "device": d, "rate": 1.0, "start_cycle": 20000, "duration": 1}
                       for d in devices]}


@pytest.mark.parametrize("config", ["pric_case4.toml", "pric_case4_cia402.toml"])
def test_emulators_without_faults_send_what_the_fault_path_sends(tmp_path, config):
    path = ROOT / "configs" / "hil" / config
    out = {}
    for tag, faults in (("fast", None), ("general", _inert_faults(("joint1", "joint2", "ft")))):
        overrides = {"hil": {"compare_direct": False}}
        if faults is not None:
            overrides["faults"] = faults
        outcome = run_hil(path, mode="lockstep", outdir=tmp_path / tag, plots=False, stop_time=0.4,
                          overrides=overrides)
        assert outcome.status == "complete", outcome.error
        out[tag] = tmp_path / tag
    fast, general = out["fast"], out["general"]
    assert (fast / "results.csv").read_bytes() == (general / "results.csv").read_bytes()
    assert (fast / "events.csv").read_bytes() == (general / "events.csv").read_bytes()
    log_fast = (fast / "can.asc").read_bytes().splitlines()[1:]    # the first line is the date
    log_general = (general / "can.asc").read_bytes().splitlines()[1:]
    assert len(log_fast) > 7 * 400 and log_fast == log_general


def _system(fd=False):
    return {"rate_hz": 1000.0, "check_bus_load": False,
            "bus": {"interface": "loopback", "channel": f"fast-{uuid.uuid4().hex}", "fd": fd},
            "devices": [{"type": "ft_sensor", "name": "ft", "node_id": 16, "sigma_force": 0.05, "force_range": 100.0,
                         "sigma_moment": 0.0025},
                        {"type": "motor_driver", "name": "joint", "node_id": 1, "role": "joint",
                         "effort_limits": [-20, 20], "time_constant": 0.002}]}


def _constructed(state):
    """The same state built by the dataclass constructor from the fields of ``state``."""
    cls = type(state)
    return cls(**{f.name: getattr(state, f.name) for f in dataclasses.fields(cls)})


def _reference_motor_state(drv):
    """What MotorDriver.state returned before the fast path: the constructor, from the driver's fields."""
    enabled, limited, warning, fault = drv._flags
    received = drv._sample_cycle >= 0
    return MotorState(role=drv.role, position=drv._position, velocity=drv._velocity, effort=drv._effort,
                      enabled=enabled, limited=limited, warning=warning, fault=fault, fault_bits=drv._fault_bits,
                      error_code=drv._error_code, nmt_state=drv._nmt, counter=drv._counter,
                      sample_cycle=drv._sample_cycle,
                      age_cycles=(drv._cycle - drv._sample_cycle) if received else -1,
                      valid=received and not fault and not drv.timed_out and not drv.stuck)


def _reference_ft_state(dev):
    """What FTSensor.state returned before the fast path."""
    flags = list(dev._flags.values())
    error = any(f[2] for f in flags)
    received = dev._sample_cycle >= 0
    return FTState(force=np.array(dev._force, dtype=float), moment=np.array(dev._moment, dtype=float),
                   saturated=any(f[0] for f in flags), warning=any(f[1] for f in flags), error=error,
                   counter=dev._counter, sample_cycle=dev._sample_cycle,
                   age_cycles=(dev._cycle - dev._sample_cycle) if received else -1,
                   valid=received and not error and not dev.timed_out and not dev.stuck)


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_driver_states_equal_the_constructed_ones_and_stay_frozen(fd):
    cfg = _system(fd)
    plant = {"q": 0.1, "dq": 0.0, "k": 0}
    # the force beyond its rated 100 N in some cycles: Saturated in the force frame only
    sources = {"ft": lambda: ((3.0 + plant["q"] + (150.0 if 20 <= plant["k"] < 25 else 0.0), -1.0, 2.0),
                              (0.1, 0.2, -0.3)),
               "joint": lambda: (plant["q"], plant["dq"])}
    emus = build_emulators(cfg, sources)
    seen = {"ft": [], "joint": []}
    with HardwareInterface(cfg) as hw:
        hw.configure().activate()
        for k in range(40):
            plant["q"] += 0.01
            plant["k"] = k
            plant["dq"] = math.sin(k / 5)
            hw.sync()
            emus.poll()
            state = hw.read()
            hw.write({"joint": 0.5 * math.cos(k / 7)})
            emus.poll()
            emus.advance((k + 1) * H)
            for name in seen:
                seen[name].append(state[name])
            assert state["joint"] == _reference_motor_state(hw.devices["joint"])
            assert repr(state["ft"]) == repr(_reference_ft_state(hw.devices["ft"]))
    emus.shutdown()
    joints, fts = seen["joint"], seen["ft"]
    assert all(type(s) is MotorState for s in joints) and all(type(s) is FTState for s in fts)
    # the states change from cycle to cycle (what the comparison below compares is not constant)
    assert len({s.position for s in joints}) > 30 and len({float(s.force[0]) for s in fts}) > 10
    assert joints[-1].valid and fts[-1].valid and joints[-1].age_cycles == 0
    assert 3 <= sum(s.saturated for s in fts) <= 6 and not fts[-1].saturated
    for s in joints:
        ref = _constructed(s)
        assert s == ref and hash(s) == hash(ref) and repr(s) == repr(ref)
        assert set(vars(s)) == {f.name for f in dataclasses.fields(MotorState)}
    for s in fts:
        ref = _constructed(s)
        assert repr(s) == repr(ref) and set(vars(s)) == {f.name for f in dataclasses.fields(FTState)}
        assert np.array_equal(s.force, ref.force) and s.force.dtype == np.float64 and s.force.shape == (3,)
    # frozen: no field can be set, and each cycle's state is its own object (older ones unchanged)
    with pytest.raises(dataclasses.FrozenInstanceError):
        joints[-1].position = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        fts[-1].valid = False
    assert joints[0] is not joints[1] and joints[0].position != joints[-1].position
    assert fts[0].force is not fts[1].force
