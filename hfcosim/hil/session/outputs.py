"""What a HIL session writes and reports: events.csv, hil_cycles.csv, hil_latency.png, the fault report.

Imports hal (devices, faults), hfcosim.cosim.recorder and numpy; matplotlib only inside
:func:`plot_latency` (optional and slow to import; a run without plots never loads it).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from hal.devices import FAULT_EVENT_KINDS, DeviceConfig, HalEvent
from hal.faults import FaultInjector

from ...cosim.recorder import write_text_atomic

__all__ = ["DETECTION_KINDS", "detection_bound", "fault_report", "fault_summary", "write_events",
           "write_cycles", "plot_latency", "rows_array"]

#: Host event kinds that count as the detection of an injected fault of each kind.
DETECTION_KINDS = {
    "drop": ("counter_gap", "timeout"),
    "delay": ("late", "counter_gap", "timeout"),
    "corrupt": ("decode_error",),
    "stuck": ("stuck",),
    "fault_bit": ("fault_bits",),
    "silent": ("timeout",),
}


def detection_bound(spec: Any, device_cfg: DeviceConfig) -> int | None:
    """Cycles within which the host must detect ``spec`` (hal's documented bounds).

    corrupt and fault_bit: in the cycle of the frame (0); drop, delay and silent: the
    device's ``timeout_cycles`` (a lost or held-back frame shows as a counter gap or a
    late sample with the next frame, at the latest as a timeout); stuck: ``stuck_cycles``.
    """
    if spec.kind in ("corrupt", "fault_bit"):
        return 0
    if spec.kind == "stuck":
        return device_cfg.stuck_cycles or None
    return device_cfg.timeout_cycles


def fault_report(tracker: Any, events: Sequence[HalEvent], cfg: Any, safe_flags: np.ndarray | None = None,
                 cycles: int | None = None) -> list[dict[str, Any]]:
    """Per configured fault: injected, detected (cycle, event kind, latency), bound, safe state.

    Parameters
    ----------
    tracker : FaultTracker or None
        Injection cycles (None: use ``start_cycle`` as the injection cycle, as on the
        host side of a two-process run, which cannot see the injector).
    events : list of HalEvent
        Host events of the run.
    safe_flags : ndarray, optional
        Host safe-state flag per cycle.
    cycles : int, optional
        Cycles run (without a tracker, faults starting later count as not injected).
    """
    specs = tracker.specs if tracker is not None else (
        list(FaultInjector(cfg.faults).specs) if cfg.faults else [])
    rows = []
    for i, spec in enumerate(specs):
        if tracker is not None:
            first = tracker.first[i]
        else:
            first = spec.start_cycle if cycles is None or spec.start_cycle < cycles else None
        row = {"kind": spec.kind, "device": spec.device, "start_cycle": spec.start_cycle,
               "end_cycle": spec.end_cycle, "injected": first is not None, "first_injection_cycle": first,
               "last_injection_cycle": tracker.last[i] if tracker is not None else None}
        dev_cfg = cfg.system.device(spec.device)
        bound = detection_bound(spec, dev_cfg)
        row["detection_bound_cycles"] = bound
        if first is not None:
            expected = DETECTION_KINDS[spec.kind]
            found = None
            for ev in events:
                if ev.device == spec.device and ev.cycle >= first and ev.kind in expected:
                    found = ev
                    break
            if found is None:
                for ev in events:
                    if ev.device == spec.device and ev.cycle >= first and ev.kind in FAULT_EVENT_KINDS:
                        found = ev
                        break
            row["detected"] = found is not None
            if found is not None:
                row["detected_cycle"] = found.cycle
                row["detected_as"] = found.kind
                row["detection_latency_cycles"] = found.cycle - first
                row["detected_within_bound"] = bound is None or found.cycle - first <= bound
                if safe_flags is not None and 0 <= found.cycle < len(safe_flags):
                    row["safe_state_at_detection"] = bool(safe_flags[found.cycle])
        rows.append(row)
    return rows


def rows_array(rows: list[Sequence[float]], width: int) -> np.ndarray:
    """Per-cycle rows as an array of shape (cycles, width)."""
    return np.array(rows, dtype=float).reshape(len(rows), width) if rows else np.empty((0, width))


def fault_summary(report: list[dict[str, Any]], tracker: Any) -> dict[str, Any]:
    """The fault figures of metrics.json from a :func:`fault_report`."""
    injected = [r for r in report if r["injected"]]
    detected = [r for r in injected if r.get("detected")]
    return {
        "faults_injected": len(injected),
        "faults_detected": len(detected),
        "faults_detected_within_bound": sum(1 for r in detected if r.get("detected_within_bound")),
        "faults_configured": len(report),
        "fault_injections": tracker.counts if tracker is not None else {},
        "fault_injections_total": tracker.total() if tracker is not None else 0,
        "faults": report,
    }


def write_events(path: Path, events: Sequence[HalEvent]) -> Path:
    """events.csv: cycle, device, can_id (hex), kind, detail of every host event."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["cycle", "device", "can_id", "kind", "detail"])
    for ev in events:
        can_id = "" if ev.can_id is None else f"0x{ev.can_id:03X}"
        w.writerow([ev.cycle, ev.device, can_id, ev.kind, ev.detail])
    write_text_atomic(path, buf.getvalue())
    return path


def write_cycles(path: Path, t0: float, h: float, n: int, latency: np.ndarray | None, safe: np.ndarray | None,
                 drivers: Sequence[str], sent: np.ndarray | None, applied: np.ndarray | None) -> Path:
    """hil_cycles.csv: per cycle time, latency (us), safe state, sent setpoints, applied efforts."""
    cols, names = [t0 + h * np.arange(n), np.arange(n)], ["time", "cycle"]
    if latency is not None:
        cols.append(latency[:n] * 1e6)
        names.append("latency_us")
    if safe is not None:
        cols.append(safe[:n].astype(float))
        names.append("safe_state")
    if sent is not None:
        for j, d in enumerate(drivers):
            cols.append(sent[:n, j])
            names.append(f"{d}_setpoint")
    if applied is not None:
        for j, d in enumerate(drivers):
            cols.append(applied[:n, j])
            names.append(f"{d}_applied")
    table = np.column_stack(cols) if n else np.empty((0, len(names)))
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    write_text_atomic(path, buf.getvalue())
    return path


def plot_latency(path: Path, timer: Any, n: int, mode: str) -> Path:
    """hil_latency.png: latency per cycle and its distribution, with the deadline."""
    # matplotlib is imported on the first plot only: a run with --no-plots never loads it
    from ...plotting import plt, save  # noqa: PLC0415
    lat = timer.latency[:n] * 1e6
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), gridspec_kw={"width_ratios": [3, 1]})
    axes[0].plot(np.arange(n), lat, lw=0.5)
    axes[0].axhline(timer.deadline * 1e6, color="r", ls="--", lw=1, label="deadline")
    axes[0].set_xlabel("cycle")
    axes[0].set_ylabel("SYNC -> commands (us, log)")
    axes[0].set_yscale("log")
    axes[0].set_title(f"{mode}: cycle latency", fontsize=9)
    axes[0].legend(fontsize=8)
    finite = lat[np.isfinite(lat) & (lat > 0)]
    if len(finite):
        bins = np.geomspace(finite.min(), finite.max() * (1 + 1e-9), 61)   # even on the log axis
        axes[1].hist(finite, bins=bins, orientation="horizontal")
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("cycles")
    for a in axes:
        a.grid(alpha=0.3)
    return save(fig, path)
