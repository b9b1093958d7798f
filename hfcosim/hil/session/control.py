"""The host side alone (``hfcosim control``): :class:`ControlSession`, on a bus shared with another process.

Imports hal and the session's host side, base and outputs.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from hal.devices import HardwareState
from hal.errors import HalTimeoutError

from ..errors import HILError
from ..timing import lockstep_free
from .base import Session, make_timer, open_session_bus
from .host import HostSide
from .outputs import fault_report, fault_summary, plot_latency, rows_array, write_cycles, write_events

__all__ = ["ControlSession"]

#: How long one start-up probe waits for every device before it sends NMT again, s.  An
#: emulator that answers after the probe has given up takes the next NMT for the end of the
#: probe and the two sides fall out of step, so this is generous: a busy machine (or an
#: emulated CPU) may take a second or more to answer the first time.
_PROBE_S = 2.0


class ControlSession(Session):
    """The host side alone (``hfcosim control``), on a bus shared with another process.

    Start-up: activate and wait until every device answers (re-sending NMT start while
    they do not, up to ``startup_timeout_s``), then deactivate and activate again so that
    the emulators restart at cycle 0 (the emulate side rebuilds them on the NMT
    pre-operational that ends the probe), then run.
    """

    role = "control"

    def __init__(self, cfg: Any, mode: str, outdir: Path) -> None:
        super().__init__(cfg, mode, outdir)
        self.bus = open_session_bus(cfg)
        try:
            # lockstep: simulation time; real time: one monotonic clock for sent and received
            # frames, so that the log's timestamps never run backwards
            clock = self.clock if mode == "lockstep" else time.perf_counter
            self.host = HostSide(cfg, self.bus, outdir / cfg.run["log"], clock=clock,
                                 defer_log=(mode == "realtime"))
        except BaseException:
            self.bus.shutdown()
            raise
        self.timer = make_timer(cfg, self.h, self.n_cycles, mode)
        rt = cfg.run.get("read_timeout_s")
        self.read_timeout = rt if rt is not None else (0.5 * self.h if mode == "realtime" else 1.0)
        self.safe_flags = np.zeros(self.n_cycles, dtype=bool)
        self._sent_rows = []
        self.driver_names = list(self.host.actuators)
        self.startup_s = math.nan

    def start(self, t0: float, h: float) -> None:
        hw = self.host.hw
        begin = time.monotonic()
        deadline = begin + self.cfg.run["startup_timeout_s"]
        while True:
            try:
                self.host.activate()   # CiA 402 drives: the SDO configure step, which times out while none answers
                hw.wait_for_devices(timeout=_PROBE_S)
                break
            except (HalTimeoutError, HILError) as exc:
                if isinstance(exc, HILError) and not isinstance(exc.__cause__, HalTimeoutError):
                    raise
                if hw.lifecycle_state == "active":
                    hw.deactivate()
                if time.monotonic() >= deadline:
                    raise HILError(f"{exc}; no answer within startup_timeout_s = "
                                   f"{self.cfg.run['startup_timeout_s']:g} s: is `hfcosim emulate` "
                                   f"running on the same bus?") from None
        hw.deactivate()
        time.sleep(0.2)   # let the probe's last frames arrive; activate() discards them
        self.host.run_event_start = len(self.host.events)
        self.host.activate()
        self.startup_s = time.monotonic() - begin

    def read_cycle(self, t: float) -> HardwareState | None:
        k = self.k
        self.t = t
        if k == 0:
            self._start_clock()
        self.timer.release(k)
        self.host.sync()
        state = self.host.read(self.read_timeout)
        if k < self.n_cycles:
            self.safe_flags[k] = self.host.safe
        return state

    def write_cycle(self, t: float, values: Mapping[str, float]) -> list[float]:
        k = self.k
        self.host.write(values, k)
        self.timer.commands_sent(k)
        if self.host.flush_log is not None:
            self.host.flush_log()
        if k < self.n_cycles:
            self._sent_rows.append(self.host.sent_efforts())
        self.k = k + 1
        return []

    @property
    def sent(self) -> np.ndarray:
        return rows_array(self._sent_rows, len(self.driver_names))

    def finish(self) -> None:
        self._finish_paced(self.host)

    def _close_resources(self) -> None:
        self.host.hw.shutdown()
        self.bus.shutdown()

    def metrics(self) -> dict[str, Any]:
        if self._metrics is not None:
            return self._metrics
        self.finish()
        cycles = self.k
        out = {"hil_mode": self.mode, "hil_role": "control", "hil_cycles": cycles,
               "startup_s": self.startup_s}
        out.update(self.host.metrics(cycles * self.h))
        out.update(lockstep_free(self.timer.stats(), self.mode))
        out.update(self._scheduling_metrics())
        if self.wall_start is not None and cycles:
            out["hil_cycles_per_s"] = cycles / max(self.wall_end - self.wall_start, 1e-12)
        events = self.host.events[self.host.run_event_start:]
        report = fault_report(None, events, self.cfg, self.safe_flags, cycles)
        summary = fault_summary(report, None)
        summary["fault_injections_note"] = ("the injector runs in the emulate process (its metrics.json); "
                                            "here a fault counts as injected from its start_cycle")
        out.update(summary)
        self._metrics = out
        return out

    def extra_files(self, outdir: Path, plots: bool = True) -> list[Path]:
        events = self.host.events[self.host.run_event_start:]
        written = [write_events(outdir / "events.csv", events)]
        written.append(write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, self.k, self.timer.latency,
                                    self.safe_flags, self.driver_names, self.sent, None))
        if plots and self.k:
            written.append(plot_latency(outdir / "hil_latency.png", self.timer, self.k, self.mode))
        return written
