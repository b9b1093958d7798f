"""Passive velocity field control, PVFC (thesis 4.1.3, after Li and Horowitz).

The arm ``M qdd + C qd = tau + J^T fe`` is augmented with a virtual flywheel
``M_F qdd_3 = tau_3`` (4.1.3-4.1.5): ``q_bar = (q1, q2, q3)``, ``M_bar = diag(M, M_F)``,
``C_bar = diag(C, 0)``.  The desired joint-space field ``V(q) = J^-1 V_task(x(q))``
(the circle of section 2.2, :class:`hfcosim.control.velocity_field.CircleField`) is
augmented with the flywheel speed (4.1.7)::

    V_3(q) = sqrt( (2/M_F) (E_bar - 1/2 V^T M V) )    so that  1/2 V_bar^T M_bar V_bar = E_bar

and the control is (4.1.8-4.1.11)::

    tau_bar = G qd_bar + gamma R qd_bar
    G = (w P^T - P w^T) / (2 E_bar),   R = P p^T - p P^T
    p = M_bar qd_bar,   P = M_bar V_bar,   w = M_bar V_bar_dot + C_bar(q, qd) V_bar

with ``V_bar_dot`` the exact derivative along the motion: ``V_dot = J^-1 (dV/dx x_dot -
Jdot V)`` from the analytic Jacobian of the field, and
``V_3_dot = -(2 V^T M V_dot + V^T Mdot V) / (2 M_F V_3)``.  ``G`` and ``R`` are
skew-symmetric, so ``qd_bar^T tau_bar = 0``: the controller neither adds nor removes
energy and ``d/dt (1/2 qd_bar^T M_bar qd_bar) = qd^T J^T fe`` (4.1.12), passive (4.1.13).
``G`` makes the augmented field invariant (``qd_bar = V_bar => M_bar V_bar_dot + C_bar
V_bar = G V_bar``); ``gamma R`` rotates ``qd_bar`` towards ``V_bar`` without changing
the energy.

Sampling.  The torque is held over the control period ``h``; the work of a held
``tau_bar`` is ``tau_bar^T dq_bar``, not ``tau_bar^T qd_bar(t_k) h``.  With
``sampling_correction = "midpoint"`` (default) the controller applies
``tau_bar = (G + gamma R) u`` with ``u = qd_bar + h/2 qdd_bar_pred``, the mid-step
velocity predicted with its own model, so that ``u^T tau_bar = 0`` holds for the
velocity that actually does the work: the energy error per step drops from
``O(h^2)`` to ``O(h^3)`` (docs/passivity.md).  ``"none"`` applies the textbook law.
The flywheel is virtual: the controller integrates it exactly for the held ``tau_3``.
"""

from __future__ import annotations

import math

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError, SimulationError
from ._arm_kernel import KERNEL_FIELD, PVFC, CompiledStep, set_arm
from .common import MODEL_FIELDS, field_at_state, model_from_config
from .velocity_field import CircleField
from pathlib import Path
from typing import Any

from ..models import TwoLinkArm

__all__ = ["PassiveVelocityFieldController"]


class PassiveVelocityFieldController(CompiledStep, Component):
    """PVFC of the two-link arm on the circle field of thesis 2.2.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state.
    outputs : tau1, tau2 (N m) joint torques; flywheel_speed (rad/s) ``qd_3``;
        flywheel_energy (J) ``1/2 M_F qd_3^2``; contour_error (m) signed distance of
        the end effector (controller's kinematics) from the circle.

    Parameters
    ----------
    name : str
    model : TwoLinkArm
        The controller's model of the arm.
    field : CircleField
    flywheel_inertia : float
        ``M_F``, kg m^2.
    E_bar : float
        Augmented field energy ``E_bar`` (4.1.6), J; must exceed ``1/2 V^T M V`` wherever
        the arm goes.
    gamma : float
        Gain of the convergence term, 1/(J s).
    flywheel_speed0 : float or None
        Initial ``qd_3``, rad/s; default ``sqrt(2 E_bar / M_F)`` (the augmented system
        starts with the energy of the field).
    sampling_correction : {"midpoint", "none"}
    kernel : {"auto", "c", "python"}
        Step in compiled C (:mod:`hfcosim.control._arm_kernel`, same values; parameters
        read at setup, state copied back for the metrics) or in Python.

    Metrics
    -------
    min_field_energy_margin_J : min over the run of ``E_bar - 1/2 V^T M V``, J.
    flywheel_speed_final : rad/s.
    """

    config_schema = {
        "centre": Field("vector", [0.8, 0.8], length=2, doc="circle centre, m"),
        "radius": Field(float, 0.5, gt=0.0, doc="circle radius, m"),
        "sigma": Field(float, 0.2, gt=0.0, doc="width of the potential (2.3.5), m"),
        "speed": Field(float, 0.5, gt=0.0, doc="field speed v0 on the circle, m/s"),
        "normal_gain": Field(float, 1.0, ge=0.0, doc="weight lambda of the gradient part, m"),
        "direction": Field(int, 1, choices=(1, -1), doc="+1 clockwise (as printed), -1 ccw"),
        "flywheel_inertia": Field(float, 1.0, gt=0.0, doc="M_F, kg m^2"),
        "E_bar": Field(float, gt=0.0, doc="augmented field energy (4.1.6), J"),
        "gamma": Field(float, 1.0, ge=0.0, doc="convergence gain gamma, 1/(J s)"),
        "flywheel_speed0": Field(float, None, doc="initial flywheel speed, rad/s "
                                 "(default sqrt(2 E_bar / M_F))"),
        "sampling_correction": Field(str, "midpoint", choices=("midpoint", "none"),
                                     doc="apply the law at the predicted mid-step velocity"),
        **MODEL_FIELDS,
        "kernel": KERNEL_FIELD,
    }
    _c_struct = PVFC

    def __init__(self, name: str, model: TwoLinkArm, field: CircleField, flywheel_inertia: float,
                 E_bar: float, gamma: float = 1.0, flywheel_speed0: float | None = None,
                 sampling_correction: str = "midpoint", file: str | None = None,
                 kernel: str = "auto") -> None:
        inputs = ["q1", "q2", "qd1", "qd2"]
        super().__init__(name, inputs, ["tau1", "tau2", "flywheel_speed", "flywheel_energy",
                                        "contour_error"],
                         feedthrough={"tau1": inputs, "tau2": inputs,
                                      "contour_error": ["q1", "q2"]})
        self.model = model
        self.field = field
        self.MF = float(flywheel_inertia)
        self.E_bar = float(E_bar)
        self.gamma = float(gamma)
        self.flywheel_speed0 = flywheel_speed0
        self.sampling_correction = sampling_correction
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        model_from_config(cfg, f"components.{name}", file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> PassiveVelocityFieldController:
        where = f"components.{name}"
        field = CircleField(cfg["centre"], cfg["radius"], cfg["sigma"], cfg["speed"],
                            cfg["normal_gain"], cfg["direction"])
        return cls(name, model_from_config(cfg, where, context.file), field, cfg["flywheel_inertia"],
                   cfg["E_bar"], cfg["gamma"], cfg.get("flywheel_speed0"),
                   cfg["sampling_correction"], file=context.file, kernel=cfg.get("kernel", "auto"))

    def setup(self, t0: float, h: float) -> None:
        self.h = h
        w0 = self.flywheel_speed0
        self.qd3 = math.sqrt(2.0 * self.E_bar / self.MF) if w0 is None else float(w0)
        self._tau3 = 0.0
        self.min_margin = math.inf
        self._attach()

    def _c_fill(self, s: PVFC) -> None:
        set_arm(s.arm, self.model)
        f = self.field
        s.centre[:] = f.centre
        s.radius, s.sigma, s.speed, s.normal_gain = f.radius, f.sigma, f.speed, f.normal_gain
        s.direction = f.direction
        s.MF, s.E_bar, s.gamma = self.MF, self.E_bar, self.gamma
        s.midpoint = 1 if self.sampling_correction == "midpoint" else 0
        s.h = self.h
        s.qd3, s.tau3, s.min_margin = self.qd3, self._tau3, self.min_margin

    def _c_sync(self, s: PVFC) -> None:
        self.qd3, self._tau3, self.min_margin = s.qd3, s.tau3, s.min_margin

    # -- the control law -----------------------------------------------------------

    def _law(self, q1, q2, qd1, qd2, qd3):
        """Torques ``(tau1, tau2, tau3)`` and the contour error at one state."""
        terms, (V1, V2, Vd1, Vd2) = field_at_state(self.name, self.model, self.field,
                                                   q1, q2, qd1, qd2)
        (M11, M12, M22, h, g1, g2, x, y,
         J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22) = terms
        MF, E_bar = self.MF, self.E_bar
        P1 = M11 * V1 + M12 * V2
        P2 = M12 * V1 + M22 * V2
        margin = E_bar - 0.5 * (V1 * P1 + V2 * P2)
        if margin < self.min_margin:
            self.min_margin = margin
        if margin <= 0.0:
            raise ConfigError(f"E_bar = {E_bar} J is below the field's kinetic energy "
                              f"1/2 V^T M V = {E_bar - margin:.6g} J at q = ({q1:.4f}, "
                              f"{q2:.4f}) rad: raise E_bar", file=self._file,
                              key=f"components.{self.name}.E_bar")
        V3 = math.sqrt(2.0 * margin / MF)
        # V^T M Vdot and V^T Mdot V (Mdot = [[2 h qd2, h qd2], [h qd2, 0]])
        MVd1 = M11 * Vd1 + M12 * Vd2
        MVd2 = M12 * Vd1 + M22 * Vd2
        VMdV = 2.0 * h * qd2 * V1 * (V1 + V2)
        Vd3 = -(2.0 * (V1 * MVd1 + V2 * MVd2) + VMdV) / (2.0 * MF * V3)
        # w = M_bar V_bar_dot + C_bar V_bar, C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]
        w1 = MVd1 + h * qd2 * V1 + h * (qd1 + qd2) * V2
        w2 = MVd2 - h * qd1 * V1
        w3 = MF * Vd3
        P3 = MF * V3
        p1 = M11 * qd1 + M12 * qd2
        p2 = M12 * qd1 + M22 * qd2
        p3 = MF * qd3
        k = 0.5 / E_bar
        gam = self.gamma

        def apply(u1, u2, u3):
            # (G + gamma R) u = [w (P.u) - P (w.u)] / (2 E_bar) + gamma [P (p.u) - p (P.u)]
            Pu = P1 * u1 + P2 * u2 + P3 * u3
            wu = w1 * u1 + w2 * u2 + w3 * u3
            pu = p1 * u1 + p2 * u2 + p3 * u3
            a, c = k * Pu, gam * pu - k * wu
            return (a * w1 + c * P1 - gam * Pu * p1,
                    a * w2 + c * P2 - gam * Pu * p2,
                    a * w3 + c * P3 - gam * Pu * p3)

        t1, t2, t3 = apply(qd1, qd2, qd3)
        if self.sampling_correction == "midpoint":
            half = 0.5 * self.h
            # predicted accelerations with the model: M qdd = tau - C qd, M_F qdd3 = tau3
            r1 = t1 - (h * qd2 * qd1 + h * (qd1 + qd2) * qd2)
            r2 = t2 + h * qd1 * qd1
            det = M11 * M22 - M12 * M12
            a1 = (M22 * r1 - M12 * r2) / det
            a2 = (-M12 * r1 + M11 * r2) / det
            t1, t2, t3 = apply(qd1 + half * a1, qd2 + half * a2, qd3 + half * t3 / MF)
        d = math.hypot(x - self.field.centre[0], y - self.field.centre[1]) - self.field.radius
        return t1 + g1, t2 + g2, t3, d

    def output(self, t: float) -> None:
        if self._ck is not None:
            status = self._c_out(self._c_ref)
            if status:
                self._c_fail(status, t)
            return
        q1, q2, qd1, qd2 = self.u.tolist()
        tau1, tau2, tau3, d = self._law(q1, q2, qd1, qd2, self.qd3)
        if not (math.isfinite(tau1) and math.isfinite(tau2) and math.isfinite(tau3)):
            raise SimulationError(f"component {self.name!r}: non-finite torque at t = {t:g} s")
        self._tau3 = tau3
        qd3 = self.qd3
        y = self.y
        y[0] = tau1
        y[1] = tau2
        y[2] = qd3
        y[3] = 0.5 * self.MF * qd3 * qd3
        y[4] = d

    def advance(self, t: float, h: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.step = h
            self._c_adv(self._c_ref)
            return
        # the virtual flywheel under the held tau3: exact for a free inertia
        self.qd3 += h * self._tau3 / self.MF

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if not hasattr(self, "qd3"):
            return {}
        return {"min_field_energy_margin_J": self.min_margin,
                "flywheel_speed_final": self.qd3}


PassiveVelocityFieldController._c_classes = (PassiveVelocityFieldController,)
