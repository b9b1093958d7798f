"""Cable model of a planar two-link arm driven by cables (thesis section 5.1).

Each cable is a straight segment between two attachment points, fixed to two different
bodies: ``0`` the base (world frame), ``1`` link 1, ``2`` link 2.  A point on a body is
given in that body's frame:

- base: world coordinates (x, y), m;
- link 1: origin at joint 1, x axis along link 1 (towards joint 2), y axis 90 deg
  counter-clockwise from it;
- link 2: origin at joint 2, x axis along link 2 (towards the end effector).

So a cable base -> link 1 is mono-articular over the shoulder (its length depends on q1
only), link 1 -> link 2 mono-articular over the elbow (q2 only), base -> link 2
bi-articular (both joints).  A cable with tension ``T >= 0`` pulls its two attachment
points towards each other; by virtual work its joint torque is ``-T dl/dq``, so the
structure matrix of eq. 5.1.2 (``A T = tau``) is::

    A(q) = -(dl/dq)^T,          shape (2, n),  column i = joint torques per newton of T_i

    dl_i/dq_j = u_i . (d p_to/dq_j - d p_from/dq_j),   u_i = (p_to - p_from) / l_i

with the point derivatives of rigid rotations: a point p on link 1 moves with
``dp/dq1 = (-p_y, p_x)``; a point p on link 2 with ``dp/dq1 = (-p_y, p_x)`` and
``dp/dq2 = (-(p_y - e_y), p_x - e_x)``, e the elbow.  Everything here is analytic; the
tests check it against the CableArm FMU's cable lengths.

A routing is usable for tension control on a path when, at every configuration of
the path, ``A(q)`` has full row rank 2 and its null space holds a strictly positive
vector (the cables can be pre-tensioned against each other, "force closure").  For a
2 x n matrix of rank 2 the second condition is geometric: the columns (as vectors in
the torque plane) lie in no closed half-plane, i.e. the largest angular gap between
consecutive column directions is below pi (Stiemke's lemma).  ``pi - gap`` is the
positive-spanning margin reported by :meth:`CableArm.check_path`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .twolink import TwoLinkArm

__all__ = ["BASE", "LINK1", "LINK2", "Cable", "CableRouting", "CableArm", "DEFAULT_ROUTING",
           "circle_path"]

BASE, LINK1, LINK2 = 0, 1, 2
_BODY_NAMES = ("base", "link1", "link2")


@dataclass(frozen=True)
class Cable:
    """One cable: a straight segment from a point on one body to a point on another.

    Parameters
    ----------
    from_body, to_body : int
        ``0`` base, ``1`` link 1, ``2`` link 2, with ``from_body < to_body``.
    from_point, to_point : tuple of 2 floats
        Attachment points in the frames of their bodies (see the module doc), m.
    """

    from_body: int
    from_point: tuple
    to_body: int
    to_point: tuple

    @property
    def kind(self) -> str:
        """``"shoulder"`` (base-link 1), ``"elbow"`` (link 1-link 2) or ``"biarticular"``."""
        return {(0, 1): "shoulder", (1, 2): "elbow", (0, 2): "biarticular"}[
            (self.from_body, self.to_body)]

    def row(self) -> list[float]:
        """``[from_body, from_x, from_y, to_body, to_x, to_y]`` (the config form)."""
        return [float(self.from_body), *map(float, self.from_point),
                float(self.to_body), *map(float, self.to_point)]


class CableRouting(tuple):
    """The cables of an arm, a tuple of :class:`Cable` (cable ``i`` is ``T_{i+1}``)."""

    @classmethod
    def from_rows(cls, rows: Sequence[Sequence[float]], key: str = "routing",
                  file: str | None = None) -> CableRouting:
        """Routing from rows ``[from_body, from_x, from_y, to_body, to_x, to_y]``.

        Raises
        ------
        ConfigError
            Naming ``key[i]`` for a malformed row, a body other than 0, 1, 2 or a
            cable whose two ends are on the same body (or given in the wrong order).
        """
        if not isinstance(rows, (list, tuple)) or len(rows) < 3:
            raise ConfigError(f"needs at least 3 cables (rows [from_body, from_x, from_y, "
                              f"to_body, to_x, to_y]), got {rows!r}", file=file, key=key)
        cables = []
        for i, row in enumerate(rows):
            where = f"{key}[{i}]"
            if (not isinstance(row, (list, tuple)) or len(row) != 6
                    or any(isinstance(v, bool) or not isinstance(v, (int, float))
                           or not math.isfinite(v) for v in row)):
                raise ConfigError(f"cable {i + 1}: {row!r} must be 6 finite numbers "
                                  f"[from_body, from_x, from_y, to_body, to_x, to_y]",
                                  file=file, key=where)
            a, b = row[0], row[3]
            if a not in (0, 1, 2) or b not in (0, 1, 2):
                raise ConfigError(f"cable {i + 1}: bodies must be 0 (base), 1 (link 1) or "
                                  f"2 (link 2), got {a!r} and {b!r}", file=file, key=where)
            if not a < b:
                raise ConfigError(f"cable {i + 1}: from_body {a!r} must be below to_body "
                                  f"{b!r} (a cable joins two different bodies, listed base "
                                  f"first)", file=file, key=where)
            cables.append(Cable(int(a), (float(row[1]), float(row[2])), int(b),
                                (float(row[4]), float(row[5]))))
        return cls(cables)

    def rows(self) -> list[list[float]]:
        """The routing as config rows (see :meth:`from_rows`)."""
        return [c.row() for c in self]

    def fmu_parameters(self) -> dict[str, float]:
        """CableArm FMU parameters ``cable<i>_from_body`` ... ``cable<i>_to_y`` (1-based)."""
        out = {}
        for i, c in enumerate(self, start=1):
            out[f"cable{i}_from_body"] = float(c.from_body)
            out[f"cable{i}_from_x"], out[f"cable{i}_from_y"] = map(float, c.from_point)
            out[f"cable{i}_to_body"] = float(c.to_body)
            out[f"cable{i}_to_x"], out[f"cable{i}_to_y"] = map(float, c.to_point)
        return out


#: The routing used by the chapter-5 scenarios (thesis Fig. 5.4's geometry is not in the
#: text; see docs/cable_pvfc.md): a flexor/extensor pair per joint and a bi-articular
#: pair, rows [from_body, from_x, from_y, to_body, to_x, to_y] in metres.
DEFAULT_ROUTING = CableRouting.from_rows([
    [0, -0.15, 0.45, 1, 0.45, 0.0],     # T1 shoulder flexor: base above, mid link 1
    [0, -0.15, -0.45, 1, 0.45, 0.0],    # T2 shoulder extensor: base below, mid link 1
    [1, 0.55, 0.2, 2, 0.35, 0.0],       # T3 elbow flexor: inner side of the elbow
    [1, 0.55, -0.2, 2, -0.2, 0.0],      # T4 elbow extensor: to a lever behind joint 2
    [0, 0.35, 0.45, 2, 0.45, 0.0],      # T5 bi-articular flexor
    [0, 0.35, -0.45, 2, -0.15, -0.1],   # T6 bi-articular extensor
])


def circle_path(arm: TwoLinkArm, centre: Sequence[float], radius: float, samples: int = 360,
                elbow: int = 1) -> np.ndarray:
    """Joint configurations on a task circle (inverse kinematics, one elbow branch).

    Parameters
    ----------
    arm : TwoLinkArm
    centre : tuple of 2 floats
        Circle centre, world frame, m.
    radius : float
        m.
    samples : int
        Number of equally spaced points.
    elbow : {1, -1}
        Sign of q2 (the elbow branch).

    Returns
    -------
    ndarray, shape (samples, 2)
        Joint angles, rad.

    Raises
    ------
    ConfigError
        If a point of the circle is out of the arm's reach.
    """
    theta = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    x = centre[0] + radius * np.cos(theta)
    y = centre[1] + radius * np.sin(theta)
    c2 = (x * x + y * y - arm.L1 ** 2 - arm.L2 ** 2) / (2.0 * arm.L1 * arm.L2)
    if np.any(np.abs(c2) > 1.0):
        i = int(np.argmax(np.abs(c2)))
        raise ConfigError(f"the task circle (centre {tuple(centre)}, radius {radius}) leaves "
                          f"the reach of the arm (L1 = {arm.L1}, L2 = {arm.L2}) at "
                          f"({x[i]:.3f}, {y[i]:.3f}) m")
    q2 = elbow * np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(arm.L2 * np.sin(q2), arm.L1 + arm.L2 * np.cos(q2))
    return np.column_stack([q1, q2])


class CableArm:
    """Kinematics of the cables of a two-link arm: lengths and structure matrix A(q).

    Parameters
    ----------
    arm : TwoLinkArm
        Link lengths L1, L2 are used (the dynamics are not).
    routing : CableRouting or sequence of rows
        The cables.
    """

    def __init__(self, arm: TwoLinkArm,
                 routing: CableRouting | Sequence[Sequence[float]] = DEFAULT_ROUTING) -> None:
        if not isinstance(arm, TwoLinkArm):
            raise TypeError("arm must be a TwoLinkArm")
        self.arm = arm
        self.routing = routing if isinstance(routing, CableRouting) else CableRouting.from_rows(routing)
        self.n = len(self.routing)
        # Flat per-cable data for the scalar kernel.
        self._spec = tuple((c.from_body, c.from_point[0], c.from_point[1],
                            c.to_body, c.to_point[0], c.to_point[1]) for c in self.routing)

    # -- scalar kernel -----------------------------------------------------------

    def structure_rows(self, q1: float,
                       q2: float) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """A(q) as two tuples of plain floats (row 1: joint 1, row 2: joint 2), m.

        Also returns the cable lengths: ``(row1, row2, lengths)``.
        """
        L1 = self.arm.L1
        c1, s1 = math.cos(q1), math.sin(q1)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        ex, ey = L1 * c1, L1 * s1
        row1, row2, lengths = [], [], []
        for a, ax, ay, b, bx, by in self._spec:
            # World positions and their derivatives (d/dq1, d/dq2) of both ends.
            if a == 0:
                pax, pay = ax, ay
                d1ax = d1ay = d2ax = d2ay = 0.0
            else:  # a == 1 (a < b)
                pax, pay = c1 * ax - s1 * ay, s1 * ax + c1 * ay
                d1ax, d1ay, d2ax, d2ay = -pay, pax, 0.0, 0.0
            if b == 1:
                pbx, pby = c1 * bx - s1 * by, s1 * bx + c1 * by
                d1bx, d1by, d2bx, d2by = -pby, pbx, 0.0, 0.0
            else:  # b == 2
                rx, ry = c12 * bx - s12 * by, s12 * bx + c12 * by
                pbx, pby = ex + rx, ey + ry
                d1bx, d1by, d2bx, d2by = -pby, pbx, -ry, rx
            dx, dy = pbx - pax, pby - pay
            length = math.hypot(dx, dy)
            ux, uy = dx / length, dy / length
            row1.append(-(ux * (d1bx - d1ax) + uy * (d1by - d1ay)))
            row2.append(-(ux * (d2bx - d2ax) + uy * (d2by - d2ay)))
            lengths.append(length)
        return tuple(row1), tuple(row2), tuple(lengths)

    # -- array API ---------------------------------------------------------------

    def attachment_points(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """World positions of both ends of every cable, shape (n, 2, 2): [i, end, xy], m."""
        q1, q2 = float(q[0]), float(q[1])
        L1 = self.arm.L1
        elbow = np.array([L1 * math.cos(q1), L1 * math.sin(q1)])

        def world(body, p):
            p = np.asarray(p, float)
            if body == 0:
                return p
            angle = q1 if body == 1 else q1 + q2
            c, s = math.cos(angle), math.sin(angle)
            r = np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
            return r if body == 1 else elbow + r

        return np.array([[world(c.from_body, c.from_point), world(c.to_body, c.to_point)]
                         for c in self.routing])

    def lengths(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Cable lengths l_i(q), m, shape (n,)."""
        pts = self.attachment_points(q)
        return np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1)

    def structure_matrix(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """A(q) = -(dl/dq)^T of eq. 5.1.2, shape (2, n): joint torque per tension, m."""
        row1, row2, _ = self.structure_rows(float(q[0]), float(q[1]))
        return np.array([row1, row2])

    def length_jacobian(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """dl/dq, shape (n, 2), m/rad (cable shortening speed is -dl/dq qd)."""
        return -self.structure_matrix(q).T

    def null_space(self, q: Sequence[float] | np.ndarray) -> np.ndarray:
        """Orthonormal basis N_A of the null space of A(q), shape (n, n - 2)."""
        _, _, vt = np.linalg.svd(self.structure_matrix(q))
        return vt[2:].T

    @staticmethod
    def spanning_gap(A: np.ndarray) -> float:
        """Largest angular gap (rad) between the directions of the nonzero columns of A.

        Below pi exactly when the columns positively span the plane, which for a
        rank-2 A is the existence of a strictly positive null-space vector.
        """
        A = np.asarray(A, float)
        norms = np.hypot(A[0], A[1])
        cols = A[:, norms > 1e-12 * max(norms.max(initial=0.0), 1e-300)]
        if cols.shape[1] == 0:
            return 2.0 * math.pi
        angles = np.sort(np.arctan2(cols[1], cols[0]))
        gaps = np.diff(np.r_[angles, angles[0] + 2.0 * math.pi])
        return float(gaps.max())

    def check_path(self, path: Sequence[Sequence[float]] | np.ndarray,
                   rank_tol: float = 1e-6) -> dict[str, Any]:
        """Rank and positive-null-space check of A(q) over a sequence of configurations.

        Parameters
        ----------
        path : array_like, shape (k, 2)
            Joint configurations, rad.
        rank_tol : float
            Smallest admissible singular value of A, m.

        Returns
        -------
        dict
            ``min_singular_value_m`` and where (``q_min_singular``), ``min_spanning_margin_rad``
            (pi - largest column gap, > 0 when a positive null vector exists) and where
            (``q_min_margin``), ``ok`` (both conditions hold everywhere), and the first
            failing configuration ``q_fail`` with the ``reason`` (``None`` if ok).
        """
        smin, margin = math.inf, math.inf
        q_s = q_m = None
        q_fail = reason = None
        for q in np.asarray(path, float):
            A = self.structure_matrix(q)
            if not np.all(np.isfinite(A)):
                s, m = 0.0, -math.pi
            else:
                s = float(np.linalg.svd(A, compute_uv=False)[-1])
                m = math.pi - self.spanning_gap(A)
            if s < smin:
                smin, q_s = s, q
            if m < margin:
                margin, q_m = m, q
            if q_fail is None and s < rank_tol:
                q_fail, reason = q, f"A(q) loses rank (smallest singular value {s:.3g} m)"
            elif q_fail is None and m <= 0.0:
                q_fail, reason = q, ("A(q) has no strictly positive null-space vector (the "
                                     "cable torque directions lie in a half-plane)")
        return {"min_singular_value_m": smin, "q_min_singular": q_s,
                "min_spanning_margin_rad": margin, "q_min_margin": q_m,
                "ok": q_fail is None, "q_fail": q_fail, "reason": reason}
