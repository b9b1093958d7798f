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
- ``claims``: each thesis statement this run can check, with its measured value.
"""

import math

import numpy as np

from ...fmu.component import parameter_value
from ...errors import ConfigError
from ...plotting import plt, save

__all__ = ["metrics", "plots", "SETTLE_S", "CONTOUR_TOLERANCE_M"]

#: Window at the end of a run over which the contour error is "settled", s.
SETTLE_S = 1.0
#: The thesis' tracking claim for gamma = 1 (issue: "settles below 5 mm"), m.
CONTOUR_TOLERANCE_M = 5e-3


def check(config, system):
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


def metrics(config, system, result):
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
    is_pvfc = hasattr(ctrl, "gamma_nominal")
    if not is_pvfc:
        out["gamma_infeasible_steps"] = None
        out["gamma_at_t0_interval"] = None
    if "passivity_margin_J" not in m:
        out["passivity_margin_J"] = None
        out["passive"] = None
    claims = {}

    def claim(name, holds, measured, criterion):
        claims[name] = {"holds": bool(holds), "measured": measured, "criterion": criterion}

    viol = m.get("max_tension_violation_N", out["recorded_max_tension_violation_N"])
    claim("tensions_within_limits", viol == 0.0, viol,
          "max_tension_violation_N == 0 (every commanded tension in [T_min, T_max])")
    claim("contour_error_settles_below_5mm", out["contour_error_final_m"] < CONTOUR_TOLERANCE_M,
          out["contour_error_final_m"], f"max |d| over the last {SETTLE_S} s < 5 mm")
    if is_pvfc:
        t0 = m.get("gamma_nominal_admissible_at_t0", {})
        claim("nominal_gamma_admissible_at_t0", all(t0.values()), t0,
              "nominal gamma inside the admissible interval of rules a, b, c at t = 0")
    if m.get("passivity_margin_J") is not None:
        claim("augmented_energy_never_exceeds_initial", m.get("passive"), m["passivity_margin_J"],
              f"max K_bar - K_bar(0) <= {m.get('passivity_tolerance_J')} J (discretisation "
              f"tolerance)")
    out["claims"] = claims
    return out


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


def plots(config, system, result, outdir):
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

    if hasattr(ctrl, "gamma_nominal"):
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
