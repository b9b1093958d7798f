"""Tests of hfcosim.estimation: contact point (3.1.5-3.1.27), two contacts (3.1.28-3.1.33),
centre of gravity (3.1.34-3.1.36) and frame transformations (3.1.1).

References used here are independent of the closed forms under test: scipy's SLSQP on
the constrained problem (3.1.6), synthetic noise-free scenes built from known points and
forces, the KKT conditions, and numpy's least squares.
"""

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

from hfcosim.errors import HfcosimError
from hfcosim.estimation import (
    CLOSEST,
    INVALID,
    LINE_INTERSECTS,
    THESIS_CYLINDER,
    ContactEstimate,
    CylinderObject,
    EstimationInputError,
    compose_poses,
    contact_normals,
    estimate_cog,
    estimate_contact,
    estimate_two_contacts,
    transform_point,
    transform_wrench,
)
from hfcosim.estimation.contact import _solve_cylinder

# any numpy RuntimeWarning (or other warning) raised inside a test fails it
pytestmark = pytest.mark.filterwarnings("error")

S = np.diag([1.0, 1.0, 0.0])
EZ = np.array([0.0, 0.0, 1.0])


# ------------------------------------------------------------------------------ helpers


def objective(force, moment, point):
    e = np.cross(force, point) + moment
    return float(e @ e)


def line_axis_distance(force, moment):
    """Distance between the line of action and the z axis (skew-line formula)."""
    a = np.cross(force, moment) / (force @ force)
    n = np.cross(force, EZ)
    return abs(a @ n) / np.linalg.norm(n)


def slsqp_reference(force, moment, radius, inward=None, starts=8, seed=0):
    """Best of several SLSQP runs on min ||F x p + M||^2, ||S p|| = r, (S p)^T G <= 0.

    Works in scaled units x = p / r; returns (point in m, objective) of the best
    feasible run.
    """
    g = force if inward is None else inward
    fn = np.linalg.norm(force)
    fh = force / fn
    mh = moment / (fn * radius)
    sg = np.linalg.norm(g[:2])
    gh = g[:2] / sg if sg > 0 else np.zeros(2)

    def fun(x):
        e = np.cross(fh, x) + mh
        return e @ e

    def jac(x):
        return -2.0 * np.cross(fh, np.cross(fh, x) + mh)

    cons = [
        {"type": "eq", "fun": lambda x: x[0] ** 2 + x[1] ** 2 - 1.0,
         "jac": lambda x: np.array([2 * x[0], 2 * x[1], 0.0])},
        {"type": "ineq", "fun": lambda x: -(x[0] * gh[0] + x[1] * gh[1]),
         "jac": lambda x: np.array([-gh[0], -gh[1], 0.0])},
    ]
    rng = np.random.default_rng(seed)
    zc = (np.cross(fh, mh))[2]
    span = 3.0 + abs(zc)
    best = None
    for k in range(starts):
        phi = 2 * np.pi * (k + rng.uniform()) / starts
        x0 = np.array([np.cos(phi), np.sin(phi), zc + rng.uniform(-span, span)])
        res = minimize(fun, x0, jac=jac, constraints=cons, method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
        x = res.x
        feasible = abs(x[0] ** 2 + x[1] ** 2 - 1.0) < 1e-8 and x[0] * gh[0] + x[1] * gh[1] < 1e-8
        if feasible and (best is None or res.fun < best[1]):
            best = (x * radius, float(res.fun) * (fn * radius) ** 2)
    assert best is not None, "SLSQP found no feasible point"
    return best


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def surface_point(rng, radius, phi=None):
    phi = rng.uniform(0, 2 * np.pi) if phi is None else phi
    return np.array([radius * np.cos(phi), radius * np.sin(phi), rng.uniform(-0.3, 0.3)])


def inward_force(rng, point, min_inward=0.3):
    """A force pushing into the cylinder at ``point`` with an inward radial part."""
    radial = S @ point / np.linalg.norm(S @ point)
    tangent = np.cross(EZ, radial)
    k = rng.uniform(1.0, 20.0)
    return k * (-rng.uniform(min_inward, 1.0) * radial + rng.uniform(-1, 1) * tangent + rng.uniform(-1, 1) * EZ)


def random_problem(rng, i):
    """Random (F, M, r) covering lines that hit and lines that miss the cylinder."""
    r = rng.uniform(0.03, 0.1)
    kind = i % 3
    if kind == 0:  # near-exact contact with moment noise: mostly line-intersects
        p = surface_point(rng, r)
        f = inward_force(rng, p, 0.2)
        m = np.cross(p, f) + rng.normal(scale=0.2 * r * np.linalg.norm(f), size=3)
    elif kind == 1:  # force applied outside the cylinder: mostly closest
        phi = rng.uniform(0, 2 * np.pi)
        rho = rng.uniform(1.2, 4.0) * r
        p = np.array([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(-0.3, 0.3)])
        f = rng.normal(scale=10.0, size=3)
        m = np.cross(p, f) + rng.normal(scale=0.05 * r * np.linalg.norm(f), size=3)
    else:  # arbitrary wrench
        f = rng.normal(scale=10.0, size=3)
        m = rng.normal(scale=10.0 * r * rng.uniform(0.2, 3.0), size=3)
    return f, m, r


# ------------------------------------------------------------------ single contact


def test_closed_form_matches_constrained_optimiser():
    rng = np.random.default_rng(20240601)
    cases = {LINE_INTERSECTS: 0, CLOSEST: 0}
    compared_points = 0
    for i in range(120):
        f, m, r = random_problem(rng, i)
        est = estimate_contact(f, m, r)
        assert est.valid, est.reason
        cases[est.case] += 1
        p = est.point
        # feasibility of the closed form
        assert abs(np.linalg.norm(S @ p) - r) < 1e-12
        assert (S @ p) @ f <= 1e-12 * r * np.linalg.norm(f)
        # the branch agrees with the geometry of the line of action
        d = line_axis_distance(f, m)
        assert est.case == (LINE_INTERSECTS if d <= r else CLOSEST)
        # never worse than the best of several optimiser runs
        p_ref, obj_ref = slsqp_reference(f, m, r, seed=i)
        obj = objective(f, m, p)
        scale = (np.linalg.norm(f) * r) ** 2
        assert obj <= obj_ref + 1e-9 * scale, (i, obj, obj_ref)
        assert abs(est.residual - math.sqrt(obj)) <= 1e-12 * math.sqrt(scale) + 1e-15
        # the minimiser is unique away from the tangent line d = r: same point
        if abs(d - r) > 0.02 * r and abs(obj - obj_ref) < 1e-8 * scale:
            assert np.linalg.norm(p - p_ref) < 1e-5 * max(1.0, np.linalg.norm(p) / r), (i, p, p_ref)
            compared_points += 1
    assert cases[LINE_INTERSECTS] >= 30 and cases[CLOSEST] >= 30, cases
    assert compared_points >= 100


def test_noise_free_contact_recovered_exactly():
    rng = np.random.default_rng(7)
    for _ in range(300):
        r = rng.uniform(0.02, 0.2)
        p = surface_point(rng, r)
        f = inward_force(rng, p)
        est = estimate_contact(f, np.cross(p, f), r)
        assert est.valid and est.case == LINE_INTERSECTS
        assert np.linalg.norm(est.point - p) < 1e-9
        assert est.residual < 1e-9 and est.multiplier == 0.0


def test_exit_point_is_not_chosen():
    """The line of action meets the surface twice; the force must point inward (3.1.17)."""
    r = 0.05
    p_in = np.array([r, 0.0, 0.1])
    f = np.array([-4.0, 0.0, 0.0])  # pushes through the axis; exit point is (-r, 0, 0.1)
    est = estimate_contact(f, np.cross(p_in, f), r)
    assert np.allclose(est.point, p_in, atol=1e-12)
    # the same line with the force reversed enters at the other side
    est2 = estimate_contact(-f, np.cross(p_in, -f), r)
    assert np.allclose(est2.point, [-r, 0.0, 0.1], atol=1e-12)


def test_line_missing_cylinder_reports_closest_point():
    rng = np.random.default_rng(3)
    for _ in range(100):
        r = rng.uniform(0.03, 0.1)
        phi = rng.uniform(0, 2 * np.pi)
        n = np.array([np.cos(phi), np.sin(phi), 0.0])
        d = rng.uniform(1.1, 5.0) * r
        zc = rng.uniform(-0.2, 0.2)
        # a line at distance d from the axis, perpendicular to n, arbitrary elevation
        tangent = np.cross(EZ, n)
        u = np.cos(rng.uniform(-1.2, 1.2)) * tangent + np.sin(rng.uniform(-1.2, 1.2)) * EZ
        f = rng.uniform(1, 20) * u / np.linalg.norm(u)
        foot = d * n + zc * EZ
        m = np.cross(foot + rng.uniform(-0.5, 0.5) * f, f)
        est = estimate_contact(f, m, r)
        assert est.valid and est.case == CLOSEST
        p = est.point
        assert np.allclose(p, r * n + zc * EZ, atol=1e-12)
        # the force is tangent there and the distance to the line is d - r
        assert abs((S @ p) @ f) < 1e-12
        assert est.residual == pytest.approx(np.linalg.norm(f) * (d - r), rel=1e-9)
        assert est.multiplier == pytest.approx((f @ f) * (d / r - 1.0), rel=1e-9)


def test_kkt_stationarity_holds():
    """-F x (F x p + M) + lambda S p = 0 (3.1.8) at every estimate, with the reported lambda."""
    rng = np.random.default_rng(11)
    for i in range(200):
        f, m, r = random_problem(rng, i)
        est = estimate_contact(f, m, r)
        grad = -np.cross(f, np.cross(f, est.point) + m) + est.multiplier * (S @ est.point)
        assert np.linalg.norm(grad) <= 1e-10 * (f @ f) * (r + np.linalg.norm(est.point))
        assert est.multiplier >= 0.0  # second-order condition (3.1.11)


def test_contact_estimate_is_equivariant_under_cylinder_symmetries():
    """Rotating about the axis and shifting along it moves the estimate the same way."""
    rng = np.random.default_rng(5)
    for i in range(50):
        f, m, r = random_problem(rng, i)
        alpha, shift = rng.uniform(0, 2 * np.pi), rng.uniform(-0.5, 0.5)
        rot = np.array([[np.cos(alpha), -np.sin(alpha), 0], [np.sin(alpha), np.cos(alpha), 0], [0, 0, 1]])
        t = shift * EZ
        w = transform_wrench(f, m, rot, t)
        est, est2 = estimate_contact(f, m, r), estimate_contact(w.force, w.moment, r)
        assert est2.case == est.case
        assert np.allclose(est2.point, rot @ est.point + t, atol=1e-12)


def test_fast_path_agrees_with_general_solver():
    rng = np.random.default_rng(8)
    for i in range(200):
        f, m, r = random_problem(rng, i)
        est = estimate_contact(f, m, r)
        p, case = _solve_cylinder(tuple(f), tuple(m), r, tuple(f))
        assert case == est.case
        assert np.allclose(p, est.point, atol=1e-12)


def test_accepts_lists_tuples_ints_and_column_vectors():
    p = np.array([0.05, 0.0, 0.2])
    f = np.array([-3.0, 1.0, 2.0])
    m = np.cross(p, f)
    ref = estimate_contact(f, m, 0.05).point
    for ff, mm, rr in [
        (f.tolist(), m.tolist(), 0.05),
        (tuple(f), tuple(m), np.float64(0.05)),
        (f.reshape(3, 1), m.reshape(1, 3), np.array(0.05)),
        (f.astype(np.float32).astype(float), m, 0.05),
        ([-3, 1, 2], m, 0.05),
    ]:
        est = estimate_contact(ff, mm, rr)
        assert est.valid and np.allclose(est.point, ref, atol=1e-12)


def test_result_is_immutable():
    est = estimate_contact([-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.05)
    assert isinstance(est, ContactEstimate)
    with pytest.raises(AttributeError):
        est.valid = False
    with pytest.raises(ValueError):
        est.point[0] = 1.0


GOOD_F = np.array([-3.0, 1.0, 2.0])
GOOD_M = np.cross([0.05, 0.0, 0.2], GOOD_F)
DEGENERATE = {
    "zero force": (np.zeros(3), GOOD_M, 0.05, {}),
    "force below min_force": (np.array([1e-7, 0.0, 0.0]), np.zeros(3), 0.05, {}),
    "force below custom min_force": (GOOD_F, GOOD_M, 0.05, {"min_force": 10.0}),
    "nan force": (np.array([np.nan, 1.0, 0.0]), GOOD_M, 0.05, {}),
    "nan moment": (GOOD_F, np.array([0.0, np.nan, 0.0]), 0.05, {}),
    "inf force": (np.array([np.inf, 1.0, 0.0]), GOOD_M, 0.05, {}),
    "inf moment": (GOOD_F, np.array([0.0, 0.0, -np.inf]), 0.05, {}),
    "negative radius": (GOOD_F, GOOD_M, -0.05, {}),
    "zero radius": (GOOD_F, GOOD_M, 0.0, {}),
    "nan radius": (GOOD_F, GOOD_M, float("nan"), {}),
    "inf radius": (GOOD_F, GOOD_M, float("inf"), {}),
    "radius array": (GOOD_F, GOOD_M, np.array([0.05, 0.05]), {}),
    "radius string": (GOOD_F, GOOD_M, "0.05", {}),
    "axial force": (np.array([0.0, 0.0, 5.0]), np.array([0.1, 0.2, 0.0]), 0.05, {}),
    "wrong length": (np.ones(4), GOOD_M, 0.05, {}),
    "matrix": (np.ones((2, 3)), GOOD_M, 0.05, {}),
    "empty": ([], GOOD_M, 0.05, {}),
    "ragged": ([1.0, [2.0, 3.0], 4.0], GOOD_M, 0.05, {}),
    "None": (None, GOOD_M, 0.05, {}),
    "string": ("abc", GOOD_M, 0.05, {}),
    "dict": ({"x": 1.0}, GOOD_M, 0.05, {}),
    "complex": (np.array([1j, 0.0, 1.0]), GOOD_M, 0.05, {}),
    "bool": (np.array([True, False, True]), GOOD_M, 0.05, {}),
    "python int overflow": ([10**400, 0, 1], GOOD_M, 0.05, {}),
    "float overflow": (np.array([1e200, 1e200, 1.0]), np.array([1e200, 0.0, 1e200]), 0.05, {}),
    "moment overflow": (np.array([1e-3, 2e-3, 0.0]), np.array([1e306, -1e306, 1e306]), 0.05, {}),
    "negative min_force": (GOOD_F, GOOD_M, 0.05, {"min_force": -1.0}),
    "nan axial_tol": (GOOD_F, GOOD_M, 0.05, {"axial_tol": float("nan")}),
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_degenerate_input_gives_invalid_without_warnings(name):
    f, m, r, kw = DEGENERATE[name]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = estimate_contact(f, m, r, **kw)
    assert est.valid is False
    assert est.case == INVALID
    assert isinstance(est.reason, str) and len(est.reason) > 10
    assert est.point is None and est.residual is None


def test_min_force_threshold_is_sharp():
    p = np.array([0.05, 0.0, 0.0])
    f = np.array([-2e-6, 0.0, 0.0])
    assert estimate_contact(f, np.cross(p, f), 0.05).valid
    assert not estimate_contact(f, np.cross(p, f), 0.05, min_force=3e-6).valid


# -------------------------------------------------------------------- two contacts


def thesis_two_contact_scene(rng, r=0.05, big_r=0.0825):
    """Arm bent at 90 deg around the object (Fig. 3.6, theta1 = 30, theta2 = 60 deg).

    Frame of the link carrying B: z along that link.  B sits at angle phi on the link's
    cross-section, the object centre lies beyond it along the outward radial direction.
    """
    phi = rng.uniform(0, 2 * np.pi)
    outward_b = np.array([np.cos(phi), np.sin(phi), 0.0])
    n_b = -outward_b  # from the object centre to B
    k = np.cross(EZ, outward_b)  # object axis, normal to the plane of the arm
    tb, ta = np.radians(60.0), np.radians(30.0)
    ref = np.cos(tb) * n_b + np.sin(tb) * np.cross(k, n_b)  # n_b sits theta_b from ref
    n_a, n_b2 = contact_normals(ta, tb, ref, k)
    assert np.allclose(n_b2, n_b, atol=1e-12)
    p_b = r * outward_b + rng.uniform(0.05, 0.3) * EZ
    centre = p_b - big_r * n_b
    p_a = centre + big_r * n_a
    f_a, f_b = rng.uniform(1.0, 30.0) * n_a, rng.uniform(1.0, 30.0) * n_b
    return p_a, p_b, f_a, f_b, n_a, n_b


def test_thesis_contact_angles_give_orthogonal_normals():
    n_a, n_b = contact_normals(np.radians(30), np.radians(60), [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    assert abs(n_a @ n_b) < 1e-15
    assert np.allclose([np.linalg.norm(n_a), np.linalg.norm(n_b)], 1.0)
    assert np.degrees(np.arccos(n_a @ [1.0, 0, 0])) == pytest.approx(30.0)
    assert np.degrees(np.arccos(n_b @ [1.0, 0, 0])) == pytest.approx(60.0)


def test_two_contacts_recovered_from_exact_wrench_thesis_geometry():
    rng = np.random.default_rng(30)
    for _ in range(100):
        p_a, p_b, f_a, f_b, n_a, n_b = thesis_two_contact_scene(rng)
        f = f_a + f_b
        m = np.cross(p_a, f_a) + np.cross(p_b, f_b)
        est = estimate_two_contacts(f, m, 0.05, normal_a=n_a, normal_b=n_b, object_radius=0.0825)
        assert est.valid, est.reason
        assert est.case == LINE_INTERSECTS
        assert np.linalg.norm(est.point_a - p_a) < 1e-9 and np.linalg.norm(est.point_b - p_b) < 1e-9
        assert np.linalg.norm(est.force_a - f_a) < 1e-9 and np.linalg.norm(est.force_b - f_b) < 1e-9
        # orthogonal normals: the thesis' projection (3.1.29) is exact
        assert np.linalg.norm(est.force_a) == pytest.approx(f @ n_a, rel=1e-12)
        assert est.residual < 1e-9 and est.force_residual < 1e-9


def test_two_contacts_recovered_with_non_orthogonal_normals():
    rng = np.random.default_rng(31)
    done = 0
    while done < 100:
        r, big_r = rng.uniform(0.03, 0.08), rng.uniform(0.05, 0.2)
        phi = rng.uniform(0, 2 * np.pi)
        outward_b = np.array([np.cos(phi), np.sin(phi), 0.0])
        n_b = -outward_b
        n_a = rng.normal(size=3)
        n_a /= np.linalg.norm(n_a)
        if abs(n_a @ n_b) > 0.8:
            continue
        p_b = r * outward_b + rng.uniform(-0.3, 0.3) * EZ
        p_a = p_b + big_r * (n_a - n_b)
        f_a, f_b = rng.uniform(0.5, 30.0) * n_a, rng.uniform(0.5, 30.0) * n_b
        f = f_a + f_b
        m = np.cross(p_a, f_a) + np.cross(p_b, f_b)
        est = estimate_two_contacts(f, m, r, normal_a=n_a, normal_b=n_b, object_radius=big_r)
        assert est.valid, est.reason
        assert np.linalg.norm(est.point_b - p_b) < 1e-9 and np.linalg.norm(est.point_a - p_a) < 1e-9
        assert np.linalg.norm(est.force_a - f_a) < 1e-9 and np.linalg.norm(est.force_b - f_b) < 1e-9
        done += 1


def test_two_contacts_noisy_matches_optimiser_and_least_squares():
    rng = np.random.default_rng(32)
    cases = set()
    for i in range(60):
        p_a, p_b, f_a, f_b, n_a, n_b = thesis_two_contact_scene(rng)
        f = f_a + f_b + rng.normal(scale=0.5 + 3.0 * (i % 2), size=3)
        m = np.cross(p_a, f_a) + np.cross(p_b, f_b) + rng.normal(scale=0.05 + 1.0 * (i % 3 == 0), size=3)
        est = estimate_two_contacts(f, m, 0.05, normal_a=n_a, normal_b=n_b, object_radius=0.0825)
        if not est.valid:
            assert "pull" in est.reason
            continue
        cases.add(est.case)
        # magnitudes are the least-squares fit of F on the two normals
        coef = np.linalg.lstsq(np.column_stack((n_a, n_b)), f, rcond=None)[0]
        assert np.allclose([est.force_a @ n_a, est.force_b @ n_b], coef, atol=1e-10)
        # p_B solves (3.1.32): compare with SLSQP on the reduced moment
        m_red = m - np.cross(0.0825 * (n_a - n_b), est.force_a)
        p_ref, obj_ref = slsqp_reference(f, m_red, 0.05, inward=est.force_b, seed=i)
        obj = objective(f, m_red, est.point_b)
        assert obj <= obj_ref + 1e-9 * (np.linalg.norm(f) * 0.05) ** 2
        assert abs(np.linalg.norm(S @ est.point_b) - 0.05) < 1e-12
        assert (S @ est.point_b) @ est.force_b <= 1e-10
        assert np.allclose(est.point_a - est.point_b, 0.0825 * (n_a - n_b), atol=1e-12)
        assert est.residual == pytest.approx(
            np.linalg.norm(m - np.cross(est.point_a, est.force_a) - np.cross(est.point_b, est.force_b)), abs=1e-12
        )
    assert LINE_INTERSECTS in cases and len(cases) >= 2, cases


def test_general_solver_matches_optimiser_for_arbitrary_constraint_vector():
    rng = np.random.default_rng(33)
    for i in range(60):
        f, m, r = random_problem(rng, i)
        g = rng.normal(size=3) * 10.0
        p, _ = _solve_cylinder(tuple(f), tuple(m), r, tuple(g))
        p = np.array(p)
        assert abs(np.linalg.norm(S @ p) - r) < 1e-12 and (S @ p) @ g <= 1e-10
        _, obj_ref = slsqp_reference(f, m, r, inward=g, seed=100 + i)
        assert objective(f, m, p) <= obj_ref + 1e-9 * (np.linalg.norm(f) * r) ** 2


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"normal_a": [1.0, 0, 0], "normal_b": [2.0, 0, 0]}, "parallel"),
        ({"normal_a": [0.0, 0, 1], "normal_b": [1.0, 0, 0], "force": [5.0, 0.0, -3.0]}, "pull"),
        ({"normal_a": [0.0, 0, 0], "normal_b": [1.0, 0, 0]}, "non-zero"),
        ({"normal_a": [0.0, 0, 1], "normal_b": [1.0, 0, 0], "force": [np.nan, 0.0, 1.0]}, "finite"),
        ({"normal_a": [0.0, 0, 1], "normal_b": [1.0, 0, 0], "object_radius": -1.0}, "object_radius"),
        ({"normal_a": [0.0, 0, 1], "normal_b": [1.0, 0, 0], "force": [0.0, 0.0, 0.0]}, "min_force"),
    ],
)
def test_two_contacts_degenerate(kwargs, needle):
    args = {"force": [-2.0, 0.0, 3.0], "moment": [0.0, 0.1, 0.0], "object_radius": 0.0825}
    args.update(kwargs)
    force, moment = args.pop("force"), args.pop("moment")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        est = estimate_two_contacts(force, moment, 0.05, **args)
    assert not est.valid and est.case == INVALID and needle in est.reason
    assert est.point_a is None and est.force_b is None


# ------------------------------------------------------------------- frames


def test_transform_wrench_is_moment_of_transformed_contact():
    rng = np.random.default_rng(40)
    for _ in range(50):
        rot, t = random_rotation(rng), rng.normal(size=3)
        p_s, f_s = rng.normal(size=3), rng.normal(size=3) * 10
        w = transform_wrench(f_s, np.cross(p_s, f_s), rot, t)
        assert w.valid
        assert np.allclose(w.force, rot @ f_s, atol=1e-12)
        assert np.allclose(w.moment, np.cross(transform_point(p_s, rot, t), rot @ f_s), atol=1e-11)


def test_composed_pose_equals_chained_transforms():
    rng = np.random.default_rng(41)
    r1, t1, r2, t2 = random_rotation(rng), rng.normal(size=3), random_rotation(rng), rng.normal(size=3)
    f, m = rng.normal(size=3), rng.normal(size=3)
    w_chain = transform_wrench(*(lambda w: (w.force, w.moment))(transform_wrench(f, m, r2, t2)), r1, t1)
    rc, tc = compose_poses(r1, t1, r2, t2)
    w_once = transform_wrench(f, m, rc, tc)
    assert np.allclose(w_chain.force, w_once.force, atol=1e-12)
    assert np.allclose(w_chain.moment, w_once.moment, atol=1e-12)


def test_frame_helpers_reject_bad_input():
    not_rotation = np.diag([1.0, 1.0, -1.0])
    w = transform_wrench([1.0, 0, 0], [0, 0, 0], not_rotation, [0, 0, 0])
    assert not w.valid and "rotation" in w.reason and w.force is None
    assert not transform_wrench([np.nan, 0, 0], [0, 0, 0], np.eye(3), [0, 0, 0]).valid
    assert not transform_wrench([1.0, 0, 0], [0, 0, 0], 2 * np.eye(3), [0, 0, 0]).valid
    with pytest.raises(EstimationInputError) as info:
        transform_point(None, np.eye(3), [0, 0, 0])
    assert isinstance(info.value, ValueError) and isinstance(info.value, HfcosimError)
    with pytest.raises(EstimationInputError):
        transform_point([0, 0, 0], np.ones((3, 3)), [0, 0, 0])
    with pytest.raises(EstimationInputError):
        contact_normals(0.5, 0.5, [0, 0, 1.0], [0, 0, 2.0])


# ------------------------------------------------------------------- centre of gravity


def cog_scene(rng, *, dual=False, obj=THESIS_CYLINDER, g=9.8):
    """Exact scene: uniform cylinder at rest on two arms, frictionless normal contacts.

    Returns (G, gravity, points_R, forces_R, points_L, forces_L) in a random origin
    frame; the forces are those the object exerts on the arms.
    """
    rot = random_rotation(rng)
    down = rot @ np.array([0.0, 0.0, -1.0])
    u = rot @ np.array([np.cos(a := rng.uniform(0, np.pi)), np.sin(a), 0.0])  # horizontal axis, right -> left
    side = np.cross(u, down)
    cog = rng.normal(scale=0.3, size=3)
    l_rl = obj.contact_distance
    lever_r = rng.uniform(0.2, 0.4)
    lever_l = l_rl - lever_r
    weight = obj.mass * g
    loads = (weight * lever_l / l_rl, weight * lever_r / l_rl)  # ||F_R|| L_R = ||F_L|| L_L
    arms = []
    for centre, load in ((cog - lever_r * u, loads[0]), (cog + lever_l * u, loads[1])):
        support = -load * down  # resultant the arm exerts on the object (upwards)
        if not dual:
            nu = -down  # inward normal at the contact: upwards, the contact is at the bottom
            arms.append((centre - obj.radius * nu, -support))
        else:  # two contacts on opposite sides of the lowest point (30/60 deg, then random angles)
            angles = np.radians([30.0, 60.0]) if not arms else np.radians([rng.uniform(10, 50), rng.uniform(20, 70)])
            nus = [np.cos(t) * -down + s * np.sin(t) * side for t, s in zip(angles, (1, -1))]
            normals = np.array(nus)
            coef = np.linalg.solve(normals @ normals.T, normals @ support)  # support = sum coef_j nu_j
            pts = np.array([centre - obj.radius * nu for nu in nus])
            frc = -np.array([c * nu for c, nu in zip(coef, nus)])
            assert np.allclose(frc.sum(axis=0), -support) and (coef > 0).all()
            arms.append((pts, frc))
    gravity = g * down
    return cog, gravity, arms[0][0], arms[0][1], arms[1][0], arms[1][1]


@pytest.mark.parametrize("dual", [False, True])
@pytest.mark.parametrize("measured_distance", [False, True])
def test_cog_exact_for_exact_scene(dual, measured_distance):
    obj = (CylinderObject(radius=0.0825, mass=3.8, length=1.0, contact_distance=None)
           if measured_distance else THESIS_CYLINDER)
    rng = np.random.default_rng(50 + dual)
    for _ in range(50):
        cog, gravity, p_r, f_r, p_l, f_l = cog_scene(rng, dual=dual)
        est = estimate_cog(p_r, f_r, p_l, f_l, obj, gravity=gravity)
        assert est.valid, est.reason
        for estimate in (est.point, est.by_right, est.by_left, *est.by_contact_right, *est.by_contact_left):
            assert np.linalg.norm(estimate - cog) < 1e-9
        assert est.lever_right + est.lever_left == pytest.approx(0.597, abs=1e-12)
        assert est.load_right * est.lever_right == pytest.approx(est.load_left * est.lever_left, rel=1e-12)
        assert est.separation == pytest.approx(0.597, abs=1e-12)
        assert est.force_residual < 1e-9 and est.moment_residual < 1e-9
        assert est.by_contact_right.shape == ((2, 3) if dual else (1, 3))


def test_cog_pipeline_from_sensor_wrenches():
    """Sensor wrench -> arm frame (3.1.1) -> contact (3.1.18) -> origin frame (3.1.34) -> CoG."""
    rng = np.random.default_rng(60)
    r_arm, obj = 0.05, THESIS_CYLINDER
    for _ in range(20):
        cog = np.array([0.4, 0.0, 0.1]) + rng.normal(scale=0.05, size=3)
        lever_r = rng.uniform(0.25, 0.35)
        levers = (lever_r, obj.contact_distance - lever_r)
        weight = obj.mass * 9.8
        est_points, est_forces = [], []
        for sign, lever, other in ((-1, levers[0], levers[1]), (1, levers[1], levers[0])):
            contact = cog + np.array([0.0, sign * lever, -obj.radius])  # bottom of the object
            force = np.array([0.0, 0.0, -weight * other / obj.contact_distance])  # object pushes the arm down
            # arm cylinder under the object, axis along origin x, frame z -> origin x
            rot_arm = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
            t_arm = np.array([cog[0] - rng.uniform(0.1, 0.3), contact[1], contact[2] - r_arm])
            # sensor frame: rotated about the arm axis, shifted along it, pose given in the arm frame
            beta = rng.uniform(-np.pi, np.pi)
            rot_sa = np.array([[np.cos(beta), -np.sin(beta), 0.0], [np.sin(beta), np.cos(beta), 0.0], [0.0, 0.0, 1.0]])
            t_sa = np.array([0.0, 0.0, -rng.uniform(0.05, 0.15)])
            rot_s, t_s = compose_poses(rot_arm, t_arm, rot_sa, t_sa)
            f_s = rot_s.T @ force
            m_s = np.cross(rot_s.T @ (contact - t_s), f_s)  # what the 6-axis sensor measures
            w = transform_wrench(f_s, m_s, rot_sa, t_sa)  # into the arm (flexion-axis) frame
            c = estimate_contact(w.force, w.moment, r_arm)
            assert c.valid and c.case == LINE_INTERSECTS
            est_points.append(transform_point(c.point, rot_arm, t_arm))
            est_forces.append(rot_arm @ w.force)
            assert np.linalg.norm(est_points[-1] - contact) < 1e-9
        est = estimate_cog(est_points[0], est_forces[0], est_points[1], est_forces[1], obj, gravity=[0, 0, -9.8])
        assert est.valid, est.reason
        assert np.linalg.norm(est.point - cog) < 1e-9


def test_cog_moves_continuously_with_noise():
    rng = np.random.default_rng(70)
    cog, gravity, p_r, f_r, p_l, f_l = cog_scene(rng, dual=True)
    ref = estimate_cog(p_r, f_r, p_l, f_l, THESIS_CYLINDER).point
    directions = [rng.normal(size=a.shape) for a in (p_r, f_r, p_l, f_l)]
    ratios = []
    for eps in (1e-3, 1e-5, 1e-7):
        noisy = [a + eps * d * (1.0 if k % 2 == 0 else np.linalg.norm(a)) for k, (a, d) in
                 enumerate(zip((p_r, f_r, p_l, f_l), directions))]
        est = estimate_cog(*noisy, THESIS_CYLINDER)
        assert est.valid
        assert np.allclose(est.point, 0.5 * (est.by_right + est.by_left), atol=1e-15)
        err = np.linalg.norm(est.point - ref)
        assert err <= 20.0 * eps  # Lipschitz: O(eps) shift in m for eps m / relative eps
        ratios.append(err / eps)
    # linear regime: the sensitivity is the same at every scale (a derivative exists)
    assert ratios[1] == pytest.approx(ratios[2], rel=1e-2)
    assert ratios[0] == pytest.approx(ratios[2], rel=0.1)


def test_cog_degenerate_inputs():
    rng = np.random.default_rng(80)
    cog, gravity, p_r, f_r, p_l, f_l = cog_scene(rng)
    bad = {
        "zero contact force": (p_r, 0 * f_r, p_l, f_l),
        "nan point": (np.full(3, np.nan), f_r, p_l, f_l),
        "shape mismatch": (np.vstack([p_r, p_r]), f_r, p_l, f_l),
        "same section": (p_r, f_r, p_r, f_r),
        "wrong shape": (np.ones((2, 2)), f_r, p_l, f_l),
        "beyond the end": (p_r, 50 * f_r, p_l, f_l),  # L_R = 50/51 L_RL > L/2
    }
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name, args in bad.items():
            est = estimate_cog(*args, THESIS_CYLINDER)
            assert not est.valid and est.reason and est.point is None, name
        assert not estimate_cog(p_r, f_r, p_l, f_l, "cylinder").valid
        assert not estimate_cog(p_r, 1e300 * f_r, p_l, 1e300 * f_l, THESIS_CYLINDER, gravity=gravity).valid
    with pytest.raises(EstimationInputError):
        CylinderObject(radius=-1.0)
    with pytest.raises(EstimationInputError):
        CylinderObject(radius=0.1, length=0.5, contact_distance=0.6)
