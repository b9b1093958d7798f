"""Impedance control with model-based compensation (thesis eq. 2.4.2).

With the arm model known exactly, the torque::

    tau = M J^-1 { Md^-1 (-Dd xdot - Kd (x - xc) + fe) - Jdot qd } + C qd + g - J^T fe

makes the end effector follow the target impedance (2.4.1)::

    Md xddot + Dd xdot + Kd (x - xc) = fe

where xc is the impedance centre and fe the measured external force (world frame).
(The thesis prints ``J(q) qd`` inside the braces; the term that cancels the
acceleration offset of x = J qd is ``Jdot qd``, used here.)  M, C, g, J are the
controller's own estimates (:class:`hfcosim.models.TwoLinkArm`), never the plant's.
"""

from __future__ import annotations

import math

from ..cosim.component import Component
from ..errors import SimulationError
from ._arm_kernel import KERNEL_FIELD, CompiledStep, Impedance, set_arm
from .common import MODEL_FIELDS, diagonal_gain, impedance_torque, model_from_config
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..models import TwoLinkArm

__all__ = ["ImpedanceController"]


class ImpedanceController(CompiledStep, Component):
    """Model-based impedance controller of a planar two-link arm.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state; fx, fy (N) measured
        external force on the end effector, world frame; xc, yc (m) impedance centre.
    outputs : tau1, tau2 (N m) joint torques.

    Parameters
    ----------
    name : str
    model : TwoLinkArm
        The controller's model of the arm.
    Md, Dd, Kd : tuple of 2 floats
        Diagonals of the target inertia (kg), damping (N s/m), stiffness (N/m).
    kernel : {"auto", "c", "python"}
        Step in compiled C (:mod:`hfcosim.control._arm_kernel`, same values) or in Python.
    """

    config_schema = {
        "Md": diagonal_gain("target inertia Md, kg"),
        "Dd": diagonal_gain("target damping Dd, N s/m"),
        "Kd": diagonal_gain("target stiffness Kd, N/m"),
        **MODEL_FIELDS,
        "kernel": KERNEL_FIELD,
    }
    _c_struct = Impedance

    def __init__(self, name: str, model: TwoLinkArm, Md: Sequence[float], Dd: Sequence[float],
                 Kd: Sequence[float], kernel: str = "auto", file: str | None = None) -> None:
        super().__init__(name, ["q1", "q2", "qd1", "qd2", "fx", "fy", "xc", "yc"],
                         ["tau1", "tau2"])
        self.model = model
        self.Md, self.Dd, self.Kd = Md, Dd, Kd
        self.stateful = False
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        model_from_config(cfg, f"components.{name}", file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> ImpedanceController:
        model = model_from_config(cfg, f"components.{name}", context.file)
        return cls(name, model, *(tuple(cfg[k]) for k in ("Md", "Dd", "Kd")),
                   kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        self._attach()

    def _c_fill(self, s: Impedance) -> None:
        set_arm(s.arm, self.model)
        for name in ("Md", "Dd", "Kd"):
            getattr(s, name)[:] = [float(v) for v in getattr(self, name)]

    def _c_sync(self, s: Impedance) -> None:
        pass

    def torque(self, q1: float, q2: float, qd1: float, qd2: float, fx: float, fy: float, xc: float,
               yc: float) -> tuple[float, float]:
        """Joint torques (N m) of eq. 2.4.2 at one measured state."""
        t = self.model.terms(q1, q2, qd1, qd2)
        kd1, kd2 = self.Kd
        return impedance_torque(self.name, t, q1, q2, qd1, qd2,
                                t.J11 * qd1 + t.J12 * qd2, t.J21 * qd1 + t.J22 * qd2,
                                kd1 * (t.x - xc), kd2 * (t.y - yc), fx, fy, self.Md, self.Dd)

    def output(self, t: float) -> None:
        if self._ck is not None:
            status = self._c_out(self._c_ref)
            if status:
                self._c_fail(status, t)
            return
        tau1, tau2 = self.torque(*self.u.tolist())
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise SimulationError(f"component {self.name!r}: non-finite torque at t = {t:g} s")
        y = self.y
        y[0] = tau1
        y[1] = tau2


ImpedanceController._c_classes = (ImpedanceController,)
