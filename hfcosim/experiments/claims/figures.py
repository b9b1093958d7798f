"""Figures drawn from several runs for the claims they show, each with the claimed bound drawn."""

from __future__ import annotations

import numpy as np

from .studies import (
    IMPACT_WINDOW_S, LINK_MASSES_KG, NOISE_FACTORS, PATH_DIRECTIONS_DEG, PATH_LENGTH_M, _SIGMA_F, _mass_name,
    _path_name,
)
from .measures import _noise_sweep, noise_crossing

__all__ = []


def _columns(run_dir, names):
    """Columns of a run's results.csv: {name: array}."""
    path = run_dir / "results.csv"
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    idx = [header.index(n) for n in names]
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=idx, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def _force_since_contact(run_dir):
    c = _columns(run_dir, ["time", "wall.fx", "wall.fy"])
    f = np.hypot(c["wall.fx"], c["wall.fy"])
    touch = np.nonzero(f > 0)[0]
    t0 = c["time"][touch[0]] if len(touch) else 0.0
    return c["time"] - t0, f


def _draw_pic_force(runs, metrics, path):
    from ...plotting import plt, save
    bound = metrics["ch4/pic_exact"]["force_passivity_bound_N"]
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for name, label in (("ch4/pic_exact", "fast approach (shipped: 4 s path)"),
                        ("ch4/pic_exact_slow", "slow approach (40 s path)")):
        t, f = _force_since_contact(runs / name)
        keep = t >= 0.0
        ax.plot(t[keep], f[keep], lw=1.2, label=f"{label}: steady "
                f"{metrics[name]['steady_contact_force_N']:.4f} N")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="thesis: 1 N")
    ax.axhline(bound, color="r", ls="--", lw=1, label=f"passivity bound {bound:.4f} N")
    ax.set_ylim(0.0, 1.2)
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_xlim(0.0, None)
    ax.set_xlabel("time since first contact (s, linear to 1 s, log beyond)")
    ax.set_ylabel("|contact force| (N)")
    ax.set_title("PIC, exact model (4.5.1): the force settles below the passivity bound\n"
                 "(impact spike above 1.2 N clipped)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3, which="both")
    save(fig, path)


def _draw_after_impact(runs, metrics, path):
    from ...plotting import plt, save
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for name, label in (("ch4/pic_mass18", "m_hat = 1.8 m"), ("ch4/pic_exact", "exact model")):
        t, f = _force_since_contact(runs / name)
        keep = t >= -0.2
        ax.plot(t[keep], f[keep], lw=1.2, label=f"{label}: max after impact "
                f"{metrics[name]['max_contact_force_after_impact_N']:.3f} N, peak "
                f"{metrics[name]['max_contact_force_N']:.2f} N")
    ax.axvspan(0, IMPACT_WINDOW_S, color="0.85", label=f"impact window {IMPACT_WINDOW_S:g} s")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="thesis: exceeds 1 N")
    ax.set_ylim(0.0, 1.5)
    ax.set_xlabel("time since first contact (s)")
    ax.set_ylabel("|contact force| (N)")
    ax.set_title("PIC with m_hat = 1.8 m (4.5.1): force after the impact spike (clipped)",
                 fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    save(fig, path)


def _draw_path_study(runs, metrics, path):
    from ...plotting import plt, save
    names = [_path_name(d) for d in PATH_DIRECTIONS_DEG]
    excess = np.array([1e3 * metrics[n]["passivity_margin_J"] for n in names])
    lost = np.array([not metrics[n]["passive"] for n in names])
    tol = 1e3 * metrics[names[0]]["passivity_tolerance_J"]
    th = np.radians(PATH_DIRECTIONS_DEG)
    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    ax.bar(th, np.maximum(excess, 0), width=np.radians(12), color=np.where(lost, "tab:red",
           "tab:blue"), alpha=0.8)
    ring = np.linspace(0, 2 * np.pi, 200)
    ax.plot(ring, np.full_like(ring, tol), "k--", lw=1)
    ax.set_title("excess max(E + S) - (E0 + S0) (mJ) by direction\nof the centre path; "
                 "dashed: tolerance", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.bar(PATH_DIRECTIONS_DEG, excess, width=12, color=np.where(lost, "tab:red", "tab:blue"))
    ax2.axhline(tol, color="k", ls="--", lw=1, label=f"tolerance {tol:.3g} mJ (1 % of E0 + S0)")
    ax2.axhline(0, color="k", lw=0.8)
    ax2.set_xlabel("direction of the free-motion centre path (deg, from +x)")
    ax2.set_ylabel("max(E + S) - (E0 + S0) (mJ)")
    ax2.set_title(f"case (2) model errors, {PATH_LENGTH_M:g} m paths from (1, 1) m: "
                  f"{lost.sum()} of {len(lost)} lose passivity (red)", fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    save(fig, path)


def _draw_noise_sweep(runs, metrics, path):
    from ...plotting import plt, save
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for base, limit, colour in (("ch3/single_u010", 0.2, "tab:blue"), ("ch3/dual", 0.3,
                                                                      "tab:orange")):
        factors = list(NOISE_FACTORS) + [1.0]
        err = [1e3 * metrics[n]["cog_max_error_raw_m"] for n in _noise_sweep(base)]
        err.append(1e3 * metrics[base]["cog_max_error_raw_m"])
        sig = [f * _SIGMA_F for f in factors]
        ax.loglog(sig, err, "o-", color=colour, label=f"{base}: raw per-sample estimate")
        ax.axhline(limit, color=colour, ls="--", lw=1, label=f"thesis bound {limit:g} mm")
        cross = noise_crossing(factors, err, limit)
        if cross is not None:
            ax.plot([cross * _SIGMA_F], [limit], "kx", ms=9)
            ax.annotate(f"{cross * _SIGMA_F:.2g} N", (cross * _SIGMA_F, limit),
                        textcoords="offset points", xytext=(5, -14), fontsize=8)
        filt = 1e3 * metrics[base]["cog_max_error_m"]
        ax.plot([_SIGMA_F], [filt], "s", color=colour, mfc="none",
                label=f"{base}: Kalman-filtered (chosen tau)")
    ax.axvline(_SIGMA_F, color="0.5", ls=":", lw=1, label="chosen sigma_F = 0.05 N")
    ax.set_xlabel("sensor force noise sigma_F (N); sigma_M = sigma_F x 0.05 m")
    ax.set_ylabel("max CoG error after 1 s (mm)")
    ax.set_title("3.2.3: sensor noise at which the per-sample estimate meets the bound (x)",
                 fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    save(fig, path)


def _draw_mass(runs, metrics, path):
    from ...plotting import plt, save
    viol = []
    for mass in LINK_MASSES_KG:
        viol.append(metrics[_mass_name(mass)]["max_tension_violation_N"])
    fig, ax = plt.subplots(figsize=(6.5, 4))
    pos = np.arange(len(LINK_MASSES_KG))
    ax.bar(pos, viol, color=["tab:green" if v == 0 else "tab:red" for v in viol])
    for p, v in zip(pos, viol):
        ax.annotate(f"{v:.3g} N", (p, v), textcoords="offset points", xytext=(0, 3),
                    ha="center", fontsize=9)
    ax.set_yscale("symlog", linthresh=0.01)
    ax.axhline(0.0, color="k", lw=1, label="claim: no violation (0 N)")
    ax.set_xticks(pos, [f"{m:g} kg" + (" (shipped)" if m == 0.5 else "") for m in LINK_MASSES_KG])
    ax.set_xlabel("mass of each link (Table 5.1 lost; I = m L^2 / 12)")
    ax.set_ylabel("max tension violation of [0, 5] N (N, symlog)")
    ax.set_title("gamma = 1 held fixed (5.4): tension limits against the lost link masses",
                 fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)


def _draw_rms(runs, metrics, path):
    from ...plotting import plt, save
    names = ("ch4/case2_pic_errors", "ch4/case3_rpic_errors", "ch4/case4_pric_errors")
    rms = [1e3 * metrics[n]["rms_error_to_reference_m"] for n in names]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.bar(["(2) PIC", "(3) RPIC", "(4) PRIC"], rms, color=["tab:red", "tab:orange", "tab:green"])
    ax.axhline(rms[2] * 10, color="k", ls="--", lw=1, label="10 x PRIC")
    ax.set_yscale("log")
    ax.set_ylabel("RMS |x - x_r| (mm, log)")
    ax.set_title("4.5.2: distance to the ideal impedance response, cases (2)-(4)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")
    save(fig, path)


def _draw_u(runs, metrics, path):
    from ...plotting import plt, save
    vals = [1e3 * metrics[n]["contact_rms_error_raw_m"] for n in ("ch3/single_u010",
                                                                  "ch3/single_u025")]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar(["u = 0.10 m", "u = 0.25 m"], vals, color="tab:blue")
    ax.axhline(1.2 * vals[0], color="k", ls="--", lw=1, label="+20 % of u = 0.10 m")
    ax.set_ylabel("raw contact-point RMS error (mm)")
    ax.set_title("3.3: the estimation error grows with the contact distance u", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)


def _draw_noise_free(runs, metrics, path):
    from ...plotting import plt, save
    names = ("ch3/single_u010", "ch3/single_u025", "ch3/dual")
    vals = [max(1e3 * metrics[n]["cog_max_error_noise_free_m"], 1e-16) for n in names]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.bar([n.split("/")[1] for n in names], vals, color="tab:blue")
    ax.axhline(1e-6, color="r", ls="--", lw=1, label="bound 1e-6 mm (1e-9 m)")
    ax.set_yscale("log")
    ax.set_ylim(1e-17, 1e-3)
    ax.set_ylabel("max CoG error, noise-free, whole run (mm, log)")
    ax.set_title("3.2: with ideal sensors the estimate is exact", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")
    save(fig, path)


def _draw_faults(runs, metrics, path):
    from ...plotting import plt, save
    faults = metrics["hil/pric_case4_faults"].get("faults", [])
    kinds = [f"{f['kind']} ({f['device']})" for f in faults]
    lat = [f.get("detection_latency_cycles", np.nan) for f in faults]
    bnd = [f.get("detection_bound_cycles", np.nan) for f in faults]
    fig, ax = plt.subplots(figsize=(7.5, 4))
    pos = np.arange(len(kinds))
    ax.bar(pos - 0.2, lat, width=0.4, label="detection latency")
    ax.bar(pos + 0.2, bnd, width=0.4, color="0.6", label="bound")
    ax.set_xticks(pos, kinds, rotation=20, fontsize=8)
    ax.set_ylabel("control cycles (1 ms each)")
    ax.set_title("HIL fault rehearsal: detection latency against its bound", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save(fig, path)
