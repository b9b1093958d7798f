"""The controller's side of a HIL run: :class:`HostSide`.

A :class:`hal.devices.HardwareInterface`, the CAN log, command clamping, safe-state
bookkeeping (and optional recovery).  Imports hal (devices, busload, errors) and
hfcosim.hil (canlog, errors) only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import can
from hal.busload import BusLoadWarning, frames_bus_time
from hal.devices import FAULT_EVENT_KINDS, HardwareInterface, HardwareState
from hal.errors import HalError, HalStateError

from ..canlog import CycleLog, open_run_log
from ..errors import hal_errors

__all__ = ["HostSide"]


class HostSide:
    """The controller's side of the bus: HardwareInterface, CAN log, commands, safe state.

    Parameters
    ----------
    cfg : HILConfig
    bus : can.BusABC
        The host's bus endpoint (not closed here; the session closes it).
    log_path : Path
        CAN log (.asc / .blf).
    clock : callable, optional
        Timestamps of the logged frames (simulation time in lockstep).
    """

    def __init__(self, cfg: Any, bus: can.BusABC, log_path: Path, clock: Callable[[], float] | None = None,
                 defer_log: bool = False) -> None:
        self.cfg = cfg
        self._clock = clock
        self.hw = HardwareInterface(cfg.system, bus=bus, clock=clock, max_events=1_000_000)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BusLoadWarning)
            with hal_errors(cfg.file, "hal"):
                self.hw.configure()
        self.bus_load_warnings = [str(w.message) for w in caught if issubclass(w.category, BusLoadWarning)]
        for text in self.bus_load_warnings:
            warnings.warn(f"{cfg.file}: hal: {text}", BusLoadWarning, stacklevel=3)
        for w in caught:
            if not issubclass(w.category, BusLoadWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        self.log_path = log_path
        self.log = open_run_log(log_path)
        if defer_log:
            self.log = CycleLog(self.log)
        self.frames = self.log
        self.hw.add_listener(self.log)
        self.flush_log = getattr(self.log, "flush", None)
        self.actuators = self.hw.actuators
        self._limits = {n: d.config.effort_limits for n, d in self.actuators.items()}
        self._drivers = list(self.actuators.values())
        self.events = []
        self.safe_episodes = []
        self.clamped = 0
        self.clamped_first_cycle = None
        self.write_errors = 0
        self.bus_errors = []
        self.drained = 0
        self.cycles_read = 0
        self._recover = int(cfg.run["recover_after_cycles"])
        self._range_policy = cfg.run["on_command_out_of_range"]
        self._valid_run = 0
        self._since_reset = 0
        self._finished = False
        self._last_state = None
        self.run_event_start = 0

    @property
    def safe(self) -> bool:
        return self.hw.safe_state

    def activate(self, poll: Any = None) -> None:
        """Activate the host; ``poll`` lets in-process emulators answer a configure step (CiA 402 SDO)."""
        with hal_errors(self.cfg.file, "hal", doing="cannot activate the hardware interface"):
            self.hw.activate(poll=poll)

    def _keep_last(self) -> None:
        """A fused cycle's state kept as the last one gets its device states now, before the
        ordinary cycle changes the devices (a failing read returns it)."""
        last = self._last_state
        if last is not None and type(last.devices) is not dict:   # (a fused cycle's lazy states)
            last.devices.materialize()

    def sync(self) -> None:
        self._keep_last()
        try:
            self.hw.sync()
        except HalError as exc:
            self._fail(exc)

    def read(self, timeout: float = 0.0) -> HardwareState | None:
        """One host cycle: collect, check, safe-state bookkeeping; the HardwareState (or the last)."""
        hw = self.hw
        was_safe = hw.safe_state
        self._keep_last()
        try:
            state = hw.read(timeout)
        except HalError as exc:
            self._fail(exc)
            return self._last_state
        self.cycles_read += 1
        if state.events:
            self.events.extend(state.events)
        if state.safe_state and not was_safe:
            reason = hw.safe_state_reason
            self.safe_episodes.append({"enter_cycle": state.cycle, "reason": str(reason) if reason else "",
                                       "reason_kind": reason.kind if reason else "", "exit_cycle": None})
            self._valid_run = 0
            self._since_reset = 0
        elif state.safe_state and self._recover:
            self._try_recover(state)
        self._last_state = state
        return state

    def read_fused(self, fused: Any, t: float) -> HardwareState | None:
        """:meth:`read` of a regular lockstep cycle through :class:`hal.lockstep.FusedLockstep`
        (SYNC, the emulators' frames and the read at ``t``); None: not regular, nothing changed."""
        state = fused.read(t)
        if state is not None:
            self.cycles_read += 1
            self._last_state = state
        return state

    def _try_recover(self, state: HardwareState) -> None:
        if all(s.valid for s in state.devices.values()):
            self._valid_run += 1
        else:
            self._valid_run = 0
            self._since_reset += 1
            if self._since_reset >= self._recover:
                self.hw.reset_faults()
                self._since_reset = 0
        if self._valid_run >= self._recover:
            try:
                self.hw.clear_safe_state()
            except HalStateError:
                self._valid_run = 0
                return
            self.safe_episodes[-1]["exit_cycle"] = state.cycle

    def write(self, values: Mapping[str, float], cycle: int, fused: Any = None, t: float = 0.0) -> None:
        """Send the controller's commands (``{driver: N m or N}``), clamped or refused per policy.

        ``fused``: a :class:`hal.lockstep.FusedLockstep` that sends them (at ``t``) and has the
        emulators take them when the cycle is regular; otherwise the ordinary frames are sent.
        """
        self.send(self._checked(values, cycle), fused, t)

    def send(self, commands: Mapping[str, float], fused: Any = None, t: float = 0.0) -> None:
        """:meth:`write` of commands :meth:`checked` gave (no second bookkeeping)."""
        if fused is not None and fused.write(t, commands):
            return
        try:
            self.hw.write(commands)
        except HalError as exc:
            self.write_errors += 1
            self._fail(exc)

    def touches_hardware(self, values: Mapping[str, float]) -> bool:
        """Whether :meth:`checked` of ``values`` would act on the hardware interface (enter its safe
        state: a non-finite command, or one out of range under the ``safe_state`` policy)."""
        if self._range_policy != "safe_state":
            for value in values.values():
                if type(value) is not float or value - value != 0.0:   # (NaN, inf; another type: ask)
                    break
            else:
                return False
        limits, strict = self._limits, self._range_policy == "safe_state"
        for name, value in values.items():
            v = float(value)
            if not math.isfinite(v):
                return True
            if strict:
                lo, hi = limits[name]
                if v < lo or v > hi:
                    return True
        return False

    def checked(self, values: Mapping[str, float], cycle: int) -> dict[str, float]:
        """The commands :meth:`write` sends for ``values`` in cycle ``cycle`` (clamped or refused per
        policy, with its bookkeeping), for :meth:`send`."""
        return self._checked(values, cycle)

    def _checked(self, values: Mapping[str, float], cycle: int) -> dict[str, float]:
        """The commands to send: floats, clamped to the limits; the bookkeeping of the policy."""
        commands: dict[str, float] = {}
        limits = self._limits
        for name, value in values.items():
            lo, hi = limits[name]
            v = float(value)
            if not math.isfinite(v):
                if not self.hw.safe_state:
                    self.hw.enter_safe_state(f"non-finite command {v} for {name}")
                    self._note_forced(cycle, "command_not_finite")
                continue
            if v < lo or v > hi:
                self.clamped += 1
                if self.clamped_first_cycle is None:
                    self.clamped_first_cycle = cycle
                if self._range_policy == "safe_state" and not self.hw.safe_state:
                    self.hw.enter_safe_state(f"command {v:g} for {name} outside [{lo:g}, {hi:g}]")
                    self._note_forced(cycle, "command_out_of_range")
                v = min(max(v, lo), hi)
            commands[name] = v
        return commands

    def _note_forced(self, cycle: int, kind: str) -> None:
        reason = self.hw.safe_state_reason
        self.safe_episodes.append({"enter_cycle": cycle, "reason": str(reason) if reason else kind,
                                   "reason_kind": kind, "exit_cycle": None})

    def sent_efforts(self) -> tuple[float, ...]:
        """The setpoints the host sends now, by driver (safe setpoints in the safe state)."""
        if self.hw.safe_state:
            return tuple([d.safe_effort for d in self._drivers])
        return tuple([d.command for d in self._drivers])

    def _fail(self, exc: BaseException) -> None:
        if len(self.bus_errors) < 20:
            self.bus_errors.append(str(exc))

    def finish(self) -> None:
        """Deactivate (output off, NMT pre-operational), log what is still queued, close the log."""
        if self._finished:
            return
        self._finished = True
        hw = self.hw
        try:
            if hw.lifecycle_state == "active":
                hw.deactivate()
        except Exception as exc:  # noqa: BLE001 - finishing must not lose the log
            self._fail(exc)
        bus = hw.bus
        if bus is not None:
            try:
                while True:
                    msg = bus.recv(timeout=0.0)
                    if msg is None:
                        break
                    self.drained += 1
                    msg.is_rx = True
                    if self._clock is not None:
                        msg.timestamp = self._clock()
                    self.log.on_message_received(msg)
            except can.CanError:
                pass
        try:
            self.log.stop()
        except Exception as exc:  # noqa: BLE001
            self._fail(exc)

    def shutdown(self) -> None:
        self.finish()
        self.hw.shutdown()

    def metrics(self, duration_s: float) -> dict[str, Any]:
        """frames_sent, frames_received, bus load (worst case and measured), safe state, events."""
        hw, system = self.hw, self.cfg.system
        counts = {}
        for ev in self.events[self.run_event_start:]:
            counts[ev.kind] = counts.get(ev.kind, 0) + 1
        bus_s = frames_bus_time(self.frames.frame_counts, system.bitrate, system.data_bitrate)
        measured = 100.0 * bus_s / duration_s if duration_s > 0 else math.nan
        out = {
            "frames_sent": int(hw.frames_sent),
            "frames_received": int(hw.frames_received + self.drained),
            "bus_load_percent": float(hw.bus_load.total_percent) if hw.bus_load is not None else math.nan,
            "bus_load_measured_percent": measured,
            "bus_load_warning": bool(self.bus_load_warnings),
            "can_log": self.log_path.name,
            "host_events": counts,
            "faults_detected_events": sum(n for k, n in counts.items() if k in FAULT_EVENT_KINDS),
            "safe_state_entered": bool(self.safe_episodes),
            "safe_state_episodes": self.safe_episodes[:100],
            "safe_state_at_end": bool(hw.safe_state),
            "commands_clamped": self.clamped,
        }
        if self.clamped_first_cycle is not None:
            out["commands_clamped_first_cycle"] = self.clamped_first_cycle
        if self.bus_errors:
            out["hil_errors"] = self.bus_errors
        return out
