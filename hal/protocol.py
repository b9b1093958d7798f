"""CANopen-like protocol constants and the per-device frame layouts.

Every device frame in ``hal/dbc`` is defined for node id 0; the frame of the
node with id ``n`` (1..127) has the arbitration id ``base_id + n`` where the
base id is the CANopen function code (CiA 301 predefined connection set):

=============================  =========  ==============================
frame                          base id    direction
=============================  =========  ==============================
NMT                            0x000      host -> nodes (not per node)
SYNC                           0x080      host -> nodes (not per node)
EMCY (motor driver)            0x080 + n  node -> host, on fault change
TPDO1 (F/T force, motor fb)    0x180 + n  node -> host, cyclic
TPDO2 (F/T moment)             0x280 + n  node -> host, cyclic
RPDO1 (motor command)          0x200 + n  host -> node, cyclic
Heartbeat                      0x700 + n  node -> host, periodic
=============================  =========  ==============================
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from .canfd import FD_LENGTHS
from .codecs import MessageCodec, get_codec
from .errors import HalConfigError

__all__ = [
    "NMTCommand",
    "NMTState",
    "Mode",
    "FaultBits",
    "FAULT_ERROR_CODES",
    "FrameDef",
    "DeviceLayout",
    "ft_sensor_layout",
    "motor_driver_layout",
    "cia402_layout",
    "ft_counts_layout",
    "nmt_codec",
    "sync_codec",
    "NMT_ID",
    "SYNC_ID",
    "MIN_NODE_ID",
    "MAX_NODE_ID",
    "FD_LENGTHS",
]

NMT_ID = 0x000
SYNC_ID = 0x080
MIN_NODE_ID = 1
MAX_NODE_ID = 127



class NMTCommand(enum.IntEnum):
    """NMT command specifiers (CiA 301)."""

    START = 1
    STOP = 2
    ENTER_PRE_OPERATIONAL = 128
    RESET_NODE = 129
    RESET_COMMUNICATION = 130


class NMTState(enum.IntEnum):
    """NMT states as reported in the heartbeat (CiA 301)."""

    BOOT_UP = 0
    STOPPED = 4
    OPERATIONAL = 5
    PRE_OPERATIONAL = 127


class Mode(enum.IntEnum):
    """Modes of operation of the motor driver (CiA 402 object 0x6060 style)."""

    NO_MODE = 0
    CYCLIC_SYNC_TORQUE = 10
    CYCLIC_SYNC_TENSION = -10  # manufacturer specific: negative values per CiA 402


class FaultBits(enum.IntFlag):
    """Manufacturer-specific fault bits of the motor driver (MD_Emergency / MD_FeedbackFD)."""

    OVER_CURRENT = 0x01
    OVER_TEMPERATURE = 0x02
    ENCODER_ERROR = 0x04
    UNDER_VOLTAGE = 0x08
    COMMAND_TIMEOUT = 0x10
    INTERNAL = 0x80

    @classmethod
    def parse(cls, value: object) -> "FaultBits":
        """Fault bits from an int, a name (``"OverCurrent"``, ``"OVER_CURRENT"``) or a list of them."""
        if isinstance(value, bool):
            raise HalConfigError(f"fault bits {value!r} must be an int, a name or a list of names",
                                 allowed=", ".join(_FAULT_NAMES))
        if isinstance(value, int):
            if not 0 < value <= 0xFF:
                raise HalConfigError(f"fault bits {value} out of range", allowed="1..255")
            return cls(value)
        if isinstance(value, str):
            key = value.replace("-", "_").upper()
            key = _FAULT_NAMES.get(value, key)
            try:
                return cls[key]
            except KeyError:
                raise HalConfigError(f"unknown fault bit '{value}'",
                                     allowed=", ".join(_FAULT_NAMES)) from None
        if isinstance(value, (list, tuple)) and value:
            bits = cls(0)
            for item in value:
                bits |= cls.parse(item)
            return bits
        raise HalConfigError(f"fault bits {value!r} must be an int, a name or a list of names",
                             allowed=", ".join(_FAULT_NAMES))

    def names(self) -> list[str]:
        """CamelCase names of the set bits."""
        return [camel for camel, upper in _FAULT_NAMES.items() if self & FaultBits[upper]]


_FAULT_NAMES = {
    "OverCurrent": "OVER_CURRENT",
    "OverTemperature": "OVER_TEMPERATURE",
    "EncoderError": "ENCODER_ERROR",
    "UnderVoltage": "UNDER_VOLTAGE",
    "CommandTimeout": "COMMAND_TIMEOUT",
    "Internal": "INTERNAL",
}

#: CiA 301/402 emergency error codes and error-register bits per fault bit (most significant first).
FAULT_ERROR_CODES: dict[FaultBits, tuple[int, int]] = {
    FaultBits.INTERNAL: (0x6100, 0x01 | 0x80),  # internal software, generic + manufacturer
    FaultBits.OVER_CURRENT: (0x2310, 0x01 | 0x02),  # continuous over-current, current
    FaultBits.UNDER_VOLTAGE: (0x3220, 0x01 | 0x04),  # DC link under-voltage, voltage
    FaultBits.OVER_TEMPERATURE: (0x4310, 0x01 | 0x08),  # drive temperature, temperature
    FaultBits.ENCODER_ERROR: (0x7305, 0x01 | 0x80),  # incremental sensor 1 fault
    FaultBits.COMMAND_TIMEOUT: (0x8250, 0x01 | 0x10),  # RPDO timeout, communication
}


@dataclass(frozen=True)
class FrameDef:
    """One frame of a device layout.

    Attributes
    ----------
    role : str
        Role of the frame in the device (``"force"``, ``"feedback"``, ...).
    codec : MessageCodec
        Compiled codec of the DBC message.
    measurement : tuple of str
        Signals that carry measurements (used for stuck detection and ranges).
    cyclic : bool
        The frame is sent once per cycle (checked for counters and timeouts).
    """

    role: str
    codec: MessageCodec
    measurement: tuple[str, ...] = ()
    cyclic: bool = True

    def can_id(self, node_id: int) -> int:
        """Arbitration id for node ``node_id``: ``base_id + node_id``."""
        return self.codec.base_id + node_id

    @property
    def counter_modulus(self) -> int | None:
        """Modulus of the rolling counter (2**bits), None if the frame has no counter."""
        if "Counter" not in self.codec.signal_names:
            return None
        return 1 << self.codec.signals[self.codec.index("Counter")].length


@dataclass(frozen=True)
class DeviceLayout:
    """The frames of one device type in one layout family.

    Attributes
    ----------
    device_type : str
        ``"ft_sensor"`` or ``"motor_driver"``.
    fd : bool
        CAN FD layout.
    database : str
        DBC file stem.
    frames : dict of str to FrameDef
        Frames by role.
    profile : str
        Profile the layout belongs to (``"coarse"``, ``"cia402"``, ...).
    sdo : bool
        The device has an SDO server (0x600 + n requests, 0x580 + n responses; ``canopen.dbc``
        ``SDO_Request`` / ``SDO_Response``), used before the cycle starts.
    """

    device_type: str
    fd: bool
    database: str
    frames: dict[str, FrameDef]
    profile: str = "coarse"
    sdo: bool = False

    def __getitem__(self, role: str) -> FrameDef:
        return self.frames[role]

    def cyclic_rx(self) -> list[FrameDef]:
        """Cyclic frames sent by the device (what the host checks every cycle)."""
        return [f for f in self.frames.values() if f.cyclic and f.role != "command"]


def ft_sensor_layout(fd: bool = False) -> DeviceLayout:
    """Frames of the 6-axis F/T sensor: classic two frames (force, moment) or one FD frame (wrench)."""
    if fd:
        db = "ft_sensor_fd"
        axes = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
        frames = {"wrench": FrameDef("wrench", get_codec(db, "FT_WrenchFD"), axes)}
    else:
        db = "ft_sensor"
        frames = {
            "force": FrameDef("force", get_codec(db, "FT_Force"), ("Fx", "Fy", "Fz")),
            "moment": FrameDef("moment", get_codec(db, "FT_Moment"), ("Tx", "Ty", "Tz")),
        }
    return DeviceLayout("ft_sensor", fd, db, frames)


def motor_driver_layout(fd: bool = False) -> DeviceLayout:
    """Frames of the motor driver: command, feedback, emergency, heartbeat."""
    db = "motor_driver_fd" if fd else "motor_driver"
    suffix = "FD" if fd else ""
    frames = {
        "command": FrameDef("command", get_codec(db, f"MD_Command{suffix}")),
        "feedback": FrameDef("feedback", get_codec(db, f"MD_Feedback{suffix}"),
                             ("Position", "Velocity", "Effort")),
        "emergency": FrameDef("emergency", get_codec(db, "MD_Emergency"), cyclic=False),
        "heartbeat": FrameDef("heartbeat", get_codec(db, "MD_Heartbeat"), cyclic=False),
    }
    return DeviceLayout("motor_driver", fd, db, frames)


def ft_counts_layout(fd: bool = False) -> DeviceLayout:
    """Frames of the F/T sensor's ``counts`` profile: integer counts, scaled by the sensor's counts per unit.

    Classic: forces (TPDO1) and moments (TPDO2) as int16 counts; FD: the wrench as int32 counts.
    """
    if fd:
        db = "ft_counts_fd"
        axes = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
        frames = {"wrench": FrameDef("wrench", get_codec(db, "FT_WrenchCountsFD"), axes)}
    else:
        db = "ft_counts"
        frames = {
            "force": FrameDef("force", get_codec(db, "FT_ForceCounts"), ("Fx", "Fy", "Fz")),
            "moment": FrameDef("moment", get_codec(db, "FT_MomentCounts"), ("Tx", "Ty", "Tz")),
        }
    return DeviceLayout("ft_sensor", fd, db, frames, profile="counts")


def cia402_layout(fd: bool = False, winch: bool = False) -> DeviceLayout:
    """Frames of a CiA 402 drive (``cia402`` joint or ``cia402_winch`` profile).

    RPDO1 command (controlword, target torque or tension); classic: TPDO1 (position,
    torque/tension) and TPDO2 (velocity, statusword) per cycle; FD: one TPDO1 with all.
    """
    db = ("cia402_winch" if winch else "cia402") + ("_fd" if fd else "")
    pre = "Winch" if winch else "CiA402"
    sfx = "FD" if fd else ""
    actual = "TensionActual" if winch else "TorqueActual"
    frames = {"command": FrameDef("command", get_codec(db, f"{pre}_RxPDO1{sfx}"))}
    if fd:
        frames["feedback"] = FrameDef("feedback", get_codec(db, f"{pre}_TxPDO1FD"),
                                      ("PositionActual", "VelocityActual", actual))
    else:
        frames["feedback"] = FrameDef("feedback", get_codec(db, f"{pre}_TxPDO1"), ("PositionActual", actual))
        frames["feedback2"] = FrameDef("feedback2", get_codec(db, f"{pre}_TxPDO2"), ("VelocityActual",))
    frames["emergency"] = FrameDef("emergency", get_codec(db, f"{pre}_Emergency"), cyclic=False)
    frames["heartbeat"] = FrameDef("heartbeat", get_codec(db, f"{pre}_Heartbeat"), cyclic=False)
    return DeviceLayout("motor_driver", fd, db, frames, profile="cia402_winch" if winch else "cia402", sdo=True)


def nmt_codec() -> MessageCodec:
    """Codec of the NMT node-control frame (id 0x000)."""
    return get_codec("canopen", "NMT")


def sync_codec() -> MessageCodec:
    """Codec of the SYNC frame (id 0x080, no data)."""
    return get_codec("canopen", "SYNC")
