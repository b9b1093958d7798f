"""Passive impedance control, PIC (thesis section 4.2, after Kishi).

The model-based impedance law (4.1.15, with ``Jdot qd`` and gravity; see
:mod:`hfcosim.control.impedance`)::

    tau = M_hat J^-1 { Md^-1 (-Dd x_dot - Kd (x - xd) + fe) - Jdot qd } + C_hat qd + g_hat - J^T fe

drives the end effector towards the impedance centre ``xd``.  A moving centre can feed
energy to the environment (4.1.18); PIC bounds it by slowing the centre down.  The
centre runs along a designed path ``p(tau)`` whose tangent velocity is ``V = dp/dtau``;
the controller advances the path's own clock ``tau`` at the rate ``alpha``, so that
(4.2.1) ``xd_dot = alpha V``.  It integrates the storage (4.2.4)::

    S_dot = x_dot^T Dd x_dot + xd_dot^T Kd (x - xd),   S(t0) = S0 > 0

and picks ``alpha`` so that (4.2.5) ``S_dot >= -gamma_S S``, hence ``S > 0`` and
(4.2.8) ``int x_dot^T fe dt = E + S - (E0 + S0) > -(E0 + S0)``: passive.

The alpha rule (4.2.6 is garbled in the text; derivation in docs/passivity.md).  With
``z = V^T Kd (x - xd)`` (4.2.3) and ``w = gamma_S S + x_dot^T Dd x_dot >= 0`` the
condition reads ``alpha z >= -w``:

* ``z >= 0``: any ``alpha >= 0`` satisfies it; ``alpha = 1`` (the nominal schedule);
* ``z < 0``: ``alpha`` is bounded above, ``alpha <= w / (-z)``.

With ``r = max(0, -z) / w`` the rules are ``clip``: ``alpha = min(1, 1/r)`` (continuous,
kinked) and ``smooth`` (default): ``alpha = (1 + r^p)^(-1/p)``, which is 1 wherever
``z >= 0``, never exceeds ``min(1, 1/r)`` and is ``C^(p-1)`` in ``z`` (p = alpha_sharpness).
The controller integrates ``S`` and ``tau`` with the sampled values held over the
step (``S_{k+1} = S_k + h S_dot_k``) and applies the rule with
``gamma_h = (1 - exp(-gamma_S h)) / h`` in place of ``gamma_S`` (``gamma_h -> gamma_S``
as ``h -> 0``), so that ``S_{k+1} >= exp(-gamma_S h) S_k > 0`` holds exactly in discrete
time for every ``gamma_S >= 0`` and step ``h``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError, SimulationError
from ..models.twolink import ArmTerms
from ._arm_kernel import KERNEL_FIELD, PIC, CompiledStep, set_arm
from .common import MODEL_FIELDS, diagonal_gain, impedance_torque, model_from_config
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..models import TwoLinkArm

__all__ = ["CentrePath", "alpha_rule", "PassiveImpedanceController", "PIC_FIELDS", "PICStep"]


class PICStep(NamedTuple):
    """Front end of one PIC step (:meth:`PassiveImpedanceController._compute`).

    Its fields, in order, are the arguments of :meth:`PassiveImpedanceController.torque`:
    ``q1, q2`` (rad) and ``qd1, qd2`` (rad/s) the measured joint state; ``fx, fy`` (N) the
    measured external force on the end effector, world frame; ``terms`` the controller
    model's :class:`~hfcosim.models.ArmTerms` there; ``vx, vy`` (m/s) the end-effector
    velocity ``J qd``; ``xc, yc`` (m) the impedance centre ``xd``; ``ex, ey`` (N)
    ``Kd (x - xd)``.
    """

    q1: float
    q2: float
    qd1: float
    qd2: float
    fx: float
    fy: float
    terms: ArmTerms
    vx: float
    vy: float
    xc: float
    yc: float
    ex: float
    ey: float


_new_step = tuple.__new__


class CentrePath:
    """Straight impedance-centre path with a smooth profile in its own clock ``tau``.

    ``p(tau) = start + s (end - start)``, ``s = (1 - cos(pi u)) / 2``,
    ``u = clip((tau - t_start) / duration, 0, 1)``: zero velocity at both ends.
    ``start`` may be ``None`` until :meth:`set_start` (the controller uses the measured
    initial end-effector position, so that ``E0 = 0``).
    """

    def __init__(self, start: Sequence[float] | None, end: Sequence[float], t_start: float,
                 duration: float) -> None:
        self.start = None if start is None else (float(start[0]), float(start[1]))
        self.end = (float(end[0]), float(end[1]))
        self.t_start = float(t_start)
        self.duration = float(duration)

    def set_start(self, x: float, y: float) -> None:
        self.start = (float(x), float(y))

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration

    def at(self, tau: float) -> tuple[float, float, float, float]:
        """``(x, y, Vx, Vy)``: position (m) and tangent velocity ``dp/dtau`` (m/s)."""
        (x0, y0), (x1, y1) = self.start, self.end
        u = (tau - self.t_start) / self.duration
        if u <= 0.0:
            return x0, y0, 0.0, 0.0
        if u >= 1.0:
            return x1, y1, 0.0, 0.0
        s = 0.5 * (1.0 - math.cos(math.pi * u))
        ds = 0.5 * math.pi * math.sin(math.pi * u) / self.duration
        return x0 + s * (x1 - x0), y0 + s * (y1 - y0), ds * (x1 - x0), ds * (y1 - y0)


def alpha_rule(z: float, w: float, rule: str = "smooth", sharpness: float = 4.0) -> float:
    """Scaling ``alpha`` of the centre velocity that keeps ``alpha z >= -w`` (see module doc).

    Parameters
    ----------
    z : float
        ``V^T Kd (x - xd)``, W.
    w : float
        ``gamma_S S + x_dot^T Dd x_dot``, W (>= 0).
    rule : {"smooth", "clip"}
    sharpness : float
        Exponent ``p > 1`` of the smooth rule.
    """
    if z >= 0.0:
        return 1.0
    if w <= 0.0:
        return 0.0
    r = -z / w
    if rule == "clip":
        return 1.0 if r <= 1.0 else 1.0 / r
    return (1.0 + r ** sharpness) ** (-1.0 / sharpness)


#: Config keys shared by PIC, RPIC and PRIC.
PIC_FIELDS = {
    "Md": diagonal_gain("target inertia Md, kg"),
    "Dd": diagonal_gain("target damping Dd, N s/m"),
    "Kd": diagonal_gain("target stiffness Kd, N/m"),
    "centre_start": Field("vector", None, length=2, doc="start of the impedance-centre path, m "
                          "(default: the measured initial end-effector position, E0 = 0)"),
    "centre_end": Field("vector", length=2, doc="end of the impedance-centre path, m"),
    "t_start": Field(float, 0.0, ge=0.0, doc="path clock at which the centre starts moving, s"),
    "duration": Field(float, 1.0, gt=0.0, doc="nominal duration of the centre motion, s"),
    "S0": Field(float, gt=0.0, doc="initial storage S0 of eq. 4.2.4, J (> 0 keeps S > 0)"),
    "gamma_S": Field(float, 1.0, ge=0.0, doc="decay bound gamma of eq. 4.2.5, 1/s (>= 0: "
                     "S_dot >= -gamma_S S keeps S > 0)"),
    "alpha_rule": Field(str, "smooth", choices=("smooth", "clip"),
                        doc="how alpha meets its bound, see hfcosim.control.pic"),
    "alpha_sharpness": Field(float, 4.0, gt=1.0, doc="exponent p of the smooth alpha rule"),
    **MODEL_FIELDS,
    "kernel": KERNEL_FIELD,
}


class PassiveImpedanceController(CompiledStep, Component):
    """PIC: model-based impedance control with a passivity-preserving moving centre.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state; fx, fy (N) measured
        force of the environment on the end effector, world frame.
    outputs : tau1, tau2 (N m) joint torques; xc, yc (m) impedance centre ``xd``;
        alpha (1) the centre-speed scaling; S (J) the storage of eq. 4.2.4.

    Parameters
    ----------
    name : str
    model : TwoLinkArm
        The controller's own model of the arm (with the model errors of thesis 4.5).
    Md, Dd, Kd : tuple of 2 floats
        Diagonals of the target inertia (kg), damping (N s/m), stiffness (N/m).
    path : CentrePath
    S0 : float
        Initial storage, J.
    gamma_S : float
        Decay bound of eq. 4.2.5, 1/s.
    alpha_rule : {"smooth", "clip"}
    alpha_sharpness : float
    kernel : {"auto", "c", "python"}
        Step in compiled C (:mod:`hfcosim.control._arm_kernel`, same values; parameters
        read at setup, state copied back for the metrics) or in Python.

    Metrics
    -------
    alpha_min, S_min_J, S_final_J, centre_lag_s (nominal minus actual path clock at
    the end of the run, s).
    """

    config_schema = PIC_FIELDS
    #: Output ports added by subclasses after the common ones.
    extra_outputs = ()
    _c_struct = PIC
    #: ``variant`` of the C step (0 PIC, 1 RPIC, 2 PRIC).
    _c_variant = 0

    def __init__(self, name: str, model: TwoLinkArm, Md: Sequence[float], Dd: Sequence[float],
                 Kd: Sequence[float], path: CentrePath, S0: float, gamma_S: float = 1.0,
                 alpha_rule: str = "smooth", alpha_sharpness: float = 4.0,
                 file: str | None = None, kernel: str = "auto") -> None:
        outputs = ["tau1", "tau2", "xc", "yc", "alpha", "S", *self.extra_outputs]
        joint = ["q1", "q2", "qd1", "qd2"]
        inputs = joint + ["fx", "fy"]
        feedthrough = {"tau1": inputs, "tau2": inputs, "alpha": joint}
        feedthrough.update({o: inputs for o in self.extra_outputs})
        super().__init__(name, inputs, outputs, feedthrough)
        self.model = model
        self.Md, self.Dd, self.Kd = Md, Dd, Kd
        self.path = path
        self.S0 = float(S0)
        self.gamma_S = float(gamma_S)
        self.alpha_rule = alpha_rule
        self.alpha_sharpness = float(alpha_sharpness)
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        model_from_config(cfg, f"components.{name}", file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> PassiveImpedanceController:
        where = f"components.{name}"
        gains = [tuple(float(v) for v in cfg[k]) for k in ("Md", "Dd", "Kd")]
        path = CentrePath(cfg.get("centre_start"), cfg["centre_end"], cfg["t_start"],
                          cfg["duration"])
        return cls(name, model_from_config(cfg, where, context.file), *gains, path=path,
                   S0=cfg["S0"], gamma_S=cfg["gamma_S"], alpha_rule=cfg["alpha_rule"],
                   alpha_sharpness=cfg["alpha_sharpness"], file=context.file,
                   kernel=cfg.get("kernel", "auto"), **cls._extra_from_config(name, cfg, context))

    @classmethod
    def _extra_from_config(cls, name, cfg, context):
        return {}

    def _config_error(self, message, key):
        return ConfigError(message, file=self._file, key=f"components.{self.name}.{key}")

    # -- life cycle ----------------------------------------------------------------

    def setup(self, t0: float, h: float) -> None:
        if not self.S0 > 0.0:
            raise self._config_error(f"S0 = {self.S0} cannot keep S > 0: give S0 > 0 (J)", "S0")
        if not self.gamma_S >= 0.0:
            raise self._config_error(f"gamma_S = {self.gamma_S} 1/s lets S decrease without "
                                     f"bound: give gamma_S >= 0", "gamma_S")
        self.h = h
        # discrete decay bound: S_{k+1} = S_k + h S_dot_k >= exp(-gamma_S h) S_k
        self._gamma_h = -math.expm1(-self.gamma_S * h) / h
        self.t0 = t0
        self.tau = t0                  # the path's own clock
        self.S = self.S0
        self._started = self.path.start is not None
        self._centre = self.path.at(self.tau) if self._started else None
        self._alpha = 1.0
        self._Sdot = 0.0
        self.alpha_min = 1.0
        self.S_min = self.S0
        self._last_t = t0
        if type(self) is PassiveImpedanceController:
            self._attach()

    # -- the compiled step: parameters and state to and from the C struct ------------

    def _c_fill(self, s: PIC) -> None:
        set_arm(s.arm, self.model)
        for name in ("Md", "Dd", "Kd"):
            getattr(s, name)[:] = [float(v) for v in getattr(self, name)]
        s.variant = self._c_variant
        s.force_feedback = 1 if getattr(self, "force_feedback", "derived") != "derived" else 0
        s.clip = 1 if self.alpha_rule == "clip" else 0
        s.sharpness = self.alpha_sharpness
        s.gamma_h = self._gamma_h
        s.started = 1 if self._started else 0
        if self.path.start is not None:
            s.path_start[:] = self.path.start
        s.path_end[:] = self.path.end
        s.t_start, s.duration = self.path.t_start, self.path.duration
        s.tau, s.S = self.tau, self.S
        if self._centre is not None:
            s.centre[:] = self._centre
        s.alpha, s.Sdot = self._alpha, self._Sdot
        s.alpha_min, s.S_min, s.last_t = self.alpha_min, self.S_min, self._last_t
        s.h = self.h

    def _c_sync(self, s: PIC) -> None:
        self.tau, self.S = s.tau, s.S
        if s.started and not self._started:
            self.path.set_start(s.path_start[0], s.path_start[1])
        self._started = bool(s.started)
        if s.started:
            self._centre = tuple(s.centre)
        self._alpha, self._Sdot = s.alpha, s.Sdot
        self.alpha_min, self.S_min, self._last_t = s.alpha_min, s.S_min, s.last_t

    def _compute(self, t):
        """Shared front end: measured state, centre, alpha; returns the kinematic terms."""
        q1, q2, qd1, qd2, fx, fy = self._measured()
        terms = self.model.terms(q1, q2, qd1, qd2)
        x, y = terms.x, terms.y
        J11, J12, J21, J22 = terms.J11, terms.J12, terms.J21, terms.J22
        vx = J11 * qd1 + J12 * qd2
        vy = J21 * qd1 + J22 * qd2
        if not self._started:
            self.path.set_start(x, y)
            self._started = True
            self._centre = self.path.at(self.tau)
        xc, yc, Vx, Vy = self._centre
        (dd1, dd2), (kd1, kd2) = self.Dd, self.Kd
        ex, ey = kd1 * (x - xc), kd2 * (y - yc)          # Kd (x - xd)
        z = Vx * ex + Vy * ey
        diss = dd1 * vx * vx + dd2 * vy * vy
        if z >= 0.0:
            alpha = 1.0
        else:
            w = self._gamma_h * self.S + diss
            alpha = alpha_rule(z, w, self.alpha_rule, self.alpha_sharpness)
        self._alpha = alpha
        self._Sdot = diss + alpha * z
        if alpha < self.alpha_min:
            self.alpha_min = alpha
        self._last_t = t
        return _new_step(PICStep, (q1, q2, qd1, qd2, fx, fy, terms, vx, vy, xc, yc, ex, ey))

    def _measured(self) -> list[float]:
        """The inputs ``q1, q2, qd1, qd2, fx, fy`` as the law uses them (PRIC may estimate q)."""
        return self.u.tolist()

    def torque(self, q1: float, q2: float, qd1: float, qd2: float, fx: float, fy: float,
               terms: ArmTerms, vx: float, vy: float, xc: float, yc: float, ex: float, ey: float,
               fcx: float = 0.0, fcy: float = 0.0) -> tuple[float, float]:
        """Model-based impedance torque (4.1.15 / 4.2.9; with ``fc`` it is 4.4.1), N m."""
        return impedance_torque(self.name, terms, q1, q2, qd1, qd2, vx, vy, ex, ey, fx, fy,
                                self.Md, self.Dd, fcx, fcy)

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.t = t
            status = self._c_out(self._c_ref)
            if status:
                self._c_fail(status, t)
            return
        args = self._compute(t)
        tau1, tau2 = self.torque(*args)
        self._write(t, tau1, tau2, args)

    def _write(self, t, tau1, tau2, args):
        if not (math.isfinite(tau1) and math.isfinite(tau2)):
            raise SimulationError(f"component {self.name!r}: non-finite torque at t = {t:g} s")
        y = self.y
        y[0] = tau1
        y[1] = tau2
        y[2] = args.xc
        y[3] = args.yc
        y[4] = self._alpha
        y[5] = self.S

    def advance(self, t: float, h: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.step = h
            self._c_adv(self._c_ref)
            return
        S = self.S + h * self._Sdot
        self.S = S
        if S < self.S_min:
            self.S_min = S
        self.tau += h * self._alpha
        self._centre = self.path.at(self.tau)

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if not hasattr(self, "S"):
            return {}
        return {
            "alpha_min": self.alpha_min,
            "S_min_J": self.S_min,
            "S_final_J": self.S,
            "centre_lag_s": self._last_t - self.tau,
        }


PassiveImpedanceController._c_classes = (PassiveImpedanceController,)
