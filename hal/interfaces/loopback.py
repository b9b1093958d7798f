"""The ``loopback`` interface: an in-process CAN bus, lighter than python-can's ``virtual``.

A :class:`LoopbackBus` is a python-can bus (:class:`can.BusABC`) with the delivery rules
of a CAN bus and of python-can's ``virtual`` interface: every frame sent on a channel
reaches every *other* bus opened on that channel, in send order, as a new
:class:`can.Message` (``is_rx = True``, timestamp of the send); the sender gets its own
frames only with ``receive_own_messages``.  A CAN FD frame sent on a bus opened without
``fd`` is refused with :class:`can.CanOperationError`, as a classical controller would.

The difference to ``virtual`` is cost: ``virtual`` deep-copies every frame for every
receiver and passes it through a locked :class:`queue.Queue`; here a receiver gets one
freshly constructed message appended to a :class:`collections.deque`.  With the three
devices of the benchmark system that halves the time of a lockstep cycle
(``benchmarks/bench_hil.py`` measures both).  Blocking :meth:`recv` with a timeout works
across threads (a condition variable is used only while a receiver waits).

It is a python-can interface plugin: the bus implements ``_recv_internal`` and the base
class applies ``can_filters`` (without filters, :meth:`LoopbackBus.recv` takes a waiting
frame from the queue itself, skipping python-can's receive loop); the distribution
declares it in the ``can.interface`` entry-point group and :mod:`hal.interfaces` also adds
it to python-can's ``BACKENDS`` on import, so ``can.Bus(interface="loopback", channel=...)`` and
``hal.bus.open_bus({"interface": "loopback"})`` open it.

Examples
--------
>>> import can
>>> with LoopbackBus("doc") as a, LoopbackBus("doc") as b:
...     a.send(can.Message(arbitration_id=0x181, data=b"\\x01", is_extended_id=False))
...     msg = b.recv(0)
...     (hex(msg.arbitration_id), bytes(msg.data), msg.is_rx, a.recv(0))
('0x181', b'\\x01', True, None)
"""

from __future__ import annotations

import collections
import functools
import logging
import threading
import time
from typing import Any

import can

__all__ = ["LoopbackBus"]

_CHANNELS: dict[str, list["LoopbackBus"]] = {}
#: python-can's bus logger writes a record per received frame at this level when enabled.
_LOG_RECV = functools.partial(logging.getLogger("can.bus").isEnabledFor, can.BusABC.RECV_LOGGING_LEVEL)
_REGISTRY_LOCK = threading.Lock()


class LoopbackBus(can.BusABC):
    """In-process CAN bus endpoint (see the module documentation).

    Parameters
    ----------
    channel : str
        Buses opened with the same channel name in one process see each other's frames.
    fd : bool
        The bus carries CAN FD frames (``protocol`` is CAN FD).
    receive_own_messages : bool
        Deliver this bus's own frames to itself too.
    copy : bool
        Deliver a new :class:`can.Message` to every receiver (default).  ``False`` hands
        the sender's object itself to the receivers (marked ``is_rx``, stamped with the
        send time): no allocation per frame, for endpoints whose users do not modify a
        frame's data after sending it, as hal's host and emulators (the host sets
        ``is_rx`` and ``timestamp`` of its own frames for its log after sending).
    """

    def __init__(self, channel: Any = "hal", fd: bool = False, receive_own_messages: bool = False,
                 copy: bool = True, **kwargs: Any) -> None:
        self.channel = str(channel)
        self.channel_info = f"hal loopback bus, channel {self.channel!r}"
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        self._fd = bool(fd)
        self._own = bool(receive_own_messages)
        self._copy = bool(copy)
        self._queue: collections.deque[can.Message] = collections.deque()
        self._cond = threading.Condition()
        self._waiting = False
        with _REGISTRY_LOCK:
            self._peers = _CHANNELS.setdefault(self.channel, [])
            self._peers.append(self)
        super().__init__(self.channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Put ``msg`` on the bus: every other endpoint of the channel receives a copy."""
        if self._is_shutdown:
            raise can.CanOperationError(f"{self.channel_info} is shut down")
        if msg.is_fd and not self._fd:
            raise can.CanOperationError(f"CAN FD frame 0x{msg.arbitration_id:03X} on a classical CAN bus "
                                        f"({self.channel_info}); open it with fd = true")
        now = time.time()
        if not self._copy:
            msg.timestamp = now
            msg.is_rx = True
        for peer in self._peers:
            if peer is self and not self._own:
                continue
            if not self._copy:
                peer._queue.append(msg)
                if peer._waiting:
                    with peer._cond:
                        peer._cond.notify()
                continue
            copy = can.Message(timestamp=now, arbitration_id=msg.arbitration_id,
                               is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                               is_error_frame=msg.is_error_frame, dlc=msg.dlc,
                               data=msg.data, is_fd=msg.is_fd, is_rx=True, bitrate_switch=msg.bitrate_switch,
                               error_state_indicator=msg.error_state_indicator, check=False)
            peer._queue.append(copy)
            if peer._waiting:
                with peer._cond:
                    peer._cond.notify()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame, or None after ``timeout`` s (None: wait forever).

        Without ``can_filters`` (and with python-can's receive log record off) a waiting
        frame is taken from the queue directly; otherwise, and to wait, python-can's
        :meth:`can.BusABC.recv` runs (it calls :meth:`_recv_internal` and applies the filters).
        """
        if self._filters is None and not _LOG_RECV():
            queue = self._queue
            if queue:
                return queue.popleft()
            if timeout is not None and timeout <= 0:
                return None
        return super().recv(timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """The next frame, or None after ``timeout`` s (None: wait forever); the base class filters."""
        unfiltered = self._filters is None
        try:
            return self._queue.popleft(), unfiltered
        except IndexError:
            if timeout is not None and timeout <= 0:
                return None, unfiltered
        return self._wait(timeout), unfiltered

    def _wait(self, timeout: float | None) -> can.Message | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            self._waiting = True
            try:
                while not self._queue:
                    remaining = None if deadline is None else deadline - time.monotonic()
                    if remaining is not None and remaining <= 0:
                        return None
                    self._cond.wait(remaining)
                return self._queue.popleft()
            finally:
                self._waiting = False

    @property
    def pending(self) -> int:
        """Frames received and not read yet."""
        return len(self._queue)

    def shutdown(self) -> None:
        """Leave the channel (idempotent)."""
        if self._is_shutdown:
            return
        with _REGISTRY_LOCK:
            if self in self._peers:
                self._peers.remove(self)
            if not self._peers and _CHANNELS.get(self.channel) is self._peers:
                del _CHANNELS[self.channel]
        super().shutdown()
