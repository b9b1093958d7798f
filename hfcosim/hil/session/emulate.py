"""The plant side alone (``hfcosim emulate``): :class:`EmulateSession`, stepped by the host's SYNC.

Imports hal and the session's device side, base, outputs and the logged bus.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from hal.busload import frames_bus_time
from hal.devices import system_bus_load
from hal.protocol import NMT_ID, SYNC_ID

from ..canlog import LoggedBus, open_run_log
from ..errors import HILError, HostStoppedError
from .base import Session, open_session_bus
from .device import DeviceSide
from .outputs import rows_array, write_cycles

__all__ = ["EmulateSession"]


class EmulateSession(Session):
    """The plant side alone (``hfcosim emulate``): the plant steps once per SYNC of the host.

    Each cycle: wait for the SYNC (``sync_timeout_s``), let the emulators answer with
    samples of the plant, wait for the command frames of every driver (until the next
    SYNC or ``command_timeout_s``), take them, advance the emulators, and give the
    applied efforts to the plant for its step.  Every frame sent and received is logged.
    """

    role = "emulate"

    def __init__(self, cfg: Any, mode: str, outdir: Path) -> None:
        super().__init__(cfg, mode, outdir)
        self.log = open_run_log(outdir / cfg.run["log"])
        self.frames = self.log
        try:
            self.bus = LoggedBus(open_session_bus(cfg), [self.log], clock=self.clock)
        except BaseException:
            self.log.stop()
            raise
        self.device = None
        self._probe = None
        self._pending_sync = None
        self.missing_commands = 0
        self.probe_cycles = 0
        self._applied_rows = []
        self.driver_names = [d.name for d in cfg.drivers]

    def start(self, t0: float, h: float, u: np.ndarray, sample_index: Mapping[tuple[str, str], int]) -> None:
        cfg = self.cfg
        bus = self.bus
        wait = cfg.run["startup_timeout_s"]
        # 1. answer the host's probe with emulators without faults, until it ends the probe
        probe = DeviceSide(cfg, bus, u, sample_index, None)
        self._probe = probe
        deadline = time.monotonic() + wait
        was_operational = False
        while True:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                if time.monotonic() >= deadline:
                    raise HILError(f"no host on the bus within startup_timeout_s = {wait:g} s "
                                   f"(start `hfcosim control` with the same config)")
                continue
            probe.handle(msg)
            if msg.arbitration_id == SYNC_ID:
                self.probe_cycles += 1
            if probe.any_operational:
                was_operational = True
            elif was_operational and msg.arbitration_id == NMT_ID:
                break
        probe.shutdown()
        self._probe = None
        # 2. the run's emulators (with the faults), operational on the host's NMT start
        self.device = DeviceSide(cfg, bus, u, sample_index, cfg.faults)
        self.device.advance(t0)
        deadline = time.monotonic() + wait
        while not self.device.all_operational:
            msg = bus.recv(timeout=0.1)
            if msg is None:
                if time.monotonic() >= deadline:
                    raise HILError(f"the host did not start the devices within {wait:g} s after its probe")
                continue
            self.device.handle(msg)
        self._applied_rows = []
        self.wall_start = time.perf_counter()

    def plant_cycle(self, t: float) -> list[float]:
        """One SYNC-driven cycle; the applied efforts for the plant's step from t."""
        k = self.k
        self.t = t
        bus, device = self.bus, self.device
        timeout = self.cfg.run["sync_timeout_s"]
        msg = self._pending_sync
        self._pending_sync = None
        while msg is None:
            m = bus.recv(timeout=timeout)
            if m is None:
                raise HILError(f"no SYNC from the host for {timeout:g} s (cycle {k}, t = {t:g} s)")
            if m.arbitration_id == SYNC_ID:
                msg = m
                break
            device.handle(m)
            if m.arbitration_id == NMT_ID and not device.all_operational:
                raise HostStoppedError(f"the host stopped the devices (NMT) at cycle {k}, t = {t:g} s")
        device.handle(msg)
        if device.tracking:
            device.tracker.update(k)
        need = set(device.command_ids.values())
        got = set()
        deadline = time.monotonic() + self.cfg.run["command_timeout_s"]
        while got != need:
            m = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if m is None:
                self.missing_commands += 1
                break
            cid = m.arbitration_id
            if cid == SYNC_ID:
                self._pending_sync = m
                self.missing_commands += 1
                break
            device.handle(m)
            name = device.command_ids.get(cid)
            if name is not None:
                got.add(name)
            elif cid == NMT_ID and not device.all_operational:
                raise HostStoppedError(f"the host stopped the devices (NMT) at cycle {k}, t = {t:g} s")
        device.advance(t + self.h)
        if device.tracking:
            device.tracker.update(k)
        if k < self.n_cycles:
            self._applied_rows.append(device.driver_efforts())
        self.k = k + 1
        return device.applied()

    def finish(self) -> None:
        if self._finished:
            return
        self._finished = True
        self.wall_end = time.perf_counter()
        try:
            self.log.stop()
        except Exception:  # noqa: BLE001
            pass

    def _close_resources(self) -> None:
        for side in (self._probe, self.device):
            if side is not None:
                side.shutdown()
        self.bus.shutdown()

    def metrics(self) -> dict[str, Any]:
        if self._metrics is not None:
            return self._metrics
        self.finish()
        sysc = self.cfg.system
        duration = self.k * self.h
        tracker = self.device.tracker if self.device is not None else None
        out = {"hil_mode": "emulate", "hil_role": "emulate", "hil_cycles": self.k,
               "frames_sent": self.bus.sent, "frames_received": self.bus.received,
               "bus_load_measured_percent": (100.0 * frames_bus_time(self.frames.frame_counts, sysc.bitrate,
                                                              sysc.data_bitrate)
                                             / duration) if duration > 0 else math.nan,
               "can_log": self.cfg.run["log"], "missing_command_cycles": self.missing_commands,
               "probe_cycles": self.probe_cycles}
        if self.wall_start is not None and self.wall_end is not None and self.k:
            out["hil_cycles_per_s"] = self.k / max(self.wall_end - self.wall_start, 1e-12)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out["bus_load_percent"] = float(system_bus_load(sysc).total_percent)
        if tracker is not None:
            out["fault_injections"] = tracker.counts
            out["fault_injections_total"] = tracker.total()
            out["faults_injected"] = sum(1 for f in tracker.first if f is not None)
            out["faults"] = [{"kind": s.kind, "device": s.device, "injected": tracker.first[i] is not None,
                              "first_injection_cycle": tracker.first[i],
                              "last_injection_cycle": tracker.last[i]}
                             for i, s in enumerate(tracker.specs)]
        self._metrics = out
        return out

    def extra_files(self, outdir: Path, plots: bool = True) -> list[Path]:
        if self.device is None:
            return []
        applied = rows_array(self._applied_rows, len(self.driver_names))
        return [write_cycles(outdir / "hil_cycles.csv", self.t0, self.h, len(applied), None, None,
                             self.driver_names, None, applied)]
