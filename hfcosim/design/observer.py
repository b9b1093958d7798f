"""Design of the PRIC disturbance observer with python-control (thesis 4.4.5-4.4.6).

Per task axis, with the target impedance ``Z(s) = Md s^2 + Dd s + Kd``, the observer
filters the deviation from the reference impedance ``x_e = x - x_r``::

    f_c = -Q(s) x_e,   Q(s) = Z(s) / (T s^2 + b s)                     (4.4.5, 4.4.6)

Since ``Z(s) x_e = f_c + f_m`` (4.4.4), the loop gain is ``L(s) = Q(s) / Z(s) =
1 / (T s^2 + b s)`` and the model-error force reaches ``f_c`` through the closed
disturbance path ``f_c = -f_m / (T s^2 + b s + 1)``: ``f_c + f_m -> 0`` below its
bandwidth.  T = 1e-4 s^2, b = 0.02 s (thesis 4.5.2) put a critically damped double
pole at -100 rad/s.

``Q`` has a pole at ``s = 0`` (the integral of ``x_e``).  With ``leak = eps > 0`` the
denominator becomes ``(T s + b)(s + eps)``: a leaky integrator, ``Q(0)`` finite, at the
price of a steady error ``f_c + f_m = f_m * b eps / (b eps + 1)`` for a constant ``f_m``.

Discretisation (control period ``h``): ``Q`` is realised as state space (``tf2ss``) and
sampled with ``sample_system``.  Tustin (default) keeps the integrator at ``z = 1``, the
stable pole stable, and treats ``x_e`` as the smooth sampled signal it is (trapezoidal
integration); ZOH would assume a staircase input.  ``compare_methods`` quantifies it:
with the thesis values the discrete closed disturbance path (``Q_d`` in a loop with the
ZOH-sampled ``1/Z``) deviates from the continuous one by at most 2.9 % (Tustin), 3.0 %
(FOH) and 7.2 % (ZOH) up to the Nyquist frequency; ``hfcosim design bode`` prints it.

The measurement path (docs/hil.md, "The PRIC rehearsal, measured").  An encoder
position enters ``x_e`` and reaches ``f_c`` through ``Q``, whose gain rises to
``Md / T`` (1e4 N/m) above ``b / T``.  Two designs are offered:

* :func:`measurement_filter`: a Butterworth low-pass ``F`` on ``x_e``.  It sits inside
  the observer loop (``L F``): its phase lag creates a phase crossover (89 rad/s for
  20 Hz and the thesis values, gain margin 6.7 dB) where the closed path from a
  measurement error to ``f_c``, ``Q F / (1 + L F)``, peaks (7.3e3 N/m at 76 rad/s).
  An encoder count that toggles while the arm rests is a relay in this loop and
  sustains a limit cycle there.
* :func:`encoder_estimator_gain`: a steady-state Kalman filter of each joint angle from
  the encoder counts with the drive's velocity as the input of its model
  (a complementary filter).  For a velocity consistent with the position it returns
  the position itself (the observer loop keeps its margins); only the count error
  is filtered, by ``K z / (z - (1 - K))``, outside the loop.
"""

from __future__ import annotations

import math

import numpy as np
from typing import Any

__all__ = ["METHODS", "measurement_filter_tf", "measurement_filter", "noise_to_force_tf",
           "encoder_estimator_gain", "encoder_estimator_tf", "closed_noise_to_force_tf",
           "observer_tf", "loop_tf", "disturbance_path_tf", "admittance_tf",
           "observer_filter", "discrete_disturbance_path", "compare_methods",
           "check_observer_parameters"]

#: Discretisation methods offered for the observer (python-control ``sample_system``).
METHODS = ("tustin", "zoh", "foh")


def _ct():
    import control
    return control


def check_observer_parameters(Md: float, Dd: float, Kd: float, T: float, b: float, leak: float = 0.0) -> None:
    """Raise ValueError naming the parameter if the observer cannot be built."""
    for name, value in (("Md", Md), ("Dd", Dd), ("Kd", Kd), ("T", T), ("b", b)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0, got {value!r}")
    if not (math.isfinite(leak) and leak >= 0):
        raise ValueError(f"leak must be >= 0, got {leak!r}")


def _den(T, b, leak):
    # (T s + b)(s + leak) = T s^2 + (b + T leak) s + b leak
    return [T, b + T * leak, b * leak]


def observer_tf(Md: float, Dd: float, Kd: float, T: float, b: float, leak: float = 0.0) -> Any:
    """``Q(s) = (Md s^2 + Dd s + Kd) / ((T s + b)(s + leak))`` of one axis (4.4.5)."""
    check_observer_parameters(Md, Dd, Kd, T, b, leak)
    return _ct().tf([Md, Dd, Kd], _den(T, b, leak))


def admittance_tf(Md: float, Dd: float, Kd: float) -> Any:
    """Desired admittance ``x / f = 1 / (Md s^2 + Dd s + Kd)``, m/N."""
    return _ct().tf([1.0], [Md, Dd, Kd])


def loop_tf(T: float, b: float, leak: float = 0.0) -> Any:
    """Observer loop gain ``L(s) = Q(s) / Z(s) = 1 / ((T s + b)(s + leak))``."""
    return _ct().tf([1.0], _den(T, b, leak))


def disturbance_path_tf(T: float, b: float, leak: float = 0.0) -> Any:
    """``-f_c / f_m = 1 / ((T s + b)(s + leak) + 1)``; thesis: ``1/(T s^2 + b s + 1)``."""
    den = _den(T, b, leak)
    den[2] += 1.0
    return _ct().tf([1.0], den)


def observer_filter(Md: float, Dd: float, Kd: float, T: float, b: float, h: float, method: str = "tustin",
                    leak: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Discrete modal state-space realisation ``(A, B, C, D)`` of ``Q`` sampled at ``h``.

    ``Q`` goes transfer function -> state space (``tf2ss``) -> modal coordinates (the
    eigenvectors of ``A``, ``similarity_transform``) -> ``sample_system``.  In modal
    coordinates ``A`` is diagonal (the discretisations offered keep it so): state 0 is
    the integrator mode (pole ``-leak``, ``z`` near 1) and state 1 the fast mode (pole
    ``-b/T``), so the integrator can be handled on its own (anti-windup).  The filter
    runs as ``s_{k+1} = A s_k + B x_e,k``, ``Q x_e,k = C s_k + D x_e,k`` (so
    ``f_c,k = -(C s_k + D x_e,k)``).

    Returns
    -------
    A : ndarray (2, 2), diagonal; B : ndarray (2,); C : ndarray (2,); D : float
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not h > 0:
        raise ValueError(f"the control period must be > 0, got {h!r}")
    if leak > 0 and abs(leak - b / T) <= 1e-9 * (b / T):
        raise ValueError(f"leak = {leak!r} coincides with the pole b/T: choose leak < b/T")
    ct = _ct()
    ss = ct.tf2ss(observer_tf(Md, Dd, Kd, T, b, leak))
    lam, V = np.linalg.eig(np.asarray(ss.A, float))
    order = np.argsort(-lam.real)                  # integrator mode (slowest) first
    V = V[:, order].real
    modal = ct.similarity_transform(ss, np.linalg.inv(V))
    d = ct.sample_system(modal, h, method=method)
    A = np.asarray(d.A, float)
    A[np.abs(A) < 1e-14 * np.abs(A).max()] = 0.0
    return (A, np.asarray(d.B, float).reshape(-1), np.asarray(d.C, float).reshape(-1),
            float(np.asarray(d.D).reshape(-1)[0]))


def discrete_disturbance_path(Md: float, Dd: float, Kd: float, T: float, b: float, h: float,
                              method: str = "tustin", leak: float = 0.0) -> Any:
    """Discrete ``-f_c / f_m``: ``Q_d`` in feedback with the ZOH-sampled admittance.

    The arm receives ``f_c`` held over each period (ZOH), hence the ZOH equivalent of
    ``1/Z``; ``Q_d`` is the observer as discretised by ``method``.
    """
    ct = _ct()
    Qd = ct.sample_system(observer_tf(Md, Dd, Kd, T, b, leak), h, method=method)
    Pd = ct.sample_system(admittance_tf(Md, Dd, Kd), h, method="zoh")
    return ct.feedback(Qd * Pd, 1)


def compare_methods(Md: float, Dd: float, Kd: float, T: float, b: float, h: float, leak: float = 0.0,
                    n: int = 400) -> dict[str, Any]:
    """Largest deviation of the discrete closed disturbance path from the continuous one.

    Returns
    -------
    dict
        ``{method: max |H_d(e^{j w h}) - H(j w)|}`` over ``0.1 rad/s <= w <= 0.9 pi/h``.
    """
    ct = _ct()
    w = np.logspace(-1, math.log10(0.9 * math.pi / h), n)
    hc = ct.frequency_response(disturbance_path_tf(T, b, leak), w).complex
    out = {}
    for method in METHODS:
        hd = ct.frequency_response(discrete_disturbance_path(Md, Dd, Kd, T, b, h, method, leak),
                                   w).complex
        out[method] = float(np.abs(hd - hc).max())
    return out


def measurement_filter_tf(cutoff_hz: float) -> Any:
    """Second-order Butterworth low-pass ``F(s) = wc^2 / (s^2 + sqrt(2) wc s + wc^2)``.

    The measurement filter of PRIC: it runs on the position deviation ``x_e`` before the
    observer, so that ``f_c = -Q(s) F(s) x_e``.  ``Q`` alone has the high-frequency gain
    ``Md / T`` (1e4 N/m for the thesis' ``T = 1e-4 s^2``): one encoder count, about 1 mm
    at the end effector for a 1e-3 rad step, becomes 10 N of ``f_c`` in one period; ``F``
    makes ``Q F`` roll off as ``s^-2`` above ``wc``.
    """
    if not cutoff_hz > 0:
        raise ValueError(f"the filter cutoff must be > 0 Hz, got {cutoff_hz!r}")
    wc = 2.0 * math.pi * float(cutoff_hz)
    return _ct().tf([wc * wc], [1.0, math.sqrt(2.0) * wc, wc * wc])


def measurement_filter(cutoff_hz: float, h: float, method: str = "tustin") -> tuple[np.ndarray, np.ndarray,
                                                                                      np.ndarray, float]:
    """Discrete state-space ``(A, B, C, D)`` of :func:`measurement_filter_tf` at the period ``h``.

    Raises
    ------
    ValueError
        The cutoff is not below the Nyquist frequency ``1 / (2 h)``.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not 0 < cutoff_hz < 0.5 / h:
        raise ValueError(f"the filter cutoff {cutoff_hz!r} Hz must be between 0 and the Nyquist "
                         f"frequency {0.5 / h:g} Hz")
    ct = _ct()
    d = ct.sample_system(ct.tf2ss(measurement_filter_tf(cutoff_hz)), h, method=method)
    return (np.asarray(d.A, float), np.asarray(d.B, float).reshape(-1), np.asarray(d.C, float).reshape(-1),
            float(np.asarray(d.D).reshape(-1)[0]))


def noise_to_force_tf(Md: float, Dd: float, Kd: float, T: float, b: float, h: float, cutoff_hz: float | None = None,
                      method: str = "tustin", leak: float = 0.0) -> Any:
    """Discrete transfer from a position measurement error (m) to the observer force ``f_c`` (N).

    ``Q_d F_d`` sampled at ``h`` (``F_d`` = 1 without a filter): the open path a
    measurement error (quantisation, noise) takes into the command, before the loop
    through the plant, which cannot follow at the high frequencies where the
    quantisation lives.  Its gain at the Nyquist frequency is what one count turns into.
    """
    ct = _ct()
    Qd = ct.sample_system(observer_tf(Md, Dd, Kd, T, b, leak), h, method=method)
    if cutoff_hz is None:
        return Qd
    return Qd * ct.sample_system(measurement_filter_tf(cutoff_hz), h, method=method)


def encoder_estimator_gain(counts_per_rev: int, velocity_noise: float, h: float) -> float:
    """Steady-state Kalman gain ``K`` of a joint angle from encoder counts and a measured velocity.

    Model, per joint, with the drive's velocity ``v`` (rad/s) as the input (trapezoidal
    integration over the control period ``h``)::

        q_k = q_{k-1} + h (v_{k-1} + v_k) / 2 + w_k,   w ~ N(0, (h sigma_v)^2)
        y_k = q_k + n_k,                                n ~ N(0, delta^2 / 12)

    ``delta = 2 pi / counts_per_rev`` (rad): the rounding error of a count, uniform over
    one count; ``sigma_v = velocity_noise`` (rad/s): the white error of the velocity
    sample.  ``control.dlqe`` solves the Riccati equation; with ``A = C = 1`` its
    predictor gain equals the filter gain ``K = P / (P + R)``.  The estimate is
    ``q_hat_k = q_k^- + K (y_k - q_k^-)`` with ``q_k^- = q_hat_{k-1} + h (v_{k-1} + v_k) / 2``.

    Raises
    ------
    ValueError
        A count, noise or period that is not > 0.
    """
    if not (isinstance(counts_per_rev, int) and counts_per_rev >= 1):
        raise ValueError(f"counts_per_rev must be an integer >= 1, got {counts_per_rev!r}")
    if not (math.isfinite(velocity_noise) and velocity_noise > 0):
        raise ValueError(f"velocity_noise must be > 0 rad/s, got {velocity_noise!r}")
    if not h > 0:
        raise ValueError(f"the control period must be > 0, got {h!r}")
    delta = 2.0 * math.pi / counts_per_rev
    one = np.ones((1, 1))
    L, P, _ = _ct().dlqe(one, one, one, one * (h * velocity_noise) ** 2, one * delta * delta / 12.0)
    P = float(np.asarray(P).reshape(-1)[0])
    return P / (P + delta * delta / 12.0)


def encoder_estimator_tf(gain: float, h: float) -> tuple[Any, Any]:
    """Discrete transfers of the encoder estimator: ``(count error -> q_hat, velocity -> q_hat)``.

    ``q_hat = K z / (z - (1 - K)) y + (1 - K) (h / 2) (z + 1) / (z - (1 - K)) v``.  For a
    velocity that is the Tustin derivative of the position, ``(h/2)(z + 1) v = (z - 1) q``,
    the two add up to ``q_hat = q``: the estimator is complementary and adds no lag to
    the loop; the count error ``n`` reaches ``q_hat`` through the first transfer only.
    """
    if not 0 < gain <= 1:
        raise ValueError(f"the estimator gain must be in (0, 1], got {gain!r}")
    ct = _ct()
    a = 1.0 - gain
    return (ct.tf([gain, 0.0], [1.0, -a], h), ct.tf([a * h / 2.0, a * h / 2.0], [1.0, -a], h))


def closed_noise_to_force_tf(Md: float, Dd: float, Kd: float, T: float, b: float, h: float,
                             noise_path: Any = 1.0, loop_path: Any = 1.0, method: str = "tustin",
                             leak: float = 0.0) -> Any:
    """Closed transfer from a position measurement error (m) to ``f_c`` (N), the loop included.

    ``Q_d N / (1 + Q_d P_zoh F_loop)``: ``N`` is the measurement path's transfer of the
    error (1, the filter ``F_d``, or the estimator's count transfer) and ``F_loop`` what
    the loop through the plant sees of the path (``F_d`` for the filter on ``x_e``; 1
    for the complementary estimator, which returns the true position).  Its peak is
    where a toggling count sustains a limit cycle.
    """
    ct = _ct()
    Qd = ct.sample_system(observer_tf(Md, Dd, Kd, T, b, leak), h, method=method)
    Pd = ct.sample_system(admittance_tf(Md, Dd, Kd), h, method="zoh")
    return ct.minreal(Qd * noise_path / (1 + Qd * Pd * loop_path), verbose=False)
