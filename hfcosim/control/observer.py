"""Run-time pieces of PRIC: the reference impedance model and the disturbance observer.

* :class:`ReferenceImpedance` integrates the ideal impedance (4.4.3)
  ``Md xr_ddot + Dd xr_dot + Kd (xr - xd) = fe`` per axis from the measured force and
  the impedance centre, held over each control period (exact ZOH discretisation by the
  matrix exponential, so the reference has no integration error of its own).
* :class:`AxisObserver` runs ``f_c = -Q(s) x_e`` (4.4.5-4.4.6) for one axis as the
  discrete modal state-space filter designed in :mod:`hfcosim.design.observer`, with
  the integrator handling documented there and in docs/passivity.md: the state is reset
  when the observer is activated, and with a force limit the integrator mode is frozen
  while the output saturates (conditional integration, no wind-up).
* :class:`EncoderEstimator` estimates a joint angle from encoder counts and the drive's
  velocity (the steady-state Kalman filter of
  :func:`hfcosim.design.observer.encoder_estimator_gain`).
* :class:`ImpedanceReference` is the reference model as a component, so the scenarios
  without an observer (PIC, RPIC) report the same ``x - x_r`` figure as PRIC.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from ..cosim.component import Component
from ._arm_kernel import KERNEL_FIELD, CompiledStep, ImpedanceRef
from .common import diagonal_gain
from collections.abc import Sequence
from typing import Any

__all__ = ["ReferenceImpedance", "AxisObserver", "MeasurementFilter", "EncoderEstimator",
           "ImpedanceReference"]


class ReferenceImpedance:
    """The reference impedance (4.4.3) of both axes, stepped exactly with held inputs.

    Parameters
    ----------
    Md, Dd, Kd : tuple of 2 floats
        Diagonal target inertia (kg), damping (N s/m), stiffness (N/m).
    h : float
        Step, s.
    """

    def __init__(self, Md: Sequence[float], Dd: Sequence[float], Kd: Sequence[float], h: float) -> None:
        self._steps = []
        for m, d, k in zip(Md, Dd, Kd):
            # state (xr, vr), input (xd, fe):  d/dt [xr, vr] = A [xr, vr] + B [xd, fe]
            big = np.zeros((4, 4))
            big[0, 1] = 1.0
            big[1, 0], big[1, 1] = -k / m, -d / m
            big[1, 2], big[1, 3] = k / m, 1.0 / m
            F = expm(big * h)
            self._steps.append(tuple(float(v) for v in (F[0, 0], F[0, 1], F[0, 2], F[0, 3],
                                                        F[1, 0], F[1, 1], F[1, 2], F[1, 3])))
        self.reset(0.0, 0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, vx: float, vy: float) -> None:
        """Start the reference at position (x, y), m, and velocity (vx, vy), m/s."""
        self.x, self.y, self.vx, self.vy = float(x), float(y), float(vx), float(vy)

    def step(self, xc: float, yc: float, fx: float, fy: float) -> None:
        """Advance one step with centre (xc, yc), m, and force (fx, fy), N, held."""
        a, b, c, d, e, f, g, k = self._steps[0]
        x, v = self.x, self.vx
        self.x, self.vx = a * x + b * v + c * xc + d * fx, e * x + f * v + g * xc + k * fx
        a, b, c, d, e, f, g, k = self._steps[1]
        x, v = self.y, self.vy
        self.y, self.vy = a * x + b * v + c * yc + d * fy, e * x + f * v + g * yc + k * fy


class AxisObserver:
    """``Q x_e`` of one axis as a discrete 2-state modal filter.

    Parameters
    ----------
    A, B, C, D
        Discrete modal realisation from :func:`hfcosim.design.observer.observer_filter`
        (``A`` diagonal; state 0 the integrator mode, state 1 the fast mode).
    limit : float
        Bound on ``|f_c|``, N (``inf``: none).  While the unbounded output exceeds it the
        output is clipped and the integrator mode is not updated (conditional
        integration); the fast mode keeps running, so the filter recovers within a few
        of its time constants ``T/b`` when ``x_e`` returns.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray,
                 limit: float = math.inf) -> None:
        A = np.asarray(A, float)
        if A.shape != (2, 2) or A[0, 1] != 0.0 or A[1, 0] != 0.0:
            raise ValueError("AxisObserver needs the diagonal (modal) realisation of "
                             "hfcosim.design.observer.observer_filter")
        self.a1, self.a2 = float(A[0, 0]), float(A[1, 1])
        self.b1, self.b2 = (float(v) for v in B)
        self.c1, self.c2 = (float(v) for v in C)
        self.d = float(D)
        self.limit = float(limit)
        self.reset()

    def reset(self) -> None:
        """Zero the state (the integrator starts from rest)."""
        self.s1 = self.s2 = 0.0
        self._xe = 0.0
        self._frozen = False

    def output(self, xe: float) -> float:
        """``f_c = -Q x_e`` at this step (N) for the deviation ``x_e`` (m)."""
        q = self.c1 * self.s1 + self.c2 * self.s2 + self.d * xe
        self._xe = xe
        limit = self.limit
        if q > limit:
            self._frozen = True
            return -limit
        if q < -limit:
            self._frozen = True
            return limit
        self._frozen = False
        return -q

    def advance(self) -> None:
        """Move the state one step with the ``x_e`` of the last :meth:`output`."""
        xe = self._xe
        if not self._frozen:
            self.s1 = self.a1 * self.s1 + self.b1 * xe
        self.s2 = self.a2 * self.s2 + self.b2 * xe


class MeasurementFilter:
    """A discrete single-input filter ``y = C s + D u``, ``s <- A s + B u`` (one axis).

    The measurement filter of PRIC (:func:`hfcosim.design.observer.measurement_filter`):
    :meth:`output` gives the filtered value of this step, :meth:`advance` moves the
    state with the input of the last :meth:`output`.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: float) -> None:
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float).reshape(-1)
        self.C = np.asarray(C, float).reshape(-1)
        self.D = float(D)
        self._gain = 1.0 / float(self.C @ np.linalg.solve(np.eye(len(self.B)) - self.A, self.B) + self.D)
        self.reset()

    def reset(self, value: float = 0.0) -> None:
        """Start at rest at ``value`` (the steady state for a constant input ``value``)."""
        self.s = np.linalg.solve(np.eye(len(self.B)) - self.A, self.B) * value * self._gain
        self._u = value

    def output(self, u: float) -> float:
        """The filtered value of this step for the input ``u``."""
        self._u = u
        return float(self.C @ self.s) + self.D * u

    def advance(self) -> None:
        """Move the state one step with the input of the last :meth:`output`."""
        self.s = self.A @ self.s + self.B * self._u


class EncoderEstimator:
    """One joint angle from encoder counts and the measured velocity (a complementary filter).

    ``q_k^- = q_hat_{k-1} + h (v_{k-1} + v_k) / 2`` (the velocity integrated over the
    period), ``q_hat_k = q_k^- + K (y_k - q_k^-)`` (the count ``y_k`` corrects it with the
    Kalman gain ``K`` of :func:`hfcosim.design.observer.encoder_estimator_gain`).  The
    first sample starts the estimate at the count.

    Parameters
    ----------
    gain : float
        ``K``, in (0, 1].
    h : float
        Control period, s.
    """

    def __init__(self, gain: float, h: float) -> None:
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"the estimator gain must be in (0, 1], got {gain!r}")
        self.gain = float(gain)
        self.half_h = 0.5 * float(h)
        self.reset()

    def reset(self) -> None:
        """Forget the estimate: the next sample starts it at its count."""
        self._started = False
        self.q = self._v = 0.0
        self._pending = (0.0, 0.0)

    def output(self, y: float, v: float) -> float:
        """The estimated angle (rad) for the count ``y`` (rad) and velocity ``v`` (rad/s) of this step."""
        if self._started:
            prior = self.q + self.half_h * (self._v + v)
            q = prior + self.gain * (y - prior)
        else:
            q = y
        self._pending = (q, v)
        return q

    def advance(self) -> None:
        """Keep the estimate and the velocity of the last :meth:`output` for the next step."""
        self.q, self._v = self._pending
        self._started = True


class ImpedanceReference(CompiledStep, Component):
    """The ideal impedance response to the measured force, and the deviation from it.

    Ports
    -----
    inputs : x, y (m), vx, vy (m/s) measured end-effector position and velocity;
        fx, fy (N) measured external force; xc, yc (m) impedance centre.
    outputs : xr, yr (m) reference position; xe, ye (m) deviation ``x - x_r``.

    The reference starts at the measured state at ``t0``.

    Metrics
    -------
    rms_error_to_reference_m : RMS over the run of ``|x - x_r|``, m.
    max_error_to_reference_m : its maximum, m.

    ``kernel`` ("auto", "c", "python"): the step in compiled C
    (:mod:`hfcosim.control._arm_kernel`, same values) or in Python.
    """

    config_schema = {
        "Md": diagonal_gain("target inertia Md, kg"),
        "Dd": diagonal_gain("target damping Dd, N s/m"),
        "Kd": diagonal_gain("target stiffness Kd, N/m"),
        "kernel": KERNEL_FIELD,
    }
    _c_struct = ImpedanceRef

    def __init__(self, name: str, Md: Sequence[float], Dd: Sequence[float], Kd: Sequence[float],
                 kernel: str = "auto", file: str | None = None) -> None:
        inputs = ["x", "y", "vx", "vy", "fx", "fy", "xc", "yc"]
        super().__init__(name, inputs, ["xr", "yr", "xe", "ye"],
                         feedthrough={"xe": ["x"], "ye": ["y"]})
        self.Md, self.Dd, self.Kd = Md, Dd, Kd
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> ImpedanceReference:
        return cls(name, *[tuple(float(v) for v in cfg[k]) for k in ("Md", "Dd", "Kd")],
                   kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        self.ref = ReferenceImpedance(self.Md, self.Dd, self.Kd, h)
        self._started = False
        self._sum_sq = 0.0
        self._n = 0
        self._max = 0.0
        self._attach()

    def _c_fill(self, s: ImpedanceRef) -> None:
        for i, k in enumerate(self.ref._steps):
            s.ref_step[i][:] = k
        ref = self.ref
        s.ref[:] = (ref.x, ref.y, ref.vx, ref.vy)
        s.started = 1 if self._started else 0
        s.sum_sq, s.n, s.max_e2 = self._sum_sq, self._n, self._max

    def _c_sync(self, s: ImpedanceRef) -> None:
        self.ref.reset(*s.ref)
        self._started = bool(s.started)
        self._sum_sq, self._n, self._max = s.sum_sq, s.n, s.max_e2

    def output(self, t: float) -> None:
        if self._ck is not None:
            self._c_out(self._c_ref)
            return
        x, y, vx, vy, _, _, _, _ = self.u.tolist()
        ref = self.ref
        if not self._started:
            ref.reset(x, y, vx, vy)
            self._started = True
        ex, ey = x - ref.x, y - ref.y
        e2 = ex * ex + ey * ey
        self._sum_sq += e2
        self._n += 1
        if e2 > self._max:
            self._max = e2
        out = self.y
        out[0] = ref.x
        out[1] = ref.y
        out[2] = ex
        out[3] = ey

    def advance(self, t: float, h: float) -> None:
        if self._ck is not None:
            self._c_adv(self._c_ref)
            return
        _, _, _, _, fx, fy, xc, yc = self.u.tolist()
        self.ref.step(xc, yc, fx, fy)

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if not getattr(self, "_n", 0):
            return {}
        return {"rms_error_to_reference_m": math.sqrt(self._sum_sq / self._n),
                "max_error_to_reference_m": math.sqrt(self._max)}


ImpedanceReference._c_classes = (ImpedanceReference,)
