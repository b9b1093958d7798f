"""The cable PVFC law (thesis 5.3.1-5.3.9) and its gamma rules at single states."""

import math

import numpy as np
import pytest

from hfcosim.config import validate_table
from hfcosim.control.cable_pvfc import CablePVFCController
from hfcosim.control.tension import TensionLimits
from hfcosim.control.velocity_field import CircleField
from hfcosim.errors import ConfigError
from hfcosim.models import TwoLinkArm
from hfcosim.models.cables import DEFAULT_ROUTING, CableArm, circle_path

rng = np.random.default_rng(505)
ARM = TwoLinkArm(m1=0.5, m2=0.5, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=0.5 / 12, I2=0.5 / 12)
PATH = circle_path(ARM, (0.8, 0.8), 0.5, 400)


def jacobians(t):
    """J and Jdot of an ArmTerms, in the argument order of CircleField.joint_field."""
    return t.J11, t.J12, t.J21, t.J22, t.Jd11, t.Jd12, t.Jd21, t.Jd22


def controller(rule="c", gamma=1.0, correction="none", E_bar=2.0, mf=0.1):
    field = CircleField((0.8, 0.8), 0.5, 0.2, 0.5, 0.2, 1)
    c = CablePVFCController("ctrl", ARM, CableArm(ARM, DEFAULT_ROUTING),
                            TensionLimits(0.0, 5.0, 6), field, mf, E_bar, gamma, rule,
                            sampling_correction=correction)
    return c.prepare(1e-3)


def random_state(spread=0.05):
    q = PATH[rng.integers(len(PATH))] + rng.normal(scale=spread, size=2)
    qd = rng.normal(scale=0.5, size=2)
    qdv = list(rng.uniform(0.5, 3.0, 4))
    return q, qd, qdv


def augmented(c, q, qd):
    """M_bar, V_bar, V_bar_dot of the controller at a state (numpy, for the tests)."""
    M = ARM.M(q)
    t = ARM.terms(q[0], q[1], qd[0], qd[1])
    V1, V2, Vd1, Vd2 = c.field.joint_field(t.x, t.y, *(ARM.J(q) @ qd), *jacobians(t))
    return M, np.array([V1, V2]), np.array([Vd1, Vd2])


@pytest.mark.parametrize("trial", range(20))
def test_the_law_is_lossless(trial):
    """G and R skew-symmetric: qd_bar^T tau_bar = 0 for the G part and the R part."""
    c = controller()
    q, qd, qdv = random_state()
    parts = c.torque_parts(*q, *qd, qdv)
    qbar = np.r_[qd, qdv]
    assert abs(qbar @ parts["tau_G"]) < 1e-10 * (1 + np.abs(parts["tau_G"]).sum())
    assert abs(qbar @ parts["tau_R"]) < 1e-10 * (1 + np.abs(parts["tau_R"]).sum())


def test_midpoint_correction_is_lossless_for_the_predicted_velocity():
    c = controller(correction="midpoint")
    c0 = controller(correction="none")
    for _ in range(10):
        q, qd, qdv = random_state()
        gamma = 1.3
        base = c0.torque_parts(*q, *qd, qdv)
        tG, tR = np.array(base["tau_G"]), np.array(base["tau_R"])
        tau = tG + gamma * tR
        M = ARM.M(q)
        cor = tau[:2] - ARM.C(q, qd) @ qd
        u = np.r_[qd + 0.5e-3 * np.linalg.solve(M, cor), np.array(qdv) + 0.5e-3 * tau[2:] / 0.1]
        parts = c.torque_parts(*q, *qd, qdv, gamma_pred=gamma)
        for key in ("tau_G", "tau_R"):
            assert abs(u @ parts[key]) < 1e-10 * (1 + np.abs(parts[key]).sum())


@pytest.mark.parametrize("trial", range(10))
def test_augmented_field_has_energy_E_bar_and_is_invariant(trial):
    """1/2 V_bar^T M_bar V_bar = E_bar (5.3.5 with the n - m factor) and, on the field,
    tau_bar = M_bar V_bar_dot + C_bar V_bar (G V_bar = w) with no R contribution."""
    c = controller()
    q = PATH[rng.integers(len(PATH))] + rng.normal(scale=0.05, size=2)
    M, V, _ = augmented(c, q, np.zeros(2))
    rho = math.sqrt(2 * (c.E_bar - 0.5 * V @ M @ V) / (4 * c.mf))
    assert 0.5 * V @ M @ V + 0.5 * c.mf * 4 * rho ** 2 == pytest.approx(c.E_bar, rel=1e-12)
    parts = c.torque_parts(*q, *V, [rho] * 4)
    M, V, Vd = augmented(c, q, V)
    w_real = M @ Vd + ARM.C(q, V) @ V
    np.testing.assert_allclose(parts["tau_G"][:2], w_real, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(parts["tau_R"], 0.0, atol=1e-12)
    # rho_dot from the exact V_dot matches the derivative of rho along the motion
    eps = 1e-6

    def rho_at(qq):
        MM, VV, _ = augmented(c, qq, np.zeros(2))
        return math.sqrt(2 * (c.E_bar - 0.5 * VV @ MM @ VV) / (4 * c.mf))

    rho_dot_fd = (rho_at(q + eps * V) - rho_at(q - eps * V)) / (2 * eps)
    assert parts["tau_G"][2] == pytest.approx(c.mf * rho_dot_fd, rel=1e-5, abs=1e-9)


def test_rule_c_never_leaves_the_box_where_an_admissible_gamma_exists():
    cs = {rule: controller(rule, gamma=5.0) for rule in "abc"}
    outside = {rule: 0 for rule in "abc"}
    for _ in range(1500):
        q, qd, qdv = random_state()
        for rule, c in cs.items():
            s = c.step(*q, *qd, qdv)
            T = np.array(s["T"])
            if s["interval"] is not None:
                assert s["interval"][0] <= s["gamma"] <= s["interval"][1]
                if rule in "bc":
                    assert np.all(T >= 0.0) and np.all(T <= 5.0), (rule, T)
                    assert s["violation"] == 0.0
                elif np.any(T < 0) or np.any(T > 5):
                    outside[rule] += 1
            else:  # flagged: saturated to the box
                assert s["saturated"] and np.all((T >= 0) & (T <= 5))
            if rule == "b" and s["interval"] is not None:
                assert CablePVFCController.ball_condition(T, c.limits) <= 1e-9
    assert outside["a"] > 0  # the thesis' range is not sufficient


def test_closest_admissible_gamma_is_applied():
    c = controller("c", gamma=5.0)
    for _ in range(200):
        q, qd, qdv = random_state()
        s = c.step(*q, *qd, qdv)
        if s["interval"] is not None:
            lo, hi = s["interval"]
            assert s["gamma"] == min(max(5.0, lo), hi)


def config(**changes):
    cfg = {"E_bar": 2.0, "tension_min": [0.0], "tension_max": [5.0],
           "routing": DEFAULT_ROUTING.rows(),
           "model": {"m1": 0.5, "m2": 0.5, "I1": 0.5 / 12, "I2": 0.5 / 12}}
    cfg.update(changes)
    return cfg


def check(cfg):
    resolved = validate_table(cfg, CablePVFCController.config_schema, "components.ctrl", "c.toml")
    CablePVFCController.check_config("ctrl", resolved, "c.toml", ".")


@pytest.mark.parametrize("changes, key, text", [
    ({"gamma": 0.0}, "components.ctrl.gamma", "out of range"),
    ({"gamma": -1.0}, "components.ctrl.gamma", "out of range"),
    ({"tension_min": [0, 0, 6, 0, 0, 0]}, "components.ctrl.tension_min", "cable 3"),
    ({"tension_min": [0, 0, 0]}, "components.ctrl.tension_min", "one per cable"),
    ({"E_bar": 0.01}, "components.ctrl.E_bar", "does not exceed"),
    ({"gamma": 200.0}, "components.ctrl.gamma", "gamma_max"),
    ({"gamma_rule": "d"}, "components.ctrl.gamma_rule", "not allowed"),
])
def test_bad_controller_config_is_a_clear_error(changes, key, text):
    with pytest.raises(ConfigError) as info:
        check(config(**changes))
    assert info.value.key == key and text in str(info.value)
    assert str(info.value).startswith(f"c.toml: {key}:")
