"""Emulator of the 6-axis force/torque sensor node."""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import can
import numpy as np

from ..devices.ft_sensor import FTSensorConfig
from ..errors import HalConfigError
from ..faults import DeviceFaults, FaultInjector
from ..ftmodel import FTSensorModel
from ..protocol import FrameDef
from .base import Emulator

__all__ = ["WrenchSource", "FTSensorEmulator"]

#: ``() -> (force[3], moment[3])``: true wrench in the sensor frame, N and N m.
WrenchSource = Callable[[], tuple[Sequence[float], Sequence[float]]]


def _zero_wrench() -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


class FTSensorEmulator(Emulator):
    """F/T sensor that answers on the bus as the real node would.

    Each sample: ``wrench_source()`` gives the true wrench (N, N m, sensor
    frame); the emulator adds the bias and Gaussian noise (``sigma_force``
    N and ``sigma_moment`` N m per axis, from a seeded numpy Generator),
    quantises to integer counts with the DBC's counts per unit (round half to
    even), clips to the count range and sets ``Saturated`` when an axis is
    beyond the rated range or clipped.  A non-finite source value sets
    ``Error`` and sends zero counts.

    Parameters
    ----------
    bus : can.BusABC or mapping
        Bus to answer on.
    config : FTSensorConfig or mapping
        Device table (``sigma_force``, ``sigma_moment``, ``bias_force``,
        ``bias_moment``, ``force_range``, ``moment_range``, ``transmission``,
        ``rate_hz``, ``seed``, ...).
    wrench_source : callable, optional
        ``() -> (force[3], moment[3])``; default: zero wrench.
    fd, faults, rng, autostart
        See :class:`~hal.emulators.base.Emulator`.
    """

    config: FTSensorConfig
    device_type = "ft_sensor"
    #: The source returns ``(force, moment)``: 3 + 3 axes, reported as these state interfaces.
    source_signals = (("force", ("force_x", "force_y", "force_z")),
                      ("moment", ("moment_x", "moment_y", "moment_z")))

    def __init__(self, bus: can.BusABC | Mapping[str, Any], config: FTSensorConfig | Mapping[str, Any],
                 wrench_source: WrenchSource | None = None, *, fd: bool | None = None,
                 faults: DeviceFaults | FaultInjector | None = None,
                 rng: np.random.Generator | int | None = None,
                 autostart: bool = False) -> None:
        super().__init__(bus, config, fd=fd, faults=faults, rng=rng, autostart=autostart)
        self.wrench_source: WrenchSource = wrench_source or _zero_wrench
        cfg = self.config
        frames = list(self.layout.frames.values())
        self._frames: list[tuple[FrameDef, slice]] = []
        specs = []
        axis = 0
        for fdef in frames:
            n = len(fdef.measurement)
            specs += [fdef.codec.signals[fdef.codec.index(name)] for name in fdef.measurement]
            self._frames.append((fdef, slice(axis, axis + n)))
            axis += n
        if len({s.scale for s in specs[:3]}) != 1 or len({s.scale for s in specs[3:]}) != 1 \
                or len({(s.raw_min, s.raw_max) for s in specs}) != 1:
            raise HalConfigError("the F/T layout must use one scale for the forces, one for the "
                                 "moments and one count range", device=self.name)
        #: the sensor model (noise, bias, quantisation): the same one the co-simulation uses
        self.model = FTSensorModel(
            sigma_force=cfg.sigma_force, sigma_moment=cfg.sigma_moment,
            bias_force=cfg.bias_force, bias_moment=cfg.bias_moment,
            counts_per_force=cfg.counts_per_force or 1.0 / specs[0].scale,
            counts_per_moment=cfg.counts_per_torque or 1.0 / specs[3].scale,
            count_limits=(int(specs[0].raw_min), int(specs[0].raw_max)),
            force_range=cfg.force_range, moment_range=cfg.moment_range,
            sample_rate=cfg.rate_hz or 1000.0, rng=self.rng, block=1)
        #: counts profile: counts per unit of each axis (the frames carry counts, the model N and N m)
        self._counts = (None if cfg.counts_per_force is None else
                        (cfg.counts_per_force,) * 3 + (cfg.counts_per_torque,) * 3)
        self._modulus = frames[0].counter_modulus or 256
        self._last_wrench: list | None = None
        self._last_flags = (0, 0)
        self._error_bits = 0
        #: last measured wrench (after bias, noise and quantisation), N and N m
        self.last_wrench = [0.0] * 6

    def set_error(self, active: bool = True) -> None:
        """Set or clear the sensor's Error flag (a broken gauge)."""
        self._error_bits = 1 if active else 0

    def _sample(self) -> tuple[list, int, int]:
        try:
            force, moment = self.wrench_source()
            true = [float(v) for v in force] + [float(v) for v in moment]
            if len(true) != 6:
                raise ValueError("a wrench has 3 force and 3 moment components")
        except Exception:  # noqa: BLE001 - a broken plant callback makes the sensor report an error
            return [0.0] * 6, 0, 1
        wrench, saturated, error = self.model.measure_values(true)
        return wrench, int(saturated), int(error)

    def _make_frames(self, cycle: int, silent: bool = False) -> list[tuple[FrameDef, tuple]]:
        faults = self.faults
        if not faults.specs:   # no faults configured: no fault bits, never stuck
            error = self._error_bits
            values, saturated, src_error = self._sample()
            self._last_wrench, self._last_flags = values, (saturated, src_error)
        else:
            error = self._error_bits or (1 if faults.fault_bits(cycle) else 0)
            if self._last_wrench is not None and faults.stuck(cycle):
                values, (saturated, src_error) = self._last_wrench, self._last_flags
            else:
                values, saturated, src_error = self._sample()
                self._last_wrench, self._last_flags = values, (saturated, src_error)
        error = int(bool(error or src_error))
        self.last_wrench = values
        counter = cycle % self._modulus
        if self._counts is not None:
            values = [round(v * c) for v, c in zip(values, self._counts)]
        out = []
        for fdef, sl in self._frames:
            out.append((fdef, (*values[sl], counter, saturated, 0, error)))
        return out
