"""Frame transformations of wrenches and points (thesis eqs. 3.1.1 and 3.1.34).

A pose ``(rotation, translation)`` of a source frame s in a target frame o is the
rotation matrix ``R = oR_s`` (columns: the axes of s expressed in o) and the position
``t = o p_os`` of the origin of s, expressed in o.  Then

* a point:  ``p_o = R p_s + t``
* a force:  ``f_o = R f_s``
* a moment about the frame origin: ``m_o = R m_s + t x (R f_s)``  (3.1.1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import HfcosimError
from ._checks import InvalidInput, frozen, vec3
from collections.abc import Sequence

__all__ = ["EstimationInputError", "Wrench", "transform_wrench", "transform_point", "compose_poses"]

_ORTHO_TOL = 1e-6


class EstimationInputError(HfcosimError, ValueError):
    """An estimation helper got an unusable input (shape, non-finite value, bad rotation)."""


@dataclass(frozen=True, slots=True, eq=False)
class Wrench:
    """A force and its moment about a frame origin (result of :func:`transform_wrench`).

    Attributes
    ----------
    force : numpy.ndarray of shape (3,) or None
        Force in the target frame, N (read-only); ``None`` when not valid.
    moment : numpy.ndarray of shape (3,) or None
        Moment about the target-frame origin, in the target frame, N m.
    valid : bool
        Whether the transformation could be made.
    reason : str
        Why not; ``""`` when valid.
    """

    force: object
    moment: object
    valid: bool
    reason: str


def _rotation(rotation):
    try:
        rot = np.asarray(rotation)
    except (TypeError, ValueError):
        raise InvalidInput(f"rotation must be a 3x3 matrix, got {rotation!r}") from None
    if rot.shape != (3, 3) or rot.dtype.kind not in "fiu":
        raise InvalidInput(f"rotation must be a real 3x3 matrix, got shape {rot.shape} dtype {rot.dtype}")
    rot = rot.astype(float)
    if not np.isfinite(rot).all():
        raise InvalidInput("rotation must be finite")
    err = float(np.abs(rot.T @ rot - np.eye(3)).max())
    if err > _ORTHO_TOL or np.linalg.det(rot) <= 0.0:
        raise InvalidInput(
            f"rotation must be a proper rotation matrix (R^T R = I within {_ORTHO_TOL:g}, det R = +1); "
            f"max |R^T R - I| = {err:.3g}"
        )
    return rot


def transform_wrench(force: Sequence[float] | np.ndarray, moment: Sequence[float] | np.ndarray,
                     rotation: Sequence[Sequence[float]] | np.ndarray,
                     translation: Sequence[float] | np.ndarray) -> Wrench:
    """Express a wrench in another frame (3.1.1).

    Parameters
    ----------
    force : array_like of shape (3,)
        Force in the source frame s, N.
    moment : array_like of shape (3,)
        Moment about the origin of s, in s, N m.
    rotation : array_like of shape (3, 3)
        Rotation ``oR_s`` from s to the target frame o.
    translation : array_like of shape (3,)
        Origin of s in o, m.

    Returns
    -------
    Wrench
        ``force_o = R f_s`` and ``moment_o = R m_s + t x (R f_s)``; ``valid=False``
        with a reason (never an exception) for non-finite or malformed input.
    """
    try:
        f = np.array(vec3(force, "force"))
        m = np.array(vec3(moment, "moment"))
        t = np.array(vec3(translation, "translation"))
        rot = _rotation(rotation)
    except InvalidInput as exc:
        return Wrench(None, None, False, str(exc))
    fo = rot @ f
    mo = rot @ m + np.cross(t, fo)
    if not (np.isfinite(fo).all() and np.isfinite(mo).all()):
        return Wrench(None, None, False, "numerical overflow: wrench too large for float64")
    fo.flags.writeable = False
    mo.flags.writeable = False
    return Wrench(fo, mo, True, "")


def transform_point(point: Sequence[float] | np.ndarray, rotation: Sequence[Sequence[float]] | np.ndarray,
                    translation: Sequence[float] | np.ndarray) -> np.ndarray:
    """Express a point in another frame: ``p_o = R p_s + t`` (3.1.34).

    Parameters
    ----------
    point : array_like of shape (3,)
        Point in the source frame s, m.
    rotation : array_like of shape (3, 3)
        Rotation ``oR_s``.
    translation : array_like of shape (3,)
        Origin of s in the target frame o, m.

    Returns
    -------
    numpy.ndarray of shape (3,)
        The point in o, m (read-only).

    Raises
    ------
    EstimationInputError
        If an input is not finite, has the wrong shape, or ``rotation`` is not a
        rotation matrix.  (Check ``ContactEstimate.valid`` before transforming.)
    """
    try:
        p = np.array(vec3(point, "point"))
        t = np.array(vec3(translation, "translation"))
        rot = _rotation(rotation)
    except InvalidInput as exc:
        raise EstimationInputError(f"transform_point: {exc}") from None
    return frozen(rot @ p + t)


def compose_poses(rotation_ab: Sequence[Sequence[float]] | np.ndarray,
                  translation_ab: Sequence[float] | np.ndarray,
                  rotation_bc: Sequence[Sequence[float]] | np.ndarray,
                  translation_bc: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compose two poses: frame c in b and frame b in a give frame c in a.

    ``aR_c = aR_b bR_c`` and ``a p_ac = aR_b b p_bc + a p_ab``, as in the chain
    sensor -> elbow -> flexion axis of (3.1.1).

    Parameters
    ----------
    rotation_ab, translation_ab : array_like
        Pose of b in a (3x3 rotation, 3-vector in m).
    rotation_bc, translation_bc : array_like
        Pose of c in b.

    Returns
    -------
    tuple of numpy.ndarray
        ``(aR_c, a p_ac)``.

    Raises
    ------
    EstimationInputError
        On malformed input.
    """
    try:
        r_ab = _rotation(rotation_ab)
        r_bc = _rotation(rotation_bc)
        t_ab = np.array(vec3(translation_ab, "translation_ab"))
        t_bc = np.array(vec3(translation_bc, "translation_bc"))
    except InvalidInput as exc:
        raise EstimationInputError(f"compose_poses: {exc}") from None
    return frozen(r_ab @ r_bc), frozen(r_ab @ t_bc + t_ab)

