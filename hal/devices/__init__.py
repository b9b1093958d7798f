"""Host-side drivers and the ros2_control-style :class:`HardwareInterface`.

The controller side of a HIL run uses only this package: it configures a
:class:`HardwareInterface` from a system table, activates it, and calls
``sync()``, ``read()`` and ``write()`` once per control cycle.

Owns the device config (:mod:`.config`), the driver base (:mod:`.base`), the
built-in drivers with their config classes and schemas (:mod:`.ft_sensor`,
:mod:`.motor_driver`) and registers the built-in device types in
:data:`hal.registry.DEVICE_TYPES` (their emulators named as ``"module:Class"``,
so this package never imports :mod:`hal.emulators`).  May import hal's bottom
layer (errors, schema, registry, protocol, codecs, busload, bus), never
:mod:`hal.emulators` or hfcosim.
"""

import functools

from .base import Device, HalEvent
from ..protocol import cia402_layout, ft_counts_layout, ft_sensor_layout, motor_driver_layout
from ..registry import DeviceProfile, DeviceType, register_device_type
from .config import (
    EVENT_KINDS,
    FAULT_EVENT_KINDS,
    DeviceConfig,
    SystemConfig,
    parse_device_config,
    parse_system_config,
    system_bus_load,
    system_frames,
)
from .ft_sensor import FT_SENSOR_SCHEMA, FTSensor, FTSensorConfig, FTState, finish_ft_sensor
from .hardware_interface import HardwareInterface, HardwareState, LifecycleState
from .motor_driver import MOTOR_DRIVER_SCHEMA, MotorDriver, MotorDriverConfig, MotorState, finish_motor_driver

register_device_type(DeviceType(
    name="ft_sensor", config_class=FTSensorConfig, schema=FT_SENSOR_SCHEMA, finish=finish_ft_sensor,
    layout=ft_sensor_layout, driver=FTSensor, emulator="hal.emulators.ft_sensor:FTSensorEmulator",
    stuck_cycles=20, doc="6-axis force/torque sensor",
    profiles={"counts": DeviceProfile(
        "counts", ft_counts_layout,
        doc="integer counts with the calibration's counts per N and per N m (ATI Net F/T, Axia)")}), replace=True)
register_device_type(DeviceType(
    name="motor_driver", config_class=MotorDriverConfig, schema=MOTOR_DRIVER_SCHEMA,
    finish=finish_motor_driver,
    layout=motor_driver_layout, driver=MotorDriver, emulator="hal.emulators.motor_driver:MotorDriverEmulator",
    stuck_cycles=25, doc="joint torque or cable winch driver",
    profiles={
        "cia402": DeviceProfile(
            "cia402", functools.partial(cia402_layout, winch=False), driver="hal.devices.cia402:Cia402Drive",
            emulator="hal.emulators.cia402:Cia402DriveEmulator",
            doc="CiA 402 servo drive, cyclic synchronous torque (mode 10), encoder counts"),
        "cia402_winch": DeviceProfile(
            "cia402_winch", functools.partial(cia402_layout, winch=True), driver="hal.devices.cia402:Cia402Drive",
            emulator="hal.emulators.cia402:Cia402DriveEmulator",
            doc="CiA 402 cable-winch drive, cyclic synchronous tension (mode -10) from a load cell"),
    }), replace=True)

__all__ = [
    "Device",
    "HalEvent",
    "EVENT_KINDS",
    "FAULT_EVENT_KINDS",
    "DeviceConfig",
    "FTSensorConfig",
    "MotorDriverConfig",
    "SystemConfig",
    "parse_device_config",
    "parse_system_config",
    "system_frames",
    "system_bus_load",
    "FTSensor",
    "FTState",
    "MotorDriver",
    "MotorState",
    "HardwareInterface",
    "HardwareState",
    "LifecycleState",
]
