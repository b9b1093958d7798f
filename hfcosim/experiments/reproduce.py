"""`hfcosim reproduce`: run every thesis scenario and write one report.

The report (``report.md`` and a self-contained ``report.html`` with the figures
embedded) has, per chapter, a table ``claim | thesis | measured | verdict`` — every
claim of the chapter issues, checked on the metrics of the runs — the figure that
shows each claim, and every parameter of every scenario, with the ones the thesis text
lost (and this project chose) marked.  A failed claim is reported as failed; the
report is still written whole and the command exits with status 1.

The claims live in :data:`CLAIMS`; each names the scenarios it needs (config paths
relative to ``configs/`` without ``.toml``), a check on their metrics and a figure.
"""

import base64
import html
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ..cosim.builder import load_config
from ..errors import HfcosimError

__all__ = ["Claim", "CLAIMS", "reproduce", "config_root"]


def config_root():
    """The folder of the shipped scenario configs.

    ``hfcosim/_configs`` in an installed package (the distribution maps it to
    ``configs/``), else the checkout's ``configs/`` next to the package.
    """
    package = Path(__file__).resolve().parents[1]
    installed = package / "_configs"
    return installed if installed.is_dir() else package.parent / "configs"


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis, checked on run metrics.

    Attributes
    ----------
    chapter : str
    text : str
        What is claimed.
    thesis : str
        What the thesis states (value, figure or section).
    scenarios : tuple of str
        Scenario names (config paths relative to configs/, no suffix) it needs.
    check : callable
        ``check(metrics)`` with ``metrics[scenario] -> dict``; returns
        ``(measured: str, passed: bool)``.
    figure : str
        ``scenario/file.png`` of the figure that shows the claim.
    """

    chapter: str
    text: str
    thesis: str
    scenarios: tuple
    check: object
    figure: str = ""


def _num(m, key):
    value = m.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise KeyError(f"metric {key!r} missing")
    return float(value)


def _force_matches_prediction(m):
    s = m["impedance_wall"]
    steady, pred = _num(s, "steady_contact_force_N"), _num(s, "predicted_contact_force_N")
    return f"{steady:.4f} N vs {pred:.4f} N", abs(steady - pred) <= 0.01 * pred


def _within(scenario, key, bound, unit=""):
    """``metric <= bound``; lengths (unit "m") are shown in mm."""
    def check(m):
        value = _num(m[scenario], key)
        if unit == "m":
            shown = f"{1e3 * value:.4g} mm (bound {1e3 * bound:.4g} mm)"
        else:
            shown = f"{value:.3g}{unit} (bound {bound:.3g}{unit})"
        return f"{key} = {shown}", value <= bound
    return check


def _passive(scenario, expect=True):
    def check(m):
        s = m[scenario]
        margin, passive = _num(s, "passivity_margin_J"), bool(s.get("passive"))
        return f"margin {margin:.3g} J, passive = {passive}", passive is expect
    return check


def _all(*checks):
    def check(m):
        parts = [c(m) for c in checks]
        return "; ".join(p[0] for p in parts), all(p[1] for p in parts)
    return check


def _steady_force(scenario, target, rel=None, at_most=False):
    def check(m):
        f = _num(m[scenario], "steady_contact_force_N")
        ok = f <= target * (1 + 1e-3) if at_most else abs(f - target) <= rel * target
        bound = m[scenario].get("force_passivity_bound_N")
        extra = f" (passivity caps it at {bound:.4f} N)" if isinstance(bound, float) else ""
        return f"steady force {f:.4f} N{extra}", ok
    return check


def _overshoot(scenario, target):
    def check(m):
        f = _num(m[scenario], "max_contact_force_N")
        return f"max force {f:.4f} N", f > target
    return check


def _rms_ratio(m):
    r4 = _num(m["ch4/case4_pric_errors"], "rms_error_to_reference_m")
    r2 = _num(m["ch4/case2_pic_errors"], "rms_error_to_reference_m")
    r3 = _num(m["ch4/case3_rpic_errors"], "rms_error_to_reference_m")
    worst = min(r2, r3) / r4 if r4 > 0 else math.inf
    return (f"RMS |x - x_r|: PRIC {r4:.3g} m, PIC {r2:.3g} m, RPIC {r3:.3g} m "
            f"(ratio {worst:.1f})"), worst >= 10.0


def _cog_grows_with_u(m):
    """Raw contact-point RMS error grows with u (the CoG's along-object z error does not)."""
    a = _num(m["ch3/single_u010"], "contact_rms_error_raw_m")
    b = _num(m["ch3/single_u025"], "contact_rms_error_raw_m")
    return (f"raw contact-point RMS error u = 0.10 m: {1e3 * a:.3f} mm, u = 0.25 m: "
            f"{1e3 * b:.3f} mm"), b > 1.2 * a


def _filtered_better(scenario):
    def check(m):
        f = _num(m[scenario], "cog_max_error_m")
        r = _num(m[scenario], "cog_max_error_raw_m")
        return f"filtered {1e3 * f:.3f} mm, raw {1e3 * r:.3f} mm", f < r
    return check


def _violation(scenario, positive):
    def check(m):
        v = _num(m[scenario], "max_tension_violation_N")
        return f"max tension violation {v:.3g} N", (v > 0) if positive else (v == 0)
    return check


def _gamma_outside_at_t0(scenario, gamma):
    def check(m):
        interval = m[scenario].get("gamma_at_t0_interval")
        if isinstance(interval, dict):  # per rule
            items = interval.items()
        else:
            items = [("", interval)]
        outside = []
        for rule, iv in items:
            inside = isinstance(iv, (list, tuple)) and len(iv) == 2 and iv[0] <= gamma <= iv[1]
            outside.append(not inside)
        return f"interval at t = 0: {json.dumps(interval)}", all(outside)
    return check


def _with_hil_figures(scenario, check):
    """``check`` with the run's CAN figures appended to what it measured."""
    def wrapped(m):
        measured, ok = check(m)
        s = m[scenario]
        return (f"{measured}; frames sent {s.get('frames_sent')}, received "
                f"{s.get('frames_received')}, bus load {s.get('bus_load_percent')} %, "
                f"{_num(s, 'hil_cycles_per_s'):.0f} lockstep cycles/s"), ok
    return wrapped


def _faults_detected(scenario):
    def check(m):
        s = m[scenario]
        injected, within = _num(s, "faults_injected"), _num(s, "faults_detected_within_bound")
        safe = bool(s.get("safe_state_entered"))
        return (f"{within:.0f} of {injected:.0f} fault kinds detected within bound, safe state "
                f"entered = {safe}, frames sent {s.get('frames_sent')}, bus load "
                f"{s.get('bus_load_percent')} %"), injected > 0 and within == injected and safe
    return check


def _hil_effort_claims(scenario):
    """The HIL claims of a rehearsal against its direct run (``hfcosim.hil.effort``)."""
    def check(m):
        s = m[scenario]
        figures = s.get("hil_claim_figures") or {}
        parts = []
        for key, fig in figures.items():
            value = fig.get("figure")
            shown = f"{value:.3g}" if isinstance(value, float) else str(value)
            state = "holds" if s.get(f"claim_hil_{key}") else "FAILED"
            parts.append(f"{key} {shown} {fig.get('unit', '')} (bound {fig.get('bound')}) {state}")
        return "; ".join(parts) or "no HIL claim figures", bool(s.get("hil_claims_hold"))
    return check


CLAIMS = [
    Claim("Foundation", "Impedance control with an exact model: the contact force settles to "
          "the impedance and wall stiffness in series (within 1 %)", "eqs. 2.4.1-2.4.2",
          ("impedance_wall",), _force_matches_prediction, "impedance_wall/contact_force.png"),
    # -- chapter 3 -----------------------------------------------------------------
    Claim("Chapter 3", "Single contact u = 0.10 m: max CoG error per component after 1 s, "
          "with noise and Kalman filter", "<= 0.2 mm (3.2.3)", ("ch3/single_u010",),
          _within("ch3/single_u010", "cog_max_error_m", 0.2e-3, "m"), "ch3/single_u010/cog.png"),
    Claim("Chapter 3", "Single contact u = 0.25 m: max CoG error per component after 1 s",
          "<= 0.2 mm (3.2.3)", ("ch3/single_u025",),
          _within("ch3/single_u025", "cog_max_error_m", 0.2e-3, "m"), "ch3/single_u025/cog.png"),
    Claim("Chapter 3", "Dual contact: max CoG error per component after 1 s",
          "<= 0.3 mm (3.2.3)", ("ch3/dual",),
          _within("ch3/dual", "cog_max_error_m", 0.3e-3, "m"), "ch3/dual/cog.png"),
    *[Claim("Chapter 3", f"{s}: without noise the estimate is exact", "exact (to 1e-9 m)",
            (f"ch3/{s}",), _within(f"ch3/{s}", "cog_max_error_noise_free_m", 1e-9, "m"),
            f"ch3/{s}/cog.png") for s in ("single_u010", "single_u025", "dual")],
    *[Claim("Chapter 3", f"{s}: the Kalman filter reduces the CoG error", "Figs. 3.10-3.17",
            (f"ch3/{s}",), _filtered_better(f"ch3/{s}"), f"ch3/{s}/cog.png")
      for s in ("single_u010", "single_u025", "dual")],
    Claim("Chapter 3", "The estimation error grows with the contact distance u (by > 20 % "
          "from u = 0.10 m to 0.25 m)", "observation of 3.3",
          ("ch3/single_u010", "ch3/single_u025"), _cog_grows_with_u, "ch3/single_u025/cog.png"),
    # -- chapter 4 -----------------------------------------------------------------
    Claim("Chapter 4", "PIC, exact model: passive, contact force settles to 1 N within 2 %",
          "4.5.1, Figs. 4.5-4.7", ("ch4/pic_exact",),
          _all(_passive("ch4/pic_exact"), _steady_force("ch4/pic_exact", 1.0, rel=0.02)),
          "ch4/pic_exact/energy.png"),
    Claim("Chapter 4", "PIC with m_hat = 1.8 m: passivity lost, force overshoots 1 N",
          "4.5.1, Figs. 4.8-4.10", ("ch4/pic_mass18",),
          _all(_passive("ch4/pic_mass18", expect=False), _overshoot("ch4/pic_mass18", 1.0)),
          "ch4/pic_mass18/energy.png"),
    Claim("Chapter 4", "RPIC with m_hat = 1.8 m: passive, force settles at or below 1 N",
          "4.5.1, Figs. 4.11-4.13", ("ch4/rpic_mass18",),
          _all(_passive("ch4/rpic_mass18"), _steady_force("ch4/rpic_mass18", 1.0, at_most=True)),
          "ch4/rpic_mass18/energy.png"),
    Claim("Chapter 4", "Case (1) PIC, exact model: passive", "4.5.2", ("ch4/case1_pic_exact",),
          _passive("ch4/case1_pic_exact"), "ch4/case1_pic_exact/energy.png"),
    Claim("Chapter 4", "Case (2) PIC with model errors: passivity lost, force overshoots 1 N",
          "4.5.2", ("ch4/case2_pic_errors",),
          _all(_passive("ch4/case2_pic_errors", expect=False),
               _overshoot("ch4/case2_pic_errors", 1.0)), "ch4/case2_pic_errors/energy.png"),
    Claim("Chapter 4", "Case (3) RPIC with model errors: passive", "4.5.2",
          ("ch4/case3_rpic_errors",), _passive("ch4/case3_rpic_errors"),
          "ch4/case3_rpic_errors/energy.png"),
    Claim("Chapter 4", "Case (4) PRIC with model errors: passive", "4.5.2",
          ("ch4/case4_pric_errors",), _passive("ch4/case4_pric_errors"),
          "ch4/case4_pric_errors/energy.png"),
    Claim("Chapter 4", "Case (4) PRIC: RMS of x - x_r at least 10x smaller than cases (2), (3)",
          "4.5.2, Figs. 4.14-4.18",
          ("ch4/case2_pic_errors", "ch4/case3_rpic_errors", "ch4/case4_pric_errors"),
          _rms_ratio, "ch4/case4_pric_errors/trajectory.png"),
    Claim("Chapter 4", "PVFC free motion, exact model: augmented kinetic energy constant "
          "(relative drift < 1e-4 over 20 s)", "4.1.3", ("ch4/pvfc_circle",),
          _within("ch4/pvfc_circle", "augmented_energy_drift_rel", 1e-4),
          "ch4/pvfc_circle/energy.png"),
    Claim("Chapter 4", "PVFC free motion: contour error < 1 mm after 5 s", "2.2, 4.1.3",
          ("ch4/pvfc_circle",), _within("ch4/pvfc_circle", "contour_error_final_m", 1e-3, "m"),
          "ch4/pvfc_circle/trajectory.png"),
    Claim("Chapter 4", "PVFC with a wall: kinetic energy never exceeds its initial value",
          "4.1.3", ("ch4/pvfc_wall",), _passive("ch4/pvfc_wall"), "ch4/pvfc_wall/energy.png"),
    # -- chapter 5 -----------------------------------------------------------------
    *[Claim("Chapter 5", f"gamma = 1 ({s}): every tension stays in [0, 5] N", "5.4, Fig. 5.9",
            (f"ch5/{s}",), _violation(f"ch5/{s}", positive=False), f"ch5/{s}/tensions.png")
      for s in ("gamma1",)],
    Claim("Chapter 5", "gamma = 1: contour error settles below 5 mm", "5.4, Fig. 5.6",
          ("ch5/gamma1",), _within("ch5/gamma1", "contour_error_final_m", 5e-3, "m"),
          "ch5/gamma1/trajectory.png"),
    Claim("Chapter 5", "gamma = 5 lies outside the admissible interval at t = 0",
          "5.4, Figs. 5.7-5.8", ("ch5/gamma5_fixed",), _gamma_outside_at_t0("ch5/gamma5_fixed", 5.0),
          "ch5/gamma5_fixed/gamma_bounds.png"),
    Claim("Chapter 5", "gamma = 5 forced: the tension limits are violated", "5.4, Fig. 5.10",
          ("ch5/gamma5_fixed",), _violation("ch5/gamma5_fixed", positive=True),
          "ch5/gamma5_fixed/tensions.png"),
    Claim("Chapter 5", "gamma = 5 adapted by the thesis' range (5.3.21), rule (a): tensions "
          "within the limits", "5.3.3, (5.3.21)", ("ch5/gamma5_rule_a",),
          _violation("ch5/gamma5_rule_a", positive=False), "ch5/gamma5_rule_a/tensions.png"),
    *[Claim("Chapter 5", f"gamma = 5 adapted by rule ({r}) ({what}): tensions within the limits",
            "5.3.3", (f"ch5/gamma5_rule_{r}",), _violation(f"ch5/gamma5_rule_{r}", positive=False),
            f"ch5/gamma5_rule_{r}/tensions.png")
      for r, what in (("b", "exact ball interval"), ("c", "exact box interval"))],
    # -- hardware-in-the-loop rehearsals over CAN (lockstep, in-process bus) -----------
    Claim("HIL", "PRIC case (4) over classic CAN (quantised frames): still passive",
          "4.5.2 with the HAL", ("hil/pric_case4",),
          _with_hil_figures("hil/pric_case4", _passive("hil/pric_case4")),
          "hil/pric_case4/hil_latency.png"),
    Claim("HIL", "PRIC case (4) with injected faults (drops, delay, corruption, stuck sensor, "
          "fault bit, silent node): every fault detected within its bound, safe state entered",
          "rehearsal", ("hil/pric_case4_faults",), _faults_detected("hil/pric_case4_faults"),
          "hil/pric_case4_faults/contact_force.png"),
    Claim("HIL", "Cable PVFC gamma = 1 over CAN FD: every tension within [0, 5] N", "5.4 with the HAL",
          ("hil/cable_gamma1_fd",),
          _with_hil_figures("hil/cable_gamma1_fd", _violation("hil/cable_gamma1_fd", positive=False)),
          "hil/cable_gamma1_fd/tensions.png"),
    Claim("HIL", "CoG estimation from the CAN F/T sensors, single contact: max error after 1 s",
          "<= 0.2 mm (3.2.3) with the HAL", ("hil/cog_single",),
          _within("hil/cog_single", "cog_max_error_m", 0.2e-3, "m"), "hil/cog_single/cog.png"),
    Claim("Chapter 5", "Wall x + y = 1: tensions within the limits and the augmented kinetic "
          "energy never exceeds its initial value", "5.4, Fig. 5.13", ("ch5/gamma1_wall",),
          _all(_violation("ch5/gamma1_wall", positive=False), _passive("ch5/gamma1_wall")),
          "ch5/gamma1_wall/energy.png"),
    # -- HIL claims against the direct run: peak command within 1.2x, chatter <= 0.05 per
    #    cycle, positions within 5 mrad / 5 mm, passive (hfcosim.hil.effort) --------------
    *[Claim("HIL", f"{name}: actuator effort and positions of the rehearsal against the direct run",
            "rehearsal", (f"hil/{name}",), _hil_effort_claims(f"hil/{name}"), f"hil/{name}/hil_latency.png")
      for name in ("pric_case4", "pric_case4_encoder", "pric_case4_faults", "cable_gamma1_fd")],
]


def _scenarios():
    needed = []
    for claim in CLAIMS:
        for s in claim.scenarios:
            if s not in needed:
                needed.append(s)
    return needed


def _run_one(name, config_path, outdir):
    """Run one scenario (in a worker process); returns (name, metrics or None, error, seconds)."""
    from .run import run_scenario

    start = time.perf_counter()
    try:
        if name.startswith("hil/"):  # lockstep HIL rehearsal over the in-process CAN bus
            from ..hil import run_hil
            outcome = run_hil(config_path, mode="lockstep", outdir=outdir)
            return name, outcome.metrics, outcome.error, time.perf_counter() - start
        config = load_config(config_path)
        outcome = run_scenario(config, outdir)
        return name, outcome.metrics, outcome.error, time.perf_counter() - start
    except HfcosimError as exc:
        return name, None, str(exc), time.perf_counter() - start


def _flatten(prefix, value, out):
    if isinstance(value, dict):
        for k, v in value.items():
            if not str(k).startswith("_"):
                _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _parameters(config_path):
    if config_path.parent.name == "hil":
        from ..hil import load_hil_config
        hil = load_hil_config(config_path)
        return _hil_parameters(hil)
    config = load_config(config_path)
    flat = {}
    _flatten("", {"scenario": config["scenario"], "components": config["components"]}, flat)
    chosen = config["scenario"].get("chosen", [])
    rows = []
    for key, value in flat.items():
        if key in ("scenario.chosen", "scenario.description"):
            continue
        mark = any(key == c or key.startswith(c + ".") for c in chosen)
        rows.append((key, value, mark))
    return config["scenario"].get("description", ""), rows


def _hil_parameters(hil):
    """Parameters of a HIL config: its scenario's plus the hal system table."""
    flat = {}
    _flatten("", {"scenario": hil.scenario["scenario"], "components": hil.scenario["components"],
                  "hal": hil.hal}, flat)
    rows = [(k, v, False) for k, v in flat.items()
            if k not in ("scenario.chosen", "scenario.description")]
    return hil.scenario["scenario"].get("description", ""), rows


def reproduce(outdir="runs/reproduce", jobs=None, progress=sys.stderr, configs=None):
    """Run every scenario the claims need and write report.md and report.html.

    Parameters
    ----------
    outdir : str or Path
    jobs : int, optional
        Parallel runs (processes); default the number of CPUs.
    progress : file or None
        Where progress lines go.
    configs : Path, optional
        Config folder (default :func:`config_root`).

    Returns
    -------
    dict
        ``claims`` (list of dicts with verdicts), ``passed`` (bool), ``report`` paths.
    """
    outdir = Path(outdir)
    configs = Path(configs) if configs else config_root()
    runs = outdir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    names = _scenarios()
    metrics, errors, seconds = {}, {}, {}
    missing = [n for n in names if not (configs / f"{n}.toml").is_file()]
    for n in missing:
        errors[n] = f"config {n}.toml not found"
    todo = [n for n in names if n not in missing]
    start = time.perf_counter()
    jobs = jobs or os.cpu_count() or 1

    def report_line(i, name):
        if progress:
            state = "ok" if name in metrics and not errors.get(name) else f"FAILED: {errors.get(name)}"
            progress.write(f"[{i}/{len(todo)}] {name}: {state} ({seconds.get(name, 0):.1f} s)\n")
            progress.flush()

    if progress:
        progress.write(f"reproduce: {len(todo)} scenarios on {jobs} process(es) -> {outdir}\n")
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(_run_one, n, str(configs / f"{n}.toml"), str(runs / n)) for n in todo]
        for i, fut in enumerate(futures, 1):
            name, m, err, secs = fut.result()
            seconds[name] = secs
            if m is not None:
                metrics[name] = m
            if err:
                errors[name] = err
            report_line(i, name)
    total = time.perf_counter() - start
    results = []
    for claim in CLAIMS:
        absent = [s for s in claim.scenarios if s not in metrics]
        if absent:
            measured = "not run: " + "; ".join(f"{s}: {errors.get(s, 'no metrics')}" for s in absent)
            passed = False
        else:
            try:
                measured, passed = claim.check(metrics)
            except (KeyError, TypeError, ValueError) as exc:
                measured, passed = f"cannot check: {exc}", False
        results.append({"chapter": claim.chapter, "claim": claim.text, "thesis": claim.thesis,
                        "measured": measured, "passed": bool(passed), "figure": claim.figure,
                        "scenarios": list(claim.scenarios)})
    params = {n: _parameters(configs / f"{n}.toml") for n in todo}
    summary = {"claims": results, "passed": all(r["passed"] for r in results),
               "scenarios": {n: {"seconds": seconds.get(n), "error": errors.get(n, "")}
                             for n in names},
               "wall_time_s": total}
    (outdir / "claims.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = _markdown(summary, params, metrics)
    (outdir / "report.md").write_text(md)
    (outdir / "report.html").write_text(_html(summary, params, metrics, runs))
    summary["report"] = [str(outdir / "report.md"), str(outdir / "report.html")]
    if progress:
        n_ok = sum(r["passed"] for r in results)
        progress.write(f"reproduce: {n_ok}/{len(results)} claims hold, {total:.1f} s; "
                       f"report: {outdir / 'report.html'}\n")
    return summary


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _markdown(summary, params, metrics):
    lines = ["# Reproduction of the thesis' claims", "",
             f"{sum(r['passed'] for r in summary['claims'])} of {len(summary['claims'])} claims "
             f"hold; {len(params)} scenarios ran in {summary['wall_time_s']:.1f} s.", ""]
    chapters = []
    for r in summary["claims"]:
        if r["chapter"] not in chapters:
            chapters.append(r["chapter"])
    for ch in chapters:
        lines += [f"## {ch}", "", "| claim | thesis | measured | verdict |", "|---|---|---|---|"]
        for r in summary["claims"]:
            if r["chapter"] == ch:
                verdict = "holds" if r["passed"] else "**FAILED**"
                lines.append(f"| {r['claim']} | {r['thesis']} | {r['measured']} | {verdict} |")
        lines.append("")
        figures = []
        for r in summary["claims"]:
            if r["chapter"] == ch and r["figure"] and r["figure"] not in figures:
                figures.append(r["figure"])
        lines += [f"![{f}](runs/{f})" for f in figures]
        lines.append("")
    lines += ["## Parameters", "",
              "Values marked **chosen** are not in the thesis text (lost tables, unstated) and "
              "were chosen by this project; the scenario configs say why.", ""]
    for name, (desc, rows) in params.items():
        lines += [f"### {name}", "", desc, "", "| key | value | |", "|---|---|---|"]
        lines += [f"| `{k}` | {_fmt(v)} | {'**chosen**' if mark else ''} |" for k, v, mark in rows]
        lines.append("")
    return "\n".join(lines) + "\n"


def _html(summary, params, metrics, runs):
    def img(rel):
        path = runs / rel
        if not path.is_file():
            return f"<p class='missing'>figure {html.escape(rel)} was not produced</p>"
        data = base64.b64encode(path.read_bytes()).decode()
        return f"<figure><img src='data:image/png;base64,{data}'><figcaption>{html.escape(rel)}</figcaption></figure>"

    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>hfcosim reproduction</title>",
           "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
           "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
           "vertical-align:top}th{background:#eee}.ok{color:#060;font-weight:bold}"
           ".bad{color:#b00;font-weight:bold}img{max-width:100%}figure{display:inline-block;"
           "width:48%;margin:0.5%}code{font-size:90%}.chosen{background:#fff3c4}"
           ".missing{color:#b00}</style></head><body>",
           "<h1>Reproduction of the thesis' claims</h1>",
           f"<p>{sum(r['passed'] for r in summary['claims'])} of {len(summary['claims'])} claims "
           f"hold; {len(params)} scenarios ran in {summary['wall_time_s']:.1f} s.</p>"]
    chapters = []
    for r in summary["claims"]:
        if r["chapter"] not in chapters:
            chapters.append(r["chapter"])
    for ch in chapters:
        out.append(f"<h2>{html.escape(ch)}</h2><table><tr><th>claim</th><th>thesis</th>"
                   "<th>measured</th><th>verdict</th></tr>")
        figures = []
        for r in summary["claims"]:
            if r["chapter"] != ch:
                continue
            verdict = "<span class='ok'>holds</span>" if r["passed"] else "<span class='bad'>FAILED</span>"
            out.append(f"<tr><td>{html.escape(r['claim'])}</td><td>{html.escape(r['thesis'])}</td>"
                       f"<td>{html.escape(r['measured'])}</td><td>{verdict}</td></tr>")
            if r["figure"] and r["figure"] not in figures:
                figures.append(r["figure"])
        out.append("</table>")
        out.extend(img(f) for f in figures)
    out.append("<h2>Parameters</h2><p>Rows marked <span class='chosen'>chosen</span> are not in "
               "the thesis text (lost tables, unstated) and were chosen by this project; the "
               "scenario configs say why.</p>")
    for name, (desc, rows) in params.items():
        out.append(f"<h3>{html.escape(name)}</h3><p>{html.escape(desc)}</p><table>"
                   "<tr><th>key</th><th>value</th></tr>")
        for k, v, mark in rows:
            cls = " class='chosen'" if mark else ""
            out.append(f"<tr{cls}><td><code>{html.escape(k)}</code></td>"
                       f"<td>{html.escape(_fmt(v))}</td></tr>")
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
