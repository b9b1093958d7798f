"""The monitor base: components that watch signals and report figures in metrics.json.

A monitor has inputs and (optionally) outputs like any component; the master calls its
``output(t)`` once per macro step after its sources, so a monitor integrates with the
trapezoidal rule over the communication grid and reports in ``metrics()``.
"""

from __future__ import annotations

from .component import Component

__all__ = ["Monitor"]


class Monitor(Component):
    """Base of monitors: sees each grid point once, in order, through :meth:`observe`."""

    stateful = False

    def setup(self, t0: float, h: float) -> None:
        self.h = h
        self._k = 0

    def output(self, t: float) -> None:
        self.observe(t, self._k)
        self._k += 1

    def observe(self, t: float, k: int) -> None:
        """Called at every grid time ``t = t0 + k h`` with ``self.u`` current."""
