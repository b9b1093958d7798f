"""The lockstep cycle of a host and its emulators in one process, fused: :class:`FusedLockstep`.

In a lockstep run with the host (:class:`~hal.devices.HardwareInterface`) and the
emulators (:class:`~hal.emulators.EmulatorGroup`) in one process, on the two endpoints of
a private loopback channel, a cycle is SYNC, the emulators' frames, the host's decode and
checks, the command frames, the drivers taking them and the emulators advancing.  Most
cycles of a run are *regular*: nothing but the numbers changes (no event, no fault, no
clipping, no heartbeat, no state change).  :class:`FusedLockstep` makes such a cycle in
a few calls: it encodes every frame with the hal codecs, writes its CAN log line, decodes
it with the codecs and applies what the host's drivers and the emulators would do to the
*same* objects (their counters, tracks, last values), without a ``can.Message`` or a bus
queue per frame.  Before it changes anything it checks that the cycle is regular; when
it is not (or not sure), a phase returns ``False`` having changed nothing, and the caller
runs that phase the ordinary way, frame by frame through the bus; so every irregular cycle
(the first ones, a heartbeat, an event, a clipped command, a fault) takes the ordinary
code, and the next regular one the fused code again.

What a fused cycle writes is what the ordinary cycle writes: the same frames in the same
order in the CAN log, the same device states, counters and tracks
(``tests/test_hil_fused.py`` runs the rehearsals both ways and compares the CAN logs, the
results, the events and the metrics).  :meth:`FusedLockstep.build` says why a system does
not qualify: devices other than the coarse and ``counts`` profiles' motor drivers and F/T
sensors (a CiA 402 drive), configured faults, noise (the noise streams are drawn per frame),
periodic transmission, a listener other than the run's CAN log, another endpoint on the
channel.  Imports hal only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .devices.ft_sensor import FTSensor
from .devices.hardware_interface import HardwareInterface, HardwareState, LifecycleState
from .devices.motor_driver import MotorDriver
from .emulators import EmulatorGroup
from .emulators.ft_sensor import FTSensorEmulator
from .emulators.motor_driver import MotorDriverEmulator
from .errors import HalError
from .interfaces.loopback import LoopbackBus
from .protocol import SYNC_ID, FaultBits, Mode, NMTState

__all__ = ["FusedLockstep", "FusedState"]

_EPS = 1e-9   # (hal.emulators.base: the time tolerance of advance and the heartbeats)
_NO_FAULTS = FaultBits(0)


class _DeviceStates(Mapping):
    """The ``devices`` of a :class:`FusedState`: each device's state made when first asked for
    (and kept), from the device as the fused cycle left it."""

    __slots__ = ("_devices", "_states")

    def __init__(self, devices: dict[str, Any]) -> None:
        self._devices = devices
        self._states: dict[str, Any] | None = None

    @property
    def materialized(self) -> bool:
        """The states are made (the devices may have changed since: read the states, not them)."""
        return self._states is not None

    def materialize(self) -> dict[str, Any]:
        """The states of every device, made now if not yet (before the devices change again)."""
        states = self._states
        if states is None:
            states = self._states = {n: d.state for n, d in self._devices.items()}
        return states

    def __getitem__(self, name: str) -> Any:
        return self.materialize()[name]

    def __iter__(self):
        return iter(self._devices)

    def __len__(self) -> int:
        return len(self._devices)


@dataclass(frozen=True)
class FusedState(HardwareState):
    """The :class:`~hal.devices.HardwareState` of a fused cycle.  Its ``devices`` are made when
    first read; :attr:`hw_devices` are the host's device objects, whose current values a reader
    of this cycle can take with :meth:`hal.devices.Device.value_getter` instead (the same
    numbers, without making the state objects).  Materialise (``devices.materialize()``) before
    the devices change if the state is kept."""

    @property
    def hw_devices(self) -> dict[str, Any]:
        return self.devices._devices


def _why_not(hw: HardwareInterface, emus: EmulatorGroup, log: Any) -> str | None:
    """The reason this system cannot run fused cycles, or None."""
    host_bus, dev_bus = hw.bus, emus.bus
    if not (type(host_bus) is LoopbackBus and type(dev_bus) is LoopbackBus):
        return "the host and the emulators are not on one loopback bus"
    if host_bus.channel != dev_bus.channel or len(host_bus._peers) != 2 or host_bus._own or dev_bus._own:
        return "the loopback channel has other endpoints or delivers own frames"
    if host_bus._filters is not None or dev_bus._filters is not None:
        return "a bus endpoint has receive filters"
    if hw._listeners != [log]:
        return "a listener other than the run's CAN log"
    if not (hasattr(log, "write_entry") and hasattr(log, "entry")):
        return "the CAN log has no fused lines (an .asc log has)"
    if hw._echo or hw.system is None or not hw.system.sync_producer:
        return "the host does not produce SYNC or receives its own frames"
    for emu in emus:
        if type(emu) not in (MotorDriverEmulator, FTSensorEmulator):
            return f"{emu.name}: {type(emu).__name__} has no fused cycle"
        if emu.faults.specs:
            return f"{emu.name}: faults are configured"
        if emu.config.transmission != "sync":
            return f"{emu.name}: transmits periodically"
        if type(emu) is MotorDriverEmulator and emu.config.sigma_effort > 0.0:
            return f"{emu.name}: effort noise"
        if type(emu) is FTSensorEmulator and emu.model._noisy:
            return f"{emu.name}: sensor noise"
    for name, dev in hw.devices.items():
        if type(dev) not in (MotorDriver, FTSensor):
            return f"{name}: {type(dev).__name__} has no fused cycle"
    fd = host_bus._fd
    for emu in emus:
        for fdef in emu.layout.frames.values():
            if fdef.codec.is_fd and not fd:
                return f"{emu.name}: CAN FD frames on a classical bus"
    return None


class FusedLockstep:
    """Regular lockstep cycles of ``hw`` and ``emus`` in a few calls (module docstring).

    Use :meth:`build`; then, per cycle, :meth:`read` for SYNC, the emulators' frames and
    the host's read, :meth:`write` for the command frames and the drivers taking them, and
    :meth:`advance` for the emulators' time step; each returns ``None`` / ``False`` without
    changing anything when the ordinary code has to make that phase.

    Attributes
    ----------
    cycles : int
        Phases made fused (read, write and advance counted separately).
    """

    def __init__(self, hw: HardwareInterface, emus: EmulatorGroup, log: Any) -> None:
        self.hw, self.emus, self.log = hw, emus, log
        self.cycles = 0
        self._drivers = list(hw.actuators.values())
        self._actuators = hw.actuators
        self._devices = list(hw.devices.values())
        self._names = list(hw.devices)
        self._named = hw.devices
        self._host_queue, self._dev_queue = hw.bus._queue, emus.bus._queue
        self._emus = list(emus)
        self._by_id = {cid: e for e in self._emus for cid in e.rx_ids}
        self._entries: dict[tuple[int, bool], list] = {}
        self._sync_entry = None
        # per emulator: what one SYNC makes it send, (can_id, codec, frame definition) in order
        self._tx = {}
        for e in self._emus:
            frames = [e._feedback] if type(e) is MotorDriverEmulator else [f for f, _ in e._frames]
            self._tx[e.name] = [(f.can_id(e.node_id), f.codec, f.codec.is_fd) for f in frames]
        # per received id: the host device and its frame entry (frame definition, track)
        self._rx = {cid: (dev, dev._rx[cid]) for cid, dev in hw._dispatch.items()}

    @classmethod
    def build(cls, hw: HardwareInterface, emus: EmulatorGroup, log: Any) -> tuple[FusedLockstep | None, str | None]:
        """``(FusedLockstep, None)``, or ``(None, reason)`` when the system does not qualify."""
        reason = _why_not(hw, emus, log)
        if reason is not None:
            return None, reason
        return cls(hw, emus, log), None

    # ------------------------------------------------------------------ helpers
    def _entry(self, can_id: int, data: bytes, is_rx: bool, is_fd: bool) -> list:
        """The CAN log's line entry of a frame (made once per id and direction)."""
        key = (can_id, is_rx)
        entry = self._entries.get(key)
        if entry is None:
            import can   # (once per frame id)
            msg = can.Message(arbitration_id=can_id, data=data, is_extended_id=False, is_fd=is_fd,
                              bitrate_switch=is_fd, is_rx=is_rx, check=False)
            entry = self._entries[key] = self.log.entry(msg)
        return entry

    def _regular_now(self) -> bool:
        hw = self.hw
        if hw._state != LifecycleState.ACTIVE or hw._safe or self._host_queue or self._dev_queue:
            return False
        if not self.log.header_written:
            return False
        for e in self._emus:
            if e._closed or e.nmt_state != NMTState.OPERATIONAL or getattr(e, "latched_faults", 0):
                return False
        for dev in self._devices:
            if dev._pending or dev._active_conditions:
                return False
        return True

    # --------------------------------------------------------------------- read
    def read(self, t: float) -> HardwareState | None:
        """SYNC at ``t``, every emulator's frames, the host's read: its HardwareState, or None
        (nothing changed: the ordinary code makes this phase)."""
        if not self._regular_now():
            return None
        hw = self.hw
        cycle = hw._cycle
        rx = self._rx
        emitted = []   # (emulator, what it keeps, frames sent)
        received = []  # (device, frame role, track, counter, repeats, measure, decoded, can_id, data, is_fd)
        arrived = set()   # the tracks of the frames of this cycle
        try:
            for e in self._emus:
                made = self._md_frames(e) if type(e) is MotorDriverEmulator else self._ft_frames(e)
                if made is None:
                    return None
                emitted.append(made)
                # the host's side of every frame, checked before anything changes
                for can_id, data, is_fd in made[2]:
                    dev, (rx_fdef, track) = rx[can_id]
                    values = rx_fdef.codec.decode_own(data, can_id)
                    if type(dev) is MotorDriver:
                        kept = self._md_feedback(dev, rx_fdef, track, values, data, cycle)
                    else:
                        kept = self._ft_frame(dev, rx_fdef, track, values, data, cycle)
                    if kept is None:
                        return None
                    received.append((dev, rx_fdef.role, track, kept, can_id, data, is_fd))
                    arrived.add(id(track))
            for dev in self._devices:
                if not self._end_cycle_regular(dev, cycle, arrived):
                    return None
        except HalError:
            return None
        # -- commit: what SYNC, the emulators' answers and HardwareInterface.read do
        log = self.log
        if self._sync_entry is None:
            self._sync_entry = self._entry(SYNC_ID, b"", False, False)
        hw.frames_sent += 1
        log.write_entry(t, self._sync_entry, b"")
        for e, kept, sent in emitted:
            if type(e) is MotorDriverEmulator:
                e._last_feedback = kept
            else:
                e._last_wrench, e._last_flags = kept, (0, 0)
                e.last_wrench = kept
            e.rx_frames += 1
            e.tx_frames += len(sent)
            e.cycle += 1
        entries, entry_of = self._entries, self._entry
        for dev, role, track, kept, can_id, data, is_fd in received:
            hw.frames_received += 1
            entry = entries.get((can_id, True))
            log.write_entry(t, entry if entry is not None else entry_of(can_id, data, True, is_fd), data)
            counter, repeats, measure, a, b, c, flags, sample_counter = kept
            if track.modulus is not None:
                track.last_counter = counter
            if track.span is not None and measure is not None:
                track.repeats = repeats
                track.stuck = False
                track.last_measure = measure
            track.last_cycle = cycle
            track.received += 1
            if type(dev) is MotorDriver:   # MotorDriver._on_frame of a feedback frame
                if (a, b, c) != (dev._position, dev._velocity, dev._effort):
                    dev._changes_mark = dev._cmd_changes
                dev._position, dev._velocity, dev._effort = a, b, c
                dev._flags = flags
                if dev._fb_fault_bits is not None:
                    dev._fault_bits = _NO_FAULTS
            else:                          # FTSensor._on_frame
                if role == "force":
                    dev._force = a
                elif role == "moment":
                    dev._moment = a
                else:
                    dev._force, dev._moment = a[:3], a[3:]
                dev._flags[role] = flags
            dev._counter = sample_counter
            dev._sample_cycle = cycle
        for dev in self._devices:
            dev._cycle = cycle
        hw._cycle = cycle + 1
        self.cycles += 1
        return FusedState(cycle, _DeviceStates(self._named), (), False)

    def _md_frames(self, e: MotorDriverEmulator):
        """(emulator, last feedback, [(can_id, data, is_fd)]) of the frame a motor driver
        emulator sends on SYNC, or None (not regular)."""
        cycle = e.cycle
        timeout = e.config.command_timeout_cycles
        if timeout is not None and e.enabled and cycle - e._last_command_cycle > timeout:
            return None
        if e._reported_faults:
            return None
        try:
            pos, vel = e.plant_state()
            pos, vel = float(pos), float(vel)
        except Exception:  # noqa: BLE001 - the ordinary code latches an encoder fault
            return None
        if e._count is not None and math.isfinite(pos):
            pos = round(pos / e._count) * e._count
        eff = e.applied_effort
        for value, spec in zip((pos, vel, eff), e._ranges, strict=False):
            if not (math.isfinite(value) and spec.minimum <= value <= spec.maximum):
                return None
        values = (pos, vel, eff, cycle % e._fb_modulus, int(e.output_on), int(e.limited), int(e.warning), 0)
        if e._fb_has_bits:
            values += (0,)
        (can_id, codec, is_fd), = self._tx[e.name]
        return e, (pos, vel, eff), [(can_id, codec.encode(values, can_id), is_fd)]

    def _ft_frames(self, e: FTSensorEmulator):
        """(emulator, wrench, [(can_id, data, is_fd)]) of the frames an F/T sensor emulator sends
        on SYNC, or None (not regular)."""
        if e._error_bits:
            return None
        values, saturated, src_error = e._sample()
        if saturated or src_error:
            return None
        counter = e.cycle % e._modulus
        sent_values = values if e._counts is None else [round(v * c) for v, c in zip(values, e._counts)]
        sent = []
        for (can_id, codec, is_fd), (_, sl) in zip(self._tx[e.name], e._frames, strict=True):
            sent.append((can_id, codec.encode((*sent_values[sl], counter, 0, 0, 0), can_id), is_fd))
        return e, values, sent

    @staticmethod
    def _track(dev: Any, track: Any, values: tuple, data: bytes, cycle: int):
        """The new (last_counter, repeats, last_measure) of a regular frame's track, or None."""
        if track.timed_out or track.stuck:
            return None
        counter = None
        if track.modulus is not None:
            counter = values[track.counter_index]
            last = track.last_counter
            if last is not None:
                if (counter - last) % track.modulus != 1:
                    return None
                if dev._sync_mode and cycle - track.last_cycle != 1:
                    return None
        repeats, measure = track.repeats, track.last_measure
        stuck_cycles = dev.config.stuck_cycles
        if track.span is not None and stuck_cycles is not None:
            measure = bytes(data[track.span[0]:track.span[1]])
            if measure == track.last_measure:
                repeats += 1
                if repeats + 1 >= stuck_cycles and dev._frozen_suspicious():
                    return None   # (the ordinary code reports it stuck)
            else:
                repeats = 0
        return counter, repeats, measure

    def _md_feedback(self, dev: MotorDriver, fdef: Any, track: Any, values: tuple, data: bytes, cycle: int):
        """What a motor driver keeps of a regular feedback frame, ``(track counter, repeats, measure,
        position, velocity, effort, flags, counter)``, or None (not regular)."""
        if fdef.role != "feedback" or track is None:
            return None
        tracked = self._track(dev, track, values, data, cycle)
        if tracked is None:
            return None
        ip, iv, ie, ic, ien, ilim, iw, ifa = dev._fb_index
        pos, vel, eff = values[ip], values[iv], values[ie]
        if values[ifa] or (dev._fb_fault_bits is not None and values[dev._fb_fault_bits]):
            return None
        cfg = dev.config
        limits = cfg.position_limits
        if limits is not None and not limits[0] <= pos <= limits[1]:
            return None
        if cfg.velocity_limit is not None and abs(vel) > cfg.velocity_limit:
            return None
        lo, hi = cfg.effort_limits
        if not lo - cfg.effort_margin <= eff <= hi + cfg.effort_margin:
            return None
        flags = (bool(values[ien]), bool(values[ilim]), bool(values[iw]), False)
        return (*tracked, pos, vel, eff, flags, values[ic])

    def _ft_frame(self, dev: FTSensor, fdef: Any, track: Any, values: tuple, data: bytes, cycle: int):
        """What an F/T sensor keeps of a regular frame, ``(track counter, repeats, measure, wrench
        part, None, None, flags, counter)``, or None (not regular)."""
        role = fdef.role
        idx, i_sat, i_warn, i_err, i_cnt = dev._roles[role]
        if values[i_sat] or values[i_err] or track is None:
            return None
        tracked = self._track(dev, track, values, data, cycle)
        if tracked is None:
            return None
        measured = [values[i] for i in idx]
        if dev._per_count is not None:
            measured = [v * unit for v, unit in zip(measured, dev._per_count[role])]
        cfg = dev.config
        if role == "force":
            bounds = (cfg.force_range,) * 3
        elif role == "moment":
            bounds = (cfg.moment_range,) * 3
        else:
            bounds = (cfg.force_range,) * 3 + (cfg.moment_range,) * 3
        for v, limit in zip(measured, bounds, strict=True):
            if not (math.isfinite(v) and abs(v) <= limit):
                return None
        return (*tracked, measured, None, None, (False, bool(values[i_warn]), False), values[i_cnt])

    @staticmethod
    def _end_cycle_regular(dev: Any, cycle: int, arrived: set) -> bool:
        """Device.end_cycle would record nothing: no track in timeout or reaching it."""
        timeout = dev.config.timeout_cycles
        for track in dev._tracks:
            if track.timed_out or (id(track) not in arrived and cycle - track.last_cycle >= timeout):
                return False
        if type(dev) is MotorDriver:
            limit = dev.heartbeat_timeout_cycles
            if limit is not None and cycle - dev._last_heartbeat >= limit:
                return False
        return True

    # -------------------------------------------------------------------- write
    def write(self, t: float, commands: dict[str, float]) -> bool:
        """The command frames of ``commands`` (finite floats within the drivers' limits, by name)
        at ``t`` and the drivers taking them; False: not regular, nothing changed."""
        hw = self.hw
        if hw._state != LifecycleState.ACTIVE or hw._safe or self._dev_queue:
            return False
        actuators = self._actuators
        for name, value in commands.items():
            drv = actuators.get(name)
            if drv is None or type(value) is not float:
                return False
            lo, hi = drv.config.effort_limits
            if not (lo <= value <= hi and math.isfinite(value)):
                return False
        sent = []   # (driver, effort, data, emulator, target, setpoint, counter)
        by_id = self._by_id
        try:
            for drv in self._drivers:
                effort = commands.get(drv.name, drv.command)
                if type(effort) is not float or drv._fault_reset_pending:
                    return False
                cid = drv.command_id
                data = drv._cmd_codec.encode((effort, int(drv.mode), 1, 0, drv._cmd_counter), cid)
                e = by_id.get(cid)
                if type(e) is not MotorDriverEmulator:
                    return False
                # MotorDriverEmulator._on_command of a regular command
                setpoint, mode, enable, fault_reset, counter = e._rx_roles[cid].codec.decode_own(data, cid)
                cycle = e.cycle
                if (e._cmd_cycle == cycle and cycle > 0) or fault_reset or not enable \
                        or e.nmt_state != NMTState.OPERATIONAL or mode == Mode.NO_MODE or mode != e.mode_expected:
                    return False
                if e._last_cmd_counter is not None and (counter - e._last_cmd_counter) % 256 != 1:
                    return False
                lo, hi = e.config.effort_limits
                sent.append((drv, effort, data, e, min(max(setpoint, lo), hi), setpoint, counter))
        except HalError:
            return False
        # -- commit: HardwareInterface.write, the frames, MotorDriverEmulator._on_command
        log, entries = self.log, self._entries
        for drv, effort, data, _, _, _, _ in sent:
            drv.command = effort
            if drv._last_sent is None or abs(effort - drv._last_sent) > drv._cmd_resolution:
                drv._cmd_changes += 1
                drv._last_sent = effort
            drv._cmd_counter = (drv._cmd_counter + 1) % drv._cmd_modulus
            hw.frames_sent += 1
            entry = entries.get((drv.command_id, False))
            log.write_entry(t, entry if entry is not None else self._entry(drv.command_id, data, False, drv._is_fd),
                            data)
        for _, _, _, e, target, setpoint, counter in sent:
            cycle = e.cycle
            e.rx_frames += 1
            e.commands_received += 1
            e._cmd_cycle = cycle
            e._last_cmd_counter = counter
            e._last_command_cycle = cycle
            e.limited = target != setpoint
            e.warning = False
            e.enabled = True
            e.target_effort = target
        self.cycles += 1
        return True

    # ------------------------------------------------------------------ advance
    def advance(self, t: float) -> bool:
        """Every emulator to absolute time ``t``; False (nothing changed) when a heartbeat or a
        periodic frame is due or ``t`` is not after every emulator's time."""
        if not math.isfinite(t):
            return False
        emus = self._emus
        for e in emus:
            if e._closed or t < e.time - _EPS:
                return False
            hb = e.config.heartbeat_hz
            if hb > 0 and e._next_heartbeat / hb <= t + _EPS:
                return False
        for e in emus:
            dt = t - e.time
            e._advance(dt if dt > 0.0 else 0.0)
            e.time = t
        self.cycles += 1
        return True

    def __repr__(self) -> str:
        return f"FusedLockstep(devices={self._names}, fused phases={self.cycles})"
