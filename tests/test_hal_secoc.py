"""Authenticated CAN FD frames (hal.secoc): a stranger without the key, replays and bit flips are
rejected and counted, the authentic frames work as before, and the bus-load budget counts the MAC."""

from __future__ import annotations

import math
import uuid

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.devices import HardwareInterface, MotorDriver, system_bus_load
from hal.emulators import build_emulators
from hal.errors import HalConfigError
from hal.secoc import Authenticator

H = 1e-3
KEY = "00112233445566778899aabbccddeeff"


def _config(tmp_path, secoc=True):
    key = tmp_path / "secoc.key"
    key.write_text(KEY)
    bus = {"interface": "virtual", "channel": f"secoc-{uuid.uuid4().hex}", "fd": True}
    if secoc:
        bus["secoc"] = {"key_file": str(key)}
    return {"rate_hz": 1000.0, "check_bus_load": False, "bus": bus,
            "devices": [{"type": "motor_driver", "name": "joint", "node_id": 1, "role": "joint",
                         "effort_limits": [-20, 20], "timeout_cycles": 3}]}


def test_forged_and_replayed_frames_are_rejected_and_counted(tmp_path):
    cfg = _config(tmp_path)
    emus = build_emulators(cfg, {"joint": lambda: (0.3, 0.0)})
    stranger = can.Bus(interface="virtual", channel=cfg["bus"]["channel"], protocol=can.CanProtocol.CAN_FD)
    spy = can.Bus(interface="virtual", channel=cfg["bus"]["channel"], protocol=can.CanProtocol.CAN_FD)
    forger = MotorDriver(cfg["devices"][0], fd=True)  # valid layout and E2E CRC, but no key
    hw = HardwareInterface(cfg).configure().activate()
    applied, forged, replayed = [], 0, 0
    try:
        for k in range(300):
            hw.sync()
            emus.poll()
            hw.read()
            hw.write({"joint": 3.0 * math.sin(k / 30.0)})
            cid = hw.actuators["joint"].command_id
            captured = [m for m in iter(lambda: spy.recv(0), None) if m.arbitration_id == cid]
            if k >= 100:
                stranger.send(forger.command_message(15.0))
                forged += 1
                for m in captured[-1:]:  # the genuine command of this cycle, sent again
                    stranger.send(m)
                    replayed += 1
            emus.poll()
            emus.advance((k + 1) * H)
            applied.append(emus["joint"].applied_effort)
    finally:
        hw.shutdown()
        emus.shutdown()
        stranger.shutdown()
        spy.shutdown()
    assert forged == 200 and replayed == 200
    assert emus["joint"].bus.rejected == forged + replayed  # every one dropped before the drive saw it
    assert emus["joint"].conflict_cycles == 0 and max(abs(a) for a in applied) < 3.01
    assert not [e for e in hw.events if e.kind not in ("recovered",)], [str(e) for e in hw.events]


def test_the_budget_counts_the_mac(tmp_path):
    plain = system_bus_load(_config(tmp_path, secoc=False))
    secured = system_bus_load(_config(tmp_path))
    assert secured.total_percent > plain.total_percent
    lengths = {r["name"]: r["length"] for r in secured.as_dict()["rows"]}
    assert lengths["joint.MD_CommandFD"] == 16  # 8-byte payload + 7 bytes, padded to 16


def test_a_classical_bus_cannot_use_secoc(tmp_path):
    cfg = _config(tmp_path)
    cfg["bus"]["fd"] = False
    with pytest.raises(HalConfigError, match="CAN FD"):
        HardwareInterface(cfg).configure()


@settings(max_examples=300, deadline=None)
@given(payload=st.binary(max_size=57), flip=st.integers(min_value=0, max_value=511))
def test_any_bit_flip_is_rejected(payload, flip):
    tx, rx = Authenticator(bytes.fromhex(KEY)), Authenticator(bytes.fromhex(KEY))
    data = bytearray(tx.protect(0x201, payload))
    assert Authenticator(bytes.fromhex(KEY)).verify(0x201, bytes(data)) == payload
    data[flip // 8 % len(data)] ^= 1 << (flip % 8)
    assert rx.verify(0x201, bytes(data)) is None


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=64))
def test_random_frames_never_pass(data):
    assert Authenticator(bytes.fromhex(KEY)).verify(0x201, data) is None
