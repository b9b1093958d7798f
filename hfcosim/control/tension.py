"""Tension distribution of a redundantly cable-driven arm (thesis 5.1-5.3.3).

The cables' tensions ``T`` (n of them) produce the joint torques ``tau = A(q) T`` (5.1.2),
``A`` of shape (m, n) = (2, n) with full row rank, and must stay in the box
``T_min <= T <= T_max`` (5.1.3).  This module holds the pieces every controller of
chapter 5 shares, written for one control step with plain Python floats:

- :class:`TensionLimits`: the box, its centre ``T0 = (T_min + T_max) / 2`` and the radius
  ``r`` of the ball ``||T - T0|| <= r`` of (5.3.10).
- :func:`closed_form`: Pott's closed-form distribution ``T = T0 + A^+ (tau - A T0)``,
  i.e. ``A^+ tau + N_A N_A^T T0``: the minimiser of ``||T - T0||`` over ``A T = tau``.
  It is also exactly what the thesis' augmented inverse ``A_bar^-1 = (A^+  N_A K)``
  (5.3.15) gives with the optimal ``K`` of (5.3.17); :func:`augmented_inverse` builds that
  form explicitly (tests and docs/cable_pvfc.md show the identity).
- :func:`gamma_intervals`: the admissible interval of the PVFC gain ``gamma`` when the
  torque is affine in it, ``tau(gamma) = tau_G + gamma tau_R`` (5.3.7), by the three
  rules of docs/cable_pvfc.md: (a) the thesis' range (5.3.21), (b) the exact ball
  condition (roots of 5.3.14/5.3.19), (c) the exact box.
- :func:`qp_tensions`: the QP distribution ``min ||T - T0||^2 s.t. A T = tau, box``
  (quadprog, Goldfarb-Idnani), the reference the baselines use.

Units: tensions N, torques N m, A in m.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from collections.abc import Sequence

__all__ = ["TensionLimits", "pinv_rows", "closed_form", "gamma_intervals", "choose_gamma",
           "saturate", "violation", "augmented_inverse", "qp_tensions", "RULES",
           "ROUNDING_TOLERANCE_N"]

#: Gamma rules: "fixed" (no adaptation), "a" thesis range (5.3.21), "b" exact ball, "c" box.
RULES = ("fixed", "a", "b", "c")

#: Overshoot of a limit (N) that is rounding, not a violation: tensions computed at the end
#: of an admissible interval are put back on the limit.
ROUNDING_TOLERANCE_N = 1e-9


class TensionLimits:
    """The tension box of (5.1.3) and the ball of (5.3.10) inside it.

    Parameters
    ----------
    T_min, T_max : float or sequence of n floats
        Lower and upper tension limits per cable, N.
    n : int
        Number of cables (when scalars are given).
    key : str
        Config key for messages.

    Attributes
    ----------
    T0 : tuple of floats
        Box centre ``(T_min + T_max) / 2`` (5.3.10), N.
    r : float
        Radius of the ball around ``T0`` used by rule (b), N.  The thesis defines
        ``r = (max T_max - min T_min) / 2``, which is the inscribed radius only when all
        cables have the same limits; here ``r = min_i (T_max,i - T_min,i) / 2``, the
        largest ball around ``T0`` inside the box (equal for the chapter's uniform
        [0, 5] N).

    Raises
    ------
    ConfigError
        ``T_min > T_max`` for some cable, or a negative ``T_min`` (cables only pull).
    """

    def __init__(self, T_min: float | Sequence[float], T_max: float | Sequence[float], n: int = 6,
                 key: str = "tension", file: str | None = None) -> None:
        def vec(v, name):
            if isinstance(v, (int, float)):
                return (float(v),) * n
            v = tuple(float(x) for x in v)
            if len(v) != n:
                raise ConfigError(f"has {len(v)} elements, needs one per cable ({n})",
                                  file=file, key=f"{key}_{name}")
            return v

        lo, hi = vec(T_min, "min"), vec(T_max, "max")
        for i, (a, b) in enumerate(zip(lo, hi)):
            if not (math.isfinite(a) and math.isfinite(b)):
                raise ConfigError(f"cable {i + 1}: limits must be finite, got [{a}, {b}] N",
                                  file=file, key=f"{key}_min")
            if a > b:
                raise ConfigError(f"cable {i + 1}: T_min = {a} N exceeds T_max = {b} N; "
                                  f"allowed: T_min <= T_max", file=file, key=f"{key}_min")
            if a < 0:
                raise ConfigError(f"cable {i + 1}: T_min = {a} N is negative; a cable can only "
                                  f"pull (allowed: T_min >= 0)", file=file, key=f"{key}_min")
        self.n = n
        self.T_min, self.T_max = lo, hi
        self.T0 = tuple(0.5 * (a + b) for a, b in zip(lo, hi))
        self.r = min(0.5 * (b - a) for a, b in zip(lo, hi))


def pinv_rows(row1: Sequence[float],
              row2: Sequence[float]) -> tuple[float, float, float, tuple[float, float, float]]:
    """``(A A^T)^-1`` of a 2 x n ``A`` given by its rows, as plain floats.

    ``A^+ x = A^T (A A^T)^-1 x``; with ``y = (A A^T)^-1 x``, ``||A^+ x||^2 = y^T (A A^T) y``.

    Returns
    -------
    tuple
        ``(s11, s12, s22, (a11, a12, a22))``: the inverse and ``A A^T`` itself.

    Raises
    ------
    ArithmeticError
        When A has lost rank (``det A A^T`` is zero to rounding).
    """
    a11 = a12 = a22 = 0.0
    for u, v in zip(row1, row2):
        a11 += u * u
        a12 += u * v
        a22 += v * v
    det = a11 * a22 - a12 * a12
    if not det > 1e-18 * (a11 + a22) ** 2:
        raise ArithmeticError(f"structure matrix A(q) lost rank (det A A^T = {det:.3g})")
    inv = 1.0 / det
    return a22 * inv, -a12 * inv, a11 * inv, (a11, a12, a22)


def closed_form(row1: Sequence[float], row2: Sequence[float], tau1: float, tau2: float,
                T0: Sequence[float]) -> list[float]:
    """Pott's closed-form tensions ``T = T0 + A^+ (tau - A T0)``, N (a list).

    Equal to ``A^+ tau + N_A N_A^T T0`` (``N_A N_A^T = I - A^+ A``) and to the thesis'
    ``A_bar^-1 tau_bar`` with the optimal K (5.3.15-5.3.17), whatever the virtual
    torques.
    """
    s11, s12, s22, _ = pinv_rows(row1, row2)
    e1 = tau1 - sum(a * t for a, t in zip(row1, T0))
    e2 = tau2 - sum(a * t for a, t in zip(row2, T0))
    y1 = s11 * e1 + s12 * e2
    y2 = s12 * e1 + s22 * e2
    return [t + a * y1 + b * y2 for t, a, b in zip(T0, row1, row2)]


def gamma_intervals(TG: Sequence[float], tR: Sequence[float], limits: TensionLimits, gamma_min: float = 0.0,
                    gamma_max: float = math.inf) -> dict[str, tuple[float, float] | None]:
    """Admissible gamma for ``T(gamma) = TG + gamma tR`` by rules (a), (b), (c).

    Parameters
    ----------
    TG, tR : sequences of n floats
        Tensions of the gamma-independent part and per unit gamma, N and N per gamma:
        ``TG = T0 + A^+ (tau_G - A T0)``, ``tR = A^+ tau_R``.
    limits : TensionLimits
    gamma_min, gamma_max : float
        The search range of gamma (gamma >= 0: a negative gamma drives away from the field).

    Returns
    -------
    dict
        ``{"a": (lo, hi), "b": (lo, hi), "c": (lo, hi)}``, each intersected with
        ``[gamma_min, gamma_max]``; ``None`` for an empty interval.  With
        ``w = tR`` and ``v = T0 - TG`` (5.3.19):

        (a) ``(||v|| - r)/||w|| <= gamma <= (||v|| + r)/||w||`` (5.3.21), from the reverse
            triangle inequality: necessary for the ball, not sufficient;
        (b) ``||gamma w - v|| <= r`` exactly: ``gamma^2 w.w - 2 gamma w.v + v.v - r^2 <= 0``
            between the roots of (5.3.14);
        (c) ``T_min,i <= TG_i + gamma tR_i <= T_max,i`` for every cable: the intersection
            of n half-lines (or n intervals); the ball of (b) is an inner set of this box.
    """
    T0, r = limits.T0, limits.r
    ww = wv = vv = 0.0
    lo_c, hi_c = gamma_min, gamma_max
    for tg, tr, t0, tmin, tmax in zip(TG, tR, T0, limits.T_min, limits.T_max):
        v = t0 - tg
        ww += tr * tr
        wv += tr * v
        vv += v * v
        if tr > 0.0:
            a, b = (tmin - tg) / tr, (tmax - tg) / tr
        elif tr < 0.0:
            a, b = (tmax - tg) / tr, (tmin - tg) / tr
        else:
            if tg < tmin - ROUNDING_TOLERANCE_N or tg > tmax + ROUNDING_TOLERANCE_N:
                lo_c, hi_c = 1.0, 0.0
            continue
        if a > lo_c:
            lo_c = a
        if b < hi_c:
            hi_c = b

    def clip(lo, hi):
        lo, hi = max(lo, gamma_min), min(hi, gamma_max)
        return (lo, hi) if lo <= hi else None

    if ww > 0.0:
        nw, nv = math.sqrt(ww), math.sqrt(vv)
        rule_a = clip((nv - r) / nw, (nv + r) / nw)
        disc = wv * wv - ww * (vv - r * r)
        if disc >= 0.0:
            root = math.sqrt(disc)
            rule_b = clip((wv - root) / ww, (wv + root) / ww)
        else:
            rule_b = None
    else:  # no gamma dependence: all or nothing
        full = clip(gamma_min, gamma_max) if vv <= r * r else None
        rule_a = rule_b = full
    return {"a": rule_a, "b": rule_b, "c": clip(lo_c, hi_c)}


def choose_gamma(interval: tuple[float, float] | None, nominal: float) -> float | None:
    """The gamma of ``interval`` closest to ``nominal``; ``None`` if the interval is empty."""
    if interval is None:
        return None
    lo, hi = interval
    return lo if nominal < lo else hi if nominal > hi else nominal


def saturate(T: list[float], limits: TensionLimits) -> list[float]:
    """Tensions clipped to the box, in place; returns T."""
    for i, (tmin, tmax) in enumerate(zip(limits.T_min, limits.T_max)):
        t = T[i]
        if t < tmin:
            T[i] = tmin
        elif t > tmax:
            T[i] = tmax
    return T


def violation(T: list[float], limits: TensionLimits) -> float:
    """Largest violation of the box by ``T``, N (0 inside); rounding overshoots of at most
    :data:`ROUNDING_TOLERANCE_N` are put back on the limit in place."""
    worst = 0.0
    for i, (tmin, tmax) in enumerate(zip(limits.T_min, limits.T_max)):
        t = T[i]
        if t < tmin:
            if tmin - t <= ROUNDING_TOLERANCE_N:
                T[i] = tmin
            elif tmin - t > worst:
                worst = tmin - t
        elif t > tmax:
            if t - tmax <= ROUNDING_TOLERANCE_N:
                T[i] = tmax
            elif t - tmax > worst:
                worst = t - tmax
    return worst


def augmented_inverse(
        A: np.ndarray, tau_virtual: Sequence[float] | np.ndarray, T0: Sequence[float] | np.ndarray,
        tau_real: Sequence[float] | np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The thesis' augmented inverse ``A_bar^-1 = (A^+  N_A K)`` with the optimal K.

    Parameters
    ----------
    A : array_like, shape (m, n)
        Structure matrix, full row rank.
    tau_virtual : array_like, shape (n - m,)
        The virtual torques ``tau_bar_nm`` (last n - m elements of ``tau_bar``).
    T0 : array_like, shape (n,)
        Box centre, N.
    tau_real : array_like, shape (m,), optional
        Not needed: ``N_A^+ A^+ = 0``, so the optimal K does not depend on it; accepted
        to evaluate the right-hand side of (5.3.17) as printed.

    Returns
    -------
    Abar_inv : ndarray, shape (n, n)
    K : ndarray, shape (n - m,)
        Diagonal of K from (5.3.17): ``K tau_nm = N_A^+ (T0 - A^+ tau_m)`` element-wise,
        ``k_j = (N_A^T T0)_j / tau_nm,j`` (undefined, ``inf``, where ``tau_nm,j = 0``).
    N_A : ndarray, shape (n, n - m)
        Orthonormal null-space basis (``N_A^+ = N_A^T``).
    B : ndarray, shape (n - m, n)
        ``B = K^-1 N_A^T``, the lower block of ``A_bar = (A; B)`` (5.3.3), so that
        ``A_bar A_bar^-1 = I``.
    """
    A = np.asarray(A, float)
    m, n = A.shape
    _, _, vt = np.linalg.svd(A)
    N = vt[m:].T
    Ap = np.linalg.pinv(A)
    rhs = N.T @ (np.asarray(T0, float) - (Ap @ np.asarray(tau_real, float)
                                          if tau_real is not None else 0.0))
    tv = np.asarray(tau_virtual, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        K = rhs / tv
    Abar_inv = np.hstack([Ap, N * K])
    with np.errstate(divide="ignore"):
        B = (N / K).T
    return Abar_inv, K, N, B


def qp_tensions(A: np.ndarray, tau: Sequence[float] | np.ndarray, limits: TensionLimits,
                T_ref: Sequence[float] | np.ndarray | None = None,
                relax_weight: float = 1e6) -> tuple[np.ndarray, bool]:
    """QP distribution ``min ||T - T_ref||^2  s.t.  A T = tau,  T_min <= T <= T_max``.

    Solved with quadprog (Goldfarb-Idnani dual active set, dense).  When the equality
    cannot be met inside the box the problem is infeasible; the relaxed problem
    ``min relax_weight ||A T - tau||^2 + ||T - T_ref||^2`` over the box is solved instead
    (always feasible): the tensions stay in the box and the torque is approximated.

    Parameters
    ----------
    A : ndarray, shape (m, n)
    tau : ndarray, shape (m,)
    limits : TensionLimits
    T_ref : ndarray, optional
        Preferred tensions, default the box centre T0.

    Returns
    -------
    T : ndarray, shape (n,)
    feasible : bool
        False when the relaxed problem was solved.
    """
    import quadprog

    n = A.shape[1]
    ref = np.asarray(limits.T0 if T_ref is None else T_ref, float)
    lo, hi = np.asarray(limits.T_min), np.asarray(limits.T_max)
    eye = np.eye(n)
    C = np.hstack([A.T, eye, -eye])
    b = np.concatenate([tau, lo, -hi])
    try:
        T = quadprog.solve_qp(eye, ref, C, b, A.shape[0])[0]
        return T, True
    except ValueError:  # "constraints are inconsistent, no solution"
        G = relax_weight * (A.T @ A) + eye
        a = relax_weight * (A.T @ tau) + ref
        T = quadprog.solve_qp(G, a, np.hstack([eye, -eye]), np.concatenate([lo, -hi]), 0)[0]
        return np.clip(T, lo, hi), False
