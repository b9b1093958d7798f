"""hal's python-can interfaces: ``loopback`` opens by name, is declared as a plugin, and its
filters are applied by python-can's base class."""

from __future__ import annotations

import importlib.metadata
import threading
import time
import uuid
from pathlib import Path

import can
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from hal.bus import open_bus
from hal.interfaces import INTERFACES, LoopbackBus
from hal.interfaces import loopback as loopback_module

ROOT = Path(__file__).resolve().parents[1]


def _msg(can_id):
    return can.Message(arbitration_id=can_id, data=b"\x01", is_extended_id=False)


def test_the_entry_point_is_declared_and_points_at_the_class():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["entry-points"]["can.interface"]
    assert declared == {name: f"{module}:{cls}" for name, (module, cls) in INTERFACES.items()}
    module, _, cls = declared["loopback"].partition(":")
    assert getattr(importlib.import_module(module), cls) is LoopbackBus
    installed = {ep.name: ep.value for ep in importlib.metadata.entry_points(group="can.interface")}
    if "loopback" in installed:   # an installation of this source tree
        assert installed["loopback"] == declared["loopback"]


def test_can_bus_and_open_bus_open_the_loopback_interface():
    channel = f"if-{uuid.uuid4().hex[:8]}"
    with can.Bus(interface="loopback", channel=channel) as a, \
            open_bus({"interface": "loopback", "channel": channel, "fd": True}) as b:
        assert isinstance(a, LoopbackBus) and isinstance(b, LoopbackBus)
        assert b.protocol == can.CanProtocol.CAN_FD and a.protocol == can.CanProtocol.CAN_20
        a.send(_msg(0x181))
        assert b.recv(0).arbitration_id == 0x181


def test_a_filter_drops_the_frames_that_do_not_match():
    channel = f"if-{uuid.uuid4().hex[:8]}"
    with LoopbackBus(channel) as tx, \
            LoopbackBus(channel, can_filters=[{"can_id": 0x181, "can_mask": 0x7FF}]) as rx, \
            LoopbackBus(channel) as plain:
        for can_id in (0x180, 0x181, 0x182, 0x181):
            tx.send(_msg(can_id))
        got = []
        while rx.pending:
            msg = rx.recv(0.01)
            if msg is not None:
                got.append(msg.arbitration_id)
        assert got == [0x181, 0x181]
        assert [plain.recv(0).arbitration_id for _ in range(4)] == [0x180, 0x181, 0x182, 0x181]


class _FakeCondition:
    """A condition variable on a fake clock: wait(t) advances the clock by t at once."""

    def __init__(self, clock):
        self.clock = clock
        self.waits = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def wait(self, timeout=None):
        self.waits.append(timeout)
        self.clock[0] += timeout
        return False

    def notify(self):
        pass


def test_recv_waits_the_timeout_on_the_bus_clock_and_returns_none(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr(loopback_module.time, "monotonic", lambda: clock[0])
    with LoopbackBus(f"if-{uuid.uuid4().hex[:8]}") as bus:
        bus._cond = _FakeCondition(clock)
        assert bus._recv_internal(0.05) == (None, True)
        assert sum(bus._cond.waits) == pytest.approx(0.05) and clock[0] == pytest.approx(100.05)
        assert bus._recv_internal(0.0) == (None, True) and len(bus._cond.waits) == 1   # 0: no wait


def test_a_blocked_receiver_is_woken_by_a_frame_from_another_thread():
    channel = f"if-{uuid.uuid4().hex[:8]}"
    with LoopbackBus(channel) as tx, LoopbackBus(channel) as rx:
        seen_waiting = []

        def send_when_waiting():
            for _ in range(5000):
                if rx._waiting:
                    break
                time.sleep(0.001)
            seen_waiting.append(rx._waiting)
            tx.send(_msg(0x183))

        thread = threading.Thread(target=send_when_waiting)
        thread.start()
        msg = rx.recv(30.0)
        thread.join()
        assert seen_waiting == [True] and msg is not None and msg.arbitration_id == 0x183
