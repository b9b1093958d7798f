"""The contact monitor: contact force, penetration and the energy exchanged with a wall."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from typing import TYPE_CHECKING, Any, Mapping

from ..config import Field
from ..control._arm_kernel import KERNEL_FIELD, CompiledStep, Contact, fill_stats, stats_recent
from ..cosim.monitor import Monitor

if TYPE_CHECKING:
    from ..cosim.registry import BuildContext

__all__ = ["ContactMonitor"]


class ContactMonitor(CompiledStep, Monitor):
    """Contact force, penetration and energy exchanged with the environment.

    Ports
    -----
    inputs : fx, fy (N) force of the environment on the robot, world frame; vx, vy (m/s)
        velocity of the contact point; penetration (m).
    outputs : energy_to_environment (J) = integral of -(f . v) dt, the energy the
        robot has delivered to the environment so far.

    Metrics
    -------
    steady_contact_force_N : mean |f| over the last ``settle_window`` seconds.
    max_contact_force_N, max_penetration_m, energy_to_environment_J.

    ``kernel`` ("auto", "c", "python"): the step in compiled C
    (:mod:`hfcosim.control._arm_kernel`, same values) or in Python.
    """

    config_schema = {
        "settle_window": Field(float, 0.5, gt=0.0, doc="window at the end of the run over "
                                                       "which the steady force is averaged, s"),
        "kernel": KERNEL_FIELD,
    }
    _c_struct = Contact

    def __init__(self, name: str, settle_window: float = 0.5, kernel: str = "auto",
                 file: str | None = None) -> None:
        super().__init__(name, ["fx", "fy", "vx", "vy", "penetration"],
                         ["energy_to_environment"], feedthrough=True)
        self.settle_window = float(settle_window)
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any], context: BuildContext) -> ContactMonitor:
        return cls(name, cfg["settle_window"], kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        super().setup(t0, h)
        self.energy = 0.0
        self._power = None
        self.max_force = 0.0
        self.max_penetration = 0.0
        self._recent = deque(maxlen=max(1, int(round(self.settle_window / h))))
        self._attach()

    def _c_fill(self, s: Contact) -> np.ndarray:
        s.max_penetration = self.max_penetration
        return fill_stats(s.stats, self, self.h, self._recent.maxlen, hypot_force=True)

    def _c_sync(self, s: Contact) -> None:
        st = s.stats
        self.energy = st.energy
        self._power = st.power if st.has_power else None
        self.max_force = st.max_force
        self.max_penetration = s.max_penetration
        self._recent = stats_recent(st, self._c_keep)

    def output(self, t: float) -> None:
        if self._ck is not None:
            self._c_out(self._c_ref)
            self._k += 1
            return
        self.observe(t, self._k)
        self._k += 1

    def observe(self, t: float, k: int) -> None:
        fx, fy, vx, vy, pen = self.u.tolist()
        power = -(fx * vx + fy * vy)
        if self._power is not None:
            self.energy += 0.5 * (self._power + power) * self.h
        self._power = power
        force = math.hypot(fx, fy)
        self.max_force = max(self.max_force, force)
        self.max_penetration = max(self.max_penetration, pen)
        self._recent.append(force)
        self.y[0] = self.energy

    def metrics(self) -> dict[str, float]:
        self._sync()
        if not getattr(self, "_recent", None):
            return {}
        return {
            "steady_contact_force_N": sum(self._recent) / len(self._recent),
            "max_contact_force_N": self.max_force,
            "max_penetration_m": self.max_penetration,
            "energy_to_environment_J": self.energy,
        }


ContactMonitor._c_classes = (ContactMonitor,)
