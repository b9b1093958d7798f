"""What every HIL session shares: the cycle count, the clock, scheduling, the bus and the timer.

A session is created by the runner before the System is built, reached by the bridge
components (through :mod:`.registry`) during the run, and asked for its metrics and extra
files at the end.  Imports hal (bus), hfcosim.hil (errors, timing) only.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import can
from hal.bus import open_bus

from ..errors import hal_errors
from ..timing import CycleTimer, RealtimeScheduling

__all__ = ["Session", "open_session_bus", "make_timer"]


def open_session_bus(cfg: Any, in_process_peer: bool = False,
                     channel_suffix: str | None = None) -> can.BusABC:
    """A bus endpoint for the system of ``cfg`` (loopback / python-can virtual / any interface).

    In one process (``in_process_peer``) interface ``virtual`` opens hal's ``loopback``
    interface unless ``[hil] virtual_bus = "python-can"``; ``channel_suffix`` makes the
    channel private to one run.
    """
    bus_cfg = dict(cfg.system.bus)
    interface = bus_cfg.get("interface") or "virtual"
    if interface == "virtual" and channel_suffix is not None:
        bus_cfg["channel"] = f"{bus_cfg.get('channel') or 'hil'}-{channel_suffix}"
    if interface == "virtual" and in_process_peer and cfg.run["virtual_bus"] == "loopback":
        bus_cfg = {"interface": "loopback", "channel": bus_cfg.get("channel") or "hil", "fd": cfg.system.fd,
                   "copy": False}
    with hal_errors(cfg.file, "hal"):
        return open_bus(bus_cfg)


def make_timer(cfg: Any, h: float, n: int, mode: str) -> CycleTimer:
    """The cycle timer of a run of ``n`` cycles of ``h`` s (real time paced, or lockstep)."""
    deadline = cfg.run.get("deadline_us")
    spin = cfg.run.get("spin_us")
    if spin is None and mode == "realtime" and cfg.run["realtime_priority"] > 0:
        spin = 0.5 * h * 1e6   # SCHED_FIFO must sleep: a FIFO loop that never does is RT-throttled
    return CycleTimer(h, n, realtime=(mode == "realtime"),
                      deadline=None if deadline is None else deadline * 1e-6,
                      spin=None if spin is None else spin * 1e-6, freeze_gc=cfg.run["freeze_gc"])


class Session:
    """What the in-process, control and emulate sessions share: cycles, records, metrics."""

    role = "session"
    timer: CycleTimer

    def __init__(self, cfg: Any, mode: str, outdir: Path) -> None:
        self.cfg = cfg
        self.mode = mode
        self.outdir = outdir
        sc = cfg.scenario["scenario"]
        self.t0 = float(sc["start_time"])
        self.h = float(sc["step"])
        self.n_cycles = int(round((float(sc["stop_time"]) - self.t0) / self.h)) + 1
        self.k = 0
        self.t = self.t0
        self._closed = False
        self._finished = False
        self._metrics = None
        self.wall_start = None
        self.wall_end = None
        cpus = cfg.run.get("cpus")
        self.scheduling = RealtimeScheduling(cfg.run["realtime_priority"] if mode == "realtime" else 0,
                                             [int(c) for c in cpus] if cpus and mode == "realtime" else None)

    def _start_clock(self) -> None:
        """Cycle 0: every component is set up; apply real-time scheduling, start the clock."""
        self.scheduling.apply()
        self.wall_start = time.perf_counter()
        self.timer.start(delay=0.0)

    def _scheduling_metrics(self) -> dict[str, Any]:
        out = {}
        if self.scheduling.applied:
            out["realtime_scheduling"] = self.scheduling.applied
        if self.scheduling.note:
            out["realtime_scheduling_note"] = self.scheduling.note
        return out

    def clock(self) -> float:
        """Simulation time of the current cycle (log timestamps in lockstep)."""
        return self.t

    def close(self) -> None:
        """Finish, then release the buses and devices (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.finish()
        finally:
            self._close_resources()

    def _close_resources(self) -> None:
        pass

    def finish(self) -> None:
        pass

    def _finish_paced(self, host: Any = None) -> None:
        """Finish a paced side once: stop the cycle timer, restore the scheduling, finish ``host``."""
        if self._finished:
            return
        self._finished = True
        self.wall_end = time.perf_counter()
        self.timer.stop()
        self.scheduling.restore()
        if host is not None:
            host.finish()

    def metrics(self) -> dict[str, Any]:
        return {}

    def extra_files(self, outdir: Path, plots: bool = True) -> list[Path]:
        return []
