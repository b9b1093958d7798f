"""The in-process bus and the CAN log writer of HIL runs."""

import io
import uuid

import can
import pytest

from hal.interfaces import LoopbackBus
from hfcosim.hil.canlog import FastASCWriter, LoggedBus


def _msg(i, **kw):
    return can.Message(arbitration_id=0x180 + i, data=bytes([i, 2 * i % 256]), is_extended_id=False, **kw)


@pytest.mark.parametrize("copy", [True, False])
def test_every_other_endpoint_gets_every_frame_in_order(copy):
    a, b, c = (LoopbackBus("t-order", copy=copy) for _ in range(3))
    try:
        for i in range(5):
            a.send(_msg(i))
        b.send(_msg(9))
        got_b = [b.recv(0).arbitration_id for _ in range(5)]
        got_c = [c.recv(0).arbitration_id for _ in range(6)]
        assert got_b == [0x180 + i for i in range(5)] and b.recv(0) is None
        assert got_c == [0x180 + i for i in range(5)] + [0x189]
        assert a.recv(0).arbitration_id == 0x189 and a.recv(0) is None   # not its own frames
        received = LoopbackBus("t-order", copy=copy)
        a.send(_msg(1, is_rx=False))
        m = received.recv(0)
        assert m.is_rx and bytes(m.data) == b"\x01\x02" and m.timestamp > 0
    finally:
        for bus in (a, b, c):
            bus.shutdown()
        received.shutdown()


def test_channels_are_separate_and_own_frames_optional():
    a, b = LoopbackBus("t-x"), LoopbackBus("t-y")
    own = LoopbackBus("t-x", receive_own_messages=True)
    try:
        a.send(_msg(1))
        assert b.recv(0) is None
        assert own.recv(0).arbitration_id == 0x181
        own.send(_msg(2))
        assert own.recv(0).arbitration_id == 0x182 and a.recv(0).arbitration_id == 0x182
    finally:
        for bus in (a, b, own):
            bus.shutdown()


def test_fd_frames_need_an_fd_bus():
    a, b = LoopbackBus("t-fd"), LoopbackBus("t-fd")
    fd = LoopbackBus("t-fd2", fd=True)
    try:
        with pytest.raises(can.CanOperationError, match="classical"):
            a.send(can.Message(arbitration_id=0x190, data=bytes(32), is_fd=True, is_extended_id=False))
        assert b.recv(0) is None
        assert fd.protocol == can.CanProtocol.CAN_FD and a.protocol == can.CanProtocol.CAN_20
        fd.send(can.Message(arbitration_id=0x190, data=bytes(32), is_fd=True, is_extended_id=False))
    finally:
        for bus in (a, b, fd):
            bus.shutdown()


def test_shutdown_is_idempotent_and_refuses_sending():
    a = LoopbackBus("t-shut")
    a.shutdown()
    a.shutdown()
    with pytest.raises(can.CanOperationError):
        a.send(_msg(1))


def _frames():
    out = [can.Message(timestamp=10.0 + i * 1e-3, arbitration_id=0x181 + i % 3, data=bytes(range(i % 9)),
                       is_extended_id=False, is_rx=bool(i % 2)) for i in range(40)]
    out += [can.Message(timestamp=10.1, arbitration_id=0x80, data=b"", is_extended_id=False, is_rx=False),
            can.Message(timestamp=10.2, arbitration_id=0x190, data=bytes(range(32)), is_fd=True,
                        bitrate_switch=True, is_extended_id=False),
            can.Message(timestamp=10.3, arbitration_id=0x191, data=bytes(range(16)), is_fd=True,
                        bitrate_switch=False, is_extended_id=False, is_rx=False),
            can.Message(timestamp=10.4, arbitration_id=0x1ABCDE, data=b"\xff\x00", is_extended_id=True),
            can.Message(timestamp=10.5, arbitration_id=0x123, is_remote_frame=True, dlc=2, is_extended_id=False),
            can.Message(timestamp=10.6, is_error_frame=True, arbitration_id=0, is_extended_id=False),
            can.Message(timestamp=10.7, arbitration_id=0x201, data=bytes(8), channel=1, is_extended_id=False)]
    return out


def test_fast_asc_writer_writes_what_python_can_writes():
    ref, fast = io.StringIO(), io.StringIO()
    w_ref, w_fast = can.ASCWriter(ref), FastASCWriter(fast)
    for m in _frames():
        w_ref.on_message_received(m)
        w_fast.on_message_received(m)
    # the first line carries the wall-clock date of opening
    assert ref.getvalue().splitlines()[1:] == fast.getvalue().splitlines()[1:]


def test_fast_asc_log_reads_back(tmp_path):
    path = tmp_path / "x.asc"
    w = FastASCWriter(str(path))
    frames = [m for m in _frames() if not m.is_error_frame and not m.is_remote_frame]
    for m in frames:
        w.on_message_received(m)
    w.stop()
    back = list(can.ASCReader(str(path)))
    assert len(back) == len(frames)
    for a, b in zip(frames, back):
        assert (a.arbitration_id, bytes(a.data), a.is_fd, a.is_rx, a.is_extended_id) == \
               (b.arbitration_id, bytes(b.data), b.is_fd, b.is_rx, b.is_extended_id)
        assert b.timestamp == pytest.approx(a.timestamp - frames[0].timestamp, abs=1e-6)


def test_the_logged_bus_logs_every_frame_and_its_filters_drop_the_others():
    channel = f"t-logged-{uuid.uuid4().hex[:8]}"
    seen = []

    class Listener(can.Listener):
        def on_message_received(self, msg):
            seen.append(msg.arbitration_id)

    tx = LoopbackBus(channel)
    logged = LoggedBus(LoopbackBus(channel), [Listener()], clock=lambda: 7.0,
                       can_filters=[{"can_id": 0x181, "can_mask": 0x7FF}])
    try:
        for can_id in (0x180, 0x181, 0x182):
            tx.send(_msg(can_id - 0x180))
        got = [m for m in (logged.recv(0.01) for _ in range(3)) if m is not None]
        assert [m.arbitration_id for m in got] == [0x181] and got[0].timestamp == 7.0
        assert seen == [0x180, 0x181, 0x182] and logged.received == 3   # the log records the bus
        logged.send(_msg(4))
        assert seen[-1] == 0x184 and logged.sent == 1 and tx.recv(0).arbitration_id == 0x184
    finally:
        tx.shutdown()
        logged.shutdown()
        logged.shutdown()



def _cycle_frames(cycles=40):
    """Frames as a lockstep cycle logs them: one timestamp object per cycle, shared by its frames."""
    out = []
    for k in range(cycles):
        t = 3.0 + k * 1e-3   # one float object per cycle, as the session clock returns
        out.append(can.Message(timestamp=t, arbitration_id=0x80, data=b"", is_extended_id=False, is_rx=False))
        for cid in (0x181, 0x182, 0x190):
            out.append(can.Message(timestamp=t, arbitration_id=cid, data=bytes([k % 256, cid % 256, 7]),
                                   is_extended_id=False))
        # the same value as another object, a timestamp before the start, and no timestamp
        out.append(can.Message(timestamp=float(repr(t)), arbitration_id=0x201, data=bytes(8),
                               is_extended_id=False, is_rx=False))
        if k % 7 == 3:
            out.append(can.Message(timestamp=1.0, arbitration_id=0x202, data=b"\x01", is_extended_id=False))
            out.append(can.Message(timestamp=None, arbitration_id=0x203, data=b"\x02", is_extended_id=False))
        if k % 9 == 4:   # frames python-can's own code formats, between buffered lines
            out.append(can.Message(timestamp=t, is_error_frame=True, arbitration_id=0, is_extended_id=False))
            out.append(can.Message(timestamp=t, arbitration_id=0x123, is_remote_frame=True, dlc=2,
                                   is_extended_id=False))
            out.append(can.Message(timestamp=t, arbitration_id=0x191, data=bytes(range(12)), is_fd=True,
                                   bitrate_switch=True, is_extended_id=False))
    return out


@pytest.mark.parametrize("chunk", [1, 3, 256])
def test_buffered_asc_lines_are_python_cans_lines_in_order(tmp_path, chunk):
    frames = _cycle_frames()
    ref_path, fast_path = tmp_path / "ref.asc", tmp_path / "fast.asc"
    w_ref, w_fast = can.ASCWriter(str(ref_path)), FastASCWriter(str(fast_path), chunk=chunk)
    for m in frames:
        w_ref.on_message_received(m)
        w_fast.on_message_received(m)
    w_ref.stop()
    w_fast.stop()
    ref, fast = ref_path.read_bytes().splitlines(True), fast_path.read_bytes().splitlines(True)
    # the first line carries the wall-clock date of opening
    assert len(ref) == len(frames) + 6 and ref[1:] == fast[1:]


def test_buffered_asc_lines_reach_the_file_by_chunks_and_at_stop(tmp_path):
    path = tmp_path / "x.asc"
    w = FastASCWriter(str(path), chunk=4)
    frames = [m for m in _cycle_frames(3) if not (m.is_error_frame or m.is_remote_frame or m.is_fd)]
    for m in frames:
        w.on_message_received(m)
    w.file.flush()
    written = path.read_text().count("\n")
    held = len(w._lines)
    # 4 header lines and the start event, then one line per frame: all but the held ones
    assert 0 < held < 4 and written == 4 + 1 + len(frames) - held
    w.stop()
    assert path.read_text().count("\n") == written + held + 1   # and "End TriggerBlock"


def test_loopback_recv_without_filters_is_python_cans_recv():
    channel = f"t-fast-{uuid.uuid4().hex[:8]}"
    tx, rx = LoopbackBus(channel, copy=False), LoopbackBus(channel, copy=False)
    try:
        sent = [_msg(i) for i in range(6)]
        for m in sent[:3]:
            tx.send(m)
        fast = [rx.recv(0) for _ in range(3)]
        for m in sent[3:]:
            tx.send(m)
        base = [can.BusABC.recv(rx, 0) for _ in range(3)]   # python-can's loop on the same queue
        assert fast + base == sent and rx.recv(0) is None and rx.recv(0.001) is None
    finally:
        tx.shutdown()
        rx.shutdown()


def test_loopback_recv_logs_each_frame_when_python_can_bus_logging_is_on(caplog):
    channel = f"t-log-{uuid.uuid4().hex[:8]}"
    tx, rx = LoopbackBus(channel), LoopbackBus(channel)
    try:
        tx.send(_msg(1))
        with caplog.at_level(can.BusABC.RECV_LOGGING_LEVEL, logger="can.bus"):
            assert rx.recv(0).arbitration_id == 0x181
        assert [r.getMessage().startswith("Received:") for r in caplog.records] == [True]
    finally:
        tx.shutdown()
        rx.shutdown()
