"""Emulator of a CiA 402 drive (profiles ``cia402`` and ``cia402_winch``).

It answers as the drive would:

* **SDO** (0x600 + n -> 0x580 + n, expedited and segmented) through a ``canopen``
  :class:`canopen.LocalNode` on the profile's EDS.  Writes are checked: read-only
  objects, unknown objects and wrong lengths are aborted by canopen; a mode other than the
  profile's (0x6060), a value outside an object's limits, a PDO mapping that is not the
  drive's (or maps an object that cannot be mapped, or exceeds the frame), or a change of
  a PDO while it is enabled are aborted here (CiA 301 abort codes, :data:`hal.cia402.SDO_ABORT`).
  The rated value and the torque/tension limits written by SDO are the ones the drive uses.
* **NMT** as every hal emulator (pre-operational nodes send no PDO and ignore RPDOs).
* **The power state machine**: controlword 0x6040 by SDO or in the RPDO (CiA 402
  transitions; a fault reset is the rising edge of bit 7), statusword 0x6041.
* **Cyclic commands only when enabled**: an RPDO that carries a non-zero target while the
  drive is not *operation enabled* (or while NMT pre-operational) is rejected: the output
  stays off, the statusword's warning bit is set, and :attr:`rejected_commands` and
  :attr:`last_rejection` say why.

The cyclic path (TPDOs on SYNC, RPDO decoding) is hand-written for speed, with the layout
of the profile's DBC; the emulator enables a PDO only if the mapping written by SDO is
that layout.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import can
import numpy as np

from ..cia402 import (
    PROFILES,
    SDO_ABORT,
    STATE_BITS,
    DriveState,
    Statusword,
    mapping_entry,
    pdo_mappings,
    transition,
    eds_path,
)
from ..devices.motor_driver import MotorDriverConfig
from ..errors import HalConfigError
from ..faults import DeviceFaults, FaultInjector
from ..protocol import FrameDef, NMTState
from .motor_driver import MotorDriverEmulator, PlantState

__all__ = ["Cia402DriveEmulator"]

_SDO_RX = 0x600
_ENERGISED = (DriveState.READY_TO_SWITCH_ON, DriveState.SWITCHED_ON, DriveState.OPERATION_ENABLED,
              DriveState.QUICK_STOP_ACTIVE)
#: statusword per state: the state coding, remote (bit 9), voltage enabled (bit 4) when energised
_STATE_WORD = {state: bits | 0x0200 | (int(Statusword.VOLTAGE_ENABLED) if state in _ENERGISED else 0)
               for state, bits in STATE_BITS.items()}
_WARNING, _INTERNAL_LIMIT = int(Statusword.WARNING), int(Statusword.INTERNAL_LIMIT)


class _EmulatorNetwork:
    """What canopen's LocalNode sends with: the emulator's own transmit path."""

    def __init__(self, emulator: "Cia402DriveEmulator") -> None:
        self._emulator = emulator

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self._emulator._send(can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False,
                                         is_remote_frame=remote, check=False))

    def subscribe(self, can_id: int, callback: Any) -> None:   # the emulator dispatches itself
        return None

    def unsubscribe(self, can_id: int, callback: Any = None) -> None:
        return None

    def send_periodic(self, *args: Any, **kwargs: Any) -> None:   # heartbeats are the emulator's own
        return None


class Cia402DriveEmulator(MotorDriverEmulator):
    """A CiA 402 drive on the bus: SDO server, NMT, power state machine, cyclic PDOs.

    Parameters as :class:`~hal.emulators.MotorDriverEmulator`.

    Attributes
    ----------
    drive_state : DriveState
        State of the power state machine (starts in *switch on disabled*).
    mode_of_operation : int
        Object 0x6060 (0 until the host writes it).
    rejected_commands : int
        Cyclic commands refused (drive not enabled, NMT not operational, RPDO disabled).
    last_rejection : str
        Why the last one was refused.
    sdo_aborts : int
        SDO requests answered with an abort.
    """

    def __init__(self, bus: can.BusABC | Mapping[str, Any], config: MotorDriverConfig | Mapping[str, Any],
                 plant_state: PlantState | None = None, *, fd: bool | None = None,
                 faults: DeviceFaults | FaultInjector | None = None,
                 rng: np.random.Generator | int | None = None,
                 autostart: bool = False) -> None:
        super().__init__(bus, config, plant_state, fd=fd, faults=faults, rng=rng, autostart=autostart)
        cfg = self.config
        if cfg.profile not in PROFILES:
            raise HalConfigError(f"Cia402DriveEmulator needs a cia402 profile, not {cfg.profile!r}",
                                 device=self.name, allowed=", ".join(PROFILES))
        import canopen

        self.profile = cfg.profile
        self._winch = PROFILES[self.profile] == "winch"
        self._fd_layout = "feedback2" not in self.layout.frames
        self._cpr = int(cfg.encoder_counts_per_rev)
        self._count = 2.0 * math.pi / self._cpr
        self.rated = float(cfg.rated_effort)
        lo, hi = cfg.effort_limits
        #: effort limits the drive applies (N m or N), from the config until the host writes them by SDO
        self.limits = [lo, hi]
        self.drive_state = DriveState.SWITCH_ON_DISABLED
        self.mode_of_operation = 0
        self.controlword = 0
        self.rejected_commands = 0
        self.last_rejection = ""
        self.sdo_aborts = 0
        self._rx_sdo = _SDO_RX + self.node_id
        # the PDOs: expected mapping per communication object, the mapping as written, enabled flags
        self._pdos = {m.comm_index: m for m in pdo_mappings(self.profile, self.layout.fd)}
        self._map_of = {m.map_index: m.comm_index for m in self._pdos.values()}
        self._written = {m.map_index: [mapping_entry(i, s, b) for _, i, s, b in m.objects]
                         for m in self._pdos.values()}
        self._enabled_pdo = {c: True for c in self._pdos}   # the drive's stored parameters: the profile's PDOs
        self._frames = {role: self.layout[role] for role in ("feedback", "feedback2") if role in self.layout.frames}
        fb = self.layout["feedback"].codec
        self._raw_ranges = {n: (fb.signals[fb.index(n)].raw_min, fb.signals[fb.index(n)].raw_max)
                            for n in ("PositionActual", "TensionActual" if self._winch else "TorqueActual")}
        vel = self.layout["feedback" if self._fd_layout else "feedback2"].codec
        self._raw_ranges["VelocityActual"] = (vel.signals[vel.index("VelocityActual")].raw_min,
                                              vel.signals[vel.index("VelocityActual")].raw_max)
        self.node = canopen.LocalNode(self.node_id, str(eds_path(self.profile)))
        self.node._write_callbacks.clear()       # no canopen heartbeat thread (0x1017): the emulator sends its own
        self.node.add_read_callback(self._sdo_read)
        self.node.add_write_callback(self._sdo_write)
        net = _EmulatorNetwork(self)
        self.node.network = self.node.sdo.network = net
        for m in self._pdos.values():
            store = self.node.data_store.setdefault(m.map_index, {})
            for sub, entry in enumerate(self._written[m.map_index], start=1):
                store[sub] = entry.to_bytes(4, "little")
            store[0] = bytes((len(m.objects),))

    # ---------------------------------------------------------------- frames in
    @property
    def rx_ids(self) -> tuple[int, ...]:
        """The RPDO and the SDO request id (0x600 + node id)."""
        return (*super().rx_ids, self._rx_sdo)

    def handle_message(self, msg: can.Message) -> None:
        if msg.arbitration_id == self._rx_sdo and not msg.is_remote_frame and not msg.is_error_frame:
            self.rx_frames += 1
            self.node.sdo.on_request(msg.arbitration_id, msg.data, msg.timestamp)
            return
        super().handle_message(msg)

    def _send(self, msg: can.Message) -> None:
        if msg.arbitration_id == 0x580 + self.node_id and msg.data and msg.data[0] == 0x80:
            self.sdo_aborts += 1     # an SDO abort transfer (command specifier 4)
        super()._send(msg)

    # ------------------------------------------------------------------- SDO
    def _sdo_read(self, index: int, subindex: int, od: Any) -> int | None:
        if index == 0x6041:
            return self.statusword()
        if index == 0x6040:
            return self.controlword
        if index in (0x6060, 0x6061):
            return self.mode_of_operation
        if index == 0x608F:
            return self._cpr if subindex == 1 else (1 if subindex == 2 else None)
        if index == 0x603F:
            return self._emergency_values(self.latched_faults)[0]
        if index == 0x1001:
            return self._emergency_values(self.latched_faults)[1]
        if index in (0x6064, 0x606C, 0x6077, 0x2077):
            pos, vel, eff = self._last_feedback or (0.0, 0.0, 0.0)
            return {0x6064: round(pos / self._count), 0x606C: round(vel / self._count)}.get(
                index, round(eff / self.rated * 1000.0))
        return None

    def _sdo_write(self, index: int, subindex: int, od: Any, data: bytes) -> None:
        from canopen.sdo.exceptions import SdoAbortedError

        value = od.decode_raw(data)
        if od.min is not None and value < od.min:
            raise SdoAbortedError(SDO_ABORT["value_low"])
        if od.max is not None and value > od.max:
            raise SdoAbortedError(SDO_ABORT["value_high"])
        if index == 0x6060:
            if value != int(self.mode_expected):
                raise SdoAbortedError(SDO_ABORT["value_range"])
            if self.drive_state == DriveState.OPERATION_ENABLED and value != self.mode_of_operation:
                raise SdoAbortedError(SDO_ABORT["state"])
            self.mode_of_operation = value
        elif index == 0x6040:
            self._apply_controlword(value, source="SDO")
        elif index in (0x6076, 0x2076):
            if value <= 0:
                raise SdoAbortedError(SDO_ABORT["value_low"])
            self.rated = value / 1000.0
        elif index in (0x60E0, 0x2072):          # positive torque limit / max tension, per mille
            self.limits[1] = value * self.rated / 1000.0
        elif index in (0x60E1,):                 # negative torque limit, per mille (magnitude)
            self.limits[0] = -value * self.rated / 1000.0
        elif index == 0x2073:                    # min tension
            self.limits[0] = value * self.rated / 1000.0
        elif index in self._pdos:
            self._pdo_comm_write(index, subindex, value)
        elif index in self._map_of:
            self._pdo_map_write(index, subindex, value)

    def _pdo_comm_write(self, index: int, subindex: int, value: int) -> None:
        from canopen.sdo.exceptions import SdoAbortedError

        pdo = self._pdos[index]
        if subindex != 1:
            if self._enabled_pdo[index]:
                raise SdoAbortedError(SDO_ABORT["state"])
            if subindex == 2 and index >= 0x1800:
                # the hand-written path answers every SYNC (type 1) or sends on its own timer (254/255)
                allowed = (254, 255) if self.config.transmission == "periodic" else (1,)
                if value not in allowed:
                    raise SdoAbortedError(SDO_ABORT["value_range"])
            return
        disable = bool(value & 0x80000000)
        if (value & 0x7FF) != pdo.base_id + self.node_id:
            raise SdoAbortedError(SDO_ABORT["value_range"])
        if not disable:
            expected = [mapping_entry(i, s, b) for _, i, s, b in pdo.objects]
            if self._written[pdo.map_index] != expected:
                raise SdoAbortedError(SDO_ABORT["incompatible"])
        self._enabled_pdo[index] = not disable

    def _pdo_map_write(self, index: int, subindex: int, value: int) -> None:
        from canopen.sdo.exceptions import SdoAbortedError

        comm = self._map_of[index]
        if self._enabled_pdo[comm]:
            raise SdoAbortedError(SDO_ABORT["state"])
        entries = self._written[index]
        if subindex == 0:
            if value == 0:
                self._written[index] = []
                return
            stored = self.node.data_store.get(index, {})
            mapped = [int.from_bytes(stored.get(s, b"\0\0\0\0"), "little") for s in range(1, value + 1)]
            bits = 0
            for entry in mapped:
                obj_index, obj_sub, obj_bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
                try:
                    od = self.node._find_object(obj_index, obj_sub)
                except SdoAbortedError:
                    raise SdoAbortedError(SDO_ABORT["not_mappable"]) from None
                if not od.pdo_mappable or len(od) != obj_bits:
                    raise SdoAbortedError(SDO_ABORT["not_mappable"])
                bits += obj_bits
            frame = self.layout[self._pdos[comm].role].codec.length * 8
            if bits > frame:
                raise SdoAbortedError(SDO_ABORT["pdo_length"])
            self._written[index] = mapped
        elif entries:
            raise SdoAbortedError(SDO_ABORT["state"])    # entries change only while the count is 0

    # ------------------------------------------------------- state machine
    def statusword(self) -> int:
        """Statusword 0x6041 now."""
        word = _STATE_WORD[self.drive_state]
        if self.warning:
            word |= _WARNING
        if self.limited:
            word |= _INTERNAL_LIMIT
        return word

    def _apply_controlword(self, word: int, *, source: str) -> bool:
        edge = bool(word & 0x80) and not (self.controlword & 0x80)
        self.controlword = word
        if self.latched_faults:
            self.drive_state = DriveState.FAULT
        if self.drive_state == DriveState.FAULT:
            if edge:
                self.clear_faults()
                self.drive_state = DriveState.SWITCH_ON_DISABLED
                self.warning = False
            return False
        new = transition(self.drive_state, word & ~0x80)
        if new is None:
            return False
        if new == DriveState.OPERATION_ENABLED and self.mode_of_operation != int(self.mode_expected):
            self.last_rejection = (f"{source}: enable operation refused: mode of operation {self.mode_of_operation} "
                                   f"(0x6060), not {int(self.mode_expected)}")
            self.warning = True
            return False
        self.drive_state = new
        self.enabled = new == DriveState.OPERATION_ENABLED
        if not self.enabled:
            self.target_effort = 0.0
        return True

    def _reject(self, why: str) -> None:
        self.rejected_commands += 1
        self.last_rejection = why
        self.warning = True
        self.target_effort = 0.0

    # -------------------------------------------------------------- commands
    def _on_command(self, fdef: FrameDef, msg: can.Message) -> None:
        word, target, counter = fdef.codec.decode(msg.data, msg.arbitration_id)
        self.commands_received += 1
        setpoint = target * self.rated / 1000.0
        output_off = (word & 0x0F) != 0x0F
        if self._cmd_cycle == self.cycle and self.cycle > 0:
            # a second command after one SYNC: one of them may not be the host's; refuse the cycle (hold the
            # safe effort), unless it asks for the safe state or output off, as the coarse drive does
            if (output_off or setpoint == self.config.safe_effort) and self._refused_cycle != self.cycle:
                if output_off:
                    self._apply_controlword(word, source="RPDO")
                self.target_effort = self.config.safe_effort if self.enabled else 0.0
                return
            if self._refused_cycle != self.cycle:
                self._refused_cycle = self.cycle
                self.conflict_cycles += 1
            self.target_effort = self.config.safe_effort if self.enabled else 0.0
            self.warning = True
            return
        self._cmd_cycle = self.cycle
        if self._last_cmd_counter is not None and (counter - self._last_cmd_counter) % 256 != 1:
            self.command_counter_gaps += 1
        self._last_cmd_counter = counter
        self._last_command_cycle = self.cycle
        if not self.operational or not self._enabled_pdo[0x1400]:
            if target:
                self._reject(f"RPDO in NMT state {self.nmt_state.name} / RPDO disabled: no cyclic commands "
                             f"before NMT start and the PDO configuration")
            return
        self._apply_controlword(word, source="RPDO")
        if self.drive_state != DriveState.OPERATION_ENABLED:
            if target:
                self._reject(f"target {target} per mille in state '{self.drive_state.value}': the drive is not "
                             f"'operation enabled' (configure step: mode 0x6060, shutdown, switch on, enable "
                             f"operation)")
            else:
                self.warning = False
            return
        lo, hi = self.limits
        clipped = min(max(setpoint, lo), hi)
        self.limited = clipped != setpoint
        self.warning = False
        self.target_effort = clipped

    def _on_nmt(self, state: NMTState) -> None:
        if state != NMTState.OPERATIONAL and self.drive_state == DriveState.OPERATION_ENABLED:
            self.drive_state = DriveState.SWITCHED_ON   # communication lost: disable operation
        super()._on_nmt(state)
        self.enabled = self.drive_state == DriveState.OPERATION_ENABLED and state == NMTState.OPERATIONAL

    def inject_fault(self, bits: Any) -> None:
        super().inject_fault(bits)
        self.drive_state = DriveState.FAULT
        self.enabled = False

    # -------------------------------------------------------------- feedback
    def _make_frames(self, cycle: int, silent: bool = False) -> list[tuple[FrameDef, tuple]]:
        out = self._event_frames(cycle, silent)
        if self.latched_faults and self.drive_state != DriveState.FAULT:
            self.drive_state = DriveState.FAULT
            self.enabled = False
        pos, vel, eff = self._measure(cycle)
        warning = self.warning
        raw = []
        for name, value, unit in (("PositionActual", pos, self._count), ("VelocityActual", vel, self._count),
                                  ("TensionActual" if self._winch else "TorqueActual", eff, self.rated / 1000.0)):
            lo, hi = self._raw_ranges[name]
            if not math.isfinite(value):
                raw.append(0)
                warning = True
                continue
            count = round(value / unit)
            if count < lo or count > hi:
                count, warning = min(max(count, lo), hi), True
            raw.append(count)
        p, v, e = raw
        saved, self.warning = self.warning, warning
        sw = self.statusword()
        self.warning = saved
        counter = cycle % 256
        if self._fd_layout:
            if self._enabled_pdo[0x1800]:
                code = self._emergency_values(self.latched_faults)[0]
                out.append((self._frames["feedback"], (p, v, e, sw, code, counter)))
        else:
            if self._enabled_pdo[0x1800]:
                out.append((self._frames["feedback"], (p, e, counter)))
            if self._enabled_pdo[0x1801]:
                out.append((self._frames["feedback2"], (v, sw, counter)))
        return out
