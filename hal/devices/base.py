"""Host-side device driver base: frame dispatch, counters, timeouts, stuck detection.

A driver (:class:`Device`) is fed every frame addressed to it by
:class:`~hal.devices.HardwareInterface` (:meth:`Device.handle_frame`) and is
closed once per control cycle (:meth:`Device.end_cycle`).  The base class does
what is common to all devices (template-method style, like python-can's
``BusABC.recv`` -> ``_recv_internal``):

* E2E check (length and CRC) -> ``decode_error``;
* rolling counter of every cyclic frame: it must advance by exactly one ->
  ``counter_gap`` (lost, repeated or reordered frames);
* in SYNC mode a sample must arrive in the cycle after its predecessor ->
  ``late`` (delayed frames);
* no cyclic frame for ``timeout_cycles`` cycles -> ``timeout``;
* identical raw measurement bytes for ``stuck_cycles`` consecutive samples ->
  ``stuck``;

and calls the subclass hooks :meth:`Device._on_frame` (decoded values) and
:meth:`Device._check_cycle` (end of cycle).  Conditions that persist
(timeout, stuck, out of range, fault bits) are reported once when they start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import can

from ..errors import HalConfigError, HalDecodeError
from ..protocol import FrameDef
from .config import DeviceConfig, parse_device_config

__all__ = ["HalEvent", "Device"]


@dataclass(frozen=True, slots=True)
class HalEvent:
    """Something the host detected.

    Attributes
    ----------
    cycle : int
        Host cycle (index of the :meth:`HardwareInterface.read` call since activation).
    device : str
        Device name (``"host"`` for bus-level events).
    can_id : int or None
        Arbitration id of the frame concerned.
    kind : str
        One of :data:`hal.devices.config.EVENT_KINDS`.
    detail : str
        Human-readable description.
    """

    cycle: int
    device: str
    can_id: int | None
    kind: str
    detail: str

    def __str__(self) -> str:
        cid = f" 0x{self.can_id:03X}" if self.can_id is not None else ""
        return f"cycle {self.cycle}: {self.device}{cid} {self.kind}: {self.detail}"


class _Track:
    """Reception bookkeeping of one cyclic frame."""

    __slots__ = ("fdef", "can_id", "modulus", "counter_index", "span", "last_cycle", "last_counter", "last_measure",
                 "repeats", "stuck", "timed_out", "received")

    def __init__(self, fdef: FrameDef, can_id: int) -> None:
        self.fdef = fdef
        self.can_id = can_id
        self.modulus = fdef.counter_modulus
        self.counter_index = fdef.codec.index("Counter") if self.modulus is not None else None
        self.span = fdef.codec.measurement_span(fdef.measurement) if fdef.measurement else None
        self.reset(-1)

    def reset(self, cycle: int) -> None:
        self.last_cycle = cycle  # as if a frame had arrived just before activation
        self.last_counter: int | None = None
        self.last_measure: bytes | None = None
        self.repeats = 0
        self.stuck = False
        self.timed_out = False
        self.received = 0


class Device:
    """Base class of host-side drivers.

    Parameters
    ----------
    config : DeviceConfig
        Validated device configuration.

    Attributes
    ----------
    name : str
        Device name.
    node_id : int
        CANopen node id.

    A driver class declares the names it exports, as a ros2_control hardware
    component does: :attr:`state_interfaces` (read from its :attr:`state` by
    :meth:`state_getter`) and :attr:`command_interfaces`.  A driver with command
    interfaces is an *actuator*: it also provides ``command`` (the last checked
    setpoint), ``safe_effort``, ``check_command(value)``, ``command_message(value)``
    and ``request_fault_reset()``, which :class:`~hal.devices.HardwareInterface` uses.
    """

    #: Registered type this driver speaks (checked against the config; None: any).
    device_type: str | None = None
    #: State interface names (attributes of :attr:`state`, numbers or booleans).
    state_interfaces: tuple[str, ...] = ()
    #: Command interface names (empty for a sensor).
    command_interfaces: tuple[str, ...] = ()

    @classmethod
    def own_config(cls, config: Any, fd: bool = False) -> DeviceConfig:
        """``config`` parsed (a mapping) and checked to be of :attr:`device_type`.

        Raises
        ------
        HalConfigError
            Invalid table, or a device of another type.
        """
        if not isinstance(config, DeviceConfig):
            config = parse_device_config(config, fd=fd)
        if cls.device_type is not None and config.type != cls.device_type:
            raise HalConfigError(f"{cls.__name__} needs a device of type {cls.device_type}",
                                 device=config.name)
        return config

    @classmethod
    def state_getter(cls, name: str) -> Callable[[Any], float]:
        """``get(state) -> float`` for state interface ``name`` (booleans as 0.0 / 1.0).

        Raises
        ------
        HalConfigError
            ``name`` is not one of :attr:`state_interfaces`.
        """
        if name not in cls.state_interfaces:
            raise HalConfigError(f"{cls.__name__} has no state interface {name!r}",
                                 allowed=", ".join(cls.state_interfaces))
        return lambda state: float(getattr(state, name))

    @classmethod
    def value_getter(cls, name: str) -> Callable[[Any], float]:
        """``get(device) -> float``: what ``state_getter(name)(device.state)`` gives, read from the
        device itself (a driver overrides it for its hot quantities; this one makes the state)."""
        get = cls.state_getter(name)
        return lambda device: get(device.state)

    def __init__(self, config: DeviceConfig) -> None:
        self.config = config
        self.name = config.name
        self.node_id = config.node_id
        self.layout = config.layout
        self._sync_mode = config.transmission == "sync"
        #: arbitration id -> (frame definition, track or None for acyclic frames)
        self._rx: dict[int, tuple[FrameDef, _Track | None]] = {}
        for fdef in self.layout.frames.values():
            if fdef.role == "command":
                continue
            cid = fdef.can_id(self.node_id)
            self._rx[cid] = (fdef, _Track(fdef, cid) if fdef.cyclic else None)
        #: the tracks of the cyclic frames (the per-cycle checks iterate over these only)
        self._tracks: tuple[_Track, ...] = tuple(t for _, t in self._rx.values() if t is not None)
        self._pending: list[Any] = []
        self._active_conditions: set[str] = set()
        self._active_cycle = 0
        self._last_sample_cycle = -1

    # ------------------------------------------------------------------ public
    @property
    def rx_ids(self) -> tuple[int, ...]:
        """Arbitration ids this driver receives."""
        return tuple(self._rx)

    def reset(self, cycle: int = 0) -> None:
        """Forget reception history (called on activation): the next frames set new baselines."""
        self._active_cycle = cycle
        for _, track in self._rx.values():
            if track is not None:
                track.reset(cycle - 1)
        self._active_conditions.clear()
        self._pending.clear()
        self._last_sample_cycle = -1
        self._reset_state()

    def rearm(self) -> None:
        """Report persisting conditions again (after the operator cleared the safe state)."""
        self._active_conditions.clear()
        for _, track in self._rx.values():
            if track is not None:
                track.timed_out = False
                track.stuck = False

    def handle_frame(self, msg: can.Message, cycle: int) -> None:
        """Decode and check one received frame addressed to this device. Never raises."""
        entry = self._rx.get(msg.arbitration_id)
        if entry is None:
            return
        fdef, track = entry
        data = msg.data
        try:
            values = fdef.codec.decode(data, msg.arbitration_id)
        except HalDecodeError as exc:
            self._event(cycle, "decode_error", str(exc.message), msg.arbitration_id)
            return
        if track is not None:
            self._track(track, values, data, cycle)
        try:
            self._on_frame(fdef.role, values, cycle, msg.arbitration_id)
        except Exception as exc:  # a driver bug must not stop the cycle  # pragma: no cover
            self._event(cycle, "decode_error", f"cannot interpret {fdef.codec.name}: {exc!r}",
                        msg.arbitration_id)

    def end_cycle(self, cycle: int) -> list[HalEvent]:
        """Close cycle ``cycle``: timeouts and device checks; return the events of this cycle."""
        timeout = self.config.timeout_cycles
        for track in self._tracks:
            if track.timed_out:
                continue
            since = cycle - track.last_cycle
            if since >= timeout:
                track.timed_out = True
                self._event(cycle, "timeout",
                            f"no {track.fdef.codec.name} frame for {since} cycles (limit {timeout})",
                            track.can_id)
        self._check_cycle(cycle)
        events, self._pending = self._pending, []
        return events

    def is_complete(self, cycle: int) -> bool:
        """All cyclic frames of this device were received in cycle ``cycle``."""
        for t in self._tracks:
            if t.last_cycle != cycle:
                return False
        return True

    @property
    def timed_out(self) -> bool:
        """At least one cyclic frame is in timeout."""
        for t in self._tracks:
            if t.timed_out:
                return True
        return False

    @property
    def stuck(self) -> bool:
        """At least one cyclic frame carries a frozen measurement."""
        for t in self._tracks:
            if t.stuck:
                return True
        return False

    # ----------------------------------------------------------- subclass API
    def _reset_state(self) -> None:
        """Reset decoded state (hook)."""

    def _on_frame(self, role: str, values: tuple, cycle: int, can_id: int) -> None:
        """Interpret the decoded values of one frame (hook)."""
        raise NotImplementedError

    def _check_cycle(self, cycle: int) -> None:
        """End-of-cycle device checks (hook)."""

    def _frozen_suspicious(self) -> bool:
        """Whether identical samples mean a frozen measurement now (hook; a sensor's noise: always)."""
        return True

    # ---------------------------------------------------------------- helpers
    def _event(self, cycle: int, kind: str, detail: str, can_id: int | None = None) -> None:
        self._pending.append(HalEvent(cycle, self.name, can_id, kind, detail))

    def _condition(self, cycle: int, key: str, active: bool, kind: str, detail: str,
                   can_id: int | None) -> None:
        """Report ``kind`` when condition ``key`` becomes active (edge triggered)."""
        if active:
            if key not in self._active_conditions:
                self._active_conditions.add(key)
                self._event(cycle, kind, detail, can_id)
        else:
            self._active_conditions.discard(key)

    def _track(self, track: _Track, values: tuple, data: bytes | bytearray, cycle: int) -> None:
        name = track.fdef.codec.name
        recovering = track.timed_out
        if recovering:
            track.timed_out = False
            self._event(cycle, "recovered", f"{name} frames again after a timeout", track.can_id)
        if track.modulus is not None:
            counter = values[track.counter_index]
            last = track.last_counter
            if last is not None and not recovering:
                advance = (counter - last) % track.modulus
                if advance != 1:
                    if advance == 0:
                        detail = f"counter {counter} repeated"
                    else:
                        detail = (f"counter {counter} after {last}: {advance - 1} frame(s) lost "
                                  f"or frames reordered (counter modulo {track.modulus})")
                    self._event(cycle, "counter_gap", detail, track.can_id)
                elif self._sync_mode:
                    elapsed = cycle - track.last_cycle
                    if elapsed != 1:
                        detail = (f"sample {counter} arrived {elapsed - 1} cycle(s) after its SYNC"
                                  if elapsed > 1 else f"sample {counter} arrived in the same cycle as its "
                                                      "predecessor (a delayed frame caught up)")
                        self._event(cycle, "late", detail, track.can_id)
            track.last_counter = counter
        if track.span is not None and self.config.stuck_cycles is not None:
            measure = bytes(data[track.span[0]:track.span[1]])
            if measure == track.last_measure:
                track.repeats += 1
                if track.repeats + 1 >= self.config.stuck_cycles and not track.stuck and self._frozen_suspicious():
                    track.stuck = True
                    self._event(cycle, "stuck",
                                f"{name} measurement identical for {track.repeats + 1} samples "
                                f"(limit {self.config.stuck_cycles}) although noise is expected",
                                track.can_id)
            else:
                track.repeats = 0
                track.stuck = False
            track.last_measure = measure
        track.last_cycle = cycle
        track.received += 1
