"""The ``impedance_wall`` kind: impedance control pushing the arm into a wall.

Expects components ``arm`` (TwoLinkArm FMU), ``wall`` (Wall FMU), ``ctrl``
(impedance controller), ``centre`` (impedance-centre path) and ``contact``
(contact monitor).  At rest the target impedance (2.4.1) gives Kd (x - xc) = fe and the
wall gives fe = -ke s n with s = n.x - c, so the impedance and the wall act as two
springs in series along the wall normal n::

    F = delta / (1/ke + n^T Kd^-1 n),   delta = n.xc - c   (centre depth in the wall)
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from ...fmu.component import parameter_value
from ...errors import ConfigError
from ...plotting import plot_rows, plt, save, signals_by_component

if TYPE_CHECKING:
    from pathlib import Path

    from ...cosim.master import RunResult, System

__all__ = ["metrics", "plots", "predicted_force"]

ROLES = ("arm", "wall", "ctrl", "centre", "contact")


def check(config: Mapping[str, Any], system: System) -> None:
    """Roles and settings this kind needs; raises ConfigError before the run starts."""
    names = {c.name for c in system.components}
    missing = [r for r in ROLES if r not in names]
    if missing:
        raise ConfigError(f"scenario kind 'impedance_wall' needs components named "
                          f"{', '.join(ROLES)}; missing: {', '.join(missing)}",
                          file=config.get("_file"), key="components")


def _wall(system):
    w = system["wall"]
    nx, ny = (parameter_value(w, k) for k in ("nx", "ny"))
    norm = math.hypot(nx, ny)
    return nx / norm, ny / norm, parameter_value(w, "c"), parameter_value(w, "ke")


def predicted_force(n: Sequence[float], c: float, ke: float, Kd: Sequence[float],
                    centre: Sequence[float]) -> float:
    """Steady contact force (N) of the impedance and the wall in series (see module doc)."""
    depth = n[0] * centre[0] + n[1] * centre[1] - c
    if depth <= 0:
        return 0.0
    if not ke > 0.0:  # a wall of zero stiffness pushes back with no force (the series spring is cut)
        return 0.0
    return depth / (1.0 / ke + n[0] ** 2 / Kd[0] + n[1] ** 2 / Kd[1])


def metrics(config: Mapping[str, Any], system: System, result: RunResult) -> dict[str, Any]:
    """predicted_contact_force_N and the relative error of the steady force."""
    check(config, system)
    nx, ny, c, ke = _wall(system)
    predicted = predicted_force((nx, ny), c, ke, system["ctrl"].Kd, system["centre"].end)
    out = {"predicted_contact_force_N": predicted}
    steady = result.metrics.get("steady_contact_force_N")
    if steady is not None and predicted > 0:
        out["contact_force_relative_error"] = abs(steady - predicted) / predicted
    return out


def plots(config: Mapping[str, Any], system: System, result: RunResult, outdir: Path) -> list[str | Path]:
    """trajectory.png (path, centre, wall), contact_force.png, and per-component signals
    (a long run from its decimated rows: :func:`hfcosim.plotting.plot_rows`)."""
    check(config, system)
    result = plot_rows(result)
    nx, ny, c, ke = _wall(system)
    col = result.column
    x, y = col("arm.x"), col("arm.y")
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(x, y, label="end effector")
    ax.plot(col("centre.x"), col("centre.y"), "--", label="impedance centre")
    pts_x = np.r_[x, col("centre.x")]
    pts_y = np.r_[y, col("centre.y")]
    lim = (pts_x.min() - 0.2, pts_x.max() + 0.2, pts_y.min() - 0.2, pts_y.max() + 0.2)
    gx, gy = np.meshgrid(np.linspace(lim[0], lim[1], 200), np.linspace(lim[2], lim[3], 200))
    ax.contourf(gx, gy, nx * gx + ny * gy - c, levels=[0, np.inf], colors=["0.85"])
    ax.contour(gx, gy, nx * gx + ny * gy - c, levels=[0], colors="k", linewidths=2)
    ax.plot([], [], "k-", lw=2, label="wall surface (solid shaded)")
    ax.set_xlim(lim[0], lim[1])
    ax.set_ylim(lim[2], lim[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    written = [save(fig, outdir / "trajectory.png")]
    predicted = predicted_force((nx, ny), c, ke, system["ctrl"].Kd, system["centre"].end)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(result.time, np.hypot(col("wall.fx"), col("wall.fy")), label="|contact force|")
    ax.axhline(predicted, color="k", ls="--", label=f"predicted {predicted:.3f} N")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (N)")
    ax.legend()
    ax.grid(alpha=0.3)
    written.append(save(fig, outdir / "contact_force.png"))
    return written + signals_by_component(result, outdir)
