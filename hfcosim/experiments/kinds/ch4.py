"""The ``ch4`` scenario kind: passivity-based control of thesis chapter 4 (4.5 and PVFC).

Component roles (by name): ``arm`` (TwoLinkArm FMU), ``ctrl`` (``pic``, ``rpic``,
``pric`` or ``pvfc``), ``energy`` (``passivity_monitor`` or ``augmented_energy_monitor``),
optionally ``wall`` (Wall FMU) and ``reference`` (``impedance_reference``).  The thesis
claims these runs check live in :mod:`hfcosim.experiments.claims`.

Metrics added to metrics.json (besides those of the components):

* impedance controllers: ``ideal_steady_contact_force_N`` (impedance and wall springs in
  series at the end of the centre path), ``force_passivity_bound_N`` (the largest static
  force compatible with ``E + S <= E0 + S0``: ``sqrt(2 (E0 + S0) / (n^T Kd^-1 n + 1/ke))``),
  ``first_contact_s``, ``max_contact_force_after_impact_N`` (max force from
  :data:`IMPACT_WINDOW_S` after the first contact on), and for RPIC
  ``min_eig_M_minus_Mhat``: the minimum over the recorded joint angles of the smallest
  eigenvalue of ``M - J^T Md J`` with the *plant's* parameters (the verification side may
  read them; the controller never does; it reports ``min_eig_M_minus_Mhat_model`` with
  its own model);
* PVFC: ``contour_error_final_m`` (max ``|r - R|`` of the plant's end effector from
  :data:`CONTOUR_SETTLE_S` on), ``contour_error_rms_m``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ...fmu.component import parameter_value
from ...errors import ConfigError
from ...plotting import plt, save

if TYPE_CHECKING:
    from ...cosim.master import RunResult, System

__all__ = ["check", "metrics", "plots", "IMPEDANCE_TYPES", "IMPACT_WINDOW_S", "CONTOUR_SETTLE_S"]

IMPEDANCE_TYPES = ("pic", "rpic", "pric")
#: Length of the impact transient after the first contact (wall-damping spike), s.
IMPACT_WINDOW_S = 0.05
#: Time from which the PVFC contour error counts as settled, s.
CONTOUR_SETTLE_S = 5.0


# -- helpers ------------------------------------------------------------------------

def _get(system, name):
    try:
        return system[name]
    except KeyError:
        return None


def _ctrl_type(config):
    return config["components"].get("ctrl", {}).get("type")


def _wall_geometry(wall):
    nx, ny = (float(parameter_value(wall, k)) for k in ("nx", "ny"))
    norm = math.hypot(nx, ny)
    return nx / norm, ny / norm, float(parameter_value(wall, "c")), float(parameter_value(wall, "ke"))


def check(config: Mapping[str, Any], system: System) -> None:
    """Roles and settings this kind needs; raises ConfigError before the run starts."""
    missing = [r for r in ("arm", "ctrl", "energy") if _get(system, r) is None]
    if missing:
        raise ConfigError(f"scenario kind 'ch4' needs components named arm, ctrl, energy; "
                          f"missing: {', '.join(missing)}", file=config.get("_file"),
                          key="components")
    ctype = _ctrl_type(config)
    if ctype not in IMPEDANCE_TYPES + ("pvfc",):
        raise ConfigError(f"component 'ctrl' must be one of {', '.join(IMPEDANCE_TYPES)}, pvfc; "
                          f"got {ctype!r}", file=config.get("_file"), key="components.ctrl.type")
    if ctype in IMPEDANCE_TYPES:
        ctrl, energy = system["ctrl"], system["energy"]
        for key in ("Md", "Kd"):
            if tuple(getattr(energy, key)) != tuple(getattr(ctrl, key)):
                raise ConfigError(f"{key} of the monitor {tuple(getattr(energy, key))} differs "
                                  f"from the controller's {tuple(getattr(ctrl, key))}: E would "
                                  f"not be the controller's storage", file=config.get("_file"),
                                  key=f"components.energy.{key}")


def plant_model(arm):
    """The plant's TwoLinkArm from the FMU's parameters (verification side only)."""
    from ...models import TwoLinkArm
    return TwoLinkArm(**{k: float(parameter_value(arm, k)) for k in TwoLinkArm.parameter_names()})


def min_eig_M_minus_JtMdJ(model, Md, q1, q2):
    """Min over samples of the smallest eigenvalue of ``M(q) - J^T Md J``, kg m^2."""
    worst = math.inf
    md1, md2 = Md
    for a, b in zip(np.asarray(q1, float).tolist(), np.asarray(q2, float).tolist()):
        t = model.terms(a, b, 0.0, 0.0)
        J11, J12, J21, J22 = t[8], t[9], t[10], t[11]
        a11 = t[0] - (md1 * J11 * J11 + md2 * J21 * J21)
        a12 = t[1] - (md1 * J11 * J12 + md2 * J21 * J22)
        a22 = t[2] - (md1 * J12 * J12 + md2 * J22 * J22)
        half = 0.5 * (a11 + a22)
        worst = min(worst, half - math.sqrt(max(half * half - (a11 * a22 - a12 * a12), 0.0)))
    return worst


# -- metrics --------------------------------------------------------------------------

def metrics(config: Mapping[str, Any], system: System, result: RunResult) -> dict[str, Any]:
    """Scenario figures (see module doc)."""
    check(config, system)
    m = dict(result.metrics)
    out = {}
    ctype = _ctrl_type(config)
    ctrl, arm, wall = system["ctrl"], system["arm"], _get(system, "wall")
    t = result.time
    col = result.column
    if ctype in IMPEDANCE_TYPES:
        if wall is not None:
            nx, ny, c, ke = _wall_geometry(wall)
            kd1, kd2 = ctrl.Kd
            compliance = nx * nx / kd1 + ny * ny / kd2 + (1.0 / ke if ke > 0 else math.inf)
            xe, ye = ctrl.path.end
            depth = nx * xe + ny * ye - c
            out["ideal_steady_contact_force_N"] = max(depth, 0.0) / compliance
            initial = m.get("initial_storage_J")
            if initial is not None:
                out["force_passivity_bound_N"] = math.sqrt(2.0 * max(initial, 0.0) / compliance)
            force = np.hypot(col("wall.fx"), col("wall.fy"))
            touching = np.nonzero(force > 0.0)[0]
            if len(touching):
                t_contact = float(t[touching[0]])
                out["first_contact_s"] = t_contact
                after = force[t >= t_contact + IMPACT_WINDOW_S]
                out["max_contact_force_after_impact_N"] = float(after.max()) if len(after) else 0.0
        if ctype == "rpic":
            out["min_eig_M_minus_Mhat"] = min_eig_M_minus_JtMdJ(
                plant_model(arm), ctrl.Md, col("arm.q1"), col("arm.q2"))
    else:
        field = ctrl.field
        d = np.hypot(col("arm.x") - field.centre[0], col("arm.y") - field.centre[1]) - field.radius
        late = np.abs(d[t >= CONTOUR_SETTLE_S])
        out["contour_error_final_m"] = float(late.max()) if len(late) else math.nan
        out["contour_error_rms_m"] = float(np.sqrt(np.mean(late ** 2))) if len(late) else math.nan
    return out


# -- plots ----------------------------------------------------------------------------

def _impedance_residual(config, system, result):
    """f_m = Md x_ddot + Dd x_dot + Kd (x - xd) - fe (- f_c) from the recorded signals, N."""
    ctrl = system["ctrl"]
    col, t = result.column, result.time
    (md1, md2), (dd1, dd2), (kd1, kd2) = ctrl.Md, ctrl.Dd, ctrl.Kd
    vx, vy = col("arm.xd"), col("arm.yd")
    ax, ay = np.gradient(vx, t), np.gradient(vy, t)
    fx = col("wall.fx") if _get(system, "wall") is not None else 0.0 * t
    fy = col("wall.fy") if _get(system, "wall") is not None else 0.0 * t
    fmx = md1 * ax + dd1 * vx + kd1 * (col("arm.x") - col("ctrl.xc")) - fx
    fmy = md2 * ay + dd2 * vy + kd2 * (col("arm.y") - col("ctrl.yc")) - fy
    if _ctrl_type(config) == "pric":
        fmx = fmx - col("ctrl.fcx")
        fmy = fmy - col("ctrl.fcy")
    return fmx, fmy


def _wall_line(ax, system, xs, ys):
    wall = _get(system, "wall")
    if wall is None:
        return
    nx, ny, c, _ = _wall_geometry(wall)
    if abs(ny) > 1e-9:
        span = np.array([min(xs) - 0.2, max(xs) + 0.2])
        ax.plot(span, (c - nx * span) / ny, "k-", lw=2, label="wall surface")
    else:
        ax.plot([c / nx, c / nx], [min(ys) - 0.2, max(ys) + 0.2], "k-", lw=2, label="wall surface")


def plots(config: Mapping[str, Any], system: System, result: RunResult,
          outdir: str | Path) -> list[str | Path]:
    """trajectory.png, contact_force.png, energy.png, model_error_force.png (f_m),
    centre_scaling.png (alpha, S) and, with a reference, reference_error.png (x - x_r)."""
    check(config, system)
    outdir = Path(outdir)
    col, t = result.column, result.time
    ctype = _ctrl_type(config)
    m = {**result.metrics, **metrics(config, system, result)}
    written = []
    x, y = col("arm.x"), col("arm.y")
    fig, ax = plt.subplots(figsize=(5.5, 5))
    ax.plot(x, y, label="end effector")
    xs, ys = list(x), list(y)
    if ctype in IMPEDANCE_TYPES:
        ax.plot(col("ctrl.xc"), col("ctrl.yc"), "--", label="impedance centre")
        xs += list(col("ctrl.xc"))
        ys += list(col("ctrl.yc"))
        ref = "ctrl.xr" if ctype == "pric" else ("reference.xr" if "reference.xr" in result.names else None)
        if ref:
            ax.plot(col(ref), col(ref.replace("xr", "yr")), ":", label="reference x_r")
    else:
        f = system["ctrl"].field
        th = np.linspace(0, 2 * np.pi, 400)
        ax.plot(f.centre[0] + f.radius * np.cos(th), f.centre[1] + f.radius * np.sin(th), "--",
                label="desired contour")
    _wall_line(ax, system, xs, ys)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    written.append(save(fig, outdir / "trajectory.png"))
    if _get(system, "wall") is not None:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, np.hypot(col("wall.fx"), col("wall.fy")), label="|contact force|")
        ax.axhline(1.0, color="k", ls=":", lw=1, label="1 N")
        if "force_passivity_bound_N" in m:
            ax.axhline(m["force_passivity_bound_N"], color="r", ls="--", lw=1,
                       label=f"passivity bound {m['force_passivity_bound_N']:.3f} N")
        ax.set_ylim(0, max(2.0, 1.5 * m.get("steady_contact_force_N", 1.0)))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("force (N)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        written.append(save(fig, outdir / "contact_force.png"))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if ctype in IMPEDANCE_TYPES:
        ax.plot(t, col("energy.E_plus_S"), label="E + S")
        ax.plot(t, col("energy.E"), lw=0.8, label="E")
        ax.plot(t, col("ctrl.S"), lw=0.8, label="S")
        ax.axhline(m["initial_storage_J"], color="k", ls="--", label="E0 + S0")
        ax.axhline(m["initial_storage_J"] + m["passivity_tolerance_J"], color="r", ls=":",
                   lw=1, label="E0 + S0 + tolerance")
    else:
        ax.plot(t, col("energy.augmented_energy"), label="augmented kinetic energy")
        ax.plot(t, col("arm.kinetic_energy"), lw=0.8, label="arm")
        ax.plot(t, col("ctrl.flywheel_energy"), lw=0.8, label="flywheel")
        ax.axhline(m["augmented_energy_initial_J"], color="k", ls="--", label="initial")
        ax.axhline(m["augmented_energy_initial_J"] + m["passivity_tolerance_J"], color="r",
                   ls=":", lw=1, label="initial + tolerance")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("energy (J)")
    ax.set_title(f"passivity margin {m['passivity_margin_J']:.3g} J "
                 f"(tolerance {m['passivity_tolerance_J']:.3g} J): "
                 f"{'passive' if m['passive'] else 'NOT passive'}", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    written.append(save(fig, outdir / "energy.png"))
    if ctype in IMPEDANCE_TYPES:
        fmx, fmy = _impedance_residual(config, system, result)
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(t, fmx, label="f_m x")
        ax.plot(t, fmy, label="f_m y")
        if ctype == "pric":
            ax.plot(t, col("ctrl.fcx"), "--", lw=0.8, label="f_c x")
            ax.plot(t, col("ctrl.fcy"), "--", lw=0.8, label="f_c y")
        lim = np.percentile(np.abs(np.r_[fmx, fmy]), 99.5)
        ax.set_ylim(-1.5 * lim - 1e-6, 1.5 * lim + 1e-6)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("force (N)")
        ax.set_title("model-error force f_m = Md x'' + Dd x' + Kd (x - xd) - fe"
                     + (" - f_c" if ctype == "pric" else ""), fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        written.append(save(fig, outdir / "model_error_force.png"))
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 4))
        axes[0].plot(t, col("ctrl.alpha"))
        axes[0].set_ylabel("alpha")
        axes[1].plot(t, col("ctrl.S"))
        axes[1].set_ylabel("S (J)")
        axes[1].set_xlabel("time (s)")
        for a in axes:
            a.grid(alpha=0.3)
        written.append(save(fig, outdir / "centre_scaling.png"))
        ref = "ctrl.xr" if ctype == "pric" else ("reference.xr" if "reference.xr" in result.names else None)
        if ref:
            fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 4))
            ex, ey = x - col(ref), y - col(ref.replace("xr", "yr"))
            vxr, vyr = np.gradient(col(ref), t), np.gradient(col(ref.replace("xr", "yr")), t)
            axes[0].plot(t, ex, label="x_e")
            axes[0].plot(t, ey, label="y_e")
            axes[0].set_ylabel("x - x_r (m)")
            axes[1].plot(t, col("arm.xd") - vxr, label="x")
            axes[1].plot(t, col("arm.yd") - vyr, label="y")
            axes[1].set_ylabel("x_dot - x_r_dot (m/s)")
            axes[1].set_xlabel("time (s)")
            axes[0].set_title(f"rms |x - x_r| = {m.get('rms_error_to_reference_m', math.nan):.3g} m",
                              fontsize=9)
            for a in axes:
                a.grid(alpha=0.3)
                a.legend(fontsize=8)
            written.append(save(fig, outdir / "reference_error.png"))
    else:
        f = system["ctrl"].field
        d = np.hypot(x - f.centre[0], y - f.centre[1]) - f.radius
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.semilogy(t, np.abs(d) + 1e-12)
        ax.axhline(1e-3, color="k", ls="--", lw=1, label="claim: 1 mm")
        ax.axvline(CONTOUR_SETTLE_S, color="0.5", ls=":", lw=1,
                   label=f"from {CONTOUR_SETTLE_S:g} s on")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("|contour error| (m, log)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        written.append(save(fig, outdir / "contour_error.png"))
        K = col("energy.augmented_energy")
        drift = np.abs(K - K[0]) / max(abs(K[0]), 1e-300)
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.semilogy(t, drift + 1e-16, label="|K_bar(t) - K_bar(0)| / K_bar(0)")
        ax.axhline(1e-4, color="r", ls="--", lw=1, label="claim: < 1e-4")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("relative drift (1, log)")
        ax.set_title("augmented kinetic energy (4.1.3)", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        written.append(save(fig, outdir / "energy_drift.png"))
    return written
