"""The ``ch4`` scenario kind: passivity-based control of thesis chapter 4 (4.5 and PVFC).

Component roles (by name): ``arm`` (TwoLinkArm FMU), ``ctrl`` (``pic``, ``rpic``,
``pric`` or ``pvfc``), ``energy`` (``passivity_monitor`` or ``augmented_energy_monitor``),
optionally ``wall`` (Wall FMU), ``reference`` (``impedance_reference``) and ``claims``
(:class:`Claims`: which thesis statements this run checks).

Metrics added to metrics.json (besides those of the components):

* impedance controllers: ``ideal_steady_contact_force_N`` (impedance and wall springs in
  series at the end of the centre path), ``force_passivity_bound_N`` (the largest static
  force compatible with ``E + S <= E0 + S0``: ``sqrt(2 (E0 + S0) / (n^T Kd^-1 n + 1/ke))``),
  ``first_contact_s``, ``max_contact_force_after_impact_N`` (max force from
  ``impact_window`` after the first contact on), and for RPIC
  ``min_eig_M_minus_Mhat``: the minimum over the recorded joint angles of the smallest
  eigenvalue of ``M - J^T Md J`` with the *plant's* parameters (the verification side may
  read them; the controller never does; it reports ``min_eig_M_minus_Mhat_model`` with
  its own model);
* PVFC: ``contour_error_final_m`` (max ``|r - R|`` of the plant's end effector from
  ``contour_settle_s`` on), ``contour_error_rms_m``;
* ``claim_<name>``: ``{"holds": bool, "measured": ..., "criterion": str}`` for every
  claim configured in ``claims``, and ``claims_hold`` (all of them).
"""

import math
from pathlib import Path

import numpy as np

from ...config import Field
from ...cosim.component import Component
from ...fmu.component import parameter_value
from ...errors import ConfigError
from ...plotting import plt, save

__all__ = ["Claims", "metrics", "plots", "IMPEDANCE_TYPES"]

IMPEDANCE_TYPES = ("pic", "rpic", "pric")


class Claims(Component):
    """The thesis claims a ch4 run checks (no ports; read by the ``ch4`` kind).

    Every key is optional; each given key adds one ``claim_*`` entry to metrics.json.
    """

    config_schema = {
        "passive": Field(bool, None, doc="expected passivity verdict of the energy monitor"),
        "steady_force_N": Field(float, None, gt=0.0, doc="claimed steady contact force, N"),
        "steady_force_at_most_N": Field(float, None, gt=0.0,
                                        doc="claimed upper bound of the steady force, N"),
        "steady_force_rel_tol": Field(float, 0.02, ge=0.0, doc="relative tolerance of the two "
                                                               "steady-force claims"),
        "force_exceeds_N": Field(float, None, gt=0.0, doc="claimed: the contact force exceeds "
                                                          "this value during the run, N"),
        "impact_window": Field(float, 0.05, ge=0.0, doc="length of the impact transient after "
                                                        "the first contact, s"),
        "premise": Field(bool, None, doc="RPIC: M - J^T Md J positive definite along the run "
                                         "(plant parameters)"),
        "rms_error_ratio_min": Field(float, None, gt=0.0, doc="claimed: rms |x - x_r| of the "
                                     "runs in rms_error_ratio_against is at least this many "
                                     "times this run's"),
        "rms_error_ratio_against": Field("strings", [], doc="configs (relative to this file) "
                                         "whose rms error is compared"),
        "energy_drift_max": Field(float, None, gt=0.0, doc="claimed bound of the relative drift "
                                                           "of the augmented kinetic energy"),
        "contour_error_max_m": Field(float, None, gt=0.0, doc="claimed bound of the contour "
                                                              "error after contour_settle_s, m"),
        "contour_settle_s": Field(float, 5.0, ge=0.0, doc="time after which the contour error "
                                                          "is measured, s"),
    }
    stateful = False

    def __init__(self, name, claims, base_dir="."):
        super().__init__(name, [], [])
        self.claims = dict(claims)
        self.base_dir = Path(base_dir)

    @classmethod
    def check_config(cls, name, cfg, file, base_dir):
        # make the comparison configs absolute, so the resolved config saved in a run
        # folder still finds them
        paths = []
        for i, rel in enumerate(cfg.get("rms_error_ratio_against", [])):
            path = Path(rel) if Path(rel).is_absolute() else Path(base_dir) / rel
            if not path.is_file():
                raise ConfigError(f"comparison config {rel!r} not found", file=file,
                                  key=f"components.{name}.rms_error_ratio_against[{i}]")
            paths.append(str(path.resolve()))
        cfg["rms_error_ratio_against"] = paths
        if cfg.get("rms_error_ratio_min") is not None and not paths:
            raise ConfigError("rms_error_ratio_min needs rms_error_ratio_against", file=file,
                              key=f"components.{name}.rms_error_ratio_against")

    @classmethod
    def from_config(cls, name, cfg, context):
        return cls(name, cfg, context.base_dir)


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


def check(config, system):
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


_RMS_CACHE = {}


def _rms_of_config(path):
    """rms_error_to_reference_m of another ch4 config, run in-process (cached by content)."""
    from ...config import dump_toml
    from ...cosim.builder import load_config
    from ...cosim.builder import build_system
    config = load_config(path)
    key = dump_toml({k: v for k, v in config.items() if not k.startswith("_")})
    if key not in _RMS_CACHE:
        with build_system(config) as system:
            result = system.run()
        if result.status != "complete":
            raise ConfigError(f"comparison run failed: {result.error or result.status}",
                              file=str(path))
        _RMS_CACHE[key] = result.metrics.get("rms_error_to_reference_m")
    return _RMS_CACHE[key]


def remember_rms(config, value):
    """Cache this run's rms error so a later comparison does not rerun it."""
    from ...config import dump_toml
    key = dump_toml({k: v for k, v in config.items() if not k.startswith("_")})
    _RMS_CACHE[key] = value


def _claim(out, name, holds, measured, criterion):
    out[f"claim_{name}"] = {"holds": bool(holds), "measured": measured, "criterion": criterion}


# -- metrics --------------------------------------------------------------------------

def metrics(config, system, result):
    """Scenario figures and the configured claims (see module doc)."""
    check(config, system)
    m = dict(result.metrics)
    out = {}
    ctype = _ctrl_type(config)
    ctrl, arm, wall = system["ctrl"], system["arm"], _get(system, "wall")
    t = result.time
    col = result.column
    if ctype in IMPEDANCE_TYPES:
        if "rms_error_to_reference_m" in m:
            remember_rms(config, m["rms_error_to_reference_m"])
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
                window = system["claims"].claims["impact_window"] if _get(system, "claims") else 0.05
                after = force[t >= t_contact + window]
                out["max_contact_force_after_impact_N"] = float(after.max()) if len(after) else 0.0
        if ctype == "rpic":
            out["min_eig_M_minus_Mhat"] = min_eig_M_minus_JtMdJ(
                plant_model(arm), ctrl.Md, col("arm.q1"), col("arm.q2"))
    else:
        field = ctrl.field
        d = np.hypot(col("arm.x") - field.centre[0], col("arm.y") - field.centre[1]) - field.radius
        settle = system["claims"].claims["contour_settle_s"] if _get(system, "claims") else 5.0
        late = np.abs(d[t >= settle])
        out["contour_error_final_m"] = float(late.max()) if len(late) else math.nan
        out["contour_error_rms_m"] = float(np.sqrt(np.mean(late ** 2))) if len(late) else math.nan
    out.update(_claims(config, system, {**m, **out}))
    system.ch4_metrics = out
    return out


def _claims(config, system, m):
    claims = _get(system, "claims")
    if claims is None:
        return {}
    c = claims.claims
    out = {}
    tol = c["steady_force_rel_tol"]
    if c.get("passive") is not None:
        margin, bound = m.get("passivity_margin_J"), m.get("passivity_tolerance_J")
        verdict = m.get("passive")
        word = "passive" if c["passive"] else "not_passive"
        _claim(out, word, verdict is c["passive"], margin,
               f"passivity_margin_J {'<=' if c['passive'] else '>'} tolerance {bound:.3g} J")
    if c.get("steady_force_N") is not None:
        F, target = m.get("steady_contact_force_N"), c["steady_force_N"]
        _claim(out, "steady_force", F is not None and abs(F - target) <= tol * target, F,
               f"steady force within {100 * tol:g} % of {target:g} N")
    if c.get("steady_force_at_most_N") is not None:
        F, bound = m.get("steady_contact_force_N"), c["steady_force_at_most_N"]
        _claim(out, "steady_force_at_most", F is not None and F <= bound * (1 + tol), F,
               f"steady force <= {bound:g} N (+{100 * tol:g} %)")
    if c.get("force_exceeds_N") is not None:
        F, bound = m.get("max_contact_force_N"), c["force_exceeds_N"]
        _claim(out, "force_overshoot", F is not None and F > bound, F,
               f"max contact force > {bound:g} N")
        F2 = m.get("max_contact_force_after_impact_N")
        _claim(out, "force_overshoot_after_impact", F2 is not None and F2 > bound, F2,
               f"max contact force > {bound:g} N after the first {c['impact_window']:g} s of "
               f"contact (excludes the wall-damping impact spike)")
    if c.get("premise") is not None:
        e = m.get("min_eig_M_minus_Mhat")
        _claim(out, "rpic_premise", e is not None and (e > 0) is c["premise"], e,
               "min eigenvalue of M - J^T Md J (plant) > 0 along the run")
    if c.get("rms_error_ratio_min") is not None:
        own = m.get("rms_error_to_reference_m")
        ratios = {}
        for rel in c["rms_error_ratio_against"]:
            path = Path(rel) if Path(rel).is_absolute() else claims.base_dir / rel
            other = _rms_of_config(path)
            ratios[Path(rel).stem] = other / own if own and other is not None else math.nan
        holds = bool(ratios) and all(r >= c["rms_error_ratio_min"] for r in ratios.values())
        _claim(out, "rms_error_ratio", holds, ratios,
               f"rms |x - x_r| of {', '.join(ratios)} >= {c['rms_error_ratio_min']:g} x this run's")
    if c.get("energy_drift_max") is not None:
        drift = m.get("augmented_energy_drift_rel")
        _claim(out, "energy_constant", drift is not None and drift < c["energy_drift_max"], drift,
               f"relative drift of the augmented kinetic energy < {c['energy_drift_max']:g}")
    if c.get("contour_error_max_m") is not None:
        d = m.get("contour_error_final_m")
        _claim(out, "contour_error", d is not None and d < c["contour_error_max_m"], d,
               f"contour error < {c['contour_error_max_m']:g} m after {c['contour_settle_s']:g} s")
    out["claims_hold"] = all(v["holds"] for k, v in out.items() if k.startswith("claim_"))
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


def plots(config, system, result, outdir):
    """trajectory.png, contact_force.png, energy.png, model_error_force.png (f_m),
    centre_scaling.png (alpha, S) and, with a reference, reference_error.png (x - x_r)."""
    check(config, system)
    outdir = Path(outdir)
    col, t = result.column, result.time
    ctype = _ctrl_type(config)
    kind_metrics = getattr(system, "ch4_metrics", None)
    if kind_metrics is None:
        kind_metrics = metrics(config, system, result)
    m = {**result.metrics, **kind_metrics}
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
    else:
        ax.plot(t, col("energy.augmented_energy"), label="augmented kinetic energy")
        ax.plot(t, col("arm.kinetic_energy"), lw=0.8, label="arm")
        ax.plot(t, col("ctrl.flywheel_energy"), lw=0.8, label="flywheel")
        ax.axhline(m["augmented_energy_initial_J"], color="k", ls="--", label="initial")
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
        ax.axhline(1e-3, color="k", ls="--", lw=1, label="1 mm")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("|contour error| (m)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
        written.append(save(fig, outdir / "contour_error.png"))
    return written
