"""What the host notices on any bus: frozen drive feedback (on by default), lost heartbeats, forged
command frames from a stranger on the bus, a second command in one cycle (the drive refuses the cycle),
NMT commands the host did not send.  Each is an event that puts the actuators in the safe state."""

from __future__ import annotations

import math
import uuid

import can
import pytest

from hal.devices import HardwareInterface, MotorDriver
from hal.emulators import build_emulators
from hal.protocol import NMT_ID, SYNC_ID

H = 1e-3
START = 100


def _config(fd=False):
    return {
        "rate_hz": 1000.0, "check_bus_load": False,
        "bus": {"interface": "virtual", "channel": f"detect-{uuid.uuid4().hex}", "fd": fd},
        "devices": [{"type": "motor_driver", "name": "joint", "node_id": 1, "role": "joint",
                     "effort_limits": [-20, 20], "timeout_cycles": 3}],
    }


def _varying(k):
    return {"joint": 4.0 * math.sin(2 * math.pi * k / 200.0)}


def _run(cfg, n, faults=(), commands=_varying, stranger=None):
    emus = build_emulators(cfg, {"joint": lambda: (0.3, 0.0)}, faults={"seed": 1, "faults": list(faults)})
    hw = HardwareInterface(cfg).configure().activate()
    applied = []
    try:
        for k in range(n):
            hw.sync()
            emus.poll()
            hw.read()
            hw.write(commands(k))
            if stranger is not None:  # a second command after the host's, before the drive steps
                stranger(k)
            emus.poll()
            emus.advance((k + 1) * H)
            applied.append(emus["joint"].applied_effort)
        return hw, emus, applied
    finally:
        hw.shutdown()
        emus.shutdown()


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_frozen_drive_feedback_is_detected_by_default(fd):
    hw, emus, _ = _run(_config(fd), START + 80, [{"kind": "stuck", "device": "joint", "start_cycle": START}])
    assert emus.fault_counts["joint"]["stuck"] >= 1
    assert not [e for e in hw.events if e.cycle < START]
    stuck = [e for e in hw.events if e.kind == "stuck"]
    assert stuck and START <= stuck[0].cycle <= START + 25, [str(e) for e in hw.events]
    assert hw.safe_state


def test_a_drive_at_rest_under_a_constant_command_is_not_stuck():
    hw, _, _ = _run(_config(), 300, commands=lambda k: {"joint": 2.0})
    assert hw.events == [] and not hw.safe_state


def test_lost_heartbeats_are_detected():
    faults = [{"kind": "drop", "device": "joint", "frames": ["heartbeat"], "start_cycle": START, "rate": 1.0}]
    hw, emus, _ = _run(_config(), START + 400, faults)
    assert hw.devices["joint"].heartbeat_timeout_cycles == 300  # 3 periods of 10 Hz at 1 kHz
    lost = [e for e in hw.events if e.kind == "heartbeat_timeout"]
    # the last heartbeat before the fault came at cycle 99 or 100; detection 300 cycles later
    assert lost and lost[0].cycle <= START + 300, [str(e) for e in hw.events]
    assert not [e for e in hw.events if e.cycle < START] and hw.safe_state


def test_heartbeats_present_no_timeout():
    hw, _, _ = _run(_config(), 700, commands=lambda k: {"joint": 2.0})
    assert not [e for e in hw.events if e.kind == "heartbeat_timeout"]


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_forged_commands_are_never_applied_and_are_detected(fd):
    cfg = _config(fd)
    bus = can.Bus(interface="virtual", channel=cfg["bus"]["channel"],
                  protocol=can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20)
    forger = MotorDriver(cfg["devices"][0], fd=fd)  # valid layout, counter and E2E CRC
    sent = []

    def stranger(k):
        if k >= START:
            bus.send(forger.command_message(15.0))
            sent.append(k)

    try:
        hw, emus, applied = _run(cfg, START + 200, stranger=stranger)
    finally:
        bus.shutdown()
    n_applied = sum(1 for k in range(START, START + 200) if applied[k] > 4.5)
    assert len(sent) == 200 and n_applied == 0, max(applied)
    assert emus["joint"].conflict_cycles == 200  # the drive refused every doubled cycle
    assert hw.foreign_frames == 199  # the frame of the last cycle comes after the last read
    foreign = [e for e in hw.events if e.kind == "foreign_frame"]
    assert foreign[0].cycle == START + 1 and foreign[0].device == "joint"  # read in the next cycle
    assert hw.safe_state and hw.safe_state_reason.kind == "foreign_frame"
    assert max(abs(a) for a in applied[START:]) < 4.5


def test_foreign_nmt_and_sync_are_detected():
    cfg = _config()
    bus = can.Bus(interface="virtual", channel=cfg["bus"]["channel"])

    def stranger(k):
        if k == START:
            bus.send(can.Message(arbitration_id=NMT_ID, data=b"\x02\x00", is_extended_id=False))  # stop all
        if k == START + 10:
            bus.send(can.Message(arbitration_id=SYNC_ID, data=b"", is_extended_id=False))

    try:
        hw, _, _ = _run(cfg, START + 20, stranger=stranger)
    finally:
        bus.shutdown()
    kinds = [(e.kind, e.cycle) for e in hw.events if e.kind.startswith("foreign")]
    assert kinds[:2] == [("foreign_nmt", START + 1), ("foreign_frame", START + 11)], kinds
    assert hw.safe_state_reason.kind == "foreign_nmt"
