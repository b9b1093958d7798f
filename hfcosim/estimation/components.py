"""Co-simulation components around the chapter-3 estimators, and the arms' kinematic model.

* :class:`ArmKinematics`: the robot's own model of an arm (Tables 3.1, 3.2, joint axes of
  ``fmus/DualArmHold/README.md``). It gives the poses of the sensor frame S and of the
  flexion-axis frame H from the measured joint angles.
* :class:`WrenchFilter` (``wrench_filter``): Kalman filter of the six channels of a
  sensor (:mod:`hfcosim.estimation.kalman`), with an offline RTS smoother.
* :class:`ContactEstimator` (``contact_estimator``): one arm's contact point(s) and
  force(s) in the origin frame, from its sensor wrench. Wraps :func:`estimate_contact`
  (one contact) or :func:`estimate_two_contacts` (two contacts).
* :class:`CogEstimator` (``cog_estimator``): the object's centre of gravity from both
  arms' contacts. Wraps :func:`estimate_cog`.

Validity: every estimator has a ``valid`` output port (1 or 0). When an input is
flagged invalid, or the pure function returns ``valid=False`` (force below
``min_force``, no contact, NaN or inf), the numeric outputs **hold the last valid
estimate** (zeros before the first one) and ``valid`` is 0. Nothing raises and nothing
is NaN. ``metrics()`` counts the invalid samples per reason (numbers in the reason
replaced by ``#``) and keeps the first reason verbatim.

Frames: the origin frame O is x forward, y down (gravity), z to the robot's left. Wrenches
are the force the object exerts on the arm and its moment about the sensor origin, in
the sensor frame.
"""

from __future__ import annotations

import math
import re
from collections import Counter

import numpy as np

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError
from ._checks import InvalidInput, nonnegative, positive, unit3, vec3
from .cog import _cog_values, CylinderObject, estimate_cog
from .contact import _contact_values, _two_contact_values, contact_normals, estimate_contact, estimate_two_contacts
from .kalman import MODELS, KalmanBank, design_filter, rts_smooth
from .sensor import WRENCH_PORTS
from collections.abc import Sequence
from typing import Any

__all__ = [
    "THESIS_LINKS",
    "THESIS_POSTURES",
    "SHOULDER_OFFSET_DEG",
    "ArmKinematics",
    "WrenchFilter",
    "ContactEstimator",
    "CogEstimator",
]

#: Table 3.1 link lengths l_OA, l_AB, l_BD, l_DS, l_SE, l_EH, m (the left arm's B P_BD is
#: read as +0.1 m: the mirror image of the right arm).
THESIS_LINKS = (0.2, 0.1, 0.1, 0.11, 0.045, 0.07)
#: Table 3.2 joint angles A, B, D, E, H in degrees, by posture (1: one contact, 2: two).
THESIS_POSTURES = {
    1: {"right": (90.0, -80.0, 0.0, 0.0, 0.0), "left": (90.0, 80.0, 0.0, 0.0, 0.0)},
    2: {"right": (60.0, -80.0, 0.0, 0.0, 90.0), "left": (60.0, 80.0, 0.0, 0.0, -90.0)},
}
#: The mechanical offset of joint B that Table 3.2 does not show, deg.
SHOULDER_OFFSET_DEG = 10.0

_DEG = math.pi / 180.0
_OK, _POSES = 0, 2  # status codes of the compiled step (hfcosim.estimation._kernel.OK, POSES)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _rotation_t(axis, angle):
    """``Rot(axis, angle)^T``: the joint rotation ``pR_c`` (README of DualArmHold)."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == 0:
        return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    if axis == 1:
        return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


class ArmKinematics:
    """Kinematic chain O-A-B-D-S-E-H of one arm (thesis Tables 3.1-3.2).

    Joint axes (child frame, rotation ``pR_c = Rot(axis, theta)^T``): A z, B x (plus the
    mechanical offset of ``shoulder_offset`` degrees, negative on the right arm), D z,
    S z (the fixed sensor mount ``sensor_roll``, which turns S only: E is oriented
    relative to D), E z, H y. Link vectors are
    ``(0, 0, -l)`` on the right arm and ``(0, 0, +l)`` on the left, in the parent frame.
    This is the same model as ``fmus/DualArmHold`` (README there).

    Parameters
    ----------
    side : {"right", "left"}
    links : sequence of 6 floats
        l_OA, l_AB, l_BD, l_DS, l_SE, l_EH, m.
    shoulder_offset : float
        Offset of joint B, deg.
    sensor_roll : float
        Sensor mounting angle about the upper-arm axis, rad.
    """

    FRAMES = ("A", "B", "D", "S", "E", "H")
    _AXES = (2, 0, 2, 2, 2, 1)

    def __init__(self, side: str, links: Sequence[float] = THESIS_LINKS,
                 shoulder_offset: float = SHOULDER_OFFSET_DEG, sensor_roll: float = 0.0) -> None:
        if side not in ("right", "left"):
            raise ConfigError(f"arm side must be 'right' or 'left', got {side!r}")
        links = tuple(float(v) for v in links)
        if len(links) != 6 or not all(math.isfinite(v) and v >= 0 for v in links):
            raise ConfigError(f"links must be 6 lengths >= 0 m, got {links}")
        self.side = side
        self.sign = -1.0 if side == "right" else 1.0
        self.links = links
        self.shoulder_offset = float(shoulder_offset)
        self.sensor_roll = float(sensor_roll)

    def frames(self, q: Sequence[float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Poses of A, B, D, S, E, H in the origin frame.

        Parameters
        ----------
        q : sequence of 5 floats
            Joint angles theta_A, theta_B, theta_D, theta_E, theta_H (encoders), rad.

        Returns
        -------
        dict
            ``{name: (R, p)}``: rotation ``oR_name`` (3x3) and origin ``o p_name`` (m).
        """
        qa, qb, qd, qe, qh = (float(v) for v in q)
        angles = (qa, qb + self.sign * self.shoulder_offset * _DEG, qd, self.sensor_roll, qe, qh)
        rot, pos, out = np.eye(3), np.zeros(3), {}
        for name, axis, angle, length in zip(self.FRAMES, self._AXES, angles, self.links):
            pos = pos + rot @ np.array([0.0, 0.0, self.sign * length])
            if name == "E":  # the sensor mount turns only S: E is oriented relative to D
                rot = out["D"][0]
            rot = rot @ _rotation_t(axis, angle)
            out[name] = (rot, pos)
        return out

    def sensor_in_flexion(self, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Pose ``(hR_s, h p_s)`` of the sensor frame S in the flexion frame H."""
        f = self.frames(q)
        r_os, p_os = f["S"]
        r_oh, p_oh = f["H"]
        return r_oh.T @ r_os, r_oh.T @ (p_os - p_oh)

    def flexion_in_origin(self, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Pose ``(oR_h, o p_h)`` of the flexion frame H in the origin frame."""
        return self.frames(q)["H"]


def _reason_key(reason):
    return _NUMBER.sub("#", reason)


class _Validity:
    """Counts invalid samples by reason for metrics()."""

    def __init__(self):
        self.samples = 0
        self.invalid = 0
        self.reasons = Counter()
        self.first_reason = ""
        self.first_time = None

    def record(self, t, valid, reason):
        self.samples += 1
        if not valid:
            self.invalid += 1
            self.reasons[_reason_key(reason)] += 1
            if self.first_time is None:
                self.first_time, self.first_reason = t, reason

    def metrics(self, name):
        out = {f"{name}.samples": self.samples, f"{name}.invalid_samples": self.invalid}
        if self.invalid:
            out[f"{name}.invalid_reasons"] = dict(self.reasons.most_common())
            out[f"{name}.first_invalid"] = {"t": self.first_time, "reason": self.first_reason}
        return out


#: Implementations of the estimators' per-step path: compiled C (:mod:`._kernel`), or Python.
KERNELS = ("auto", "c", "python")
_KERNEL_FIELD = Field(str, "auto", choices=KERNELS,
                      doc="per-step path: compiled C when it builds (auto), required (c), or Python")


# ------------------------------------------------------------------------------ filter


class WrenchFilter(Component):
    """Kalman filter of the six channels of one F/T sensor (``wrench_filter``).

    Ports
    -----
    inputs : fx, fy, fz, mx, my, mz (N, N m); ``valid`` (sensor validity); ``seq`` (sensor
        sample counter: the filter updates when it changes, and predicts through skipped
        samples).
    outputs : fx, fy, fz, mx, my, mz, the filtered wrench (N, N m); ``valid`` (0 until the first
        valid sample and while the input is invalid).

    The model, the tuning from the sensor noise and the time constant, and the exact
    time-varying gain are described in :mod:`hfcosim.estimation.kalman`. With
    ``smoother = "rts"`` the raw samples are kept and :meth:`smoothed_on_grid` returns
    the RTS-smoothed wrench after the run.

    Metrics
    -------
    ``<name>.updates``, ``.missing_samples`` (invalid inputs or skipped sequence numbers),
    ``.steady_gain`` (per channel), ``.noise_gain`` (predicted output/input noise std),
    ``.steps_to_converge``.
    """

    config_schema = {
        "model": Field(str, "random_walk", choices=MODELS, doc="state model of each channel"),
        "time_constant": Field(float, 0.2, gt=0.0, doc="filter time constant tau, s (bandwidth 1/tau rad/s)"),
        "sigma_force": Field(float, 0.05, ge=0.0, doc="sensor noise std per force axis, N"),
        "sigma_moment": Field(float, 0.0025, ge=0.0, doc="sensor noise std per moment axis, N m"),
        "lsb_force": Field(float, 0.02, ge=0.0, doc="force count step, N (adds lsb^2/12 to the variance)"),
        "lsb_moment": Field(float, 0.001, ge=0.0, doc="moment count step, N m"),
        "sample_rate": Field(float, 1000.0, gt=0.0, doc="sensor sample rate, Hz"),
        "smoother": Field(str, "none", choices=("none", "rts"), doc="offline smoother run after the run"),
        "kernel": _KERNEL_FIELD,
    }
    stateful = False

    def __init__(self, name: str, model: str = "random_walk", time_constant: float = 0.2,
                 sigma_force: float = 0.05, sigma_moment: float = 0.0025,
                 lsb_force: float = 0.02, lsb_moment: float = 0.001, sample_rate: float = 1000.0,
                 smoother: str = "none", kernel: str = "auto") -> None:
        super().__init__(name, WRENCH_PORTS + ("valid", "seq"), WRENCH_PORTS + ("valid",), feedthrough=True)
        var_f = sigma_force ** 2 + lsb_force ** 2 / 12.0
        var_m = sigma_moment ** 2 + lsb_moment ** 2 / 12.0
        try:
            self.design = design_filter(model, 1.0 / sample_rate, [var_f] * 3 + [var_m] * 3, time_constant)
        except ConfigError as exc:
            raise ConfigError(f"component {name!r}: {exc.detail}") from None
        if smoother not in ("none", "rts"):
            raise ConfigError(f"component {name!r}: smoother must be 'none' or 'rts', got {smoother!r}")
        self.smoother = smoother
        self.bank = KalmanBank(self.design)
        self.kernel = _check_kernel(name, kernel)
        self._fast = True
        self._ck = None
        self._reset_log()

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> WrenchFilter:
        keys = ("model", "time_constant", "sigma_force", "sigma_moment", "lsb_force", "lsb_moment",
                "sample_rate", "smoother")
        return cls(name, **{k: cfg[k] for k in keys}, kernel=cfg.get("kernel", "auto"))

    def _reset_log(self):
        self.updates = 0
        self.missing = 0
        self._last_seq = None
        self._samples = []     # (wrench list, valid) of every sample, for the smoother
        self._grid_index = []  # per master step: index of the latest sample (-1: none)

    def setup(self, t0: float, h: float) -> None:
        from ._kernel import FilterKernel
        self.bank.reset()
        self._reset_log()
        self._out = [0.0] * 7
        self.python_steps = 0  # steps the compiled step left to the Python path
        self._ck = _build_kernel(self, lambda lib: FilterKernel(self, lib))
        if self._ck is not None:
            self._ck.push(self)

    def _sync(self):
        """The compiled step's state back into the component and its bank."""
        if self._ck is not None:
            self._ck.pull(self)

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:  # the compiled step: held samples and the precomputed or steady gains
            if ck.fn(*ck.args) != _OK:
                self._handback("output", t, 0.0)
            return
        self._python_output()

    def _handback(self, phase, t, h):
        """A step the compiled step leaves to the Python path (also when the FMU stepper runs it)."""
        ck = self._ck
        self.python_steps += 1
        ck.pull(self)
        self._python_output()
        ck.push(self)

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (``hf_kf_fused``), or None.

        See :func:`hfcosim.estimation._kernel.stepper_kernel`.
        """
        from ._kernel import stepper_kernel
        ck = self._ck
        return stepper_kernel(self, WrenchFilter.output, "kf", ck and ck.sequence.ctypes.data, self._handback)

    def _python_output(self):
        u = self.u.tolist()
        seq = u[7]
        if seq != self._last_seq:
            skipped = 0 if self._last_seq is None else max(0, int(round(seq - self._last_seq)) - 1)
            self._last_seq = seq
            z = u[:6]
            valid = u[6] >= 0.5 and math.isfinite(z[0] + z[1] + z[2] + z[3] + z[4] + z[5])
            bank = self.bank
            for _ in range(skipped if bank.initialised else 0):
                bank.update(None)
            self.missing += skipped + (not valid)
            x = bank.update(z if valid else None)
            self.updates += 1
            self._out = x + [1.0 if (valid and bank.initialised) else 0.0]
            if self.smoother == "rts":
                if skipped:
                    self._samples.extend([(z, False)] * skipped)
                self._samples.append((z, valid))
        if self.smoother == "rts":
            self._grid_index.append(len(self._samples) - 1)
        self.y[:] = self._out

    def smoothed_on_grid(self) -> np.ndarray | None:
        """RTS-smoothed wrench at every master step of the run (``smoother = "rts"``).

        Returns
        -------
        numpy.ndarray, shape (steps, 6), or None
            The smoothed value of the latest sample at each step (NaN rows before the
            first sample); None when the smoother is off or no sample was valid.
        """
        self._sync()
        if self.smoother != "rts" or not any(v for _, v in self._samples):
            return None
        z = np.array([w for w, _ in self._samples], dtype=float)
        valid = np.array([v for _, v in self._samples], dtype=bool)
        smooth = rts_smooth(z, self.design, valid)
        idx = np.array(self._grid_index)
        out = np.full((len(idx), 6), np.nan)
        out[idx >= 0] = smooth[idx[idx >= 0]]
        return out

    def metrics(self) -> dict[str, Any]:
        n = self.name
        self._sync()
        return {
            f"{n}.updates": self.updates,
            f"{n}.missing_samples": self.missing,
            f"{n}.model": self.design.model,
            f"{n}.time_constant_s": self.design.time_constant,
            f"{n}.steady_gain": self.design.steady_gain.tolist(),
            f"{n}.noise_gain": self.design.noise_gain.tolist(),
            f"{n}.steps_to_converge": self.bank.steps_to_converge,
        }


# ------------------------------------------------------------------------------ estimators

_KINEMATIC_FIELDS = {
    "links": Field("vector", list(THESIS_LINKS), length=6, ge=0.0,
                   doc="link lengths l_OA, l_AB, l_BD, l_DS, l_SE, l_EH (Table 3.1), m"),
    "shoulder_offset": Field(float, SHOULDER_OFFSET_DEG, doc="mechanical offset of joint B, deg"),
    "sensor_roll": Field(float, 0.0, doc="sensor mounting angle about the upper arm, rad"),
}

_CONTACT_OUTPUTS = {
    1: ("px", "py", "pz", "fx", "fy", "fz"),
    2: ("pa_x", "pa_y", "pa_z", "fa_x", "fa_y", "fa_z", "pb_x", "pb_y", "pb_z", "fb_x", "fb_y", "fb_z"),
}


def _mat(m):
    return tuple(tuple(float(v) for v in row) for row in m)


def _rot_t(axis, angle):
    """:func:`_rotation_t` as row tuples."""
    c, s = math.cos(angle), math.sin(angle)
    if axis == 0:
        return ((1.0, 0.0, 0.0), (0.0, c, s), (0.0, -s, c))
    if axis == 1:
        return ((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c))
    return ((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0))


def _matmul(a, b):
    return tuple(tuple(a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j] for j in range(3))
                 for i in range(3))


def _chain_floats(kin, q):
    """Poses of S and H in O, ``ArmKinematics.frames`` in plain floats: ((oR_s, o p_s), (oR_h, o p_h))."""
    qa, qb, qd, qe, qh = (float(v) for v in q)
    angles = (qa, qb + kin.sign * kin.shoulder_offset * _DEG, qd, kin.sensor_roll, qe, qh)
    rot = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    pos = (0.0, 0.0, 0.0)
    out = {}
    for name, axis, angle, length in zip(kin.FRAMES, kin._AXES, angles, kin.links):
        z = kin.sign * length  # rot @ (0, 0, z)
        pos = (pos[0] + (rot[0][0] * 0.0 + rot[0][1] * 0.0 + rot[0][2] * z),
               pos[1] + (rot[1][0] * 0.0 + rot[1][1] * 0.0 + rot[1][2] * z),
               pos[2] + (rot[2][0] * 0.0 + rot[2][1] * 0.0 + rot[2][2] * z))
        if name == "E":  # the sensor mount turns only S: E is oriented relative to D
            rot = out["D"][0]
        rot = _matmul(rot, _rot_t(axis, angle))
        out[name] = (rot, pos)
    return out["S"], out["H"]


def _mv(m, v):
    return (m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2])


#: Arm poses by (side, links, shoulder offset, sensor roll, joint angles), shared by the estimators of
#: one arm (the noise-free, raw and filtered paths read the same joint angles): the same inputs give
#: the same numbers, so one evaluation of the chain serves them all.
_POSE_CACHE = {}
#: ``axial_tol`` of the contact estimates (their default).
_AXIAL_TOL = 1e-9


def _check_kernel(name, kernel):
    if kernel not in KERNELS:
        raise ConfigError(f"component {name!r}: kernel must be one of {', '.join(KERNELS)}, got {kernel!r}")
    return kernel


def _build_kernel(component, make):
    """The compiled step of ``component`` (``make(lib)``), or None for the Python path."""
    if component.kernel == "python" or not component._fast:
        kernel = None
    else:
        from ._kernel import load
        lib = load()
        kernel = None if lib is None else make(lib)
        if kernel is not None and not kernel.usable:
            kernel = None
    if kernel is None and component.kernel == "c":
        raise ConfigError(f"component {component.name!r}: kernel = \"c\" but the compiled chapter-3 kernel is not "
                          "available (no C compiler, or inputs the kernel does not take); allowed: \"auto\" or "
                          "\"python\"", key=f"components.{component.name}.kernel")
    return kernel


def _count_fused(estimator):
    """Count the valid estimates the FMU stepper's kernel made since the last count (as ``output`` counts them)."""
    ck = estimator._ck
    fused = None if ck is None else ck.fused
    if fused is not None and fused.ok:
        estimator._validity.samples += fused.ok
        estimator.kernel_steps += fused.ok
        estimator._held_in_y = True  # the kernel wrote the last valid estimate into y
        fused.ok = 0


def _fast_contact_inputs(radius, object_radius, min_force, normals):
    """Whether the fixed inputs pass the estimators' checks (then the per-step path skips them) and the
    unit normals as the checks return them."""
    try:
        positive(radius, "radius")
        positive(object_radius, "object_radius")
        nonnegative(min_force, "min_force")
        units = None if normals is None else (unit3(normals[0], "normal_a"), unit3(normals[1], "normal_b"))
    except InvalidInput:
        return False, None
    return True, units


class ContactEstimator(Component):
    """Contact point(s) and force(s) of one arm from its sensor wrench (``contact_estimator``).

    The sensor wrench is moved to the flexion frame H (3.1.1, with the arm's measured
    joint angles and :class:`ArmKinematics`). It is solved there for one contact on the
    forearm cylinder (:func:`estimate_contact`, 3.1.5-3.1.27) or for two contacts
    (:func:`estimate_two_contacts`, 3.1.28-3.1.33: B on the forearm, A on the same
    cross-section of the object). The result is expressed in the origin frame (3.1.34).

    For two contacts, the normals I_OA, I_OB come from the contact angles of Fig. 3.6.
    They are measured from ``reference``, on opposite sides
    (:func:`contact_normals`), in the arm posture ``nominal_angles``, and are kept
    fixed in H: they turn with the arm (lifting) as the real contact normals do, as long
    as the elbow angle stays at its nominal value.

    Ports
    -----
    inputs : fx, fy, fz, mx, my, mz (sensor wrench, N and N m); ``valid``; qA, qB, qD, qE, qH
        (measured joint angles, rad).
    outputs : one contact: px, py, pz (point, m), fx, fy, fz (force on the arm, N); two
        contacts: pa_*, fa_*, pb_*, fb_*; all in the origin frame; ``valid``;
        ``residual`` (moment residual of the fit, N m).

    Metrics
    -------
    ``<name>.samples``, ``.invalid_samples``, ``.invalid_reasons``, ``.first_invalid``.
    """

    config_schema = {
        "arm": Field(str, choices=("right", "left"), doc="which arm"),
        "contacts": Field(int, 1, choices=(1, 2), doc="contacts on this arm"),
        "arm_radius": Field(float, 0.05, gt=0.0, doc="radius r of the arm cylinder, m"),
        "object_radius": Field(float, 0.0825, gt=0.0, doc="radius R of the object (two contacts), m"),
        "theta_a": Field(float, 30.0, doc="angle of contact A from the reference (Fig. 3.6 theta1), deg"),
        "theta_b": Field(float, 60.0, doc="angle of contact B from the reference, other side (theta2), deg"),
        "reference": Field("vector", [0.0, 1.0, 0.0], length=3,
                           doc="direction the contact angles are measured from, origin frame (down)"),
        "object_axis": Field("vector", [0.0, 0.0, 1.0], length=3, doc="object axis, origin frame"),
        "nominal_angles": Field("vector", [], doc="joint angles A, B, D, E, H (deg) in which theta_a/b hold; "
                                              "default: Table 3.2 posture (2) of this arm"),
        "min_force": Field(float, 0.5, ge=0.0, doc="forces at or below this are no contact, N"),
        "kernel": _KERNEL_FIELD,
        **_KINEMATIC_FIELDS,
    }
    stateful = False

    def __init__(self, name: str, arm: str, contacts: int = 1, arm_radius: float = 0.05,
                 object_radius: float = 0.0825, theta_a: float = 30.0, theta_b: float = 60.0,
                 reference: Sequence[float] = (0.0, 1.0, 0.0),
                 object_axis: Sequence[float] = (0.0, 0.0, 1.0),
                 nominal_angles: Sequence[float] | None = None, min_force: float = 0.5,
                 links: Sequence[float] = THESIS_LINKS, shoulder_offset: float = SHOULDER_OFFSET_DEG,
                 sensor_roll: float = 0.0, kernel: str = "auto") -> None:
        if contacts not in (1, 2):
            raise ConfigError(f"component {name!r}: contacts must be 1 or 2, got {contacts!r}")
        outputs = _CONTACT_OUTPUTS[contacts] + ("valid", "residual")
        super().__init__(name, WRENCH_PORTS + ("valid", "qA", "qB", "qD", "qE", "qH"), outputs,
                         feedthrough=True)
        self.kinematics = ArmKinematics(arm, links, shoulder_offset, sensor_roll)
        self.arm = arm
        self.contacts = contacts
        self.radius = float(arm_radius)
        self.object_radius = float(object_radius)
        self.min_force = float(min_force)
        self.normals = None
        if contacts == 2:
            nominal = THESIS_POSTURES[2][arm] if not nominal_angles else tuple(nominal_angles)
            if len(nominal) != 5:
                raise ConfigError(f"component {name!r}: nominal_angles needs 5 angles (A, B, D, E, H), "
                                  f"got {list(nominal)}")
            r_oh, _ = self.kinematics.flexion_in_origin([a * _DEG for a in nominal])
            ref_h = r_oh.T @ np.asarray(reference, float)
            axis_h = r_oh.T @ np.asarray(object_axis, float)
            try:
                na, nb = contact_normals(theta_a * _DEG, theta_b * _DEG, ref_h, axis_h)
            except Exception as exc:  # EstimationInputError: e.g. reference parallel to the axis
                raise ConfigError(f"component {name!r}: {exc}") from None
            self.normals = (tuple(na.tolist()), tuple(nb.tolist()))
        self._fast, self._units = _fast_contact_inputs(self.radius, self.object_radius, self.min_force, self.normals)
        self.kernel = _check_kernel(name, kernel)
        self._ck = None
        self._held_in_y = False
        self._q = None
        self._validity = _Validity()
        self._held = [0.0] * (len(outputs) - 2)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> ContactEstimator:
        keys = ("arm", "contacts", "arm_radius", "object_radius", "theta_a", "theta_b", "reference",
                "object_axis", "nominal_angles", "min_force", "links", "shoulder_offset", "sensor_roll")
        return cls(name, **{k: cfg[k] for k in keys}, kernel=cfg.get("kernel", "auto"))

    def setup(self, t0: float, h: float) -> None:
        from ._kernel import ContactKernel
        self._validity = _Validity()
        self._held = [0.0] * (len(self.outputs) - 2)
        self._q = None
        self._held_in_y = False
        self.kernel_steps = 0  # outputs computed by the compiled step
        self._ck = _build_kernel(self, lambda lib: ContactKernel(self, lib, _AXIAL_TOL))

    def _poses(self, q):
        if q != self._q:
            k = self.kinematics
            key = (k.side, k.links, k.shoulder_offset, k.sensor_roll, q)
            poses = _POSE_CACHE.get(key)
            if poses is None:  # sensor_in_flexion and flexion_in_origin from one evaluation of the chain
                (r_os, p_os), (r_oh, p_oh) = _chain_floats(k, q)
                r_ho = tuple(zip(*r_oh))  # oR_h^T
                d = (p_os[0] - p_oh[0], p_os[1] - p_oh[1], p_os[2] - p_oh[2])
                r_hs = tuple(tuple(r_ho[i][0] * r_os[0][j] + r_ho[i][1] * r_os[1][j] + r_ho[i][2] * r_os[2][j]
                                   for j in range(3)) for i in range(3))
                poses = (r_hs, _mv(r_ho, d), r_oh, p_oh)
                poses += ((*q, 1.0, *poses[0][0], *poses[0][1], *poses[0][2], *poses[1], *r_oh[0], *r_oh[1],
                           *r_oh[2], *p_oh),)  # the kernel's pose parameters, C_Q ... C_P_OH
                if len(_POSE_CACHE) >= 64:
                    _POSE_CACHE.clear()
                _POSE_CACHE[key] = poses
            self._poses_cache = poses
            self._q = q
        return self._poses_cache[:4]

    def estimate(self, wrench: Sequence[float],
                 q: Sequence[float]) -> tuple[bool, str, list[float] | None, float]:
        """One estimate (no state is changed).

        Parameters
        ----------
        wrench : sequence of 6 floats
            Sensor-frame force (N) and moment (N m).
        q : sequence of 5 floats
            Joint angles, rad.

        Returns
        -------
        (valid, reason, values, residual)
            ``values``: the numeric outputs in port order (origin frame), or None.
        """
        q = tuple(q)
        if not math.isfinite(q[0] + q[1] + q[2] + q[3] + q[4]):  # NaN and inf propagate through the sum
            return False, f"joint angles not finite: {list(q)}", None, 0.0
        r_hs, p_hs, r_oh, p_oh = self._poses(q)
        f_s, m_s = wrench[:3], wrench[3:6]
        f_h = _mv(r_hs, f_s)
        m_h = _mv(r_hs, m_s)
        m_h = (m_h[0] + p_hs[1] * f_h[2] - p_hs[2] * f_h[1],
               m_h[1] + p_hs[2] * f_h[0] - p_hs[0] * f_h[2],
               m_h[2] + p_hs[0] * f_h[1] - p_hs[1] * f_h[0])
        fast = self._fast and math.isfinite(f_h[0] + f_h[1] + f_h[2] + m_h[0] + m_h[1] + m_h[2])
        if self.contacts == 1:
            if fast:
                reason, point, _, residual, _ = _contact_values(*f_h, *m_h, self.radius, self.min_force,
                                                                _AXIAL_TOL)
            else:  # the public function names the bad input
                est = estimate_contact(f_h, m_h, self.radius, min_force=self.min_force)
                reason, point, residual = est.reason, est.valid and est.point.tolist(), est.residual
            if reason:
                return False, reason, None, 0.0
            p = _mv(r_oh, point)
            f = _mv(r_oh, f_h)
            values = [p[0] + p_oh[0], p[1] + p_oh[1], p[2] + p_oh[2], *f]
            return True, "", values, residual
        if fast:
            reason, found = _two_contact_values(f_h, m_h, self.radius, self.object_radius, self._units[0],
                                                self._units[1], self.min_force, _AXIAL_TOL)
        else:
            est = estimate_two_contacts(f_h, m_h, self.radius, normal_a=self.normals[0], normal_b=self.normals[1],
                                        object_radius=self.object_radius, min_force=self.min_force)
            reason = est.reason
            found = est.valid and (est.point_a.tolist(), est.point_b.tolist(), est.force_a.tolist(),
                                   est.force_b.tolist(), est.case, est.residual, est.force_residual)
        if reason:
            return False, reason, None, 0.0
        p_a, p_b, force_a, force_b, _, residual, _ = found
        pa = _mv(r_oh, p_a)
        pb = _mv(r_oh, p_b)
        return True, "", [pa[0] + p_oh[0], pa[1] + p_oh[1], pa[2] + p_oh[2], *_mv(r_oh, force_a),
                          pb[0] + p_oh[0], pb[1] + p_oh[1], pb[2] + p_oh[2], *_mv(r_oh, force_b)], residual

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:  # the compiled step: valid estimates only, else the Python path below
            rc = ck.fn(*ck.args)
            if rc == _POSES:  # the chain of the new joint angles, compiled (the numbers of _poses)
                ck.poses(*ck.pose_args)
                rc = ck.fn(*ck.args)
            if rc == _OK:
                self._validity.samples += 1
                self._held_in_y = True
                self.kernel_steps += 1
                return
        self._python_output(t)

    def _python_output(self, t):
        if self._held_in_y:  # the last valid estimate, written by the kernel
            self._held = self.y[:len(self._held)].tolist()
            self._held_in_y = False
        u = self.u.tolist()
        if u[6] < 0.5:
            valid, reason, values, residual = False, "input not valid (sensor or filter)", None, 0.0
        else:
            valid, reason, values, residual = self.estimate(u[:6], u[7:12])
        self._validity.record(t, valid, reason)
        if valid:
            self._held = values
        self.y[:] = self._held + [1.0 if valid else 0.0, residual]

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (``hf_contact_fused``), or None.

        See :func:`hfcosim.estimation._kernel.stepper_kernel`.
        """
        from ._kernel import stepper_kernel
        ck = self._ck
        return stepper_kernel(self, ContactEstimator.output, "contact", ck and ck.kinematics.ctypes.data,
                              self._handback)

    def _handback(self, phase, t, h):
        _count_fused(self)
        self._python_output(t)

    def metrics(self) -> dict[str, Any]:
        _count_fused(self)
        return self._validity.metrics(self.name)


#: ``min_separation`` of the CoG estimate (its default), m.
_MIN_SEPARATION = 1e-6


def _estimate_groups(contacts):
    return ("a", "b") if contacts == 2 else ("",)


class CogEstimator(Component):
    """Centre of gravity of the held cylinder from both arms' contacts (``cog_estimator``).

    Wraps :func:`estimate_cog` (3.1.34-3.1.36). The inputs are the outputs of the two
    arms' :class:`ContactEstimator` components, in the origin frame.

    Ports
    -----
    inputs : one contact per arm: r_px, r_py, r_pz, r_fx, r_fy, r_fz, r_valid and the same
        with ``l_`` (left); two contacts: r_pa_*, r_fa_*, r_pb_*, r_fb_*, r_valid, l_...
    outputs : cog_x, cog_y, cog_z (mean of the right and left estimates, m); right_x/y/z
        and left_x/y/z (thesis RPg, LPg); for two contacts also ra_*, rb_*, la_*, lb_*
        (RAPg, RBPg, LAPg, LBPg: from each contact's own axis point); lever_right,
        lever_left (L_R, L_L, m); load_right, load_left (N); moment_residual (N m);
        force_residual (N); valid.

    Metrics
    -------
    ``<name>.samples``, ``.invalid_samples``, ``.invalid_reasons``, ``.first_invalid``.
    """

    config_schema = {
        "contacts": Field(int, 1, choices=(1, 2), doc="contacts per arm"),
        "object_radius": Field(float, 0.0825, gt=0.0, doc="R, m"),
        "object_mass": Field(float, 3.8, ge=0.0, doc="M, kg (for the force residual; 0: not known)"),
        "object_length": Field(float, 1.0, ge=0.0, doc="L, m (0: not known)"),
        "contact_distance": Field(float, 0.6, ge=0.0,
                                  doc="known L_RL, m (Table 3.1 arms: 0.6; thesis text: 0.597); 0: measured"),
        "gravity": Field("vector", [0.0, 9.8, 0.0], length=3, doc="gravity in the origin frame, m/s^2"),
        "min_force": Field(float, 0.5, ge=0.0, doc="contact and arm forces must exceed this, N"),
        "kernel": _KERNEL_FIELD,
    }
    stateful = False

    def __init__(self, name: str, contacts: int = 1, object_radius: float = 0.0825,
                 object_mass: float = 3.8, object_length: float = 1.0, contact_distance: float = 0.6,
                 gravity: Sequence[float] = (0.0, 9.8, 0.0), min_force: float = 0.5,
                 kernel: str = "auto") -> None:
        if contacts not in (1, 2):
            raise ConfigError(f"component {name!r}: contacts must be 1 or 2, got {contacts!r}")
        inputs = []
        for side in ("r", "l"):
            for g in _estimate_groups(contacts):
                inputs += [f"{side}_p{g}_{c}" if g else f"{side}_p{c}" for c in "xyz"]
                inputs += [f"{side}_f{g}_{c}" if g else f"{side}_f{c}" for c in "xyz"]
            inputs.append(f"{side}_valid")
        outputs = [f"{w}_{c}" for w in ("cog", "right", "left") for c in "xyz"]
        if contacts == 2:
            outputs += [f"{w}_{c}" for w in ("ra", "rb", "la", "lb") for c in "xyz"]
        outputs += ["lever_right", "lever_left", "load_right", "load_left", "moment_residual",
                    "force_residual", "valid"]
        super().__init__(name, inputs, outputs, feedthrough=True)
        try:
            self.cylinder = CylinderObject(object_radius, object_mass or None, object_length or None,
                                           contact_distance or None)
        except Exception as exc:  # EstimationInputError
            raise ConfigError(f"component {name!r}: {exc}") from None
        self.contacts = contacts
        self.gravity = tuple(float(v) for v in gravity)
        self.min_force = float(min_force)
        self._per_arm = 6 * contacts + 1
        try:  # the checks estimate_cog makes on every call, made once for the per-step path
            vec3(self.gravity, "gravity")
            nonnegative(self.min_force, "min_force")
            self._fast = True
        except InvalidInput:
            self._fast = False
        self.kernel = _check_kernel(name, kernel)
        self._ck = None
        self._held_in_y = False
        self._validity = _Validity()
        self._held = [0.0] * (len(outputs) - 1)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> CogEstimator:
        keys = ("contacts", "object_radius", "object_mass", "object_length", "contact_distance", "gravity",
                "min_force")
        return cls(name, **{k: cfg[k] for k in keys}, kernel=cfg.get("kernel", "auto"))

    def setup(self, t0: float, h: float) -> None:
        from ._kernel import CogKernel
        self._validity = _Validity()
        self._held = [0.0] * (len(self.outputs) - 1)
        self._held_in_y = False
        self.kernel_steps = 0  # outputs computed by the compiled step
        self._ck = _build_kernel(self, lambda lib: CogKernel(self, lib, _MIN_SEPARATION))

    @staticmethod
    def _split(values, contacts):
        points = [values[6 * j:6 * j + 3] for j in range(contacts)]
        forces = [values[6 * j + 3:6 * j + 6] for j in range(contacts)]
        return points, forces

    def estimate(self, right: Sequence[float], left: Sequence[float]) -> tuple[bool, str, list[float] | None]:
        """One estimate from each arm's contact values (ContactEstimator port order).

        Returns
        -------
        (valid, reason, values)
            ``values``: the numeric outputs in port order, or None.
        """
        k = self.contacts
        if self._fast and len(right) == len(left) == 6 * k and math.isfinite(sum(right) + sum(left)):
            pr = [tuple(right[6 * j:6 * j + 3]) for j in range(k)]
            fr = [tuple(right[6 * j + 3:6 * j + 6]) for j in range(k)]
            pl = [tuple(left[6 * j:6 * j + 3]) for j in range(k)]
            fl = [tuple(left[6 * j + 3:6 * j + 6]) for j in range(k)]
            reason, found = _cog_values(pr, fr, pl, fl, self.cylinder, self.gravity, self.min_force, _MIN_SEPARATION)
            if reason:
                return False, reason, None
            cog, by_r, by_l, per_r, per_l, _, lever_r, lever_l, w_r, w_l, _, mres, fres = found
            values = [*cog, *by_r, *by_l]
            if k == 2:
                for c in per_r + per_l:
                    values += c
        else:  # the public function names the bad input
            pr, fr = self._split(right, k)
            pl, fl = self._split(left, k)
            est = estimate_cog(pr, fr, pl, fl, self.cylinder, gravity=self.gravity, min_force=self.min_force)
            if not est.valid:
                return False, est.reason, None
            values = est.point.tolist() + est.by_right.tolist() + est.by_left.tolist()
            if k == 2:
                values += est.by_contact_right.ravel().tolist() + est.by_contact_left.ravel().tolist()
            lever_r, lever_l, w_r, w_l = est.lever_right, est.lever_left, est.load_right, est.load_left
            mres, fres = est.moment_residual, est.force_residual
        values += [lever_r, lever_l, w_r, w_l, mres, fres if fres is not None else 0.0]
        return True, "", values

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:  # the compiled step: valid estimates only, else the Python path below
            if ck.fn(*ck.args) == _OK:
                self._validity.samples += 1
                self._held_in_y = True
                self.kernel_steps += 1
                return
        self._python_output(t)

    def _python_output(self, t):
        if self._held_in_y:  # the last valid estimate, written by the kernel
            self._held = self.y[:len(self._held)].tolist()
            self._held_in_y = False
        u = self.u.tolist()
        n = self._per_arm
        right, left = u[:n - 1], u[n:2 * n - 1]
        if u[n - 1] < 0.5 or u[2 * n - 1] < 0.5:
            side = "right" if u[n - 1] < 0.5 else "left"
            valid, reason, values = False, f"{side} arm contact estimate not valid", None
        else:
            valid, reason, values = self.estimate(right, left)
        self._validity.record(t, valid, reason)
        if valid:
            self._held = values
        self.y[:] = self._held + [1.0 if valid else 0.0]

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (``hf_cog_fused``), or None.

        See :func:`hfcosim.estimation._kernel.stepper_kernel`.
        """
        from ._kernel import stepper_kernel
        return stepper_kernel(self, CogEstimator.output, "cog", None, self._handback)

    def _handback(self, phase, t, h):
        _count_fused(self)
        self._python_output(t)

    def metrics(self) -> dict[str, Any]:
        _count_fused(self)
        return self._validity.metrics(self.name)
