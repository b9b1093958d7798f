"""Measurement model of a 6-axis force/torque sensor (numpy only).

The core shared by the CAN sensor emulator (:mod:`hal.emulators.ft_sensor`) and the
co-simulation sensor component (``hfcosim.estimation.sensor``).  One sample of a true
wrench ``w = (Fx, Fy, Fz, Tx, Ty, Tz)`` (sensor frame, N and N m) is::

    measured = w + bias + sigma * n,     n ~ N(0, I6) from a seeded numpy Generator
    counts   = round(measured / lsb)     round half to even (numpy.round)
    counts   = clip(counts, count_min, count_max)
    wrench   = counts * lsb

with ``sigma = (sigma_force,) * 3 + (sigma_moment,) * 3`` and
``lsb = (1/counts_per_force,) * 3 + (1/counts_per_moment,) * 3``.  ``saturated`` is set
when an axis was clipped or ``|measured|`` exceeds the rated range; a non-finite true
value sets ``error`` and gives zero counts (as the real node does).  The standard normal
draws are taken six per sample in axis order, so the stream is the same whether samples
are drawn one at a time or in blocks.

Without quantisation (``quantise=False``) ``wrench = measured`` and ``counts`` are the
rounded values (for display only).

The effective measurement noise variance of an axis, for filter design, is
``sigma^2 + lsb^2 / 12`` (uniform rounding error) when quantising, else ``sigma^2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import HalConfigError

__all__ = ["FTSample", "FTSensorModel", "INT16_LIMITS", "INT32_LIMITS"]

#: Count range of a signed 16-bit signal (classic-CAN layout, ``hal/dbc/ft_sensor.dbc``).
INT16_LIMITS = (-32768, 32767)
#: Count range of a signed 32-bit signal (CAN FD layout, ``hal/dbc/ft_sensor_fd.dbc``).
INT32_LIMITS = (-2147483648, 2147483647)


@dataclass(frozen=True)
class FTSample:
    """One sensor sample.

    Attributes
    ----------
    counts : numpy.ndarray of int64, shape (6,)
        Raw counts ``Fx, Fy, Fz, Tx, Ty, Tz``.
    wrench : numpy.ndarray, shape (6,)
        Measured wrench in the sensor frame, N and N m.
    saturated : bool
        An axis was clipped to the count range or beyond the rated range.
    error : bool
        The true wrench was not finite; counts are zero.
    """

    counts: np.ndarray
    wrench: np.ndarray
    saturated: bool
    error: bool


def _number(value, name, minimum=None, strict=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise HalConfigError(f"{name} = {value!r} is not a number", key=name, allowed="a finite number")
    value = float(value)
    if not math.isfinite(value):
        raise HalConfigError(f"{name} = {value!r} is not finite", key=name, allowed="a finite number")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise HalConfigError(f"{name} = {value!r} is too small", key=name,
                             allowed=f"{'>' if strict else '>='} {minimum}")
    return value


def _vector3(value, name):
    try:
        items = list(value)
    except TypeError:
        raise HalConfigError(f"{name} = {value!r} is not a 3-vector", key=name, allowed="[x, y, z]") from None
    if len(items) != 3:
        raise HalConfigError(f"{name} has {len(items)} elements", key=name, allowed="[x, y, z]")
    return [_number(v, name) for v in items]


class FTSensorModel:
    """Noise, bias, quantisation and sampling of a 6-axis F/T sensor.

    Parameters
    ----------
    sigma_force, sigma_moment : float
        Standard deviation of the Gaussian noise per axis, N and N m (>= 0).
    bias_force, bias_moment : sequence of 3 floats
        Constant offsets added to every sample, N and N m.
    counts_per_force, counts_per_moment : float
        Scale of the counts, counts per N and per N m (> 0); the LSB is the inverse.
        The defaults are those of the classic-CAN layout (``hal/dbc/ft_sensor.dbc``).
    quantise : bool
        Round to counts and clip to ``count_limits``; False passes the noisy value on.
    count_limits : (int, int) or None
        Smallest and largest count; None: unlimited.
    force_range, moment_range : float or None
        Rated range per axis, N and N m; beyond it ``saturated`` is set.
    sample_rate : float
        Samples per second, Hz (> 0).
    rng : numpy.random.Generator or int or None
        Noise generator or a seed for one (``numpy.random.default_rng``).
    block : int
        Standard normals drawn from ``rng`` at a time (>= 1).  Larger blocks are faster
        and give the same values, but draw ahead: use 1 when ``rng`` is shared.

    Raises
    ------
    hal.errors.HalConfigError
        For a non-finite, negative or otherwise invalid setting.
    """

    def __init__(self, sigma_force: float = 0.05, sigma_moment: float = 0.0025,
                 bias_force: Sequence[float] = (0.0, 0.0, 0.0),
                 bias_moment: Sequence[float] = (0.0, 0.0, 0.0),
                 counts_per_force: float = 50.0, counts_per_moment: float = 1000.0, quantise: bool = True,
                 count_limits: tuple[int, int] | None = INT16_LIMITS, force_range: float | None = None,
                 moment_range: float | None = None, sample_rate: float = 1000.0,
                 rng: np.random.Generator | int | None = None, block: int = 1) -> None:
        self.sigma_force = _number(sigma_force, "sigma_force", 0.0)
        self.sigma_moment = _number(sigma_moment, "sigma_moment", 0.0)
        self.bias = np.array(_vector3(bias_force, "bias_force") + _vector3(bias_moment, "bias_moment"))
        self.counts_per_force = _number(counts_per_force, "counts_per_force", 0.0, strict=True)
        self.counts_per_moment = _number(counts_per_moment, "counts_per_moment", 0.0, strict=True)
        self.quantise = bool(quantise)
        if count_limits is not None:
            lo, hi = count_limits
            if not (isinstance(lo, (int, np.integer)) and isinstance(hi, (int, np.integer)) and lo < hi):
                raise HalConfigError(f"count_limits = {count_limits!r}", key="count_limits",
                                     allowed="(min, max) integers with min < max, or None")
            count_limits = (int(lo), int(hi))
        self.count_limits = count_limits
        self.force_range = None if force_range is None else _number(force_range, "force_range", 0.0, True)
        self.moment_range = None if moment_range is None else _number(moment_range, "moment_range", 0.0, True)
        self.sample_rate = _number(sample_rate, "sample_rate", 0.0, strict=True)
        if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
            raise HalConfigError(f"block = {block!r}", key="block", allowed="an integer >= 1")
        self.block = int(block)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.sigma = np.array([self.sigma_force] * 3 + [self.sigma_moment] * 3)
        self.lsb = np.array([1.0 / self.counts_per_force] * 3 + [1.0 / self.counts_per_moment] * 3)
        rated = [math.inf if self.force_range is None else self.force_range] * 3
        rated += [math.inf if self.moment_range is None else self.moment_range] * 3
        self.rated = np.array(rated)
        self._buffer = np.empty((0, 6))
        self._rows = []
        self._next = 0
        self._noisy = bool(self.sigma.any())
        # Python-float copies for the scalar fast path (measure_values)
        self._sigma_f = self.sigma.tolist()
        self._bias_f = self.bias.tolist()
        self._lsb_f = self.lsb.tolist()
        self._rated_f = self.rated.tolist()
        lo, hi = self.count_limits if self.count_limits is not None else (-math.inf, math.inf)
        self._lo, self._hi = float(lo), float(hi)

    # -- properties ----------------------------------------------------------------

    @property
    def period(self) -> float:
        """Sample period, s."""
        return 1.0 / self.sample_rate

    @property
    def variance(self) -> np.ndarray:
        """Effective noise variance per axis: ``sigma^2 (+ lsb^2/12 when quantising)``, N^2 and (N m)^2."""
        extra = self.lsb ** 2 / 12.0 if self.quantise else 0.0
        return self.sigma ** 2 + extra

    def sample_index(self, t: float, t0: float = 0.0) -> int:
        """Index of the latest sample taken at or before ``t``: ``floor((t - t0) rate + 1e-9)``."""
        return int(math.floor((t - t0) * self.sample_rate + 1e-9))

    # -- sampling --------------------------------------------------------------------

    def _standard_normals(self) -> list:
        """Six standard normals (Python floats) for the next sample."""
        if self._next >= len(self._rows):
            self._rows = self.rng.normal(0.0, 1.0, (self.block, 6)).tolist()
            self._next = 0
        row = self._rows[self._next]
        self._next += 1
        return row

    def _finish(self, true: np.ndarray, noise: np.ndarray):
        """Counts, wrench, saturated, error for rows of true wrenches (n, 6)."""
        error = ~np.isfinite(true).all(axis=1)
        true = np.where(error[:, None], 0.0, true)
        measured = true + self.bias + noise * self.sigma
        with np.errstate(over="ignore"):   # a count beyond the doubles: inf, which the count limits clip
            raw = np.round(measured / self.lsb)
        if self.quantise:
            counts = raw if self.count_limits is None else np.clip(raw, *self.count_limits)
            saturated = (counts != raw).any(axis=1) | (np.abs(measured) > self.rated).any(axis=1)
            wrench = counts * self.lsb
        else:
            counts = raw
            saturated = (np.abs(measured) > self.rated).any(axis=1)
            wrench = measured
        counts = np.where(error[:, None], 0.0, counts)
        wrench = np.where(error[:, None], 0.0, wrench)
        with np.errstate(invalid="ignore"):
            counts = np.nan_to_num(counts, posinf=0.0, neginf=0.0).astype(np.int64)
        return counts, wrench, saturated, error

    def measure(self, force: Sequence[float], moment: Sequence[float]) -> FTSample:
        """Take one sample of the true wrench (sensor frame, N and N m)."""
        true = np.empty((1, 6))
        try:
            true[0, :3] = force
            true[0, 3:] = moment
        except (TypeError, ValueError):
            true[0] = np.nan
        noise = np.array(self._standard_normals()) if self._noisy else np.zeros(6)
        counts, wrench, saturated, error = self._finish(true, noise[None, :])
        return FTSample(counts[0], wrench[0], bool(saturated[0]), bool(error[0]))

    def measure_block(self, wrenches: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample many true wrenches at once (rows of shape (n, 6)), same stream as :meth:`measure`.

        Returns
        -------
        counts : numpy.ndarray of int64, shape (n, 6)
        wrench : numpy.ndarray, shape (n, 6)
        saturated, error : numpy.ndarray of bool, shape (n,)
        """
        true = np.asarray(wrenches, dtype=float).reshape(-1, 6)
        n = len(true)
        noise = np.zeros((n, 6))
        if self._noisy:
            for i in range(n):
                noise[i] = self._standard_normals()
        return self._finish(true, noise)

    def measure_values(self, values: Sequence[float]) -> tuple[list, bool, bool]:
        """Fast scalar form of :meth:`measure` for a hot loop; same numbers, same stream.

        Parameters
        ----------
        values : sequence of 6 floats
            True ``Fx, Fy, Fz, Tx, Ty, Tz`` in the sensor frame, N and N m.

        Returns
        -------
        (wrench, saturated, error)
            ``wrench`` a list of 6 Python floats (zeros on error).
        """
        sigma, bias, lsb, rated = self._sigma_f, self._bias_f, self._lsb_f, self._rated_f
        noise = self._standard_normals() if self._noisy else (0.0,) * 6
        quantise, lo, hi, isfinite = self.quantise, self._lo, self._hi, math.isfinite
        out = [0.0] * 6
        error = False
        saturated = False
        for i in range(6):
            v = values[i]
            if not isfinite(v):
                error = True
                break
            m = v + bias[i] + noise[i] * sigma[i]
            if abs(m) > rated[i]:
                saturated = True
            if quantise:
                q = m / lsb[i]
                # a finite reading beyond about 1e308 counts overflows to an infinite quotient: the
                # count limits clip it, as measure() clips np.round of it
                c = float(round(q)) if q - q == 0.0 else q
                if c < lo:
                    c, saturated = lo, True
                elif c > hi:
                    c, saturated = hi, True
                out[i] = c * lsb[i]
            else:
                out[i] = m
        if error:
            return [0.0] * 6, False, True
        return out, saturated, False

    def to_wrench(self, counts: Sequence[int]) -> np.ndarray:
        """Physical wrench of raw counts, N and N m."""
        return np.asarray(counts, dtype=float) * self.lsb
