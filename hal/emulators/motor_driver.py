"""Emulator of the motor driver node (joint torque or cable winch)."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import can
import numpy as np

from ..devices.motor_driver import MotorDriverConfig
from ..faults import DeviceFaults, FaultInjector
from ..protocol import FAULT_ERROR_CODES, FaultBits, FrameDef, Mode, NMTState
from .base import Emulator

__all__ = ["PlantState", "MotorDriverEmulator"]

#: ``() -> (position, velocity)``: joint (or drum) angle in rad and angular velocity in rad/s.
PlantState = Callable[[], tuple[float, float]]


def _at_rest() -> tuple[float, float]:
    return 0.0, 0.0


class MotorDriverEmulator(Emulator):
    """Motor driver that answers on the bus as the real node would.

    * Commands (RPDO1) are E2E checked; a valid one with ``Enable`` and the mode
      of the role (10 torque for a joint, -10 tension for a winch) sets the
      target, clipped to ``effort_limits`` (``Limited`` flag).  ``Mode`` 0 or
      ``Enable`` 0 turns the output off; a wrong mode turns it off and sets
      ``Warning``.  ``FaultReset`` clears latched faults.
    * The output follows the target through a first-order lag with time
      constant ``time_constant`` (exact discretisation
      ``y += (1 - exp(-dt/tau)) (u - y)``); it decays to 0 when the output is
      off (not operational, disabled or faulted).
    * Feedback (TPDO1) carries the plant's position and velocity
      (``plant_state()``), the applied effort (+ ``sigma_effort`` noise), the
      status bits and the counter; an EMCY is sent when the fault bits change;
      a heartbeat at ``heartbeat_hz``.
    * ``command_timeout_cycles``: more SYNCs than this without a command while
      enabled latches ``CommandTimeout``.

    Parameters
    ----------
    bus : can.BusABC or mapping
        Bus to answer on.
    config : MotorDriverConfig or mapping
        Device table.
    plant_state : callable, optional
        ``() -> (position rad, velocity rad/s)``; default: at rest.
    fd, faults, rng, autostart
        See :class:`~hal.emulators.base.Emulator`.

    Attributes
    ----------
    applied_effort : float
        Torque (N m) or tension (N) the driver applies now: the plant's input.
    """

    config: MotorDriverConfig
    device_type = "motor_driver"
    #: The source returns ``(position, velocity)`` (rad, rad/s), reported as these state interfaces.
    source_signals = (("position", ("position",)), ("velocity", ("velocity",)))
    #: :attr:`applied_effort` drives a plant input.
    drives_plant = True

    def __init__(self, bus: can.BusABC | Mapping[str, Any], config: MotorDriverConfig | Mapping[str, Any],
                 plant_state: PlantState | None = None, *, fd: bool | None = None,
                 faults: DeviceFaults | FaultInjector | None = None,
                 rng: np.random.Generator | int | None = None,
                 autostart: bool = False) -> None:
        super().__init__(bus, config, fd=fd, faults=faults, rng=rng, autostart=autostart)
        self.plant_state: PlantState = plant_state or _at_rest
        cfg = self.config
        self.mode_expected = Mode.CYCLIC_SYNC_TORQUE if cfg.role == "joint" else Mode.CYCLIC_SYNC_TENSION
        self.applied_effort = 0.0
        self.target_effort = 0.0
        self.enabled = False
        self.limited = False
        self.warning = False
        self.latched_faults = FaultBits(0)
        self._reported_faults = FaultBits(0)
        self._last_command_cycle = 0
        self.commands_received = 0
        self.command_counter_gaps = 0
        #: Cycles refused because a second command arrived between two SYNCs (a forged or doubled command).
        self.conflict_cycles = 0
        self._cmd_cycle = -1
        self._refused_cycle = -1
        self._last_cmd_counter: int | None = None
        fb = self.layout["feedback"]
        self._feedback = fb
        self._emergency = self.layout["emergency"]
        self._fb_modulus = fb.counter_modulus or 256
        self._fb_has_bits = "FaultBits" in fb.codec.value_names
        self._ranges = ([fb.codec.signals[fb.codec.index(n)] for n in ("Position", "Velocity", "Effort")]
                        if "Position" in fb.codec.value_names else [])
        self._last_feedback: tuple[float, float, float] | None = None
        self._alpha_cache: tuple[float, float] = (-1.0, 0.0)
        cpr = self.config.encoder_counts_per_rev
        self._count = None if cpr is None else 2.0 * math.pi / cpr

    # ----------------------------------------------------------------- public
    @property
    def output_on(self) -> bool:
        """The output stage follows the target (operational, enabled, no fault)."""
        return self.operational and self.enabled and not self.latched_faults

    def inject_fault(self, bits: FaultBits | int | str) -> None:
        """Latch fault ``bits`` (output off, Fault flag, EMCY with the next feedback)."""
        self.latched_faults |= FaultBits.parse(bits) if not isinstance(bits, FaultBits) else bits

    def clear_faults(self) -> None:
        """Clear latched faults (as FaultReset does)."""
        self.latched_faults = FaultBits(0)

    # -------------------------------------------------------------- commands
    def _on_command(self, fdef: FrameDef, msg: can.Message) -> None:
        setpoint, mode, enable, fault_reset, counter = fdef.codec.decode(msg.data, msg.arbitration_id)
        self.commands_received += 1
        safe_request = not enable or mode == Mode.NO_MODE or setpoint == self.config.safe_effort
        if self._cmd_cycle == self.cycle and self.cycle > 0:
            # a second command after one SYNC: one of them may not be the host's; refuse the cycle (hold the
            # safe effort), unless it asks for the safe state, as a host entering its safe state does
            if safe_request and self._refused_cycle != self.cycle:
                self.target_effort = self.config.safe_effort
                return
            if self._refused_cycle != self.cycle:
                self._refused_cycle = self.cycle
                self.conflict_cycles += 1
            self.target_effort = self.config.safe_effort
            self.warning = True
            return
        self._cmd_cycle = self.cycle
        if self._last_cmd_counter is not None and (counter - self._last_cmd_counter) % 256 != 1:
            self.command_counter_gaps += 1
        self._last_cmd_counter = counter
        self._last_command_cycle = self.cycle
        if fault_reset:
            self.clear_faults()
        if not self.operational:
            return
        if mode == Mode.NO_MODE or not enable:
            self.enabled, self.target_effort, self.limited, self.warning = False, 0.0, False, False
            return
        if mode != self.mode_expected:
            self.enabled, self.target_effort, self.warning = False, 0.0, True
            return
        lo, hi = self.config.effort_limits
        target = min(max(setpoint, lo), hi)
        self.limited = target != setpoint
        self.warning = False
        self.enabled = True
        self.target_effort = target

    def _on_nmt(self, state: NMTState) -> None:
        if state != NMTState.OPERATIONAL:
            self.enabled = False
            self.target_effort = 0.0
        else:
            self._last_command_cycle = self.cycle

    # -------------------------------------------------------------- dynamics
    def _advance(self, dt: float) -> None:
        target = self.target_effort if self.output_on else 0.0
        tau = self.config.time_constant
        if tau <= 0.0:
            self.applied_effort = target
            return
        if dt != self._alpha_cache[0]:
            self._alpha_cache = (dt, 1.0 - math.exp(-dt / tau))
        self.applied_effort += self._alpha_cache[1] * (target - self.applied_effort)

    # -------------------------------------------------------------- feedback
    def _make_frames(self, cycle: int, silent: bool = False) -> list[tuple[FrameDef, tuple]]:
        out = self._event_frames(cycle, silent)
        pos, vel, eff = self._measure(cycle)
        warning = self.warning
        clipped = []
        for value, spec in zip((pos, vel, eff), self._ranges, strict=False):
            if not math.isfinite(value):
                value, warning = 0.0, True
            elif value < spec.minimum or value > spec.maximum:
                value, warning = min(max(value, spec.minimum), spec.maximum), True
            clipped.append(value)
        fault = 1 if self.latched_faults else 0
        values = [*clipped, cycle % self._fb_modulus, int(self.output_on), int(self.limited), int(warning),
                  fault]
        if self._fb_has_bits:
            values.append(int(self.latched_faults))
        out.append((self._feedback, tuple(values)))
        return out

    def _event_frames(self, cycle: int, silent: bool) -> list[tuple[FrameDef, tuple]]:
        """Injected fault bits, the command timeout, and an EMCY when the latched faults changed."""
        bits = self.faults.fault_bits(cycle) if self.faults.specs else 0
        if bits:
            self.latched_faults |= FaultBits(bits)
        timeout = self.config.command_timeout_cycles
        if timeout is not None and self.enabled and cycle - self._last_command_cycle > timeout:
            self.latched_faults |= FaultBits.COMMAND_TIMEOUT
        out: list[tuple[FrameDef, tuple]] = []
        if self.latched_faults != self._reported_faults and not silent:
            out.append((self._emergency, self._emergency_values(self.latched_faults)))
            self._reported_faults = self.latched_faults
        return out

    def _measure(self, cycle: int) -> tuple[float, float, float]:
        """Position (rounded to encoder counts), velocity and effort (+ noise) of this cycle, or the
        last ones while a ``stuck`` fault is active."""
        if self._last_feedback is not None and self.faults.specs and self.faults.stuck(cycle):
            return self._last_feedback
        try:
            pos, vel = self.plant_state()
            pos, vel = float(pos), float(vel)
            if self._count is not None and math.isfinite(pos):
                pos = round(pos / self._count) * self._count
        except Exception:  # noqa: BLE001 - a broken plant callback is an encoder fault
            pos, vel = 0.0, 0.0
            self.latched_faults |= FaultBits.ENCODER_ERROR
        eff = self.applied_effort
        if self.config.sigma_effort > 0.0:
            eff += float(self.rng.normal(0.0, self.config.sigma_effort))
        self._last_feedback = (pos, vel, eff)
        return self._last_feedback

    @staticmethod
    def _emergency_values(bits: FaultBits) -> tuple[int, int, int]:
        if not bits:
            return 0, 0, 0
        code, register = 0x1000, 0x01  # generic error
        for flag, (c, r) in FAULT_ERROR_CODES.items():  # ordered most significant first
            if bits & flag:
                code, register = c, r
                break
        return code, register, int(bits)
