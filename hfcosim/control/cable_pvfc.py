"""PVFC of a redundantly cable-driven two-link arm with tension limits (thesis 5.3).

The arm ``M qdd + C qd + g = A(q) T + J^T fe`` (5.1.1-5.1.2) has m = 2 joints and n
cables.  It is augmented with n - m virtual coordinates ``M_F qdd_v = tau_v`` (5.3.1),
``M_F = m_f I``, so that the augmented torque ``tau_bar = (tau; tau_v)`` and the
tensions are related by a square, invertible ``A_bar`` (5.3.3)::

    M_bar = diag(M, M_F),  C_bar = diag(C, 0),  q_bar = (q, q_v)              (5.3.2)
    V_bar = (V(q), rho 1),  rho = sqrt(2 (E_bar - 1/2 V^T M V) / ((n - m) m_f))   (5.3.4-5.3.6)

so that ``1/2 V_bar^T M_bar V_bar = E_bar`` (the printed (5.3.6) drops the factor
``n - m``; with it (5.3.5) holds).  ``V(q) = J^-1 V_task`` is the circle field of
section 2.2 (:class:`hfcosim.control.velocity_field.CircleField`) and ``V_bar_dot`` its
exact derivative along the motion (``rho_dot = -(V^T M V_dot + 1/2 V^T Mdot V) /
((n - m) m_f rho)``).  The PVFC law (5.3.7-5.3.9)::

    tau_bar = G qd_bar + gamma R qd_bar = tau_G + gamma tau_R
    G = (w P^T - P w^T) / (2 E_bar),  R = P p^T - p P^T
    p = M_bar qd_bar,  P = M_bar V_bar,  w = M_bar V_bar_dot + C_bar V_bar

is skew-symmetric, so the augmented kinetic energy changes only by the work of the
environment (passivity).  Tensions (5.3.11, 5.3.15-5.3.17)::

    T = A_bar^-1 tau_bar,  A_bar^-1 = (A^+  N_A K),  K tau_v = N_A^+ (T0 - A^+ tau)

which for any virtual torque equals Pott's closed form ``T = A^+ tau + N_A N_A^T T0``
(:func:`hfcosim.control.tension.closed_form`): T is affine in gamma,
``T(gamma) = TG + gamma tR``.  gamma is chosen each step by ``gamma_rule``:

- ``"fixed"``: the nominal gamma always (no adaptation; tensions may leave the box);
- ``"a"``: the thesis' range (5.3.21);
- ``"b"``: the exact interval of ``||gamma w - v|| <= r`` (5.3.14/5.3.19);
- ``"c"``: the exact interval where every ``T_i(gamma)`` is in ``[T_min,i, T_max,i]``;

the admissible gamma closest to the nominal one is applied.  An empty interval (b, c;
or a) is a *flagged* step: gamma is set to the minimiser of ``||T(gamma) - T0||``
(clipped to ``[gamma_min, gamma_max]``), the tensions are saturated to the box and the
step is counted (``gamma_infeasible_steps``).

Sampling: the torque is held over the control period h.  As in
:mod:`hfcosim.control.pvfc`, ``sampling_correction = "midpoint"`` (default) evaluates
``G`` and ``R`` (built at t_k) on ``u = qd_bar + h/2 qdd_bar_pred`` instead of
``qd_bar``; the predicted acceleration uses the gamma of the previous step, so
``tau_bar`` stays affine in gamma and ``u^T tau_bar = 0`` exactly for every gamma.
The virtual coordinates are integrated exactly under the held ``tau_v``.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError, SimulationError
from ..models.cables import CableArm, CableRouting, circle_path
from .common import MODEL_FIELDS, field_at_state, model_from_config
from .tension import RULES, TensionLimits, choose_gamma, gamma_intervals, pinv_rows, saturate, violation
from .velocity_field import CircleField
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..models import TwoLinkArm

__all__ = ["CablePVFCController", "FIELD_FIELDS", "CABLE_FIELDS", "field_from_config",
           "cable_setup_from_config", "EMPTY", "KERNELS"]

#: Implementations of the control step: compiled C (:mod:`._kernel`) or Python (:meth:`step`).
KERNELS = ("auto", "c", "python")

#: How an empty gamma interval is recorded in the ``*_lo``/``*_hi`` outputs.
EMPTY = -1.0

#: Config keys of the task field (the circle of thesis 2.2).
FIELD_FIELDS = {
    "centre": Field("vector", [0.8, 0.8], length=2, doc="task circle centre, m"),
    "radius": Field(float, 0.5, gt=0.0, doc="task circle radius, m"),
    "sigma": Field(float, 0.2, gt=0.0, doc="width of the potential (2.3.5), m"),
    "speed": Field(float, 0.5, gt=0.0, doc="field speed v0 on the circle, m/s"),
    "normal_gain": Field(float, 1.0, ge=0.0, doc="weight lambda of the gradient part, m"),
    "direction": Field(int, 1, choices=(1, -1), doc="+1 clockwise (as printed), -1 ccw"),
}

#: Config keys of the cables: the controller's own routing model and the tension box.
CABLE_FIELDS = {
    "routing": Field("list", doc="the controller's model of the cable routing: one row "
                                 "[from_body, from_x, from_y, to_body, to_x, to_y] per cable, "
                                 "bodies 0 base, 1 link 1, 2 link 2, points in the body frame, m"),
    "tension_min": Field("vector", doc="lower tension limit per cable (one value: all), N"),
    "tension_max": Field("vector", doc="upper tension limit per cable (one value: all), N"),
    "elbow": Field(int, 1, choices=(1, -1), doc="sign of q2 on the task path, for the "
                                                "routing check"),
    "path_samples": Field(int, 360, ge=8.0, doc="configurations of the task circle checked "
                                                "for rank and positive null space"),
}


def field_from_config(cfg: dict[str, Any]) -> CircleField:
    """The :class:`CircleField` of a config table with :data:`FIELD_FIELDS`."""
    return CircleField(cfg["centre"], cfg["radius"], cfg["sigma"], cfg["speed"],
                       cfg["normal_gain"], cfg["direction"])


def _limits(cfg, n, where, file):
    def broadcast(key):
        v = cfg[key]
        if len(v) == 1:
            return v[0]
        if len(v) != n:
            raise ConfigError(f"has {len(v)} elements; give one value (all cables) or one "
                              f"per cable ({n})", file=file, key=f"{where}.{key}")
        return v
    return TensionLimits(broadcast("tension_min"), broadcast("tension_max"), n,
                         key=f"{where}.tension", file=file)


def cable_setup_from_config(
        cfg: dict[str, Any], where: str, file: str | None = None,
        check_path: bool = True) -> tuple[TwoLinkArm, CableArm, TensionLimits, CircleField]:
    """Model, cable model and limits of a cable controller config, checked.

    Checks, each a ConfigError naming the key: the arm model; the routing rows; the
    limits (``T_min <= T_max``, ``T_min >= 0``); and on ``path_samples`` configurations
    of the task circle (elbow branch ``elbow``) that A(q) has full row rank and a
    strictly positive null-space vector -- the message gives the first configuration
    where it fails.

    Returns
    -------
    (TwoLinkArm, CableArm, TensionLimits, CircleField)
    """
    model = model_from_config(cfg, where, file)
    routing = CableRouting.from_rows(cfg["routing"], key=f"{where}.routing", file=file)
    cables = CableArm(model, routing)
    limits = _limits(cfg, cables.n, where, file)
    field = field_from_config(cfg)
    if check_path:
        try:
            path = circle_path(model, field.centre, field.radius, cfg["path_samples"],
                               cfg["elbow"])
        except ConfigError as exc:
            raise ConfigError(exc.detail, file=file, key=f"{where}.radius") from None
        report = cables.check_path(path)
        if not report["ok"]:
            q = report["q_fail"]
            x, y = model.fk(q)
            raise ConfigError(f"{report['reason']} at q = ({q[0]:.4f}, {q[1]:.4f}) rad, end "
                              f"effector ({x:.4f}, {y:.4f}) m on the task circle: choose a "
                              f"routing with full row rank and a strictly positive "
                              f"null-space vector along the whole path",
                              file=file, key=f"{where}.routing")
    return model, cables, limits, field


class CablePVFCController(Component):
    """PVFC of the augmented cable-driven arm with gamma adapted to the tension limits.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state.
    outputs : T1 ... Tn (N) commanded tensions; tau1, tau2 (N m) the joint torque the
        law asks for (``A T`` equals it on unflagged steps); gamma (applied);
        gamma_lo, gamma_hi (the interval of the active rule; of rule c when fixed);
        gamma_a_lo ... gamma_c_hi (the three rules' intervals, an empty one recorded as
        [-1, -1]); saturated (1 on a flagged step); tension_violation (N, largest
        violation of the box by the commanded tensions); virtual_energy (J,
        ``1/2 qd_v^T M_F qd_v``); contour_error (m, signed distance from the circle).

    Parameters
    ----------
    name : str
    model : TwoLinkArm
        The controller's arm model.
    cables : CableArm
        The controller's cable model.
    limits : TensionLimits
    field : CircleField
    virtual_inertia : float
        m_f, kg m^2.
    E_bar : float
        Augmented field energy, J (> 1/2 V^T M V wherever the arm goes).
    gamma : float
        Nominal gamma (> 0).
    gamma_rule : {"fixed", "a", "b", "c"}
    gamma_min, gamma_max : float
        Search range of gamma.
    virtual_speed0 : float or None
        Initial speed of every virtual coordinate, rad/s; default: the one that gives
        the augmented system the energy E_bar at the first measured state.
    sampling_correction : {"midpoint", "none"}
    kernel : {"auto", "c", "python"}
        Implementation of the step in :meth:`output`: the compiled C kernel
        (:mod:`hfcosim.control._kernel`, same values as :meth:`step`), the Python
        :meth:`step`, or C when it builds (default; Python without a C compiler, or
        when the environment variable ``HFCOSIM_KERNEL`` is ``python``).

    Metrics
    -------
    max_tension_violation_N, gamma_infeasible_steps, gamma_adapted_steps, gamma_min_applied,
    gamma_max_applied, gamma_at_t0_interval ({rule: [lo, hi] or None}),
    gamma_nominal_admissible_at_t0 ({rule: bool}), min_field_energy_margin_J,
    virtual_energy_initial_J.
    """

    config_schema = {
        **FIELD_FIELDS,
        **CABLE_FIELDS,
        "virtual_inertia": Field(float, 0.1, gt=0.0, doc="m_f of each virtual coordinate, "
                                                         "kg m^2"),
        "E_bar": Field(float, gt=0.0, doc="augmented field energy (5.3.5), J"),
        "gamma": Field(float, 1.0, gt=0.0, doc="nominal PVFC gain gamma (5.3.7), 1/(J s)"),
        "gamma_rule": Field(str, "c", choices=RULES, doc="fixed: no adaptation; a: thesis "
                            "range (5.3.21); b: exact ball (5.3.19); c: exact tension box"),
        "gamma_min": Field(float, 0.0, ge=0.0, doc="smallest admissible gamma"),
        "gamma_max": Field(float, 100.0, gt=0.0, doc="largest admissible gamma"),
        "virtual_speed0": Field(float, None, doc="initial speed of each virtual coordinate, "
                                                 "rad/s (default: energy E_bar at t0)"),
        "sampling_correction": Field(str, "midpoint", choices=("midpoint", "none"),
                                     doc="apply the law at the predicted mid-step velocity"),
        "kernel": Field(str, "auto", choices=KERNELS, doc="control step in compiled C "
                        "(\"c\"), in Python (\"python\") or C when it builds (\"auto\")"),
        **MODEL_FIELDS,
    }

    def __init__(self, name: str, model: TwoLinkArm, cables: CableArm, limits: TensionLimits,
                 field: CircleField, virtual_inertia: float, E_bar: float, gamma: float = 1.0,
                 gamma_rule: str = "c", gamma_min: float = 0.0, gamma_max: float = 100.0,
                 virtual_speed0: float | None = None, sampling_correction: str = "midpoint",
                 file: str | None = None, kernel: str = "auto") -> None:
        n = cables.n
        self.n = n
        self.nv = n - 2
        inputs = ["q1", "q2", "qd1", "qd2"]
        outputs = ([f"T{i + 1}" for i in range(n)]
                   + ["tau1", "tau2", "gamma", "gamma_lo", "gamma_hi",
                      "gamma_a_lo", "gamma_a_hi", "gamma_b_lo", "gamma_b_hi",
                      "gamma_c_lo", "gamma_c_hi", "saturated", "tension_violation",
                      "virtual_energy", "contour_error"])
        feed = {o: inputs for o in outputs}
        feed["virtual_energy"] = []
        feed["contour_error"] = ["q1", "q2"]
        super().__init__(name, inputs, outputs, feedthrough=feed)
        if not gamma > 0:
            raise ConfigError(f"nominal gamma must be > 0, got {gamma}", file=file,
                              key=f"components.{name}.gamma")
        if not gamma_min <= gamma <= gamma_max:
            raise ConfigError(f"nominal gamma {gamma} is outside [gamma_min, gamma_max] = "
                              f"[{gamma_min}, {gamma_max}]", file=file,
                              key=f"components.{name}.gamma")
        if gamma_rule not in RULES:
            raise ConfigError(f"unknown gamma rule {gamma_rule!r}; rules: {', '.join(RULES)}",
                              file=file, key=f"components.{name}.gamma_rule")
        self.model, self.cables, self.limits, self.field = model, cables, limits, field
        self.mf = float(virtual_inertia)
        self.E_bar = float(E_bar)
        self.gamma_nominal = float(gamma)
        self.rule = gamma_rule
        self.gamma_min, self.gamma_max = float(gamma_min), float(gamma_max)
        self.virtual_speed0 = virtual_speed0
        self.sampling_correction = sampling_correction
        self._file = file
        if kernel not in KERNELS:
            raise ConfigError(f"unknown kernel {kernel!r}; allowed: {', '.join(KERNELS)}",
                              file=file, key=f"components.{name}.kernel")
        self.kernel = kernel
        self._kernel = None
        self._fused = False

    # -- config ------------------------------------------------------------------

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        where = f"components.{name}"
        model, cables, limits, field = cable_setup_from_config(cfg, where, file)
        if not cfg["gamma_min"] <= cfg["gamma"] <= cfg["gamma_max"]:
            raise ConfigError(f"nominal gamma {cfg['gamma']} is outside [gamma_min, gamma_max]"
                              f" = [{cfg['gamma_min']}, {cfg['gamma_max']}]", file=file,
                              key=f"{where}.gamma")
        # E_bar must exceed the field's kinetic energy on the task path (rho real).
        path = circle_path(model, field.centre, field.radius, cfg["path_samples"], cfg["elbow"])
        worst = 0.0
        for q in path:
            t = model.terms(q[0], q[1], 0.0, 0.0)
            V1, V2, _, _ = field.joint_field(t.x, t.y, 0.0, 0.0, t.J11, t.J12, t.J21, t.J22,
                                             0.0, 0.0, 0.0, 0.0)
            worst = max(worst, 0.5 * (V1 * (t.M11 * V1 + t.M12 * V2)
                                      + V2 * (t.M12 * V1 + t.M22 * V2)))
        if not cfg["E_bar"] > worst:
            raise ConfigError(f"E_bar = {cfg['E_bar']} J does not exceed the field's kinetic "
                              f"energy 1/2 V^T M V = {worst:.6g} J on the task circle; allowed: "
                              f"E_bar > {worst:.6g} J", file=file, key=f"{where}.E_bar")

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> CablePVFCController:
        where = f"components.{name}"
        model, cables, limits, field = cable_setup_from_config(cfg, where, context.file,
                                                               check_path=False)
        return cls(name, model, cables, limits, field, cfg["virtual_inertia"], cfg["E_bar"],
                   cfg["gamma"], cfg["gamma_rule"], cfg["gamma_min"], cfg["gamma_max"],
                   cfg.get("virtual_speed0"), cfg["sampling_correction"], file=context.file,
                   kernel=cfg.get("kernel", "auto"))

    # -- life cycle ----------------------------------------------------------------

    def setup(self, t0: float, h: float) -> None:
        self.h = h
        self.qdv = None             # virtual velocities, set at the first output
        self._tauv = [0.0] * self.nv
        self._gamma_prev = self.gamma_nominal
        self.max_violation = 0.0
        self.infeasible_steps = 0
        self.adapted_steps = 0
        self.steps = 0
        self.gamma_lo_applied = math.inf
        self.gamma_hi_applied = -math.inf
        self.min_margin = math.inf
        self.t0_intervals = None
        self.virtual_energy0 = None
        self._kernel = None
        self._fused = False
        from ._kernel import CableKernel, kernel_for
        self._kernel = kernel_for(self, CableKernel)

    def _init_virtual(self, q1, q2, qd1, qd2):
        if self.virtual_speed0 is not None:
            self.qdv = [float(self.virtual_speed0)] * self.nv
        else:
            t = self.model.terms(q1, q2, qd1, qd2)
            kin = 0.5 * (t.M11 * qd1 * qd1 + 2.0 * t.M12 * qd1 * qd2 + t.M22 * qd2 * qd2)
            spare = self.E_bar - kin
            if spare < 0.0:
                raise ConfigError(f"the arm's initial kinetic energy {kin:.6g} J exceeds E_bar "
                                  f"= {self.E_bar} J", file=self._file,
                                  key=f"components.{self.name}.E_bar")
            self.qdv = [math.sqrt(2.0 * spare / (self.nv * self.mf))] * self.nv
        self.virtual_energy0 = 0.5 * self.mf * sum(v * v for v in self.qdv)

    # -- the law -------------------------------------------------------------------

    def torque_parts(self, q1: float, q2: float, qd1: float, qd2: float, qdv: Sequence[float],
                     gamma_pred: float | None = None) -> dict[str, Any]:
        """The affine parts of the PVFC torque at one augmented state.

        Parameters
        ----------
        q1, q2, qd1, qd2 : float
            Joint state.
        qdv : sequence of n - m floats
            Virtual velocities.
        gamma_pred : float, optional
            gamma of the mid-step prediction (sampling correction), default the nominal.

        Returns
        -------
        dict
            ``tau_G``, ``tau_R`` (lists of n floats: real joints first, then virtual),
            ``g`` (gravity torque of the model, 2 floats, added to the real torque),
            ``x``, ``y`` (end effector, m), ``margin`` (``E_bar - 1/2 V^T M V``, J).
        """
        terms, (V1, V2, Vd1, Vd2) = field_at_state(self.name, self.model, self.field,
                                                   q1, q2, qd1, qd2)
        (M11, M12, M22, h, g1, g2, x, y,
         J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22) = terms
        mf, nv, E_bar = self.mf, self.nv, self.E_bar
        P1 = M11 * V1 + M12 * V2
        P2 = M12 * V1 + M22 * V2
        margin = E_bar - 0.5 * (V1 * P1 + V2 * P2)
        if margin <= 0.0:
            raise ConfigError(f"E_bar = {E_bar} J is below the field's kinetic energy "
                              f"1/2 V^T M V = {E_bar - margin:.6g} J at q = ({q1:.4f}, "
                              f"{q2:.4f}) rad: raise E_bar", file=self._file,
                              key=f"components.{self.name}.E_bar")
        rho = math.sqrt(2.0 * margin / (nv * mf))
        MVd1 = M11 * Vd1 + M12 * Vd2
        MVd2 = M12 * Vd1 + M22 * Vd2
        # V^T M Vdot + 1/2 V^T Mdot V,  Mdot = [[2 h qd2, h qd2], [h qd2, 0]]
        dK = V1 * MVd1 + V2 * MVd2 + h * qd2 * V1 * (V1 + V2)
        rho_dot = -dK / (nv * mf * rho)
        w1 = MVd1 + h * qd2 * V1 + h * (qd1 + qd2) * V2
        w2 = MVd2 - h * qd1 * V1
        wv = mf * rho_dot          # every virtual element of w
        Pv = mf * rho              # every virtual element of P
        p1 = M11 * qd1 + M12 * qd2
        p2 = M12 * qd1 + M22 * qd2
        k = 0.5 / E_bar

        def apply(u1, u2, uv):
            # G u = [w (P.u) - P (w.u)] / (2 E_bar);  R u = P (p.u) - p (P.u)
            suv = sum(uv)
            Pu = P1 * u1 + P2 * u2 + Pv * suv
            wu = w1 * u1 + w2 * u2 + wv * suv
            pu = p1 * u1 + p2 * u2 + mf * sum(a * b for a, b in zip(qdv, uv))
            a, c = k * Pu, k * wu
            tG = [a * w1 - c * P1, a * w2 - c * P2] + [a * wv - c * Pv] * nv
            tR = [pu * P1 - Pu * p1, pu * P2 - Pu * p2] + [pu * Pv - Pu * mf * d for d in qdv]
            return tG, tR

        tG, tR = apply(qd1, qd2, qdv)
        if self.sampling_correction == "midpoint":
            gam = self.gamma_nominal if gamma_pred is None else gamma_pred
            half = 0.5 * self.h
            r1 = tG[0] + gam * tR[0] - (h * qd2 * qd1 + h * (qd1 + qd2) * qd2)
            r2 = tG[1] + gam * tR[1] + h * qd1 * qd1
            det = M11 * M22 - M12 * M12
            a1 = (M22 * r1 - M12 * r2) / det
            a2 = (-M12 * r1 + M11 * r2) / det
            uv = [d + half * (tG[2 + j] + gam * tR[2 + j]) / mf for j, d in enumerate(qdv)]
            tG, tR = apply(qd1 + half * a1, qd2 + half * a2, uv)
        return {"tau_G": tG, "tau_R": tR, "g": (g1, g2), "x": x, "y": y, "margin": margin}

    def step(self, q1: float, q2: float, qd1: float, qd2: float, qdv: Sequence[float],
             gamma_pred: float | None = None) -> dict[str, Any]:
        """Tensions and gamma at one augmented state (no side effects on the run state).

        Returns
        -------
        dict
            ``T`` (list of n, N), ``tau`` (2, N m, requested real torque incl. gravity),
            ``tau_v`` (n - m), ``gamma``, ``intervals`` ({"a", "b", "c"}: (lo, hi) or
            None), ``interval`` (of the active rule), ``saturated`` (bool),
            ``violation`` (N), ``x``, ``y``, ``margin``.
        """
        parts = self.torque_parts(q1, q2, qd1, qd2, qdv, gamma_pred)
        tG, tR, (g1, g2) = parts["tau_G"], parts["tau_R"], parts["g"]
        row1, row2, _ = self.cables.structure_rows(q1, q2)
        try:
            s11, s12, s22, _ = pinv_rows(row1, row2)
        except ArithmeticError as exc:
            raise SimulationError(f"component {self.name!r}: {exc} at q = ({q1:.4f}, "
                                  f"{q2:.4f}) rad") from None
        lim = self.limits
        T0 = lim.T0
        e1, e2 = tG[0] + g1, tG[1] + g2
        for a, b, t in zip(row1, row2, T0):
            e1 -= a * t
            e2 -= b * t
        y1, y2 = s11 * e1 + s12 * e2, s12 * e1 + s22 * e2
        z1, z2 = s11 * tR[0] + s12 * tR[1], s12 * tR[0] + s22 * tR[1]
        TG = [t + a * y1 + b * y2 for t, a, b in zip(T0, row1, row2)]
        tRt = [a * z1 + b * z2 for a, b in zip(row1, row2)]
        intervals = gamma_intervals(TG, tRt, lim, self.gamma_min, self.gamma_max)
        nominal = self.gamma_nominal
        rule = self.rule
        interval = intervals["c" if rule == "fixed" else rule]
        saturated = False
        if rule == "fixed":
            gamma = nominal
        else:
            gamma = choose_gamma(interval, nominal)
            if gamma is None:
                # flagged step: the gamma of the most central tensions, then saturate
                ww = sum(t * t for t in tRt)
                wv = sum(t * (c - g) for t, c, g in zip(tRt, T0, TG))
                gamma = min(max(wv / ww if ww > 0 else nominal, self.gamma_min), self.gamma_max)
                saturated = True
        T = [a + gamma * b for a, b in zip(TG, tRt)]
        if saturated:
            saturate(T, lim)
        viol = violation(T, lim)
        return {"T": T, "tau": (tG[0] + gamma * tR[0] + g1, tG[1] + gamma * tR[1] + g2),
                "tau_v": [a + gamma * b for a, b in zip(tG[2:], tR[2:])], "gamma": gamma,
                "intervals": intervals, "interval": interval, "saturated": saturated,
                "violation": viol, "x": parts["x"], "y": parts["y"], "margin": parts["margin"]}

    def output(self, t: float) -> None:
        if self._fused:  # called on its own after a run in the stepper: continue from its state
            self._sync()
            self._fused = False
        q1, q2, qd1, qd2 = self.u.tolist()
        if self.qdv is None:
            self._init_virtual(q1, q2, qd1, qd2)
        if self._kernel is not None:
            return self._output_c(t, q1, q2, qd1, qd2)
        s = self.step(q1, q2, qd1, qd2, self.qdv, self._gamma_prev)
        T = s["T"]
        if not all(math.isfinite(v) for v in T):
            raise SimulationError(f"component {self.name!r}: non-finite tension at t = {t:g} s")
        self._tauv = s["tau_v"]
        self._gamma = s["gamma"]
        iv = s["intervals"]
        if self.t0_intervals is None:
            self.t0_intervals = {k: (None if v is None else [v[0], v[1]]) for k, v in iv.items()}
        self._account(s)
        y = self.y
        n = self.n
        y[:n] = T
        y[n] = s["tau"][0]
        y[n + 1] = s["tau"][1]
        y[n + 2] = s["gamma"]
        active = s["interval"]
        y[n + 3], y[n + 4] = active if active is not None else (EMPTY, EMPTY)
        for j, key in enumerate("abc"):
            y[n + 5 + 2 * j], y[n + 6 + 2 * j] = iv[key] if iv[key] is not None else (EMPTY, EMPTY)
        y[n + 11] = 1.0 if s["saturated"] else 0.0
        y[n + 12] = s["violation"]
        y[n + 13] = 0.5 * self.mf * sum(v * v for v in self.qdv)
        y[n + 14] = self.field.contour_error(s["x"], s["y"])

    def _output_c(self, t, q1, q2, qd1, qd2):
        """:meth:`output` with the step computed by the C kernel (same values, same
        accounting)."""
        k = self._kernel
        status = k.call(q1, q2, qd1, qd2, self.qdv, self._gamma_prev)
        if status:
            k.raise_for(status, q1, q2, t)
        n = self.n
        o = k.out
        y = self.y
        y[:n] = k.tensions
        y[n:] = k.ports
        self._tauv = k.tau_v.tolist()
        gamma = o.gamma
        self._gamma = gamma
        if self.t0_intervals is None:
            self.t0_intervals = {key: (None if v is None else [v[0], v[1]])
                                 for key, v in k.intervals().items()}
        self._account({"violation": o.tension_violation, "saturated": o.saturated != 0.0,
                       "gamma": gamma, "margin": o.margin})

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (:class:`hfcosim.fmu.stepper.Kernel`), or None.

        Not None while the step is compiled (``self._kernel``), ``output`` and ``advance``
        are the class's own (a wrapper set on the instance keeps the Python call) and the
        stepper is compiled and not switched off (``HFCOSIM_FMU_STEPPER=off``).  The master
        then runs ``hf_cable_fused_output`` / ``hf_cable_fused_advance`` (``_cable_kernel.c``)
        inside the stepper's one call per phase: the same computation, initialisation of the
        virtual velocities and accounting as :meth:`output` / :meth:`advance` on the compiled
        path, with the state in the kernel's ``Fused`` struct until :meth:`_sync` copies it
        back (:meth:`metrics` does); a nonzero status raises the exception :meth:`output`
        raises.
        """
        self._fused = False
        k = self._kernel
        if k is None or "output" in self.__dict__ or "advance" in self.__dict__:
            return None
        from ..fmu import stepper
        if not stepper.enabled() or stepper.load() is None:
            return None
        if not all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous
                   for a in (self.u, self.y)):
            return None
        f = k.fused
        f.initialised = 0 if self.qdv is None else 1
        for j, v in enumerate(self.qdv or ()):
            f.qdv[j] = v
        f.gamma_prev = self._gamma_prev
        address = {phase: ctypes.cast(getattr(k.lib, f"hf_cable_fused_{phase}"), ctypes.c_void_p).value
                   for phase in ("output", "advance")}
        self._fused = True
        handle = stepper.Kernel(self, address["output"], address["advance"], ctypes.addressof(f),
                                self._fused_error)
        handle.keep = (f, k)  # what the C side points into, alive with the plan
        return handle

    def _fused_error(self, status: int, t: float, h: float) -> Exception:
        self._sync()
        q1, q2 = float(self.u[0]), float(self.u[1])
        return self._kernel.error(status, q1, q2, t)

    def _sync(self) -> None:
        """Copy the state of the step run in the FMU stepper into the attributes (else no-op)."""
        if not self._fused:
            return
        k = self._kernel
        f, nv = k.fused, self.nv
        if not f.initialised:
            return
        if self.virtual_energy0 is None:
            qdv0 = [f.qdv0[j] for j in range(nv)]
            self.virtual_energy0 = 0.5 * self.mf * sum(v * v for v in qdv0)
        self.qdv = [f.qdv[j] for j in range(nv)]
        self._gamma_prev = f.gamma_prev
        if f.steps:
            self._tauv = k.tau_v.tolist()
            self._gamma = f.out.gamma
        if f.have_first and self.t0_intervals is None:
            self.t0_intervals = {key: (None if v is None else [v[0], v[1]])
                                 for key, v in k.intervals(f.first).items()}
        self.steps = int(f.steps)
        self.max_violation = f.max_violation
        self.infeasible_steps = int(f.infeasible_steps)
        self.adapted_steps = int(f.adapted_steps)
        self.gamma_lo_applied = f.gamma_lo_applied
        self.gamma_hi_applied = f.gamma_hi_applied
        self.min_margin = f.min_margin

    def _account(self, s):
        self.steps += 1
        if s["violation"] > self.max_violation:
            self.max_violation = s["violation"]
        if s["saturated"]:
            self.infeasible_steps += 1
        g = s["gamma"]
        if g != self.gamma_nominal:
            self.adapted_steps += 1
        if g < self.gamma_lo_applied:
            self.gamma_lo_applied = g
        if g > self.gamma_hi_applied:
            self.gamma_hi_applied = g
        if s["margin"] < self.min_margin:
            self.min_margin = s["margin"]

    def advance(self, t: float, h: float) -> None:
        if self._fused:
            self._sync()
            self._fused = False
        inv = h / self.mf
        self.qdv = [v + inv * tv for v, tv in zip(self.qdv, self._tauv)]
        self._gamma_prev = self._gamma

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if not getattr(self, "steps", 0):
            return {}
        nominal = self.gamma_nominal
        t0 = self.t0_intervals
        return {
            "max_tension_violation_N": self.max_violation,
            "gamma_infeasible_steps": self.infeasible_steps,
            "gamma_adapted_steps": self.adapted_steps,
            "gamma_rule": self.rule,
            "gamma_nominal": nominal,
            "gamma_min_applied": self.gamma_lo_applied,
            "gamma_max_applied": self.gamma_hi_applied,
            "gamma_at_t0_interval": t0,
            "gamma_nominal_admissible_at_t0": {
                k: (v is not None and v[0] <= nominal <= v[1]) for k, v in t0.items()},
            "min_field_energy_margin_J": self.min_margin,
            "virtual_energy_initial_J": self.virtual_energy0,
            "control_steps": self.steps,
        }

    # -- helpers for tests and the benchmark ------------------------------------------

    def structure(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """A(q) of the controller's cable model, shape (2, n)."""
        return self.cables.structure_matrix(q)

    def prepare(self, h: float) -> CablePVFCController:
        """Ready the controller for :meth:`step` calls outside a run (benchmarks, tests)."""
        self.setup(0.0, h)
        return self

    @staticmethod
    def ball_condition(T: Sequence[float], limits: TensionLimits) -> float:
        """``||T - T0|| - r`` (<= 0 inside the ball of 5.3.10), N."""
        return float(np.linalg.norm(np.asarray(T) - np.asarray(limits.T0)) - limits.r)
