"""Robust passive impedance control, RPIC (thesis section 4.3).

RPIC is PIC (:mod:`hfcosim.control.pic`, same moving centre and alpha rule) with the
model estimates replaced by (4.3.1)::

    M_hat = J^T Md J,   C_hat = J^T Md Jdot

Substituted into the PIC law (4.2.9), ``M_hat J^-1 = J^T Md`` and the two force terms
``J^T Md Md^-1 fe`` and ``-J^T fe`` cancel, as do ``-J^T Md Jdot qd`` and ``C_hat qd``::

    tau = -J^T (Dd x_dot + Kd (x - xd)) + g_hat

a PD law in task space without force feedback.  The text's (4.3.4) carries an extra
``-J^T fe``: the substitution does not produce it, and with it the closed loop
``M qdd + C qd = -J^T (Dd x_dot + Kd (x - xd))`` no longer feels the environment, so the
energy balance ``d/dt (K + 1/2 (x-xd)^T Kd (x-xd) + S) = x_dot^T fe`` that proves
passivity breaks (docs/passivity.md).  ``force_feedback = "thesis_4_3_4"`` reproduces the
printed form for comparison only.

The passivity proof needs ``E_m = 1/2 qd^T (M - M_hat) qd >= 0``: ``M - J^T Md J``
positive definite along the motion (small Md).  The controller evaluates the minimum
eigenvalue of ``M - J^T Md J`` with *its own* model ``M`` (the only one it knows) at every
step and reports the minimum over the run; the ch4 scenario kind reports the same
quantity with the plant's true parameters from the recorded joint angles.  ``g_hat``
is the model's gravity torque (zero in the horizontal plane of thesis 4.5).
"""

from __future__ import annotations

import math

from ..config import Field
from .pic import PIC_FIELDS, PassiveImpedanceController
from typing import Any

from ..models.twolink import ArmTerms

__all__ = ["RobustPassiveImpedanceController"]


class RobustPassiveImpedanceController(PassiveImpedanceController):
    """RPIC: task-space PD with the PIC centre; ``M_hat = J^T Md J``, ``C_hat = J^T Md Jdot``.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state; fx, fy (N) measured
        force on the end effector (used only for ``force_feedback = "thesis_4_3_4"``).
    outputs : tau1, tau2 (N m); xc, yc (m) impedance centre; alpha (1); S (J);
        eig_M_minus_Mhat (kg m^2) minimum eigenvalue of ``M - J^T Md J`` with the
        controller's model at this step.

    Metrics
    -------
    As PIC, plus ``min_eig_M_minus_Mhat_model`` (kg m^2, minimum over the run with the
    controller's model) and ``premise_holds_by_model`` (bool).  The ch4 scenario kind
    adds ``min_eig_M_minus_Mhat`` with the plant's parameters.
    """

    config_schema = {
        **PIC_FIELDS,
        "force_feedback": Field(str, "derived", choices=("derived", "thesis_4_3_4"),
                                doc="'derived': tau = -J^T (Dd x_dot + Kd (x - xd)); "
                                    "'thesis_4_3_4': the printed form with an extra -J^T fe "
                                    "(comparison only, not passive)"),
    }
    extra_outputs = ("eig_M_minus_Mhat",)
    _c_variant = 1

    def __init__(self, *args: Any, force_feedback: str = "derived", **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.force_feedback = force_feedback

    @classmethod
    def _extra_from_config(cls, name, cfg, context):
        return {"force_feedback": cfg["force_feedback"]}

    def setup(self, t0: float, h: float) -> None:
        super().setup(t0, h)
        self.min_eig = math.inf
        self._eig = math.inf
        if type(self) is RobustPassiveImpedanceController:
            self._attach()

    def _c_fill(self, s: Any) -> None:
        super()._c_fill(s)
        s.eig, s.min_eig = self._eig, self.min_eig

    def _c_sync(self, s: Any) -> None:
        super()._c_sync(s)
        self._eig, self.min_eig = s.eig, s.min_eig

    def torque(self, q1: float, q2: float, qd1: float, qd2: float, fx: float, fy: float,
               terms: ArmTerms, vx: float, vy: float, xc: float, yc: float, ex: float, ey: float,
               fcx: float = 0.0, fcy: float = 0.0) -> tuple[float, float]:
        """``-J^T (Dd x_dot + Kd (x - xd)) + g_hat`` (4.3.4 as derived), N m."""
        M11, M12, M22 = terms.M11, terms.M12, terms.M22
        g1, g2 = terms.g1, terms.g2
        J11, J12, J21, J22 = terms.J11, terms.J12, terms.J21, terms.J22
        (md1, md2), (dd1, dd2) = self.Md, self.Dd
        # premise of the passivity proof: M - J^T Md J > 0 (2x2 symmetric eigenvalue)
        a11 = M11 - (md1 * J11 * J11 + md2 * J21 * J21)
        a12 = M12 - (md1 * J11 * J12 + md2 * J21 * J22)
        a22 = M22 - (md1 * J12 * J12 + md2 * J22 * J22)
        half = 0.5 * (a11 + a22)
        eig = half - math.sqrt(max(half * half - (a11 * a22 - a12 * a12), 0.0))
        self._eig = eig
        if eig < self.min_eig:
            self.min_eig = eig
        Fx = dd1 * vx + ex + fcx
        Fy = dd2 * vy + ey + fcy
        if self.force_feedback != "derived":
            Fx += fx
            Fy += fy
        return -(J11 * Fx + J21 * Fy) + g1, -(J12 * Fx + J22 * Fy) + g2

    def _write(self, t, tau1, tau2, args):
        super()._write(t, tau1, tau2, args)
        self.y[6] = self._eig

    def metrics(self) -> dict[str, Any]:
        out = super().metrics()
        if out:
            out["min_eig_M_minus_Mhat_model"] = self.min_eig
            out["premise_holds_by_model"] = bool(self.min_eig > 0.0)
        return out


RobustPassiveImpedanceController._c_classes = (RobustPassiveImpedanceController,)
