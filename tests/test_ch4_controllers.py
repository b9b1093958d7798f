"""Chapter 4 controllers without FMUs: control laws against independent references.

Every law is checked against a second computation (numpy matrices instead of the
controllers' scalar kernels, scipy integration instead of the closed-form steps, finite
differences instead of analytic derivatives) or against an invariant of the method
(skew-symmetry, energy balance, the impedance being realised).
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hfcosim.control.observer import AxisObserver, ReferenceImpedance
from hfcosim.control.pic import CentrePath, PassiveImpedanceController, alpha_rule
from hfcosim.control.pvfc import PassiveVelocityFieldController
from hfcosim.control.rpic import RobustPassiveImpedanceController
from hfcosim.control.velocity_field import CircleField
from hfcosim.models import TwoLinkArm

ARM = TwoLinkArm(m1=5.0, m2=5.0, I1=5 / 12, I2=5 / 12)


def jacobians(t):
    """J and Jdot of an ArmTerms, in the argument order of CircleField.joint_field."""
    return t.J11, t.J12, t.J21, t.J22, t.Jd11, t.Jd12, t.Jd21, t.Jd22
MD, DD, KD = (1.0, 1.5), (10.0, 8.0), (25.0, 30.0)
rng = np.random.default_rng(4)


def random_states(n):
    for _ in range(n):
        q = (rng.uniform(-1, 1), rng.uniform(0.4, 2.6))
        qd = tuple(rng.uniform(-1.5, 1.5, 2))
        fe = tuple(rng.uniform(-3, 3, 2))
        xd = tuple(ARM.fk(q) + rng.uniform(-0.2, 0.2, 2))
        yield q, qd, fe, xd


def make_pic(cls=PassiveImpedanceController, model=ARM, **kw):
    path = CentrePath((1.0, 1.0), (1.2, 1.0), 0.0, 1.0)
    c = cls("ctrl", model, MD, DD, KD, path, S0=0.1, gamma_S=2.0, **kw)
    c.setup(0.0, 1e-3)
    return c


def law_terms(c, q, qd, fe, xd):
    """The controller's torque at one state with the centre forced to xd."""
    terms = c.model.terms(q[0], q[1], qd[0], qd[1])
    vx = terms.J11 * qd[0] + terms.J12 * qd[1]
    vy = terms.J21 * qd[0] + terms.J22 * qd[1]
    ex, ey = c.Kd[0] * (terms.x - xd[0]), c.Kd[1] * (terms.y - xd[1])
    return c.torque(q[0], q[1], qd[0], qd[1], fe[0], fe[1], terms, vx, vy, xd[0], xd[1], ex, ey)


def generic_impedance_torque(Mhat, Chat, J, Jd, qd, fe, x, xd):
    """(4.2.9) with numpy matrices.

    Mhat J^-1 {Md^-1 (-Dd xdot - Kd (x - xd) + fe) - Jdot qd} + Chat qd - J^T fe
    """
    Md, Dd, Kd = np.diag(MD), np.diag(DD), np.diag(KD)
    xdot = J @ qd
    a = np.linalg.solve(Md, -Dd @ xdot - Kd @ (x - xd) + fe) - Jd @ qd
    return Mhat @ np.linalg.solve(J, a) + Chat @ qd - J.T @ fe


# -- the alpha rule (4.2.5, derivation in docs/passivity.md) -----------------------------

@pytest.mark.parametrize("rule", ["smooth", "clip"])
def test_alpha_rule_keeps_storage_decay_bound(rule):
    for _ in range(5000):
        z = rng.normal() * 10 ** rng.uniform(-4, 2)
        w = abs(rng.normal()) * 10 ** rng.uniform(-4, 2)
        a = alpha_rule(z, w, rule, 4.0)
        assert 0.0 <= a <= 1.0
        assert a * z >= -w * (1 + 1e-12)          # S_dot = xDx + alpha z >= -gamma S
        if z >= 0:
            assert a == 1.0                       # unconstrained: nominal speed
    # the bound is attained by 'clip' and approached by 'smooth' for large -z/w
    assert alpha_rule(-4.0, 1.0, "clip") == pytest.approx(0.25)
    assert alpha_rule(-400.0, 1.0, "smooth") == pytest.approx(1 / 400, rel=1e-6)
    assert alpha_rule(-1.0, 0.0) == 0.0


def test_smooth_alpha_is_continuous_and_below_clip():
    z = np.linspace(-5, 1, 20001)
    a = np.array([alpha_rule(v, 1.0, "smooth", 4.0) for v in z])
    c = np.array([alpha_rule(v, 1.0, "clip") for v in z])
    assert np.all(a <= c + 1e-15)
    assert np.abs(np.diff(a)).max() < 1e-3       # no jump anywhere (C^3 for p = 4)
    slope = np.diff(a) / np.diff(z)
    assert np.abs(np.diff(slope)).max() < 1e-2   # and no kink, unlike clip
    assert np.abs(np.diff(np.diff(c) / np.diff(z))).max() > 0.5


def test_centre_path_velocity_is_derivative_of_position():
    p = CentrePath((1.0, 1.0), (1.3, 0.8), 0.5, 2.0)
    for tau in np.linspace(0.0, 3.0, 61):
        x0, y0, vx, vy = p.at(tau)
        xp, yp, _, _ = p.at(tau + 1e-6)
        xm, ym, _, _ = p.at(tau - 1e-6)
        assert vx == pytest.approx((xp - xm) / 2e-6, abs=1e-6)
        assert vy == pytest.approx((yp - ym) / 2e-6, abs=1e-6)
    assert p.at(10.0)[:2] == (1.3, 0.8)


# -- PIC and RPIC torques ------------------------------------------------------------------

def test_pic_torque_equals_matrix_form_and_realises_the_impedance():
    c = make_pic()
    for q, qd, fe, xd in random_states(50):
        tau = np.array(law_terms(c, q, qd, fe, xd))
        J, Jd = ARM.J(q), ARM.Jdot(q, qd)
        x = ARM.fk(q)
        ref = generic_impedance_torque(ARM.M(q), ARM.C(q, qd), J, Jd, np.array(qd), np.array(fe), x,
                                       np.array(xd))
        np.testing.assert_allclose(tau, ref, rtol=1e-10, atol=1e-10)
        # exact model: plant acceleration gives Md xdd + Dd xd + Kd (x - xd) = fe (4.1.14)
        qdd = ARM.forward_dynamics(q, qd, tau, fe)
        xdd = J @ qdd + Jd @ np.array(qd)
        lhs = np.diag(MD) @ xdd + np.diag(DD) @ (J @ qd) + np.diag(KD) @ (x - xd)
        np.testing.assert_allclose(lhs, fe, atol=1e-9)


def test_rpic_torque_is_the_substituted_pic_law_without_force_feedback():
    """(4.3.4): M_hat = J^T Md J, C_hat = J^T Md Jdot in (4.2.9) give -J^T (Dd xdot + Kd (x - xd))."""
    c = make_pic(RobustPassiveImpedanceController)
    thesis = make_pic(RobustPassiveImpedanceController, force_feedback="thesis_4_3_4")
    Md = np.diag(MD)
    for q, qd, fe, xd in random_states(50):
        J, Jd = ARM.J(q), ARM.Jdot(q, qd)
        x, qd_a, fe_a = ARM.fk(q), np.array(qd), np.array(fe)
        substituted = generic_impedance_torque(J.T @ Md @ J, J.T @ Md @ Jd, J, Jd, qd_a, fe_a, x,
                                               np.array(xd))
        pd = -J.T @ (np.diag(DD) @ (J @ qd_a) + np.diag(KD) @ (x - xd))
        tau = np.array(law_terms(c, q, qd, fe, xd))
        np.testing.assert_allclose(substituted, pd, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(tau, pd, rtol=1e-12, atol=1e-12)
        # the printed (4.3.4) carries an extra -J^T fe the substitution does not produce
        np.testing.assert_allclose(np.array(law_terms(thesis, q, qd, fe, xd)) - tau, -J.T @ fe_a,
                                   atol=1e-12)


def test_rpic_energy_balance_holds_for_derived_form_only():
    """d/dt (1/2 qd^T M qd + 1/2 (x-xd)^T Kd (x-xd) + S) = xdot^T fe with the plant's own M."""
    plant = TwoLinkArm(m1=4.0, m2=3.0, lc1=0.45, lc2=0.55, I1=0.3, I2=0.25)
    model = plant.scaled(1.8, 0.7)          # RPIC does not need the model for its torque
    for form, expect_balance in (("derived", True), ("thesis_4_3_4", False)):
        c = make_pic(RobustPassiveImpedanceController, model=model, force_feedback=form)
        for q, qd, fe, xd in random_states(20):
            V = np.array(c.path.at(0.5)[2:])
            alpha = rng.uniform(0, 1)
            xd_dot = alpha * V
            tau = np.array(law_terms(c, q, qd, fe, xd))
            qd_a, fe_a = np.array(qd), np.array(fe)
            J, x = plant.J(q), plant.fk(q)
            xdot = J @ qd_a
            Kd = np.diag(KD)
            dK = qd_a @ (tau + J.T @ fe_a)                 # power into the plant
            dP = (xdot - xd_dot) @ Kd @ (x - xd)
            dS = xdot @ np.diag(DD) @ xdot + xd_dot @ Kd @ (x - xd)
            if expect_balance:
                assert dK + dP + dS == pytest.approx(xdot @ fe_a, abs=1e-9)
            else:
                assert dK + dP + dS == pytest.approx(0.0, abs=1e-9)   # the wall's force is cancelled


def test_rpic_reports_min_eigenvalue_of_M_minus_JtMdJ():
    c = make_pic(RobustPassiveImpedanceController)
    for q, qd, fe, xd in random_states(20):
        law_terms(c, q, qd, fe, xd)
        J = ARM.J(q)
        lam = np.linalg.eigvalsh(ARM.M(q) - J.T @ np.diag(MD) @ J).min()
        assert c._eig == pytest.approx(lam, abs=1e-12)


# -- the velocity field of section 2.2 ------------------------------------------------------

FIELD = CircleField((0.8, 0.8), 0.5, sigma=0.3, speed=0.5, normal_gain=0.5)


def test_field_on_circle_is_tangent_with_speed_v0_and_points_to_circle_elsewhere():
    for th in np.linspace(0, 2 * np.pi, 37):
        n = np.array([math.cos(th), math.sin(th)])
        V = np.array(FIELD.value(*(np.array(FIELD.centre) + 0.5 * n)))
        assert np.linalg.norm(V) == pytest.approx(0.5, rel=1e-12)
        assert V @ n == pytest.approx(0.0, abs=1e-12)
        assert n[0] * V[1] - n[1] * V[0] < 0            # clockwise, as printed (2.3.7)
        for d in (-0.1, 0.15):
            V = np.array(FIELD.value(*(np.array(FIELD.centre) + (0.5 + d) * n)))
            assert np.sign(V @ n) == -np.sign(d)        # signed d: towards the circle


def test_field_jacobian_matches_finite_differences():
    for _ in range(50):
        p = np.array(FIELD.centre) + rng.uniform(0.2, 0.8) * np.array(
            [math.cos(a := rng.uniform(0, 6.3)), math.sin(a)])
        _, _, *jac = FIELD.value_and_jacobian(*p)
        num = np.zeros((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-6
            num[:, j] = (np.array(FIELD.value(*(p + e))) - np.array(FIELD.value(*(p - e)))) / 2e-6
        np.testing.assert_allclose(np.array(jac).reshape(2, 2), num, atol=1e-6)


def test_joint_field_derivative_along_motion_matches_finite_differences():
    for _ in range(20):
        q = np.array([rng.uniform(-0.2, 0.8), rng.uniform(0.9, 2.2)])
        qd = rng.uniform(-1, 1, 2)

        def jf(qq, qqd):
            t = ARM.terms(qq[0], qq[1], qqd[0], qqd[1])
            vx = t.J11 * qqd[0] + t.J12 * qqd[1]
            vy = t.J21 * qqd[0] + t.J22 * qqd[1]
            return np.array(FIELD.joint_field(t.x, t.y, vx, vy, *jacobians(t)))

        V1, V2, Vd1, Vd2 = jf(q, qd)
        np.testing.assert_allclose(ARM.J(q) @ [V1, V2], FIELD.value(*ARM.fk(q)), atol=1e-12)
        dt = 1e-6
        num = (jf(q + dt * qd, qd)[:2] - jf(q - dt * qd, qd)[:2]) / (2 * dt)
        np.testing.assert_allclose([Vd1, Vd2], num, rtol=1e-5, atol=1e-6)


# -- PVFC (4.1.3-4.1.13) ----------------------------------------------------------------------

def make_pvfc(correction="none", gamma=0.3):
    c = PassiveVelocityFieldController("pvfc", ARM, FIELD, 1.0, 10.0, gamma,
                                       sampling_correction=correction)
    c.setup(0.0, 1e-3)
    return c


def test_pvfc_torque_does_no_work_and_keeps_the_field_invariant():
    c = make_pvfc("none")
    for _ in range(50):
        q = (rng.uniform(-0.1, 0.7), rng.uniform(1.0, 2.0))
        qd = tuple(rng.uniform(-0.8, 0.8, 2))
        qd3 = rng.uniform(2, 5)
        t1, t2, t3, _ = c._law(q[0], q[1], qd[0], qd[1], qd3)
        # skew-symmetric G + gamma R: qd_bar^T tau_bar = 0 (4.1.12)
        assert qd[0] * t1 + qd[1] * t2 + qd3 * t3 == pytest.approx(0.0, abs=1e-9 * (1 + abs(t1) + abs(t2)))
        # on the augmented field (qd_bar = V_bar) the torque is M_bar V_bar_dot + C_bar V_bar
        tt = ARM.terms(q[0], q[1], 0.0, 0.0)
        V1, V2, _, _ = FIELD.joint_field(tt.x, tt.y, 0.0, 0.0, *jacobians(tt))
        M = ARM.M(q)
        V = np.array([V1, V2])
        V3 = math.sqrt(2 * (10.0 - 0.5 * V @ M @ V) / 1.0)
        assert 0.5 * V @ M @ V + 0.5 * V3 ** 2 == pytest.approx(10.0)        # (4.1.6)
        t1, t2, t3, _ = c._law(q[0], q[1], V1, V2, V3)
        dt = 1e-6
        ttp = ARM.terms(q[0] + dt * V1, q[1] + dt * V2, 0.0, 0.0)
        ttm = ARM.terms(q[0] - dt * V1, q[1] - dt * V2, 0.0, 0.0)
        Vp = np.array(FIELD.joint_field(ttp.x, ttp.y, 0.0, 0.0, *jacobians(ttp))[:2])
        Vm = np.array(FIELD.joint_field(ttm.x, ttm.y, 0.0, 0.0, *jacobians(ttm))[:2])
        Vdot = (Vp - Vm) / (2 * dt)
        expected = M @ Vdot + ARM.C(q, V) @ V
        np.testing.assert_allclose([t1, t2], expected, rtol=1e-5, atol=1e-5)


def test_pvfc_continuous_closed_loop_conserves_energy_and_converges_scipy():
    """Independent reference: scipy's adaptive integrator on the continuous law."""
    c = make_pvfc("none", gamma=0.3)
    q1, q2 = 0.3166221865236596, 1.4050383154853803          # (0.8, 1.3): on the circle
    qd3_0 = math.sqrt(2 * 10.0)

    def rhs(t, s):
        q1, q2, qd1, qd2, qd3 = s
        t1, t2, t3, _ = c._law(q1, q2, qd1, qd2, qd3)
        qdd = ARM.forward_dynamics((q1, q2), (qd1, qd2), (t1, t2))
        return [qd1, qd2, qdd[0], qdd[1], t3]

    sol = solve_ivp(rhs, (0, 6.0), [q1, q2, 0.0, 0.0, qd3_0], rtol=1e-10, atol=1e-12,
                    t_eval=np.linspace(0, 6, 61))
    K = [ARM.kinetic_energy(s[:2], s[2:4]) + 0.5 * s[4] ** 2 for s in sol.y.T]
    assert max(abs(k / 10.0 - 1) for k in K) < 1e-7
    d = [abs(FIELD.contour_error(*ARM.fk(s[:2]))) for s in sol.y.T]
    assert max(d[-20:]) < 1e-3
    # and it moves along the circle at the field speed, not just sits on it
    v = [np.linalg.norm(ARM.J(s[:2]) @ s[2:4]) for s in sol.y.T[-10:]]
    assert np.allclose(v, 0.5, rtol=1e-2)


def test_pvfc_rejects_E_bar_below_field_energy():
    from hfcosim.errors import ConfigError
    c = PassiveVelocityFieldController("pvfc", ARM, FIELD, 1.0, 0.05, 0.3)
    c.setup(0.0, 1e-3)
    with pytest.raises(ConfigError, match="E_bar"):
        c._law(0.3166, 1.405, 0.0, 0.0, 0.1)


# -- PRIC pieces: reference model and observer ------------------------------------------------

def test_reference_impedance_step_is_exact_for_held_inputs():
    h = 0.01
    ref = ReferenceImpedance(MD, DD, KD, h)
    ref.reset(0.1, -0.2, 0.3, 0.0)
    xc, yc, fx, fy = 0.5, 0.1, 2.0, -1.0
    for _ in range(5):
        ref.step(xc, yc, fx, fy)
    for axis, (m, d, kk, s0, xd, f) in enumerate([(MD[0], DD[0], KD[0], (0.1, 0.3), xc, fx),
                                                  (MD[1], DD[1], KD[1], (-0.2, 0.0), yc, fy)]):
        def rhs(t, s, m=m, d=d, kk=kk, xd=xd, f=f):
            return [s[1], (f - d * s[1] - kk * (s[0] - xd)) / m]

        sol = solve_ivp(rhs, (0, 5 * h), s0, rtol=1e-12, atol=1e-14)
        got = (ref.x, ref.vx) if axis == 0 else (ref.y, ref.vy)
        np.testing.assert_allclose(got, sol.y[:, -1], rtol=1e-9, atol=1e-12)


def test_observer_filter_matches_scipy_discretisation_and_closes_the_loop():
    import control as ct
    from scipy.signal import cont2discrete, dlsim

    from hfcosim.design.observer import disturbance_path_tf, loop_tf, observer_filter, observer_tf
    Md, Dd, Kd, T, b, h = 1.0, 2.0, 1.0, 1e-4, 0.02, 1e-3
    Q = observer_tf(Md, Dd, Kd, T, b)
    np.testing.assert_allclose(Q.num[0][0], [Md, Dd, Kd])
    np.testing.assert_allclose(Q.den[0][0], [T, b, 0.0])
    # loop Q/Z = 1/(T s^2 + b s); closed disturbance path 1/(T s^2 + b s + 1) (4.4.6)
    w = np.logspace(-1, 3, 50)
    Z = ct.tf([Md, Dd, Kd], [1])
    np.testing.assert_allclose(ct.frequency_response(Q / Z, w).complex,
                               ct.frequency_response(loop_tf(T, b), w).complex, rtol=1e-9)
    L = loop_tf(T, b)
    np.testing.assert_allclose(ct.frequency_response(L / (1 + L), w).complex,
                               ct.frequency_response(disturbance_path_tf(T, b), w).complex, rtol=1e-9)
    # the run-time filter equals scipy's bilinear discretisation of the transfer function
    A, B, C, D = observer_filter(Md, Dd, Kd, T, b, h, "tustin")
    obs = AxisObserver(A, B, C, D)
    u = np.sin(np.arange(400) * 0.05) * 1e-3
    y = []
    for v in u:
        y.append(-obs.output(v))
        obs.advance()
    num, den, _ = cont2discrete(([Md, Dd, Kd], [T, b, 0.0]), h, method="bilinear")
    _, ys = dlsim((num.ravel(), den, h), u)
    np.testing.assert_allclose(y, ys.ravel(), rtol=1e-6, atol=1e-9)


def test_observer_integrator_reset_antiwindup_and_leak():
    from hfcosim.design.observer import observer_filter
    A, B, C, D = observer_filter(1.0, 2.0, 1.0, 1e-4, 0.02, 1e-3, "tustin")
    obs = AxisObserver(A, B, C, D, limit=0.5)
    free = AxisObserver(A, B, C, D)            # the same filter without a limit
    k, outs = 0, []
    while not obs._frozen:                     # a slow ramp of x_e until the output clips
        xe = 1e-6 * k
        outs.append(obs.output(xe))
        free.output(xe)
        obs.advance()
        free.advance()
        k += 1
    frozen = obs.s1
    for _ in range(20000):                     # keep pushing: the clipped filter holds its state
        xe = 1e-6 * k
        outs.append(obs.output(xe))
        free.output(xe)
        obs.advance()
        free.advance()
        k += 1
    assert max(abs(v) for v in outs) <= 0.5 + 1e-15
    assert obs.s1 == frozen                    # the integrator does not wind up while clipped
    # when x_e returns to zero the limited observer leaves the limit within a few fast
    # time constants T/b = 5 ms; the unlimited one has wound up far beyond it
    for _ in range(30):
        last, last_free = obs.output(0.0), free.output(0.0)
        obs.advance()
        free.advance()
    assert abs(last) < 0.5
    assert abs(last_free) > 2.0
    obs.reset()
    assert obs.output(0.0) == 0.0
    # leak: finite DC gain Kd / (b eps) instead of an integrator
    eps = 0.5
    A, B, C, D = observer_filter(1.0, 2.0, 1.0, 1e-4, 0.02, 1e-3, "tustin", leak=eps)
    obs = AxisObserver(A, B, C, D)
    for _ in range(40000):
        fc = obs.output(1e-3)
        obs.advance()
    assert -fc == pytest.approx(1e-3 * 1.0 / (0.02 * eps), rel=1e-3)


def test_observer_bad_parameters_are_rejected():
    from hfcosim.design.observer import observer_filter
    for kw in ({"T": 0.0}, {"b": -0.1}, {"Md": 0.0}):
        args = dict(Md=1.0, Dd=2.0, Kd=1.0, T=1e-4, b=0.02)
        args.update(kw)
        with pytest.raises(ValueError, match=list(kw)[0]):
            observer_filter(args["Md"], args["Dd"], args["Kd"], args["T"], args["b"], 1e-3)


# -- PIC in closed loop with a Python plant (no FMU) ------------------------------------------

class _PyArm:
    """Minimal plant: RK4 on TwoLinkArm.forward_dynamics, outputs as the FMU's."""

    def __new__(cls, name, model, q0):
        from hfcosim.cosim.component import Component

        class PyArm(Component):
            def __init__(self):
                super().__init__(name, ["tau1", "tau2", "fx", "fy"],
                                 ["q1", "q2", "qd1", "qd2", "x", "y", "xd", "yd"], feedthrough=False)
                self.s = np.array([*q0, 0.0, 0.0])

            def output(self, t):
                q, qd = self.s[:2], self.s[2:]
                self.y[:] = [*q, *qd, *model.fk(q), *(model.J(q) @ qd)]

            def advance(self, t, h):
                u = np.array(self.u)

                def f(s):
                    return np.r_[s[2:], model.forward_dynamics(s[:2], s[2:], u[:2], u[2:])]
                for _ in range(4):
                    dt = h / 4
                    k1 = f(self.s)
                    k2 = f(self.s + dt / 2 * k1)
                    k3 = f(self.s + dt / 2 * k2)
                    k4 = f(self.s + dt * k3)
                    self.s = self.s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return PyArm()


@pytest.mark.parametrize("gamma", [2.0, 5000.0])
def test_pic_storage_stays_positive_with_any_gamma(gamma):
    """S_{k+1} >= exp(-gamma h) S_k > 0 in discrete time, even for gamma h >> 1."""
    from hfcosim.cosim.master import Connection, System
    arm = _PyArm("arm", ARM, (0.0, math.pi / 2))
    path = CentrePath(None, (1.3, 1.1), 0.0, 0.6)          # fast: the alpha bound is active
    ctrl = PassiveImpedanceController("ctrl", ARM, MD, DD, KD, path, S0=0.01, gamma_S=gamma)
    conns = [Connection(("arm", p), ("ctrl", p)) for p in ("q1", "q2", "qd1", "qd2")]
    conns += [Connection(("ctrl", "tau1"), ("arm", "tau1")), Connection(("ctrl", "tau2"), ("arm", "tau2"))]

    from hfcosim.cosim.component import Component

    class Zero(Component):
        stateful = False

        def __init__(self):
            super().__init__("zero", [], ["f"], feedthrough=False)

    conns += [Connection(("zero", "f"), t) for t in (("arm", "fx"), ("arm", "fy"), ("ctrl", "fx"),
                                                     ("ctrl", "fy"))]
    with System([arm, ctrl, Zero()], conns, 0.0, 1.5, 1e-3) as sys_:
        res = sys_.run()
    S = res.column("ctrl.S")
    alpha = res.column("ctrl.alpha")
    assert S.min() > 0
    assert np.all(S[1:] >= math.exp(-gamma * 1e-3) * S[:-1] * (1 - 1e-12))
    assert alpha.min() < 0.5                                  # the rule was active
    # free motion, exact model: E + S is conserved up to the sampling error
    E = 0.5 * (MD[0] * res.column("arm.xd") ** 2 + MD[1] * res.column("arm.yd") ** 2) + 0.5 * (
        KD[0] * (res.column("arm.x") - res.column("ctrl.xc")) ** 2
        + KD[1] * (res.column("arm.y") - res.column("ctrl.yc")) ** 2)
    assert np.abs(E + S - 0.01).max() < 0.02 * 0.01
