"""Rigid-body model of the planar two-link arm (thesis eqs. 2.2.14-2.2.15).

Joint 1 sits at the origin of the world frame, q1 is measured from the x axis and
q2 relative to link 1.  Gravity, when not zero, acts along -y.

The equations of motion are::

    M(q) qdd + C(q, qd) qd + g(q) = tau + J(q)^T f - damping * qd

with f the external force on the end effector (world frame, N).  The thesis prints
M12 and M22 with the link inertia mis-typeset as a length; the terms used here are the
standard ones obtained from its Lagrangian (2.2.12-2.2.13)::

    M11 = m1 lc1^2 + I1 + m2 (L1^2 + lc2^2 + 2 L1 lc2 cos q2) + I2
    M12 = M21 = m2 (lc2^2 + L1 lc2 cos q2) + I2
    M22 = m2 lc2^2 + I2
    h   = -m2 L1 lc2 sin q2,   C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]

This is the model a controller uses with its *own* parameter estimates; the plant is
the TwoLinkArm FMU built from the same equations in C.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError

__all__ = ["TwoLinkArm", "ArmTerms"]


class ArmTerms(NamedTuple):
    """All dynamic and kinematic terms of the arm at one state (:meth:`TwoLinkArm.terms`).

    A tuple (unpacks and indexes as one), read by name: ``terms.M11``, ``terms.J21``.
    """

    #: Inertia matrix M(q), element (1, 1), kg m^2.
    M11: float
    #: Inertia matrix element (1, 2) = (2, 1), kg m^2.
    M12: float
    #: Inertia matrix element (2, 2), kg m^2.
    M22: float
    #: Coriolis coefficient h = -m2 L1 lc2 sin q2, kg m^2 (C = [[h qd2, h (qd1 + qd2)], [-h qd1, 0]]).
    h: float
    #: Gravity torque of joint 1, N m.
    g1: float
    #: Gravity torque of joint 2, N m.
    g2: float
    #: End-effector position, world frame, m.
    x: float
    #: End-effector position, world frame, m.
    y: float
    #: Jacobian d(x, y)/dq, element dx/dq1, m/rad.
    J11: float
    #: Jacobian element dx/dq2, m/rad.
    J12: float
    #: Jacobian element dy/dq1, m/rad.
    J21: float
    #: Jacobian element dy/dq2, m/rad.
    J22: float
    #: Jdot = dJ/dt along qd, element (1, 1), m/(rad s).
    Jd11: float
    #: Jdot element (1, 2), m/(rad s).
    Jd12: float
    #: Jdot element (2, 1), m/(rad s).
    Jd21: float
    #: Jdot element (2, 2), m/(rad s).
    Jd22: float


# Builds an ArmTerms from a plain tuple without the keyword handling of ArmTerms(...):
# terms() runs in every control step.
_new_terms = tuple.__new__


@dataclass(frozen=True)
class TwoLinkArm:
    """Planar two-link arm with the parameters of the TwoLinkArm FMU.

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg.
    L1, L2 : float
        Link lengths, m.
    lc1, lc2 : float
        Distance from joint i to the centre of mass of link i, m.
    I1, I2 : float
        Moments of inertia about the centres of mass (axis z), kg m^2.
    gravity : float
        Gravitational acceleration along -y, m/s^2 (0: horizontal plane).
    damping : float
        Joint viscous damping, N m s/rad (same on both joints).
    """

    m1: float = 1.0
    m2: float = 1.0
    L1: float = 1.0
    L2: float = 1.0
    lc1: float = 0.5
    lc2: float = 0.5
    I1: float = 1.0 / 12.0
    I2: float = 1.0 / 12.0
    gravity: float = 0.0
    damping: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"must be a finite number, got {value!r}", key=f.name)
            if f.name not in ("gravity",) and value < 0:
                raise ConfigError(f"must be >= 0, got {value!r}", key=f.name)
        for name in ("m1", "m2", "L1", "L2"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"must be > 0, got {getattr(self, name)!r}", key=name)

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """Names of the constructor parameters (also the FMU parameter names)."""
        return tuple(f.name for f in fields(cls))

    def scaled(self, mass_scale: float = 1.0, com_scale: float = 1.0) -> TwoLinkArm:
        """Model with link masses scaled by ``mass_scale`` and lc1, lc2 by ``com_scale``.

        This is the model-error option of thesis section 4.5 (m_hat = k_m m,
        lg_hat = k_l lg).  Inertias about the centres of mass scale with the mass.
        """
        if mass_scale <= 0 or com_scale <= 0:
            raise ConfigError("model-error scales must be > 0, got "
                              f"mass_scale={mass_scale}, com_scale={com_scale}")
        return replace(self, m1=self.m1 * mass_scale, m2=self.m2 * mass_scale,
                       I1=self.I1 * mass_scale, I2=self.I2 * mass_scale,
                       lc1=self.lc1 * com_scale, lc2=self.lc2 * com_scale)

    # -- scalar kernels (plain floats: these run in every control step) ---------

    def terms(self, q1: float, q2: float, qd1: float, qd2: float) -> ArmTerms:
        """All dynamic and kinematic terms at one state, as plain floats.

        Parameters
        ----------
        q1, q2 : float
            Joint angles, rad.
        qd1, qd2 : float
            Joint velocities, rad/s (only Jd depends on them).

        Returns
        -------
        ArmTerms
            ``M11, M12, M22`` the inertia matrix (kg m^2), ``h = -m2 L1 lc2 sin q2`` (the
            Coriolis coefficient, kg m^2), ``g1, g2`` the gravity torque (N m), ``x, y``
            the end-effector position (m), ``J11 ... J22`` its Jacobian (m/rad) and
            ``Jd11 ... Jd22`` = dJ/dt (m/(rad s)).
        """
        m2, L1, L2, lc2 = self.m2, self.L1, self.L2, self.lc2
        c1, s1 = math.cos(q1), math.sin(q1)
        c2, s2 = math.cos(q2), math.sin(q2)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        a = m2 * L1 * lc2
        M22 = m2 * lc2 * lc2 + self.I2
        M12 = M22 + a * c2
        M11 = self.m1 * self.lc1 ** 2 + self.I1 + m2 * L1 * L1 + M22 + 2.0 * a * c2
        h = -a * s2
        grav = self.gravity
        g2 = m2 * lc2 * grav * c12
        g1 = (self.m1 * self.lc1 + m2 * L1) * grav * c1 + g2
        x = L1 * c1 + L2 * c12
        y = L1 * s1 + L2 * s12
        J12, J22 = -L2 * s12, L2 * c12
        J11, J21 = -L1 * s1 + J12, L1 * c1 + J22
        w12 = qd1 + qd2
        Jd12, Jd22 = -L2 * c12 * w12, -L2 * s12 * w12
        Jd11 = -L1 * c1 * qd1 + Jd12
        Jd21 = -L1 * s1 * qd1 + Jd22
        return _new_terms(ArmTerms, (M11, M12, M22, h, g1, g2, x, y,
                                     J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22))

    # -- array API ---------------------------------------------------------------

    def M(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Inertia matrix M(q), kg m^2, shape (2, 2)."""
        t = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([[t.M11, t.M12], [t.M12, t.M22]])

    def C(self, q: Sequence[float] | np.ndarray, qd: Sequence[float] | np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, qd) with C @ qd the Coriolis and centrifugal torque, N m."""
        h = -self.m2 * self.L1 * self.lc2 * math.sin(q[1])
        return np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])

    def Mdot(self, q: Sequence[float] | np.ndarray, qd: Sequence[float] | np.ndarray) -> np.ndarray:
        """Time derivative of M(q) along qd, kg m^2/s (2 h qd2 in M11, h qd2 in M12)."""
        h = -self.m2 * self.L1 * self.lc2 * math.sin(q[1])
        return np.array([[2.0 * h * qd[1], h * qd[1]], [h * qd[1], 0.0]])

    def g(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Gravity torque g(q), N m."""
        t = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([t.g1, t.g2])

    def fk(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """End-effector position (x, y), m, world frame."""
        t = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([t.x, t.y])

    def J(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """End-effector Jacobian d(x, y)/dq, m/rad."""
        t = self.terms(q[0], q[1], 0.0, 0.0)
        return np.array([[t.J11, t.J12], [t.J21, t.J22]])

    def Jdot(self, q: Sequence[float] | np.ndarray, qd: Sequence[float] | np.ndarray) -> np.ndarray:
        """Time derivative of the Jacobian along qd, m/(rad s)."""
        t = self.terms(q[0], q[1], qd[0], qd[1])
        return np.array([[t.Jd11, t.Jd12], [t.Jd21, t.Jd22]])

    def kinetic_energy(self, q: Sequence[float] | np.ndarray,
                       qd: Sequence[float] | np.ndarray) -> float:
        """Kinetic energy 0.5 qd^T M(q) qd, J."""
        qd = np.asarray(qd, dtype=float)
        return 0.5 * float(qd @ self.M(q) @ qd)

    def potential_energy(self, q: Sequence[float] | np.ndarray) -> float:
        """Gravitational potential energy relative to y = 0, J."""
        s1, s12 = math.sin(q[0]), math.sin(q[0] + q[1])
        return self.gravity * (self.m1 * self.lc1 * s1
                               + self.m2 * (self.L1 * s1 + self.lc2 * s12))

    def forward_dynamics(self, q: Sequence[float] | np.ndarray, qd: Sequence[float] | np.ndarray,
                         tau: Sequence[float] | np.ndarray,
                         f: Sequence[float] | np.ndarray = (0.0, 0.0)) -> np.ndarray:
        """Joint accelerations qdd, rad/s^2, for torque ``tau`` and end-effector force ``f``."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        rhs = (np.asarray(tau, float) + self.J(q).T @ np.asarray(f, float)
               - self.C(q, qd) @ qd - self.g(q) - self.damping * qd)
        return np.linalg.solve(self.M(q), rhs)
