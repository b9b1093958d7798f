"""Reference implementations of the chapter-3 per-step chain (private; tests and benchmarks).

The per-step paths of :mod:`hfcosim.estimation` (the CoG estimate in plain floats, the contact
estimators without intermediate result objects, the Kalman bank's steady-state loop) replace the
implementations below, which are the code as it was before: the CoG estimate on numpy arrays, the
components calling the public functions and converting their numpy results, and the Kalman bank
that runs the covariance recursion with lists.  They are kept callable so that the tests can
compare the two on random inputs and on every chapter-3 scenario, and so that
``benchmarks/bench_ch3.py`` can time the chain as it was in the same run.

* :func:`estimate_cog_reference` - :func:`hfcosim.estimation.estimate_cog` on numpy arrays;
* :class:`ReferenceContactEstimator`, :class:`ReferenceCogEstimator`,
  :class:`ReferenceWrenchFilter` - the components with their former ``estimate`` / ``output``;
* :func:`use_reference` - turn the estimators of a built system into their reference classes.
"""

from __future__ import annotations

import math

import numpy as np

from collections.abc import Sequence

from ._checks import InvalidInput, frozen, nonnegative, points, vec3
from .cog import CogEstimate, CylinderObject
from .components import CogEstimator, ContactEstimator, WrenchFilter, _mat, _mv
from .contact import estimate_contact, estimate_two_contacts
from .kalman import KalmanDesign

__all__ = ["estimate_cog_reference", "ReferenceContactEstimator", "ReferenceCogEstimator",
           "ReferenceWrenchFilter", "ReferenceKalmanBank", "use_reference"]


def _cog_invalid(reason):
    return CogEstimate(*([None] * 13), False, reason)


def _axis_points(pts, frc, radius, fmin, side):
    """Per-contact axis points c_j = p_j - R F_j/|F_j| and their load-weighted mean."""
    if pts.shape != frc.shape:
        raise InvalidInput(f"{side} arm: {pts.shape[0]} contact points but {frc.shape[0]} forces")
    mags = np.sqrt((frc * frc).sum(axis=1))
    for j, mag in enumerate(mags):
        if not mag > fmin:
            raise InvalidInput(
                f"{side} arm, contact {j}: force {mag:.3g} N is not above min_force = {fmin:.3g} N "
                "(no contact normal; drop the contact)"
            )
    centres = pts - radius * frc / mags[:, None]
    centre = (mags[:, None] * centres).sum(axis=0) / mags.sum()
    total = frc.sum(axis=0)
    load = float(np.sqrt(total @ total))
    if not load > fmin:
        raise InvalidInput(f"{side} arm: resultant force {load:.3g} N is not above min_force = {fmin:.3g} N")
    return centres, centre, total, load


def estimate_cog_reference(points_right, forces_right, points_left, forces_left, cylinder, *, gravity=None,
                           min_force=1e-6, min_separation=1e-6):
    """:func:`hfcosim.estimation.estimate_cog` as it was: the same equations on numpy arrays."""
    if not isinstance(cylinder, CylinderObject):
        return _cog_invalid(f"cylinder must be a CylinderObject, got {type(cylinder).__name__}")
    with np.errstate(all="ignore"):
        return _cog_reference(points_right, forces_right, points_left, forces_left, cylinder, gravity, min_force,
                              min_separation)


def _cog_reference(points_right, forces_right, points_left, forces_left, cylinder, gravity, min_force,
              min_separation):
    try:
        fmin = nonnegative(min_force, "min_force")
        smin = nonnegative(min_separation, "min_separation")
        p_r = points(points_right, "points_right")
        f_r = points(forces_right, "forces_right")
        p_l = points(points_left, "points_left")
        f_l = points(forces_left, "forces_left")
        g = None if gravity is None else np.array(vec3(gravity, "gravity"))
        big_r = cylinder.radius
        c_r, a_r, tot_r, w_r = _axis_points(p_r, f_r, big_r, fmin, "right")
        c_l, a_l, tot_l, w_l = _axis_points(p_l, f_l, big_r, fmin, "left")
    except InvalidInput as exc:
        return _cog_invalid(str(exc))
    if not (np.isfinite(a_r).all() and np.isfinite(a_l).all() and math.isfinite(w_r + w_l)):
        return _cog_invalid("numerical overflow: contact data too large for float64")
    diff = a_l - a_r
    sep = float(np.sqrt(diff @ diff))
    if not sep > smin:
        return _cog_invalid(
            f"the two arms' contact sections are {sep:.3g} m apart (min_separation = {smin:.3g} m): "
            "the object axis is undetermined"
        )
    u = diff / sep
    l_rl = sep if cylinder.contact_distance is None else cylinder.contact_distance
    lever_r = w_l / (w_r + w_l) * l_rl
    lever_l = w_r / (w_r + w_l) * l_rl
    by_r = a_r + lever_r * u
    by_l = a_l - lever_l * u
    cog = 0.5 * (by_r + by_l)
    per_r = c_r + lever_r * u
    per_l = c_l - lever_l * u
    all_p = np.vstack((p_r, p_l))
    all_f = np.vstack((f_r, f_l))
    mres = float(np.linalg.norm(np.cross(all_p - cog, all_f).sum(axis=0)))
    fres = None
    if g is not None and cylinder.mass is not None:
        fres = float(np.linalg.norm(tot_r + tot_l - cylinder.mass * g))
    arrays = (cog, by_r, by_l, per_r, per_l)
    if not all(np.isfinite(a).all() for a in arrays) or not math.isfinite(mres) or (
        fres is not None and not math.isfinite(fres)
    ):
        return _cog_invalid("numerical overflow: contact data too large for float64")
    if cylinder.length is not None:
        half = 0.5 * cylinder.length
        if max(lever_r, lever_l) > half * (1.0 + 1e-9):
            return _cog_invalid(
                f"levers L_R = {lever_r:.4g} m, L_L = {lever_l:.4g} m: a contact would lie beyond an end of "
                f"the object (L/2 = {half:.4g} m); the loads are inconsistent with a uniform cylinder"
            )
    return CogEstimate(
        frozen(cog), frozen(by_r), frozen(by_l), frozen(per_r), frozen(per_l), frozen(u),
        float(lever_r), float(lever_l), w_r, w_l, sep, mres, fres, True, "",
    )


class ReferenceContactEstimator(ContactEstimator):
    """:class:`ContactEstimator` with its former ``estimate``: the public functions, their results converted.

    Never uses the compiled step (``output`` then is the former one, calling ``estimate``).
    """

    def setup(self, t0, h):
        self.kernel = "python"
        super().setup(t0, h)

    def _poses(self, q):
        if q != self._q:
            r_hs, p_hs = self.kinematics.sensor_in_flexion(q)
            r_oh, p_oh = self.kinematics.flexion_in_origin(q)
            self._poses_cache = (_mat(r_hs), tuple(p_hs.tolist()), _mat(r_oh), tuple(p_oh.tolist()))
            self._q = q
        return self._poses_cache

    def estimate(self, wrench, q):
        q = tuple(q)
        if not math.isfinite(q[0] + q[1] + q[2] + q[3] + q[4]):  # NaN and inf propagate through the sum
            return False, f"joint angles not finite: {list(q)}", None, 0.0
        r_hs, p_hs, r_oh, p_oh = self._poses(q)
        f_s, m_s = wrench[:3], wrench[3:6]
        f_h = _mv(r_hs, f_s)
        m_h = _mv(r_hs, m_s)
        m_h = (m_h[0] + p_hs[1] * f_h[2] - p_hs[2] * f_h[1],
               m_h[1] + p_hs[2] * f_h[0] - p_hs[0] * f_h[2],
               m_h[2] + p_hs[0] * f_h[1] - p_hs[1] * f_h[0])
        if self.contacts == 1:
            est = estimate_contact(f_h, m_h, self.radius, min_force=self.min_force)
            if not est.valid:
                return False, est.reason, None, 0.0
            p = _mv(r_oh, est.point.tolist())
            f = _mv(r_oh, f_h)
            values = [p[0] + p_oh[0], p[1] + p_oh[1], p[2] + p_oh[2], *f]
            return True, "", values, est.residual
        est = estimate_two_contacts(f_h, m_h, self.radius, normal_a=self.normals[0], normal_b=self.normals[1],
                                    object_radius=self.object_radius, min_force=self.min_force)
        if not est.valid:
            return False, est.reason, None, 0.0
        values = []
        for point, force in ((est.point_a, est.force_a), (est.point_b, est.force_b)):
            p = _mv(r_oh, point.tolist())
            values += [p[0] + p_oh[0], p[1] + p_oh[1], p[2] + p_oh[2], *_mv(r_oh, force.tolist())]
        return True, "", values, est.residual



class ReferenceCogEstimator(CogEstimator):
    """:class:`CogEstimator` with its former ``estimate``: :func:`estimate_cog_reference`.

    Never uses the compiled step (``output`` then is the former one, calling ``estimate``).
    """

    def setup(self, t0, h):
        self.kernel = "python"
        super().setup(t0, h)

    def estimate(self, right, left):
        pr, fr = self._split(right, self.contacts)
        pl, fl = self._split(left, self.contacts)
        est = estimate_cog_reference(pr, fr, pl, fl, self.cylinder, gravity=self.gravity, min_force=self.min_force)
        if not est.valid:
            return False, est.reason, None
        values = est.point.tolist() + est.by_right.tolist() + est.by_left.tolist()
        if self.contacts == 2:
            values += est.by_contact_right.ravel().tolist() + est.by_contact_left.ravel().tolist()
        values += [est.lever_right, est.lever_left, est.load_right, est.load_left, est.moment_residual,
                   est.force_residual if est.force_residual is not None else 0.0]
        return True, "", values



class ReferenceKalmanBank:
    """:class:`hfcosim.estimation.kalman.KalmanBank` as it was (lists, a loop over groups per sample).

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

    @property
    def converged(self) -> bool:
        """True once every group runs at the steady-state gain."""
        return all(self._converged)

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
        if all(abs(x - y) <= 1e-12 * abs(y) for x, y in zip(gain, ss)) and all(
                abs(x - y) <= 1e-12 * abs(y) for x, y in zip(gain, old)):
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
        if not self.initialised:
            if present:
                self.x = [float(v) for v in z]
                self.v = [0.0] * self.m
                self._p = [[list(row) for row in p0] for p0 in self._p0]
                self.initialised = True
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



class ReferenceWrenchFilter(WrenchFilter):
    """:class:`WrenchFilter` with its former ``output`` and :class:`ReferenceKalmanBank`."""

    def setup(self, t0, h):
        if not isinstance(self.bank, ReferenceKalmanBank):
            self.bank = ReferenceKalmanBank(self.design)
        self.kernel = "python"
        super().setup(t0, h)

    def output(self, t: float) -> None:
        u = self.u.tolist()
        seq = u[7]
        if seq != self._last_seq:
            skipped = 0 if self._last_seq is None else max(0, int(round(seq - self._last_seq)) - 1)
            self._last_seq = seq
            z = u[:6]
            valid = u[6] >= 0.5 and math.isfinite(z[0] + z[1] + z[2] + z[3] + z[4] + z[5])
            bank = self.bank
            for _ in range(skipped if bank.initialised else 0):
                bank.update(None)
            self.missing += skipped + (not valid)
            x = bank.update(z if valid else None)
            self.updates += 1
            self._out = x + [1.0 if (valid and bank.initialised) else 0.0]
            if self.smoother == "rts":
                self._samples.extend([(z, False)] * skipped)
                self._samples.append((z, valid))
        if self.smoother == "rts":
            self._grid_index.append(len(self._samples) - 1)
        self.y[:] = self._out


_REFERENCE = {ContactEstimator: ReferenceContactEstimator, CogEstimator: ReferenceCogEstimator,
              WrenchFilter: ReferenceWrenchFilter}


def use_reference(system):
    """Turn every contact estimator, CoG estimator and wrench filter of ``system`` into its reference class,
    and set every F/T sensor to its Python path (``kernel = "python"``: :meth:`FTSensorModel.measure_values`).

    Call before ``system.run()``; returns the names of the components changed.
    """
    from .sensor import ForceTorqueSensor
    changed = []
    for c in system.components:
        if isinstance(c, ForceTorqueSensor):
            c.kernel = "python"
            changed.append(c.name)
        ref = _REFERENCE.get(type(c))
        if ref is not None:
            c.__class__ = ref
            if ref is ReferenceWrenchFilter:
                c.bank = ReferenceKalmanBank(c.design)
            changed.append(c.name)
    return changed
