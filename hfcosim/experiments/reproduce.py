"""`hfcosim reproduce`: run every thesis scenario and study, and write one report.

The claims are declared in :mod:`hfcosim.experiments.claims`.  This module runs the scenarios they
read (shipped configs and the derived study runs of :data:`hfcosim.experiments.claims.VARIANTS`) in
parallel processes, evaluates every claim, draws the claim figures, and writes:

* ``claims.json``: provenance, and per claim the measured value (a number, in the
  claim's unit), the bound, the verdict and the expected verdict;
* ``report.md`` and a self-contained ``report.html`` (figures embedded): a provenance
  header, per chapter the claim table and the claim figures with their captions, the
  studies, and per scenario the parameters the thesis gives and the ones this project
  chose, with units;
* ``runs/<scenario>/``: the run folders, and ``runs/claims/`` the claim figures.

:func:`exit_status` turns the summary into the command's exit status: 0 when every
verdict equals its expectation (1 otherwise: a regression); with ``strict`` 0 only when
every claim is reproduced (plainly or under chosen conditions).
"""

from __future__ import annotations

import base64
import copy
import datetime
import html
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Sequence, TextIO

from . import claims as claims_module
from .claims import CHOSEN, REPRODUCED, VERDICTS

if TYPE_CHECKING:
    from .claims import Claim

__all__ = ["reproduce", "config_root", "exit_status", "provenance", "parameter_rows",
           "UNITS"]


def config_root() -> Path:
    """The folder of the shipped scenario configs.

    ``hfcosim/_configs`` in an installed package (the distribution maps it to
    ``configs/``), else the checkout's ``configs/`` next to the package.
    """
    package = Path(__file__).resolve().parents[1]
    installed = package / "_configs"
    return installed if installed.is_dir() else package.parent / "configs"


# -- running -----------------------------------------------------------------------

def _variant_config(configs, variant, name):
    """Resolved config of a derived run: the base TOML with the overrides applied."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    from ..cosim.builder import resolve_config
    from ..config import set_key

    base = configs / f"{variant.base}.toml"
    raw = tomllib.loads(base.read_text(encoding="utf-8"))
    raw = copy.deepcopy(raw)
    for key, value in variant.overrides:
        set_key(raw, key, value)
    if variant.drop:
        from ..cosim.master import parse_connection
        for comp in variant.drop:
            raw["components"].pop(comp, None)
        kept = []
        for i, item in enumerate(raw.get("wiring", {}).get("connections", [])):
            c = parse_connection(item, f"wiring.connections[{i}]")
            if c.source[0] not in variant.drop and c.target[0] not in variant.drop:
                kept.append(item)
        raw["wiring"]["connections"] = kept
        record = raw["scenario"].get("record")
        if record is not None:
            raw["scenario"]["record"] = [r for r in record if r.split(".")[0] not in variant.drop]
    raw["scenario"]["name"] = name.replace("/", "_")
    return resolve_config(raw, file=str(base), base_dir=base.resolve().parent)


def _run_one(name, configs, outdir):
    """Run one scenario in a worker process.

    Returns
    -------
    tuple
        ``(name, metrics or None, error, seconds, warnings)``; warnings are one-line
        strings (category and message), never Python warning output.
    """
    from ..cosim.builder import load_config
    from ..errors import HfcosimError
    from .run import run_scenario

    configs = Path(configs)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if name.startswith("hil/"):  # lockstep HIL rehearsal over the in-process bus
                from ..hil import run_hil
                outcome = run_hil(str(configs / f"{name}.toml"), mode="lockstep", outdir=outdir)
            elif name in claims_module.VARIANTS:
                variant = claims_module.VARIANTS[name]
                config = _variant_config(configs, variant, name)
                outcome = run_scenario(config, outdir, plots=variant.plots)
            else:
                outcome = run_scenario(load_config(configs / f"{name}.toml"), outdir)
            metrics, error = outcome.metrics, outcome.error
        except HfcosimError as exc:
            metrics, error = None, str(exc)
    lines = []
    for w in caught:
        line = f"{w.category.__name__}: {' '.join(str(w.message).split())}"
        if line not in lines:
            lines.append(line)
    return name, metrics, error, time.perf_counter() - start, lines


def _needs_config(name):
    return name not in claims_module.VARIANTS


# -- provenance ----------------------------------------------------------------------

_PACKAGES = ("numpy", "scipy", "fmpy", "matplotlib", "python-can", "cantools", "control")


def provenance(wall_time_s: float | None = None) -> dict[str, Any]:
    """Where and with what the report was made.

    Returns
    -------
    dict
        ``version``, ``commit`` (git, ``+dirty`` with uncommitted changes, or
        ``unknown``), ``python``, ``packages`` ({name: version}), ``date`` (UTC, ISO),
        ``machine`` (host, architecture, OS, CPUs), ``wall_time_s``.
    """
    from importlib import metadata

    try:
        version = metadata.version("hfcosim")
    except metadata.PackageNotFoundError:
        version = "unknown"
    commit = "unknown"
    # the checkout of the package, else (an installed package) the working directory
    for root in (Path(__file__).resolve().parent.parent, Path.cwd()):
        try:
            rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                                 capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            continue
        if rev.returncode == 0:
            commit = rev.stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                    "--untracked-files=no"], capture_output=True, text=True,
                                   timeout=10)
            if dirty.returncode == 0 and dirty.stdout.strip():
                commit += "+dirty"
            break
    packages = {}
    for p in _PACKAGES:
        try:
            packages[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            packages[p] = "not installed"
    return {"version": version, "commit": commit, "python": platform.python_version(),
            "packages": packages,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": f"{platform.node()} ({platform.machine()}, {platform.system()} "
                       f"{platform.release()}, {os.cpu_count()} CPUs)",
            "wall_time_s": wall_time_s}


# -- parameters ---------------------------------------------------------------------

#: Units of the parameters shown in the report, by key name.
UNITS = {
    "Md": "kg", "Dd": "N s/m", "Kd": "N/m", "S0": "J", "ke": "N/m", "de": "N s/m", "c": "m",
    "nx": "1", "ny": "1", "m1": "kg", "m2": "kg", "L1": "m", "L2": "m", "lc1": "m",
    "lc2": "m", "I1": "kg m^2", "I2": "kg m^2", "gravity": "m/s^2", "damping": "N m s/rad",
    "q1_0": "rad", "q2_0": "rad", "mass_scale": "1", "com_scale": "1", "centre_end": "m",
    "t_start": "s", "duration": "s", "gamma_S": "1/s", "alpha_sharpness": "1",
    "tolerance_rel": "1", "T": "s^2", "b": "s", "observer_leak": "1/s", "E_bar": "J",
    "virtual_inertia": "kg m^2", "gamma": "1", "gamma_min": "1", "gamma_max": "1",
    "centre": "m", "radius": "m", "sigma": "m", "speed": "m/s", "normal_gain": "1/s",
    "tension_min": "N", "tension_max": "N", "routing": "m", "Kv": "N s/m",
    "flywheel_inertia": "kg m^2", "sigma_force": "N", "sigma_moment": "N m",
    "bias_force": "N", "bias_moment": "N m", "lsb_force": "N", "lsb_moment": "N m",
    "force_range": "N", "moment_range": "N m", "sample_rate": "Hz", "time_constant": "s",
    "object_mass": "kg", "object_length": "m", "object_radius": "m", "u": "m",
    "cog_offset": "m", "contact_distance": "m", "arm_radius": "m", "shoulder_offset": "m",
    "theta_a": "rad", "theta_b": "rad", "sensor_roll": "rad", "nominal_angles": "rad",
    "links": "m", "min_force": "N", "settle_window": "s", "stop_time": "s", "step": "s",
    "output_interval": "s", "integrator_step": "s", "start": "m", "end": "m",
    "reference": "m", "object_axis": "1", "lag1": "s", "lag2": "s", "lag3": "s",
    "lag4": "s", "lag5": "s", "lag6": "s", "rate_hz": "Hz", "bitrate": "bit/s",
    "effort_limits": "N m", "velocity_limit": "rad/s", "heartbeat_hz": "Hz",
}
_SKIP = {"type", "kind", "name", "description", "chosen", "record", "kernel", "model",
         "start_time"}


def _flatten(prefix, value, out):
    if isinstance(value, dict):
        for k, v in value.items():
            if not str(k).startswith("_"):
                _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _shown(key, value):
    leaf = key.split(".")[-1]
    if leaf in _SKIP or (leaf.startswith("cable") and "_" in leaf):  # routing: ctrl.routing
        return False
    return leaf in UNITS


def parameter_rows(config: Mapping[str, Any]) -> list[tuple[str, Any, str, bool]]:
    """The parameters of a resolved config the report lists.

    Only physical values with a unit (:data:`UNITS`): structural keys (types, model
    names, wiring, recording) are left out, as is the plant's per-cable routing, which
    the controller's ``routing`` repeats.

    Returns
    -------
    list of (key, value, unit, chosen)
    """
    flat = {}
    _flatten("", {"scenario": config["scenario"], "components": config["components"]}, flat)
    chosen = config["scenario"].get("chosen", [])
    rows = []
    for key, value in flat.items():
        if not _shown(key, value):
            continue
        mark = any(key == c or key.startswith(c + ".") for c in chosen)
        rows.append((key, value, UNITS[key.split(".")[-1]], mark))
    return rows


def _parameters(configs, name):
    """(description, rows, reused_from) of a shipped config; HIL configs reuse a scenario."""
    from ..cosim.builder import load_config

    path = configs / f"{name}.toml"
    if name.startswith("hil/"):
        from ..hil import load_hil_config
        hil = load_hil_config(path)
        scenario = hil.scenario
        flat = {}
        _flatten("hal", hil.hal, flat)
        rows = [(k, v, UNITS[k.split(".")[-1]], False) for k, v in flat.items()
                if _shown(k, v)]
        base = scenario.get("_file") or ""
        try:
            reused = str(Path(base).resolve().relative_to(configs.resolve()).with_suffix(""))
        except ValueError:
            reused = base
        return scenario["scenario"].get("description", ""), rows, reused
    config = load_config(path)
    return config["scenario"].get("description", ""), parameter_rows(config), None


# -- the command ------------------------------------------------------------------------

def exit_status(summary: Mapping[str, Any], strict: bool = False) -> int:
    """0 if every verdict equals its expectation (strict: every claim reproduced), else 1."""
    rows = summary["claims"]
    if strict:
        return 0 if all(r["verdict"] in (REPRODUCED, CHOSEN) for r in rows) else 1
    return 0 if all(r["as_expected"] for r in rows) else 1


def reproduce(outdir: str | Path = "runs/reproduce", jobs: int | None = None, progress: TextIO | None = sys.stderr,
              configs: str | Path | None = None, claims: Sequence[Claim] | None = None) -> dict[str, Any]:
    """Run every scenario the claims need and write claims.json, report.md, report.html.

    Parameters
    ----------
    outdir : str or Path
    jobs : int, optional
        Parallel runs (processes); default the number of CPUs.
    progress : file or None
        Where progress lines (in completion order, with the time left) and warnings go.
    configs : str or Path, optional
        Config folder (default :func:`config_root`).
    claims : sequence of Claim, optional
        Default :data:`hfcosim.experiments.claims.CLAIMS`.

    Returns
    -------
    dict
        The content of claims.json plus ``report`` (the two report paths).
    """
    claim_list = claims_module.CLAIMS if claims is None else claims
    start = time.perf_counter()
    outdir = Path(outdir)
    configs = Path(configs) if configs else config_root()
    runs = outdir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    names = claims_module.scenarios(claim_list)
    metrics, errors, seconds, warned = {}, {}, {}, {}
    for n in names:
        base = n if _needs_config(n) else claims_module.VARIANTS[n].base
        if not (configs / f"{base}.toml").is_file():
            errors[n] = f"config {base}.toml not found in {configs}"
    todo = [n for n in names if n not in errors]
    jobs = jobs or os.cpu_count() or 1

    def say(line):
        if progress:
            progress.write(line + "\n")
            progress.flush()

    say(f"reproduce: {len(todo)} runs on {jobs} process(es) -> {outdir}")
    for n, e in errors.items():
        say(f"error: {n}: {e}")
    cost = _expected_cost(outdir, todo)
    # longest runs first so the pool ends together
    heavy = sorted(todo, key=lambda n: -cost[n])
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(_run_one, n, str(configs), str(runs / n)): n for n in heavy}
        done, done_cost, total_cost = 0, 0.0, sum(cost.values())
        for fut in as_completed(futures):
            name, m, err, secs, lines = fut.result()
            done += 1
            done_cost += cost[name]
            seconds[name] = secs
            if m is not None:
                metrics[name] = m
            if err:
                errors[name] = err
            warned[name] = lines
            elapsed = time.perf_counter() - start
            left = elapsed / done_cost * (total_cost - done_cost)
            state = "ok" if not err else f"FAILED: {err}"
            say(f"[{done}/{len(todo)}] {name}: {state} ({secs:.1f} s; about {left:.0f} s left)")
            for line in lines:
                say(f"warning: {name}: {line}")
    rows = [claims_module.evaluate(c, metrics, errors) for c in claim_list]
    figure_errors = _draw_figures(claim_list, runs, metrics)
    for row in rows:
        if row["figure"] in figure_errors:
            row["details"] += f" (figure not drawn: {figure_errors[row['figure']]})"
        row["figure_exists"] = (runs / row["figure"]).is_file()
    params = {}
    for n in todo:
        if _needs_config(n):
            try:
                params[n] = _parameters(configs, n)
            except Exception as exc:  # the report is written whole in any case
                params[n] = (f"parameters not readable: {exc}", [], None)
    total = time.perf_counter() - start
    summary = {
        "provenance": provenance(total),
        "verdicts": VERDICTS,
        "claims": rows,
        "as_expected": all(r["as_expected"] for r in rows),
        "all_reproduced": all(r["verdict"] in (REPRODUCED, CHOSEN) for r in rows),
        "scenarios": {n: {"seconds": seconds.get(n), "error": errors.get(n, ""),
                          "warnings": warned.get(n, [])} for n in names},
        "studies": _studies(),
    }
    (outdir / "claims.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (outdir / "report.md").write_text(_markdown(summary, params))
    (outdir / "report.html").write_text(_html(summary, params, runs))
    summary["report"] = [str(outdir / "report.md"), str(outdir / "report.html")]
    differ = [r for r in rows if not r["as_expected"]]
    say(f"reproduce: {len(rows)} claims, {len(rows) - len(differ)} with the expected verdict, "
        f"{len(differ)} differing; {total:.1f} s; report: {outdir / 'report.html'}")
    return summary


def _expected_cost(outdir, names):
    """Expected seconds of each run: from the last report in ``outdir`` if there is one,
    else a rough weight by kind (chapter 3 and HIL runs take about ten times longer)."""
    previous = {}
    try:
        old = json.loads((Path(outdir) / "claims.json").read_text())
        previous = {n: s["seconds"] for n, s in old.get("scenarios", {}).items()
                    if isinstance(s.get("seconds"), (int, float))}
    except (OSError, ValueError, AttributeError):
        pass
    out = {}
    for n in names:
        default = 10.0 if n.startswith(("ch3/", "hil/")) else 3.0 if n.startswith(
            "studies/ch3") else 1.0
        out[n] = max(previous.get(n, default), 1e-3)
    return out


def _draw_figures(claim_list, runs, metrics):
    """Draw every ``claims/`` figure once; returns {figure: error} of those that failed."""
    (runs / "claims").mkdir(parents=True, exist_ok=True)
    failed, drawn = {}, set()
    for c in claim_list:
        if c.draw is None or c.figure in drawn:
            continue
        drawn.add(c.figure)
        if any(s not in metrics for s in c.scenarios):
            failed[c.figure] = "a run it needs is missing"
            continue
        try:
            c.draw(runs, metrics, runs / c.figure)
        except (KeyError, ValueError, OSError, IndexError, TypeError) as exc:
            failed[c.figure] = f"{type(exc).__name__}: {exc}"
    return failed


def _studies():
    return {
        "case2_paths": {"directions_deg": list(claims_module.PATH_DIRECTIONS_DEG),
                        "path_length_m": claims_module.PATH_LENGTH_M,
                        "base": "ch4/case2_pic_errors",
                        "changed": "centre path (direction, length, duration at the same speed), "
                                   "wall out of reach (c = 3 m)"},
        "ch3_noise": {"factors": list(claims_module.NOISE_FACTORS),
                      "bases": ["ch3/single_u010", "ch3/dual"],
                      "changed": "sigma_force, sigma_moment of both sensors times the factor"},
        "gamma1_mass": {"masses_kg": list(claims_module.LINK_MASSES_KG), "base": "ch5/gamma1",
                        "changed": "m1, m2, I1 = I2 = m L^2 / 12 of the plant and the "
                                   "controller's model"},
    }


# -- report text ---------------------------------------------------------------------------

def _fmt(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _value(row):
    v = row["value"]
    unit = "" if row["unit"] == "1" else f" {row['unit']}"
    if v is None:
        return "—"
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
        return f"{v:.3g}{unit}"
    return f"{v:.4g}{unit}"


def _chapters(rows):
    out = []
    for r in rows:
        if r["chapter"] not in out:
            out.append(r["chapter"])
    return out


def _counts(rows):
    counts = {}
    for r in rows:
        counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
    return ", ".join(f"{n} {v}" for v, n in counts.items())


def _header_lines(summary):
    p = summary["provenance"]
    pk = ", ".join(f"{k} {v}" for k, v in p["packages"].items())
    rows = summary["claims"]
    differ = [r for r in rows if not r["as_expected"]]
    return [
        f"hfcosim {p['version']}, commit {p['commit']}; Python {p['python']}; {pk}",
        f"{p['date']} on {p['machine']}; wall time {p['wall_time_s']:.1f} s",
        f"{len(rows)} claims: {_counts(rows)}. "
        + ("Every verdict equals its expectation." if not differ else
           f"{len(differ)} verdict(s) differ from the expectation: "
           + "; ".join(r["id"] for r in differ) + "."),
    ]


def _legend_lines():
    return [f"**{v}**: {meaning}." for v, meaning in VERDICTS.items()]


def _measured(row):
    """``value unit (bound B unit)``, the unit before any remark in brackets."""
    unit = "" if row["unit"] == "1" else f" {row['unit']}"
    head, sep, remark = row["bound"].partition(" (")
    return f"{_value(row)} (bound {head}{unit}{' (' + remark if sep else ''})"


def _notes(row):
    parts = [row["details"]] if row["details"] else []
    if row["conditions"]:
        parts.append("chosen conditions: " + "; ".join(row["conditions"]))
    if row["corrected_statement"]:
        parts.append("corrected statement: " + row["corrected_statement"])
    return " — ".join(parts)


_RUN_SETTINGS = {"stop_time", "step", "output_interval", "integrator_step"}


def _relative_to_first(params):
    """Per scenario ``(reference, rows)``: the first scenario of each config folder keeps
    all its rows (reference None); the others keep the rows that differ from it."""
    firsts, out = {}, {}
    for name, (_desc, rows, reused) in params.items():
        folder = name.rsplit("/", 1)[0] if "/" in name else ""
        if reused or folder not in firsts:
            if not reused:
                firsts[folder] = name
            out[name] = (None, rows)
            continue
        ref = firsts[folder]
        seen = {(k, json.dumps(v), mark) for k, v, _, mark in params[ref][1]}
        out[name] = (ref, [r for r in rows if (r[0], json.dumps(r[1]), r[3]) not in seen])
    return out


def _source(key, chosen, reused, md=False):
    """Where a parameter value comes from: chosen, the thesis, a run setting or the HAL."""
    if chosen:
        return "**chosen**" if md else "chosen"
    if reused:
        return "HIL"
    return "run setting" if key.split(".")[-1] in _RUN_SETTINGS else "thesis"


def _markdown(summary, params):
    rows = summary["claims"]
    lines = ["# Reproduction of the thesis' claims", ""]
    lines += [f"- {x}" for x in _header_lines(summary)] + [""]
    lines += ["Verdicts:", ""] + [f"- {x}" for x in _legend_lines()] + [""]
    for ch in _chapters(rows):
        lines += [f"## {ch}", "", "| claim | section | measured (bound) | verdict | expected | "
                  "notes | figure |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            if r["chapter"] != ch:
                continue
            mark = "" if r["as_expected"] else " **(differs)**"
            lines.append(
                f"| {r['statement']} | {r['section']} | {_measured(r)} | {r['verdict']}{mark} | "
                f"{r['expected']}: {r['reason']} ([docs]({r['docs']})) | {_notes(r)} | "
                f"[{r['figure']}](runs/{r['figure']}) |")
        lines.append("")
        seen = set()
        for r in rows:
            if r["chapter"] == ch and r["figure"] not in seen:
                seen.add(r["figure"])
                lines += [f"![{r['figure']}](runs/{r['figure']})", "",
                          f"*{r['figure']}*: {r['caption']}.", ""]
    lines += ["## Studies", "", "Derived runs (shipped configs with the keys below changed):", ""]
    for name, s in summary["studies"].items():
        lines.append(f"- **{name}**: {json.dumps({k: v for k, v in s.items()})}")
    lines += ["", "## Warnings", ""]
    ws = [(n, w) for n, s in summary["scenarios"].items() for w in s["warnings"]]
    lines += [f"- {n}: {w}" for n, w in ws] or ["none"]
    lines += ["", "## Parameters", "",
              "Per scenario the physical parameters with units: **chosen** marks the values the "
              "thesis text does not give (lost tables, unstated), *run setting* the simulation "
              "times and steps, the others are the thesis'. Types, wiring and recording "
              "settings are in each run's config.toml.", ""]
    relative = _relative_to_first(params)
    for name, (desc, _, reused) in params.items():
        ref, prows = relative[name]
        lines += [f"### {name}", "", desc, ""]
        if reused:
            lines += [f"Reuses every scenario value of **{reused}** (see its section); its own "
                      "values are the HAL's:", ""]
        if ref:
            lines += [f"As **{ref}**, except:", ""]
        lines += ["| key | value | unit | |", "|---|---|---|---|"]
        lines += [f"| `{k}` | {_fmt(v)} | {u} | {_source(k, mark, reused, md=True)} |"
                  for k, v, u, mark in prows]
        lines.append("")
    return "\n".join(lines) + "\n"


def _html(summary, params, runs):
    esc = html.escape
    rows = summary["claims"]

    def img(rel, caption):
        path = runs / rel
        if not path.is_file():
            return f"<p class='missing'>figure {esc(rel)} was not produced</p>"
        data = base64.b64encode(path.read_bytes()).decode()
        return (f"<figure id='{esc(rel)}'><img src='data:image/png;base64,{data}'>"
                f"<figcaption><b>{esc(rel)}</b>: {esc(caption)}.</figcaption></figure>")

    out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>hfcosim reproduction</title>",
           "<style>body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}"
           "table{border-collapse:collapse;margin:1em 0}"
           "td,th{border:1px solid #bbb;padding:4px 6px;"
           "vertical-align:top;font-size:90%}th{background:#eee}.ok{color:#060;font-weight:bold}"
           ".bad{color:#b00;font-weight:bold}img{max-width:100%}figure{display:inline-block;"
           "width:48%;margin:0.5%;vertical-align:top}code{font-size:90%}.chosen{background:#fff3c4}"
           ".missing{color:#b00}</style></head><body>",
           "<h1>Reproduction of the thesis' claims</h1><ul>"]
    out += [f"<li>{esc(x)}</li>" for x in _header_lines(summary)]
    out.append("</ul><p>Verdicts:</p><ul>")
    out += [f"<li><b>{esc(v)}</b>: {esc(m)}.</li>" for v, m in VERDICTS.items()]
    out.append("</ul>")
    for ch in _chapters(rows):
        out.append(f"<h2>{esc(ch)}</h2><table><tr><th>claim</th><th>section</th>"
                   "<th>measured (bound)</th><th>verdict</th><th>expected</th><th>notes</th>"
                   "<th>figure</th></tr>")
        seen = []
        for r in rows:
            if r["chapter"] != ch:
                continue
            cls = "ok" if r["as_expected"] else "bad"
            mark = "" if r["as_expected"] else " (differs from the expectation)"
            out.append(f"<tr><td>{esc(r['statement'])}</td><td>{esc(r['section'])}</td>"
                       f"<td>{esc(_measured(r))}</td><td class='{cls}'>{esc(r['verdict'] + mark)}"
                       f"</td><td>{esc(r['expected'])}: {esc(r['reason'])} (<code>"
                       f"{esc(r['docs'])}</code>)</td><td>{esc(_notes(r))}</td>"
                       f"<td><a href='#{esc(r['figure'])}'>{esc(r['figure'])}</a></td></tr>")
            if r["figure"] not in [f for f, _ in seen]:
                seen.append((r["figure"], r["caption"]))
        out.append("</table>")
        out.extend(img(f, c) for f, c in seen)
    out.append("<h2>Studies</h2><ul>")
    out += [f"<li><b>{esc(n)}</b>: <code>{esc(json.dumps(s))}</code></li>"
            for n, s in summary["studies"].items()]
    out.append("</ul><h2>Warnings</h2><ul>")
    ws = [(n, w) for n, s in summary["scenarios"].items() for w in s["warnings"]]
    out += [f"<li>{esc(n)}: {esc(w)}</li>" for n, w in ws] or ["<li>none</li>"]
    out.append("</ul><h2>Parameters</h2><p>Per scenario the physical parameters with units: "
               "rows marked <span class='chosen'>chosen</span> are not in the thesis text (lost "
               "tables, unstated) and were chosen by this project; the others are the thesis'. "
               "Types, wiring and recording settings are in each run's config.toml.</p>")
    relative = _relative_to_first(params)
    for name, (desc, _, reused) in params.items():
        ref, prows = relative[name]
        out.append(f"<h3>{esc(name)}</h3><p>{esc(desc)}</p>")
        if reused:
            out.append(f"<p>Reuses every scenario value of <b>{esc(reused)}</b> (see its "
                       "section); its own values are the HAL's:</p>")
        if ref:
            out.append(f"<p>As <b>{esc(ref)}</b>, except:</p>")
        out.append("<table><tr><th>key</th><th>value</th><th>unit</th><th></th></tr>")
        for k, v, u, mark in prows:
            cls = " class='chosen'" if mark else ""
            tag = _source(k, mark, reused)
            out.append(f"<tr{cls}><td><code>{esc(k)}</code></td><td>{esc(_fmt(v))}</td>"
                       f"<td>{esc(u)}</td><td>{tag}</td></tr>")
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"

