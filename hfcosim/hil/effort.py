"""Actuator effort, safety and fidelity figures of a HIL run, and its comparison with the direct run.

A rehearsal is only useful if it says what the actuators were asked to do.  Per actuator
(every driver a controller output commands) :func:`effort_figures` gives

* ``peak`` and ``rms`` of the controller's command (N m or N, before clamping),
* ``chatter_rms``: the RMS of the per-cycle change of the command, ``rms(u[k] - u[k-1])``,
* ``time_at_limit_s``: time during which the command was at or beyond ``effort_limits``,
* ``energy_J``: the energy the applied effort delivered to the plant, ``sum(u_applied v h)``
  with ``v`` the velocity the device samples (None when it samples none),

:func:`quantisation_bounds` derives the per-sample bound of every measured quantity the
controller reads (half a step of the frame's resolution: round-to-nearest in the
emulator), and :func:`compare_with_direct` puts the figures of a HIL run next to those of
the direct co-simulation of the same scenario (ratios HIL/direct, position deviation) and
evaluates the HIL claims (:data:`HIL_CLAIM_BOUNDS`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from hal.registry import device_type

__all__ = ["HIL_CLAIM_BOUNDS", "effort_figures", "quantisation_bounds", "read_columns", "actuator_signals",
           "run_effort", "compare_with_direct", "summary_lines", "plot_effort"]

#: Bounds of the HIL claims.  ``peak_ratio`` (1.2) and ``chatter_rms`` (0.05 N m per cycle for a
#: joint) and the position targets (5 mm, 5 mrad) are the targets set for the PRIC rehearsal;
#: the winch chatter bound (0.05 N per cycle) is a choice: the same number in the winch's unit.
HIL_CLAIM_BOUNDS: dict[str, float] = {
    "peak_ratio": 1.2,
    "chatter_rms": 0.05,
    "position_rad": 5e-3,
    "position_m": 5e-3,
}

#: State interface -> DBC signal of the built-in device types (for the resolution).
_SIGNAL_OF = {
    "position": "Position", "velocity": "Velocity", "effort": "Effort",
    "force_x": "Fx", "force_y": "Fy", "force_z": "Fz",
    "moment_x": "Tx", "moment_y": "Ty", "moment_z": "Tz",
}


def effort_figures(command: np.ndarray, applied: np.ndarray, velocity: np.ndarray | None,
                   limits: Sequence[float] | None, h: float) -> dict[str, float | None]:
    """Effort figures of one actuator over a run.

    Parameters
    ----------
    command : array
        The controller's command per cycle (N m or N), before any clamping.
    applied : array
        The effort applied to the plant per cycle (held over the cycle).
    velocity : array or None
        The velocity the device samples per cycle (rad/s, or m/s); None: no energy figure.
    limits : (low, high) or None
        The driver's ``effort_limits``.
    h : float
        Cycle period, s.

    Returns
    -------
    dict
        ``peak``, ``rms``, ``chatter_rms``, ``time_at_limit_s``, ``energy_J``.
    """
    u = np.asarray(command, dtype=float)
    a = np.asarray(applied, dtype=float)
    finite = u[np.isfinite(u)]
    out: dict[str, float | None] = {
        "peak": float(np.max(np.abs(finite))) if finite.size else 0.0,
        "rms": float(np.sqrt(np.mean(finite ** 2))) if finite.size else 0.0,
        "chatter_rms": float(np.sqrt(np.mean(np.diff(finite) ** 2))) if finite.size > 1 else 0.0,
        "time_at_limit_s": 0.0,
        "energy_J": None,
    }
    if limits is not None:
        lo, hi = float(limits[0]), float(limits[1])
        span = (hi - lo) * 1e-9
        out["time_at_limit_s"] = float(np.count_nonzero((u >= hi - span) | (u <= lo + span)) * h)
    if velocity is not None:
        v = np.asarray(velocity, dtype=float)
        n = min(len(a), len(v))
        out["energy_J"] = float(np.sum(a[:n] * v[:n]) * h)
    return out


def read_columns(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a CSV file with a header row (results.csv, hil_cycles.csv)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    names, body = rows[0], rows[1:]
    data = np.array([[float(x) if x not in ("", "nan") else math.nan for x in r] for r in body], dtype=float)
    data = data.reshape(len(body), len(names))
    return {n: data[:, i] for i, n in enumerate(names)}


def actuator_signals(cfg: Any) -> list[dict[str, Any]]:
    """Per commanded driver: the controller output, the sampled velocity, the limits.

    Returns
    -------
    list of dict
        ``device``, ``command`` ("ctrl.tau1"), ``velocity`` ("arm.qd1" or None), ``limits``.
    """
    devs = {d.name: d for d in cfg.system.devices}
    out = []
    for w in cfg.writes:
        dmap = cfg.devices.get(w.device)
        sample = dmap.sample_of("velocity") if dmap is not None else None
        dev = devs.get(w.device)
        out.append({"device": w.device, "command": ".".join(w.source),
                    "velocity": sample.signal if sample is not None else None,
                    "limits": tuple(getattr(dev, "effort_limits", None) or ()) or None})
    return out


def quantisation_bounds(cfg: Any) -> dict[str, float]:
    """Per measured quantity the controller reads, the bound of one sample's error.

    The emulators round a sample to the nearest step of its frame signal, so a sample is
    within half a step of the true value: ``bound = resolution / 2`` (of the layout the
    config selects, classical or FD); a driver with ``encoder_counts_per_rev`` first
    rounds the position to a count, which adds half a count ``pi / counts``.  A profile
    whose frames carry counts (``cia402``: encoder counts and per mille of the rated
    torque; F/T ``counts``) gives its step by its driver's ``quantisation_step``: the
    bound is half of it.  Keys ``"<device>.<quantity>"``.
    """
    devs = {d.name: d for d in cfg.system.devices}
    out: dict[str, float] = {}
    for r in cfg.reads:
        dev, name = devs.get(r.device), _SIGNAL_OF.get(r.quantity)
        if dev is None or name is None:
            continue
        # a device profile whose frames carry counts (CiA 402 drives, F/T counts) knows its step
        step_of = getattr(device_type(dev.type).driver_for(getattr(dev, "profile", "coarse")),
                          "quantisation_step", None)
        step = step_of(dev, r.quantity) if step_of is not None else None
        if step is not None:
            out[f"{r.device}.{r.quantity}"] = 0.5 * step
            continue
        for fdef in dev.layout.frames.values():
            codec = fdef.codec
            if name in codec.signal_names:
                bound = 0.5 * codec.signals[codec.index(name)].resolution
                counts = getattr(dev, "encoder_counts_per_rev", None)
                if r.quantity == "position" and counts:
                    bound += math.pi / counts
                out[f"{r.device}.{r.quantity}"] = bound
                break
    return out


def run_effort(cfg: Any, results: Mapping[str, np.ndarray], h: float,
               applied: Mapping[str, np.ndarray] | None = None) -> dict[str, dict[str, float | None]]:
    """:func:`effort_figures` of every commanded driver from a run's columns.

    ``results`` holds the run's results.csv columns; ``applied`` per device the applied
    effort (a HIL run's hil_cycles.csv ``<device>_applied``; default: the command, as in
    the direct run, where the controller output drives the plant).
    """
    out = {}
    for act in actuator_signals(cfg):
        cmd = results.get(act["command"])
        if cmd is None:
            continue
        app = cmd if applied is None or act["device"] not in applied else applied[act["device"]]
        vel = results.get(act["velocity"]) if act["velocity"] else None
        out[act["device"]] = effort_figures(cmd, app, vel, act["limits"], h)
    return out


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None:
        return None
    return a / b if b != 0 else (math.inf if a != 0 else 1.0)


def compare_with_direct(cfg: Any, hil: Mapping[str, np.ndarray], direct: Mapping[str, np.ndarray], h: float,
                        applied: Mapping[str, np.ndarray], passive: bool | None = None,
                        bounds: Mapping[str, float] = HIL_CLAIM_BOUNDS) -> dict[str, Any]:
    """Metrics of a HIL run against the direct run of the same scenario, and the HIL claims.

    Returns
    -------
    dict
        ``hil_effort`` (per device), ``direct_effort``, ``hil_direct_ratio`` (per device:
        peak, rms, chatter_rms), ``hil_position_deviation`` (per sampled position signal,
        max |HIL - direct|; plus the end effector ``<component>.x|y`` when recorded),
        ``hil_quantisation_bound``, and ``claim_hil_*`` booleans with
        ``hil_claim_figures`` (the figure and the bound of each).
    """
    eff_h = run_effort(cfg, hil, h, applied)
    eff_d = run_effort(cfg, direct, h)
    ratio = {d: {k: _ratio(eff_h[d][k], eff_d[d][k]) for k in ("peak", "rms", "chatter_rms")}
             for d in eff_h if d in eff_d}
    n = min(len(next(iter(hil.values()))), len(next(iter(direct.values()))))
    dev_pos: dict[str, float] = {}
    for r in cfg.reads:
        if r.quantity != "position":
            continue
        sample = cfg.devices[r.device].sample_of("position") if r.device in cfg.devices else None
        sig = sample.signal if sample is not None else None
        if sig and sig in hil and sig in direct:
            dev_pos[sig] = float(np.max(np.abs(hil[sig][:n] - direct[sig][:n])))
            comp = sig.split(".")[0]
            for axis in ("x", "y"):
                col = f"{comp}.{axis}"
                if col in hil and col in direct and col not in dev_pos:
                    dev_pos[col] = float(np.max(np.abs(hil[col][:n] - direct[col][:n])))
    joints = [v for k, v in dev_pos.items() if not k.endswith((".x", ".y"))]
    cart = [v for k, v in dev_pos.items() if k.endswith((".x", ".y"))]
    figures: dict[str, dict[str, Any]] = {}
    if ratio:
        worst = max(ratio, key=lambda d: ratio[d]["peak"] or 0.0)
        figures["peak_effort"] = {"figure": ratio[worst]["peak"], "bound": bounds["peak_ratio"],
                                  "device": worst, "unit": "HIL/direct"}
        chat = max(eff_h, key=lambda d: eff_h[d]["chatter_rms"] or 0.0)
        figures["chatter"] = {"figure": eff_h[chat]["chatter_rms"], "bound": bounds["chatter_rms"],
                              "device": chat, "unit": "per cycle"}
    if joints:
        figures["position_joint"] = {"figure": max(joints), "bound": bounds["position_rad"], "unit": "rad"}
    if cart:
        figures["position_cartesian"] = {"figure": max(cart), "bound": bounds["position_m"], "unit": "m"}
    out: dict[str, Any] = {
        "hil_effort": eff_h, "direct_effort": eff_d, "hil_direct_ratio": ratio,
        "hil_position_deviation": dev_pos, "hil_quantisation_bound": quantisation_bounds(cfg),
    }
    claims = {f"claim_hil_{k}": bool(v["figure"] is not None and v["figure"] <= v["bound"])
              for k, v in figures.items()}
    if passive is not None:
        claims["claim_hil_passive"] = bool(passive)
        figures["passive"] = {"figure": bool(passive), "bound": True, "unit": ""}
    out.update(claims)
    out["hil_claim_figures"] = figures
    out["hil_claims_hold"] = all(claims.values()) if claims else None
    return out


def summary_lines(metrics: Mapping[str, Any]) -> list[str]:
    """The effort and claim lines of the command's summary."""
    lines = []
    ratio = metrics.get("hil_direct_ratio") or {}
    for dev, fig in (metrics.get("hil_effort") or {}).items():
        r = ratio.get(dev, {})
        rp = f"  (x{r['peak']:.2f} direct)" if r.get("peak") is not None else ""
        rc = f"  (x{r['chatter_rms']:.3g} direct)" if r.get("chatter_rms") is not None else ""
        energy = "" if fig["energy_J"] is None else f"  energy {fig['energy_J']:.4g} J"
        lines.append(f"  {dev}: peak {fig['peak']:.4g}{rp}  rms {fig['rms']:.4g}  chatter rms "
                     f"{fig['chatter_rms']:.4g}/cycle{rc}  at limit {fig['time_at_limit_s']:.3g} s{energy}")
    for key, fig in (metrics.get("hil_claim_figures") or {}).items():
        ok = metrics.get(f"claim_hil_{key}")
        value = fig["figure"]
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        lines.append(f"  claim {key}: {'holds' if ok else 'FAILED'}  ({shown} {fig['unit']}, "
                     f"bound {fig['bound']})")
    return lines


def plot_effort(cfg: Any, hil: Mapping[str, np.ndarray], direct: Mapping[str, np.ndarray],
                path: str | Path) -> str | Path | None:
    """effort.png: per actuator, the HIL command against the direct run's, with the driver limits.

    Returns the path, or None when the run commands no actuator.
    """
    acts = [a for a in actuator_signals(cfg) if a["command"] in hil and a["command"] in direct]
    if not acts:
        return None
    from ..plotting import plt, save  # noqa: PLC0415  (matplotlib only when plotting)

    t_h, t_d = hil.get("time"), direct.get("time")
    fig, axes = plt.subplots(len(acts), 1, sharex=True, figsize=(7, 1.7 * len(acts) + 0.7), squeeze=False)
    for ax, a in zip(axes[:, 0], acts):
        ax.plot(t_d, direct[a["command"]], lw=1.2, color="tab:blue", label="direct")
        ax.plot(t_h, hil[a["command"]], lw=0.6, color="tab:orange", alpha=0.8, label="HIL")
        both = np.concatenate([np.asarray(direct[a["command"]], float), np.asarray(hil[a["command"]], float)])
        both = both[np.isfinite(both)]
        lo, hi = (float(both.min()), float(both.max())) if both.size else (-1.0, 1.0)
        pad = 0.1 * max(hi - lo, 1e-6)
        ax.set_ylim(lo - pad, hi + pad)
        for lim in a["limits"] or ():
            if lo - pad <= lim <= hi + pad:   # the limits only where the commands reach them
                ax.axhline(lim, color="grey", ls="--", lw=0.8)
        ax.set_ylabel(f"{a['device']}\n{a['command']}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[0, 0].set_title("actuator commands: HIL against the direct run (dashed: driver limits)", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    return save(fig, path)
