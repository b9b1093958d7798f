"""Pieces shared by the arm controllers: the controller's own model and gain checks."""

from __future__ import annotations

import math

from ..config import Field
from ..errors import ConfigError, SimulationError
from ..models import TwoLinkArm
from collections.abc import Sequence
from typing import Any

from ..models.twolink import ArmTerms
from .velocity_field import CircleField

__all__ = ["MODEL_FIELDS", "model_from_config", "diagonal_gain", "field_at_state",
           "impedance_torque"]

#: Config keys every arm controller accepts for its model estimate (thesis 4.5).
MODEL_FIELDS = {
    "model": Field("table", {}, doc="the controller's estimate of the arm parameters "
                                    "(TwoLinkArm keyword arguments)"),
    "mass_scale": Field(float, 1.0, gt=0.0, doc="model error k_m: m_hat = k_m m"),
    "com_scale": Field(float, 1.0, gt=0.0, doc="model error k_l: lc_hat = k_l lc"),
}


def model_from_config(cfg: dict[str, Any], where: str, file: str | None = None) -> TwoLinkArm:
    """The controller's TwoLinkArm estimate from ``model``, ``mass_scale`` and ``com_scale``.

    Raises
    ------
    ConfigError
        Naming ``<where>.model.<key>`` for an unknown or out-of-range parameter.
    """
    unknown = sorted(set(cfg["model"]) - set(TwoLinkArm.parameter_names()))
    if unknown:
        raise ConfigError(f"unknown model parameter(s) {', '.join(unknown)}; allowed: "
                          f"{', '.join(TwoLinkArm.parameter_names())}", file=file,
                          key=f"{where}.model.{unknown[0]}")
    for key, value in cfg["model"].items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{value!r} is not a finite number; allowed: a number (SI units)", file=file,
                              key=f"{where}.model.{key}")
    try:
        model = TwoLinkArm(**cfg["model"])
    except ConfigError as exc:
        raise ConfigError(exc.detail, file=file, key=f"{where}.model.{exc.key}") from None
    try:
        return model.scaled(cfg["mass_scale"], cfg["com_scale"])
    except ConfigError as exc:   # e.g. a huge parameter that the scale takes past the float range
        key = f"{where}.model.{exc.key}" if exc.key else f"{where}.mass_scale"
        raise ConfigError(f"{exc.detail} after the model-error scales mass_scale = {cfg['mass_scale']!r}, "
                          f"com_scale = {cfg['com_scale']!r}", file=file, key=key) from None


def diagonal_gain(doc: str) -> Field:
    """Field of a diagonal gain matrix given by its 2 diagonal elements, each > 0.

    A diagonal matrix is positive definite exactly when every element is > 0, so the
    field's bound is the positive-definiteness check.
    """
    return Field("vector", length=2, gt=0.0, doc=f"{doc}; diagonal, positive definite")


def field_at_state(name: str, model: TwoLinkArm, field: CircleField, q1: float, q2: float, qd1: float,
                   qd2: float) -> tuple[ArmTerms, tuple[float, float, float, float]]:
    """The model's terms and the joint-space velocity field at one measured state.

    Parameters
    ----------
    name : str
        Component name, for the error message.
    model : TwoLinkArm
        The controller's model.
    field : hfcosim.control.velocity_field.CircleField
        Task-space field, mapped to joint space through the model's kinematics.

    Returns
    -------
    terms : ArmTerms
        :meth:`TwoLinkArm.terms` at the state.
    V : tuple
        ``(V1, V2, Vd1, Vd2)``: field (rad/s) and its time derivative along the motion.

    Raises
    ------
    SimulationError
        Where the field is undefined (at the circle's centre, at a singular arm).
    """
    t = model.terms(q1, q2, qd1, qd2)
    J11, J12, J21, J22 = t.J11, t.J12, t.J21, t.J22
    try:
        V = field.joint_field(t.x, t.y, J11 * qd1 + J12 * qd2, J21 * qd1 + J22 * qd2,
                              J11, J12, J21, J22, t.Jd11, t.Jd12, t.Jd21, t.Jd22)
    except ValueError as exc:
        raise SimulationError(f"component {name!r}: {exc} at q = ({q1:.4f}, {q2:.4f}) rad") from None
    return t, V


def impedance_torque(name: str, terms: ArmTerms, q1: float, q2: float, qd1: float, qd2: float,
                     vx: float, vy: float, ex: float, ey: float, fx: float, fy: float,
                     Md: Sequence[float], Dd: Sequence[float], fcx: float = 0.0,
                     fcy: float = 0.0) -> tuple[float, float]:
    """Model-based impedance torque (eq. 2.4.2; with ``fc`` the PRIC form 4.4.1), N m.

    Computes ``tau = M J^-1 {Md^-1 (-Dd xdot - e + fe + fc) - Jdot qd} + C qd + g - J^T fe``
    with ``e = Kd (x - xc)`` already evaluated by the caller (``ex``, ``ey``, N).

    Parameters
    ----------
    name : str
        Component name, for the error message.
    terms : ArmTerms
        :meth:`TwoLinkArm.terms` of the controller's model at ``(q1, q2, qd1, qd2)``.
    vx, vy : float
        End-effector velocity J qd, m/s.
    fx, fy : float
        Measured external force on the end effector, world frame, N.
    Md, Dd : tuple of 2 floats
        Diagonals of the target inertia (kg) and damping (N s/m).
    fcx, fcy : float
        Extra force added to the target dynamics (the PRIC observer), N.

    Raises
    ------
    SimulationError
        At a singular arm Jacobian.
    """
    (M11, M12, M22, h, g1, g2, x, y,
     J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22) = terms
    (md1, md2), (dd1, dd2) = Md, Dd
    ax = (-dd1 * vx - ex + fx + fcx) / md1 - (Jd11 * qd1 + Jd12 * qd2)
    ay = (-dd2 * vy - ey + fy + fcy) / md2 - (Jd21 * qd1 + Jd22 * qd2)
    det = J11 * J22 - J12 * J21
    if abs(det) < 1e-9:
        raise SimulationError(f"component {name!r}: arm Jacobian singular at "
                              f"q = ({q1:.4f}, {q2:.4f}) rad")
    a1 = (J22 * ax - J12 * ay) / det
    a2 = (-J21 * ax + J11 * ay) / det
    tau1 = M11 * a1 + M12 * a2 + h * qd2 * qd1 + h * (qd1 + qd2) * qd2 + g1 - (J11 * fx + J21 * fy)
    tau2 = M12 * a1 + M22 * a2 - h * qd1 * qd1 + g2 - (J12 * fx + J22 * fy)
    return tau1, tau2
