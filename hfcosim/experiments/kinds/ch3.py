"""The ``ch3`` kind: centre-of-gravity estimation with two arms (thesis sections 3.2-3.3).

Expects a ``DualArmHold`` FMU named ``arms`` and one or more ``cog_estimator``
components. Each estimator is classified by tracing the wiring back from its right-arm
contact estimator's ``fx`` input:

* ``noise_free``: the wrench comes from an ideal ``ft_sensor`` (sigma 0, no bias, no
  rounding) or from the plant directly;
* ``raw``: from a noisy ``ft_sensor`` without a filter;
* ``filtered``: through a ``wrench_filter``. If both of its filters have
  ``smoother = "rts"``, the same chain is also run offline on the RTS-smoothed
  wrenches (``smoothed``).

Errors are the estimates minus the plant's true CoG (``arms.cog_*``), component by
component, over the estimates the thesis plots. With one contact per arm these are RPg
and LPg (``right``, ``left``, Figs. 3.10-3.13). With two per arm they are RAPg, RBPg,
LAPg and LBPg (``ra``, ``rb``, ``la``, ``lb``, Figs. 3.14-3.17), plus ``right`` and
``left``.

metrics.json (names stable; lengths in m):

* ``cog_max_error_m``: filtered path, max over components and estimates, for
  t >= ``error_window_start_s`` (1 s: "after the first second", section 3.2.3);
* ``cog_max_error_raw_m``: the same for the raw path;
* ``cog_max_error_full_run_m``, ``cog_max_error_raw_full_run_m``: the filtered and raw
  maxima over the whole run, first second included (the window is a choice);
* ``cog_max_error_noise_free_m``: noise-free path, over the **whole** run;
* ``cog_max_error_smoothed_m``: RTS path (when enabled);
* ``cog_rms_error_m``, ``cog_rms_error_raw_m``: ``{x, y, z}`` RMS error over the thesis
  estimates (filtered, raw), t >= 1 s; ``contact_rms_error_m``, ``contact_rms_error_raw_m``:
  RMS of ``|p - p_true|`` of the forearm contact B of both arms. Along the arm (x in
  posture (1)) they show the growth with u of section 3.3; the max over components does
  not, because z (from the load ratio) does not depend on u;
* ``cog_error_by_estimator``: per estimator name, path, and for each estimate and axis
  ``{max, rms, mean}`` in the error window; the same under ``contact_error_by_estimator`` for
  the contact points (forearm contact B) against ``arms.*_pB_*``;
* ``claim_limit_m`` (0.2 mm for one contact, 0.3 mm for two, section 3.2.3; the claims
  themselves are in :mod:`hfcosim.experiments.claims`), ``valid_fraction`` per path;
* ``mode``, ``u_m``, ``contact_separation_m`` (the plant's L_RL) and
  ``estimator_contact_distance_m`` (what the estimators assume).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from ...fmu.component import FMUComponent, parameter_value
from ...errors import ConfigError, HfcosimError
from ...estimation.components import CogEstimator, ContactEstimator, WrenchFilter
from ...estimation.sensor import ForceTorqueSensor
from ...plotting import plt, save

if TYPE_CHECKING:
    from pathlib import Path

    from ...cosim.master import RunResult, System

__all__ = ["metrics", "plots", "ERROR_WINDOW_START_S", "CLAIM_LIMIT_M", "classify"]

#: Errors are taken from this time on ("after the first second"), s.
ERROR_WINDOW_START_S = 1.0
#: Section 3.2.3: maximum error of each CoG component, by contacts per arm, m.
CLAIM_LIMIT_M = {1: 2e-4, 2: 3e-4}
#: Noise-free estimates must be exact to this, m.
NOISE_FREE_LIMIT_M = 1e-9

PATHS = ("noise_free", "raw", "filtered", "smoothed")


def _sources(system):
    return {c.target: c.source for c in system.connections}


def check(config: Mapping[str, Any], system: System) -> list[CogEstimator]:
    """Roles and settings this kind needs; raises ConfigError before the run starts."""
    names = {c.name for c in system.components}
    if "arms" not in names or not isinstance(system["arms"], FMUComponent):
        raise ConfigError("scenario kind 'ch3' needs a DualArmHold FMU component named 'arms'",
                          file=config.get("_file"), key="components")
    cogs = [c for c in system.components if isinstance(c, CogEstimator)]
    if not cogs:
        raise ConfigError("scenario kind 'ch3' needs at least one cog_estimator component",
                          file=config.get("_file"), key="components")
    return cogs


def classify(system: System, cog: CogEstimator) -> tuple[str, dict[str, tuple[ContactEstimator, Any]]]:
    """Path of a CoG estimator and its chain.

    Returns
    -------
    (path, chain)
        ``path`` is ``"noise_free"``, ``"raw"`` or ``"filtered"``. ``chain`` is
        ``{"right": (contact, source), "left": (...)}``, with the contact estimator
        and the component feeding its wrench.
    """
    src = _sources(system)
    chain, kinds = {}, set()
    for side, prefix in (("right", "r"), ("left", "l")):
        port = f"{prefix}_valid"
        if (cog.name, port) not in src:
            raise ConfigError(f"cog estimator {cog.name!r}: input {port} is not wired")
        contact = system[src[(cog.name, port)][0]]
        if not isinstance(contact, ContactEstimator):
            raise ConfigError(f"cog estimator {cog.name!r}: {port} must come from a contact_estimator, "
                              f"got {contact.name!r}")
        feeder = system[src[(contact.name, "fx")][0]]
        if isinstance(feeder, WrenchFilter):
            kinds.add("filtered")
        elif isinstance(feeder, ForceTorqueSensor):
            kinds.add("noise_free" if feeder.ideal else "raw")
        elif getattr(feeder, "hil_measured", False):  # a wrench read from the CAN sensor
            kinds.add("raw")
        else:
            kinds.add("noise_free")
        chain[side] = (contact, feeder)
    if len(kinds) != 1:
        raise ConfigError(f"cog estimator {cog.name!r}: the two arms' wrenches take different paths "
                          f"{sorted(kinds)}")
    return kinds.pop(), chain


def _estimate_names(contacts):
    return ("right", "left") if contacts == 1 else ("ra", "rb", "la", "lb", "right", "left")


def _estimates(result, cog):
    """{estimate: array (n, 3)} and the valid flags (n,) of a recorded CoG estimator."""
    col = result.column
    out = {e: np.column_stack([col(f"{cog.name}.{e}_{c}") for c in "xyz"]) for e in _estimate_names(cog.contacts)}
    return out, col(f"{cog.name}.valid") > 0.5


def _truth(result):
    return np.column_stack([result.column(f"arms.cog_{c}") for c in "xyz"])


def _stats(err, window):
    """{axis: {max, rms, mean}} and the max over axes of |err| rows in ``window``."""
    e = err[window]
    if not len(e):
        return {}, math.nan
    stats = {}
    for i, c in enumerate("xyz"):
        stats[c] = {"max": float(np.abs(e[:, i]).max()), "rms": float(np.sqrt((e[:, i] ** 2).mean())),
                    "mean": float(e[:, i].mean())}
    return stats, float(np.abs(e).max())


def _error_report(estimates, truth, valid, window):
    """Errors of the **outputs** (held last valid values while invalid) over ``window``."""
    report, worst = {}, 0.0
    for name, values in estimates.items():
        stats, peak = _stats(values - truth, window)
        report[name] = stats
        worst = max(worst, peak) if not math.isnan(peak) else math.nan
    report["valid_fraction"] = float(valid[window].mean()) if window.any() else math.nan
    return report, (worst if window.any() else math.nan)


def _contact_truth(result):
    """True forearm contact B of each arm, origin frame."""
    col = result.column
    return {side: np.column_stack([col(f"arms.{s}_pB_{c}") for c in "xyz"])
            for side, s in (("right", "R"), ("left", "L"))}


def _rms_by_axis(estimates, truth, use):
    """RMS error per axis over every estimate's samples in ``use``."""
    if not use.any():
        return None
    sq = np.concatenate([(values - truth)[use] ** 2 for values in estimates.values()])
    return {c: float(np.sqrt(sq[:, i].mean())) for i, c in enumerate("xyz")}


def _contact_rms(result, chain, use):
    """RMS of |p_est - p_true| of the forearm contact B over both arms, or None."""
    truth = _contact_truth(result)
    sq = []
    for side, (contact, _) in chain.items():
        prefix = "pb_" if contact.contacts == 2 else "p"
        try:
            est = np.column_stack([result.column(f"{contact.name}.{prefix}{c}") for c in "xyz"])
        except HfcosimError:
            return None
        sq.append(((est - truth[side])[use] ** 2).sum(axis=1))
    sq = np.concatenate(sq)
    return float(np.sqrt(sq.mean())) if len(sq) else None


def _contact_error(result, chain, window):
    truth = _contact_truth(result)
    out, worst = {}, 0.0
    for side, (contact, _) in chain.items():
        prefix = "pb_" if contact.contacts == 2 else "p"
        try:
            est = np.column_stack([result.column(f"{contact.name}.{prefix}{c}") for c in "xyz"])
        except HfcosimError:  # not recorded
            return None, math.nan
        stats, peak = _stats(est - truth[side], window)
        out[side] = stats
        worst = max(worst, peak)
    return out, worst


def _grid_steps(config, system, result):
    """Master step index of every recorded row."""
    t0, h = system.start_time, system.step
    return np.rint((result.time - t0) / h).astype(int)


def _joint_columns(system, result, contact):
    src = _sources(system)
    cols = []
    for j in ("qA", "qB", "qD", "qE", "qH"):
        comp, port = src[(contact.name, j)]
        cols.append(result.column(f"{comp}.{port}"))
    return np.column_stack(cols)


def _smoothed(system, result, cog, chain, steps):
    """Run the chain offline on RTS-smoothed wrenches: (estimates dict, valid) or None."""
    filters = [feeder for _, feeder in chain.values()]
    if not all(isinstance(f, WrenchFilter) and f.smoother == "rts" for f in filters):
        return None
    wrenches = {}
    for side, (_contact, feeder) in chain.items():
        grid = feeder.smoothed_on_grid()
        if grid is None:
            return None
        wrenches[side] = grid[np.clip(steps, 0, len(grid) - 1)]
    joints = {side: _joint_columns(system, result, contact) for side, (contact, _) in chain.items()}
    n = len(steps)
    names = _estimate_names(cog.contacts)
    layout = ["cog", "right", "left"] + (["ra", "rb", "la", "lb"] if cog.contacts == 2 else [])
    out = {e: np.zeros((n, 3)) for e in names}
    valid = np.zeros(n, bool)
    for k in range(n):
        if k:  # hold the last estimate, as the components do
            for e in names:
                out[e][k] = out[e][k - 1]
        arms = {}
        ok = True
        for side, (contact, _) in chain.items():
            w = wrenches[side][k]
            if not np.isfinite(w).all():
                ok = False
                break
            good, _, vals, _ = contact.estimate(w.tolist(), joints[side][k].tolist())
            if not good:
                ok = False
                break
            arms[side] = vals
        if not ok:
            continue
        good, _, vals = cog.estimate(arms["right"], arms["left"])
        if not good:
            continue
        valid[k] = True
        for i, e in enumerate(layout):
            if e in out:
                out[e][k] = vals[3 * i:3 * i + 3]
    return out, valid


def metrics(config: Mapping[str, Any], system: System, result: RunResult) -> dict[str, Any]:
    """CoG error metrics of every estimator path (see the module docstring)."""
    cogs = check(config, system)
    arms = system["arms"]
    mode = int(parameter_value(arms, "mode"))
    truth = _truth(result)
    window = result.time >= system.start_time + ERROR_WINDOW_START_S - 1e-9
    everywhere = np.ones(len(result.time), bool)
    steps = _grid_steps(config, system, result)
    headline = {p: None for p in PATHS}
    full_run = {}
    valid_fraction = {}
    rms_axis, rms_contact = {}, {}
    cog_error, contact_error = {}, {}
    distances = set()
    for cog in cogs:
        path, chain = classify(system, cog)
        distances.add(cog.cylinder.contact_distance)
        est, valid = _estimates(result, cog)
        win = everywhere if path == "noise_free" else window
        report, worst = _error_report(est, truth, valid, win)
        cog_error[cog.name] = {"path": path, **report}
        if headline[path] is None:
            headline[path] = worst
            full_run[path] = _error_report(est, truth, valid, everywhere)[1]
            valid_fraction[path] = report["valid_fraction"]
            rms_axis[path] = _rms_by_axis(est, truth, win)
            rms_contact[path] = _contact_rms(result, chain, win)
        contacts, cworst = _contact_error(result, chain, win)
        if contacts is not None:
            contact_error[cog.name] = {"path": path, **contacts, "max": cworst}
        if path == "filtered":
            smooth = _smoothed(system, result, cog, chain, steps)
            if smooth is not None:
                s_est, s_valid = smooth
                s_report, s_worst = _error_report(s_est, truth, s_valid, window)
                cog_error[f"{cog.name}:rts"] = {"path": "smoothed", **s_report}
                if headline["smoothed"] is None:
                    headline["smoothed"] = s_worst
    limit = CLAIM_LIMIT_M[mode]
    out = {
        "mode": mode,
        "u_m": float(parameter_value(arms, "u")) if mode == 1 else None,
        "error_window_start_s": ERROR_WINDOW_START_S,
        "claim_limit_m": limit,
        "contact_separation_m": float(result.column("arms.contact_separation")[-1]),
        "estimator_contact_distance_m": sorted(d if d is not None else 0.0 for d in distances),
        "cog_error_by_estimator": cog_error,
        "contact_error_by_estimator": contact_error,
    }
    names = {"filtered": "cog_max_error_m", "raw": "cog_max_error_raw_m",
             "noise_free": "cog_max_error_noise_free_m", "smoothed": "cog_max_error_smoothed_m"}
    for path, key in names.items():
        if headline[path] is not None:
            out[key] = headline[path]
    for path, suffix in (("filtered", ""), ("raw", "_raw")):
        if rms_axis.get(path) is not None:
            out[f"cog_rms_error{suffix}_m"] = rms_axis[path]
        if rms_contact.get(path) is not None:
            out[f"contact_rms_error{suffix}_m"] = rms_contact[path]
    for path, key in (("filtered", "cog_max_error_full_run_m"),
                      ("raw", "cog_max_error_raw_full_run_m")):
        if path in full_run:
            out[key] = full_run[path]
    out["valid_fraction"] = valid_fraction
    return out


_TITLES = {"right": "by right", "left": "by left", "ra": "by right point A", "rb": "by right point B",
           "la": "by left point A", "lb": "by left point B"}
_FILES = {"right": "cog_by_right.png", "left": "cog_by_left.png", "ra": "cog_by_right_A.png",
          "rb": "cog_by_right_B.png", "la": "cog_by_left_A.png", "lb": "cog_by_left_B.png"}


def plots(config: Mapping[str, Any], system: System, result: RunResult, outdir: Path) -> list[str | Path]:
    """One figure per thesis estimate (Figs. 3.10-3.17).

    Each figure has three panels. The top shows the filtered CoG components over time,
    with the true values dashed. The middle shows the raw errors (no filter), and the
    bottom the filtered errors against the claim limit of section 3.2.3, both in mm.
    """
    cogs = check(config, system)
    by_path = {}
    for cog in cogs:
        path, _ = classify(system, cog)
        by_path.setdefault(path, cog)
    main = by_path.get("filtered") or by_path.get("raw") or by_path.get("noise_free")
    raw = by_path.get("raw")
    truth = _truth(result)
    t = result.time
    written = []
    est_main, _ = _estimates(result, main)
    est_raw = _estimates(result, raw)[0] if raw is not None else None
    every = max(1, len(t) // 4000)
    limit = CLAIM_LIMIT_M[main.contacts]
    colours = ("tab:blue", "tab:orange", "tab:green")
    thesis_estimates = ["left", "right"] if main.contacts == 1 else ["la", "lb", "ra", "rb"]
    written.append(_overview(outdir, t, truth, est_main, est_raw, thesis_estimates, limit, every, colours))
    for name in thesis_estimates:
        panels = 3 if est_raw is not None else 2
        fig, axes = plt.subplots(panels, 1, figsize=(7, 2.4 * panels + 1), sharex=True)
        ax, ax_err = axes[0], axes[-1]
        for i, c in enumerate("xyz"):
            ax.plot(t[::every], est_main[name][::every, i], lw=1.2, color=colours[i], label=f"Pg_{c}")
            ax.plot(t[::every], truth[::every, i], "--", color="k", lw=0.8)
            if est_raw is not None:
                axes[1].plot(t[::every], 1e3 * (est_raw[name] - truth)[::every, i], lw=0.4, color=colours[i],
                             alpha=0.7, label=c)
            ax_err.plot(t[::every], 1e3 * (est_main[name] - truth)[::every, i], lw=1.0, color=colours[i], label=c)
        ax.plot([], [], "--", color="k", lw=0.8, label="true")
        ax.set_ylabel("distance (m)")
        ax.set_title(f"Estimated vector from the origin to the centre of gravity ({_TITLES[name]})", fontsize=10)
        ax.legend(ncol=4, fontsize=8, loc="upper right")
        if est_raw is not None:
            axes[1].set_ylabel("raw error (mm)")
            axes[1].legend(ncol=3, fontsize=8, loc="upper right")
        for s in (-1, 1):
            ax_err.axhline(s * 1e3 * limit, color="r", lw=0.8, ls=":")
        ax_err.axvline(ERROR_WINDOW_START_S, color="0.5", lw=0.8, ls=":")
        ax_err.set_ylabel(f"{'filtered' if main is by_path.get('filtered') else ''} error (mm)")
        ax_err.set_ylim(-2e3 * limit, 2e3 * limit)
        ax_err.legend(ncol=3, fontsize=8, loc="upper right", title=f"claim: |error| <= {1e3 * limit:g} mm after "
                      f"{ERROR_WINDOW_START_S:g} s", title_fontsize=8)
        ax_err.set_xlabel("time (s)")
        for a in axes:
            a.grid(alpha=0.3)
        written.append(save(fig, outdir / _FILES[name]))
    return written


def _overview(outdir, t, truth, est_main, est_raw, names, limit, every, colours):
    """cog.png: the estimates of all thesis estimates over time, and their errors against the claim."""
    panels = 3 if est_raw is not None else 2
    fig, axes = plt.subplots(panels, 1, figsize=(7, 2.6 * panels + 1), sharex=True,
                             gridspec_kw={"height_ratios": [3] + [2] * (panels - 1)})
    ax, ax_err = axes[0], axes[-1]
    late = t >= ERROR_WINDOW_START_S - 1e-9
    worst = max(float(np.abs(est_main[n] - truth)[late].max()) for n in names) if late.any() else math.nan
    full = max(float(np.abs(est_main[n] - truth).max()) for n in names)
    raw_worst = (max(float(np.abs(est_raw[n] - truth)[late].max()) for n in names)
                 if est_raw is not None and late.any() else math.nan)
    for i, c in enumerate("xyz"):
        for k, n in enumerate(names):
            ax.plot(t[::every], est_main[n][::every, i], lw=1.0, color=colours[i],
                    label=f"Pg_{c}" if k == 0 else None)
            ax_err.plot(t[::every], 1e3 * (est_main[n] - truth)[::every, i], lw=0.7, color=colours[i],
                        label=c if k == 0 else None)
            if est_raw is not None:
                axes[1].plot(t[::every], 1e3 * (est_raw[n] - truth)[::every, i], lw=0.3,
                             color=colours[i], alpha=0.6, label=c if k == 0 else None)
        ax.plot(t[::every], truth[::every, i], "--", color="k", lw=0.8)
    ax.plot([], [], "--", color="k", lw=0.8, label="true")
    ax.set_ylabel("distance (m)")
    ax.set_title("Centre of gravity (origin frame: x forward, y down, z left), filtered estimates\n"
                 + ", ".join(_TITLES[m] for m in names), fontsize=9)
    ax.legend(ncol=4, fontsize=8, loc="upper right")
    for sign in (-1, 1):
        ax_err.axhline(sign * 1e3 * limit, color="r", lw=0.8, ls=":")
    ax_err.axvline(ERROR_WINDOW_START_S, color="0.5", lw=0.8, ls=":")
    ax_err.set_ylim(-2e3 * limit, 2e3 * limit)
    ax_err.set_ylabel("error (mm)")
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("filtered error (mm)")
    ax_err.set_title(f"filtered (Kalman, chosen): max {1e3 * worst:.3f} mm after "
                     f"{ERROR_WINDOW_START_S:g} s, {1e3 * full:.3f} mm full run; "
                     f"bound {1e3 * limit:g} mm (red)", fontsize=8)
    ax_err.legend(ncol=3, fontsize=8, loc="upper right")
    if est_raw is not None:
        for sign in (-1, 1):
            axes[1].axhline(sign * 1e3 * limit, color="r", lw=0.8, ls=":")
        axes[1].axvline(ERROR_WINDOW_START_S, color="0.5", lw=0.8, ls=":")
        axes[1].set_ylabel("raw error (mm)")
        axes[1].set_title(f"raw per-sample estimate (the thesis' method): max {1e3 * raw_worst:.2f} mm "
                          f"after {ERROR_WINDOW_START_S:g} s", fontsize=8)
        axes[1].legend(ncol=3, fontsize=8, loc="upper right")
    for a in axes:
        a.grid(alpha=0.3)
    return save(fig, outdir / "cog.png")
