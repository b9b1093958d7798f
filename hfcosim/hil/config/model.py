"""What a validated HIL config holds: :class:`HILConfig` and its parts (pure data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hal.registry import device_type

from ..errors import HILConfigError

__all__ = ["Sample", "DeviceMap", "Read", "Write", "HILConfig", "BRIDGE_NAMES"]

#: The bridge components the runner adds (their names must be free in the scenario).
BRIDGE_NAMES = ("hil_in", "hil_out", "hil_plant")


@dataclass(frozen=True)
class Sample:
    """What an emulated device measures on one axis: a plant output or a constant."""

    component: str | None = None
    port: str | None = None
    value: float = 0.0

    @property
    def signal(self) -> str | None:
        """``"component.port"``, or None for a constant."""
        return None if self.component is None else f"{self.component}.{self.port}"

    def __str__(self) -> str:
        return self.signal or repr(self.value)


@dataclass(frozen=True)
class DeviceMap:
    """Plant side of one hal device: what its emulator samples and the plant input it drives.

    Attributes
    ----------
    name, type : str
        Device name and registered type.
    signals : tuple of (str, tuple of Sample)
        Per source signal of the emulator (``position``; ``force``), the sampled axes.
    interfaces : tuple of (str, tuple of str)
        Per source signal, the state interface that reports each axis (``force_x`` ...).
    effort : (str, str) or None
        ``(component, input port)`` driven by the applied effort (actuators only).
    """

    name: str
    type: str
    signals: tuple[tuple[str, tuple[Sample, ...]], ...]
    interfaces: tuple[tuple[str, tuple[str, ...]], ...]
    effort: tuple[str, str] | None = None

    def samples(self) -> list[tuple[str, int, Sample]]:
        """``(signal name, axis index, sample)`` of every sampled axis, in order."""
        return [(name, i, s) for name, axes in self.signals for i, s in enumerate(axes)]

    def sample_of(self, state_interface: str) -> Sample | None:
        """The plant sample a state interface reports (None: measured by the device itself)."""
        for (_, axes), (_, names) in zip(self.signals, self.interfaces, strict=True):
            if state_interface in names:
                return axes[names.index(state_interface)]
        return None

    @property
    def drives_plant(self) -> bool:
        """The emulator's applied effort is an input of the plant."""
        return device_type(self.type).emulator_class.drives_plant


@dataclass(frozen=True)
class Read:
    """Controller input fed by a device quantity: ``device.quantity -> component.port``."""

    device: str
    quantity: str
    target: tuple[str, str]

    def __str__(self) -> str:
        return f"{self.device}.{self.quantity} -> {'.'.join(self.target)}"


@dataclass(frozen=True)
class Write:
    """Device command from a controller output: ``component.port -> device.command``."""

    source: tuple[str, str]
    device: str

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {self.device}.command"


@dataclass
class HILConfig:
    """A validated HIL config (see :mod:`hfcosim.hil.config`).

    Attributes
    ----------
    file : str
        The HIL config file (None for a dict).
    scenario_file : str
        The direct scenario file.
    scenario : dict
        The resolved direct scenario config (:func:`hfcosim.cosim.builder.load_config`).
    run : dict
        The resolved ``[hil]`` table.
    hal : dict
        The hal system table as written.
    system : hal.devices.SystemConfig
        The parsed hal system.
    devices : dict of str to DeviceMap
        Plant mapping of every hal device, in system order (devices without a
        ``[devices]`` table sample zero / a plant at rest).
    reads : list of Read
    writes : list of Write
    faults : dict or None
        ``{"seed", "faults"}`` for :class:`hal.FaultInjector`, None when disabled or absent.
    raw : dict
        The merged TOML document (after ``extends``).
    """

    file: str | None
    scenario_file: str
    scenario: dict[str, Any]
    run: dict[str, Any]
    hal: dict[str, Any]
    system: Any
    devices: dict[str, DeviceMap]
    reads: list[Read]
    writes: list[Write]
    faults: dict[str, Any] | None
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def name(self) -> str:
        """Run name."""
        return self.run.get("name") or f"hil_{self.scenario['scenario']['name']}"

    @property
    def step(self) -> float:
        """Control period = scenario step, s."""
        return float(self.scenario["scenario"]["step"])

    @property
    def drivers(self) -> list[DeviceMap]:
        """Devices whose emulator applies an effort to the plant (motor drivers), in order."""
        return [d for d in self.devices.values() if d.drives_plant]

    @property
    def driven(self) -> list[DeviceMap]:
        """Devices that drive a plant input (``effort`` mapped), in order."""
        return [d for d in self.devices.values() if d.effort is not None]

    def error(self, message: str, key: str) -> HILConfigError:
        """A HILConfigError for ``key`` of this file."""
        return HILConfigError(message, file=self.file, key=key)

    def _plant_order(self) -> list[DeviceMap]:
        # drivers first, then the other devices (the order of the bridge ports)
        drivers = self.drivers
        return drivers + [d for d in self.devices.values() if d not in drivers]

    def plant_components(self) -> list[str]:
        """Components the devices sample or drive (the plant side)."""
        names: list[str] = []
        for d in self._plant_order():
            names += [s.component for _, _, s in d.samples() if s.component]
            if d.effort:
                names.append(d.effort[0])
        return list(dict.fromkeys(names))

    def controller_components(self) -> list[str]:
        """Components that read device states or command devices (the controller side)."""
        names = [r.target[0] for r in self.reads] + [w.source[0] for w in self.writes]
        return list(dict.fromkeys(names))

    def sampled_signals(self) -> list[tuple[str, str]]:
        """Distinct plant outputs sampled by the emulators, as ``(component, port)``."""
        out = [(s.component, s.port) for d in self._plant_order() for _, _, s in d.samples() if s.component]
        return list(dict.fromkeys(out))
