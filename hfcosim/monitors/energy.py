"""Energy and passivity monitors for the passivity-based controllers (thesis chapter 4).

Both monitors see the grid points once (:class:`hfcosim.cosim.monitor.Monitor`),
integrate powers with the trapezoidal rule over the communication grid, and report a
passivity verdict in metrics.json:

``passivity_margin_J`` = max over the run of (storage - initial storage), and
``passive`` = ``passivity_margin_J <= passivity_tolerance_J``.

:class:`PassivityMonitor` (PIC, RPIC, PRIC): the storage is ``E + S`` with ``S`` the
controller's storage (4.2.4) and ``E`` the mechanical energy of 4.1.16 computed from
the *measured* end-effector state (the plant outputs) and the controller's centre::

    E = K + 1/2 (x - xd)^T Kd (x - xd)
    K = 1/2 x_dot^T Md x_dot               kinetic = "impedance"  (4.1.16: PIC, PRIC)
    K = plant kinetic energy 1/2 qd^T M qd  kinetic = "plant"      (4.3.1: E with E_m, RPIC)

(with ``M_hat = J^T Md J``, ``1/2 x_dot^T Md x_dot + E_m = 1/2 qd^T M qd``: 4.3.1 is the
true kinetic energy, which only the plant knows; the monitor takes it from the FMU's
``kinetic_energy`` output, never from a controller).  The balance (4.2.12)::

    E + S - (E0 + S0) = int x_dot^T fe dt + int x_dot^T f_m dt

gives the work of the model-error force, ``model_error_work_J`` = storage change plus
the energy delivered to the environment (``energy_to_environment_J`` = int -x_dot^T fe).

:class:`AugmentedEnergyMonitor` (PVFC): the storage is the augmented kinetic energy
``1/2 qd_bar^T M_bar qd_bar`` = plant kinetic energy + flywheel energy (4.1.12-4.1.13).

The tolerance is ``tolerance_rel`` times the initial storage (or ``tolerance_J`` if
given); docs/passivity.md states and justifies the values used in configs/ch4.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ..config import Field
from ..control._arm_kernel import (KERNEL_FIELD, Augmented, CompiledStep, Passive, fill_stats,
                                   stats_recent)
from ..cosim.monitor import Monitor

if TYPE_CHECKING:
    from ..cosim.registry import BuildContext

__all__ = ["PassivityMonitor", "AugmentedEnergyMonitor"]

_TOLERANCE_FIELDS = {
    "tolerance_rel": Field(float, 0.01, ge=0.0, doc="passivity tolerance as a fraction of the "
                                                    "initial storage"),
    "tolerance_J": Field(float, None, ge=0.0, doc="absolute passivity tolerance, J "
                                                  "(overrides tolerance_rel)"),
    "settle_window": Field(float, 0.5, gt=0.0, doc="window at the end of the run over which "
                                                   "the steady contact force is averaged, s"),
    "kernel": KERNEL_FIELD,
}


def _stats_to_c(contact: _ContactStats, st: Any) -> np.ndarray:
    return fill_stats(st, contact, contact.h, contact.recent.maxlen, hypot_force=False)


def _stats_from_c(contact: _ContactStats, st: Any, buf: np.ndarray) -> None:
    contact.energy = st.energy
    contact._power = st.power if st.has_power else None
    contact.max_force = st.max_force
    contact.recent = stats_recent(st, buf)


class _ContactStats:
    """Energy delivered to the environment and contact-force figures (shared helper)."""

    def __init__(self, h, settle_window):
        self.h = h
        self.energy = 0.0
        self._power = None
        self.max_force = 0.0
        self.recent = deque(maxlen=max(1, int(round(settle_window / h))))

    def add(self, fx, fy, vx, vy):
        power = -(fx * vx + fy * vy)
        if self._power is not None:
            self.energy += 0.5 * (self._power + power) * self.h
        self._power = power
        force = math.sqrt(fx * fx + fy * fy)
        if force > self.max_force:
            self.max_force = force
        self.recent.append(force)

    def metrics(self):
        return {"energy_to_environment_J": self.energy,
                "steady_contact_force_N": sum(self.recent) / len(self.recent),
                "max_contact_force_N": self.max_force}


class PassivityMonitor(CompiledStep, Monitor):
    """E, S and E + S of an impedance controller, and the passivity verdict.

    Ports
    -----
    inputs : x, y (m), vx, vy (m/s) end-effector position and velocity (plant);
        xc, yc (m) impedance centre and S (J) storage (controller); fx, fy (N) force of
        the environment on the end effector; kinetic_energy (J, plant) when
        ``kinetic = "plant"``.
    outputs : E (J), E_plus_S (J), energy_to_environment (J) = int -x_dot^T fe dt,
        model_error_work (J) = E + S - (E0 + S0) + energy_to_environment.

    Metrics
    -------
    passivity_margin_J, passivity_tolerance_J, passive, E0_J, S0_J, initial_storage_J,
    max_storage_J, final_storage_J, min_S_J, energy_to_environment_J, model_error_work_J,
    max_model_error_work_J, steady_contact_force_N, max_contact_force_N, and with
    ``kinetic = "plant"`` min_E_m_J (min of ``K_plant - 1/2 x_dot^T Md x_dot``).

    ``kernel`` ("auto", "c", "python"): the step in compiled C
    (:mod:`hfcosim.control._arm_kernel`, same values) or in Python.
    """

    config_schema = {
        "Md": Field("vector", length=2, gt=0.0, doc="target inertia Md of the controller, kg; "
                                                    "diagonal, positive definite"),
        "Kd": Field("vector", length=2, gt=0.0, doc="target stiffness Kd of the controller, "
                                                    "N/m; diagonal, positive definite"),
        "kinetic": Field(str, "impedance", choices=("impedance", "plant"),
                         doc="kinetic part of E: 1/2 x_dot^T Md x_dot (4.1.16) or the plant's "
                             "kinetic energy (4.3.1, RPIC)"),
        **_TOLERANCE_FIELDS,
    }

    _c_struct = Passive

    def __init__(self, name: str, Md: Sequence[float], Kd: Sequence[float], kinetic: str = "impedance",
                 tolerance_rel: float = 0.01, tolerance_J: float | None = None,
                 settle_window: float = 0.5, kernel: str = "auto", file: str | None = None) -> None:
        inputs = ["x", "y", "vx", "vy", "xc", "yc", "S", "fx", "fy"]
        if kinetic == "plant":
            inputs.append("kinetic_energy")
        super().__init__(name, inputs, ["E", "E_plus_S", "energy_to_environment",
                                        "model_error_work"], feedthrough=True)
        self.Md, self.Kd = tuple(Md), tuple(Kd)
        self.kinetic = kinetic
        self.tolerance_rel = float(tolerance_rel)
        self.tolerance_J = tolerance_J
        self.settle_window = float(settle_window)
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any], context: BuildContext) -> PassivityMonitor:
        return cls(name, cfg["Md"], cfg["Kd"], cfg["kinetic"],
                   cfg["tolerance_rel"], cfg.get("tolerance_J"), cfg["settle_window"],
                   kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        super().setup(t0, h)
        self.contact = _ContactStats(h, self.settle_window)
        self.E0 = self.S0 = None
        self.max_storage = -math.inf
        self.storage = 0.0
        self.min_S = math.inf
        self.min_Em = math.inf
        self.work_m = 0.0
        self.max_work_m = -math.inf
        self._attach()

    def _c_fill(self, s: Passive) -> np.ndarray:
        s.Md[:], s.Kd[:] = [float(v) for v in self.Md], [float(v) for v in self.Kd]
        s.plant = 1 if self.kinetic == "plant" else 0
        s.has_E0, s.E0, s.S0 = 0, 0.0, 0.0
        s.max_storage, s.storage, s.min_S = self.max_storage, self.storage, self.min_S
        s.min_Em, s.work_m, s.max_work_m = self.min_Em, self.work_m, self.max_work_m
        return _stats_to_c(self.contact, s.stats)

    def _c_sync(self, s: Passive) -> None:
        if s.has_E0:
            self.E0, self.S0 = s.E0, s.S0
        self.max_storage, self.storage, self.min_S = s.max_storage, s.storage, s.min_S
        self.min_Em, self.work_m, self.max_work_m = s.min_Em, s.work_m, s.max_work_m
        _stats_from_c(self.contact, s.stats, self._c_keep)

    def output(self, t: float) -> None:
        if self._ck is not None:
            self._c_out(self._c_ref)
        else:
            self.observe(t, self._k)
        self._k += 1

    def observe(self, t: float, k: int) -> None:
        u = self.u.tolist()
        x, y, vx, vy, xc, yc, S, fx, fy = u[:9]
        (md1, md2), (kd1, kd2) = self.Md, self.Kd
        ex, ey = x - xc, y - yc
        kin_d = 0.5 * (md1 * vx * vx + md2 * vy * vy)
        if self.kinetic == "plant":
            kin = u[9]
            Em = kin - kin_d
            if Em < self.min_Em:
                self.min_Em = Em
        else:
            kin = kin_d
        E = kin + 0.5 * (kd1 * ex * ex + kd2 * ey * ey)
        storage = E + S
        if self.E0 is None:
            self.E0, self.S0 = E, S
        self.storage = storage
        if storage > self.max_storage:
            self.max_storage = storage
        if S < self.min_S:
            self.min_S = S
        contact = self.contact
        contact.add(fx, fy, vx, vy)
        work = storage - (self.E0 + self.S0) + contact.energy
        self.work_m = work
        if work > self.max_work_m:
            self.max_work_m = work
        out = self.y
        out[0] = E
        out[1] = storage
        out[2] = contact.energy
        out[3] = work

    def tolerance(self) -> float:
        """The passivity tolerance, J."""
        if self.tolerance_J is not None:
            return float(self.tolerance_J)
        return self.tolerance_rel * (self.E0 + self.S0)

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if getattr(self, "E0", None) is None:
            return {}
        initial = self.E0 + self.S0
        margin = self.max_storage - initial
        tol = self.tolerance()
        out = {
            "E0_J": self.E0,
            "S0_J": self.S0,
            "initial_storage_J": initial,
            "max_storage_J": self.max_storage,
            "final_storage_J": self.storage,
            "passivity_margin_J": margin,
            "passivity_tolerance_J": tol,
            "passive": bool(margin <= tol),
            "min_S_J": self.min_S,
            "model_error_work_J": self.work_m,
            "max_model_error_work_J": self.max_work_m,
            "storage_kind": "E(4.1.16)+S" if self.kinetic == "impedance" else "E(4.3.1, with E_m)+S",
            **self.contact.metrics(),
        }
        if self.kinetic == "plant":
            out["min_E_m_J"] = self.min_Em
        return out


class AugmentedEnergyMonitor(CompiledStep, Monitor):
    """Augmented kinetic energy of PVFC (arm plus virtual flywheel) and its verdict.

    Ports
    -----
    inputs : kinetic_energy (J) of the plant; flywheel_energy (J) of the controller;
        with ``contact = true`` also fx, fy (N) force of the environment on the end
        effector and vx, vy (m/s) end-effector velocity.
    outputs : augmented_energy (J); energy_to_environment (J) = int -x_dot^T fe dt.

    Metrics
    -------
    augmented_energy_initial_J, passivity_margin_J (max of K_bar - K_bar(0)),
    passivity_tolerance_J, passive, augmented_energy_drift_rel (max |K_bar/K_bar(0) - 1|),
    balance_error_J (max |K_bar - K_bar(0) + energy_to_environment|); with contact also
    energy_to_environment_J, steady_contact_force_N, max_contact_force_N.

    ``kernel`` ("auto", "c", "python"): the step in compiled C
    (:mod:`hfcosim.control._arm_kernel`, same values) or in Python.
    """

    config_schema = {
        "contact": Field(bool, True, doc="whether force and velocity inputs are wired"),
        **_TOLERANCE_FIELDS,
    }

    _c_struct = Augmented

    def __init__(self, name: str, contact: bool = True, tolerance_rel: float = 0.01,
                 tolerance_J: float | None = None, settle_window: float = 0.5,
                 kernel: str = "auto", file: str | None = None) -> None:
        inputs = ["kinetic_energy", "flywheel_energy"]
        if contact:
            inputs += ["fx", "fy", "vx", "vy"]
        super().__init__(name, inputs, ["augmented_energy", "energy_to_environment"],
                         feedthrough=True)
        self.has_contact = bool(contact)
        self.tolerance_rel = float(tolerance_rel)
        self.tolerance_J = tolerance_J
        self.settle_window = float(settle_window)
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any], context: BuildContext) -> AugmentedEnergyMonitor:
        return cls(name, cfg["contact"], cfg["tolerance_rel"], cfg.get("tolerance_J"),
                   cfg["settle_window"], kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        super().setup(t0, h)
        self.contact = _ContactStats(h, self.settle_window) if self.has_contact else None
        self.K0 = None
        self.K_max = -math.inf
        self.max_dev = 0.0
        self.max_balance = 0.0
        self._attach()

    def _c_fill(self, s: Augmented) -> np.ndarray:
        s.contact = 1 if self.contact is not None else 0
        s.has_K0, s.K0 = 0, 0.0
        s.K_max, s.max_dev, s.max_balance = self.K_max, self.max_dev, self.max_balance
        stats = self.contact if self.contact is not None else _ContactStats(self.h, self.settle_window)
        return _stats_to_c(stats, s.stats)

    def _c_sync(self, s: Augmented) -> None:
        if s.has_K0:
            self.K0 = s.K0
        self.K_max, self.max_dev, self.max_balance = s.K_max, s.max_dev, s.max_balance
        if self.contact is not None:
            _stats_from_c(self.contact, s.stats, self._c_keep)

    def output(self, t: float) -> None:
        if self._ck is not None:
            self._c_out(self._c_ref)
        else:
            self.observe(t, self._k)
        self._k += 1

    def observe(self, t: float, k: int) -> None:
        u = self.u.tolist()
        K = u[0] + u[1]
        if self.K0 is None:
            self.K0 = K
        if K > self.K_max:
            self.K_max = K
        dev = abs(K - self.K0)
        if dev > self.max_dev:
            self.max_dev = dev
        env = 0.0
        if self.contact is not None:
            self.contact.add(u[2], u[3], u[4], u[5])
            env = self.contact.energy
        bal = abs(K - self.K0 + env)
        if bal > self.max_balance:
            self.max_balance = bal
        out = self.y
        out[0] = K
        out[1] = env

    def tolerance(self) -> float:
        """The passivity tolerance, J."""
        if self.tolerance_J is not None:
            return float(self.tolerance_J)
        return self.tolerance_rel * self.K0

    def metrics(self) -> dict[str, Any]:
        self._sync()
        if getattr(self, "K0", None) is None:
            return {}
        margin = self.K_max - self.K0
        tol = self.tolerance()
        out = {
            "augmented_energy_initial_J": self.K0,
            "passivity_margin_J": margin,
            "passivity_tolerance_J": tol,
            "passive": bool(margin <= tol),
            # relative to K_bar(0): undefined when the system starts with no augmented energy (None in
            # metrics.json, and augmented_energy_drift_rel_undefined says so); the absolute drift is kept
            "augmented_energy_drift_rel": self.max_dev / self.K0 if self.K0 > 0 else None,
            "augmented_energy_drift_rel_undefined": not self.K0 > 0,
            "augmented_energy_drift_J": self.max_dev,
            "balance_error_J": self.max_balance,
            "storage_kind": "augmented kinetic energy (4.1.12)",
        }
        if self.contact is not None:
            out.update(self.contact.metrics())
        return out


PassivityMonitor._c_classes = (PassivityMonitor,)
AugmentedEnergyMonitor._c_classes = (AugmentedEnergyMonitor,)
