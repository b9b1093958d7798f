"""Cycle pacing and latency statistics of HIL runs.

A cycle ``k`` is *released* at ``wall0 + k * period`` in real time (as fast as possible in
lockstep: when the master reaches it); its *latency* is the wall-clock time from the
release to the moment the command frames are on the bus, and the cycle misses its
deadline when the latency exceeds ``deadline`` (default: the period).  Measuring from the
scheduled release, not from the actual start, counts a late start against the cycle.
"""

from __future__ import annotations

import gc
import os
import math
import time

from typing import Any

import numpy as np

__all__ = ["CycleTimer", "latency_stats", "lockstep_free", "RealtimeScheduling"]

#: Figures that only mean something against a wall clock (left out of lockstep metrics).
WALL_CLOCK_ONLY = ("deadline_misses", "deadline_us", "late_releases")


def lockstep_free(stats: dict[str, Any], mode: str) -> dict[str, Any]:
    """``stats`` without the deadline figures when ``mode`` is ``"lockstep"``.

    A lockstep cycle has no release time: its latency is processing time, and a deadline
    miss would say nothing about the run.
    """
    if mode == "lockstep":
        return {k: v for k, v in stats.items() if k not in WALL_CLOCK_ONLY}
    return stats


def latency_stats(latency_s: np.ndarray, deadline_s: float) -> dict[str, float]:
    """p50 / p99 / max (us) and deadline misses of the finite entries of ``latency_s``."""
    lat = np.asarray(latency_s, dtype=float)
    lat = lat[np.isfinite(lat)]
    if not len(lat):
        return {"latency_p50_us": math.nan, "latency_p99_us": math.nan, "latency_max_us": math.nan,
                "latency_mean_us": math.nan, "deadline_misses": 0, "cycles_timed": 0}
    us = lat * 1e6
    return {"latency_p50_us": float(np.percentile(us, 50)), "latency_p99_us": float(np.percentile(us, 99)),
            "latency_max_us": float(us.max()), "latency_mean_us": float(us.mean()),
            "deadline_misses": int(np.count_nonzero(lat > deadline_s)), "cycles_timed": int(len(lat))}


class CycleTimer:
    """Releases cycles (wall-clock paced in real time) and records their latency.

    Parameters
    ----------
    period : float
        Control period, s.
    cycles : int
        Number of cycles to record.
    realtime : bool
        Pace the releases by the wall clock; otherwise a cycle is released when reached.
    deadline : float, optional
        Latency above which a cycle misses its deadline, s (default ``period``).
    spin : float or None
        Sleep until ``spin`` seconds before each release, then busy-wait; None (default):
        busy-wait the whole time between cycles.  Sleeping frees the CPU but costs
        latency: the wake-up jitter of Linux is 50-100 us, and on a virtual machine the
        cycles after a sleep run slower (cold caches, an idle vCPU): measured p50 200 us
        sleeping vs 150 us spinning for the PRIC case.
    freeze_gc : bool
        Real time: collect, freeze and disable Python's cyclic garbage collector from
        :meth:`start` to :meth:`stop` (reference counting still frees everything
        acyclic; a gen-2 collection would otherwise stall a cycle by milliseconds).
    """

    def __init__(self, period: float, cycles: int, realtime: bool = False, deadline: float | None = None,
                 spin: float | None = None, freeze_gc: bool = True) -> None:
        self.period = float(period)
        self.realtime = bool(realtime)
        self.deadline = float(deadline) if deadline is not None else self.period
        self.spin = None if spin is None else float(spin)
        self.freeze_gc = freeze_gc and self.realtime
        self.latency = np.full(int(cycles), np.nan)
        self.late_releases = 0
        self._release = 0.0
        self._wall0 = None
        self._gc_was_enabled = None

    def start(self, delay: float | None = None) -> None:
        """Fix the time origin: cycle 0 is released ``delay`` seconds from now (default one period)."""
        if self.freeze_gc and self._gc_was_enabled is None:
            self._gc_was_enabled = gc.isenabled()
            gc.collect()
            gc.freeze()
            gc.disable()
        self._wall0 = time.perf_counter() + (self.period if delay is None else delay)

    def release(self, k: int) -> None:
        """Wait for the release of cycle ``k`` (real time) and mark it."""
        if not self.realtime:
            self._release = time.perf_counter()
            return
        if self._wall0 is None:
            self.start()
        target = self._wall0 + k * self.period
        now = time.perf_counter()
        remaining = target - now
        if remaining < 0:
            self.late_releases += 1
        elif self.spin is not None and remaining > self.spin:
            time.sleep(remaining - self.spin)
        while time.perf_counter() < target:
            pass
        self._release = target

    def commands_sent(self, k: int) -> None:
        """Mark cycle ``k``'s command frames as sent (records its latency)."""
        if 0 <= k < len(self.latency):
            self.latency[k] = time.perf_counter() - self._release

    def stop(self) -> None:
        """Restore the garbage collector (idempotent)."""
        if self._gc_was_enabled is not None:
            gc.unfreeze()
            if self._gc_was_enabled:
                gc.enable()
            self._gc_was_enabled = None

    def stats(self) -> dict[str, float]:
        """Latency figures (see :func:`latency_stats`) plus the deadline in us."""
        out = latency_stats(self.latency, self.deadline)
        out["deadline_us"] = self.deadline * 1e6
        out["late_releases"] = self.late_releases
        return out


class RealtimeScheduling:
    """Optional real-time scheduling of the calling thread for a real-time run (Linux).

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority 1..99; 0 keeps the normal scheduler.
    cpus : sequence of int, optional
        CPU affinity during the run.

    :meth:`apply` records what could be applied (``applied``, ``note``; a missing
    permission is a note, not an error); :meth:`restore` undoes it.  With SCHED_FIFO the
    kernel's RT throttling (``sched_rt_runtime_us``, usually 95 %) still leaves the other
    tasks some time; the cycle sleeps between releases, so it stays far below that.
    """

    def __init__(self, priority: int = 0, cpus: list[int] | None = None) -> None:
        self.priority = int(priority)
        self.cpus = list(cpus) if cpus else None
        self.applied = {}
        self.note = ""
        self._saved = None

    def apply(self) -> "RealtimeScheduling":
        saved = {}
        notes = []
        if self.cpus:
            try:
                saved["affinity"] = os.sched_getaffinity(0)
                os.sched_setaffinity(0, self.cpus)
                self.applied["cpus"] = sorted(self.cpus)
            except (AttributeError, OSError, ValueError) as exc:
                notes.append(f"cpu affinity {self.cpus} not applied: {exc}")
        if self.priority > 0:
            try:
                saved["policy"] = (os.sched_getscheduler(0), os.sched_getparam(0))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
                self.applied["sched_fifo_priority"] = self.priority
            except (AttributeError, OSError) as exc:
                notes.append(f"SCHED_FIFO priority {self.priority} not applied: {exc}")
        self._saved = saved
        self.note = "; ".join(notes)
        return self

    def restore(self) -> None:
        saved, self._saved = self._saved, None
        if not saved:
            return
        if "policy" in saved:
            try:
                os.sched_setscheduler(0, saved["policy"][0], saved["policy"][1])
            except OSError:
                pass
        if "affinity" in saved:
            try:
                os.sched_setaffinity(0, saved["affinity"])
            except OSError:
                pass
