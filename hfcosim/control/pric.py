"""Observer-based passive robust impedance control, PRIC (thesis section 4.4).

PRIC is PIC (:mod:`hfcosim.control.pic`: model-based law with the controller's own,
possibly wrong, model and the passivity-preserving centre) with a compensating force
``f_c`` inside the impedance bracket (4.4.1)::

    tau = M_hat J^-1 { Md^-1 (-Dd x_dot - Kd (x - xd) + fe + f_c) - Jdot qd } + C_hat qd + g_hat - J^T fe

so that the closed loop is ``Md x_ddot + Dd x_dot + Kd (x - xd) = fe + f_c + f_m``
(4.4.2).  The controller integrates the reference impedance (4.4.3) from the measured
force, ``Md xr_ddot + Dd xr_dot + Kd (xr - xd) = fe``, and feeds the deviation
``x_e = x - x_r`` through the disturbance observer ``f_c = -Q(s) x_e`` (4.4.5-4.4.6),
per axis, designed with python-control (:mod:`hfcosim.design.observer`: transfer
function -> state space -> discretised at the control period, Tustin by default) and
run as a discrete state-space filter (:class:`hfcosim.control.observer.AxisObserver`).

Measurement path (:mod:`hfcosim.design.observer`, docs/hil.md).  With
``encoder_counts_per_rev`` the joint angles the law uses are not the encoder counts but
their estimate ``q_hat`` from the counts and the drive's velocity
(:class:`hfcosim.control.observer.EncoderEstimator`, a steady-state Kalman filter,
weighted by the count's rounding error and ``velocity_noise``): the same ``q_hat`` feeds
the kinematics, the model and ``x_e``; the velocities are used as measured.  The
estimate returns a position consistent with the velocity unchanged, so the observer
loop keeps its margins; ``measurement_filter_hz`` (a low-pass on ``x_e`` inside that
loop) is the older alternative, kept for comparison.

Integrator handling (``Q`` has a pole at ``s = 0``): at activation (``observer_start``)
the filter state is zeroed and the reference restarts at the measured state, so
``x_e = 0`` and ``f_c = 0`` there (no bump); ``fc_max`` clips ``|f_c|`` per axis and
freezes the integrator mode of the filter while clipped (conditional integration, no
wind-up);
``observer_leak`` > 0 replaces the integrator by a leaky one.  Defaults: active from
the start, no limit, no leak (the thesis' Q exactly).
"""

from __future__ import annotations

import math

from ..config import Field
from ..errors import ConfigError
from ..design.observer import METHODS, encoder_estimator_gain, measurement_filter, observer_filter
from .observer import AxisObserver, EncoderEstimator, MeasurementFilter, ReferenceImpedance
from .pic import PIC_FIELDS, PassiveImpedanceController
from pathlib import Path
from typing import Any

__all__ = ["ObserverPassiveImpedanceController"]


class ObserverPassiveImpedanceController(PassiveImpedanceController):
    """PRIC: PIC plus reference impedance model and disturbance observer.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s) measured joint state; fx, fy (N) measured
        external force on the end effector, world frame.
    outputs : tau1, tau2 (N m); xc, yc (m) impedance centre; alpha (1); S (J);
        xr, yr (m) reference impedance position; fcx, fcy (N) observer force ``f_c``.

    Metrics
    -------
    As PIC, plus ``rms_error_to_reference_m`` and ``max_error_to_reference_m`` (of
    ``|x - x_r|`` over the run), ``max_observer_force_N``, ``observer_saturated_steps``.
    """

    config_schema = {
        **PIC_FIELDS,
        "T": Field(float, gt=0.0, doc="observer parameter T of Q(s) (4.4.5), s^2"),
        "b": Field(float, gt=0.0, doc="observer parameter b of Q(s) (4.4.5), s"),
        "observer_method": Field(str, "tustin", choices=METHODS,
                                 doc="discretisation of Q(s) at the control period"),
        "observer_leak": Field(float, 0.0, ge=0.0, doc="integrator leakage eps: the pole of "
                               "Q at s = 0 moves to -eps, rad/s"),
        "observer_start": Field(float, None, ge=0.0, doc="time at which the observer is "
                                "activated (state reset), s; default: the start time"),
        "measurement_filter_hz": Field(float, None, gt=0.0, doc="cutoff of the second-order "
                                       "Butterworth low-pass on x_e before the observer "
                                       "(f_c = -Q F x_e), Hz; default: none (the thesis' Q)"),
        "encoder_counts_per_rev": Field(int, None, ge=1, doc="counts per revolution of the joint "
                                        "encoders: estimate q from the counts and the measured "
                                        "velocity (Kalman filter); default: q as measured"),
        "velocity_noise": Field(float, None, gt=0.0, doc="standard deviation of the measured joint "
                                "velocity, rad/s (weights the estimator; needed with "
                                "encoder_counts_per_rev)"),
        "fc_max": Field(float, None, gt=0.0, doc="bound on |f_c| per axis, N (integrator "
                        "frozen while clipped); default: none"),
    }
    extra_outputs = ("xr", "yr", "fcx", "fcy")
    _c_variant = 2

    def __init__(self, *args: Any, T: float, b: float, observer_method: str = "tustin",
                 observer_leak: float = 0.0,
                 observer_start: float | None = None, fc_max: float | None = None,
                 measurement_filter_hz: float | None = None, encoder_counts_per_rev: int | None = None,
                 velocity_noise: float | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.T, self.b = float(T), float(b)
        self.observer_method = observer_method
        self.observer_leak = float(observer_leak)
        self.observer_start = observer_start
        self.fc_max = math.inf if fc_max is None else float(fc_max)
        self.measurement_filter_hz = None if measurement_filter_hz is None else float(measurement_filter_hz)
        self.encoder_counts_per_rev = encoder_counts_per_rev
        self.velocity_noise = None if velocity_noise is None else float(velocity_noise)

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        super().check_config(name, cfg, file, base_dir)
        leak, pole = cfg["observer_leak"], cfg["b"] / cfg["T"]
        if leak > 0 and abs(leak - pole) <= 1e-9 * pole:
            raise ConfigError(f"observer_leak = {leak} coincides with the observer pole b/T = "
                              f"{pole:g} rad/s; choose a smaller leak", file=file,
                              key=f"components.{name}.observer_leak")
        if (cfg.get("encoder_counts_per_rev") is None) != (cfg.get("velocity_noise") is None):
            given, missing = (("encoder_counts_per_rev", "velocity_noise")
                              if cfg.get("velocity_noise") is None else ("velocity_noise", "encoder_counts_per_rev"))
            raise ConfigError(f"{given} needs {missing} (the encoder estimator weighs the counts against "
                              f"the velocity)", file=file, key=f"components.{name}.{missing}")

    @classmethod
    def _extra_from_config(cls, name, cfg, context):
        return {k: cfg.get(k) for k in ("T", "b", "observer_method", "observer_leak",
                                        "observer_start", "fc_max", "measurement_filter_hz",
                                        "encoder_counts_per_rev", "velocity_noise")}

    def setup(self, t0: float, h: float) -> None:
        super().setup(t0, h)
        if not (self.T > 0):
            raise self._config_error(f"T = {self.T} must be > 0 (s^2)", "T")
        if not (self.b > 0):
            raise self._config_error(f"b = {self.b} must be > 0 (s)", "b")
        self.observers = []
        for m, d, k in zip(self.Md, self.Dd, self.Kd):
            try:
                A, B, C, D = observer_filter(m, d, k, self.T, self.b, h, self.observer_method,
                                             self.observer_leak)
            except ValueError as exc:
                raise self._config_error(f"cannot build the observer: {exc}", "T") from None
            self.observers.append(AxisObserver(A, B, C, D, self.fc_max))
        self.filters = []
        if self.measurement_filter_hz is not None:
            try:
                realisation = measurement_filter(self.measurement_filter_hz, h, self.observer_method)
            except ValueError as exc:
                raise self._config_error(f"cannot build the measurement filter: {exc}",
                                         "measurement_filter_hz") from None
            self.filters = [MeasurementFilter(*realisation) for _ in self.Md]
        self.estimators = []
        self.estimator_gain = None
        if (self.encoder_counts_per_rev is None) != (self.velocity_noise is None):
            missing = "velocity_noise" if self.velocity_noise is None else "encoder_counts_per_rev"
            raise self._config_error("the encoder estimator needs both encoder_counts_per_rev and "
                                     f"velocity_noise; {missing} is missing", missing)
        if self.encoder_counts_per_rev is not None:
            try:
                self.estimator_gain = encoder_estimator_gain(self.encoder_counts_per_rev, self.velocity_noise, h)
            except (TypeError, ValueError) as exc:
                raise self._config_error(f"cannot build the encoder estimator: {exc}",
                                         "encoder_counts_per_rev") from None
            self.estimators = [EncoderEstimator(self.estimator_gain, h) for _ in range(2)]
        self.ref = ReferenceImpedance(self.Md, self.Dd, self.Kd, h)
        self._t_on = t0 if self.observer_start is None else float(self.observer_start)
        self._active = False
        self._ref_started = False
        self._sum_sq = 0.0
        self._n = 0
        self._max_e2 = 0.0
        self.max_fc = 0.0
        self.saturated_steps = 0
        self._fc = (0.0, 0.0)
        if type(self) is ObserverPassiveImpedanceController:
            self._attach()

    # -- the compiled step ----------------------------------------------------------------
    # The C step (hf_pic, variant 2) covers the reference impedance and the observer
    # f_c = -Q x_e.  Every option of the measurement path it does not implement must make
    # _c_supported() false, so that such a configuration runs the Python step.

    def _c_supported(self) -> bool:
        return self.measurement_filter_hz is None and not self.filters and not self.estimators

    def _c_fill(self, s: Any) -> None:
        super()._c_fill(s)
        for i, k in enumerate(self.ref._steps):
            s.ref_step[i][:] = k
        ref = self.ref
        s.ref[:] = (ref.x, ref.y, ref.vx, ref.vy)
        s.ref_started = 1 if self._ref_started else 0
        for i, obs in enumerate(self.observers):
            for name in ("a1", "a2", "b1", "b2", "c1", "c2", "s1", "s2"):
                getattr(s, f"obs_{name}")[i] = getattr(obs, name)
            s.obs_d[i], s.obs_limit[i] = obs.d, obs.limit
            s.obs_xe[i], s.obs_frozen[i] = obs._xe, 1 if obs._frozen else 0
        s.t_on, s.active = self._t_on, 1 if self._active else 0
        s.sum_sq, s.n, s.max_e2 = self._sum_sq, self._n, self._max_e2
        s.max_fc, s.saturated_steps = self.max_fc, self.saturated_steps

    def _c_sync(self, s: Any) -> None:
        super()._c_sync(s)
        self.ref.reset(*s.ref)
        self._ref_started = bool(s.ref_started)
        for i, obs in enumerate(self.observers):
            obs.s1, obs.s2 = s.obs_s1[i], s.obs_s2[i]
            obs._xe, obs._frozen = s.obs_xe[i], bool(s.obs_frozen[i])
        self._active = bool(s.active)
        self._sum_sq, self._n, self._max_e2 = s.sum_sq, s.n, s.max_e2
        self.max_fc, self.saturated_steps = s.max_fc, s.saturated_steps

    def _measured(self) -> list[float]:
        u = self.u.tolist()
        if self.estimators:
            e1, e2 = self.estimators
            u[0], u[1] = e1.output(u[0], u[2]), e2.output(u[1], u[3])
        return u

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.t = t
            status = self._c_out(self._c_ref)
            if status:
                self._c_fail(status, t)
            return
        args = self._compute(t)
        x, y, vx, vy = args.terms.x, args.terms.y, args.vx, args.vy
        ref = self.ref
        if not self._ref_started:
            ref.reset(x, y, vx, vy)
            self._ref_started = True
        if not self._active and t >= self._t_on - 0.5 * self.h:
            self._active = True
            ref.reset(x, y, vx, vy)          # x_e = 0 at activation: no bump
            for obs in self.observers:
                obs.reset()
            for filt in self.filters:
                filt.reset()
        ex, ey = x - ref.x, y - ref.y
        e2 = ex * ex + ey * ey
        self._sum_sq += e2
        self._n += 1
        if e2 > self._max_e2:
            self._max_e2 = e2
        if self._active:
            ox, oy = self.observers
            if self.filters:
                fx_, fy_ = self.filters
                fcx, fcy = ox.output(fx_.output(ex)), oy.output(fy_.output(ey))
            else:
                fcx, fcy = ox.output(ex), oy.output(ey)
            if ox._frozen or oy._frozen:
                self.saturated_steps += 1
            fc = max(abs(fcx), abs(fcy))
            if fc > self.max_fc:
                self.max_fc = fc
        else:
            fcx = fcy = 0.0
        tau1, tau2 = self.torque(*args, fcx, fcy)
        self._write(t, tau1, tau2, args)
        out = self.y
        out[6] = ref.x
        out[7] = ref.y
        out[8] = fcx
        out[9] = fcy

    def advance(self, t: float, h: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.step = h
            self._c_adv(self._c_ref)
            return
        xc, yc = self._centre[0], self._centre[1]
        super().advance(t, h)
        for est in self.estimators:
            est.advance()
        if self._active:
            for obs in self.observers:
                obs.advance()
            for filt in self.filters:
                filt.advance()
        _, _, _, _, fx, fy = self.u.tolist()
        self.ref.step(xc, yc, fx, fy)

    def metrics(self) -> dict[str, Any]:
        out = super().metrics()
        if out and self._n:
            out.update({
                "rms_error_to_reference_m": math.sqrt(self._sum_sq / self._n),
                "max_error_to_reference_m": math.sqrt(self._max_e2),
                "max_observer_force_N": self.max_fc,
                "observer_saturated_steps": self.saturated_steps,
                "observer_method": self.observer_method,
                "measurement_filter_hz": self.measurement_filter_hz,
                "encoder_estimator_gain": self.estimator_gain,
            })
        return out


ObserverPassiveImpedanceController._c_classes = (ObserverPassiveImpedanceController,)
