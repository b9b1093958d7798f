"""The plant's side of a HIL run: :class:`DeviceSide` and :class:`FaultTracker`.

The hal emulators of the system, fed from the plant outputs a bridge samples (what each
emulator samples is its registered type's ``source_signals``), and the bookkeeping of
which configured fault injected when.  Imports hal (emulators, faults, protocol) and
hfcosim.hil (errors) only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import can
import numpy as np
from hal.emulators import build_emulators
from hal.faults import FaultInjector
from hal.protocol import NMT_ID, SYNC_ID

from ..errors import hal_errors

__all__ = ["DeviceSide", "FaultTracker", "device_source"]

Reader = Callable[[], float]


def _reader(sample: Any, u: np.ndarray, index: Mapping[tuple[str, str], int]) -> Reader:
    if sample.component is None:
        value = float(sample.value)
        return lambda: value
    i = index[(sample.component, sample.port)]
    return lambda: u[i]


def _vector(readers: Sequence[Reader]) -> Callable[[], tuple[float, ...]]:
    if len(readers) == 3:
        x, y, z = readers
        return lambda: (x(), y(), z())
    return lambda: tuple(r() for r in readers)


def device_source(device_map: Any, u: np.ndarray,
                  index: Mapping[tuple[str, str], int]) -> Callable[[], tuple]:
    """The emulator source of one device: ``() -> (signal, ...)`` read from the sampled plant outputs.

    One entry per source signal of the device's emulator, a number for a one-axis signal
    (``position``), a tuple for a vector (``force``).
    """
    parts = []
    for _, axes in device_map.signals:
        readers = [_reader(s, u, index) for s in axes]
        parts.append(readers[0] if len(readers) == 1 else _vector(readers))
    if len(parts) == 2:
        a, b = parts
        return lambda: (a(), b())
    return lambda: tuple(p() for p in parts)


class FaultTracker:
    """First and last cycle in which each configured fault actually injected something."""

    def __init__(self, injector: FaultInjector | None) -> None:
        self.injector = injector
        self.specs = list(injector.specs) if injector is not None else []
        self.first: list[int | None] = [None] * len(self.specs)
        self.last: list[int | None] = [None] * len(self.specs)
        self._devices: dict[str, tuple[Any, dict[str, int]]] = {}
        if injector is not None:
            for dev in injector.devices:
                self._devices[dev] = (injector.for_device(dev), {})

    def update(self, cycle: int) -> None:
        """Attribute count increases since the last call to the specs active in ``cycle``."""
        for dev, (df, prev) in self._devices.items():
            counts = df.counts
            if counts == prev:
                continue
            for kind, n in counts.items():
                if n != prev.get(kind, 0):
                    for i, s in enumerate(self.specs):
                        if s.device == dev and s.kind == kind and (s.active(cycle) or s.active(cycle - 1)):
                            if self.first[i] is None:
                                self.first[i] = cycle
                            self.last[i] = cycle
            self._devices[dev] = (df, dict(counts))

    @property
    def counts(self) -> dict[str, int]:
        return self.injector.counts if self.injector is not None else {}

    def total(self) -> int:
        return self.injector.total() if self.injector is not None else 0


class DeviceSide:
    """The hal emulators of the system, sampling the plant through a bridge's input array.

    Parameters
    ----------
    cfg : HILConfig
    bus : can.BusABC
        The emulators' bus endpoint (not closed here).
    u : ndarray
        The bridge's inputs: the sampled plant outputs, in ``sample_ports`` order.
    sample_index : dict
        ``(component, port) -> index into u``.
    faults : dict or None
        Fault configuration for :class:`hal.FaultInjector`.
    """

    def __init__(self, cfg: Any, bus: can.BusABC, u: np.ndarray, sample_index: Mapping[tuple[str, str], int],
                 faults: dict[str, Any] | None = None) -> None:
        self.cfg = cfg
        sources = {d.name: device_source(d, u, sample_index) for d in cfg.devices.values()}
        with hal_errors(cfg.file, "hal"):
            self.injector = FaultInjector(faults) if faults else None
            self.emus = build_emulators(cfg.system, sources, bus=bus, faults=self.injector,
                                        seed=cfg.run.get("seed"))
        self.tracker = FaultTracker(self.injector)
        self.effort_emulators = [self.emus[d.name] for d in cfg.driven]
        self.drivers = [self.emus[d.name] for d in cfg.drivers]
        self._by_id = {cid: e for e in self.emus for cid in e.rx_ids}
        self._all = list(self.emus)
        self._sync_id, self._nmt_id = SYNC_ID, NMT_ID
        self.tracking = self.injector is not None
        self.command_ids = {cid: e.name for e in self.drivers for cid in e.rx_ids}

    def poll(self) -> int:
        return self.emus.poll()

    def handle(self, msg: can.Message) -> None:
        """Dispatch one frame (SYNC and NMT to every emulator)."""
        cid = msg.arbitration_id
        if cid == self._sync_id or cid == self._nmt_id:
            for emu in self._all:
                emu.handle_message(msg)
        else:
            emu = self._by_id.get(cid)
            if emu is not None:
                emu.handle_message(msg)

    @property
    def any_operational(self) -> bool:
        return any(e.operational for e in self._all)

    @property
    def all_operational(self) -> bool:
        return all(e.operational for e in self._all)

    def advance(self, t: float) -> None:
        self.emus.advance(t)

    def applied(self) -> list[float]:
        """Applied effort of every driver that drives a plant input (N m or N)."""
        return [e.applied_effort for e in self.effort_emulators]

    def driver_efforts(self) -> tuple[float, ...]:
        return tuple([e.applied_effort for e in self.drivers])

    def shutdown(self) -> None:
        self.emus.shutdown()
