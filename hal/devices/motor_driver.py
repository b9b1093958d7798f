"""Host-side driver of the motor driver (joint torque or cable winch)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import can

from ..errors import HalRangeError
from ..protocol import DeviceLayout, FaultBits, Mode, NMTState
from ..schema import ErrorFactory, Field
from .base import Device
from .config import DeviceConfig, signal_range

__all__ = ["MotorDriverConfig", "MOTOR_DRIVER_SCHEMA", "finish_motor_driver", "MotorState", "MotorDriver"]

_new_object = object.__new__


@dataclass(frozen=True)
class MotorDriverConfig(DeviceConfig):
    """Motor driver settings (host and emulator).

    Attributes
    ----------
    role : str
        ``"joint"`` (effort = joint torque, N m; safe state zero torque) or
        ``"winch"`` (effort = cable tension, N; safe state minimum tension).
    effort_limits : tuple of float
        Allowed setpoints ``[lower, upper]``; commands outside raise HalRangeError.
    position_limits : tuple of float or None
        Allowed measured position, rad (None: unchecked).
    velocity_limit : float or None
        Allowed measured speed magnitude, rad/s (None: unchecked).
    effort_margin : float
        Tolerance on the measured effort beyond :attr:`effort_limits`.
    time_constant : float
        Emulator first-order torque/tension loop time constant, s.
    command_timeout_cycles : int or None
        Emulator raises the CommandTimeout fault after this many SYNCs without a command.
    sigma_effort : float
        Emulator noise of the measured effort.
    encoder_counts_per_rev : int or None
        Emulator encoder resolution: the position is a whole number of counts
        (``2 pi / counts`` rad each, e.g. 2**17 or 2**20) before the frame's own
        resolution applies (None: the frame's resolution only).
    heartbeat_timeout_cycles : int or None
        Host cycles without a heartbeat before ``heartbeat_timeout`` (None: 3 heartbeat
        periods at the system's rate, set by :class:`~hal.devices.HardwareInterface`).
    rated_effort : float or None
        CiA 402 profiles: the rated torque (object 0x6076, N m) or rated tension (0x2076, N)
        that the per-mille target and actual values refer to.
    """

    role: str = "joint"
    effort_limits: tuple[float, float] = (-1.0, 1.0)
    position_limits: tuple[float, float] | None = None
    velocity_limit: float | None = None
    effort_margin: float = 0.0
    time_constant: float = 0.001
    command_timeout_cycles: int | None = None
    sigma_effort: float = 0.0
    encoder_counts_per_rev: int | None = None
    heartbeat_timeout_cycles: int | None = None
    rated_effort: float | None = None

    @property
    def safe_effort(self) -> float:
        """Setpoint of the safe state: 0 N m for a joint, the minimum tension for a winch."""
        return 0.0 if self.role == "joint" else self.effort_limits[0]

    @property
    def effort_unit(self) -> str:
        return "N m" if self.role == "joint" else "N"


#: Keys of a ``motor_driver`` table beyond the common ones.
MOTOR_DRIVER_SCHEMA = {
    "role": Field(str, "joint", choices=("joint", "winch"),
                  doc="joint: effort = torque, N m; winch: effort = cable tension, N"),
    "effort_limits": Field("pair", doc="allowed setpoints, N m (joint) or N (winch)"),
    "position_limits": Field("pair", None, doc="allowed measured position, rad"),
    "velocity_limit": Field(float, None, gt=0.0, doc="allowed measured speed magnitude, rad/s"),
    "effort_margin": Field(float, None, ge=0.0, doc="tolerance on the measured effort beyond effort_limits"),
    "heartbeat_hz": Field(float, 10.0, ge=0.0, doc="heartbeat rate, Hz; 0: none"),
    "heartbeat_timeout_cycles": Field(int, None, ge=1,
                                      doc="host cycles without a heartbeat before heartbeat_timeout; default "
                                          "3 heartbeat periods"),
    "time_constant": Field(float, 0.001, ge=0.0, doc="emulator torque/tension loop time constant, s"),
    "command_timeout_cycles": Field(int, None, ge=1,
                                    doc="emulator CommandTimeout fault after this many SYNCs"),
    "sigma_effort": Field(float, 0.0, ge=0.0, doc="emulator noise of the measured effort"),
    "encoder_counts_per_rev": Field(int, None, ge=1, doc="emulator encoder counts per revolution "
                                    "(e.g. 131072 = 2**17); the position is a whole number of counts; "
                                    "cia402 profiles: the unit of position and velocity on the wire"),
    "rated_effort": Field(float, None, gt=0.0, doc="cia402 profiles: rated torque, N m (0x6076), or rated "
                          "tension, N (0x2076); target and actual values are per mille of it"),
}


def finish_motor_driver(values: dict[str, Any], layout: DeviceLayout, key: str,
                        error: ErrorFactory) -> dict[str, Any]:
    """Role-specific effort limits within the frames; the default effort margin."""
    lo, hi = values["effort_limits"]
    role = values["role"]
    if role == "joint" and not lo <= 0.0 <= hi:
        raise error(f"joint effort_limits [{lo}, {hi}] N m exclude zero torque (the safe state)",
                    key=f"{key}.effort_limits", allowed="lower <= 0 <= upper")
    if role == "winch" and lo < 0.0:
        raise error(f"winch effort_limits [{lo}, {hi}] N allow negative tension (a cable cannot push)",
                    key=f"{key}.effort_limits", allowed="0 <= lower < upper")
    out = dict(values)
    if layout.profile == "coarse":
        if values.get("rated_effort") is not None:
            raise error("rated_effort is a key of the cia402 profiles (per-mille torque or tension)",
                        key=f"{key}.rated_effort", allowed='profile = "cia402" or "cia402_winch", or no key')
        s_lo, s_hi = signal_range(layout, "command", "Setpoint")
        e_lo, e_hi = signal_range(layout, "feedback", "Effort")
        feedback = layout["feedback"].codec
        e_res = feedback.signals[feedback.index("Effort")].resolution
    else:
        e_res, (s_lo, s_hi), (e_lo, e_hi) = _finish_cia402(values, layout, key, error)
    if lo < max(s_lo, e_lo) or hi > min(s_hi, e_hi):
        raise error(f"effort_limits [{lo}, {hi}] exceed the frame range", key=f"{key}.effort_limits",
                    allowed=f"within [{max(s_lo, e_lo)}, {min(s_hi, e_hi)}]")
    out.setdefault("effort_margin", 0.05 * max(abs(lo), abs(hi)) + 2 * e_res)
    for name in ("position_limits", "velocity_limit", "command_timeout_cycles", "heartbeat_timeout_cycles",
                 "rated_effort"):
        out.setdefault(name, None)
    return out


def _finish_cia402(values: dict[str, Any], layout: DeviceLayout, key: str,
                   error: ErrorFactory) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """Checks of a CiA 402 profile; (effort resolution, setpoint range, feedback range) in N m or N."""
    from ..cia402 import PROFILES

    profile = layout.profile
    role = PROFILES[profile]
    if values["role"] != role:
        raise error(f"profile {profile!r} is a {role} drive, the table says role = {values['role']!r}",
                    key=f"{key}.role", allowed=f'"{role}" (or another profile)')
    for name, what in (("rated_effort", "the rated torque (N m) or tension (N) the per-mille values refer to"),
                       ("encoder_counts_per_rev", "the counts per revolution of the position on the wire")):
        if values.get(name) is None:
            raise error(f"profile {profile!r} needs {name}: {what}", key=f"{key}.{name}",
                        allowed="a number > 0 (e.g. encoder_counts_per_rev = 131072 = 2**17)")
    rated = values["rated_effort"]
    target = "TargetTension" if role == "winch" else "TargetTorque"
    actual = "TensionActual" if role == "winch" else "TorqueActual"
    per = rated / 1000.0
    s_lo, s_hi = (v * per for v in signal_range(layout, "command", target))
    e_lo, e_hi = (v * per for v in signal_range(layout, "feedback", actual))
    limits = values.get("position_limits")
    if limits is not None:
        step = 2.0 * math.pi / values["encoder_counts_per_rev"]
        p_lo, p_hi = signal_range(layout, "feedback", "PositionActual")
        if limits[0] / step < p_lo or limits[1] / step > p_hi:
            raise error(f"position_limits {list(limits)} rad exceed the int32 position actual value at "
                        f"{values['encoder_counts_per_rev']} counts per revolution",
                        key=f"{key}.position_limits", allowed=f"within [{p_lo * step:g}, {p_hi * step:g}] rad")
    return per, (s_lo, s_hi), (e_lo, e_hi)



@dataclass(frozen=True)
class MotorState:
    """Latest feedback of a motor driver.

    Attributes
    ----------
    role : str
        ``"joint"`` or ``"winch"``.
    position : float
        Joint angle or drum angle, rad.
    velocity : float
        Angular velocity, rad/s.
    effort : float
        Measured joint torque (N m) or cable tension (N).
    enabled, limited, warning, fault : bool
        Status bits of the last feedback.
    fault_bits : FaultBits
        Fault bits (from the FD feedback or the last EMCY).
    error_code : int
        Error code of the last EMCY (0: none / reset).
    nmt_state : int or None
        NMT state from the last heartbeat.
    counter : int or None
        Rolling counter of the last feedback.
    sample_cycle, age_cycles : int
        Host cycle of the last feedback and cycles since then.
    valid : bool
        Feedback received, no timeout, no fault, not stuck.
    """

    role: str
    position: float
    velocity: float
    effort: float
    enabled: bool
    limited: bool
    warning: bool
    fault: bool
    fault_bits: FaultBits
    error_code: int
    nmt_state: int | None
    counter: int | None
    sample_cycle: int
    age_cycles: int
    valid: bool
    statusword: int | None = None

    @property
    def torque(self) -> float:
        """Measured joint torque, N m (``effort`` of a joint driver)."""
        return self.effort

    @property
    def tension(self) -> float:
        """Measured cable tension, N (``effort`` of a winch driver)."""
        return self.effort

    def as_dict(self, prefix: str = "") -> dict[str, float]:
        return {f"{prefix}position": self.position, f"{prefix}velocity": self.velocity,
                f"{prefix}effort": self.effort, f"{prefix}fault": float(self.fault),
                f"{prefix}valid": float(self.valid)}


class MotorDriver(Device):
    """Host-side motor driver: range-checked commands, decoded and checked feedback.

    Commands are torques in N m (role ``joint``, CiA 402 cyclic synchronous
    torque mode) or tensions in N (role ``winch``, manufacturer-specific
    cyclic synchronous tension mode).  :meth:`check_command` raises
    :class:`HalRangeError` for a value outside ``effort_limits`` (or not
    finite); :meth:`command_message` builds the frame only for checked values.

    Feedback checks: ``Fault`` bit or an EMCY error code -> ``fault_bits``;
    position, speed or effort outside the configured limits -> ``out_of_range``;
    heartbeat not operational while active -> ``nmt_state``.

    Parameters
    ----------
    config : MotorDriverConfig or mapping
        Device table (see :mod:`hal.devices.config`).
    fd : bool
        CAN FD layout (only used when ``config`` is a mapping).
    """

    config: MotorDriverConfig
    device_type = "motor_driver"
    #: State interfaces (rad, rad/s, N m or N; valid and fault 0/1; host cycle of the last feedback).
    state_interfaces = ("position", "velocity", "effort", "valid", "fault", "sample_cycle")

    @classmethod
    def value_getter(cls, name: str) -> Callable[[Any], float]:
        """As :meth:`Device.value_getter`; position, velocity and effort without making the state."""
        if name == "position":
            return lambda d: float(d._position)
        if name == "velocity":
            return lambda d: float(d._velocity)
        if name == "effort":
            return lambda d: float(d._effort)
        return super().value_getter(name)
    #: The effort setpoint (N m for a joint, N for a winch), sent by :meth:`HardwareInterface.write`.
    command_interfaces = ("command",)

    def __init__(self, config: MotorDriverConfig | Mapping[str, Any], fd: bool = False) -> None:
        super().__init__(self.own_config(config, fd))
        config = self.config  # a mapping was parsed by own_config
        self.role = config.role
        self.mode = Mode.CYCLIC_SYNC_TORQUE if config.role == "joint" else Mode.CYCLIC_SYNC_TENSION
        cmd = self.layout["command"]
        self._cmd_codec = cmd.codec
        self.command_id = cmd.can_id(self.node_id)
        self._cmd_modulus = cmd.counter_modulus or 256
        self._cmd_counter = 0
        self._is_fd = cmd.codec.is_fd
        self._init_feedback()
        self.command = config.safe_effort
        self._fault_reset_pending = False
        self._grace_until = 0
        #: Host cycles without a heartbeat before ``heartbeat_timeout`` (None: not checked).
        self.heartbeat_timeout_cycles: int | None = config.heartbeat_timeout_cycles
        self._cmd_resolution = 2 * self.effort_resolution
        self._cmd_changes = 0
        self._changes_mark = 0
        self._last_sent = None
        self._reset_state()

    def _init_feedback(self) -> None:
        """Signal indices of the feedback frame (a profile with other frames overrides this)."""
        fb = self.layout["feedback"].codec
        self._fb_index = tuple(fb.index(n) for n in ("Position", "Velocity", "Effort", "Counter", "Enabled",
                                                     "Limited", "Warning", "Fault"))
        self._fb_fault_bits = fb.index("FaultBits") if "FaultBits" in fb.value_names else None

    @property
    def effort_resolution(self) -> float:
        """One count of the measured effort, N m or N."""
        fb = self.layout["feedback"].codec
        return fb.signals[fb.index("Effort")].resolution

    # --------------------------------------------------------------- commands
    @property
    def safe_effort(self) -> float:
        """Setpoint of the safe state: 0 N m (joint) or the minimum tension (winch)."""
        return self.config.safe_effort

    def check_command(self, value: Any) -> float:
        """Validate a setpoint against ``effort_limits``; return it as float.

        Raises
        ------
        HalRangeError
            Not a finite number or outside the limits (nothing is sent).
        """
        lo, hi = self.config.effort_limits
        unit = self.config.effort_unit
        what = "torque" if self.role == "joint" else "tension"
        if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
            raise HalRangeError(f"{what} command {value!r} is not a number", device=self.name,
                                can_id=self.command_id, signal="Setpoint", allowed=f"[{lo:g}, {hi:g}] {unit}")
        v = float(value)
        if not (math.isfinite(v) and lo <= v <= hi):
            raise HalRangeError(f"{what} command {v:g} {unit} out of range", device=self.name,
                                can_id=self.command_id, signal="Setpoint", allowed=f"[{lo:g}, {hi:g}] {unit}")
        return v

    def command_message(self, effort: float, *, enable: bool = True) -> can.Message:
        """Command frame for ``effort`` (checked against the limits; advances the rolling counter).

        ``enable=False`` builds the output-off command (mode 0, Enable 0, setpoint 0).
        """
        if enable:
            lo, hi = self.config.effort_limits
            # a finite float within the limits is what check_command returns unchanged; anything else
            # (an int, a numpy scalar, out of range, NaN, inf) takes the full check
            if type(effort) is not float or not (lo <= effort <= hi and math.isfinite(effort)):
                effort = self.check_command(effort)
            if self._last_sent is None or abs(effort - self._last_sent) > self._cmd_resolution:
                self._cmd_changes += 1
                self._last_sent = effort
        mode = int(self.mode) if enable else int(Mode.NO_MODE)
        reset = 1 if self._fault_reset_pending else 0
        self._fault_reset_pending = False
        data = self._cmd_codec.encode((effort if enable else 0.0, mode, 1 if enable else 0, reset,
                                       self._cmd_counter), self.command_id)
        self._cmd_counter = (self._cmd_counter + 1) % self._cmd_modulus
        return can.Message(arbitration_id=self.command_id, data=data, is_extended_id=False,
                           is_fd=self._is_fd, bitrate_switch=self._is_fd, check=False)

    def request_fault_reset(self) -> None:
        """Set FaultReset in the next command frame (clears the driver's latched faults)."""
        self._fault_reset_pending = True

    # --------------------------------------------------------------- feedback
    def reset(self, cycle: int = 0) -> None:
        super().reset(cycle)
        self._grace_until = cycle + self.config.timeout_cycles
        self._last_heartbeat = cycle

    def _frozen_suspicious(self) -> bool:
        # a drive at rest under a constant command may repeat its feedback, and a drive answers a new
        # command a cycle or two late: only identical samples while the command changed (by more than
        # 2 LSB of the effort) in at least half of stuck_cycles cycles mean a frozen encoder or frame
        needed = max(2, (self.config.stuck_cycles or 0) // 2)
        return self._cmd_changes - self._changes_mark >= needed

    def _reset_state(self) -> None:
        self._position = 0.0
        self._velocity = 0.0
        self._effort = 0.0
        self._flags = (False, False, False, False)
        self._fault_bits = FaultBits(0)
        self._error_code = 0
        self._nmt: int | None = None
        self._counter: int | None = None
        self._sample_cycle = -1
        self._cycle = -1
        self._last_heartbeat = 0

    def _on_frame(self, role: str, values: tuple, cycle: int, can_id: int) -> None:
        if role == "feedback":
            ip, iv, ie, ic, ien, ilim, iw, ifa = self._fb_index
            pos, vel, eff = values[ip], values[iv], values[ie]
            if (pos, vel, eff) != (self._position, self._velocity, self._effort):
                self._changes_mark = self._cmd_changes
            self._position, self._velocity, self._effort = pos, vel, eff
            fault = bool(values[ifa])
            self._flags = (bool(values[ien]), bool(values[ilim]), bool(values[iw]), fault)
            self._counter = values[ic]
            self._sample_cycle = cycle
            if self._fb_fault_bits is not None:
                self._fault_bits = FaultBits(values[self._fb_fault_bits])
            if fault or "fault" in self._active_conditions:
                names = ", ".join(self._fault_bits.names()) or "see EMCY"
                self._condition(cycle, "fault", fault, "fault_bits", f"driver reports Fault ({names})",
                                can_id)
            cfg = self.config
            problems = []
            limits = cfg.position_limits
            if limits is not None and not limits[0] <= pos <= limits[1]:
                problems.append(f"position {pos:g} rad outside [{cfg.position_limits[0]:g}, "
                                f"{cfg.position_limits[1]:g}]")
            if cfg.velocity_limit is not None and abs(vel) > cfg.velocity_limit:
                problems.append(f"speed {abs(vel):g} rad/s above {cfg.velocity_limit:g}")
            lo, hi = cfg.effort_limits
            if not lo - cfg.effort_margin <= eff <= hi + cfg.effort_margin:
                problems.append(f"effort {eff:g} {cfg.effort_unit} outside [{lo:g}, {hi:g}] "
                                f"+/- {cfg.effort_margin:g}")
            if problems or "range" in self._active_conditions:
                self._condition(cycle, "range", bool(problems), "out_of_range", "; ".join(problems), can_id)
        elif role == "emergency":
            code, register, bits = values
            self._error_code = code
            self._fault_bits = FaultBits(bits)
            if code:
                names = ", ".join(FaultBits(bits).names()) or "none"
                self._event(cycle, "fault_bits", f"EMCY error code 0x{code:04X}, register 0x{register:02X}, "
                                                 f"faults {names}", can_id)
        elif role == "heartbeat":
            state = values[0]
            self._nmt = state
            self._last_heartbeat = cycle
            if "heartbeat" in self._active_conditions:
                self._condition(cycle, "heartbeat", False, "heartbeat_timeout", "", can_id)
            bad = state != NMTState.OPERATIONAL and cycle >= self._grace_until
            label = NMTState(state).name if state in NMTState._value2member_map_ else str(state)
            self._condition(cycle, "nmt", bad, "nmt_state",
                            f"heartbeat reports NMT state {label} while active", can_id)

    def _check_cycle(self, cycle: int) -> None:
        self._cycle = cycle
        limit = self.heartbeat_timeout_cycles
        if limit is not None and cycle - self._last_heartbeat >= limit and "heartbeat" not in self._active_conditions:
            hb = self.layout.frames.get("heartbeat")
            self._condition(cycle, "heartbeat", True, "heartbeat_timeout",
                            f"no heartbeat for {cycle - self._last_heartbeat} cycles (limit {limit})",
                            hb.can_id(self.node_id) if hb is not None else None)

    @property
    def state(self) -> MotorState:
        """Latest feedback (:class:`MotorState`)."""
        enabled, limited, warning, fault = self._flags
        received = self._sample_cycle >= 0
        # a new frozen MotorState, its fields set at once (what MotorState(...) sets, without the 15
        # object.__setattr__ calls of a frozen dataclass's __init__; tests/test_hal_fastpath.py)
        state = _new_object(MotorState)
        state.__dict__.update(
            role=self.role, position=self._position, velocity=self._velocity, effort=self._effort,
            enabled=enabled, limited=limited, warning=warning, fault=fault, fault_bits=self._fault_bits,
            error_code=self._error_code, nmt_state=self._nmt, counter=self._counter,
            sample_cycle=self._sample_cycle,
            age_cycles=(self._cycle - self._sample_cycle) if received else -1,
            valid=received and not fault and not self.timed_out and not self.stuck,
            statusword=None,
        )
        return state
