"""Host and emulators in one process (``hfcosim hil``): :class:`InProcessSession`, lockstep or real time.

The cycle of an in-process run, ``k`` with ``t = t0 + k h``, in this order (the runner
declares it: :func:`hfcosim.hil.rewire.cycle_order`)::

    hil_in.output(t):  release k; SYNC; emulators answer (sampling the plant at t); read
    ctrl.output(t):    the controller, from the device states only
    hil_out.output(t): write (command frames); emulators take the commands; advance to t + h
    master:            plant FMUs advance over [t, t + h) with the drivers' applied efforts

Imports hal and the session's sides, base and outputs.
"""

from __future__ import annotations

import dataclasses
import os
import uuid
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from hal.bus import open_bus
from hal.devices import HardwareInterface, HardwareState
from hal.errors import HalError
from hal.lockstep import FusedLockstep

from ..errors import HILError
from ..timing import lockstep_free
from .base import Session, make_timer, open_session_bus
from .compiled import CompiledLockstep
from .device import DeviceSide
from .host import HostSide
from .outputs import fault_report, fault_summary, plot_latency, rows_array, write_cycles, write_events

__all__ = ["InProcessSession", "warm_up"]


def warm_up(cfg: Any, u: np.ndarray, sample_index: Mapping[tuple[str, str], int], cycles: int = 64) -> None:
    """Run the hal cycle on a private bus with throwaway devices before a real-time run.

    The first cycles of a process run cold code (Python specialises bytecode on first
    executions; caches are cold): the first real-time cycle took 0.6-1.2 ms.  This runs
    ``cycles`` lockstep cycles of the same code on separate host and emulator objects on a
    private loopback channel, sampling a copy of the plant outputs and commanding the safe
    setpoints: nothing of it reaches the run's bus, devices, counters or log.
    """
    system = dataclasses.replace(cfg.system, check_bus_load=False)
    channel = f"warm-up-{uuid.uuid4().hex[:12]}"
    private = {"interface": "loopback", "channel": channel, "fd": system.fd, "copy": False}
    host_bus, dev_bus = open_bus(private), open_bus(private)
    hw = HardwareInterface(system, bus=host_bus)
    device = None
    try:
        hw.configure()
        device = DeviceSide(dataclasses.replace(cfg, system=system), dev_bus, np.array(u, dtype=float),
                            sample_index, None)
        device.advance(0.0)
        hw.activate(poll=device.poll)
        safe = {n: d.safe_effort for n, d in hw.actuators.items()}
        h = 1.0 / system.rate_hz
        for k in range(cycles):
            hw.sync()
            device.poll()
            hw.read()
            hw.write(safe)
            device.poll()
            device.advance((k + 1) * h)
    except HalError:
        pass
    finally:
        if device is not None:
            device.shutdown()
        hw.shutdown()
        host_bus.shutdown()
        dev_bus.shutdown()


class InProcessSession(Session):
    """Host and emulators in one process (``hfcosim hil``): lockstep or real time.

    Parameters
    ----------
    cfg : HILConfig
    mode : {"lockstep", "realtime"}
    outdir : Path
        Run folder (the CAN log goes there).
    """

    role = "hil"

    def __init__(self, cfg: Any, mode: str, outdir: Path) -> None:
        super().__init__(cfg, mode, outdir)
        suffix = uuid.uuid4().hex[:12]
        self.host_bus = open_session_bus(cfg, in_process_peer=True, channel_suffix=suffix)
        self.device_bus = None
        self.host = None
        self.device = None
        try:
            self.device_bus = open_session_bus(cfg, in_process_peer=True, channel_suffix=suffix)
            # lockstep: simulation time; real time: one monotonic clock for sent and received
            # frames, so that the log's timestamps never run backwards
            clock = self.clock if mode == "lockstep" else time.perf_counter
            self.host = HostSide(cfg, self.host_bus, outdir / cfg.run["log"], clock=clock,
                                 defer_log=(mode == "realtime"))
        except BaseException:
            self._close_resources()
            raise
        self.timer = make_timer(cfg, self.h, self.n_cycles, mode)
        self.safe_flags = np.zeros(self.n_cycles, dtype=bool)
        self._sent_rows = []
        self._applied_rows = []
        self.driver_names = list(self.host.actuators)
        #: lockstep: the fused regular cycles (hal.lockstep), or None and why not
        self.fused: FusedLockstep | None = None
        self.fused_off: str | None = None if mode == "lockstep" else "real time"
        #: lockstep: the fused cycles compiled (CompiledLockstep), or None and why not
        self.engine: CompiledLockstep | None = None
        self.engine_off: str | None = None if mode == "lockstep" else "real time"

    def start(self, t0: float, h: float, u: np.ndarray, sample_index: Mapping[tuple[str, str], int]) -> None:
        """Create the emulators (sampling ``u``), activate the host, start the clock."""
        if abs(h - self.h) > 1e-12 or abs(t0 - self.t0) > 1e-12:
            raise HILError(f"the master runs t0 = {t0}, h = {h}, the session expected {self.t0}, {self.h}")
        if self.mode == "realtime":
            warm_up(self.cfg, u, sample_index)
        self.device = DeviceSide(self.cfg, self.device_bus, u, sample_index, self.cfg.faults)
        self.device.advance(t0)
        self.host.activate(poll=self.device.poll)
        if self.mode == "lockstep":
            if os.environ.get("HFCOSIM_HIL_FUSED", "").lower() in ("off", "0", "no"):
                self.fused_off = "HFCOSIM_HIL_FUSED=off"
            else:
                self.fused, self.fused_off = FusedLockstep.build(self.host.hw, self.device.emus, self.host.log)
            if self.fused is not None and self.device.tracking:
                self.engine_off = "a fault injector is configured (its tracker reads the emulators each cycle)"
            elif self.fused is not None:
                self.engine, self.engine_off = CompiledLockstep.build(self.fused, u, sample_index, self.cfg.devices)
                if self.engine is not None:
                    self._engine_drivers = self.engine.applied_of([e.name for e in self.device.drivers])
                    self._engine_applied = self.engine.applied_of([e.name for e in self.device.effort_emulators])
            else:
                self.engine_off = "no fused cycles"

    def read_cycle(self, t: float) -> HardwareState | None:
        """SYNC, the emulators answer, the host reads: the HardwareState of cycle k."""
        k = self.k
        self.t = t
        if k == 0:   # the other components' setup is done: start the clock here
            self._start_clock()
        self.timer.release(k)
        host = self.host
        for fast in (self.engine, self.fused):   # compiled, then Python fused, then ordinary
            if fast is not None:
                state = host.read_fused(fast, t)
                if state is not None:
                    if k < self.n_cycles:
                        self.safe_flags[k] = False
                    return state
        host.sync()
        device = self.device
        device.poll()
        if device.tracking:
            device.tracker.update(k)
        state = host.read(0.0)
        if k < self.n_cycles:
            self.safe_flags[k] = host.safe
        return state

    def write_cycle(self, t: float, values: Mapping[str, float]) -> list[float]:
        """Command frames, the drivers take them, the emulators advance to t + h: applied efforts."""
        k = self.k
        host, device = self.host, self.device
        engine, fused = self.engine, self.fused
        if engine is not None and engine.active:
            if host.touches_hardware(values):   # (the safe state is entered on current hal objects)
                engine.leave()
            commands = host.checked(values, k)
            if host.safe or not engine.active or not engine.write(self.t, commands):
                engine.leave()
                host.send(commands, fused, self.t)
                return self._after_write(t, k)
            self.timer.commands_sent(k)
            if not engine.advance(t + self.h):   # (it has left: the hal objects are current)
                device.advance(t + self.h)
                return self._rows(k, device.applied())
            if k < self.n_cycles:
                self._sent_rows.append(engine.sent_efforts())
                self._applied_rows.append(tuple(self._engine_drivers()))
            self.k = k + 1
            return self._engine_applied()
        host.write(values, k, fused, self.t)
        return self._after_write(t, k)

    def _after_write(self, t: float, k: int) -> list[float]:
        """The rest of an ordinary (or Python fused) write_cycle after the commands went out."""
        host, device, fused = self.host, self.device, self.fused
        self.timer.commands_sent(k)
        if host.flush_log is not None:
            host.flush_log()
        device.poll()   # (after fused commands the emulators' queue is empty)
        if fused is None or not fused.advance(t + self.h):
            device.advance(t + self.h)
        if device.tracking:
            device.tracker.update(k)
        return self._rows(k, device.applied())

    def _rows(self, k: int, applied: list[float]) -> list[float]:
        if k < self.n_cycles:
            self._sent_rows.append(self.host.sent_efforts())
            self._applied_rows.append(self.device.driver_efforts())
        self.k = k + 1
        return applied

    @property
    def sent(self) -> np.ndarray:
        """Setpoints sent per cycle and driver (N m or N), shape (cycles, drivers)."""
        return rows_array(self._sent_rows, len(self.driver_names))

    @property
    def applied_log(self) -> np.ndarray:
        """Efforts applied by the emulated drivers per cycle, shape (cycles, drivers)."""
        return rows_array(self._applied_rows, len(self.driver_names))

    def catch_up(self) -> None:
        """Bring the hal objects (``host.hw``, its devices, ``device.emus``) up to date: while the
        compiled lockstep runs they are behind (its state is written back before every ordinary
        phase, the metrics and the end of the run, and by this call)."""
        if self.engine is not None:
            self.engine.leave()

    def finish(self) -> None:
        if self.engine is not None:
            self.engine.leave()
        self._finish_paced(self.host)

    def _close_resources(self) -> None:
        engine = getattr(self, "engine", None)   # (None when the session's set-up failed)
        if engine is not None:
            engine.leave()
        if self.device is not None:
            self.device.shutdown()
        if self.host is not None:
            self.host.hw.shutdown()
        for bus in (self.host_bus, self.device_bus):
            if bus is not None:
                bus.shutdown()

    def metrics(self) -> dict[str, Any]:
        """The HIL figures for metrics.json (see docs/hil.md)."""
        if self._metrics is not None:
            return self._metrics
        self.finish()
        cycles = self.k
        duration = cycles * self.h
        out = {"hil_mode": self.mode, "hil_cycles": cycles}
        out.update(self.host.metrics(duration))
        out.update(lockstep_free(self.timer.stats(), self.mode))
        out.update(self._scheduling_metrics())
        if self.mode == "lockstep":
            out["hil_fused_phases"] = self.fused.cycles if self.fused is not None else 0
            if self.fused_off is not None:
                out["hil_fused_off"] = self.fused_off
            out["hil_compiled_phases"] = self.engine.phases if self.engine is not None else 0
            if self.engine_off is not None:
                out["hil_compiled_off"] = self.engine_off
        if self.wall_start is not None and self.wall_end is not None and cycles:
            out["hil_cycles_per_s"] = cycles / max(self.wall_end - self.wall_start, 1e-12)
        tracker = self.device.tracker if self.device is not None else None
        report = fault_report(tracker, self.host.events, self.cfg, self.safe_flags)
        out.update(fault_summary(report, tracker))
        self._metrics = out
        return out

    def extra_files(self, outdir: Path, plots: bool = True) -> list[Path]:
        written = [write_events(outdir / "events.csv", self.host.events)]
        written.append(write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, self.k, self.timer.latency,
                                    self.safe_flags, self.driver_names, self.sent, self.applied_log))
        if plots and self.k:
            written.append(plot_latency(outdir / "hil_latency.png", self.timer, self.k, self.mode))
        return written
