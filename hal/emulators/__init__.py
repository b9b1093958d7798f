"""Device emulators that answer on the bus like the real hardware.

:class:`FTSensorEmulator` and :class:`MotorDriverEmulator` are driven
deterministically (``poll()``, ``on_sync()``, ``advance(t)``); an
:class:`EmulatorGroup` drives several emulators that share one bus and
dispatches the received frames to them.  :func:`build_emulators` creates the
emulators of a whole system configuration, each of the class its device type names in
:mod:`hal.registry`.

Owns the device side of the bus; imports hal.devices (configs), hal.bus, hal.faults,
hal.ftmodel and the bottom layer of hal, never hfcosim.
"""

from __future__ import annotations

from typing import Any, Callable, Iterator, Mapping

import can

from ..bus import open_bus
from ..devices.config import SystemConfig, parse_system_config
from ..errors import HalConfigError
from ..faults import FaultInjector
from ..protocol import NMT_ID, SYNC_ID
from ..registry import device_type
from .base import Emulator, make_rng
from .ft_sensor import FTSensorEmulator, WrenchSource
from .motor_driver import MotorDriverEmulator, PlantState

__all__ = [
    "Emulator",
    "FTSensorEmulator",
    "MotorDriverEmulator",
    "EmulatorGroup",
    "build_emulators",
    "WrenchSource",
    "PlantState",
    "make_rng",
]


class EmulatorGroup:
    """Several emulators on one shared bus, driven together.

    Parameters
    ----------
    emulators : iterable of Emulator
        Emulators; if ``bus`` is given they must all send on it.
    bus : can.BusABC, optional
        Shared bus: :meth:`poll` reads it once and dispatches each frame by id
        (NMT and SYNC to all).  Without it every emulator polls its own bus.
    owns_bus : bool
        :meth:`shutdown` closes ``bus``.
    faults : FaultInjector, optional
        Kept for :attr:`fault_counts`.
    """

    def __init__(self, emulators: Any, bus: can.BusABC | None = None, *, owns_bus: bool = False,
                 faults: FaultInjector | None = None) -> None:
        self.emulators: dict[str, Emulator] = {}
        for emu in emulators:
            if emu.name in self.emulators:
                raise HalConfigError(f"two emulators named '{emu.name}'", device=emu.name,
                                     allowed="unique names")
            if bus is not None and emu.bus is not bus:
                raise HalConfigError("an emulator of a shared-bus group sends on another bus",
                                     device=emu.name)
            self.emulators[emu.name] = emu
        self.bus = bus
        self._owns_bus = owns_bus
        self.faults = faults
        self._by_id: dict[int, Emulator] = {cid: e for e in self.emulators.values() for cid in e.rx_ids}
        self._all = list(self.emulators.values())
        self._closed = False

    def __getitem__(self, name: str) -> Emulator:
        return self.emulators[name]

    def __iter__(self) -> Iterator[Emulator]:
        return iter(self._all)

    def __len__(self) -> int:
        return len(self._all)

    def poll(self) -> int:
        """Handle all frames waiting on the bus (or on each emulator's bus); return how many."""
        if self._closed:
            return 0
        if self.bus is None:
            return sum(e.poll() for e in self._all)
        n = 0
        recv, by_id, everyone = self.bus.recv, self._by_id, self._all
        while True:
            msg = recv(timeout=0.0)
            if msg is None:
                return n
            n += 1
            cid = msg.arbitration_id
            if cid == SYNC_ID or cid == NMT_ID:
                for emu in everyone:
                    emu.handle_message(msg)
            else:
                emu = by_id.get(cid)
                if emu is not None:
                    emu.handle_message(msg)

    def on_sync(self) -> None:
        """Every operational SYNC-mode emulator transmits one cycle (as if a SYNC was received)."""
        for emu in self._all:
            if emu.operational and emu.config.transmission == "sync":
                emu.on_sync()

    def advance(self, t: float) -> None:
        """Advance every emulator to absolute time ``t`` (s)."""
        for emu in self._all:
            emu.advance(t)

    def start(self) -> None:
        """Put every emulator in NMT operational."""
        for emu in self._all:
            emu.start()

    @property
    def fault_counts(self) -> dict[str, dict[str, int]]:
        """Injected faults per device and kind."""
        return self.faults.counts if self.faults is not None else {}

    def shutdown(self) -> None:
        """Shut every emulator down and close an owned bus. Safe to call repeatedly."""
        if self._closed:
            return
        self._closed = True
        for emu in self._all:
            emu.shutdown()
        if self.bus is not None and self._owns_bus:
            self.bus.shutdown()

    def __enter__(self) -> "EmulatorGroup":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.shutdown()


def build_emulators(
    config: Mapping[str, Any] | SystemConfig,
    sources: Mapping[str, Callable[[], Any]] | None = None,
    *,
    bus: can.BusABC | None = None,
    faults: FaultInjector | Mapping[str, Any] | list | None = None,
    seed: int | None = None,
    autostart: bool = False,
) -> EmulatorGroup:
    """Emulators for every device of a system configuration, on one shared bus.

    Parameters
    ----------
    config : mapping or SystemConfig
        The same system configuration the host uses.
    sources : mapping, optional
        Device name -> callback: a wrench source ``() -> (force, moment)`` for
        F/T sensors, a plant state ``() -> (position, velocity)`` for motor
        drivers.  Devices without one get a zero wrench / a plant at rest.
    bus : can.BusABC, optional
        Shared bus; default: a new bus opened from ``config["bus"]`` (same
        channel as the host's), owned by the group.
    faults : FaultInjector or fault configuration, optional
        Faults to inject (device names are checked).
    seed : int, optional
        Noise seed for devices without their own ``seed`` (default 0).
    autostart : bool
        Start the emulators operational.
    """
    system = parse_system_config(config)
    sources = dict(sources or {})
    unknown = sorted(set(sources) - {d.name for d in system.devices})
    if unknown:
        raise HalConfigError(f"sources for unknown devices {unknown}",
                             allowed=", ".join(d.name for d in system.devices))
    injector = faults if isinstance(faults, FaultInjector) or faults is None else FaultInjector(faults)
    if injector is not None:
        injector.check_devices(d.name for d in system.devices)
    owns = bus is None
    shared = open_bus(system.bus) if bus is None else bus
    emulators: list[Emulator] = []
    try:
        for dev in system.devices:
            df = injector.for_device(dev.name) if injector is not None else None
            rng = None if dev.seed is not None else (seed if seed is not None else 0)
            cls = device_type(dev.type).emulator_for(dev.profile)
            emulators.append(cls(shared, dev, sources.get(dev.name), faults=df, rng=rng, autostart=autostart))
    except Exception:
        if owns:
            shared.shutdown()
        raise
    return EmulatorGroup(emulators, shared, owns_bus=owns, faults=injector)
