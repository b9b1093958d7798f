"""Fused lockstep cycles against the ordinary frame-by-frame cycles: compiled
(hfcosim.hil.session.compiled.CompiledLockstep, the default) and in Python
(hal.lockstep.FusedLockstep, ``HFCOSIM_HIL_COMPILED=off``).

Each rehearsal runs in lockstep compiled, Python fused and with ``HFCOSIM_HIL_FUSED=off``;
the CAN log (but its first line, the date), results.csv, events.csv, hil_cycles.csv (but the
wall-clock latency column) and metrics.json (but the timings and the fused figures) must be
the same bytes and values.  The irregular runs push cycles off the fused path mid-run (out-of-range
readings, their events and what follows) and back, with clamped commands sent fused.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from hfcosim.hil import run_hil

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "configs" / "hil"
TIMING = ("wall", "cpu", "per_s", "_time", "time_s", "latency", "write_s", "realtime_factor", "hil_fused",
          "hil_compiled")


def _run(tmp_path, monkeypatch, config, tag, fused, stop_time, overrides=None):
    """``fused``: True (compiled), "python" (the Python fused cycles) or False (ordinary)."""
    monkeypatch.setenv("HFCOSIM_HIL_FUSED", "on" if fused else "off")
    monkeypatch.setenv("HFCOSIM_HIL_COMPILED", "on" if fused is True else "off")
    out = tmp_path / tag
    overrides = dict(overrides or {})
    overrides["hil"] = {"compare_direct": False, **overrides.get("hil", {})}
    outcome = run_hil(HIL / config, mode="lockstep", outdir=out, plots=False, stop_time=stop_time,
                      overrides=overrides)
    assert outcome.status == "complete", outcome.error
    return out, outcome.metrics


def _same_run(a: Path, b: Path, ma: dict, mb: dict) -> None:
    log_a = (a / "can.asc").read_bytes().splitlines()
    log_b = (b / "can.asc").read_bytes().splitlines()
    assert len(log_a) > 100 and log_a[1:] == log_b[1:]
    for name in ("results.csv", "events.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    rows_a = list(csv.DictReader((a / "hil_cycles.csv").open()))
    rows_b = list(csv.DictReader((b / "hil_cycles.csv").open()))
    assert len(rows_a) == len(rows_b) > 0
    for ra, rb in zip(rows_a, rows_b, strict=True):
        ra.pop("latency_us"), rb.pop("latency_us")
        assert ra == rb
    keys = {k for k in set(ma) | set(mb) if not any(s in k for s in TIMING)}
    assert {k: ma.get(k) for k in keys} == {k: mb.get(k) for k in keys}
    assert json.loads((a / "metrics.json").read_text())["status"] == "complete"


@pytest.mark.parametrize("config, overrides", [
    ("pric_case4.toml", None),                                  # classic coarse frames
    ("pric_case4.toml", {"hal": {"bus": {"fd": True}}}),        # the FD layouts
    ("pric_case4_encoder.toml", None),                          # 2**17-count encoders, estimator
    ("cable_gamma1_fd.toml", None),                             # winch drives (tension mode)
    ("impedance_wall.toml", None),
])
def test_fused_cycles_write_what_the_ordinary_cycles_write(tmp_path, monkeypatch, config, overrides):
    a, ma = _run(tmp_path, monkeypatch, config, "compiled", True, 1.5, overrides)
    p, mp = _run(tmp_path, monkeypatch, config, "python", "python", 1.5, overrides)
    b, mb = _run(tmp_path, monkeypatch, config, "ordinary", False, 1.5, overrides)
    _same_run(a, b, ma, mb)
    _same_run(p, b, mp, mb)
    assert mb["hil_fused_phases"] == 0 and mb["hil_fused_off"] == "HFCOSIM_HIL_FUSED=off"
    # most phases fused (read, write and advance of each cycle); heartbeats and the first
    # cycles take the ordinary path; the compiled ones are fused phases too
    for m in (ma, mp):
        assert "hil_fused_off" not in m
        assert 0.5 * 3 * m["hil_cycles"] < m["hil_fused_phases"] < 3 * m["hil_cycles"]
    assert "hil_compiled_off" not in ma and mp["hil_compiled_off"] == "HFCOSIM_HIL_COMPILED=off"
    assert 0.5 * 3 * ma["hil_cycles"] < ma["hil_compiled_phases"] <= ma["hil_fused_phases"]
    assert mp["hil_compiled_phases"] == 0


def test_irregular_cycles_leave_and_rejoin_the_fused_path(tmp_path, monkeypatch):
    # commands clamped at 0.3 N m by the host (then sent fused when the cycle is regular), speed
    # limit 0.01 rad/s on the host's driver (out-of-range events: those reads in the ordinary
    # code), interleaved with fused phases
    overrides = {"hal": {"devices": {"joint1": {"effort_limits": [-0.3, 0.3]},
                                     "joint2": {"velocity_limit": 0.01}}}}
    b, mb = _run(tmp_path, monkeypatch, "pric_case4.toml", "ordinary", False, 2.0, overrides)
    for fused in (True, "python"):
        a, ma = _run(tmp_path, monkeypatch, "pric_case4.toml", str(fused), fused, 2.0, overrides)
        _same_run(a, b, ma, mb)
        assert ma["commands_clamped"] > 0 and ma["host_events"]
        assert 0 < ma["hil_fused_phases"] < 0.95 * 3 * ma["hil_cycles"]
        assert (ma["hil_compiled_phases"] > 0) if fused is True else ma["hil_compiled_phases"] == 0


@pytest.mark.parametrize("config, overrides, reason", [
    ("pric_case4_faults.toml", None, "faults are configured"),
    ("pric_case4_cia402.toml", None, "has no fused cycle"),
    ("cog_single.toml", None, "sensor noise"),
    ("pric_case4.toml", {"hil": {"log": "can.blf"}}, "CAN log has no fused lines"),
])
def test_systems_without_fused_cycles_say_why(tmp_path, monkeypatch, config, overrides, reason):
    _, m = _run(tmp_path, monkeypatch, config, "fused", True, 0.05, overrides)
    assert m["hil_fused_phases"] == 0 and reason in m["hil_fused_off"]
    assert m["hil_compiled_phases"] == 0 and m["hil_compiled_off"] == "no fused cycles"


def test_decode_own_equals_decode_for_every_codec():
    import numpy as np
    from hal.codecs import DBC_FILES, get_codec, load_database
    rng = np.random.default_rng(3)
    checked = 0
    for database in DBC_FILES:
        for msg in load_database(database).messages:
            codec = get_codec(database, msg.name)
            for _ in range(20):
                values = []
                for spec in codec.signals[:len(codec.value_names)]:
                    raw = int(rng.integers(int(spec.raw_min), int(spec.raw_max) + 1))
                    value = raw * spec.scale + spec.offset
                    values.append(min(max(value, spec.minimum), spec.maximum))
                try:
                    data = codec.encode(values)
                except Exception:   # noqa: BLE001 - a value the DBC range refuses: not a frame
                    continue
                assert codec.decode_own(data) == codec.decode(data)
                checked += 1
    assert checked > 100


def test_fused_cycles_leave_every_device_and_emulator_as_the_ordinary_ones(tmp_path, monkeypatch):
    # the session alone, driven with the same plant samples and commands both ways, some of them
    # irregular (commands beyond the limits: clamped on the ordinary path); then every plain
    # attribute of the host's devices and their tracks, the interface and the emulators
    import numpy as np
    from _runs import hil_session, snapshot as _snapshot
    snapshots = {}
    for fused in (True, "python", False):
        monkeypatch.setenv("HFCOSIM_HIL_FUSED", "on" if fused else "off")
        monkeypatch.setenv("HFCOSIM_HIL_COMPILED", "on" if fused is True else "off")
        (tmp_path / str(fused)).mkdir()
        # (0.65 s: not ending on a heartbeat)
        session, u = hil_session(HIL / "pric_case4.toml", tmp_path / str(fused), 0.65)
        drivers = list(session.host.actuators)
        for k in range(session.n_cycles):
            t = session.t0 + k * session.h
            u[:] = 0.1 + 0.2 * np.sin(0.01 * k + np.arange(len(u)))
            session.read_cycle(t)
            command = 25.0 if k % 97 == 5 else 0.5 * np.sin(0.02 * k)
            session.write_cycle(t, {d: float(command) for d in drivers})
        session.catch_up()   # (the compiled cycles' state written back to the hal objects)
        hw = session.host.hw
        snap = {"hw": _snapshot(hw), "host": _snapshot(session.host)}
        snap.update({f"dev {n}": _snapshot(d) for n, d in hw.devices.items()})
        snap.update({f"emu {e.name}": _snapshot(e) for e in session.device.emus})
        phases = session.fused.cycles if session.fused is not None else 0
        compiled = session.engine.phases if session.engine is not None else 0
        session.close()
        snapshots[fused] = (snap, phases, compiled)
    (ordinary_snap, none, _) = snapshots[False]
    assert none == 0
    for fused in (True, "python"):
        fused_snap, phases, compiled = snapshots[fused]
        assert 0 < phases < 3 * 651
        assert (compiled > 1000) if fused is True else compiled == 0
        assert fused_snap == ordinary_snap, fused
        assert fused_snap["host"]["clamped"] > 0 and fused_snap["emu joint1"]["commands_received"] > 500
