"""Desired velocity field around a circle (thesis section 2.2, eqs. 2.3.5-2.3.7).

The contour error of a point ``p = (x, y)`` (m, world frame) from the circle of centre
``c = (x0, y0)`` and radius ``R`` is ``d = r - R`` with ``r = |p - c|``.  The potential
(2.3.5) ``P = exp(-d^2 / sigma^2)`` is 1 on the circle and decays away from it; the
field is the sum of a normal part along its gradient (2.3.6) and a tangential part
(2.3.7)::

    V(p) = v0 * ( lambda * grad P  +  P * t )
    grad P = -(2 d / sigma^2) P n,   n = (p - c) / r,   t = s * (n_y, -n_x)

Differences from the printed equations, all forced by the text itself:

* (2.3.6) prints ``-2 |d| / sigma^2``; the gradient of ``exp(-d^2/sigma^2)`` carries the
  *signed* ``d`` (with ``|d|`` the field would push points inside the circle inwards).
* (2.3.7) prints ``y_r - y_d`` and ``x_r - x_d``; the tangent of the circle is built from
  ``p - c`` (``y_d``, ``x_d`` are not defined anywhere else).  ``s = +1`` (default)
  is the printed orientation, clockwise; ``s = -1`` runs counter-clockwise.
* The printed field mixes units (``grad P`` is 1/m, the tangent is dimensionless).
  The speed ``v0`` (m/s) and the normal gain ``lambda`` (m) make ``V`` a velocity;
  ``v0 = 1 m/s, lambda = 1 m`` is the printed field.  On the circle ``|V| = v0``; near
  it the contour error decays at the rate ``2 v0 lambda / sigma^2`` (1/s).

:class:`CircleField` gives ``V`` and its exact Jacobian ``dV/dp`` (used by PVFC for
``V_dot = dV/dp * x_dot`` along the motion, never by finite differences) with plain
Python floats, and :meth:`CircleField.joint_field` maps both to joint space through the
arm kinematics: ``V_q = J^-1 V`` and ``V_q_dot = J^-1 (dV/dp x_dot - Jdot V_q)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["CircleField"]


class CircleField:
    """Velocity field that converges to and circulates along a circle.

    Parameters
    ----------
    centre : tuple of 2 floats
        Circle centre ``(x0, y0)``, m (thesis: (0.8, 0.8)).
    radius : float
        Circle radius ``R``, m (thesis: 0.5).
    sigma : float
        Width of the potential (2.3.5), m.
    speed : float
        ``v0``, speed on the circle, m/s.
    normal_gain : float
        ``lambda``, weight of the gradient part, m.
    direction : {1, -1}
        +1 clockwise (as printed), -1 counter-clockwise.
    """

    def __init__(self, centre: Sequence[float] = (0.8, 0.8), radius: float = 0.5, sigma: float = 0.2,
                 speed: float = 1.0, normal_gain: float = 1.0,
                 direction: int = 1) -> None:
        if not radius > 0 or not sigma > 0 or not speed > 0 or not normal_gain >= 0:
            raise ValueError("radius, sigma, speed must be > 0 and normal_gain >= 0")
        if direction not in (1, -1):
            raise ValueError("direction must be +1 or -1")
        self.centre = (float(centre[0]), float(centre[1]))
        self.radius = float(radius)
        self.sigma = float(sigma)
        self.speed = float(speed)
        self.normal_gain = float(normal_gain)
        self.direction = int(direction)

    def contour_error(self, x: float, y: float) -> float:
        """Signed distance ``d = r - R`` from the circle, m (> 0 outside)."""
        return math.hypot(x - self.centre[0], y - self.centre[1]) - self.radius

    def value(self, x: float, y: float) -> tuple[float, float]:
        """Field ``(Vx, Vy)`` at ``(x, y)``, m/s."""
        return self.value_and_jacobian(x, y)[:2]

    def value_and_jacobian(self, x: float, y: float) -> tuple[float, float, float, float, float, float]:
        """Field and its Jacobian at ``(x, y)``.

        Returns
        -------
        tuple of 6 floats
            ``(Vx, Vy, dVx/dx, dVx/dy, dVy/dx, dVy/dy)``; m/s and 1/s.
        """
        ex = x - self.centre[0]
        ey = y - self.centre[1]
        r = math.sqrt(ex * ex + ey * ey)
        if r < 1e-9:
            raise ValueError("the velocity field is undefined at the circle centre")
        nx, ny = ex / r, ey / r
        s = self.direction
        tx, ty = s * ny, -s * nx
        d = r - self.radius
        inv_s2 = 1.0 / (self.sigma * self.sigma)
        P = math.exp(-d * d * inv_s2)
        lam, v0 = self.normal_gain, self.speed
        a = -2.0 * lam * d * inv_s2            # normal weight: V = v0 P (a n + t)
        bx, by = a * nx + tx, a * ny + ty
        Vx, Vy = v0 * P * bx, v0 * P * by
        # dP/dp = -2 d/sigma^2 P n^T;  da/dp = -2 lam/sigma^2 n^T;  dn/dp = (I - n n^T)/r
        gP = -2.0 * d * inv_s2 * P
        ga = -2.0 * lam * inv_s2
        n11, n12, n22 = (1.0 - nx * nx) / r, -nx * ny / r, (1.0 - ny * ny) / r
        # t = s (n_y, -n_x)  ->  dt/dp = s [[dn_y/dp], [-dn_x/dp]]
        t11, t12, t21, t22 = s * n12, s * n22, -s * n11, -s * n12
        # d b / dp = n da/dp + a dn/dp + dt/dp
        b11 = nx * ga * nx + a * n11 + t11
        b12 = nx * ga * ny + a * n12 + t12
        b21 = ny * ga * nx + a * n12 + t21
        b22 = ny * ga * ny + a * n22 + t22
        J11 = v0 * (bx * gP * nx + P * b11)
        J12 = v0 * (bx * gP * ny + P * b12)
        J21 = v0 * (by * gP * nx + P * b21)
        J22 = v0 * (by * gP * ny + P * b22)
        return Vx, Vy, J11, J12, J21, J22

    def joint_field(self, x: float, y: float, vx: float, vy: float, J11: float, J12: float,
                    J21: float, J22: float, Jd11: float, Jd12: float, Jd21: float,
                    Jd22: float) -> tuple[float, float, float, float]:
        """Field in joint space and its time derivative along the motion.

        Parameters
        ----------
        x, y, vx, vy : float
            End-effector position (m) and velocity ``J qd`` (m/s).
        J.., Jd.. : float
            Arm Jacobian and its time derivative (as from ``TwoLinkArm.terms``).

        Returns
        -------
        tuple of 4 floats
            ``(V1, V2, V1_dot, V2_dot)``: ``V_q = J^-1 V`` (rad/s) and
            ``d/dt V_q = J^-1 (dV/dp x_dot - Jdot V_q)`` (rad/s^2), exact.
        """
        Vx, Vy, A11, A12, A21, A22 = self.value_and_jacobian(x, y)
        det = J11 * J22 - J12 * J21
        if abs(det) < 1e-9:
            raise ValueError("arm Jacobian singular")
        V1 = (J22 * Vx - J12 * Vy) / det
        V2 = (-J21 * Vx + J11 * Vy) / det
        rx = A11 * vx + A12 * vy - (Jd11 * V1 + Jd12 * V2)
        ry = A21 * vx + A22 * vy - (Jd21 * V1 + Jd22 * V2)
        return V1, V2, (J22 * rx - J12 * ry) / det, (-J21 * rx + J11 * ry) / det
