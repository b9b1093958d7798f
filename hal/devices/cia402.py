"""Host-side CiA 402 drive (profiles ``cia402`` and ``cia402_winch``) and its configure step.

The cyclic path is hand-written like the coarse driver's: one RPDO per cycle (controlword,
target torque or tension in per mille of the rated value, E2E counter and CRC) and the
TPDOs (classic: two per cycle; FD: one) decoded into rad, rad/s and N m or N.

Before the first cycle a real CiA 402 drive must be configured; :func:`configure_drives`
does that by SDO through the ``canopen`` package with the profile's EDS (``hal/eds``):
it checks the device type, the supported modes and the encoder resolution, writes the
mode of operation (0x6060), the rated value and the limits, the PDO mappings
(CiA 301 procedure: disable, clear, map, count, enable), starts the node (NMT) and brings
it through the power state machine (shutdown, switch on, enable operation) with
controlword 0x6040, checking statusword 0x6041 after each step.
:meth:`~hal.devices.HardwareInterface.activate` runs it for every driver that has a
``configure_step``.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import can

from ..cia402 import (
    DEVICE_TYPE_SERVO,
    PROFILES,
    Controlword,
    DriveState,
    Statusword,
    drive_state,
    eds_path,
    mapping_entry,
    next_controlword,
    pdo_mappings,
)
from ..errors import HalConfigError, HalStateError, HalTimeoutError
from ..protocol import Mode
from .motor_driver import MotorDriver, MotorDriverConfig, MotorState

__all__ = ["Cia402Drive", "configure_drives", "SDO_TIMEOUT"]

_INTERNAL_LIMIT, _WARNING, _FAULT = (int(Statusword.INTERNAL_LIMIT), int(Statusword.WARNING),
                                     int(Statusword.FAULT))
#: Seconds to wait for an SDO answer (canopen's default is 0.3 s; a loaded machine needs more).
SDO_TIMEOUT = 1.0
_TWO_PI = 2.0 * math.pi


class Cia402Drive(MotorDriver):
    """Host driver of a CiA 402 joint drive (``cia402``) or cable-winch drive (``cia402_winch``).

    State interfaces as :class:`~hal.devices.MotorDriver`: position in rad (increments
    times ``2 pi / encoder_counts_per_rev``), velocity in rad/s, effort in N m or N (per
    mille times ``rated_effort / 1000``).  The controlword of each cycle follows the state
    the last statusword reported (a CiA 402 master: shutdown, switch on, enable operation;
    a fault reset is bit 7 for one frame); a drive that is not *operation enabled* while
    active is a ``drive_state`` event.
    """

    config: MotorDriverConfig

    def _init_feedback(self) -> None:
        cfg = self.config
        self.profile = cfg.profile
        winch = PROFILES[self.profile] == "winch"
        self._per = float(cfg.rated_effort) / 1000.0           # N m or N per per-mille count
        self._count = _TWO_PI / int(cfg.encoder_counts_per_rev)  # rad per increment
        actual = "TensionActual" if winch else "TorqueActual"
        fb = self.layout["feedback"].codec
        self._fd_layout = "feedback2" not in self.layout.frames
        if self._fd_layout:
            self._i_fb = tuple(fb.index(n) for n in ("PositionActual", "VelocityActual", actual, "Statusword",
                                                     "ErrorCode", "Counter"))
        else:
            fb2 = self.layout["feedback2"].codec
            self._i_fb = tuple(fb.index(n) for n in ("PositionActual", actual, "Counter"))
            self._i_fb2 = tuple(fb2.index(n) for n in ("VelocityActual", "Statusword", "Counter"))
        # the coarse handler's view: (pos, vel, eff, counter, enabled, limited, warning, fault)
        self._fb_index = (0, 1, 2, 3, 4, 5, 6, 7)
        self._fb_fault_bits = None
        #: state of the CiA 402 power state machine as last reported (or set by the configure step)
        self.drive_state = DriveState.SWITCH_ON_DISABLED
        self._statusword: int | None = None

    @staticmethod
    def quantisation_step(config: MotorDriverConfig, quantity: str) -> float | None:
        """One step on the wire of state interface ``quantity``: an encoder count (rad, rad/s)
        or one per mille of the rated value (N m, N); None for the others."""
        count = _TWO_PI / int(config.encoder_counts_per_rev)  # type: ignore[arg-type]
        return {"position": count, "velocity": count,
                "effort": float(config.rated_effort) / 1000.0}.get(quantity)  # type: ignore[arg-type]

    @property
    def effort_resolution(self) -> float:
        """One per-mille count of the rated torque or tension."""
        return float(self.config.rated_effort) / 1000.0

    @property
    def configure_step(self) -> Callable[..., Any]:
        """The SDO/NMT configure step this driver needs before cycle 0 (:func:`configure_drives`)."""
        return configure_drives

    # --------------------------------------------------------------- commands
    def controlword(self, enable: bool = True) -> int:
        """Controlword of the next RPDO (moves the drive towards operation enabled)."""
        if self._fault_reset_pending:
            self._fault_reset_pending = False
            return int(Controlword.FAULT_RESET)
        return next_controlword(self.drive_state, enable)

    def command_message(self, effort: float, *, enable: bool = True) -> can.Message:
        """RPDO1 for ``effort`` (checked against the limits; advances the rolling counter).

        ``enable=False`` builds the output-off command (disable operation, target 0).
        """
        if enable:
            effort = self.check_command(effort)
            if self._last_sent is None or abs(effort - self._last_sent) > self._cmd_resolution:
                self._cmd_changes += 1
                self._last_sent = effort
        word = self.controlword(enable)
        data = self._cmd_codec.encode((word, (effort / self._per) if enable else 0.0, self._cmd_counter),
                                      self.command_id)
        self._cmd_counter = (self._cmd_counter + 1) % self._cmd_modulus
        return can.Message(arbitration_id=self.command_id, data=data, is_extended_id=False,
                           is_fd=self._is_fd, bitrate_switch=self._is_fd, check=False)

    # --------------------------------------------------------------- feedback
    def _reset_state(self) -> None:
        super()._reset_state()
        self._statusword = None
        self._position_raw = self._velocity_raw = self._effort_raw = 0

    def _on_frame(self, role: str, values: tuple, cycle: int, can_id: int) -> None:
        if role == "feedback":
            if self._fd_layout:
                ip, iv, ie, isw, ierr, ic = self._i_fb
                self._velocity_raw = values[iv]
                self._status_update(values[isw], cycle, can_id)
                if values[ierr]:
                    self._error_code = values[ierr]
            else:
                ip, ie, ic = self._i_fb
            self._position_raw, self._effort_raw = values[ip], values[ie]
            counter = values[ic]
        elif role == "feedback2":
            iv, isw, ic = self._i_fb2
            self._velocity_raw = values[iv]
            self._status_update(values[isw], cycle, can_id)
            counter = values[ic]
        else:
            super()._on_frame(role, values, cycle, can_id)
            return
        sw = self._statusword or 0
        enabled = self.drive_state is DriveState.OPERATION_ENABLED
        coarse = (self._position_raw * self._count, self._velocity_raw * self._count, self._effort_raw * self._per,
                  counter, int(enabled), int(bool(sw & _INTERNAL_LIMIT)), int(bool(sw & _WARNING)),
                  int(bool(sw & _FAULT)))
        super()._on_frame("feedback", coarse, cycle, can_id)

    def _status_update(self, statusword: int, cycle: int, can_id: int) -> None:
        if statusword == self._statusword and self.drive_state is DriveState.OPERATION_ENABLED:
            return      # the common case: still operation enabled, nothing to report
        self._statusword = statusword
        state = drive_state(statusword)
        self.drive_state = state
        bad = state not in (DriveState.OPERATION_ENABLED, DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE) \
            and cycle >= self._grace_until
        if bad or "drive_state" in self._active_conditions:
            self._condition(cycle, "drive_state", bad, "drive_state",
                            f"CiA 402 drive in state '{state.value}' (statusword 0x{statusword:04X}), not "
                            f"'operation enabled': it rejects the commands (configure step not run, or "
                            f"disabled by the drive)", can_id)

    @property
    def state(self) -> MotorState:
        """Latest feedback (:class:`MotorState` with the statusword); valid only when operation enabled."""
        st = super().state
        enabled = self.drive_state == DriveState.OPERATION_ENABLED
        return MotorState(**{**st.__dict__, "valid": st.valid and enabled, "statusword": self._statusword})


# --------------------------------------------------------------------------- configure
class _PumpedBus(can.Listener):
    """The bus as canopen sees it: every frame sent lets in-process devices answer at once.

    With ``poll`` (lockstep: the emulators' poll) the answers are read back synchronously
    and fed to the canopen network; without it a python-can Notifier does that in real time.
    """

    def __init__(self, bus: can.BusABC, poll: Callable[[], Any] | None, notify: Callable[[can.Message], None],
                 log: Callable[[can.Message], None] | None) -> None:
        self._bus, self._poll, self._notify, self._log = bus, poll, notify, log
        self.sent = 0
        self.received = 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._bus.send(msg)
        self.sent += 1
        if self._log is not None:
            msg.is_rx = False
            self._log(msg)
        if self._poll is not None:
            self._poll()
            while True:
                answer = self._bus.recv(timeout=0.0)
                if answer is None:
                    break
                self.on_message_received(answer)

    def on_message_received(self, msg: can.Message) -> None:
        self.received += 1
        if self._log is not None:
            self._log(msg)
        if not (msg.is_error_frame or msg.is_remote_frame):
            self._notify(msg)


def _abort_text(code: int) -> str:
    try:
        from canopen.sdo.exceptions import SdoAbortedError
        return str(SdoAbortedError(code))
    except Exception:  # noqa: BLE001 - only the message text
        return f"abort code 0x{code:08X}"


def configure_drives(bus: can.BusABC, drivers: Sequence[Cia402Drive], *, poll: Callable[[], Any] | None = None,
                     log: Callable[[can.Message], None] | None = None, fd: bool = False,
                     rate_hz: float = 1000.0, timeout: float = SDO_TIMEOUT) -> dict[str, DriveState]:
    """Configure CiA 402 drives by SDO and NMT and enable them (see the module docstring).

    Parameters
    ----------
    bus : can.BusABC
        The host's bus (nothing else may read it meanwhile).
    drivers : sequence of Cia402Drive
        The drives to configure, in order.
    poll : callable, optional
        Lets in-process emulators answer (lockstep); None: they answer on their own (real time).
    log : callable, optional
        Receives every frame sent and received (the CAN log).
    fd : bool
        CAN FD layouts (one TPDO instead of two).
    rate_hz : float
        Control rate (the event timer of a periodic TPDO).
    timeout : float
        SDO response timeout, s.

    Returns
    -------
    dict
        Drive name -> final state (operation enabled).

    Raises
    ------
    HalConfigError
        The drive aborts an SDO (the message names device, object and abort code), is no
        CiA 402 servo drive, lacks the mode, or reports another encoder resolution.
    HalTimeoutError
        No SDO answer within ``timeout``.
    HalStateError
        The drive does not reach *operation enabled*.
    """
    try:
        import canopen
        from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError
    except ImportError as exc:   # pragma: no cover - a declared dependency
        raise HalConfigError("the cia402 profiles need the canopen package", allowed="pip install canopen") from exc
    network = canopen.Network()
    pumped = _PumpedBus(bus, poll, lambda m: network.notify(m.arbitration_id, m.data, m.timestamp), log)
    network.bus = pumped
    notifier = can.Notifier(bus, [pumped], timeout=0.01) if poll is None else None
    states: dict[str, DriveState] = {}
    try:
        for drv in drivers:
            node = canopen.RemoteNode(drv.node_id, str(eds_path(drv.profile)))
            network.add_node(node)
            node.sdo.RESPONSE_TIMEOUT = timeout
            step = "?"
            try:
                for name in _configure_one(node, drv, fd, rate_hz):
                    step = name
            except SdoAbortedError as exc:
                raise HalConfigError(f"drive refused the configure step at {step}: SDO abort "
                                     f"{_abort_text(exc.code)}", device=drv.name, can_id=0x600 + drv.node_id,
                                     allowed="values the drive's object dictionary accepts") from None
            except SdoCommunicationError as exc:
                hint = "" if poll is not None else " (emulators in this process: activate(poll=emulators.poll))"
                raise HalTimeoutError(f"no SDO answer from node {drv.node_id} at {step}: {exc}", device=drv.name,
                                      can_id=0x600 + drv.node_id,
                                      allowed=f"an answer within {timeout:g} s{hint}") from None
            states[drv.name] = drv.drive_state
    finally:
        if notifier is not None:
            notifier.stop(timeout=1.0)
    return states


def _configure_one(node: Any, drv: Cia402Drive, fd: bool, rate_hz: float) -> Any:
    """The configure step of one drive as a generator (each ``yield`` names the next SDO)."""
    cfg = drv.config
    sdo = node.sdo
    winch = PROFILES[drv.profile] == "winch"
    yield "0x1000 device type"
    dtype = sdo[0x1000].raw
    if dtype & 0xFFFF != DEVICE_TYPE_SERVO & 0xFFFF:
        raise HalConfigError(f"node {drv.node_id} reports device type 0x{dtype:08X}, not a CiA 402 drive",
                             device=drv.name, allowed=f"0x{DEVICE_TYPE_SERVO:08X}")
    mode = int(Mode.CYCLIC_SYNC_TENSION if winch else Mode.CYCLIC_SYNC_TORQUE)
    yield "0x6502 supported drive modes"
    supported = sdo[0x6502].raw
    needed = 0x00010000 if winch else 0x00000200      # manufacturer bit 16 (tension) / bit 9 (CST)
    if not supported & needed:
        raise HalConfigError(f"node {drv.node_id} does not support mode {mode} (0x6502 = 0x{supported:08X})",
                             device=drv.name, allowed=f"a drive with bit 0x{needed:08X}")
    yield "0x608F position encoder resolution"
    increments, revolutions = sdo[0x608F][1].raw, sdo[0x608F][2].raw
    cpr = cfg.encoder_counts_per_rev
    if revolutions <= 0 or increments != cpr * revolutions:
        raise HalConfigError(f"node {drv.node_id} has {increments} increments per {revolutions} revolution(s); "
                             f"the config says encoder_counts_per_rev = {cpr}",
                             key=f"devices.{drv.name}.encoder_counts_per_rev", device=drv.name,
                             allowed=f"{increments // max(revolutions, 1)}")
    yield "0x6060 modes of operation"
    sdo[0x6060].raw = mode
    rated = float(cfg.rated_effort)
    lo, hi = cfg.effort_limits
    per_mille = lambda v: int(round(abs(v) / rated * 1000.0))  # noqa: E731
    if winch:
        for index, value, what in ((0x2076, int(round(rated * 1000.0)), "rated tension"),
                                   (0x2072, per_mille(hi), "max tension"), (0x2073, per_mille(lo), "min tension")):
            yield f"0x{index:04X} {what}"
            sdo[index].raw = value
    else:
        for index, value, what in ((0x6076, int(round(rated * 1000.0)), "motor rated torque"),
                                   (0x6072, max(per_mille(lo), per_mille(hi)), "max torque"),
                                   (0x60E0, per_mille(hi), "positive torque limit"),
                                   (0x60E1, per_mille(lo), "negative torque limit")):
            yield f"0x{index:04X} {what}"
            sdo[index].raw = value
    if cfg.position_limits is not None:
        step = _TWO_PI / cpr
        yield "0x607D software position limit"
        sdo[0x607D][1].raw = math.floor(cfg.position_limits[0] / step)
        sdo[0x607D][2].raw = math.ceil(cfg.position_limits[1] / step)
    periodic = cfg.transmission == "periodic"
    for pdo in pdo_mappings(drv.profile, fd):
        cob = pdo.base_id + drv.node_id
        tx = pdo.comm_index >= 0x1800
        yield f"0x{pdo.comm_index:04X} disable"
        sdo[pdo.comm_index][1].raw = cob | 0x80000000
        yield f"0x{pdo.comm_index:04X} transmission type"
        sdo[pdo.comm_index][2].raw = 254 if (tx and periodic) else 1
        if tx and periodic:
            sdo[pdo.comm_index][5].raw = max(1, int(round(1000.0 / float(cfg.rate_hz))))  # event timer, ms
        yield f"0x{pdo.map_index:04X} mapping"
        sdo[pdo.map_index][0].raw = 0
        for sub, (_signal, index, subindex, bits) in enumerate(pdo.objects, start=1):
            sdo[pdo.map_index][sub].raw = mapping_entry(index, subindex, bits)
        sdo[pdo.map_index][0].raw = len(pdo.objects)
        yield f"0x{pdo.comm_index:04X} enable"
        sdo[pdo.comm_index][1].raw = cob
    yield "NMT start"
    node.nmt.send_command(0x01)
    for _ in range(6):
        yield "0x6041 statusword"
        state = drive_state(sdo[0x6041].raw)
        drv.drive_state = state
        if state == DriveState.OPERATION_ENABLED:
            break
        if state == DriveState.FAULT:
            yield "0x6040 controlword (fault reset)"
            sdo[0x6040].raw = 0
            sdo[0x6040].raw = int(Controlword.FAULT_RESET)
            continue
        yield f"0x6040 controlword (from '{state.value}')"
        sdo[0x6040].raw = next_controlword(state)
    else:
        raise HalStateError(f"drive did not reach 'operation enabled' (state '{drv.drive_state.value}')",
                            device=drv.name, allowed="shutdown -> switch on -> enable operation")
    yield "0x6061 modes of operation display"
    shown = sdo[0x6061].raw
    if shown != mode:
        raise HalStateError(f"drive shows mode {shown} after the configure step", device=drv.name,
                            allowed=str(mode))
