"""Component types that scenario configs can name in ``[components.NAME] type = ...``.

Each type maps to a class with a ``config_schema`` ({key: Field}) and a classmethod
``from_config(name, cfg, context)``.  Classes are imported on first use, so adding a
type is one line here plus the class.
"""

import importlib

from ..errors import ConfigError

__all__ = ["COMPONENT_TYPES", "component_class", "component_schema", "BuildContext"]

COMPONENT_TYPES = {
    "fmu": "hfcosim.cosim.fmu_config:ConfiguredFMU",
    "impedance": "hfcosim.control.impedance:ImpedanceController",
    "ramp": "hfcosim.control.references:Ramp2D",
    "contact_monitor": "hfcosim.cosim.monitors:ContactMonitor",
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
    "passivity_monitor": "hfcosim.cosim.energy:PassivityMonitor",
    "augmented_energy_monitor": "hfcosim.cosim.energy:AugmentedEnergyMonitor",
    "hil_host_read": "hfcosim.hil.bridges:HostReadBridge",
    "hil_host_write": "hfcosim.hil.bridges:HostWriteBridge",
    "hil_plant": "hfcosim.hil.bridges:PlantBridge",
}


def component_class(type_name, where=None, file=None):
    """The class registered for ``type_name``; ConfigError listing the types otherwise."""
    target = COMPONENT_TYPES.get(type_name) if isinstance(type_name, str) else None
    if target is None:
        raise ConfigError(f"unknown component type {type_name!r}; types: "
                          f"{', '.join(sorted(COMPONENT_TYPES))}", file=file,
                          key=f"{where}.type" if where else "type")
    module, _, cls = target.partition(":")
    return getattr(importlib.import_module(module), cls)


def component_schema(type_name, where=None, file=None):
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

    def __init__(self, base_dir, file=None):
        from pathlib import Path
        self.base_dir = Path(base_dir)
        self.file = file

    def error(self, message, key):
        """A ConfigError for ``key`` in this config file."""
        return ConfigError(message, file=self.file, key=key)
