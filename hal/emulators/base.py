"""Emulator base: NMT state machine, SYNC handling, periodic timing, fault application.

An emulator answers on the bus as the device would.  It is driven
deterministically by the caller (no threads, no wall clock):

``poll()``
    handle every frame waiting on the emulator's bus (NMT, SYNC, commands);
    a SYNC makes a device in ``sync`` mode transmit at once (:meth:`on_sync`);
``on_sync()``
    one transmission cycle, as triggered by a SYNC (callable directly);
``advance(t)``
    move the device to absolute time ``t`` (s): dynamics (torque loop),
    heartbeats, and samples of a device in ``periodic`` mode that are due.

A lockstep runner does, per cycle ``k`` with ``t = t0 + k*h``::

    host.sync(); emulators.poll()          # SYNC -> sensor and feedback frames
    state = host.read(); u = controller(state); host.write(u)
    emulators.poll(); emulators.advance(t + h)   # consume commands, torque loop
    plant.step(...)                             # using emulator.applied_effort

Subclasses implement :meth:`Emulator._make_frames`, :meth:`Emulator._on_command`
and :meth:`Emulator._advance` (template methods).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

import can
import numpy as np

from ..bus import open_bus
from ..devices.config import DeviceConfig, parse_device_config
from ..errors import HalConfigError, HalError, HalStateError
from ..faults import NO_FAULTS, DeviceFaults, FaultInjector
from ..protocol import NMT_ID, SYNC_ID, FrameDef, NMTCommand, NMTState, nmt_codec

__all__ = ["Emulator", "make_rng"]

_EPS = 1e-9


def make_rng(rng: np.random.Generator | int | None, config: DeviceConfig) -> np.random.Generator:
    """A seeded Generator: ``rng`` itself, a seed, or the config's seed (default 0) with the node id."""
    if isinstance(rng, np.random.Generator):
        return rng
    seed = rng if rng is not None else (config.seed if config.seed is not None else 0)
    return np.random.default_rng([int(seed), config.node_id])


def _bus_is_fd(bus: can.BusABC) -> bool:
    protocol = getattr(bus, "protocol", can.CanProtocol.CAN_20)
    return protocol in (can.CanProtocol.CAN_FD, can.CanProtocol.CAN_FD_NON_ISO)


class Emulator:
    """Base class of device emulators.

    Parameters
    ----------
    bus : can.BusABC or mapping
        Bus to answer on (a table is opened with :func:`hal.bus.open_bus` and owned).
    config : DeviceConfig or mapping
        Device table, as for the host driver.
    fd : bool, optional
        CAN FD layout; default: from the bus protocol.
    faults : DeviceFaults or FaultInjector, optional
        Faults to apply to what this emulator transmits.
    rng : numpy.random.Generator or int, optional
        Noise source or seed (default: the config's ``seed``, else 0, combined with the node id).
    autostart : bool
        Start NMT-operational instead of pre-operational (no NMT start needed).

    Attributes
    ----------
    cycle : int
        Transmission cycles done (SYNCs answered or periodic samples sent).
    nmt_state : NMTState
        NMT state.
    tx_frames, rx_frames, rx_errors, tx_errors : int
        Frame counters.
    """

    #: Registered type this emulator answers for (checked against the config; None: any).
    device_type: str | None = None
    #: What the plant source callable (third constructor argument) returns, in order:
    #: ``(name, state interfaces)``; one value per entry of length 1, else a sequence.
    source_signals: tuple[tuple[str, tuple[str, ...]], ...] = ()
    #: The emulator has an ``applied_effort`` (N m or N) that drives a plant input.
    drives_plant: bool = False

    def __init__(self, bus: can.BusABC | Mapping[str, Any], config: DeviceConfig | Mapping[str, Any], *,
                 fd: bool | None = None, faults: DeviceFaults | FaultInjector | None = None,
                 rng: np.random.Generator | int | None = None, autostart: bool = False) -> None:
        self._owns_bus = isinstance(bus, Mapping)
        self.bus: can.BusABC = open_bus(bus) if isinstance(bus, Mapping) else bus
        if fd is None:
            fd = _bus_is_fd(self.bus)
        if not isinstance(config, DeviceConfig):
            config = parse_device_config(config, fd=fd)
        if self.device_type is not None and config.type != self.device_type:
            raise HalConfigError(f"{type(self).__name__} needs a device of type {self.device_type}",
                                 device=config.name)
        self.config = config
        self.name = config.name
        self.node_id = config.node_id
        self.layout = config.layout
        if isinstance(faults, FaultInjector):
            faults = faults.for_device(config.name)
        self.faults: DeviceFaults = faults if faults is not None else NO_FAULTS
        self.rng = make_rng(rng, config)
        self.nmt_state = NMTState.OPERATIONAL if autostart else NMTState.PRE_OPERATIONAL
        self.cycle = 0
        self.time = 0.0
        self.tx_frames = self.rx_frames = self.rx_errors = self.tx_errors = 0
        self._periodic = config.transmission == "periodic"
        self._next_sample = 0
        self._next_heartbeat = 1
        self._rx_roles: dict[int, FrameDef] = {}
        for fdef in self.layout.frames.values():
            if fdef.role == "command":
                self._rx_roles[fdef.can_id(self.node_id)] = fdef
        self._nmt = nmt_codec()
        self._closed = False
        #: per frame definition: (arbitration id, encode, is_fd), computed once (see _emit)
        self._tx: dict[int, tuple[int, Any, bool, FrameDef]] = {}
        #: send through the base class's _send inline (a subclass that overrides _send gets its calls)
        self._inline_send = type(self)._send is Emulator._send

    # ---------------------------------------------------------------- public
    @property
    def rx_ids(self) -> tuple[int, ...]:
        """Arbitration ids this emulator consumes (besides NMT and SYNC)."""
        return tuple(self._rx_roles)

    @property
    def operational(self) -> bool:
        """NMT operational: cyclic frames are sent and commands accepted."""
        return self.nmt_state == NMTState.OPERATIONAL

    def start(self) -> None:
        """Enter NMT operational (as on NMT start)."""
        self._set_nmt(NMTState.OPERATIONAL)

    def stop(self) -> None:
        """Enter NMT pre-operational (no cyclic frames, output off)."""
        self._set_nmt(NMTState.PRE_OPERATIONAL)

    def handle_message(self, msg: can.Message) -> None:
        """React to one frame from the bus (NMT, SYNC, own commands; others ignored). Never raises."""
        cid = msg.arbitration_id
        if msg.is_error_frame or msg.is_remote_frame:
            return
        try:
            if cid == SYNC_ID:
                if not msg.data:
                    self.rx_frames += 1
                    if self.nmt_state == NMTState.OPERATIONAL and not self._periodic:
                        self.on_sync()
            elif cid == NMT_ID:
                self.rx_frames += 1
                command, node = self._nmt.decode(msg.data)
                if node in (0, self.node_id):
                    self._on_nmt_command(command)
            else:
                fdef = self._rx_roles.get(cid)
                if fdef is not None:
                    self.rx_frames += 1
                    self._on_command(fdef, msg)
        except HalError:
            self.rx_errors += 1

    def poll(self) -> int:
        """Handle every frame waiting on the bus; return how many were read."""
        if self._closed:
            return 0
        n = 0
        recv = self.bus.recv
        while True:
            msg = recv(timeout=0.0)
            if msg is None:
                return n
            n += 1
            self.handle_message(msg)

    def on_sync(self) -> None:
        """One transmission cycle: release delayed frames, sample, send (through the faults)."""
        cycle = self.cycle
        faults = self.faults
        if not faults.specs:   # no faults configured: nothing held back, never silent, frames unchanged
            for fdef, values in self._make_frames(cycle):
                self._emit_plain(fdef, values)
            self.cycle = cycle + 1
            return
        for msg in faults.release(cycle):
            self._send(msg)
        if not faults.silent(cycle):
            for fdef, values in self._make_frames(cycle):
                self._emit(fdef, values, cycle)
        else:
            self._make_frames(cycle, silent=True)
        self.cycle = cycle + 1

    def advance(self, t: float) -> None:
        """Move to absolute time ``t`` (s): dynamics, heartbeats, due periodic samples.

        Raises
        ------
        HalStateError
            ``t`` lies before the current time.
        """
        if not math.isfinite(t) or t < self.time - _EPS:
            raise HalStateError(f"advance({t!r}) goes back in time (now {self.time!r} s)", device=self.name,
                                allowed=f"t >= {self.time!r}")
        dt = max(0.0, t - self.time)
        self._advance(dt)
        self.time = t
        hb = self.config.heartbeat_hz
        if hb > 0:
            while self._next_heartbeat / hb <= t + _EPS:
                self._next_heartbeat += 1
                self._send_heartbeat()
        if self._periodic:
            rate = float(self.config.rate_hz)  # type: ignore[arg-type]
            while self._next_sample / rate <= t + _EPS:
                self._next_sample += 1
                if self.operational:
                    self.on_sync()

    def shutdown(self) -> None:
        """Stop answering; close the bus if this emulator opened it. Safe to call repeatedly."""
        if self._closed:
            return
        self._closed = True
        if self._owns_bus:
            self.bus.shutdown()

    def __enter__(self) -> "Emulator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()

    # ------------------------------------------------------------ internals
    def _on_nmt_command(self, command: int) -> None:
        if command == NMTCommand.START:
            self._set_nmt(NMTState.OPERATIONAL)
        elif command == NMTCommand.STOP:
            self._set_nmt(NMTState.STOPPED)
        elif command in (NMTCommand.ENTER_PRE_OPERATIONAL, NMTCommand.RESET_COMMUNICATION,
                         NMTCommand.RESET_NODE):
            self._set_nmt(NMTState.PRE_OPERATIONAL)

    def _set_nmt(self, state: NMTState) -> None:
        self.nmt_state = state
        self._on_nmt(state)

    def _tx_entry(self, fdef: FrameDef) -> tuple[int, Any, bool, FrameDef]:
        # (the entry holds fdef, so the id it is filed under stays that of a live object)
        codec = fdef.codec
        entry = self._tx[id(fdef)] = (fdef.can_id(self.node_id), codec.encode, codec.is_fd, fdef)
        return entry

    def _emit(self, fdef: FrameDef, values: Iterable[Any], cycle: int) -> None:
        if not self.faults.specs:
            self._emit_plain(fdef, values)
            return
        can_id = fdef.can_id(self.node_id)
        codec = fdef.codec
        msg = can.Message(arbitration_id=can_id, data=codec.encode(tuple(values), can_id),
                          is_extended_id=False, is_fd=codec.is_fd, bitrate_switch=codec.is_fd, check=False)
        out = self.faults.filter(cycle, fdef.role, msg, codec.name)
        if out is not None:
            self._send(out)

    def _emit_plain(self, fdef: FrameDef, values: Iterable[Any]) -> None:
        """:meth:`_emit` without faults: encode with the frame's precomputed id and codec, send."""
        entry = self._tx.get(id(fdef))
        if entry is None:
            entry = self._tx_entry(fdef)
        can_id, encode, is_fd, _ = entry
        msg = can.Message(arbitration_id=can_id, data=encode(values if type(values) is tuple else tuple(values),
                                                             can_id),
                          is_extended_id=False, is_fd=is_fd, bitrate_switch=is_fd, check=False)
        if not self._inline_send:
            self._send(msg)
            return
        if self._closed:
            return
        try:
            self.bus.send(msg)
            self.tx_frames += 1
        except can.CanError:
            self.tx_errors += 1

    def _send(self, msg: can.Message) -> None:
        if self._closed:
            return
        try:
            self.bus.send(msg)
            self.tx_frames += 1
        except can.CanError:
            self.tx_errors += 1

    def _send_heartbeat(self) -> None:
        if self.faults.silent(self.cycle, count=False):
            return
        fdef = self.layout.frames.get("heartbeat")
        if fdef is not None:
            self._emit(fdef, (int(self.nmt_state),), self.cycle)

    # ----------------------------------------------------------- subclass API
    def _make_frames(self, cycle: int, silent: bool = False) -> list[tuple[FrameDef, tuple]]:
        """Sample and return the frames of one cycle (``silent``: sample only, nothing will be sent)."""
        raise NotImplementedError

    def _on_command(self, fdef: FrameDef, msg: can.Message) -> None:
        """Consume a command frame (hook); raise HalError subclasses for bad frames."""

    def _advance(self, dt: float) -> None:
        """Advance internal dynamics by ``dt`` seconds (hook)."""

    def _on_nmt(self, state: NMTState) -> None:
        """React to an NMT state change (hook)."""

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.name!r}, node {self.node_id}, {self.nmt_state.name}, "
                f"cycle {self.cycle})")
