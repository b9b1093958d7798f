"""The ``ch5`` kind: PVFC of the cable-driven arm with tension limits (thesis 5.4).

Expects components ``arm`` (CableArm FMU) and ``ctrl`` (``cable_pvfc`` or
``cable_computed_torque``); optional ``wall`` (Wall FMU) and ``energy``
(``augmented_energy_monitor`` wired to ``arm.kinetic_energy`` and
``ctrl.virtual_energy``).

metrics.json (names stable, see docs/cable_pvfc.md):

- ``max_tension_violation_N``: largest violation of ``[T_min, T_max]`` by any commanded
  tension of any control step (0 when every tension stayed in its limits);
  ``recorded_max_tension_violation_N`` recomputes it from results.csv;
- ``gamma_infeasible_steps``: control steps whose admissible gamma interval was empty
  (tensions saturated), ``None`` for the baselines;
- ``gamma_at_t0_interval``: ``{"a", "b", "c": [lo, hi] or None}`` at t = 0;
- ``contour_error_final_m``: max |contour error| over the last ``SETTLE_S`` seconds;
- ``passivity_margin_J`` (max of K_bar - K_bar(0); <= 0: never above the initial
  value), ``passive``, ``realtime_factor`` (from the run), ``routing_matches_plant``;
- ``first_violation`` (cable PVFC only, when a recorded tension leaves its limits): the
  first recorded state that does, ``{t_s, q1, q2, qd1, qd2, gamma, violation_N,
  rule_interval, gamma_in_rule_interval, box_interval, gamma_in_box_interval}`` — with
  rule (a) a counterexample to (5.3.21) (docs/cable_pvfc.md, "Rule (a)").

The thesis claims these runs check live in :mod:`hfcosim.experiments.claims`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ...control.cable_pvfc import CablePVFCController
from ...fmu.component import parameter_value
from ...errors import ConfigError
from ...plotting import plt, save

if TYPE_CHECKING:
    from pathlib import Path

    from ...cosim.master import RunResult, System

__all__ = ["check", "metrics", "plots", "SETTLE_S", "CONTOUR_TOLERANCE_M", "first_violation"]

#: Window at the end of a run over which the contour error is "settled", s.
SETTLE_S = 1.0
#: The thesis' tracking claim for gamma = 1 (issue: "settles below 5 mm"), m.
CONTOUR_TOLERANCE_M = 5e-3


def check(config: Mapping[str, Any], system: System) -> None:
    """Roles and settings this kind needs; raises ConfigError before the run starts."""
    names = {c.name for c in system.components}
    missing = [r for r in ("arm", "ctrl") if r not in names]
    if missing:
        raise ConfigError(f"scenario kind 'ch5' needs components named arm (CableArm FMU) and "
                          f"ctrl (cable controller); missing: {', '.join(missing)}",
                          file=config.get("_file"), key="components")


def _plant_routing(arm, n):
    rows = []
    for i in range(1, n + 1):
        rows.append([float(parameter_value(arm, f"cable{i}_{k}"))
                     for k in ("from_body", "from_x", "from_y", "to_body", "to_x", "to_y")])
    return rows


def _tensions(result, ctrl):
    return np.column_stack([result.column(f"ctrl.T{i + 1}") for i in range(ctrl.n)])


def metrics(config: Mapping[str, Any], system: System, result: RunResult) -> dict[str, Any]:
    """Chapter-5 figures and claims (see module doc)."""
    check(config, system)
    ctrl = system["ctrl"]
    m = result.metrics
    out = {}
    lim = ctrl.limits
    T = _tensions(result, ctrl)
    over = np.maximum(T - np.asarray(lim.T_max), np.asarray(lim.T_min) - T)
    out["recorded_max_tension_violation_N"] = float(max(over.max(initial=0.0), 0.0))
    out["tension_range_N"] = [float(T.min()), float(T.max())]
    try:
        plant_rows = _plant_routing(system["arm"], ctrl.n)
        out["routing_matches_plant"] = bool(np.allclose(plant_rows, ctrl.cables.routing.rows()))
    except Exception:  # a plant without the routing parameters
        out["routing_matches_plant"] = False
    d = np.abs(result.column("ctrl.contour_error"))
    tail = result.time >= result.time[-1] - SETTLE_S
    out["contour_error_final_m"] = float(d[tail].max())
    out["contour_error_end_m"] = float(d[-1])
    is_pvfc = isinstance(ctrl, CablePVFCController)
    if not is_pvfc:
        out["gamma_infeasible_steps"] = None
        out["gamma_at_t0_interval"] = None
    if "passivity_margin_J" not in m:
        out["passivity_margin_J"] = None
        out["passive"] = None
    if is_pvfc:
        found = first_violation(result, ctrl)
        if found is not None:
            out["first_violation"] = found
    return out


def _interval(lo, hi):
    return None if lo < 0 and hi < 0 else [float(lo), float(hi)]


def first_violation(result: RunResult, ctrl: CablePVFCController) -> dict[str, Any] | None:
    """The first recorded state whose commanded tensions leave their limits, or None.

    Returns
    -------
    dict or None
        ``t_s`` (s), ``q1``, ``q2`` (rad), ``qd1``, ``qd2`` (rad/s), ``gamma``,
        ``violation_N``, ``rule_interval`` (the controller's rule, [lo, hi]) with
        ``gamma_in_rule_interval``, and ``box_interval`` (rule (c), exact for the tension
        box) with ``gamma_in_box_interval``.
    """
    col = result.column
    viol = col("ctrl.tension_violation")
    idx = np.nonzero(viol > 0)[0]
    if not len(idx):
        return None
    k = int(idx[0])
    g = float(col("ctrl.gamma")[k])
    rule = (_interval(col(f"ctrl.gamma_{ctrl.rule}_lo")[k], col(f"ctrl.gamma_{ctrl.rule}_hi")[k])
            if ctrl.rule in ("a", "b", "c") else None)
    box = _interval(col("ctrl.gamma_c_lo")[k], col("ctrl.gamma_c_hi")[k])
    tol = 1e-9 * max(1.0, abs(g))
    return {"t_s": float(result.time[k]), "q1": float(col("arm.q1")[k]),
            "q2": float(col("arm.q2")[k]), "qd1": float(col("arm.qd1")[k]),
            "qd2": float(col("arm.qd2")[k]), "gamma": g, "violation_N": float(viol[k]),
            "rule": ctrl.rule, "rule_interval": rule,
            "gamma_in_rule_interval": bool(rule and rule[0] - tol <= g <= rule[1] + tol),
            "box_interval": box,
            "gamma_in_box_interval": bool(box and box[0] - tol <= g <= box[1] + tol)}


# -- plots --------------------------------------------------------------------------

def _wall(system):
    if "wall" not in {c.name for c in system.components}:
        return None
    w = system["wall"]
    nx, ny = (float(parameter_value(w, k)) for k in ("nx", "ny"))
    norm = math.hypot(nx, ny)
    return nx / norm, ny / norm, float(parameter_value(w, "c"))


def _draw_task(ax, ctrl, wall, lim):
    f = ctrl.field
    th = np.linspace(0, 2 * np.pi, 400)
    ax.plot(f.centre[0] + f.radius * np.cos(th), f.centre[1] + f.radius * np.sin(th), "k--",
            lw=1, label="task circle")
    if wall is not None:
        nx, ny, c = wall
        gx, gy = np.meshgrid(np.linspace(lim[0], lim[1], 200), np.linspace(lim[2], lim[3], 200))
        ax.contourf(gx, gy, nx * gx + ny * gy - c, levels=[0, np.inf], colors=["0.85"])
        ax.contour(gx, gy, nx * gx + ny * gy - c, levels=[0], colors="k", linewidths=2)
        ax.plot([], [], "k-", lw=2, label="wall x + y = 1 (solid shaded)")
    ax.set_xlim(lim[0], lim[1])
    ax.set_ylim(lim[2], lim[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)


def plots(config: Mapping[str, Any], system: System, result: RunResult, outdir: Path) -> list[str | Path]:
    """velocity_field.png (Fig. 5.5), trajectory.png (5.6, 5.11), gamma_bounds.png
    (5.7-5.8), tensions.png (5.9-5.10, 5.12), energy.png (5.13)."""
    check(config, system)
    ctrl = system["ctrl"]
    wall = _wall(system)
    col = result.column
    t = result.time
    written = []
    f = ctrl.field
    lim = (f.centre[0] - 0.75, f.centre[0] + 0.75, f.centre[1] - 0.75, f.centre[1] + 0.75)

    fig, ax = plt.subplots(figsize=(5.5, 5))
    gx, gy = np.meshgrid(np.linspace(lim[0], lim[1], 25), np.linspace(lim[2], lim[3], 25))
    V = np.array([[f.value(x, y) if math.hypot(x - f.centre[0], y - f.centre[1]) > 1e-6
                   else (0.0, 0.0) for x, y in zip(rx, ry)] for rx, ry in zip(gx, gy)])
    ax.quiver(gx, gy, V[..., 0], V[..., 1], np.hypot(V[..., 0], V[..., 1]), cmap="viridis")
    _draw_task(ax, ctrl, wall, lim)
    ax.set_title("desired velocity field (task space)")
    ax.legend(loc="upper right", fontsize=8)
    written.append(save(fig, outdir / "velocity_field.png"))

    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(col("arm.x"), col("arm.y"), lw=1.2, label="end effector")
    ax.plot(col("arm.x")[0], col("arm.y")[0], "go", label="start")
    _draw_task(ax, ctrl, wall, lim)
    ax.set_title(config["scenario"]["name"])
    ax.legend(loc="upper right", fontsize=8)
    written.append(save(fig, outdir / "trajectory.png"))

    if isinstance(ctrl, CablePVFCController):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
        early = t <= t[0] + 0.5
        for ax, mask in zip(axes, (slice(None), early)):
            for rule, style in (("a", ":"), ("b", "--"), ("c", "-")):
                lo, hi = col(f"ctrl.gamma_{rule}_lo")[mask], col(f"ctrl.gamma_{rule}_hi")[mask]
                empty = (lo < 0) & (hi < 0)
                lo, hi = np.where(empty, np.nan, lo), np.where(empty, np.nan, hi)
                line, = ax.plot(t[mask], hi, style, lw=1.2, label=f"rule ({rule}) upper")
                ax.plot(t[mask], lo, style, lw=1.2, color=line.get_color(),
                        label=f"rule ({rule}) lower")
            ax.axhline(ctrl.gamma_nominal, color="r", lw=1, label=f"nominal gamma = "
                                                                  f"{ctrl.gamma_nominal:g}")
            ax.plot(t[mask], col("ctrl.gamma")[mask], "k", lw=1.5, label="applied gamma")
            ax.set_xlabel("time (s)")
            ax.set_ylim(0, max(3 * ctrl.gamma_nominal, 5))
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("gamma")
        axes[0].set_title(f"admissible gamma (rule {ctrl.rule})")
        axes[1].set_title("initial time")
        axes[0].legend(fontsize=7, ncol=2)
        written.append(save(fig, outdir / "gamma_bounds.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    T = _tensions(result, ctrl)
    for i in range(ctrl.n):
        ax.plot(t, T[:, i], lw=1, label=f"T{i + 1}")
    lims = ctrl.limits
    ax.axhline(max(lims.T_max), color="k", ls="--", lw=1, label="limits")
    ax.axhline(min(lims.T_min), color="k", ls="--", lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("commanded tension (N)")
    ax.legend(fontsize=7, ncol=4)
    ax.grid(alpha=0.3)
    written.append(save(fig, outdir / "tensions.png"))

    d = np.abs(col("ctrl.contour_error"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(t, d + 1e-12, lw=1)
    ax.axhline(CONTOUR_TOLERANCE_M, color="r", ls="--", lw=1, label="claim: 5 mm")
    ax.axvspan(t[-1] - SETTLE_S, t[-1], color="0.9", label=f"last {SETTLE_S:g} s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|contour error| (m, log)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    written.append(save(fig, outdir / "contour_error.png"))

    found = first_violation(result, ctrl) if isinstance(ctrl, CablePVFCController) else None
    if found is not None:
        written.append(_counterexample(outdir, result, ctrl, found))

    fig, ax = plt.subplots(figsize=(8, 4))
    K = col("arm.kinetic_energy")
    Kv = col("ctrl.virtual_energy")
    ax.plot(t, K + Kv, "k", lw=1.5, label="augmented kinetic energy")
    ax.plot(t, K, lw=1, label="arm kinetic energy")
    ax.plot(t, Kv, lw=1, label="virtual subsystem")
    ax.axhline(K[0] + Kv[0], color="r", ls="--", lw=1, label="initial value")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("energy (J)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    written.append(save(fig, outdir / "energy.png"))
    return written


def _counterexample(outdir, result, ctrl, found):
    """counterexample.png: tensions and gamma around the first violating state."""
    col, t = result.column, result.time
    t0 = found["t_s"]
    near = (t >= t0 - 0.3) & (t <= t0 + 0.3)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(ctrl.n):
        ax.plot(t[near], col(f"ctrl.T{i + 1}")[near], lw=1, label=f"T{i + 1}")
    lims = ctrl.limits
    ax.axhline(max(lims.T_max), color="k", ls="--", lw=1, label="limits")
    ax.axhline(min(lims.T_min), color="k", ls="--", lw=1)
    ax.axvline(t0, color="r", lw=1)
    ax.set_ylabel("commanded tension (N)")
    ax.set_title(f"first violation at t = {t0:.3f} s: {found['violation_N']:.3g} N outside "
                 f"[{min(lims.T_min):g}, {max(lims.T_max):g}] N", fontsize=9)
    ax.legend(fontsize=7, ncol=4)
    rules = [r for r in (ctrl.rule, "c") if r in ("a", "b", "c")]
    for rule, style in zip(dict.fromkeys(rules), ("-", "--")):
        lo, hi = col(f"ctrl.gamma_{rule}_lo")[near], col(f"ctrl.gamma_{rule}_hi")[near]
        empty = (lo < 0) & (hi < 0)
        name = f"rule ({rule})" + (" exact box" if rule == "c" else " interval")
        ax2.fill_between(t[near], np.where(empty, np.nan, lo), np.where(empty, np.nan, hi),
                         alpha=0.25 if style == "-" else 0.15, label=name)
    ax2.plot(t[near], col("ctrl.gamma")[near], "k", lw=1.5, label="applied gamma")
    ax2.plot([t0], [found["gamma"]], "ro", label="counterexample state")
    ax2.set_ylim(0.0, max(2.0 * ctrl.gamma_nominal, 1.5 * found["gamma"]))
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("gamma (1)")
    ax2.legend(fontsize=7)
    for a in (ax, ax2):
        a.grid(alpha=0.3)
    return save(fig, outdir / "counterexample.png")
