"""Fault injection end to end through HIL runs: every injected fault is detected within
its bound, the actuators go to the safe state in the cycle of the detection (zero torque
for joint drivers, minimum tension for winch drivers), the event is recorded, the run
goes on to its last cycle and every frame is in the CAN log."""

import csv
import json
from pathlib import Path

import can
import numpy as np
import pytest

from hfcosim.hil import run_hil

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
FAULTS = ROOT / "configs" / "hil" / "pric_case4_faults.toml"


def _cycles(folder):
    with open(folder / "hil_cycles.csv") as f:
        header = next(csv.reader(f))
    data = np.loadtxt(folder / "hil_cycles.csv", delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def _events(folder):
    with open(folder / "events.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def rehearsal(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults")
    outcome = run_hil(FAULTS, outdir=out, plots=False, stop_time=1.6)
    return out, outcome


def test_every_fault_kind_detected_within_its_bound_and_followed_by_the_safe_state(rehearsal):
    out, outcome = rehearsal
    assert outcome.status == "complete"
    m = json.loads((out / "metrics.json").read_text())
    kinds = {r["kind"]: r for r in m["faults"]}
    assert set(kinds) == {"drop", "delay", "corrupt", "stuck", "fault_bit", "silent"}
    assert m["faults_injected"] == m["faults_detected"] == m["faults_detected_within_bound"] == 6
    expected = {"drop": ("counter_gap", 1), "delay": ("counter_gap", 1), "corrupt": ("decode_error", 0),
                "stuck": ("stuck", 18), "fault_bit": ("fault_bits", 0), "silent": ("timeout", 2)}
    cycles = _cycles(out)
    episodes = {e["enter_cycle"]: e for e in m["safe_state_episodes"]}
    for kind, (event, latency) in expected.items():
        row = kinds[kind]
        assert row["injected"] and row["first_injection_cycle"] == row["start_cycle"], row
        assert row["detected_as"] == event and row["detection_latency_cycles"] == latency, row
        d = row["detected_cycle"]
        assert row["safe_state_at_detection"] and d in episodes, row
        # from the detection on, until the host leaves the safe state, every driver is sent
        # 0 N m and applies it (ideal torque loop); the cycle before, the controller's torque
        exit = episodes[d]["exit_cycle"]
        assert exit is not None and exit > d
        for drv in ("joint1", "joint2"):
            assert np.all(cycles[f"{drv}_setpoint"][d:exit] == 0.0), (kind, drv)
            assert np.all(cycles[f"{drv}_applied"][d:exit] == 0.0), (kind, drv)
            assert cycles[f"{drv}_setpoint"][d - 1] != 0.0, (kind, drv)
        assert np.all(cycles["safe_state"][d:exit] == 1.0) and cycles["safe_state"][d - 1] == 0.0
    # recorded: one events.csv row per host event, the safe-state reason names it
    events = _events(out)
    for kind, (event, _) in expected.items():
        d = kinds[kind]["detected_cycle"]
        assert any(int(e["cycle"]) == d and e["kind"] == event and e["device"] == kinds[kind]["device"]
                   for e in events), kind
        assert episodes[d]["reason_kind"] == event
    # the injector's own counts: per frame (drop, delay, corrupt) or per cycle
    assert m["fault_injections"] == {"ft": {"drop": 2, "stuck": 60}, "joint1": {"delay": 1, "silent": 10},
                                     "joint2": {"corrupt": 1, "fault_bit": 5}}


def test_nothing_crashes_and_every_frame_is_logged(rehearsal):
    out, outcome = rehearsal
    m = outcome.metrics
    assert m["hil_cycles"] == 1601 and m["steps"] == 1600 and not outcome.error
    frames = list(can.ASCReader(str(out / "can.asc")))
    assert sum(not f.is_rx for f in frames) == m["frames_sent"]
    assert sum(f.is_rx for f in frames) == m["frames_received"]
    # the silent joint1 (cycles 1200..1209) sent nothing: no feedback frame 0x181 stamped then
    silent = [f for f in frames if f.arbitration_id == 0x181 and 1.2 - 1e-9 <= f.timestamp < 1.21 - 1e-9]
    assert silent == []
    # the corrupted frame is in the log as it was on the bus (E2E CRC wrong)
    from hal.codecs import get_codec
    from hal.errors import HalDecodeError
    codec = get_codec("motor_driver", "MD_Feedback")
    bad = [f for f in frames if f.arbitration_id == 0x182 and abs(f.timestamp - 0.6) < 1e-9]
    assert len(bad) == 1
    with pytest.raises(HalDecodeError):
        codec.decode(bytes(bad[0].data), 0x182)


def test_winch_fault_puts_every_cable_at_its_minimum_tension(tmp_path):
    """CAN FD cable arm: a latched fault on one winch -> all six winches at 0.2 N, encoders at 0 N m."""
    from hfcosim.cosim.builder import load_config
    try:
        load_config(ROOT / "configs" / "ch5" / "gamma1.toml")
    except Exception as exc:  # the chapter-5 scenario is developed separately
        pytest.skip(f"configs/ch5/gamma1.toml does not load: {exc}")
    overrides = {"faults": {"enabled": True, "seed": 1, "inject": [
        {"kind": "fault_bit", "device": "winch3", "bits": ["OverTemperature"], "start_cycle": 50}]}}
    outcome = run_hil(ROOT / "configs" / "hil" / "cable_gamma1_fd.toml", outdir=tmp_path, plots=False,
                      stop_time=0.15, overrides=overrides)
    assert outcome.status == "complete"
    row, = outcome.metrics["faults"]
    assert row["detected_cycle"] == 50 and row["detected_as"] == "fault_bits" and row["safe_state_at_detection"]
    cycles = _cycles(tmp_path)
    for i in range(1, 7):
        assert np.all(cycles[f"winch{i}_setpoint"][50:] == 0.2)
        assert np.all(cycles[f"winch{i}_applied"][50:] == (0.0 if i == 3 else 0.2)), i   # winch3: output off
        assert 0.2 < cycles[f"winch{i}_setpoint"][49] <= 5.0
    for j in (1, 2):
        assert np.all(cycles[f"joint{j}_setpoint"] == 0.0)
    assert outcome.metrics["safe_state_at_end"]
