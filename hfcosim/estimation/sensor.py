"""The 6-axis force/torque sensor as a co-simulation component (``ft_sensor``).

The measurement model is that of the CAN sensor emulator, :class:`hal.ftmodel.FTSensorModel`:
Gaussian noise (``sigma_force`` N, ``sigma_moment`` N m per axis), bias, rounding to
counts (``counts_per_force``, ``counts_per_moment``; the defaults are those of
``hal/dbc/ft_sensor.dbc``), clipping to the count range, and a sample clock. Between
samples the output holds the last sample, as a host reading the bus does. With
``sigma = 0``, no bias and ``quantise = false`` it passes the true wrench through: this is
the noise-free reference path of the chapter-3 scenarios.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError
from typing import Any

__all__ = ["ForceTorqueSensor", "WRENCH_PORTS"]

#: Port names of a wrench: force (N) and moment (N m) along the sensor axes.
WRENCH_PORTS = ("fx", "fy", "fz", "mx", "my", "mz")

_isfinite = math.isfinite
_COUNT_LIMITS = {0: None, 16: (-32768, 32767), 32: (-2147483648, 2147483647)}


class ForceTorqueSensor(Component):
    """6-axis F/T sensor: true wrench in, sampled measured wrench out.

    Ports
    -----
    inputs : fx, fy, fz (N), mx, my, mz (N m): true wrench in the sensor frame.
    outputs : fx, fy, fz, mx, my, mz: the measured wrench (held between samples);
        ``valid`` (1, or 0 when the true wrench was not finite: the outputs are then
        0, as the real node sends zero counts with its error flag); ``seq``, the number
        of samples taken so far (a new sample when it changes); ``saturated`` (1 when
        an axis was clipped or is beyond the rated range).

    Parameters
    ----------
    name : str
    model_options : dict
        Keyword arguments of :class:`hal.ftmodel.FTSensorModel`.

    Metrics
    -------
    ``<name>.samples``, ``<name>.error_samples``, ``<name>.saturated_samples``.
    """

    config_schema = {
        "sigma_force": Field(float, 0.05, ge=0.0, doc="noise standard deviation per force axis, N"),
        "sigma_moment": Field(float, 0.0025, ge=0.0, doc="noise standard deviation per moment axis, N m"),
        "bias_force": Field("vector", [0.0, 0.0, 0.0], length=3, doc="force bias, N"),
        "bias_moment": Field("vector", [0.0, 0.0, 0.0], length=3, doc="moment bias, N m"),
        "quantise": Field(bool, True, doc="round to counts and clip to the count range"),
        "counts_per_force": Field(float, 50.0, gt=0.0, doc="counts per N (hal/dbc/ft_sensor.dbc: 50)"),
        "counts_per_moment": Field(float, 1000.0, gt=0.0, doc="counts per N m (hal/dbc/ft_sensor.dbc: 1000)"),
        "count_bits": Field(int, 16, choices=(0, 16, 32), doc="signed width of a count; 0: unlimited"),
        "force_range": Field(float, 0.0, ge=0.0, doc="rated range per force axis, N; 0: none"),
        "moment_range": Field(float, 0.0, ge=0.0, doc="rated range per moment axis, N m; 0: none"),
        "sample_rate": Field(float, 1000.0, gt=0.0, doc="samples per second, Hz"),
        "seed": Field(int, 0, ge=0, doc="seed of the noise generator"),
        "kernel": Field(str, "auto", choices=("auto", "c", "python"),
                        doc="per-step path: compiled C when it builds (auto), required (c), or Python"),
    }

    stateful = False

    def __init__(self, name: str, kernel: str = "auto", **model_options: Any) -> None:
        super().__init__(name, WRENCH_PORTS, WRENCH_PORTS + ("valid", "seq", "saturated"), feedthrough=True)
        from hal.errors import HalConfigError
        from hal.ftmodel import FTSensorModel
        options = {"block": 1024, **model_options}
        try:
            self.model = FTSensorModel(**options)
        except HalConfigError as exc:
            raise ConfigError(f"component {name!r}: {exc}") from None
        self.samples = self.error_samples = self.saturated_samples = 0
        if kernel not in ("auto", "c", "python"):
            raise ConfigError(f"component {name!r}: kernel must be one of auto, c, python, got {kernel!r}")
        self.kernel = kernel
        self._fast = True
        self._ck = None

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> ForceTorqueSensor:
        return cls(
            name,
            sigma_force=cfg["sigma_force"], sigma_moment=cfg["sigma_moment"],
            bias_force=cfg["bias_force"], bias_moment=cfg["bias_moment"],
            quantise=cfg["quantise"], counts_per_force=cfg["counts_per_force"],
            counts_per_moment=cfg["counts_per_moment"], count_limits=_COUNT_LIMITS[cfg["count_bits"]],
            force_range=cfg["force_range"] or None, moment_range=cfg["moment_range"] or None,
            sample_rate=cfg["sample_rate"], rng=cfg["seed"], kernel=cfg.get("kernel", "auto"),
        )

    @property
    def ideal(self) -> bool:
        """True when the sensor passes the true wrench through (no noise, bias or rounding)."""
        m = self.model
        return not m.sigma.any() and not m.bias.any() and not m.quantise

    def setup(self, t0: float, h: float) -> None:
        self._sync()  # the noise rows a previous compiled step drew and did not use go back to the model
        # an ideal sensor without a rated range passes finite wrenches through unchanged
        # (the model adds zero bias and zero noise): the per-sample path skips the model
        self._pass = self.ideal and bool(np.isinf(self.model.rated).all())
        self._t0 = t0
        self._last_index = None
        self.samples = 0
        self.error_samples = 0
        self.saturated_samples = 0
        self._held = [0.0] * 6 + [0.0, 0.0, 0.0]
        from ._kernel import SensorKernel
        from .components import _build_kernel
        self._ck = _build_kernel(self, lambda lib: SensorKernel(self, lib, t0, self._pass))

    def _sync(self):
        """Counters and unused noise rows of the compiled step back into the component and the model."""
        ck = self._ck
        if ck is not None:
            self.samples, self.error_samples, self.saturated_samples = ck.counters()
            self.model._rows, self.model._next = ck.unused_rows(), 0
            self._ck = None

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:  # the compiled step: every sample (noise, rounding, clipping, errors)
            if ck.fn(*ck.address, t) == 4:  # NOISE: the block is used up
                self._handback("output", t, 0.0)
            return
        index = self.model.sample_index(t, self._t0)
        if index != self._last_index:
            self._last_index = index
            values = self.u.tolist()
            if self._pass and _isfinite(values[0] + values[1] + values[2] + values[3] + values[4] + values[5]):
                wrench, saturated, error = [v + 0.0 for v in values], False, False
            else:
                wrench, saturated, error = self.model.measure_values(values)
            self.samples += 1
            self.error_samples += error
            self.saturated_samples += saturated
            self._held = wrench + [0.0 if error else 1.0, float(self.samples), 1.0 if saturated else 0.0]
        self.y[:] = self._held

    def _handback(self, phase, t, h):
        """The compiled step's noise block is used up: the next block, and the step again."""
        ck = self._ck
        ck.refill()
        ck.fn(*ck.address, t)

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (``hf_ft_fused``), or None
        (:func:`hfcosim.estimation._kernel.stepper_kernel`)."""
        from ._kernel import stepper_kernel
        ck = self._ck
        return stepper_kernel(self, ForceTorqueSensor.output, "ft", ck and ck.noise.ctypes.data, self._handback)

    def metrics(self) -> dict[str, Any]:
        if self._ck is not None:
            self.samples, self.error_samples, self.saturated_samples = self._ck.counters()
        return {
            f"{self.name}.samples": self.samples,
            f"{self.name}.error_samples": self.error_samples,
            f"{self.name}.saturated_samples": self.saturated_samples,
        }
