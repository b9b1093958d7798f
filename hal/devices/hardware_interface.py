"""``HardwareInterface``: the controller's only way to the hardware (ros2_control style).

Lifecycle (as ros2_control's ``SystemInterface``)::

    unconfigured --configure()--> inactive --activate()--> active
         ^                           |  ^                     |
         +--------cleanup()----------+  +----deactivate()-----+
    error (a bus failure while active) --cleanup()--> unconfigured
    any state --shutdown()--> finalized (idempotent)

While active, one control cycle is::

    hw.sync()              # SYNC: devices in sync mode answer with their frames
    state = hw.read()      # collect every frame received, check, return all states
    commands = controller(state)
    hw.write(commands)     # range-check all commands, then send them

When a check detects a fault (see :data:`~hal.devices.config.FAULT_EVENT_KINDS`),
the event is recorded (cycle, device, CAN id, kind), the actuators are put in
the safe state at once (zero torque for joint drivers, minimum tension for
winch drivers) and kept there by every later :meth:`write` until
:meth:`clear_safe_state`; reading and writing go on.  Nothing received from the
bus makes ``read()`` raise.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

import can

from ..bus import open_bus
from ..busload import BusLoadReport
from ..errors import HalConfigError, HalStateError, HalTimeoutError
from ..protocol import NMT_ID, SYNC_ID, NMTCommand, nmt_codec
from ..registry import device_type
from .base import Device, HalEvent
from .config import SystemConfig, parse_system_config, system_bus_load

__all__ = ["LifecycleState", "HardwareState", "HardwareInterface"]


class LifecycleState:
    """Lifecycle state names."""

    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    ERROR = "error"
    FINALIZED = "finalized"


@dataclass(frozen=True)
class HardwareState:
    """Everything read in one cycle.

    Attributes
    ----------
    cycle : int
        Host cycle index (0 for the first read after activation).
    devices : dict of str to state
        State of every device by name (:class:`FTState`, :class:`MotorState`, or the
        state of a registered device type).
    events : tuple of HalEvent
        Events detected in this cycle.
    safe_state : bool
        The actuators are held in the safe state.
    """

    cycle: int
    devices: dict[str, Any]
    events: tuple[HalEvent, ...]
    safe_state: bool

    def __getitem__(self, name: str) -> Any:
        return self.devices[name]

    def as_dict(self) -> dict[str, float]:
        """Flat ``{"device/quantity": value}`` mapping (ros2_control state-interface style)."""
        out: dict[str, float] = {}
        for name, st in self.devices.items():
            out.update(st.as_dict(prefix=f"{name}/"))
        return out


class HardwareInterface:
    """Host side of the CAN system: devices, lifecycle, cyclic read()/write(), fault handling.

    Parameters
    ----------
    config : mapping or SystemConfig
        System configuration (see :mod:`hal.devices.config`).
    bus : can.BusABC, optional
        Bus to use; if omitted, :meth:`configure` opens ``config["bus"]`` with
        :func:`hal.bus.open_bus` and :meth:`cleanup`/:meth:`shutdown` close it.
    clock : callable, optional
        ``() -> float`` timestamp (s) put on every frame passed to listeners
        (e.g. simulation time in a lockstep run); default: the bus timestamps.
    max_events : int
        Number of events kept in :attr:`events` (counts in :attr:`event_counts` are complete).

    Examples
    --------
    >>> cfg = {"bus": {"channel": "doc-hw"}, "devices": [
    ...     {"type": "motor_driver", "name": "j1", "node_id": 1, "effort_limits": [-5, 5]}]}
    >>> with HardwareInterface(cfg) as hw:
    ...     _ = hw.configure().activate()
    ...     hw.write({"j1": 10.0})
    Traceback (most recent call last):
    ...
    hal.errors.HalRangeError: torque command 10 N m out of range (device 'j1', ...); allowed: [-5, 5] N m
    """

    def __init__(self, config: Mapping[str, Any] | SystemConfig, bus: can.BusABC | None = None, *,
                 clock: Callable[[], float] | None = None, max_events: int = 10_000) -> None:
        self._config_input = config
        self._bus = bus
        self._owns_bus = bus is None
        self._clock = clock
        self._state = LifecycleState.UNCONFIGURED
        self._listeners: list[can.Listener] = []
        self._events: collections.deque[HalEvent] = collections.deque(maxlen=max_events)
        self.event_counts: collections.Counter[str] = collections.Counter()
        self.system: SystemConfig | None = None
        self.bus_load: BusLoadReport | None = None
        self.devices: dict[str, Device] = {}
        self.sensors: dict[str, Device] = {}
        self.actuators: dict[str, Any] = {}
        self._dispatch: dict[int, Device] = {}
        self._own_ids: dict[int, str] = {}
        self._echo = False
        self._sent: dict[int, bytes] = {}
        self._foreign_seen: dict[int, int] = {}
        #: Frames received on ids that only this host sends (forged or from a second host).
        self.foreign_frames = 0
        self._cycle = 0
        self._safe = False
        self._safe_reason: HalEvent | None = None
        self._unknown_ids: set[int] = set()
        self.frames_received = 0
        self.frames_sent = 0

    # -------------------------------------------------------------- lifecycle
    @property
    def lifecycle_state(self) -> str:
        """``"unconfigured"``, ``"inactive"``, ``"active"``, ``"error"`` or ``"finalized"``."""
        return self._state

    def _require(self, operation: str, *allowed: str) -> None:
        if self._state not in allowed:
            hint = {LifecycleState.UNCONFIGURED: " (call configure() first)",
                    LifecycleState.INACTIVE: (" (call activate() first)" if LifecycleState.ACTIVE in allowed
                                              else ""),
                    LifecycleState.ERROR: " (the bus failed: call cleanup(), then configure())",
                    LifecycleState.FINALIZED: " (the interface was shut down)"}.get(self._state, "")
            raise HalStateError(f"HardwareInterface: cannot {operation}() in lifecycle state "
                                f"'{self._state}'{hint}",
                                allowed=f"from {', '.join(allowed)}")

    def configure(self) -> "HardwareInterface":
        """Validate the configuration, check the bus load, create the drivers, open the bus.

        Raises
        ------
        HalConfigError
            Invalid configuration.
        BusLoadError
            Worst-case bus load above 100 % (with ``check_bus_load``); above 70 % warns.
        """
        self._require("configure", LifecycleState.UNCONFIGURED)
        system = parse_system_config(self._config_input)
        report = system_bus_load(system) if system.devices else None
        if system.check_bus_load and report is not None:
            report.check(stacklevel=3)
        devices: dict[str, Device] = {d.name: device_type(d.type).driver_for(d.profile)(d)
                                     for d in system.devices}
        if self._bus is None:
            self._bus = open_bus(system.bus)
            self._owns_bus = True
        self.system, self.bus_load, self.devices = system, report, devices
        self.sensors = {n: d for n, d in devices.items() if not d.command_interfaces}
        self.actuators = {n: d for n, d in devices.items() if d.command_interfaces}
        self._dispatch = {cid: d for d in devices.values() for cid in d.rx_ids}
        # ids only this host sends: a received one was sent by someone else
        self._own_ids = {d.command_id: n for n, d in self.actuators.items() if hasattr(d, "command_id")}
        self._own_ids[NMT_ID] = "host"
        if system.sync_producer:
            self._own_ids[SYNC_ID] = "host"
        self._echo = bool(system.bus.get("receive_own_messages"))
        for drv in self.actuators.values():
            hb = float(getattr(drv.config, "heartbeat_hz", 0.0) or 0.0)
            if getattr(drv, "heartbeat_timeout_cycles", 0) is None and hb > 0:
                drv.heartbeat_timeout_cycles = math.ceil(3 * system.rate_hz / hb)  # 3 heartbeat periods
        self._state = LifecycleState.INACTIVE
        return self

    def activate(self, poll: Callable[[], Any] | None = None) -> "HardwareInterface":
        """Start cyclic operation: configure the nodes that need it, discard stale frames, reset the
        checks, send NMT start to every node.

        Drivers with a ``configure_step`` (the CiA 402 profiles) are configured first, by SDO and
        NMT (:func:`hal.devices.cia402.configure_drives`): mode of operation, limits, PDO
        mappings, NMT start and the power state machine up to *operation enabled*.

        Parameters
        ----------
        poll : callable, optional
            Called after every frame of the configure step so that emulators in the same
            process answer (lockstep: the emulators' ``poll``); None: the devices answer on
            their own (real time, another process, real hardware).

        Raises
        ------
        HalConfigError, HalTimeoutError, HalStateError
            A drive refused or did not answer its configure step (nothing becomes active).
        """
        self._require("activate", LifecycleState.INACTIVE)
        self.configure_nodes(poll)
        self._drain(discard=True)
        self._cycle = 0
        self._safe = False
        self._safe_reason = None
        for dev in self.devices.values():
            dev.reset(0)
        for drv in self.actuators.values():
            drv.command = drv.safe_effort
        self._state = LifecycleState.ACTIVE
        for dev in self.devices.values():
            self._send_nmt(NMTCommand.START, dev.node_id)
        return self

    def configure_nodes(self, poll: Callable[[], Any] | None = None) -> dict[str, Any]:
        """Run the configure step of every driver that has one (see :meth:`activate`); name -> result."""
        self._require("configure_nodes", LifecycleState.INACTIVE)
        steps: dict[Any, list[Any]] = {}
        for drv in self.devices.values():
            step = getattr(drv, "configure_step", None)
            if step is not None:
                steps.setdefault(step, []).append(drv)
        if not steps or self._bus is None or self.system is None:
            return {}
        def log(msg: can.Message) -> None:   # the configure step's frames count and are logged as all others
            if msg.is_rx:
                self.frames_received += 1
            else:
                self.frames_sent += 1
            if self._listeners:
                self._notify(msg)

        out: dict[str, Any] = {}
        for step, drivers in steps.items():
            out.update(step(self._bus, drivers, poll=poll, log=log, fd=self.system.fd, rate_hz=self.system.rate_hz))
        return out

    def deactivate(self) -> "HardwareInterface":
        """Stop cyclic operation: output off for every driver, NMT enter pre-operational."""
        self._require("deactivate", LifecycleState.ACTIVE)
        for drv in self.actuators.values():
            self._send(drv.command_message(0.0, enable=False))
        for dev in self.devices.values():
            self._send_nmt(NMTCommand.ENTER_PRE_OPERATIONAL, dev.node_id)
        if self._state == LifecycleState.ACTIVE:
            self._state = LifecycleState.INACTIVE
        return self

    def cleanup(self) -> "HardwareInterface":
        """Back to unconfigured (closes the bus if this object opened it)."""
        self._require("cleanup", LifecycleState.INACTIVE, LifecycleState.ERROR)
        self._close_bus()
        self.devices, self.sensors, self.actuators, self._dispatch = {}, {}, {}, {}
        self._state = LifecycleState.UNCONFIGURED
        return self

    def shutdown(self) -> None:
        """Deactivate if active, close an owned bus, enter ``finalized``. Safe to call repeatedly."""
        if self._state == LifecycleState.FINALIZED:
            return
        if self._state == LifecycleState.ACTIVE:
            try:
                self.deactivate()
            except Exception:  # noqa: BLE001 - shutdown must always finish
                pass
        self._close_bus()
        self._state = LifecycleState.FINALIZED

    def __enter__(self) -> "HardwareInterface":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()

    def _close_bus(self) -> None:
        if self._bus is not None and self._owns_bus:
            self._bus.shutdown()
            self._bus = None

    # ------------------------------------------------------------------ cycle
    @property
    def cycle(self) -> int:
        """Index of the next :meth:`read` (cycles since activation)."""
        return self._cycle

    @property
    def bus(self) -> can.BusABC | None:
        """The python-can bus (None before configure)."""
        return self._bus

    def sync(self) -> None:
        """Send SYNC (start of a control cycle); a no-op if ``sync_producer`` is false."""
        self._require("sync", LifecycleState.ACTIVE)
        if self.system is not None and self.system.sync_producer:
            self._send(can.Message(arbitration_id=SYNC_ID, data=b"", is_extended_id=False, check=False))

    def read(self, timeout: float = 0.0) -> HardwareState:
        """Collect all frames received since the last read, run the checks, return all states.

        Parameters
        ----------
        timeout : float
            Seconds to wait for the frames of this cycle from every SYNC-mode
            device (real-time use); 0 takes what has arrived (lockstep use).

        Returns
        -------
        HardwareState
            States of all devices, events of this cycle, safe-state flag.
        """
        self._require("read", LifecycleState.ACTIVE)
        cycle = self._cycle
        self._drain(cycle=cycle, timeout=timeout)
        new: list[HalEvent] = []
        for dev in self.devices.values():
            new.extend(dev.end_cycle(cycle))
        if new:
            self._record(new)
        self._cycle = cycle + 1
        return HardwareState(cycle, {n: d.state for n, d in self.devices.items()}, tuple(new), self._safe)

    def write(self, commands: Mapping[str, float] | None = None) -> None:
        """Range-check ``commands`` (name -> N m or N), then send one command frame per driver.

        Drivers without a new value repeat their last command.  In the safe
        state the checked values are stored but the safe setpoints are sent.

        Raises
        ------
        HalRangeError
            A value outside the driver's ``effort_limits`` or not finite (nothing is sent).
        HalConfigError
            An unknown actuator name (nothing is sent).
        """
        self._require("write", LifecycleState.ACTIVE)
        checked: list[tuple[Any, float]] = []
        if commands:
            for name, value in commands.items():
                drv = self.actuators.get(name)
                if drv is None:
                    raise HalConfigError(f"unknown actuator '{name}' in write()", device=name,
                                         allowed=", ".join(self.actuators) or "no actuators configured")
                checked.append((drv, drv.check_command(value)))
        for drv, value in checked:
            drv.command = value
        self._send_commands()

    # ------------------------------------------------------------- safe state
    @property
    def safe_state(self) -> bool:
        """The actuators are held in the safe state."""
        return self._safe

    @property
    def safe_state_reason(self) -> HalEvent | None:
        """Event that triggered the safe state."""
        return self._safe_reason

    def enter_safe_state(self, reason: str = "requested by the caller") -> None:
        """Put all actuators in the safe state now (zero torque / minimum tension)."""
        self._require("enter_safe_state", LifecycleState.ACTIVE)
        event = HalEvent(self._cycle, "host", None, "safe_state", reason)
        self._events.append(event)
        self.event_counts[event.kind] += 1
        if not self._safe:
            self._enter_safe(event)

    def reset_faults(self) -> None:
        """Send FaultReset to every driver with the next command frames (also in the safe state)."""
        for drv in self.actuators.values():
            drv.request_fault_reset()

    def clear_safe_state(self) -> None:
        """Resume sending the controller's commands; re-arm the checks of persisting conditions.

        Raises
        ------
        HalStateError
            A device does not report valid data now (in timeout, faulted or never
            heard): call :meth:`reset_faults` and read until it does.
        """
        bad = [name for name, dev in self.devices.items() if not dev.state.valid]
        if bad:
            raise HalStateError(f"cannot leave the safe state: {', '.join(bad)} not valid "
                                f"(timeout, fault or no data)",
                                device=bad[0], allowed="every device reporting valid data")
        self._safe = False
        self._safe_reason = None
        for dev in self.devices.values():
            dev.rearm()

    @property
    def events(self) -> list[HalEvent]:
        """Events recorded since construction (the last ``max_events``)."""
        return list(self._events)

    # --------------------------------------------------------------- logging
    def add_listener(self, listener: can.Listener) -> None:
        """Pass every frame sent (``is_rx=False``) and received (``is_rx=True``) to ``listener``.

        ``listener`` is any python-can listener, e.g. ``can.ASCWriter("run.asc")``,
        ``can.BLFWriter("run.blf")`` or :func:`hal.bus.open_log`; the caller stops it.
        """
        self._listeners.append(listener)

    def remove_listener(self, listener: can.Listener) -> None:
        """Stop passing frames to ``listener``."""
        self._listeners.remove(listener)

    def _notify(self, msg: can.Message) -> None:
        if self._clock is not None:
            msg.timestamp = self._clock()
        for listener in self._listeners:
            listener.on_message_received(msg)

    # --------------------------------------------------------------- helpers
    def wait_for_devices(self, timeout: float = 1.0, poll: Callable[[], Any] | None = None) -> None:
        """Block until every device has sent its cyclic frames once (real-time start-up).

        Parameters
        ----------
        timeout : float
            Seconds to wait.
        poll : callable, optional
            Called in the loop (e.g. to let in-process emulators answer).

        Raises
        ------
        HalTimeoutError
            Names the devices that stayed silent.
        """
        self._require("wait_for_devices", LifecycleState.ACTIVE)
        deadline = time.monotonic() + timeout
        seen: set[str] = set()
        while True:
            if poll is not None:
                poll()
            if self.system is not None and self.system.sync_producer:
                self.sync()
                if poll is not None:
                    poll()
            self._drain(cycle=self._cycle, timeout=0.01)
            seen |= {n for n, d in self.devices.items() if d.is_complete(self._cycle)}
            if len(seen) == len(self.devices):
                for dev in self.devices.values():
                    dev.reset(self._cycle)
                return
            if time.monotonic() >= deadline:
                silent = sorted(set(self.devices) - seen)
                raise HalTimeoutError(f"no cyclic frames within {timeout:g} s from {', '.join(silent)}",
                                      device=silent[0], allowed="every configured device answering")

    def _drain(self, cycle: int = 0, timeout: float = 0.0, discard: bool = False) -> None:
        bus = self._bus
        if bus is None:
            return
        dispatch = self._dispatch
        listeners, clock, own_ids = self._listeners, self._clock, self._own_ids
        waiting = timeout > 0 and not discard
        deadline = time.monotonic() + timeout if waiting else 0.0
        sync_devices = ([d for d in self.devices.values() if d.config.transmission == "sync"]
                        if waiting else [])
        while True:
            wait = 0.0
            if waiting:
                if all(d.is_complete(cycle) for d in sync_devices):
                    waiting = False
                else:
                    wait = max(0.0, deadline - time.monotonic())
            try:
                msg = bus.recv(timeout=wait)
            except can.CanError as exc:
                self._bus_failure(f"receiving failed: {exc}")
                return
            if msg is None:
                if waiting and time.monotonic() < deadline:
                    continue
                return
            self.frames_received += 1
            if listeners:   # (what _notify does, inline: once per received frame)
                if clock is not None:
                    msg.timestamp = clock()
                for listener in listeners:
                    listener.on_message_received(msg)
            if discard:
                continue
            if msg.is_error_frame:
                self._record([HalEvent(cycle, "host", None, "error_frame", "error frame received")])
                continue
            cid = msg.arbitration_id
            owner = own_ids.get(cid)
            if owner is not None and not (self._echo and self._sent.get(cid) == bytes(msg.data)):
                self._foreign(msg, owner, cycle)
                continue
            dev = dispatch.get(cid)
            if dev is not None and not msg.is_remote_frame:
                dev.handle_frame(msg, cycle)
            elif cid not in (SYNC_ID, NMT_ID) and cid not in self._unknown_ids:
                self._unknown_ids.add(cid)
                self._record([HalEvent(cycle, "host", cid, "unknown_frame",
                                       "frame id not used by any configured device")])

    def _foreign(self, msg: can.Message, owner: str, cycle: int) -> None:
        """A frame on an id only this host sends: counted, and one event per id and cycle."""
        self.foreign_frames += 1
        cid = msg.arbitration_id
        if self._foreign_seen.get(cid) == cycle:
            return
        self._foreign_seen[cid] = cycle
        if cid == NMT_ID:
            self._record([HalEvent(cycle, "host", cid, "foreign_nmt",
                                   f"NMT command {bytes(msg.data).hex()} that this host did not send")])
        else:
            what = "SYNC" if cid == SYNC_ID else f"command frame of {owner}"
            self._record([HalEvent(cycle, owner, cid, "foreign_frame", f"{what} that this host did not send")])

    def _record(self, events: Iterable[HalEvent]) -> None:
        trigger = None
        safe_kinds = self.system.safe_state_on if self.system is not None else frozenset()
        for ev in events:
            self._events.append(ev)
            self.event_counts[ev.kind] += 1
            if trigger is None and ev.kind in safe_kinds:
                trigger = ev
        if trigger is not None and not self._safe and self._state == LifecycleState.ACTIVE:
            self._enter_safe(trigger)

    def _enter_safe(self, reason: HalEvent) -> None:
        self._safe = True
        self._safe_reason = reason
        self._send_commands()

    def _send_commands(self) -> None:
        safe = self._safe
        for drv in self.actuators.values():
            if self._state != LifecycleState.ACTIVE:
                return
            self._send(drv.command_message(drv.safe_effort if safe else drv.command))

    def _send_nmt(self, command: NMTCommand, node_id: int) -> None:
        data = nmt_codec().encode((int(command), node_id))
        self._send(can.Message(arbitration_id=NMT_ID, data=data, is_extended_id=False, check=False))

    def _send(self, msg: can.Message) -> bool:
        bus = self._bus
        if bus is None or self._state == LifecycleState.ERROR:
            return False
        try:
            bus.send(msg)
        except can.CanError as exc:
            self._bus_failure(f"sending 0x{msg.arbitration_id:03X} failed: {exc}")
            return False
        self.frames_sent += 1
        if self._echo:
            self._sent[msg.arbitration_id] = bytes(msg.data)
        if self._listeners:
            msg.is_rx = False
            self._notify(msg)
        return True

    def _bus_failure(self, detail: str) -> None:
        event = HalEvent(self._cycle, "host", None, "bus_error", detail)
        self._events.append(event)
        self.event_counts[event.kind] += 1
        self._safe = True
        self._safe_reason = self._safe_reason or event
        if self._state == LifecycleState.ACTIVE:
            self._state = LifecycleState.ERROR

    def __repr__(self) -> str:
        return (f"HardwareInterface(state={self._state!r}, devices={list(self.devices)}, "
                f"cycle={self._cycle}, "
                f"safe_state={self._safe})")
