"""Parsing and validation of hal system configurations.

A system configuration is a plain dict (typically a TOML table)::

    {
        "rate_hz": 1000.0,                 # control cycle / SYNC rate
        "bus": {"interface": "virtual", "channel": "hal", "fd": False,
                "bitrate": 1_000_000, "data_bitrate": 5_000_000},
        "check_bus_load": True,            # refuse > 100 %, warn > 70 %
        "sync_producer": True,             # the host sends SYNC (HardwareInterface.sync())
        "safe_state_on": ["timeout", ...], # event kinds that trigger the safe state (default: all faults)
        "devices": [
            {"type": "ft_sensor", "name": "ft", "node_id": 16},
            {"type": "motor_driver", "name": "joint1", "node_id": 1, "role": "joint",
             "effort_limits": [-20.0, 20.0]},
            {"type": "motor_driver", "name": "winch1", "node_id": 2, "role": "winch",
             "effort_limits": [5.0, 150.0]},
        ],
    }

``devices`` may also be a mapping name -> device table.  The same device
table configures the host driver and its emulator; keys that only the
emulator uses (noise, time constant, ...) are validated here too, so a typo is
an error wherever it is read.

Every key is checked by a :class:`hal.schema.Field`: the keys common to all
devices (:data:`DEVICE_SCHEMA`) here, the keys of a type by the schema of its
:class:`hal.registry.DeviceType` entry.  :func:`system_bus_load` is the
worst-case bus load of a system (:mod:`hal.busload` over its frames).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from ..canfd import fd_length
from ..busload import BusLoadReport, FrameSpec, compute_bus_load
from ..errors import HalConfigError
from ..protocol import MAX_NODE_ID, MIN_NODE_ID, NMT_ID, SYNC_ID, DeviceLayout
from ..registry import device_type
from ..schema import Field, hal_error_factory, validate_table

__all__ = [
    "FAULT_EVENT_KINDS",
    "EVENT_KINDS",
    "DEVICE_SCHEMA",
    "SYSTEM_SCHEMA",
    "DeviceConfig",
    "SystemConfig",
    "parse_device_config",
    "parse_system_config",
    "signal_range",
    "system_frames",
    "system_bus_load",
]

#: Event kinds that are faults (all trigger the safe state by default).
FAULT_EVENT_KINDS = (
    "timeout",        # no cyclic frame for timeout_cycles cycles
    "counter_gap",    # rolling counter did not advance by one (lost, repeated or reordered frames)
    "late",           # SYNC-mode sample arrived in a later cycle than its SYNC
    "decode_error",   # wrong length or E2E CRC mismatch
    "out_of_range",   # measured value beyond the configured range, or saturation flag
    "fault_bits",     # driver fault bit / sensor error bit set, or an EMCY with an error code
    "stuck",          # identical raw measurement for stuck_cycles samples
    "nmt_state",      # heartbeat reports a node that is not operational while active
    "bus_error",      # sending failed
    "heartbeat_timeout",  # no heartbeat of a driver for heartbeat_timeout_cycles cycles
    "foreign_frame",  # a frame on one of the host's own command ids (or SYNC) that the host did not send
    "foreign_nmt",    # an NMT command that the host did not send
    "drive_state",    # a CiA 402 drive is not 'operation enabled' while active (it rejects the commands)
)
#: All event kinds (faults plus informational ones).
EVENT_KINDS = FAULT_EVENT_KINDS + ("error_frame", "unknown_frame", "recovered", "safe_state")

#: Keys of every device table (a type adds its own: :attr:`hal.registry.DeviceType.schema`).
DEVICE_SCHEMA = {
    "type": Field(str, doc="device type (hal.registry.DEVICE_TYPES)"),
    "name": Field(str, None, doc="device name, if the table is not keyed by it"),
    "node_id": Field(int, ge=MIN_NODE_ID, le=MAX_NODE_ID, doc="CANopen node id"),
    "transmission": Field(str, "sync", choices=("sync", "periodic"),
                          doc="answer every SYNC, or send on an own timer at rate_hz"),
    "rate_hz": Field(float, None, gt=0.0, doc="transmission rate in periodic mode, Hz"),
    "timeout_cycles": Field(int, 3, ge=1, doc="host cycles without a cyclic frame before a timeout"),
    "seed": Field(int, None, ge=0, doc="emulator noise seed"),
    "profile": Field(str, None, doc="wire format modelled on a real device (the type's profiles; default "
                                    "\"coarse\", the original layouts)"),
}

#: Keys of a system table (``bus`` is checked by :func:`hal.bus.bus_options`, ``devices`` entry by entry).
SYSTEM_SCHEMA = {
    "rate_hz": Field(float, 1000.0, gt=0.0, doc="control cycle (SYNC) rate, Hz"),
    "bus": Field("table", None, doc="bus table (see hal.bus.open_bus)"),
    "fd": Field(bool, None, doc="CAN FD bus and layouts"),
    "check_bus_load": Field(bool, True, doc="refuse > 100 %, warn > 70 % worst-case bus load"),
    "sync_producer": Field(bool, True, doc="the host sends SYNC"),
    "safe_state_on": Field("strings", None, doc="event kinds that trigger the safe state"),
    "devices": Field("any", None, doc="device tables"),
    "bitrate": Field(float, None, gt=0.0, doc="nominal bit rate, bit/s"),
    "data_bitrate": Field(float, None, gt=0.0, doc="data phase bit rate, bit/s"),
}


@dataclass(frozen=True)
class DeviceConfig:
    """Validated settings common to all devices.

    Attributes
    ----------
    type : str
        ``"ft_sensor"`` or ``"motor_driver"``.
    name : str
        Unique device name (used in events, states and commands).
    node_id : int
        CANopen node id 1..127; frame ids are ``base_id + node_id``.
    layout : DeviceLayout
        Frames of the device (classic or FD family, chosen by the bus).
    transmission : str
        ``"sync"`` (answer every SYNC) or ``"periodic"`` (own timer at :attr:`rate_hz`).
    rate_hz : float or None
        Transmission rate in periodic mode, Hz.
    timeout_cycles : int
        Host cycles without a cyclic frame after which a ``timeout`` is reported.
    stuck_cycles : int or None
        Consecutive samples with an identical raw measurement reported as ``stuck``
        (None, or 0 in the table: off; default 20 for F/T sensors, off for drivers).
    heartbeat_hz : float
        Heartbeat rate, Hz (0: none).
    profile : str
        Wire format (``"coarse"``, or one of the type's profiles, e.g. ``"cia402"``).
    """

    type: str
    name: str
    node_id: int
    layout: DeviceLayout
    transmission: str
    rate_hz: float | None
    timeout_cycles: int
    stuck_cycles: int | None
    heartbeat_hz: float
    seed: int | None
    raw: Mapping[str, Any] = field(repr=False, compare=False)
    profile: str = "coarse"

    def frame_rate_hz(self, system_rate_hz: float) -> float:
        """Rate of the cyclic frames: the SYNC rate in sync mode, :attr:`rate_hz` otherwise."""
        return system_rate_hz if self.transmission == "sync" else float(self.rate_hz)  # type: ignore[arg-type]

    def can_ids(self) -> dict[int, str]:
        """Arbitration id -> frame role of every frame of the device."""
        return {f.can_id(self.node_id): f.role for f in self.layout.frames.values()}


def signal_range(layout: DeviceLayout, role: str, signal: str) -> tuple[float, float]:
    """``(minimum, maximum)`` a DBC signal of frame ``role`` can carry (physical units)."""
    codec = layout[role].codec
    spec = codec.signals[codec.index(signal)]
    return spec.minimum, spec.maximum


def _device_schema(stuck_default: int | None, own: Mapping[str, Field]) -> dict[str, Field]:
    stuck = Field(int, stuck_default if stuck_default is not None else 0, ge=0,
                  doc="identical samples reported as stuck; 0: off (1 would flag every sample)")
    return {**DEVICE_SCHEMA, "stuck_cycles": stuck, **own}


def _device_name(spec: Mapping[str, Any], name: str | None, key_prefix: str) -> str:
    dev_name = spec.get("name", name)
    if name is not None and "name" in spec and spec["name"] != name:
        raise HalConfigError(f"device table '{name}' sets a different name {spec['name']!r}", key=key_prefix)
    if not isinstance(dev_name, str) or not dev_name or "/" in dev_name:
        raise HalConfigError(f"device name {dev_name!r} is not allowed", key=f"{key_prefix}.name",
                             allowed="a non-empty string without '/'")
    return dev_name


def _check_common(values: dict[str, Any], key: str, dev_name: str) -> None:
    if values["transmission"] == "periodic" and "rate_hz" not in values:
        raise HalConfigError("periodic transmission needs rate_hz", key=f"{key}.rate_hz", device=dev_name,
                             allowed="> 0 Hz")
    if values["stuck_cycles"] == 1:
        raise HalConfigError("stuck_cycles 1 would flag every sample", key=f"{key}.stuck_cycles",
                             device=dev_name, allowed="0 (off) or an integer >= 2")


def parse_device_config(spec: Mapping[str, Any] | DeviceConfig, *, fd: bool = False, name: str | None = None,
                        key_prefix: str = "devices") -> DeviceConfig:
    """Validate one device table (the common keys, then its type's keys and checks).

    Parameters
    ----------
    spec : mapping
        Device table (see module docstring).
    fd : bool
        Use the CAN FD layouts.
    name : str, optional
        Name if the table comes from a mapping ``name -> table``.
    key_prefix : str
        Dotted prefix for error messages.
    """
    if isinstance(spec, DeviceConfig):
        return spec
    if not isinstance(spec, Mapping):
        raise HalConfigError(f"device entry {spec!r} is not a table", key=key_prefix,
                             allowed="a table with type, name, node_id, ...")
    dev_name = _device_name(spec, name, key_prefix)
    key = f"{key_prefix}.{dev_name}"
    entry = device_type(spec.get("type"), key=f"{key}.type", device=dev_name)
    error = hal_error_factory(dev_name)
    values = validate_table(spec, _device_schema(entry.stuck_cycles, entry.schema), key, error,
                            what=f"a {entry.name}")
    _check_common(values, key, dev_name)
    profile = entry.check_profile(values.get("profile"), key=f"{key}.profile", device=dev_name)
    layout = entry.layout_for(profile, fd)
    own = {k: v for k, v in values.items() if k in entry.schema}
    extra = entry.finish(own, layout, key, error) if entry.finish is not None else own
    return entry.config_class(
        type=entry.name, name=dev_name, node_id=values["node_id"], layout=layout,
        transmission=values["transmission"], rate_hz=values.get("rate_hz"),
        timeout_cycles=values["timeout_cycles"], stuck_cycles=values["stuck_cycles"] or None,
        seed=values.get("seed"), raw=dict(spec), profile=profile, **{"heartbeat_hz": 0.0, **extra})


@dataclass(frozen=True)
class SystemConfig:
    """Validated system configuration (see module docstring).

    Attributes
    ----------
    rate_hz : float
        Control cycle rate (SYNC rate), Hz.
    bus : dict
        Bus table passed to :func:`hal.bus.open_bus`.
    fd : bool
        CAN FD bus and layouts.
    bitrate, data_bitrate : float
        Nominal and data bit rates used for the bus-load check, bit/s.
    sync_producer : bool
        The host sends SYNC.
    check_bus_load : bool
        Run the bus-load check in :meth:`HardwareInterface.configure`.
    safe_state_on : frozenset of str
        Event kinds that put the actuators in the safe state.
    devices : tuple of DeviceConfig
        Devices in configuration order.
    """

    rate_hz: float
    bus: dict[str, Any]
    fd: bool
    bitrate: float
    data_bitrate: float
    sync_producer: bool
    check_bus_load: bool
    safe_state_on: frozenset[str]
    devices: tuple[DeviceConfig, ...]

    def device(self, name: str) -> DeviceConfig:
        for dev in self.devices:
            if dev.name == name:
                return dev
        raise HalConfigError(f"no device '{name}'", allowed=", ".join(d.name for d in self.devices))


def _device_entries(devices: Any) -> list[tuple[str | None, Any]]:
    if isinstance(devices, Mapping):
        return [(str(k), v) for k, v in devices.items()]
    if isinstance(devices, Sequence) and not isinstance(devices, (str, bytes)):
        return [(None, v) for v in devices]
    raise HalConfigError(f"devices {devices!r} is neither a list nor a table", key="devices",
                         allowed="a list of device tables or a table name -> device table")


def _bus_table(config: Mapping[str, Any], values: dict[str, Any]) -> tuple[dict[str, Any], bool]:
    bus = dict(values.get("bus") or {})
    fd = Field(bool, doc="CAN FD bus and layouts").check(values.get("fd", bus.get("fd", False)), "bus.fd")
    if "fd" in config and "fd" in bus and bus["fd"] != fd:
        raise HalConfigError("fd differs between the system table and its bus table", key="bus.fd")
    bus["fd"] = fd
    return bus, fd


def _bit_rates(values: dict[str, Any], bus: Mapping[str, Any]) -> tuple[float, float]:
    bitrate = Field(float, gt=0.0, doc="nominal bit rate, bit/s").check(
        values.get("bitrate", bus.get("bitrate", 1_000_000)), "bus.bitrate")
    data_field = Field(float, ge=bitrate, doc="data phase bit rate, bit/s, at least the nominal bit rate")
    data_bitrate = data_field.check(values.get("data_bitrate", bus.get("data_bitrate", 5_000_000)),
                                    "bus.data_bitrate")
    return bitrate, data_bitrate


def _safe_state_on(values: dict[str, Any]) -> frozenset[str]:
    safe = values.get("safe_state_on", FAULT_EVENT_KINDS)
    bad = [k for k in safe if k not in EVENT_KINDS]
    if bad:
        raise HalConfigError(f"safe_state_on {list(safe)!r} is not a list of event kinds",
                             key="safe_state_on", allowed=", ".join(EVENT_KINDS))
    return frozenset(safe)


def _check_unique(dev: DeviceConfig, names: set[str], nodes: dict[int, str], ids: dict[int, str]) -> None:
    if dev.name in names:
        raise HalConfigError(f"device name '{dev.name}' used twice", key="devices", device=dev.name,
                             allowed="unique names")
    if dev.node_id in nodes:
        raise HalConfigError(f"node id {dev.node_id} used by '{nodes[dev.node_id]}' and '{dev.name}'",
                             key=f"devices.{dev.name}.node_id", device=dev.name, allowed="unique node ids")
    for can_id, role in dev.can_ids().items():
        if can_id in ids or can_id in (NMT_ID, SYNC_ID):
            other = ids.get(can_id, "NMT/SYNC")
            raise HalConfigError(f"CAN id of frame '{role}' collides with {other}",
                                 key=f"devices.{dev.name}.node_id", device=dev.name, can_id=can_id)
        ids[can_id] = f"{dev.name}.{role}"
    names.add(dev.name)
    nodes[dev.node_id] = dev.name


def _check_period(dev: DeviceConfig, rate: float) -> None:
    if dev.transmission != "periodic":
        return
    period_cycles = rate / float(dev.rate_hz)  # type: ignore[arg-type]
    needed = math.ceil(period_cycles - 1e-9) + 1
    if dev.timeout_cycles < needed:
        raise HalConfigError(
            f"timeout_cycles {dev.timeout_cycles} is shorter than the transmission period "
            f"({period_cycles:g} cycles at {dev.rate_hz:g} Hz)",
            key=f"devices.{dev.name}.timeout_cycles", device=dev.name, allowed=f">= {needed}")


def _parse_devices(devices: Any, fd: bool, rate: float) -> tuple[DeviceConfig, ...]:
    out: list[DeviceConfig] = []
    names: set[str] = set()
    nodes: dict[int, str] = {}
    ids: dict[int, str] = {}
    for index, (name, entry) in enumerate(_device_entries(devices)):
        prefix = "devices" if name else f"devices[{index}]"
        dev = parse_device_config(entry, fd=fd, name=name, key_prefix=prefix)
        _check_unique(dev, names, nodes, ids)
        _check_period(dev, rate)
        out.append(dev)
    return tuple(out)


def parse_system_config(config: Mapping[str, Any] | SystemConfig) -> SystemConfig:
    """Validate a system configuration (idempotent: a SystemConfig is returned unchanged)."""
    if isinstance(config, SystemConfig):
        return config
    if not isinstance(config, Mapping):
        raise HalConfigError(f"system configuration {config!r} is not a table", allowed="a dict")
    values = validate_table(config, SYSTEM_SCHEMA, "")
    bus, fd = _bus_table(config, values)
    bitrate, data_bitrate = _bit_rates(values, bus)
    rate = values["rate_hz"]
    return SystemConfig(rate_hz=rate, bus=bus, fd=fd, bitrate=bitrate, data_bitrate=data_bitrate,
                        sync_producer=values["sync_producer"], check_bus_load=values["check_bus_load"],
                        safe_state_on=_safe_state_on(values),
                        devices=_parse_devices(values.get("devices", []), fd, rate))


def system_frames(config: Mapping[str, Any] | SystemConfig) -> list[FrameSpec]:
    """Periodic frames of a hal system configuration (as taken by :class:`hal.devices.HardwareInterface`).

    SYNC at ``rate_hz`` (if the host produces it), per device its cyclic frames, the
    commands at ``rate_hz`` and (if ``heartbeat_hz`` > 0) the heartbeat.  Event-driven
    frames (EMCY, NMT) are not periodic and are left out.
    """
    system = parse_system_config(config)
    frames: list[FrameSpec] = []
    secoc = system.bus.get("secoc") if isinstance(system.bus.get("secoc"), Mapping) else None
    added = 0 if secoc is None else 1 + int(secoc.get("freshness_bytes", 2)) + int(secoc.get("mac_bytes", 4))
    if system.sync_producer:
        frames.append(FrameSpec("SYNC", SYNC_ID, 0, system.rate_hz))
    for dev in system.devices:
        for fdef in dev.layout.frames.values():
            if fdef.role == "emergency":
                continue
            if fdef.role == "heartbeat":
                if dev.heartbeat_hz <= 0:
                    continue
                rate = dev.heartbeat_hz
            elif fdef.role == "command":
                rate = system.rate_hz
            else:
                rate = dev.frame_rate_hz(system.rate_hz)
            length = fdef.codec.length
            if added and fdef.codec.is_fd:  # the MAC, freshness and length bytes, padded to a CAN FD length
                length = fd_length(length + added)
            frames.append(FrameSpec(f"{dev.name}.{fdef.codec.name}", fdef.can_id(dev.node_id),
                                    length, rate, fd=fdef.codec.is_fd))
    return frames


def system_bus_load(config: Mapping[str, Any] | SystemConfig) -> BusLoadReport:
    """Worst-case load of a hal system configuration (see :func:`system_frames`)."""
    system = parse_system_config(config)
    return compute_bus_load(system_frames(system), bitrate=system.bitrate,
                            data_bitrate=system.data_bitrate if system.fd else None)
