"""CAN logs of HIL runs: python-can's writers, with a faster ASC line formatter.

:func:`open_can_log` returns a python-can listener for ``.asc`` or ``.blf``.  For
``.asc`` it is :class:`FastASCWriter`, a :class:`can.ASCWriter` whose
``on_message_received`` formats data frames with one cached prefix per
(id, direction, flags) instead of python-can's general ``str.format`` path; the lines are
byte-identical to python-can's (``tests/test_hil_canlog.py`` compares them for classical
and CAN FD frames) and :class:`can.ASCReader` reads them back.  Error, remote and
channel-tagged frames go through python-can's own code.  ASC is line oriented, so a run
that is killed leaves a log that is readable up to its last flushed line.

:func:`open_run_log` is the log of a run: the writer with a frame count by (length, FD,
BRS, extended id) for the measured bus load.  :class:`LoggedBus` wraps a bus so that every
frame sent and received passes to listeners (the emulate side of a two-process run).
Imports python-can, hal and hfcosim.hil.errors only.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import can
from can.util import len2dlc
from hal.bus import open_log
from hal.errors import HalError

from .errors import HILError

__all__ = ["FastASCWriter", "CycleLog", "CountedLog", "LoggedBus", "open_can_log", "open_run_log", "run_database",
           "write_run_database"]


class FastASCWriter(can.ASCWriter):
    """:class:`can.ASCWriter` with a fast path for data frames (same output).

    Data frames are formatted with one cached line prefix per (id, extended, direction,
    DLC), the timestamp text is reused while the timestamp repeats (every frame of a
    lockstep cycle carries the cycle's simulation time), and the lines are collected and
    written ``chunk`` lines at a time (and before any line python-can's own code writes,
    and at :meth:`stop`), so that the file sees one write per chunk.

    Parameters
    ----------
    file : str, path or text file
    channel : int
        Channel number of frames without a channel (python-can's default 1).
    chunk : int
        Lines held before they are written (chosen: 256, about 16 kB of text, two of the
        8 kB blocks the file object buffers anyway; a run that is killed loses at most
        those lines besides what the file object buffered).
    """

    def __init__(self, file: Any, channel: int = 1, chunk: int = 256, **kwargs: Any) -> None:
        super().__init__(file, channel=channel, **kwargs)
        self._prefix = {}
        self._other = {}
        self._lines: list[str] = []
        self._chunk = max(1, int(chunk))
        self._ts_last = None
        self._ts_text = ""

    def flush_lines(self) -> None:
        """Write the lines collected so far to the file."""
        lines = self._lines
        if lines:
            self.file.write("".join(lines))
            lines.clear()

    def stop(self) -> None:
        self.flush_lines()
        super().stop()

    def on_message_received(self, msg: can.Message) -> None:
        if (not self.header_written or msg.is_error_frame or msg.is_remote_frame
                or msg.channel is not None):
            key = (len(msg.data), bool(msg.is_fd), bool(msg.bitrate_switch), bool(msg.is_extended_id))
            self._other[key] = self._other.get(key, 0) + 1
            self.flush_lines()
            return super().on_message_received(msg)
        ts = msg.timestamp
        self.write_entry(self.last_timestamp if ts is None else ts, self.entry(msg), msg.data)

    def entry(self, msg: can.Message) -> list:
        """The cached line parts and frame count of data frames like ``msg`` (same id, direction,
        length and FD flags; standard or extended id on the default channel): ``[before the data,
        after the data, frames written, frame-count key]``, for :meth:`write_entry`."""
        data = msg.data
        if msg.is_fd:
            key = (msg.arbitration_id, msg.is_extended_id, msg.is_rx, msg.bitrate_switch,
                   msg.error_state_indicator, msg.dlc, len(data), True)
            entry = self._prefix.get(key)
            if entry is None:
                before, after = self._fd_parts(msg)
                entry = self._prefix[key] = [before, after, 0, (len(data), True, bool(msg.bitrate_switch),
                                                                bool(msg.is_extended_id))]
            return entry
        key = (msg.arbitration_id, msg.is_extended_id, msg.is_rx, msg.dlc)
        entry = self._prefix.get(key)
        if entry is None:
            arb = f"{msg.arbitration_id:X}" + ("x" if msg.is_extended_id else "")
            entry = self._prefix[key] = [f"{self.channel}  {arb:<15} {'Rx' if msg.is_rx else 'Tx':<4} d "
                                         f"{msg.dlc:x} ", "", 0, (len(data), False, False,
                                                                  bool(msg.is_extended_id))]
        return entry

    def write_entry(self, ts: float, entry: list, data: bytes | bytearray) -> None:
        """Write one data frame at timestamp ``ts`` with the :meth:`entry` of a frame like it: the
        line :meth:`on_message_received` writes for that frame (the log's header must be written)."""
        if ts is self._ts_last:   # the same float object: the same text (a lockstep cycle's frames)
            text = self._ts_text
        else:
            self._ts_last = ts
            if ts >= self.started:
                ts -= self.started
            text = self._ts_text = f"{ts: 9.6f} "
        entry[2] += 1
        lines = self._lines
        lines.append(f"{text}{entry[0]}{data.hex(' ').upper()}{entry[1]}\n")
        if len(lines) >= self._chunk:
            self.file.write("".join(lines))
            lines.clear()

    @property
    def frame_counts(self) -> dict[tuple[int, bool, bool, bool], int]:
        """Frames written, by (data length, FD, bit-rate switch, extended id)."""
        out = dict(self._other)
        for _, _, n, key in self._prefix.values():
            out[key] = out.get(key, 0) + n
        return out

    def _fd_parts(self, msg: can.Message) -> tuple[str, str]:
        arb = f"{msg.arbitration_id:X}" + ("x" if msg.is_extended_id else "")
        flags = 1 << 12
        if msg.bitrate_switch:
            flags |= 1 << 13
        if msg.error_state_indicator:
            flags |= 1 << 14
        head = self.FORMAT_MESSAGE_FD.format(
            channel=self.channel, id=arb, dir="Rx" if msg.is_rx else "Tx", symbolic_name="",
            brs=1 if msg.bitrate_switch else 0, esi=1 if msg.error_state_indicator else 0,
            dlc=len2dlc(msg.dlc), data_length=len(msg.data), data="\0", message_duration=0,
            message_length=0, flags=flags, crc=0, bit_timing_conf_arb=0, bit_timing_conf_data=0,
            bit_timing_conf_ext_arb=0, bit_timing_conf_ext_data=0)
        before, after = head.split("\0")
        return before, after


class CycleLog(can.Listener):
    """Holds a cycle's frames and writes them at :meth:`flush` (after the cycle's commands).

    Real-time runs log through it so that formatting the log lines is not on the path from
    the SYNC to the command frames.  The frame's timestamp and direction are kept as they
    were when the frame was seen.
    """

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.pending: list[tuple[float, bool, can.Message]] = []

    @property
    def frame_counts(self) -> dict[tuple[int, bool, bool, bool], int]:
        return self.writer.frame_counts

    def on_message_received(self, msg: can.Message) -> None:
        self.pending.append((msg.timestamp, msg.is_rx, msg))

    def flush(self) -> None:
        write = self.writer.on_message_received
        for ts, rx, msg in self.pending:
            msg.timestamp, msg.is_rx = ts, rx
            write(msg)
        self.pending.clear()

    def stop(self) -> None:
        self.flush()
        self.writer.stop()


def open_can_log(path: str | Path) -> can.Listener:
    """A python-can listener writing ``path`` (.asc: :class:`FastASCWriter`, .blf: BLFWriter)."""
    path = Path(path)
    if path.suffix.lower() == ".asc":
        return FastASCWriter(str(path))
    return open_log(path)


class CountedLog(can.Listener):
    """A log writer that does not count its frames (.blf), with a count by (length, FD, BRS, ext).

    :class:`FastASCWriter` counts the frames it writes itself.
    """

    def __init__(self, writer: can.Listener) -> None:
        self.writer = writer
        self.counts: dict[tuple[int, bool, bool, bool], int] = {}

    @property
    def frame_counts(self) -> dict[tuple[int, bool, bool, bool], int]:
        return self.counts

    def on_message_received(self, msg: can.Message) -> None:
        key = (len(msg.data), bool(msg.is_fd), bool(msg.bitrate_switch), bool(msg.is_extended_id))
        self.counts[key] = self.counts.get(key, 0) + 1
        self.writer.on_message_received(msg)

    def stop(self) -> None:
        self.writer.stop()


def open_run_log(path: str | Path) -> Any:
    """The CAN log of a run: a listener with ``frame_counts`` and ``stop()``.

    Raises
    ------
    HILError
        The file cannot be written or its suffix is not a log format.
    """
    try:
        log = open_can_log(path)
    except (HalError, OSError, ValueError) as exc:
        raise HILError(f"cannot open the CAN log {path}: {exc}") from exc
    return log if hasattr(log, "frame_counts") else CountedLog(log)


class LoggedBus(can.BusABC):
    """A bus wrapper that passes every frame sent and received to listeners and counts them.

    Receiving is python-can's template method: :meth:`_recv_internal` takes the next frame
    of the wrapped bus, logs and counts it (the log records the bus as this endpoint sees
    it), and the base class applies ``can_filters`` to what :meth:`recv` returns.

    Parameters
    ----------
    bus : can.BusABC
        The wrapped bus (shut down with this one).
    listeners : iterable of can.Listener
        Get every frame sent (``is_rx = False``) and received.
    clock : callable, optional
        ``() -> float`` timestamp of logged frames (simulation time); default: the wall clock
        for sent frames and the bus timestamps for received ones.
    """

    def __init__(self, bus: can.BusABC, listeners: Iterable[can.Listener] = (),
                 clock: Callable[[], float] | None = None, **kwargs: Any) -> None:
        self.bus = bus
        self.listeners = list(listeners)
        self.clock = clock
        self.sent = 0
        self.received = 0
        self.channel_info = f"logged {getattr(bus, 'channel_info', bus)}"
        self._can_protocol = getattr(bus, "protocol", can.CanProtocol.CAN_20)
        super().__init__(getattr(bus, "channel", None), **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.bus.send(msg, timeout)
        self.sent += 1
        msg.is_rx = False
        msg.timestamp = self.clock() if self.clock is not None else time.time()
        for listener in self.listeners:
            listener.on_message_received(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self.bus.recv(timeout)
        if msg is not None:
            self.received += 1
            if self.clock is not None:
                msg.timestamp = self.clock()
            for listener in self.listeners:
                listener.on_message_received(msg)
        return msg, self._filters is None

    def shutdown(self) -> None:
        """Shut the wrapped bus down too (idempotent)."""
        if self._is_shutdown:
            return
        self.bus.shutdown()
        super().shutdown()


def run_database(system: Any) -> Any:
    """A cantools database of every frame of ``system`` with the devices' actual CAN ids.

    hal's DBC files define each device frame for node id 0; a logged frame of node ``n``
    has id ``base + n``.  Here each device frame is copied with its actual id and the
    device name in front of the message name (``joint1_MD_Feedback``), plus NMT and SYNC
    and, for a device with an SDO server (CiA 402 drives), its SDO request and response, so
    that cantools (and any DBC-reading tool) decodes every frame of the run's log.
    """
    import copy  # noqa: PLC0415

    import cantools  # noqa: PLC0415
    from hal.codecs import load_database  # noqa: PLC0415

    base = load_database("canopen")
    messages = [copy.deepcopy(m) for m in base.messages if not m.name.startswith("SDO_")]
    fd = False
    for dev in system.devices:
        for fdef in dev.layout.frames.values():
            msg = copy.deepcopy(fdef.codec.message)      # the cantools message of the frame
            msg.frame_id = fdef.can_id(dev.node_id)
            msg.name = f"{dev.name}_{msg.name}"
            fd = fd or bool(msg.is_fd)
            messages.append(msg)
        if getattr(dev.layout, "sdo", False):   # the SDO frames of a configure step (CiA 402 drives)
            for proto, offset in (("SDO_Request", 0x600), ("SDO_Response", 0x580)):
                msg = copy.deepcopy(base.get_message_by_name(proto))
                msg.frame_id = offset + dev.node_id
                msg.name = f"{dev.name}_{proto}"
                messages.append(msg)
    # the FD frames need the attribute definitions of an FD database (VFrameFormat)
    specifics = load_database("motor_driver_fd").dbc if fd else base.dbc
    return cantools.database.can.Database(messages=messages, dbc_specifics=copy.deepcopy(specifics),
                                          strict=True)


def write_run_database(system: Any, path: str | Path) -> Path:
    """Write :func:`run_database` of ``system`` as a DBC file at ``path``."""
    path = Path(path)
    path.write_text(run_database(system).as_dbc_string())
    return path
