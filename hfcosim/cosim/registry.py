"""Component types that scenario configs can name in ``[components.NAME] type = ...``.

Each type maps to a :class:`~hfcosim.cosim.component.Component` subclass with a
``config_schema`` ({key: Field}) and a classmethod ``from_config(name, cfg, context)``.
The built-in types are :data:`COMPONENT_TYPES` (imported on first use); installed
packages add types through the ``hfcosim.components`` entry point group, code through
:func:`register_component_type`, and a config may name a class by import path
(``type = "mylab.controllers:AdmittanceController"``) -- see :mod:`.plugins`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import ConfigError
from .plugins import Registry

if TYPE_CHECKING:
    import os

    from ..config import Field
    from .component import Component

__all__ = ["COMPONENT_TYPES", "COMPONENTS", "component_class", "component_schema", "register_component_type",
           "BuildContext"]

COMPONENT_TYPES: dict[str, str] = {
    "fmu": "hfcosim.fmu.config:ConfiguredFMU",
    "impedance": "hfcosim.control.impedance:ImpedanceController",
    "ramp": "hfcosim.control.references:Ramp2D",
    "contact_monitor": "hfcosim.monitors.contact:ContactMonitor",
    "ft_sensor": "hfcosim.estimation.sensor:ForceTorqueSensor",
    "wrench_filter": "hfcosim.estimation.components:WrenchFilter",
    "contact_estimator": "hfcosim.estimation.components:ContactEstimator",
    "cog_estimator": "hfcosim.estimation.components:CogEstimator",
    "cable_pvfc": "hfcosim.control.cable_pvfc:CablePVFCController",
    "cable_computed_torque": "hfcosim.control.cable_baselines:CableComputedTorqueController",
    "pic": "hfcosim.control.pic:PassiveImpedanceController",
    "rpic": "hfcosim.control.rpic:RobustPassiveImpedanceController",
    "pric": "hfcosim.control.pric:ObserverPassiveImpedanceController",
    "pvfc": "hfcosim.control.pvfc:PassiveVelocityFieldController",
    "impedance_reference": "hfcosim.control.observer:ImpedanceReference",
    "passivity_monitor": "hfcosim.monitors.energy:PassivityMonitor",
    "augmented_energy_monitor": "hfcosim.monitors.energy:AugmentedEnergyMonitor",
    "hil_host_read": "hfcosim.hil.bridges:HostReadBridge",
    "hil_host_write": "hfcosim.hil.bridges:HostWriteBridge",
    "hil_plant": "hfcosim.hil.bridges:PlantBridge",
}


def _check_component_class(obj: Any, name: str) -> None:
    from .component import Component
    if not (isinstance(obj, type) and issubclass(obj, Component)):
        what = obj.__qualname__ if isinstance(obj, type) else f"a {type(obj).__name__}"
        raise TypeError(f"is {what}, not a subclass of hfcosim.cosim.Component")
    schema = getattr(obj, "config_schema", None)
    if not isinstance(schema, dict):
        raise TypeError(f"({obj.__qualname__}) has no config_schema dict of hfcosim.config.Field")
    if not callable(getattr(obj, "from_config", None)):
        raise TypeError(f"({obj.__qualname__}) has no classmethod from_config(name, cfg, context)")


#: The component-type registry: built-ins, entry points (``hfcosim.components``),
#: :func:`register_component_type`, import paths.
COMPONENTS = Registry("component type", COMPONENT_TYPES, "hfcosim.components", _check_component_class,
                      command="hfcosim components list")


def register_component_type(name: str, cls: type[Component] | str, *, replace: bool = False) -> None:
    """Make ``cls`` (a Component subclass or ``"module:Class"``) available as ``type = name``."""
    COMPONENTS.register(name, cls, replace=replace)


def component_class(type_name: str, where: str | None = None, file: str | None = None) -> type[Component]:
    """The class of ``type_name``; ConfigError listing the types otherwise."""
    return COMPONENTS.resolve(type_name, key=f"{where}.type" if where else "type", file=file)


def component_schema(type_name: str, where: str | None = None, file: str | None = None) -> dict[str, Field]:
    """The config schema ({key: Field}) of a component type."""
    return component_class(type_name, where, file).config_schema


class BuildContext:
    """What a component needs from the scenario to build itself.

    Attributes
    ----------
    base_dir : pathlib.Path
        Folder of the config file; relative paths in the config are relative to it.
    file : str or None
        The config file, for error messages.
    """

    def __init__(self, base_dir: str | os.PathLike[str], file: str | None = None) -> None:
        from pathlib import Path
        self.base_dir = Path(base_dir)
        self.file = file

    def error(self, message: str, key: str) -> ConfigError:
        """A ConfigError for ``key`` in this config file."""
        return ConfigError(message, file=self.file, key=key)
