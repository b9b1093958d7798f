"""The open set of CAN device types: one :class:`DeviceType` entry per type in :data:`DEVICE_TYPES`.

An entry is everything hal needs to know about a device type: its config class and the
schema of its keys (plus a function for the checks across keys), its frame layout, its
host driver class and its emulator class.  The driver class declares the state and command
interface names it exports (``state_interfaces`` / ``command_interfaces``, as a
ros2_control hardware component does); the emulator class declares the plant signals it
samples (``source_signals``).  :class:`~hal.devices.HardwareInterface`,
:func:`~hal.emulators.build_emulators`, the config parser and hfcosim's HIL runner look
types up here and never test classes.

The built-in types (``ft_sensor``, ``motor_driver``) are registered by :mod:`hal.devices`;
a new type joins with one :func:`register_device_type` call (docs/hal.md, "Adding a
device"), or, from an installed package, through the ``hal.devices`` entry point group
(``name = "module:ENTRY"``, where ``ENTRY`` is a :class:`DeviceType` or a callable returning
one), read on the first look-up of a name that is not registered.

Imports nothing of hal but its errors and schema (bottom layer); a class may be given as
``"module:Class"`` and is imported on first use (a driver package need not import its
emulator).
"""

from __future__ import annotations

import importlib
import importlib.metadata
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from .errors import HalConfigError
from .schema import Field

__all__ = ["DeviceType", "DeviceProfile", "DEFAULT_PROFILE", "DEVICE_TYPES", "ENTRY_POINT_GROUP",
           "register_device_type", "unregister_device_type",
           "device_type", "device_type_names", "load_entry_points"]


def _resolve(ref: Any) -> Any:
    if isinstance(ref, str):
        module, _, name = ref.partition(":")
        return getattr(importlib.import_module(module), name)
    return ref


#: Name of the profile every type has: its ``layout`` with its ``driver`` and ``emulator``.
DEFAULT_PROFILE = "coarse"


@dataclass(frozen=True)
class DeviceProfile:
    """A wire format of a device type, chosen per device with the ``profile`` key.

    Parameters
    ----------
    name : str
        The value of the ``profile`` key (``"cia402"``).
    layout : callable
        ``layout(fd) -> DeviceLayout``: the frames of the profile.
    driver, emulator : type or str, optional
        Host driver and emulator classes (or ``"module:Class"``); default: the type's.
    doc : str
        The real device the profile imitates (one line).
    """

    name: str
    layout: Callable[[bool], Any]
    driver: Any = None
    emulator: Any = None
    doc: str = ""


@dataclass(frozen=True)
class DeviceType:
    """One CAN device type.

    Parameters
    ----------
    name : str
        The ``type`` of a device table (``"motor_driver"``).
    config_class : type
        Frozen dataclass derived from :class:`hal.devices.DeviceConfig`.
    schema : mapping of str to Field
        The type's own keys (the common keys of every device are added by the parser).
    layout : callable
        ``layout(fd) -> DeviceLayout``: the frames of the type (classic or FD family).
    driver : type or str
        Host driver class (a :class:`hal.devices.Device`), or ``"module:Class"``.
    emulator : type or str
        Emulator class (a :class:`hal.emulators.Emulator`), or ``"module:Class"``.
    finish : callable, optional
        ``finish(values, layout, key, error) -> dict``: checks across keys and derived
        defaults; returns the keyword arguments of ``config_class`` beyond the common
        ones (default: ``values`` unchanged).
    stuck_cycles : int or None
        Default of ``stuck_cycles`` (None: the stuck check is off).
    doc : str
        One line for listings.
    profiles : mapping of str to DeviceProfile
        Further wire formats besides the default one (:data:`DEFAULT_PROFILE`: ``layout``,
        ``driver``, ``emulator``), chosen per device by the ``profile`` key.
    """

    name: str
    config_class: type
    schema: Mapping[str, Field]
    layout: Callable[[bool], Any]
    driver: Any
    emulator: Any
    finish: Callable[..., dict[str, Any]] | None = None
    stuck_cycles: int | None = None
    doc: str = ""
    profiles: Mapping[str, DeviceProfile] = field(default_factory=dict)
    _cache: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def profile_names(self) -> tuple[str, ...]:
        """The values the ``profile`` key may take (the default first)."""
        return (DEFAULT_PROFILE, *(n for n in self.profiles if n != DEFAULT_PROFILE))

    def check_profile(self, name: Any, *, key: str | None = None, device: str | None = None) -> str:
        """``name`` if it is a profile of this type.

        Raises
        ------
        HalConfigError
            Unknown profile (the message lists the type's profiles).
        """
        if name is None:
            return DEFAULT_PROFILE
        if name not in self.profile_names:
            raise HalConfigError(f"device type {self.name!r} has no profile {name!r}", key=key, device=device,
                                 allowed=", ".join(self.profile_names))
        return str(name)

    def layout_for(self, profile: str, fd: bool) -> Any:
        """The frames of ``profile`` (classic or FD family)."""
        if profile == DEFAULT_PROFILE:
            return self.layout(fd)
        return self.profiles[self.check_profile(profile)].layout(fd)

    def driver_for(self, profile: str = DEFAULT_PROFILE) -> type:
        """The host driver class of ``profile`` (the type's unless the profile names one)."""
        prof = self.profiles.get(profile)
        if prof is None or prof.driver is None:
            return self.driver_class
        key = f"driver:{profile}"
        if key not in self._cache:
            self._cache[key] = _resolve(prof.driver)
        return self._cache[key]

    def emulator_for(self, profile: str = DEFAULT_PROFILE) -> type:
        """The emulator class of ``profile`` (the type's unless the profile names one)."""
        prof = self.profiles.get(profile)
        if prof is None or prof.emulator is None:
            return self.emulator_class
        key = f"emulator:{profile}"
        if key not in self._cache:
            self._cache[key] = _resolve(prof.emulator)
        return self._cache[key]

    @property
    def driver_class(self) -> type:
        """The host driver class (imported on first use if given as a string)."""
        if "driver" not in self._cache:
            self._cache["driver"] = _resolve(self.driver)
        return self._cache["driver"]

    @property
    def emulator_class(self) -> type:
        """The emulator class (imported on first use if given as a string)."""
        if "emulator" not in self._cache:
            self._cache["emulator"] = _resolve(self.emulator)
        return self._cache["emulator"]

    @property
    def state_interfaces(self) -> tuple[str, ...]:
        """State interface names the driver exports (``position``, ``force_x``, ...)."""
        return tuple(self.driver_class.state_interfaces)

    @property
    def command_interfaces(self) -> tuple[str, ...]:
        """Command interface names the driver takes (empty for a sensor)."""
        return tuple(self.driver_class.command_interfaces)

    @property
    def is_actuator(self) -> bool:
        """The driver takes commands."""
        return bool(self.command_interfaces)


#: Registered device types by name (registration order).
DEVICE_TYPES: dict[str, DeviceType] = {}


def register_device_type(entry: DeviceType | None = None, /, *, replace: bool = False,
                         **fields: Any) -> DeviceType:
    """Add a device type to :data:`DEVICE_TYPES` (a :class:`DeviceType` or its fields).

    Raises
    ------
    HalConfigError
        The name is taken (and ``replace`` is false).
    """
    entry = entry if entry is not None else DeviceType(**fields)
    if entry.name in DEVICE_TYPES and not replace:
        raise HalConfigError(f"device type {entry.name!r} is registered already",
                             allowed="a new name, or replace=True")
    DEVICE_TYPES[entry.name] = entry
    return entry


def unregister_device_type(name: str) -> None:
    """Remove device type ``name`` (idempotent; for plug-ins and tests)."""
    DEVICE_TYPES.pop(name, None)


#: Entry point group through which installed packages add device types.
ENTRY_POINT_GROUP = "hal.devices"
_entry_points_read = False


def load_entry_points() -> None:
    """Register the device types that installed packages declare (once per process).

    Raises
    ------
    HalConfigError
        An entry point that cannot be loaded or is neither a :class:`DeviceType` nor a
        callable returning one (the message names the entry point and its package).
    """
    global _entry_points_read
    if _entry_points_read:
        return
    _entry_points_read = True
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in DEVICE_TYPES:
            continue        # a built-in or an explicit registration wins
        dist = getattr(ep, "dist", None)
        origin = f"entry point {ep.name!r} = {ep.value!r}" + (f" of {dist.name}" if dist is not None else "")
        try:
            entry = ep.load()
            if not isinstance(entry, DeviceType) and callable(entry):
                entry = entry()
        except Exception as exc:
            raise HalConfigError(f"cannot load device type from {origin}: {type(exc).__name__}: {exc}") from exc
        if not isinstance(entry, DeviceType):
            raise HalConfigError(f"{origin} is not a hal.registry.DeviceType",
                                 allowed="a DeviceType or a callable returning one")
        if entry.name != ep.name:
            raise HalConfigError(f"{origin} names its type {entry.name!r}", allowed=f"the name {ep.name!r}")
        DEVICE_TYPES[entry.name] = entry


def device_type_names() -> tuple[str, ...]:
    """Names of the registered device types (installed packages' entry points included)."""
    load_entry_points()
    return tuple(DEVICE_TYPES)


def device_type(name: Any, *, key: str | None = None, device: str | None = None) -> DeviceType:
    """The entry of device type ``name``.

    Raises
    ------
    HalConfigError
        Unknown type (the message lists the registered ones).
    """
    entry = DEVICE_TYPES.get(name) if isinstance(name, str) else None
    if entry is None and isinstance(name, str):
        load_entry_points()
        entry = DEVICE_TYPES.get(name)
    if entry is None:
        raise HalConfigError(f"unknown device type {name!r}", key=key, device=device,
                             allowed=", ".join(DEVICE_TYPES))
    return entry
