"""CiA 402 drive profile: state machine, object dictionary, PDO mappings and the EDS files.

The ``cia402`` (joint drive, cyclic synchronous torque, mode 10) and ``cia402_winch``
(cable-winch drive, manufacturer-specific cyclic synchronous tension, mode -10, tension
from the drive's load cell) profiles of the ``motor_driver`` type speak CiA 402 objects:

==========  =====================================  ======  ==========================
index       object                                 type    unit
==========  =====================================  ======  ==========================
0x6040      controlword                            U16     (RPDO1)
0x6041      statusword                             U16     (TPDO)
0x6060      modes of operation                     I8      written by SDO
0x6064      position actual value                  I32     encoder increments
0x606C      velocity actual value                  I32     increments per second
0x6071      target torque                          I16     per mille of 0x6076
0x6077      torque actual value                    I16     per mille of 0x6076
0x6076      motor rated torque                     U32     mN m
0x6072      max torque                             U16     per mille
0x60E0/E1   positive / negative torque limit       U16     per mille
0x607D      software position limit (min, max)     I32     increments
0x608F      position encoder resolution            U32     increments per revolution
0x2071/77   target tension / tension actual value  I16     per mille of 0x2076 (winch)
0x2076      rated tension                          U32     mN (winch)
0x2072/73   max / min tension                      U16     per mille (winch)
0x2010/11   E2E counter and CRC (transmit/receive) U8      mapped into every PDO
==========  =====================================  ======  ==========================

The PDO mappings (:data:`PDO_MAPPINGS`) are what the host writes by SDO in its configure
step and what the emulator checks before it enables a PDO; they are the DBC layouts of
``hal/dbc/cia402*.dbc`` (checked in ``tests/test_hal_cia402.py``).  :func:`eds_text`
writes the object dictionary of a profile as an EDS (CiA 306); the files in ``hal/eds``
are its output and are read by the ``canopen`` package on both sides.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "EDS_DIR",
    "PROFILES",
    "DriveState",
    "STATE_BITS",
    "Controlword",
    "Statusword",
    "drive_state",
    "next_controlword",
    "transition",
    "ODEntry",
    "object_dictionary",
    "PDO_MAPPINGS",
    "PdoMapping",
    "pdo_mappings",
    "mapping_entry",
    "eds_path",
    "eds_text",
    "DEVICE_TYPE_SERVO",
    "SDO_ABORT",
]

#: Folder of the EDS files shipped with hal.
EDS_DIR = Path(__file__).resolve().parent / "eds"

#: CiA 402 motor-driver profiles: name -> role.
PROFILES = {"cia402": "joint", "cia402_winch": "winch"}

#: 0x1000 device type of a CiA 402 servo drive (profile 402 = 0x0192, additional information 2: servo).
DEVICE_TYPE_SERVO = 0x00020192

#: SDO abort codes used by the emulated drive (CiA 301).
SDO_ABORT = {
    "read_only": 0x06010002,
    "not_mappable": 0x06040041,
    "pdo_length": 0x06040042,
    "incompatible": 0x06040043,
    "value_range": 0x06090030,
    "value_high": 0x06090031,
    "value_low": 0x06090032,
    "state": 0x08000022,          # data cannot be transferred because of the present device state
}


class DriveState(enum.Enum):
    """States of the CiA 402 power drive state machine."""

    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


class Controlword(enum.IntEnum):
    """Controlword (0x6040) commands of a CiA 402 master."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


class Statusword(enum.IntFlag):
    """Statusword (0x6041) bits."""

    READY_TO_SWITCH_ON = 0x0001
    SWITCHED_ON = 0x0002
    OPERATION_ENABLED = 0x0004
    FAULT = 0x0008
    VOLTAGE_ENABLED = 0x0010
    QUICK_STOP = 0x0020
    SWITCH_ON_DISABLED = 0x0040
    WARNING = 0x0080
    REMOTE = 0x0200
    INTERNAL_LIMIT = 0x0800


#: statusword pattern (mask, value) -> state (CiA 402 table "state coding").
_STATE_CODING = (
    (0x4F, 0x00, DriveState.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, DriveState.SWITCH_ON_DISABLED),
    (0x6F, 0x21, DriveState.READY_TO_SWITCH_ON),
    (0x6F, 0x23, DriveState.SWITCHED_ON),
    (0x6F, 0x27, DriveState.OPERATION_ENABLED),
    (0x6F, 0x07, DriveState.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, DriveState.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, DriveState.FAULT),
)

#: state -> statusword bits 0..6 as the drive reports them (quick stop bit 5 set when not stopping).
STATE_BITS = {
    DriveState.NOT_READY_TO_SWITCH_ON: 0x00,
    DriveState.SWITCH_ON_DISABLED: 0x40,
    DriveState.READY_TO_SWITCH_ON: 0x21,
    DriveState.SWITCHED_ON: 0x23,
    DriveState.OPERATION_ENABLED: 0x27,
    DriveState.QUICK_STOP_ACTIVE: 0x07,
    DriveState.FAULT_REACTION_ACTIVE: 0x0F,
    DriveState.FAULT: 0x08,
}


def drive_state(statusword: int) -> DriveState:
    """The state a statusword reports (CiA 402 state coding).

    Examples
    --------
    >>> drive_state(0x0237).name
    'OPERATION_ENABLED'
    """
    for mask, value, state in _STATE_CODING:
        if statusword & mask == value:
            return state
    return DriveState.NOT_READY_TO_SWITCH_ON


def transition(state: DriveState, controlword: int) -> DriveState | None:
    """The state after ``controlword`` in ``state`` (CiA 402 transitions 2-12 and 15), None if invalid.

    A fault reset is the rising edge of bit 7; the caller passes ``FAULT_RESET`` only on the edge.
    Transitions 13/14 (fault reaction) are the drive's own and not commanded.
    """
    cw = controlword & 0x8F
    if state == DriveState.FAULT:
        return DriveState.SWITCH_ON_DISABLED if cw & 0x80 else None
    if cw & 0x80:
        return None
    if cw & 0x02 == 0:                                  # disable voltage: 7, 9, 10, 12
        if state in (DriveState.READY_TO_SWITCH_ON, DriveState.SWITCHED_ON, DriveState.OPERATION_ENABLED,
                     DriveState.QUICK_STOP_ACTIVE):
            return DriveState.SWITCH_ON_DISABLED
        return None
    if cw & 0x06 == 0x02:                               # quick stop: 7, 10, 11
        if state in (DriveState.READY_TO_SWITCH_ON, DriveState.SWITCHED_ON):
            return DriveState.SWITCH_ON_DISABLED
        if state == DriveState.OPERATION_ENABLED:
            return DriveState.QUICK_STOP_ACTIVE
        return None
    if cw & 0x07 == 0x06:                               # shutdown: 2, 6, 8
        if state in (DriveState.SWITCH_ON_DISABLED, DriveState.SWITCHED_ON, DriveState.OPERATION_ENABLED):
            return DriveState.READY_TO_SWITCH_ON
        return None
    if cw & 0x0F == 0x07:                               # switch on (3) / disable operation (5)
        if state in (DriveState.READY_TO_SWITCH_ON, DriveState.OPERATION_ENABLED):
            return DriveState.SWITCHED_ON
        return None
    if cw & 0x0F == 0x0F:                               # enable operation: 4, 16 (3 + 4 from ready)
        if state in (DriveState.SWITCHED_ON, DriveState.QUICK_STOP_ACTIVE, DriveState.READY_TO_SWITCH_ON):
            return DriveState.OPERATION_ENABLED
        if state == DriveState.OPERATION_ENABLED:
            return state
        return None
    return None


def next_controlword(state: DriveState, enable: bool = True) -> int:
    """The controlword a cyclic master sends to move a drive in ``state`` towards operation enabled.

    ``enable=False`` asks for switched on (output off, still energised).
    """
    if state in (DriveState.SWITCH_ON_DISABLED, DriveState.NOT_READY_TO_SWITCH_ON, DriveState.FAULT,
                 DriveState.FAULT_REACTION_ACTIVE):
        return int(Controlword.SHUTDOWN)
    if state == DriveState.READY_TO_SWITCH_ON:
        return int(Controlword.SWITCH_ON)
    if state == DriveState.QUICK_STOP_ACTIVE:
        return int(Controlword.DISABLE_VOLTAGE)
    return int(Controlword.ENABLE_OPERATION if enable else Controlword.SWITCH_ON)


# ------------------------------------------------------------------ object dictionary
#: CiA 301 data types: name -> (EDS code, bits).
_TYPES = {"I8": (0x0002, 8), "I16": (0x0003, 16), "I32": (0x0004, 32), "U8": (0x0005, 8),
          "U16": (0x0006, 16), "U32": (0x0007, 32)}


@dataclass(frozen=True)
class ODEntry:
    """One variable of the object dictionary (a VAR, or a sub-index of a RECORD/ARRAY)."""

    index: int
    subindex: int
    name: str
    dtype: str
    access: str
    default: int | str
    mappable: bool = False
    low: int | None = None
    high: int | None = None

    @property
    def bits(self) -> int:
        return _TYPES[self.dtype][1]


def _record(index: int, name: str, subs: list[tuple[str, str, str, int | str, bool]],
            array: bool = False) -> tuple[str, int, list[ODEntry]]:
    entries = [ODEntry(index, 0, "Highest sub-index supported", "U8", "ro", len(subs))]
    entries += [ODEntry(index, i + 1, n, t, a, d, m) for i, (n, t, a, d, m) in enumerate(subs)]
    return ("ARRAY" if array else "RECORD"), index, entries


def _pdo_comm(index: int, cob: str, trans: int) -> tuple[str, int, list[ODEntry]]:
    name = ("RPDO" if index < 0x1800 else "TPDO") + f"{(index & 0xFF) + 1} communication parameter"
    return _record(index, name, [("COB-ID", "U32", "rw", cob, False), ("Transmission type", "U8", "rw", trans, False),
                                 ("Inhibit time", "U16", "rw", 0, False), ("Reserved", "U8", "rw", 0, False),
                                 ("Event timer", "U16", "rw", 0, False)])


def _pdo_map(index: int) -> tuple[str, int, list[ODEntry]]:
    name = ("RPDO" if index < 0x1A00 else "TPDO") + f"{(index & 0xFF) + 1} mapping parameter"
    subs = [(f"Mapped object {i}", "U32", "rw", 0, False) for i in range(1, 9)]
    kind, idx, entries = _record(index, name, subs)
    entries[0] = ODEntry(index, 0, "Number of mapped objects", "U8", "rw", 0, low=0, high=8)
    return kind, idx, entries


def object_dictionary(profile: str) -> list[tuple[str, int, list[ODEntry]]]:
    """The objects of ``profile`` (``"cia402"`` or ``"cia402_winch"``): ``(kind, index, entries)``."""
    if profile not in PROFILES:
        raise KeyError(profile)
    winch = PROFILES[profile] == "winch"
    var = lambda *a, **k: ("VAR", a[0], [ODEntry(a[0], 0, *a[1:], **k)])  # noqa: E731
    objs = [
        var(0x1000, "Device type", "U32", "ro", DEVICE_TYPE_SERVO),
        var(0x1001, "Error register", "U8", "ro", 0),
        var(0x1017, "Producer heartbeat time", "U16", "rw", 0),
        _record(0x1018, "Identity object", [("Vendor-ID", "U32", "ro", 0, False),
                                            ("Product code", "U32", "ro", 0x0402 + (1 if winch else 0), False),
                                            ("Revision number", "U32", "ro", 1, False),
                                            ("Serial number", "U32", "ro", 0, False)]),
        _pdo_comm(0x1400, "$NODEID+0x200", 255),
        _pdo_comm(0x1800, "$NODEID+0x180", 255),
        _pdo_comm(0x1801, "$NODEID+0x280", 255),
        _pdo_map(0x1600), _pdo_map(0x1A00), _pdo_map(0x1A01),
        _record(0x2010, "E2E transmit", [("Counter", "U8", "ro", 0, True), ("CRC", "U8", "ro", 0, True)]),
        _record(0x2011, "E2E receive", [("Counter", "U8", "rw", 0, True), ("CRC", "U8", "rw", 0, True)]),
        var(0x603F, "Error code", "U16", "ro", 0, True),
        var(0x6040, "Controlword", "U16", "rw", 0, True),
        var(0x6041, "Statusword", "U16", "ro", 0, True),
        var(0x6060, "Modes of operation", "I8", "rw", 0),
        var(0x6061, "Modes of operation display", "I8", "ro", 0),
        var(0x6064, "Position actual value", "I32", "ro", 0, True),
        var(0x606C, "Velocity actual value", "I32", "ro", 0, True),
        _record(0x607D, "Software position limit", [("Min position limit", "I32", "rw", -(2**31), False),
                                                    ("Max position limit", "I32", "rw", 2**31 - 1, False)],
                array=True),
        _record(0x608F, "Position encoder resolution", [("Encoder increments", "U32", "ro", 0, False),
                                                        ("Motor revolutions", "U32", "ro", 1, False)]),
        var(0x6502, "Supported drive modes", "U32", "ro", 0x00010000 if winch else 0x00000200),
    ]
    if winch:
        objs += [
            var(0x2071, "Target tension", "I16", "rw", 0, True),
            var(0x2072, "Max tension", "U16", "rw", 1000),
            var(0x2073, "Min tension", "U16", "rw", 0),
            var(0x2076, "Rated tension", "U32", "rw", 1000),
            var(0x2077, "Tension actual value", "I16", "ro", 0, True),
        ]
    else:
        objs += [
            var(0x6071, "Target torque", "I16", "rw", 0, True),
            var(0x6072, "Max torque", "U16", "rw", 1000),
            var(0x6076, "Motor rated torque", "U32", "rw", 1000),
            var(0x6077, "Torque actual value", "I16", "ro", 0, True),
            var(0x60E0, "Positive torque limit value", "U16", "rw", 1000),
            var(0x60E1, "Negative torque limit value", "U16", "rw", 1000),
        ]
    return sorted(objs, key=lambda o: o[1])


# ------------------------------------------------------------------------ PDO mappings
@dataclass(frozen=True)
class PdoMapping:
    """One PDO of a profile layout: its communication and mapping objects and the mapped signals.

    Attributes
    ----------
    role : str
        Frame role in the device layout (``command``, ``feedback``, ``feedback2``).
    comm_index, map_index : int
        Communication (0x1400/0x18xx) and mapping (0x1600/0x1Axx) parameter objects.
    base_id : int
        Function code of the COB-ID (the node id is added).
    objects : tuple of (signal, index, subindex, bits)
        Mapped objects in frame order (the DBC signals of the frame).
    """

    role: str
    comm_index: int
    map_index: int
    base_id: int
    objects: tuple[tuple[str, int, int, int], ...]


_E2E_TX = (("Counter", 0x2010, 1, 8), ("CRC", 0x2010, 2, 8))
_E2E_RX = (("Counter", 0x2011, 1, 8), ("CRC", 0x2011, 2, 8))


def _mappings(winch: bool, fd: bool) -> tuple[PdoMapping, ...]:
    target = ("TargetTension", 0x2071, 0, 16) if winch else ("TargetTorque", 0x6071, 0, 16)
    actual = ("TensionActual", 0x2077, 0, 16) if winch else ("TorqueActual", 0x6077, 0, 16)
    pos, vel = ("PositionActual", 0x6064, 0, 32), ("VelocityActual", 0x606C, 0, 32)
    status, error = ("Statusword", 0x6041, 0, 16), ("ErrorCode", 0x603F, 0, 16)
    rx = PdoMapping("command", 0x1400, 0x1600, 0x200, (("Controlword", 0x6040, 0, 16), target, *_E2E_RX))
    if fd:
        return rx, PdoMapping("feedback", 0x1800, 0x1A00, 0x180, (pos, vel, actual, status, error, *_E2E_TX))
    return (rx, PdoMapping("feedback", 0x1800, 0x1A00, 0x180, (pos, actual, *_E2E_TX)),
            PdoMapping("feedback2", 0x1801, 0x1A01, 0x280, (vel, status, *_E2E_TX)))


#: ``(profile, fd) -> PDO mappings`` of every CiA 402 layout.
PDO_MAPPINGS = {(p, fd): _mappings(role == "winch", fd) for p, role in PROFILES.items() for fd in (False, True)}


def pdo_mappings(profile: str, fd: bool) -> tuple[PdoMapping, ...]:
    """The PDOs of ``profile`` on a classical (``fd=False``) or CAN FD bus."""
    return PDO_MAPPINGS[(profile, fd)]


def mapping_entry(index: int, subindex: int, bits: int) -> int:
    """The 32-bit mapping entry (index << 16 | subindex << 8 | bits) of CiA 301."""
    return (index << 16) | (subindex << 8) | bits


# ---------------------------------------------------------------------------- EDS
def eds_path(profile: str) -> Path:
    """Path of the EDS file of ``profile``."""
    return EDS_DIR / f"{profile}.eds"


def _fmt(value: int | str, dtype: str) -> str:
    if isinstance(value, str):
        return value
    if dtype.startswith("U"):
        return f"0x{value:X}" if value > 9 else str(value)
    return str(value)


def _eds_var(section: str, e: ODEntry) -> list[str]:
    lines = [f"[{section}]", f"ParameterName={e.name}", "ObjectType=0x7", f"DataType=0x{_TYPES[e.dtype][0]:04X}",
             f"AccessType={e.access}", f"DefaultValue={_fmt(e.default, e.dtype)}", f"PDOMapping={int(e.mappable)}"]
    if e.low is not None:
        lines.append(f"LowLimit={e.low}")
    if e.high is not None:
        lines.append(f"HighLimit={e.high}")
    return lines + [""]


def eds_text(profile: str) -> str:
    """The EDS (CiA 306) of ``profile``: the text of ``hal/eds/<profile>.eds``."""
    objs = object_dictionary(profile)
    role = PROFILES[profile]
    what = ("cable-winch drive, cyclic synchronous tension (manufacturer-specific mode -10)" if role == "winch"
            else "joint drive, cyclic synchronous torque (mode 10)")
    mandatory = [o for o in objs if o[1] in (0x1000, 0x1001, 0x1018)]
    optional = [o for o in objs if o not in mandatory and not 0x2000 <= o[1] < 0x6000]
    manufacturer = [o for o in objs if 0x2000 <= o[1] < 0x6000]
    out = ["[FileInfo]", f"FileName={profile}.eds", "FileVersion=1", "FileRevision=0", "EDSVersion=4.0",
           f"Description=hfcosim emulated CiA 402 {what}", "CreatedBy=hal.cia402.eds_text", "",
           "[DeviceInfo]", "VendorName=hfcosim", f"ProductName=hal {profile}", "BaudRate_1000=1",
           "SimpleBootUpMaster=0", "SimpleBootUpSlave=1", "Granularity=8", "DynamicChannelsSupported=0",
           "CompactPDO=0", "GroupMessaging=0", "NrOfRXPDO=1", "NrOfTXPDO=2", "LSS_Supported=0", "",
           "[DummyUsage]", "Dummy0001=0", "Dummy0002=0", "Dummy0003=0", "Dummy0004=0", "Dummy0005=0",
           "Dummy0006=0", "Dummy0007=0", ""]
    for title, group in (("MandatoryObjects", mandatory), ("OptionalObjects", optional),
                         ("ManufacturerObjects", manufacturer)):
        out += [f"[{title}]", f"SupportedObjects={len(group)}"]
        out += [f"{i + 1}=0x{o[1]:04X}" for i, o in enumerate(group)] + [""]
    for kind, index, entries in objs:
        if kind == "VAR":
            out += _eds_var(f"{index:04X}", entries[0])
            continue
        out += [f"[{index:04X}]", f"ParameterName={_OBJ_NAMES.get(index, entries[1].name)}",
                f"ObjectType={'0x8' if kind == 'ARRAY' else '0x9'}", f"SubNumber={len(entries)}", ""]
        for e in entries:
            out += _eds_var(f"{index:04X}sub{e.subindex:X}", e)
    return "\n".join(out)


_OBJ_NAMES = {0x1018: "Identity object", 0x1400: "RPDO1 communication parameter",
              0x1600: "RPDO1 mapping parameter", 0x1800: "TPDO1 communication parameter",
              0x1801: "TPDO2 communication parameter", 0x1A00: "TPDO1 mapping parameter",
              0x1A01: "TPDO2 mapping parameter", 0x2010: "E2E transmit", 0x2011: "E2E receive",
              0x607D: "Software position limit", 0x608F: "Position encoder resolution"}
