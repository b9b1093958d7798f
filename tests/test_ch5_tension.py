"""Tension distribution (thesis 5.3.3): the optimal K, the gamma rules, the QP reference."""


import numpy as np
import pytest

from hfcosim.control.tension import (
    TensionLimits,
    augmented_inverse,
    closed_form,
    gamma_intervals,
    qp_tensions,
)
from hfcosim.errors import ConfigError
from hfcosim.models import TwoLinkArm
from hfcosim.models.cables import DEFAULT_ROUTING, CableArm, circle_path

rng = np.random.default_rng(55)
LIMITS = TensionLimits(0.0, 5.0, 6)
ARM = TwoLinkArm(m1=0.5, m2=0.5, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=0.5 / 12, I2=0.5 / 12)
CABLES = CableArm(ARM, DEFAULT_ROUTING)
PATH = circle_path(ARM, (0.8, 0.8), 0.5, 200)


def random_A():
    return CABLES.structure_matrix(PATH[rng.integers(len(PATH))])


@pytest.mark.parametrize("trial", range(20))
def test_optimal_K_gives_potts_closed_form(trial):
    """A_bar^-1 tau_bar with K of (5.3.17) = A^+ tau + N_A N_A^T T0, whatever tau_v."""
    A = random_A() if trial % 2 else rng.normal(size=(2, 6))
    tau, tau_v = rng.normal(size=2), rng.normal(size=4)
    T0 = np.asarray(LIMITS.T0)
    Abar_inv, K, N, B = augmented_inverse(A, tau_v, T0, tau_real=tau)
    T = Abar_inv @ np.r_[tau, tau_v]
    pott = np.linalg.pinv(A) @ tau + N @ N.T @ T0
    np.testing.assert_allclose(T, pott, atol=1e-12)
    np.testing.assert_allclose(T, closed_form(*A.tolist(), *tau, T0), atol=1e-12)
    # A_bar = (A; B) is the inverse: A T = tau and B T = tau_v (5.3.3)
    np.testing.assert_allclose(np.vstack([A, B]) @ Abar_inv, np.eye(6), atol=1e-10)
    np.testing.assert_allclose(A @ T, tau, atol=1e-12)
    # the closed form minimises ||T - T0|| over A T = tau: any null-space step is worse
    for _ in range(5):
        other = T + N @ rng.normal(size=4)
        assert np.linalg.norm(other - T0) > np.linalg.norm(T - T0)


def test_any_other_K_moves_the_tension_away_from_T0():
    A = random_A()
    tau, tau_v = rng.normal(size=2), rng.normal(size=4)
    T0 = np.asarray(LIMITS.T0)
    Abar_inv, K, N, _ = augmented_inverse(A, tau_v, T0)
    best = np.linalg.norm(Abar_inv @ np.r_[tau, tau_v] - T0)
    for _ in range(20):
        K2 = K * rng.uniform(0.5, 1.5, 4)
        T = np.hstack([np.linalg.pinv(A), N * K2]) @ np.r_[tau, tau_v]
        assert np.linalg.norm(T - T0) > best


@pytest.mark.parametrize("trial", range(30))
def test_qp_equals_closed_form_inside_the_box_and_respects_it_outside(trial):
    """Independent reference: quadprog's min ||T - T0||^2 s.t. A T = tau, box."""
    A = random_A()
    tau = rng.normal(scale=0.3 if trial % 3 else 2.0, size=2)
    T_cf = np.array(closed_form(*A.tolist(), *tau, LIMITS.T0))
    T_qp, feasible = qp_tensions(A, tau, LIMITS)
    assert np.all(T_qp >= -1e-9) and np.all(T_qp <= 5 + 1e-9)
    if np.all((T_cf >= 0) & (T_cf <= 5)):
        assert feasible
        np.testing.assert_allclose(T_qp, T_cf, atol=1e-8)
    elif feasible:
        np.testing.assert_allclose(A @ T_qp, tau, atol=1e-8)
        assert np.linalg.norm(T_qp - 2.5) >= np.linalg.norm(T_cf - 2.5) - 1e-9


def affine_case(scale=1.0):
    A = random_A()
    tau_G, tau_R = rng.normal(scale=scale, size=2), rng.normal(scale=scale, size=2)
    TG = np.array(closed_form(*A.tolist(), *tau_G, LIMITS.T0))
    tR = np.linalg.pinv(A) @ tau_R
    return TG, tR


def in_ball(T):
    return np.linalg.norm(T - 2.5) <= LIMITS.r + 1e-12


def in_box(T):
    return np.all(T >= -1e-12) and np.all(T <= 5 + 1e-12)


@pytest.mark.parametrize("trial", range(30))
def test_rules_b_and_c_are_exact_and_a_contains_b(trial):
    TG, tR = affine_case(scale=[0.3, 1.0, 3.0][trial % 3])
    iv = gamma_intervals(TG, tR, LIMITS, 0.0, 50.0)
    for gamma in np.linspace(0.0, 50.0, 2001):
        T = TG + gamma * tR
        inside_b = iv["b"] is not None and iv["b"][0] - 1e-9 <= gamma <= iv["b"][1] + 1e-9
        inside_c = iv["c"] is not None and iv["c"][0] - 1e-9 <= gamma <= iv["c"][1] + 1e-9
        if not (iv["b"] and min(abs(gamma - e) for e in iv["b"]) < 1e-6):
            assert inside_b == in_ball(T), gamma
        if not (iv["c"] and min(abs(gamma - e) for e in iv["c"]) < 1e-6):
            assert inside_c == in_box(T), gamma
    if iv["b"] is not None:
        # ball (r = inscribed radius) inside box, and (5.3.21) is only necessary
        assert iv["c"][0] <= iv["b"][0] + 1e-12 and iv["b"][1] <= iv["c"][1] + 1e-12
        assert iv["a"][0] <= iv["b"][0] + 1e-12 and iv["b"][1] <= iv["a"][1] + 1e-12


def test_thesis_range_admits_gammas_that_violate_the_ball():
    """(5.3.21) follows from the reverse triangle inequality: it admits gamma with
    ||gamma w - v|| > r whenever w and v are not parallel."""
    found = 0
    for _ in range(300):
        TG, tR = affine_case()
        iv = gamma_intervals(TG, tR, LIMITS, 0.0, 1e6)
        if iv["a"] is None:
            continue
        for gamma in np.linspace(*iv["a"], 51):
            if not in_ball(TG + gamma * tR):
                found += 1
                break
    assert found > 100  # common, not a corner case
    # a worked example: w perpendicular to v
    w, v = np.array([1.0, 0, 0, 0, 0, 0]), np.array([0, 2.0, 0, 0, 0, 0])
    TG, tR = np.full(6, 2.5) - v, w
    iv = gamma_intervals(TG, tR, LIMITS, 0.0, 100.0)
    assert iv["a"] == pytest.approx((0.0, 4.5))          # (|v| - r)/|w| < 0 -> 0
    assert iv["b"] == pytest.approx((0.0, 1.5))          # sqrt(r^2 - |v|^2)
    assert not in_ball(TG + 4.0 * tR)


def test_limits_are_checked():
    with pytest.raises(ConfigError) as info:
        TensionLimits([0.0] * 6, [5, 5, 5, -1, 5, 5], 6, key="components.ctrl.tension")
    assert info.value.key == "components.ctrl.tension_min" and "cable 4" in str(info.value)
    assert "exceeds T_max" in str(info.value)
    with pytest.raises(ConfigError):
        TensionLimits(-1.0, 5.0, 6)
    lim = TensionLimits([0, 1, 0, 0, 0, 0], [5, 3, 5, 5, 5, 5], 6)
    assert lim.r == 1.0 and lim.T0[1] == 2.0  # the inscribed ball, not the thesis' r
