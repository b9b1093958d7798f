"""Baselines for the cable-driven arm: computed torque with QP or closed-form tensions.

The torque law tracks the same task as the cable PVFC (the circle field of thesis 2.2,
:class:`hfcosim.control.velocity_field.CircleField`) by computed torque on the joint-space
field error (a "PD" on the velocity field: the closed loop is ``e_dot = -Kv e`` for
``e = qd - V(q)``)::

    tau = M(q) (V_dot + Kv (V - qd)) + C(q, qd) qd + g(q)

with the exact ``V_dot`` along the motion.  The tensions are distributed by

- ``distribution = "qp"``: ``min ||T - T0||^2 s.t. A T = tau, T_min <= T <= T_max``
  (:func:`hfcosim.control.tension.qp_tensions`, quadprog); when no tension in the box
  produces tau, the relaxed problem keeps T in the box and approximates tau (flagged);
- ``distribution = "closed_form"``: Pott's closed form ``T = T0 + A^+ (tau - A T0)``
  clipped to the box (flagged when clipping was needed).

Neither law is passive: it injects whatever energy the tracking needs.  The ports are
those of :class:`hfcosim.control.cable_pvfc.CablePVFCController` that apply (no gamma);
``virtual_energy`` is 0 (no virtual storage), so the same energy monitor can be wired.

The step has a compiled form (``hf_ct_step`` in ``_cable_kernel.c``, loaded by
:mod:`hfcosim.control._kernel`): the same torque law, the QP by an exact dual active-set
method (and the relaxed problem by an exact primal active-set method), the closed form,
the same flags; :meth:`CableComputedTorqueController.step` (quadprog) stays the reference
and the fallback (``kernel`` key, ``HFCOSIM_KERNEL=python``, no C compiler).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np

from ..config import Field
from ..cosim.component import Component
from ..errors import ConfigError, SimulationError
from ._arm_kernel import KERNEL_FIELD, KERNELS
from .cable_pvfc import CABLE_FIELDS, FIELD_FIELDS, cable_setup_from_config
from .common import MODEL_FIELDS, field_at_state
from .tension import closed_form, pinv_rows, qp_tensions, saturate, violation
from pathlib import Path
from typing import Any

from ..models import TwoLinkArm
from ..models.cables import CableArm
from .tension import TensionLimits
from .velocity_field import CircleField

__all__ = ["CableComputedTorqueController"]


class CableComputedTorqueController(Component):
    """Computed-torque tracking of the circle field with QP or closed-form tensions.

    Ports
    -----
    inputs : q1, q2 (rad), qd1, qd2 (rad/s).
    outputs : T1 ... Tn (N) commanded tensions; tau1, tau2 (N m) requested torque;
        saturated (1 when the requested torque could not be produced inside the box);
        tension_violation (N, 0 by construction); torque_error (N m, ``|A T - tau|``);
        virtual_energy (J, always 0); contour_error (m).

    Parameters
    ----------
    name : str
    model : TwoLinkArm
    cables : CableArm
    limits : TensionLimits
    field : CircleField
    Kv : float
        Velocity-error gain, 1/s.
    distribution : {"qp", "closed_form"}
    file : str, optional
        Config file, for messages.
    kernel : {"auto", "c", "python"}
        Implementation of the step in :meth:`output`: the compiled C step
        (:class:`hfcosim.control._kernel.ComputedTorqueKernel`, same values as :meth:`step`),
        the Python :meth:`step` (quadprog), or C when it builds (default; Python without a
        C compiler, or when ``HFCOSIM_KERNEL`` is ``python``).

    Metrics
    -------
    max_tension_violation_N, saturated_steps, max_torque_error_Nm, control_steps.
    """

    config_schema = {
        **FIELD_FIELDS,
        **CABLE_FIELDS,
        "Kv": Field(float, 10.0, gt=0.0, doc="velocity-field error gain, 1/s"),
        "distribution": Field(str, "qp", choices=("qp", "closed_form"),
                              doc="qp: min ||T - T0||^2 with A T = tau and the box (quadprog); "
                                  "closed_form: Pott's closed form clipped to the box"),
        "kernel": KERNEL_FIELD,
        **MODEL_FIELDS,
    }

    #: Weight w of the relaxed problem when no tension in the box produces tau
    #: (:func:`hfcosim.control.tension.qp_tensions`).
    relax_weight = 1e6

    def __init__(self, name: str, model: TwoLinkArm, cables: CableArm, limits: TensionLimits,
                 field: CircleField, Kv: float = 10.0, distribution: str = "qp",
                 file: str | None = None, kernel: str = "auto") -> None:
        n = cables.n
        self.n = n
        inputs = ["q1", "q2", "qd1", "qd2"]
        outputs = ([f"T{i + 1}" for i in range(n)]
                   + ["tau1", "tau2", "saturated", "tension_violation", "torque_error",
                      "virtual_energy", "contour_error"])
        feed = {o: inputs for o in outputs}
        feed["virtual_energy"] = []
        feed["contour_error"] = ["q1", "q2"]
        super().__init__(name, inputs, outputs, feedthrough=feed)
        self.model, self.cables, self.limits, self.field = model, cables, limits, field
        self.Kv = float(Kv)
        if distribution not in ("qp", "closed_form"):
            raise ConfigError(f"unknown distribution {distribution!r}; allowed: qp, closed_form",
                              file=file, key=f"components.{name}.distribution")
        if kernel not in KERNELS:
            raise ConfigError(f"unknown kernel {kernel!r}; allowed: {', '.join(KERNELS)}",
                              file=file, key=f"components.{name}.kernel")
        self.distribution = distribution
        self.kernel = kernel
        self._file = file
        self._kernel = None
        self._fused = False
        self.stateful = False

    @classmethod
    def check_config(cls, name: str, cfg: dict[str, Any], file: str | None, base_dir: Path) -> None:
        cable_setup_from_config(cfg, f"components.{name}", file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> CableComputedTorqueController:
        model, cables, limits, field = cable_setup_from_config(
            cfg, f"components.{name}", context.file, check_path=False)
        return cls(name, model, cables, limits, field, cfg["Kv"], cfg["distribution"],
                   file=context.file, kernel=cfg.get("kernel", "auto"))

    def setup(self, t0: float, h: float) -> None:
        self.max_violation = 0.0
        self.saturated_steps = 0
        self.max_torque_error = 0.0
        self.steps = 0
        self._kernel = None
        self._fused = False
        from ._kernel import ComputedTorqueKernel, kernel_for
        self._kernel = kernel_for(self, ComputedTorqueKernel)

    def torque(self, q1: float, q2: float, qd1: float, qd2: float) -> tuple[float, float, float, float]:
        """Requested joint torque (N m) and the end effector (m): ``(tau1, tau2, x, y)``."""
        terms, (V1, V2, Vd1, Vd2) = field_at_state(self.name, self.model, self.field,
                                                   q1, q2, qd1, qd2)
        (M11, M12, M22, h, g1, g2, x, y,
         J11, J12, J21, J22, Jd11, Jd12, Jd21, Jd22) = terms
        kv = self.Kv
        a1 = Vd1 + kv * (V1 - qd1)
        a2 = Vd2 + kv * (V2 - qd2)
        tau1 = M11 * a1 + M12 * a2 + h * qd2 * qd1 + h * (qd1 + qd2) * qd2 + g1
        tau2 = M12 * a1 + M22 * a2 - h * qd1 * qd1 + g2
        return tau1, tau2, x, y

    def step(self, q1: float, q2: float, qd1: float, qd2: float) -> dict[str, Any]:
        """Tensions at one state: dict with ``T``, ``tau``, ``saturated``, ``violation``,
        ``torque_error``, ``x``, ``y``."""
        tau1, tau2, x, y = self.torque(q1, q2, qd1, qd2)
        row1, row2, _ = self.cables.structure_rows(q1, q2)
        try:
            pinv_rows(row1, row2)
        except ArithmeticError as exc:
            raise SimulationError(f"component {self.name!r}: {exc} at q = ({q1:.4f}, "
                                  f"{q2:.4f}) rad") from None
        lim = self.limits
        if self.distribution == "qp":
            A = np.array([row1, row2])
            try:
                Tq, feasible = qp_tensions(A, np.array([tau1, tau2]), lim, relax_weight=self.relax_weight)
            except ValueError as exc:  # quadprog gives up on the relaxed problem
                raise SimulationError(f"component {self.name!r}: the tension QP (quadprog) failed: "
                                      f"{exc} at q = ({q1:.4f}, {q2:.4f}) rad") from None
            T = Tq.tolist()
            saturated = not feasible
        else:
            T = closed_form(row1, row2, tau1, tau2, lim.T0)
            before = list(T)
            saturate(T, lim)
            saturated = T != before
        viol = violation(T, lim)
        e1 = sum(a * t for a, t in zip(row1, T)) - tau1
        e2 = sum(a * t for a, t in zip(row2, T)) - tau2
        return {"T": T, "tau": (tau1, tau2), "saturated": saturated, "violation": viol,
                "torque_error": math.hypot(e1, e2), "x": x, "y": y}

    def output(self, t: float) -> None:
        if self._fused:  # called on its own after a run in the stepper: continue from its state
            self._sync()
            self._fused = False
        q1, q2, qd1, qd2 = self.u.tolist()
        k = self._kernel
        if k is not None:
            status = k.call(q1, q2, qd1, qd2)
            if status:
                raise k.error(status, q1, q2, t)
            n = self.n
            y = self.y
            y[:n] = k.tensions
            y[n:] = k.ports
            o = k.out
            self.steps += 1
            self.max_violation = max(self.max_violation, o.tension_violation)
            self.saturated_steps += o.saturated != 0.0
            self.max_torque_error = max(self.max_torque_error, o.torque_error)
            return
        s = self.step(q1, q2, qd1, qd2)
        if not all(math.isfinite(v) for v in s["T"]):
            raise SimulationError(f"component {self.name!r}: non-finite tension at t = {t:g} s")
        n = self.n
        y = self.y
        y[:n] = s["T"]
        y[n], y[n + 1] = s["tau"]
        y[n + 2] = 1.0 if s["saturated"] else 0.0
        y[n + 3] = s["violation"]
        y[n + 4] = s["torque_error"]
        y[n + 5] = 0.0
        y[n + 6] = self.field.contour_error(s["x"], s["y"])
        self.steps += 1
        self.max_violation = max(self.max_violation, s["violation"])
        self.saturated_steps += s["saturated"]
        self.max_torque_error = max(self.max_torque_error, s["torque_error"])

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (:class:`hfcosim.fmu.stepper.Kernel`), or None.

        Not None while the step is compiled, ``output`` is the class's own (a wrapper set on
        the instance keeps the Python call) and the stepper is compiled and not switched off
        (``HFCOSIM_FMU_STEPPER=off``).  The master then runs ``hf_ct_fused_output``
        (``_cable_kernel.c``) inside the stepper's call: the step and the accounting of
        :meth:`output`, kept in the kernel's ``CTFused`` struct until :meth:`_sync` copies
        it back (:meth:`metrics` does); a nonzero status raises the exception of :meth:`output`.
        """
        self._fused = False
        k = self._kernel
        if k is None or "output" in self.__dict__:
            return None
        from ..fmu import stepper
        if not stepper.enabled() or stepper.load() is None:
            return None
        if not all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous
                   for a in (self.u, self.y)):
            return None
        f = k.fused
        f.steps, f.saturated_steps = self.steps, self.saturated_steps
        f.max_violation, f.max_torque_error = self.max_violation, self.max_torque_error
        address = ctypes.cast(k.lib.hf_ct_fused_output, ctypes.c_void_p).value
        self._fused = True
        handle = stepper.Kernel(self, address, None, ctypes.addressof(f), self._fused_error)
        handle.keep = (f, k)  # what the C side points into, alive with the plan
        return handle

    def _fused_error(self, status: int, t: float, h: float) -> Exception:
        self._sync()
        return self._kernel.error(status, float(self.u[0]), float(self.u[1]), t)

    def _sync(self) -> None:
        """Copy the accounting of the step run in the FMU stepper into the attributes (else no-op)."""
        if not self._fused:
            return
        f = self._kernel.fused
        self.steps = int(f.steps)
        self.saturated_steps = int(f.saturated_steps)
        self.max_violation = f.max_violation
        self.max_torque_error = f.max_torque_error

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if not getattr(self, "steps", 0):
            return {}
        return {"max_tension_violation_N": self.max_violation,
                "saturated_steps": self.saturated_steps,
                "max_torque_error_Nm": self.max_torque_error,
                "distribution": self.distribution,
                "control_steps": self.steps}
