"""Centre of gravity of a cylindrical object held by two arms (thesis eqs. 3.1.34-3.1.36).

The object is a uniform cylinder (radius R, length L, mass M) lying on the arms; each
arm touches it at one or two points.  Every input here is in the *origin frame* (bring
contact points and forces there with :func:`hfcosim.estimation.transform_point` and
``R @ f``, eq. 3.1.34).

Model and static equilibrium (``docs/estimation.md``): the contacts are frictionless,
so the force the arm exerts on the object, ``-F_j``, is normal to the surface and its
line of action passes through the object axis at ``c_j = p_j - R F_j / |F_j|``.  Each
arm's resultant ``-F_arm = -sum F_j`` therefore acts at the axis point ``A_arm`` (the
centre of its cross-section).  With the weight ``M g`` at the CoG G on the axis,

* force balance:  ``F_right + F_left = M g``;
* moment balance about G: ``(A_R - G) x F_R + (A_L - G) x F_L = 0``, and with
  ``A_R = G - L_R u``, ``A_L = G + L_L u`` (u the unit axis from right to left) and
  both forces normal to u, ``L_R F_R = L_L F_L``: the forces are parallel and
  ``||F_R|| L_R = ||F_L|| L_L`` (3.1.35), with ``L_R + L_L = L_RL``.

Hence (3.1.36) ``L_R = ||F_L|| / (||F_R|| + ||F_L||) L_RL`` and
``G = A_R + L_R u = A_L - L_L u``; with the measured ``L_RL = ||A_L - A_R||`` this is
``G = (||F_R|| A_R + ||F_L|| A_L) / (||F_R|| + ||F_L||)``, exact for exact data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import InvalidInput, frozen, nonnegative, points, positive, vec3
from .frames import EstimationInputError
from collections.abc import Sequence

_sqrt = math.sqrt
_isfinite = math.isfinite

__all__ = ["CylinderObject", "THESIS_CYLINDER", "CogEstimate", "estimate_cog"]


@dataclass(frozen=True, slots=True)
class CylinderObject:
    """Known geometry of the held object: a uniform circular cylinder.

    Parameters
    ----------
    radius : float
        Radius R, m (the offset from a contact point to the object axis).
    mass : float or None
        Mass M, kg; with ``gravity`` it gives the force-balance residual.
    length : float or None
        Length L, m; a CoG estimate that puts a contact beyond an end of the object
        (``L_R`` or ``L_L`` > L/2) is reported invalid.
    contact_distance : float or None
        Known distance L_RL between the two arms' contact cross-sections, m.  ``None``
        uses the distance measured from the contact estimates.

    Raises
    ------
    EstimationInputError
        If a value is not finite and positive, or ``contact_distance > length``.
    """

    radius: float
    mass: object = None
    length: object = None
    contact_distance: object = None

    def __post_init__(self):
        try:
            object.__setattr__(self, "radius", positive(self.radius, "radius"))
            for name in ("mass", "length", "contact_distance"):
                value = getattr(self, name)
                if value is not None:
                    object.__setattr__(self, name, positive(value, name))
        except InvalidInput as exc:
            raise EstimationInputError(f"CylinderObject: {exc}") from None
        if (self.length is not None and self.contact_distance is not None
                and self.contact_distance > self.length):
            raise EstimationInputError(
                f"CylinderObject: contact_distance = {self.contact_distance} m exceeds "
                f"length = {self.length} m"
            )


#: The object of the thesis' simulation and experiment (sections 3.2.2, 3.3.1).
THESIS_CYLINDER = CylinderObject(radius=0.0825, mass=3.8, length=1.0, contact_distance=0.597)


@dataclass(frozen=True, slots=True, eq=False)
class CogEstimate:
    """Centre-of-gravity estimate (result of :func:`estimate_cog`), origin frame.

    Attributes
    ----------
    point : numpy.ndarray of shape (3,) or None
        CoG estimate, m: the mean of ``by_right`` and ``by_left``.
    by_right, by_left : numpy.ndarray of shape (3,) or None
        ``A_R + L_R u`` and ``A_L - L_L u`` (thesis: RPg, LPg), m.  They coincide
        when ``contact_distance`` is measured rather than given.
    by_contact_right, by_contact_left : numpy.ndarray of shape (k, 3) or None
        The same from each contact's own axis point (thesis: RAPg, RBPg, LAPg, LBPg), m.
    axis : numpy.ndarray of shape (3,) or None
        Unit object-axis direction from the right to the left contact section.
    lever_right, lever_left : float or None
        L_R, L_L (3.1.36), m.
    load_right, load_left : float or None
        ``||F_R||``, ``||F_L||``: magnitudes of each arm's resultant contact force, N.
    separation : float or None
        Measured distance ``||A_L - A_R||`` between the two axis points, m.
    moment_residual : float or None
        ``||sum_j (p_j - G) x F_j||`` over all contacts: moment balance about G, N m.
    force_residual : float or None
        ``||F_R + F_L - M g||`` when mass and gravity are known, else None, N.
    valid : bool
        Whether the estimate is meaningful.
    reason : str
        Why not; ``""`` when valid.
    """

    point: object
    by_right: object
    by_left: object
    by_contact_right: object
    by_contact_left: object
    axis: object
    lever_right: object
    lever_left: object
    load_right: object
    load_left: object
    separation: object
    moment_residual: object
    force_residual: object
    valid: bool
    reason: str


def _invalid(reason):
    return CogEstimate(*([None] * 13), False, reason)


def _arm(pts, frc, radius, fmin, side):
    """One arm's per-contact axis points c_j = p_j - R F_j/|F_j|, their load-weighted mean A, the
    resultant force and its magnitude (tuples of floats); raises InvalidInput as the checks say."""
    if len(pts) != len(frc):
        raise InvalidInput(f"{side} arm: {len(pts)} contact points but {len(frc)} forces")
    centres = []
    sx = sy = sz = 0.0  # sum of |F_j| c_j
    tx = ty = tz = 0.0  # resultant force
    wsum = 0.0
    for j, (p, f) in enumerate(zip(pts, frc)):
        fx, fy, fz = f
        mag = _sqrt(fx * fx + fy * fy + fz * fz)
        if not mag > fmin:
            raise InvalidInput(
                f"{side} arm, contact {j}: force {mag:.3g} N is not above min_force = {fmin:.3g} N "
                "(no contact normal; drop the contact)"
            )
        cx = p[0] - radius * fx / mag
        cy = p[1] - radius * fy / mag
        cz = p[2] - radius * fz / mag
        centres.append((cx, cy, cz))
        sx += mag * cx
        sy += mag * cy
        sz += mag * cz
        wsum += mag
        tx += fx
        ty += fy
        tz += fz
    centre = (sx / wsum, sy / wsum, sz / wsum)
    load = _sqrt(tx * tx + ty * ty + tz * tz)
    if not load > fmin:
        raise InvalidInput(f"{side} arm: resultant force {load:.3g} N is not above min_force = {fmin:.3g} N")
    return centres, centre, (tx, ty, tz), load


def _rows(x, name):
    """``x`` as a list of finite 3-tuples of floats (fast for lists of 3-lists of floats)."""
    if type(x) is list and x and type(x[0]) is list:
        rows = []
        for row in x:
            if type(row) is not list or len(row) != 3:
                break
            a, b, c = row
            if not (type(a) is float and type(b) is float and type(c) is float and _isfinite(a + b + c)):
                break
            rows.append((a, b, c))
        else:
            return rows
    return [tuple(row) for row in points(x, name).tolist()]


def _cog_values(p_r, f_r, p_l, f_l, cylinder, g, fmin, smin):
    """The estimate of :func:`estimate_cog` in plain floats (the components' per-step path).

    ``p_r, f_r, p_l, f_l``: lists of finite 3-tuples (k >= 1 rows each), origin frame; ``g``:
    gravity 3-tuple or None; ``fmin``, ``smin``: checked thresholds.  Returns
    ``(reason, values)``: ``reason`` is ``""`` when valid, ``values`` then is
    ``(point, by_right, by_left, by_contact_right, by_contact_left, axis, lever_right,
    lever_left, load_right, load_left, separation, moment_residual, force_residual)`` with
    tuples for vectors and lists of tuples for the per-contact points.
    """
    big_r = cylinder.radius
    try:
        c_r, a_r, tot_r, w_r = _arm(p_r, f_r, big_r, fmin, "right")
        c_l, a_l, tot_l, w_l = _arm(p_l, f_l, big_r, fmin, "left")
    except InvalidInput as exc:
        return str(exc), None
    if not _isfinite(a_r[0] + a_r[1] + a_r[2] + a_l[0] + a_l[1] + a_l[2] + w_r + w_l) and not (
            all(_isfinite(v) for v in a_r + a_l) and _isfinite(w_r + w_l)):  # the sum may overflow alone
        return "numerical overflow: contact data too large for float64", None
    dx, dy, dz = a_l[0] - a_r[0], a_l[1] - a_r[1], a_l[2] - a_r[2]
    sep = _sqrt(dx * dx + dy * dy + dz * dz)
    if not sep > smin:
        return (f"the two arms' contact sections are {sep:.3g} m apart (min_separation = {smin:.3g} m): "
                "the object axis is undetermined"), None
    ux, uy, uz = dx / sep, dy / sep, dz / sep
    l_rl = sep if cylinder.contact_distance is None else cylinder.contact_distance
    lever_r = w_l / (w_r + w_l) * l_rl
    lever_l = w_r / (w_r + w_l) * l_rl
    by_r = (a_r[0] + lever_r * ux, a_r[1] + lever_r * uy, a_r[2] + lever_r * uz)
    by_l = (a_l[0] - lever_l * ux, a_l[1] - lever_l * uy, a_l[2] - lever_l * uz)
    gx, gy, gz = 0.5 * (by_r[0] + by_l[0]), 0.5 * (by_r[1] + by_l[1]), 0.5 * (by_r[2] + by_l[2])
    per_r = [(c[0] + lever_r * ux, c[1] + lever_r * uy, c[2] + lever_r * uz) for c in c_r]
    per_l = [(c[0] - lever_l * ux, c[1] - lever_l * uy, c[2] - lever_l * uz) for c in c_l]
    mx = my = mz = 0.0  # sum_j (p_j - G) x F_j
    for pts, frc in ((p_r, f_r), (p_l, f_l)):
        for p, f in zip(pts, frc):
            rx, ry, rz = p[0] - gx, p[1] - gy, p[2] - gz
            mx += ry * f[2] - rz * f[1]
            my += rz * f[0] - rx * f[2]
            mz += rx * f[1] - ry * f[0]
    mres = _sqrt(mx * mx + my * my + mz * mz)
    fres = None
    check = gx + gy + gz + sum(by_r) + sum(by_l) + mres
    for c in per_r + per_l:
        check += c[0] + c[1] + c[2]
    if g is not None and cylinder.mass is not None:
        mass = cylinder.mass
        ex = tot_r[0] + tot_l[0] - mass * g[0]
        ey = tot_r[1] + tot_l[1] - mass * g[1]
        ez = tot_r[2] + tot_l[2] - mass * g[2]
        fres = _sqrt(ex * ex + ey * ey + ez * ez)
        check += fres
    if not _isfinite(check):  # a NaN or inf, or a sum of large finite values
        parts = [gx, gy, gz, *by_r, *by_l, mres] + [v for c in per_r + per_l for v in c]
        if not all(_isfinite(v) for v in parts) or (fres is not None and not _isfinite(fres)):
            return "numerical overflow: contact data too large for float64", None
    if cylinder.length is not None:
        half = 0.5 * cylinder.length
        if max(lever_r, lever_l) > half * (1.0 + 1e-9):
            return (f"levers L_R = {lever_r:.4g} m, L_L = {lever_l:.4g} m: a contact would lie beyond an end of "
                    f"the object (L/2 = {half:.4g} m); the loads are inconsistent with a uniform cylinder"), None
    return "", ((gx, gy, gz), by_r, by_l, per_r, per_l, (ux, uy, uz), lever_r, lever_l, w_r, w_l, sep, mres, fres)


def estimate_cog(
    points_right: Sequence[Sequence[float]] | np.ndarray,
    forces_right: Sequence[Sequence[float]] | np.ndarray,
    points_left: Sequence[Sequence[float]] | np.ndarray,
    forces_left: Sequence[Sequence[float]] | np.ndarray,
    cylinder: CylinderObject,
    *,
    gravity: Sequence[float] | np.ndarray | None = None,
    min_force: float = 1e-6,
    min_separation: float = 1e-6,
) -> CogEstimate:
    """Estimate the CoG of a uniform cylinder held by two arms (3.1.34-3.1.36).

    Parameters
    ----------
    points_right, points_left : array_like of shape (3,) or (k, 3)
        Contact points of the right / left arm (one or two each), origin frame, m.
    forces_right, forces_left : array_like, same shape as the points
        Contact forces exerted by the object on the arm at those points (as measured:
        they push into the arm), origin frame, N.
    cylinder : CylinderObject
        Known object geometry (radius required; see :data:`THESIS_CYLINDER`).
    gravity : array_like of shape (3,), optional
        Gravitational acceleration in the origin frame, m/s^2 (e.g. ``(0, 0, -9.8)``);
        with ``cylinder.mass`` it gives ``force_residual``.
    min_force : float, optional
        Contact and arm forces must exceed this, N.
    min_separation : float, optional
        The two arms' axis points must be farther apart than this, m.

    Returns
    -------
    CogEstimate
        Never raises on bad data; ``valid=False`` with a ``reason`` instead.

    Notes
    -----
    For exact (noise-free) contacts and forces the result is exact: it only uses the
    static-equilibrium relations listed in the module docstring.
    """
    if not isinstance(cylinder, CylinderObject):
        return _invalid(f"cylinder must be a CylinderObject, got {type(cylinder).__name__}")
    with np.errstate(all="ignore"):  # input conversion; float overflow is caught as non-finite
        return _estimate(points_right, forces_right, points_left, forces_left, cylinder, gravity, min_force,
                         min_separation)


def _estimate(points_right, forces_right, points_left, forces_left, cylinder, gravity, min_force,
              min_separation):
    try:
        fmin = nonnegative(min_force, "min_force")
        smin = nonnegative(min_separation, "min_separation")
        p_r = _rows(points_right, "points_right")
        f_r = _rows(forces_right, "forces_right")
        p_l = _rows(points_left, "points_left")
        f_l = _rows(forces_left, "forces_left")
        g = None if gravity is None else vec3(gravity, "gravity")
    except InvalidInput as exc:
        return _invalid(str(exc))
    reason, values = _cog_values(p_r, f_r, p_l, f_l, cylinder, g, fmin, smin)
    if reason:
        return _invalid(reason)
    cog, by_r, by_l, per_r, per_l, u, lever_r, lever_l, w_r, w_l, sep, mres, fres = values
    return CogEstimate(
        frozen(cog), frozen(by_r), frozen(by_l), frozen(per_r), frozen(per_l), frozen(u),
        lever_r, lever_l, w_r, w_l, sep, mres, fres, True, "",
    )
