"""hal: hardware abstraction over CAN for hfcosim.

Owns everything that speaks CAN: the frame specification (DBC files and codecs), buses
and hal's python-can interfaces, the bus-load budget, the config schema, the open registry
of device types, the host drivers with the ros2_control-style HardwareInterface, the
device emulators and fault injection.  May import python-can, cantools and numpy (and
canopen, for the SDO configure step of the CiA 402 profiles, imported where it is used);
never hfcosim (hfcosim imports hal).

* :mod:`hal.schema` -- :class:`~hal.schema.Field` and ``validate_table``, the key specs of every config table;
* :mod:`hal.registry` -- the device types (config, schema, layout, driver, emulator), one entry each;
* :mod:`hal.canfd` -- the CAN FD length table;
* :mod:`hal.interfaces` -- python-can interfaces shipped by hal (``loopback``);
* :mod:`hal.bus` -- :func:`open_bus` from a config table (virtual, loopback, socketcan, remote, any
  python-can interface);
* :mod:`hal.codecs` -- DBC loading and precompiled ``struct`` codecs, byte-identical to cantools;
* :mod:`hal.protocol` -- CANopen-like ids (function code + node id) and device frame layouts;
* :mod:`hal.cia402` -- the CiA 402 drive profile: state machine, object dictionary, PDO mappings, EDS;
* :mod:`hal.busload` -- worst-case bus load of a configuration (classic CAN and CAN FD);
* :mod:`hal.devices` -- host-side drivers and the ros2_control-style :class:`HardwareInterface`;
* :mod:`hal.emulators` -- device emulators that answer on the bus like the hardware;
* :mod:`hal.faults` -- seeded fault injection at the emulator side.
"""

from __future__ import annotations

import importlib
from typing import Any

from .errors import (
    BusLoadError,
    BusLoadWarning,
    HalBusError,
    HalConfigError,
    HalDecodeError,
    HalError,
    HalRangeError,
    HalStateError,
    HalTimeoutError,
)

#: The public names below the errors, by defining module.  They are imported on first
#: use (PEP 562), so that ``import hal.schema`` (as hfcosim's config layer does) loads
#: neither python-can nor cantools.
_LAZY = {
    "open_bus": "bus", "open_log": "bus", "vcan_available": "bus",
    "BusLoadReport": "busload", "FrameSpec": "busload", "compute_bus_load": "busload",
    "MessageCodec": "codecs", "get_codec": "codecs", "load_database": "codecs",
    "FTSensor": "devices", "MotorDriver": "devices", "HardwareInterface": "devices",
    "HardwareState": "devices", "HalEvent": "devices", "system_bus_load": "devices",
    "FTSensorEmulator": "emulators", "MotorDriverEmulator": "emulators", "EmulatorGroup": "emulators",
    "build_emulators": "emulators", "FaultInjector": "faults",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'hal' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"

__all__ = [
    "open_bus",
    "open_log",
    "vcan_available",
    "BusLoadReport",
    "FrameSpec",
    "compute_bus_load",
    "system_bus_load",
    "MessageCodec",
    "get_codec",
    "load_database",
    "FTSensor",
    "MotorDriver",
    "HardwareInterface",
    "HardwareState",
    "HalEvent",
    "FTSensorEmulator",
    "MotorDriverEmulator",
    "EmulatorGroup",
    "build_emulators",
    "FaultInjector",
    "HalError",
    "HalConfigError",
    "HalRangeError",
    "HalDecodeError",
    "HalTimeoutError",
    "HalStateError",
    "HalBusError",
    "BusLoadError",
    "BusLoadWarning",
    "__version__",
]
