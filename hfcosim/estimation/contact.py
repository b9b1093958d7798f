"""Contact point (and force) on a cylindrical arm link from one 6-axis wrench.

Implements thesis section 3.1.1 (one contact, eqs. 3.1.5-3.1.27) and 3.1.2 (two contacts
on one arm, eqs. 3.1.28-3.1.33).  The derivation, and the places where the thesis text
is garbled, are written up in ``docs/estimation.md``.

Frame convention (all functions here): the *cylinder frame* (thesis: flexion-axis frame
Sigma_H) has its z axis along the axis of the arm cylinder and its origin on that axis.
``force`` is the contact force exerted *by the object on the arm* (it pushes into the
cylinder), ``moment`` is its moment about the frame origin, ``moment = point x force``.
``S = diag(1, 1, 0)`` projects onto the cross-section.

Problem (3.1.6)::

    minimise   ||F x p + M||^2          (= ||M - p x F||^2, zero for exact data)
    subject to ||S p|| = r              (I:  p on the cylinder surface)
               (S p)^T G <= 0           (II: the force points into the cylinder)

with ``G = F`` for one contact.  Geometrically ``||F x p + M||^2 = |F|^2 dist(p, L)^2 +
(F.M)^2/|F|^2`` where ``L = {a + t F}``, ``a = F x M / |F|^2`` is the line of action, so
the estimate is the point of the (inward-facing half of the) surface nearest to ``L``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import InvalidInput, frozen, nonnegative, positive, scalar, unit3, vec3
from .frames import EstimationInputError
from collections.abc import Sequence
from typing import Any

__all__ = [
    "ContactEstimate",
    "TwoContactEstimate",
    "estimate_contact",
    "estimate_two_contacts",
    "contact_normals",
    "LINE_INTERSECTS",
    "CLOSEST",
    "BOUNDARY",
    "INVALID",
]

#: ``case`` of a lambda = 0 solution (3.1.18): the line of action meets the cylinder.
LINE_INTERSECTS = "line-intersects"
#: ``case`` of a lambda != 0 solution (3.1.27): the line misses, nearest surface point.
CLOSEST = "closest"
#: ``case`` when constraint II is active with a non-zero multiplier (two-contact only).
BOUNDARY = "boundary"
#: ``case`` of an invalid result.
INVALID = "invalid"

_sqrt = math.sqrt
_isfinite = math.isfinite


@dataclass(frozen=True, slots=True, eq=False)
class ContactEstimate:
    """Estimated contact point on a cylinder (result of :func:`estimate_contact`).

    Attributes
    ----------
    point : numpy.ndarray of shape (3,) or None
        Contact point in the cylinder frame, m (read-only); ``None`` when not valid.
    case : str
        ``"line-intersects"`` (lambda = 0, eq. 3.1.18: the line of action meets the
        surface; the entry point is returned), ``"closest"`` (lambda != 0, eq. 3.1.27:
        the line misses; the surface point nearest to it is returned) or ``"invalid"``.
    residual : float or None
        ``||F x p + M||`` at the estimate, N m (zero for exact data).
    valid : bool
        Whether ``point`` is a meaningful estimate.
    reason : str
        Why the estimate is not valid; ``""`` when valid.
    multiplier : float or None
        Lagrange multiplier lambda of constraint I for the Lagrangian
        ``1/2 ||F x p + M||^2 + 1/2 lambda (||S p||^2 - r^2)`` (3.1.7), N^2:
        0 in case ``"line-intersects"``, ``|F|^2 (d/r - 1) > 0`` in case ``"closest"``
        (d: distance between the line of action and the cylinder axis).
    """

    point: object
    case: str
    residual: object
    valid: bool
    reason: str
    multiplier: object = None


@dataclass(frozen=True, slots=True, eq=False)
class TwoContactEstimate:
    """Two contacts A and B on one arm (result of :func:`estimate_two_contacts`).

    Attributes
    ----------
    point_a, point_b : numpy.ndarray of shape (3,) or None
        Contact points in the frame of the cylinder that carries B, m.
    force_a, force_b : numpy.ndarray of shape (3,) or None
        Contact forces exerted by the object on the arm at A and B, same frame, N.
    case : str
        How B was found: ``"line-intersects"``, ``"closest"``, ``"boundary"`` (the
        constraint (S p_B)^T F_B <= 0 is active) or ``"invalid"``.
    residual : float or None
        Moment residual ``||M - p_A x F_A - p_B x F_B||``, N m.
    force_residual : float or None
        Force residual ``||F - F_A - F_B||`` of the normal-force fit (3.1.29), N.
    valid : bool
        Whether the estimate is meaningful.
    reason : str
        Why not; ``""`` when valid.
    """

    point_a: object
    point_b: object
    force_a: object
    force_b: object
    case: str
    residual: object
    force_residual: object
    valid: bool
    reason: str


def _invalid_contact(reason):
    return ContactEstimate(None, INVALID, None, False, reason, None)


def _no_contact(reason):
    return reason, None, INVALID, 0.0, 0.0


def _invalid_two(reason):
    return TwoContactEstimate(None, None, None, None, INVALID, None, None, False, reason)


def _no_two(reason):
    return reason, None


def estimate_contact(force: Sequence[float] | np.ndarray, moment: Sequence[float] | np.ndarray,
                     radius: float, *, min_force: float = 1e-6, axial_tol: float = 1e-9) -> ContactEstimate:
    """Estimate the single contact point on a cylinder from a force and moment.

    Closed-form solution of problem (3.1.6): minimise ``||F x p + M||^2`` subject to
    ``||S p|| = r`` and ``(S p)^T F <= 0``.  Let ``a = F x M / |F|^2`` and let ``h`` be
    the point of the line of action ``a + t F`` nearest to the cylinder axis, at
    distance ``d = ||S h||`` from it.  Then (see ``docs/estimation.md``)

    * ``d <= r`` (lambda = 0, 3.1.18): ``p = h - sqrt(r^2 - d^2) / ||S F|| * F``, the
      point where the line enters the cylinder (there ``(S p)^T F <= 0``);
    * ``d > r`` (lambda != 0, 3.1.27): ``p = (r/d) S h + h_z e_z``, the surface point
      nearest to the line; the force is tangent to the surface there.

    Parameters
    ----------
    force : array_like of shape (3,)
        Contact force on the arm in the cylinder frame (z along the cylinder axis,
        origin on the axis), N.  It pushes into the cylinder.
    moment : array_like of shape (3,)
        Moment of the contact force about the cylinder-frame origin, N m
        (``moment = point x force``).
    radius : float
        Cylinder radius r, m (> 0).
    min_force : float, optional
        Forces with ``|F| <= min_force`` (N) carry no usable line of action and give an
        invalid result.
    axial_tol : float, optional
        Forces with ``||S F|| <= axial_tol * |F|`` (parallel to the axis) give an
        invalid result: the contact height is then unobservable.

    Returns
    -------
    ContactEstimate
        ``valid=False`` with a ``reason`` for degenerate input (force below
        ``min_force``, force along the axis, NaN/inf, wrong shape or type, radius
        <= 0); this function does not raise and emits no numpy warnings.
    """
    try:
        fx, fy, fz = vec3(force, "force")
        mx, my, mz = vec3(moment, "moment")
        r = (radius if (type(radius) is float and radius > 0.0 and radius < math.inf)
             else positive(radius, "radius"))
        fmin = (min_force if (type(min_force) is float and min_force >= 0.0)
                else nonnegative(min_force, "min_force"))
        atol = (axial_tol if (type(axial_tol) is float and axial_tol >= 0.0)
                else nonnegative(axial_tol, "axial_tol"))
    except InvalidInput as exc:
        return _invalid_contact(str(exc))

    reason, point, case, res, lam = _contact_values(fx, fy, fz, mx, my, mz, r, fmin, atol)
    if reason:
        return _invalid_contact(reason)
    return ContactEstimate(frozen(point), case, res, True, "", lam)


def _contact_values(fx: float, fy: float, fz: float, mx: float, my: float, mz: float, r: float, fmin: float,
                   atol: float) -> tuple[str, tuple[float, float, float] | None, str, float, float]:
    """The closed form of :func:`estimate_contact` on checked plain floats (the per-step path).

    Returns ``(reason, point, case, residual, multiplier)``; ``reason`` is ``""`` when valid,
    else the others are ``None, "invalid", 0.0, 0.0``.
    """
    ff = fx * fx + fy * fy + fz * fz
    if ff == math.inf:
        return _no_contact("numerical overflow: force too large for float64")
    fn = _sqrt(ff)
    if not fn > fmin:
        return _no_contact(
            f"force magnitude {fn:.3g} N is not above min_force = {fmin:.3g} N: no line of action"
        )
    sf2 = fx * fx + fy * fy
    if sf2 == 0.0 or sf2 <= atol * atol * ff:
        return _no_contact(
            f"force ({fx:.3g}, {fy:.3g}, {fz:.3g}) N is parallel to the cylinder axis "
            f"(||S F|| = {_sqrt(sf2):.3g} N): the contact height is unobservable"
        )
    # a = F x M / |F|^2: the point of the line of action nearest to the origin
    ax = (fy * mz - fz * my) / ff
    ay = (fz * mx - fx * mz) / ff
    az = (fx * my - fy * mx) / ff
    # h = a + t F: the point of the line nearest to the cylinder axis, d = ||S h||
    t = -(ax * fx + ay * fy) / sf2
    hx = ax + t * fx
    hy = ay + t * fy
    hz = az + t * fz
    d2 = hx * hx + hy * hy
    r2 = r * r
    if d2 <= r2:  # lambda = 0: entry point of the line into the cylinder (3.1.18)
        s = _sqrt((r2 - d2) / sf2)
        px = hx - s * fx
        py = hy - s * fy
        pz = hz - s * fz
        case = LINE_INTERSECTS
        lam = 0.0
    else:  # lambda != 0: nearest surface point to the line (3.1.27)
        d = _sqrt(d2)
        k = r / d
        px = k * hx
        py = k * hy
        pz = hz
        case = CLOSEST
        lam = ff * (d / r - 1.0)
    ex = fy * pz - fz * py + mx
    ey = fz * px - fx * pz + my
    ez = fx * py - fy * px + mz
    res = _sqrt(ex * ex + ey * ey + ez * ez)
    if not (_isfinite(px) and _isfinite(py) and _isfinite(pz) and _isfinite(res) and _isfinite(lam)):
        return _no_contact("numerical overflow: force or moment too large for float64")
    return "", (px, py, pz), case, res, lam



# --------------------------------------------------------------------------------------
# General solver: objective with force F, constraint II with another vector G
# --------------------------------------------------------------------------------------


def _objective(f, m, p):
    fx, fy, fz = f
    ex = fy * p[2] - fz * p[1] + m[0]
    ey = fz * p[0] - fx * p[2] + m[1]
    ez = fx * p[1] - fy * p[0] + m[2]
    return ex * ex + ey * ey + ez * ez


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _best_height(f, m, qx, qy):
    """z minimising ||F x (q + z e_z) + M||^2 for a fixed cross-section point q."""
    fx, fy, fz = f
    # F x e_z = (fy, -fx, 0);  F x q = (-fz qy, fz qx, fx qy - fy qx)
    wx = -fz * qy + m[0]
    wy = fz * qx + m[1]
    return -(fy * wx - fx * wy) / (fx * fx + fy * fy)


def _solve_cylinder(f, m, r, g):
    """Global minimiser of ||F x p + M||^2 s.t. ||S p|| = r, (S p)^T G <= 0.

    Enumerates every KKT point (docs/estimation.md, "general constraint vector"):
    the two intersections of the line of action with the surface (lambda = 0), the two
    stationary points with (S p)^T F = 0 (lambda != 0), and the two points on the
    boundary (S p)^T G = 0 with the best height.  ``f`` must have ||S F|| > 0.
    Returns ``(point, case)``.
    """
    fx, fy, fz = f
    gx, gy = g[0], g[1]
    ff = fx * fx + fy * fy + fz * fz
    sf2 = fx * fx + fy * fy
    ax = (fy * m[2] - fz * m[1]) / ff
    ay = (fz * m[0] - fx * m[2]) / ff
    az = (fx * m[1] - fy * m[0]) / ff
    t = -(ax * fx + ay * fy) / sf2
    h = (ax + t * fx, ay + t * fy, az + t * fz)
    d2 = h[0] * h[0] + h[1] * h[1]
    r2 = r * r
    sg = _sqrt(gx * gx + gy * gy)
    tol = 1e-12 * r * sg  # feasibility tolerance on (S p)^T G, N m

    # lambda = 0: both intersections minimise the objective; take a feasible one, the
    # most inward-pointing if both are feasible (ties broken towards (S p)^T G minimal)
    if d2 <= r2:
        s = _sqrt((r2 - d2) / sf2)
        cands = [(h[0] - s * fx, h[1] - s * fy, h[2] - s * fz), (h[0] + s * fx, h[1] + s * fy, h[2] + s * fz)]
        feas = [(p[0] * gx + p[1] * gy, p) for p in cands if p[0] * gx + p[1] * gy <= tol]
        if feas:
            return min(feas, key=lambda c: c[0])[1], LINE_INTERSECTS

    options = []  # (objective, (S p)^T G, point, case)
    # lambda != 0: q perpendicular to S F, at the nearest or the farthest side
    if d2 > 0.0:
        d = _sqrt(d2)
        nx, ny = h[0] / d, h[1] / d
    else:
        sfn = _sqrt(sf2)
        nx, ny = -fy / sfn, fx / sfn
    for sign in (1.0, -1.0):
        qx, qy = sign * r * nx, sign * r * ny
        c = qx * gx + qy * gy
        if c <= tol:
            p = (qx, qy, _best_height(f, m, qx, qy))
            options.append((_objective(f, m, p), c, p, CLOSEST))
    # constraint II active: q perpendicular to S G (unless S G is parallel to S F: then
    # these are the stationary points above, e.g. always for G = F)
    if sg > 0.0 and abs(fx * gy - fy * gx) > 1e-12 * sg * _sqrt(sf2):
        bx, by = -gy / sg, gx / sg
        for sign in (1.0, -1.0):
            qx, qy = sign * r * bx, sign * r * by
            p = (qx, qy, _best_height(f, m, qx, qy))
            options.append((_objective(f, m, p), 0.0, p, BOUNDARY))
    best = min(options, key=lambda o: (o[0], o[1]))
    return best[2], best[3]


def contact_normals(theta_a: float, theta_b: float, reference: Sequence[float] | np.ndarray,
                    axis: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directions I_OA, I_OB from the object centre to two contacts (Fig. 3.6).

    The two contacts lie on one cross-section of the held object (a cylinder with axis
    ``axis``).  Their angles are measured from ``reference`` on opposite sides::

        I_OA = cos(theta_a) e + sin(theta_a) (k x e)
        I_OB = cos(theta_b) e - sin(theta_b) (k x e)

    with ``e`` the unit reference direction projected onto the cross-section and ``k``
    the unit object axis, so the angle between the normals is ``theta_a + theta_b``
    (90 deg for the thesis' theta1 = 30 deg, theta2 = 60 deg: orthogonal normals, for
    which the projection (3.1.29) is exact).

    Parameters
    ----------
    theta_a, theta_b : float
        Contact angles, rad.
    reference : array_like of shape (3,)
        Reference direction in the cross-section (any frame; not parallel to ``axis``).
    axis : array_like of shape (3,)
        Direction of the object's axis, same frame.

    Returns
    -------
    tuple of numpy.ndarray
        ``(I_OA, I_OB)``, unit vectors in the frame of ``reference``.

    Raises
    ------
    EstimationInputError
        If an input is not finite, has the wrong shape, or ``reference`` is parallel to
        ``axis``.
    """
    try:
        ta = scalar(theta_a, "theta_a")
        tb = scalar(theta_b, "theta_b")
        k = np.array(unit3(axis, "axis"))
        e = np.array(vec3(reference, "reference"))
    except InvalidInput as exc:
        raise EstimationInputError(f"contact_normals: {exc}") from None
    e = e - (e @ k) * k
    n = float(np.linalg.norm(e))
    if not n > 1e-12:
        raise EstimationInputError("contact_normals: reference must not be parallel to axis")
    e /= n
    w = np.cross(k, e)
    return frozen(math.cos(ta) * e + math.sin(ta) * w), frozen(math.cos(tb) * e - math.sin(tb) * w)


def estimate_two_contacts(
    force: Sequence[float] | np.ndarray,
    moment: Sequence[float] | np.ndarray,
    radius: float,
    *,
    normal_a: Sequence[float] | np.ndarray,
    normal_b: Sequence[float] | np.ndarray,
    object_radius: float,
    min_force: float = 1e-6,
    axial_tol: float = 1e-9,
) -> TwoContactEstimate:
    """Estimate two contacts A, B of one arm with a cylindrical object (3.1.28-3.1.33).

    Model (thesis Fig. 3.4/3.6): both contacts lie on one cross-section circle (radius
    R) of the held object; the contact forces are normal (frictionless), so
    ``F_A = f_A I_OA`` and ``F_B = f_B I_OB`` with known unit directions I_OA, I_OB from
    the object's centre to the contacts (from the contact angles, see
    :func:`contact_normals`) and unknown magnitudes ``f_A, f_B >= 0``.  Contact B lies on
    the arm cylinder of this frame (radius r).  The sensor measures (3.1.28)
    ``F = F_A + F_B`` and ``M = p_A x F_A + p_B x F_B``.

    1. Magnitudes by least squares on ``F = f_A I_OA + f_B I_OB`` (3.1.29; equals the
       thesis' projections ``f_A = F.I_OA``, ``f_B = F.I_OB`` for orthogonal normals).
    2. Chord ``p_A - p_B = R (I_OA - I_OB)`` (3.1.30), so
       ``M' = M - R (I_OA - I_OB) x F_A = p_B x F`` (3.1.31).
    3. ``p_B`` solves (3.1.32): minimise ``||F x p_B + M'||^2`` s.t. ``||S p_B|| = r``,
       ``(S p_B)^T F_B <= 0`` (closed form over all KKT points).
    4. ``p_A = p_B + R (I_OA - I_OB)`` (3.1.33).

    Parameters
    ----------
    force : array_like of shape (3,)
        Total contact force on the arm, frame of the cylinder carrying B (z along its
        axis, origin on the axis), N.
    moment : array_like of shape (3,)
        Total moment about that frame's origin, N m.
    radius : float
        Arm cylinder radius r, m.
    normal_a, normal_b : array_like of shape (3,)
        Directions I_OA, I_OB from the object centre to A and B in the same frame
        (normalised here).  They are the directions of the contact forces on the arm.
    object_radius : float
        Radius R of the held object, m.
    min_force : float, optional
        Minimum total force, N; contact magnitudes below ``-min_force`` (pulling
        contacts) make the result invalid.
    axial_tol : float, optional
        As in :func:`estimate_contact`.

    Returns
    -------
    TwoContactEstimate
        Never raises; degenerate input gives ``valid=False`` with a ``reason``.
    """
    try:
        f = vec3(force, "force")
        m = vec3(moment, "moment")
        r = positive(radius, "radius")
        big_r = positive(object_radius, "object_radius")
        na = unit3(normal_a, "normal_a")
        nb = unit3(normal_b, "normal_b")
        fmin = nonnegative(min_force, "min_force")
        atol = nonnegative(axial_tol, "axial_tol")
    except InvalidInput as exc:
        return _invalid_two(str(exc))
    reason, values = _two_contact_values(f, m, r, big_r, na, nb, fmin, atol)
    if reason:
        return _invalid_two(reason)
    p_a, p_b, force_a, force_b, case, residual, fres = values
    return TwoContactEstimate(
        frozen(p_a), frozen(p_b), frozen(force_a), frozen(force_b), case, residual, fres, True, ""
    )


def _two_contact_values(f: tuple[float, float, float], m: tuple[float, float, float], r: float, big_r: float,
                       na: tuple[float, float, float], nb: tuple[float, float, float], fmin: float,
                       atol: float) -> tuple[str, tuple[Any, ...] | None]:
    """:func:`estimate_two_contacts` on checked plain floats (unit normals; the per-step path).

    Returns ``(reason, values)``: ``reason`` is ``""`` when valid and ``values`` is
    ``(point_a, point_b, force_a, force_b, case, residual, force_residual)`` with tuples.
    """
    fx, fy, fz = f
    ff = fx * fx + fy * fy + fz * fz
    if ff == math.inf:
        return _no_two("numerical overflow: force too large for float64")
    fn = _sqrt(ff)
    if not fn > fmin:
        return _no_two(f"force magnitude {fn:.3g} N is not above min_force = {fmin:.3g} N")
    sf2 = fx * fx + fy * fy
    if sf2 == 0.0 or sf2 <= atol * atol * ff:
        return _no_two("total force is parallel to the cylinder axis: the height of B is unobservable")
    c = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]
    det = 1.0 - c * c
    if not det > 1e-9:
        return _no_two("normal_a and normal_b are (anti)parallel: the two magnitudes are not separable")
    fa_proj = fx * na[0] + fy * na[1] + fz * na[2]
    fb_proj = fx * nb[0] + fy * nb[1] + fz * nb[2]
    mag_a = (fa_proj - c * fb_proj) / det
    mag_b = (fb_proj - c * fa_proj) / det
    if mag_a < -fmin or mag_b < -fmin:
        return _no_two(
            f"fitted normal forces f_A = {mag_a:.3g} N, f_B = {mag_b:.3g} N: a contact would pull, "
            "the wrench is not explained by two pushing contacts with these normals"
        )
    force_a = (mag_a * na[0], mag_a * na[1], mag_a * na[2])
    force_b = (mag_b * nb[0], mag_b * nb[1], mag_b * nb[2])
    chord = (big_r * (na[0] - nb[0]), big_r * (na[1] - nb[1]), big_r * (na[2] - nb[2]))
    # M' = M - chord x F_A = p_B x F   (3.1.31)
    mred = (
        m[0] - (chord[1] * force_a[2] - chord[2] * force_a[1]),
        m[1] - (chord[2] * force_a[0] - chord[0] * force_a[2]),
        m[2] - (chord[0] * force_a[1] - chord[1] * force_a[0]),
    )
    p_b, case = _solve_cylinder(f, mred, r, force_b)
    p_a = (p_b[0] + chord[0], p_b[1] + chord[1], p_b[2] + chord[2])
    # moment residual of the fitted model, M - p_A x F_A - p_B x F_B (differs from the
    # objective of (3.1.32), which uses the measured F, when F != F_A + F_B)
    ma = _cross(p_a, force_a)
    mb = _cross(p_b, force_b)
    ex, ey, ez = m[0] - ma[0] - mb[0], m[1] - ma[1] - mb[1], m[2] - ma[2] - mb[2]
    residual = _sqrt(ex * ex + ey * ey + ez * ez)
    dfx, dfy, dfz = (f[0] - force_a[0] - force_b[0], f[1] - force_a[1] - force_b[1],
                     f[2] - force_a[2] - force_b[2])
    fres = _sqrt(dfx * dfx + dfy * dfy + dfz * dfz)
    values = p_a + p_b + force_a + force_b + (residual, fres)
    if not _isfinite(sum(values)):  # NaN and inf propagate; a finite sum of finite terms cannot be inf
        if not all(_isfinite(v) for v in values):
            return _no_two("numerical overflow: force or moment too large for float64")
    return "", (p_a, p_b, force_a, force_b, case, residual, fres)
