"""Reference sources: impedance-centre paths and set points."""

from __future__ import annotations

import math

from ..config import Field
from ..cosim.component import Component
from ._arm_kernel import KERNEL_FIELD, CompiledStep, Ramp
from collections.abc import Sequence
from typing import Any

__all__ = ["Ramp2D"]


class Ramp2D(CompiledStep, Component):
    """A point that moves from ``start`` to ``end`` and then holds.

    The motion starts at ``t_start`` and lasts ``duration`` seconds with the smooth
    profile s(tau) = (1 - cos(pi tau)) / 2, tau in [0, 1] (zero velocity at both ends).

    Ports
    -----
    outputs : x, y (m) position; vx, vy (m/s) velocity.

    ``kernel`` ("auto", "c", "python") chooses the compiled step
    (:mod:`hfcosim.control._arm_kernel`, same values; parameters read at setup) or Python.
    """

    config_schema = {
        "start": Field("vector", length=2, doc="initial point, m"),
        "end": Field("vector", length=2, doc="final point, m"),
        "t_start": Field(float, 0.0, ge=0.0, doc="start of the motion, s"),
        "duration": Field(float, 1.0, gt=0.0, doc="duration of the motion, s"),
        "kernel": KERNEL_FIELD,
    }
    stateful = False
    _c_struct = Ramp

    def __init__(self, name: str, start: Sequence[float], end: Sequence[float], t_start: float = 0.0,
                 duration: float = 1.0, kernel: str = "auto", file: str | None = None) -> None:
        super().__init__(name, [], ["x", "y", "vx", "vy"], feedthrough=False)
        self.start, self.end = tuple(start), tuple(end)
        self.t_start, self.duration = float(t_start), float(duration)
        self._file = file
        self.kernel = self._check_kernel(kernel, file)

    @classmethod
    def from_config(cls, name: str, cfg: dict[str, Any], context: Any) -> Ramp2D:
        return cls(name, cfg["start"], cfg["end"], cfg["t_start"], cfg["duration"],
                   kernel=cfg.get("kernel", "auto"), file=context.file)

    def setup(self, t0: float, h: float) -> None:
        self._attach()

    def _c_fill(self, s: Ramp) -> None:
        (s.x0, s.y0), (s.x1, s.y1) = self.start, self.end
        s.t_start, s.duration = self.t_start, self.duration

    def _c_sync(self, s: Ramp) -> None:
        pass

    def output(self, t: float) -> None:
        ck = self._ck
        if ck is not None:
            ck.t = t
            self._c_out(self._c_ref)
            return
        tau = min(max((t - self.t_start) / self.duration, 0.0), 1.0)
        s = 0.5 * (1.0 - math.cos(math.pi * tau))
        ds = 0.5 * math.pi * math.sin(math.pi * tau) / self.duration if 0.0 < tau < 1.0 else 0.0
        (x0, y0), (x1, y1) = self.start, self.end
        y = self.y
        y[0] = x0 + s * (x1 - x0)
        y[1] = y0 + s * (y1 - y0)
        y[2] = ds * (x1 - x0)
        y[3] = ds * (y1 - y0)


Ramp2D._c_classes = (Ramp2D,)
