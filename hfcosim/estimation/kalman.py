"""Kalman filtering and RTS smoothing of force/torque channels (thesis section 3.2.3).

Each of the six channels of a 6-axis sensor is filtered on its own with a linear
Gaussian model, sampled every ``dt`` seconds (the sensor period):

* ``"random_walk"``: state ``x`` (the channel value), ``x_{k+1} = x_k + w_k``, with
  ``Var w = q dt``;
* ``"constant_velocity"``: state ``(x, v)``, ``F = [[1, dt], [0, 1]]``, white
  acceleration noise of spectral density ``q`` (``filterpy.common.Q_continuous_white_noise``);

measured as ``z_k = x_k + n_k`` with ``Var n = R``. ``R`` comes from the sensor:
``R = sigma^2 + lsb^2 / 12`` (Gaussian noise plus rounding to counts). The thesis
gives no tuning, so the process noise is set by one **time constant** tau (s). The
steady-state filter is then a low-pass of bandwidth ``1/tau`` rad/s (the
continuous-time Kalman-Bucy limit, measurement noise density ``r_c = R dt``):

* random walk: ``q = r_c / tau^2``, a first-order low-pass, steady gain ``K ~ dt/tau``;
* constant velocity: ``q = r_c / tau^4``, the second-order filter with
  ``omega_n = 1/tau`` and ``zeta = 1/sqrt(2)``; it follows ramps without lag.

A larger tau averages more noise and follows changes more slowly. The trade-off is
documented in ``docs/cog_estimation.md``. :func:`design_filter` returns the matrices,
the steady-state solution of the discrete Riccati equation and the noise gain (the
ratio of output to input noise standard deviation at steady state).

:class:`KalmanBank` runs the **exact** Kalman filter, with time-varying gains, on many
channels at once, in Python floats. The gain sequence does not depend on the data, so
every group of channels with the same ``R`` shares one covariance recursion. Once the
gain has converged to the Riccati solution (relative change < 1e-12), the recursion is
dropped and the fixed steady-state gain is used. A missed sample restarts the
recursion. Since the gains do not depend on the data either, the gains of a gap-free run
up to convergence are computed once per bank, ahead, by the same recursion; while no
sample is missing, :meth:`KalmanBank.update` reads its gain from that sequence (the same
numbers) and only updates the state. :func:`rts_smooth` is the offline Rauch-Tung-Striebel smoother over a
recorded series. It is vectorised over channels and gives the same result as filterpy's
``KalmanFilter.rts_smoother``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_continuous_white_noise
from scipy.linalg import solve_discrete_are, solve_discrete_lyapunov

from ..errors import ConfigError
from collections.abc import Sequence
from typing import Any

__all__ = ["MODELS", "KalmanDesign", "design_filter", "KalmanBank", "rts_smooth"]

#: State models of :func:`design_filter`.
MODELS = ("random_walk", "constant_velocity")
#: Gain sequences of gap-free runs (:meth:`KalmanBank._gain_sequence`) by the numbers of the recursion; read
#: only: the same numbers give the same sequence, so banks of one design (in one or several runs) share it.
_SEQUENCES = {}


@dataclass(frozen=True, eq=False)
class KalmanDesign:
    """Model and steady-state solution of the per-channel Kalman filter.

    Attributes
    ----------
    model : str
        ``"random_walk"`` or ``"constant_velocity"``.
    dt : float
        Sample period, s.
    time_constant : float
        Tuning tau, s (bandwidth ``1/tau`` rad/s).
    variance : numpy.ndarray, shape (m,)
        Measurement noise variance R of each channel.
    F : numpy.ndarray, shape (n, n)
        State transition (n = 1 or 2).
    H : numpy.ndarray, shape (1, n)
        Measurement matrix.
    Q : numpy.ndarray, shape (m, n, n)
        Process noise covariance of each channel.
    P0 : numpy.ndarray, shape (m, n, n)
        Initial covariance after the first measurement: ``R`` for the value and
        ``R / tau^2`` for the velocity.
    steady_gain : numpy.ndarray, shape (m, n)
        Steady-state Kalman gain.
    steady_prior : numpy.ndarray, shape (m, n, n)
        Steady-state a-priori covariance (solution of the discrete Riccati equation).
    noise_gain : numpy.ndarray, shape (m,)
        Standard deviation of the steady-state filter output over that of the input,
        for white measurement noise on a constant signal.
    """

    model: str
    dt: float
    time_constant: float
    variance: np.ndarray
    F: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    P0: np.ndarray
    steady_gain: np.ndarray
    steady_prior: np.ndarray
    noise_gain: np.ndarray

    @property
    def states(self) -> int:
        """Number of states per channel (1 or 2)."""
        return self.F.shape[0]

    def to_filterpy(self, channel: int, z0: float) -> Any:
        """A ``filterpy.kalman.KalmanFilter`` of one channel, initialised at measurement ``z0``."""
        from filterpy.kalman import KalmanFilter
        n = self.states
        kf = KalmanFilter(dim_x=n, dim_z=1)
        kf.F = self.F.copy()
        kf.H = self.H.copy()
        kf.Q = self.Q[channel].copy()
        kf.R = np.array([[self.variance[channel]]])
        kf.x = np.zeros((n, 1))
        kf.x[0, 0] = z0
        kf.P = self.P0[channel].copy()
        return kf


#: The range of time constants a filter is designed for, in sample periods (chosen: at 1e12 sample periods
#: the random walk's steady gain came out 8.8e-13 instead of 1e-12 and the constant-velocity design failed
#: inside scipy's Riccati solver; at 1e6 both agree with their closed-form limits, dt/tau and sqrt(2) dt/tau).
_MIN_SAMPLES, _MAX_SAMPLES = 1e-6, 1e6


def design_filter(model: str, dt: float, variance: float | Sequence[float],
                  time_constant: float) -> KalmanDesign:
    """Per-channel Kalman filter tuned from the measurement noise and a time constant.

    Parameters
    ----------
    model : {"random_walk", "constant_velocity"}
    dt : float
        Sample period, s (> 0).
    variance : array_like, shape (m,)
        Measurement noise variance of each channel (> 0), e.g.
        ``sigma^2 + lsb^2/12``.
    time_constant : float
        tau, s (> 0); see the module docstring.

    Returns
    -------
    KalmanDesign

    Raises
    ------
    ConfigError
        For an unknown model, non-positive numbers, or a time constant outside 1e-6 .. 1e6
        sample periods.
    """
    if model not in MODELS:
        raise ConfigError(f"unknown filter model {model!r}; models: {', '.join(MODELS)}")
    dt = float(dt)
    tau = float(time_constant)
    var = np.atleast_1d(np.asarray(variance, dtype=float))
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(tau) and tau > 0):
        raise ConfigError(f"dt = {dt} s and time_constant = {tau} s must be finite and > 0")
    if var.ndim != 1 or not (np.isfinite(var).all() and (var > 0).all()):
        raise ConfigError(f"measurement variances must be finite and > 0, got {var.tolist()} "
                          "(give sigma > 0 or a quantisation step)")
    if not (_MIN_SAMPLES * dt <= tau <= _MAX_SAMPLES * dt):
        raise ConfigError(f"time_constant = {tau:g} s must be between {_MIN_SAMPLES:g} and {_MAX_SAMPLES:g} "
                          f"sample periods (dt = {dt:g} s): beyond that the steady-state Riccati solution "
                          "loses its accuracy")
    if model == "random_walk":
        F = np.array([[1.0]])
        H = np.array([[1.0]])
        Q = np.array([[[v * dt * dt / tau ** 2]] for v in var])
        P0 = np.array([[[v]] for v in var])
    else:
        F = np.array([[1.0, dt], [0.0, 1.0]])
        H = np.array([[1.0, 0.0]])
        Q = np.array([Q_continuous_white_noise(dim=2, dt=dt, spectral_density=v * dt / tau ** 4)
                      for v in var])
        P0 = np.array([np.diag([v, v / tau ** 2]) for v in var])
    gains, priors, noise = [], [], []
    for v, q in zip(var, Q):
        prior = solve_discrete_are(F.T, H.T, q, np.array([[v]]))
        k = (prior @ H.T / (H @ prior @ H.T + v)).ravel()
        closed = (np.eye(len(k)) - np.outer(k, H)) @ F
        sigma = solve_discrete_lyapunov(closed, np.outer(k, k) * v)
        gains.append(k)
        priors.append(prior)
        noise.append(math.sqrt((H @ sigma @ H.T).item() / v))
    return KalmanDesign(model, dt, tau, var, F, H, Q, P0, np.array(gains), np.array(priors), np.array(noise))


class KalmanBank:
    """The exact Kalman filter of a :class:`KalmanDesign` on its m channels.

    Call :meth:`update` once per sample with the m measurements; ``None`` (or
    ``valid=False``) means the sample is missing (predict only). The first valid sample
    initialises the state (value = measurement, velocity = 0, covariance ``P0``).

    Parameters
    ----------
    design : KalmanDesign
    """

    def __init__(self, design: KalmanDesign) -> None:
        self.design = design
        self.m = len(design.variance)
        self.n = design.states
        self.dt = design.dt
        # channel groups with the same noise variance share one covariance recursion
        keys = [float(v) for v in design.variance]
        self._groups = sorted(set(keys))
        self._group_of = [self._groups.index(k) for k in keys]
        first = [keys.index(g) for g in self._groups]
        self._q = [design.Q[i].tolist() for i in first]
        self._r = list(self._groups)
        self._p0 = [design.P0[i].tolist() for i in first]
        self._k_ss = [design.steady_gain[i].tolist() for i in first]
        self._sequence = None  # per step after the first sample: the per-channel gains (gap-free run)
        self._sequence_converged = False
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next valid sample initialises the filter again."""
        self.initialised = False
        self.x = [0.0] * self.m
        self.v = [0.0] * self.m
        self._p = [None] * len(self._groups)
        self._gain = [list(k) for k in self._k_ss]
        self._converged = [False] * len(self._groups)
        self.steps_to_converge = None
        self._k = 0
        self._steady = None
        self._lazy = False  # following the precomputed gain sequence; the recursion state is not kept

    @property
    def converged(self) -> bool:
        """True once every group runs at the steady-state gain."""
        return all(self._converged)

    def _start_recursion(self):
        self._p = [[list(row) for row in p0] for p0 in self._p0]
        self._gain = [list(k) for k in self._k_ss]
        self._converged = [False] * len(self._groups)

    def _recursion_step(self):
        """One present sample of the covariance recursion of every group not yet converged."""
        for g in range(len(self._groups)):
            if not self._converged[g]:
                self._predict_covariance(g)
                self._update_covariance(g)

    def _channel_gains(self):
        gain, group_of = self._gain, self._group_of
        if self.n == 1:
            return [gain[g][0] for g in group_of]
        return [tuple(gain[g]) for g in group_of]

    def _gain_sequence(self, limit=20_000):
        """The gains of a gap-free run (they do not depend on the data), computed once per bank.

        The same recursion as :meth:`update`, run ahead: while no sample is missing, the bank
        reads its gains from here instead of running the recursion at every sample.
        """
        if self._sequence is None:
            # the recursion depends on these numbers only: banks of the same design share one sequence
            key = (self.n, self.dt, limit, tuple(self._group_of), repr((self._q, self._r, self._p0, self._k_ss)))
            found = _SEQUENCES.get(key)
            if found is None:
                self._start_recursion()
                sequence = []
                while len(sequence) < limit and not self.converged:
                    self._recursion_step()
                    sequence.append(self._channel_gains())
                # the recursion state at the end of the sequence (a run that goes on without a gap)
                end = ([[list(row) for row in p] for p in self._p], [list(k) for k in self._gain],
                       list(self._converged))
                found = (sequence, self.converged, end)
                if len(_SEQUENCES) >= 16:
                    _SEQUENCES.clear()
                _SEQUENCES[key] = found
            self._sequence, self._sequence_converged, self._sequence_end = found
        return self._sequence

    def _materialise(self):
        """Leave the precomputed sequence: the recursion state after the ``_k`` samples so far."""
        self._lazy = False
        if self._k == len(self._sequence):
            p, gain, converged = self._sequence_end
            self._p = [[list(row) for row in m] for m in p]
            self._gain = [list(k) for k in gain]
            self._converged = list(converged)
            return
        self._start_recursion()
        for _ in range(self._k):
            self._recursion_step()

    def _predict_covariance(self, g):
        p, q, dt = self._p[g], self._q[g], self.dt
        if self.n == 1:
            self._p[g] = [[p[0][0] + q[0][0]]]
        else:
            (a, b), (_, d) = p
            a2 = a + 2.0 * dt * b + dt * dt * d + q[0][0]
            b2 = b + dt * d + q[0][1]
            d2 = d + q[1][1]
            self._p[g] = [[a2, b2], [b2, d2]]

    def _update_covariance(self, g):
        p, r = self._p[g], self._r[g]
        if self.n == 1:
            s = p[0][0] + r
            k0 = p[0][0] / s
            self._p[g] = [[(1.0 - k0) * p[0][0]]]
            gain = [k0]
        else:
            (a, b), (_, d) = p
            s = a + r
            k0, k1 = a / s, b / s
            self._p[g] = [[(1.0 - k0) * a, (1.0 - k0) * b], [(1.0 - k0) * b, d - k1 * b]]
            gain = [k0, k1]
        old, ss = self._gain[g], self._k_ss[g]
        self._gain[g] = gain
        for x, y, o in zip(gain, ss, old):  # converged: within 1e-12 of the steady gain and of the last one
            if not (abs(x - y) <= 1e-12 * abs(y) and abs(x - o) <= 1e-12 * abs(o)):
                return
        self._converged[g] = True
        self._gain[g] = list(ss)

    def update(self, z: Sequence[float], valid: bool = True) -> list[float]:
        """Process one sample.

        Parameters
        ----------
        z : sequence of m floats or None
            Measurements (finite), or None for a missing sample.
        valid : bool
            False: treat the sample as missing.

        Returns
        -------
        list of float
            The filtered values (a-posteriori estimates of x), m entries.
        """
        present = valid and z is not None
        lazy = self._lazy
        if present and (self._steady is not None or lazy):
            # the update alone, at the steady gain or at the precomputed gain of this sample
            self._k += 1
            gains = self._steady if not lazy else self._sequence[self._k - 1]
            x = self.x
            if self.n == 1:
                for i, k0 in enumerate(gains):
                    x[i] += k0 * (z[i] - x[i])
            else:
                v, dt = self.v, self.dt
                for i, (k0, k1) in enumerate(gains):
                    xp = x[i] + dt * v[i]
                    innovation = z[i] - xp
                    x[i] = xp + k0 * innovation
                    v[i] += k1 * innovation
            if lazy and self._k == len(self._sequence):  # the end of the sequence
                if self._sequence_converged:  # as the recursion: every group converged at this sample
                    self._lazy = False
                    self._converged = [True] * len(self._groups)
                    self._gain = [list(k) for k in self._k_ss]
                    if self.steps_to_converge is None:
                        self.steps_to_converge = self._k
                    self._steady = self._channel_gains()
                else:
                    self._materialise()
            return x[:]
        if lazy:  # a missing sample: continue with the recursion itself
            self._materialise()
        if not self.initialised:
            if present:
                self.x = [float(v) for v in z]
                self.v = [0.0] * self.m
                self.initialised = True
                self._lazy = len(self._gain_sequence()) > 0
                self._start_recursion()  # the state at the first sample (the sequence ran on it)
            return list(self.x)
        self._k += 1
        groups = range(len(self._groups))
        for g in groups:
            if not self._converged[g] or not present:
                if self._converged[g]:  # a gap: resume the recursion from the steady state
                    self._converged[g] = False
                    self._p[g] = self._steady_posterior(g)
                self._predict_covariance(g)
                if present:
                    self._update_covariance(g)
        if present and self.steps_to_converge is None and self.converged:
            self.steps_to_converge = self._k
        # per channel, the steady gain once every group has converged (None while one has not)
        self._steady = ([self._gain[g][0] for g in self._group_of] if self.n == 1 else
                        [tuple(self._gain[g]) for g in self._group_of]) if self.converged else None
        x, v, dt = self.x, self.v, self.dt
        gain, group_of = self._gain, self._group_of
        if self.n == 1:
            if present:
                for i in range(self.m):
                    x[i] += gain[group_of[i]][0] * (z[i] - x[i])
        else:
            for i in range(self.m):
                xp = x[i] + dt * v[i]
                if present:
                    k0, k1 = gain[group_of[i]]
                    innovation = z[i] - xp
                    x[i] = xp + k0 * innovation
                    v[i] += k1 * innovation
                else:
                    x[i] = xp
        return list(x)

    def _steady_posterior(self, g):
        i = self._group_of.index(g)
        prior = self.design.steady_prior[i]
        k = self.design.steady_gain[i]
        post = (np.eye(self.n) - np.outer(k, self.design.H)) @ prior
        return post.tolist()


def rts_smooth(z: np.ndarray, design: KalmanDesign, valid: np.ndarray | None = None) -> np.ndarray:
    """Rauch-Tung-Striebel smoothing of recorded channels (offline).

    The forward pass is the exact Kalman filter of :class:`KalmanBank`, initialised at
    the first valid sample; the backward pass is the RTS recursion
    ``x_s[k] = x_f[k] + C_k (x_s[k+1] - x_p[k+1])``, ``C_k = P_f[k] F^T P_p[k+1]^-1``.

    Parameters
    ----------
    z : array_like, shape (N, m)
        Measurements, one row per sample (sample period ``design.dt``).
    design : KalmanDesign
    valid : array_like of bool, shape (N,), optional
        False marks a missing sample (predicted through). Rows before the first valid
        sample are returned as that sample's smoothed value.

    Returns
    -------
    numpy.ndarray, shape (N, m)
        Smoothed values of x.
    """
    z = np.asarray(z, dtype=float)
    if z.ndim != 2 or z.shape[1] != len(design.variance):
        raise ValueError(f"z must have shape (N, {len(design.variance)}), got {z.shape}")
    N, m = z.shape
    ok = np.isfinite(z).all(axis=1)
    if valid is not None:
        ok &= np.asarray(valid, bool).reshape(N)
    if not ok.any():
        raise ValueError("rts_smooth: no valid sample")
    k0 = int(np.argmax(ok))
    F, n = design.F, design.states
    Q, R = design.Q, design.variance
    xs_f = np.zeros((N, m, n))
    ps_f = np.zeros((N, m, n, n))
    xs_p = np.zeros((N, m, n))
    ps_p = np.zeros((N, m, n, n))
    x = np.zeros((m, n))
    x[:, 0] = z[k0]
    P = design.P0.copy()
    xs_f[k0], ps_f[k0], xs_p[k0], ps_p[k0] = x, P, x, P
    for k in range(k0 + 1, N):
        x = x @ F.T
        P = F @ P @ F.T + Q
        xs_p[k], ps_p[k] = x, P
        if ok[k]:
            s = P[:, 0, 0] + R
            gain = P[:, :, 0] / s[:, None]
            x = x + gain * (z[k] - x[:, 0])[:, None]
            P = P - gain[:, :, None] * gain[:, None, :] * s[:, None, None]
        xs_f[k], ps_f[k] = x, P
    xs = xs_f.copy()
    for k in range(N - 2, k0 - 1, -1):
        c = ps_f[k] @ F.T @ np.linalg.inv(ps_p[k + 1])
        xs[k] = xs_f[k] + np.einsum("mij,mj->mi", c, xs[k + 1] - xs_p[k + 1])
    out = xs[:, :, 0]
    out[:k0] = out[k0]
    return out
