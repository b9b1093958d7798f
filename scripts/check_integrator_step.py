"""Check each scenario's FMU ``integrator_step`` against a finer one, on the claims' figures.

For every shipped scenario whose FMUs have an ``integrator_step`` (the largest RK4
substep of ``fmi2DoStep``, ``docs/fmus.md``), the scenarios are grouped with every run
that shares a claim with them (the studies' derived runs of a config, the HIL
rehearsals that drive it, and the other scenarios of a claim that reads several). Each
group is then run

* with the reference step, ``--refine`` (default 10) times finer than the shipped one;
* with candidate steps ``h / n`` for the communication step ``h`` and ``n`` substeps per
  step (n = 1, 2, 4, 5, 10, 20 up to the shipped count), from the coarsest to the shipped
  one, stopping at the first that passes (``--all``: every one).

A step passes when no figure of any claim reading the group (the measured value and
every number of its ``numbers``, :func:`hfcosim.experiments.claims.evaluate`) differs
from the reference by more than ``--tolerance`` (default 1e-9) relative to the
reference figure, or to the magnitude of the quantity the figure is a fraction of when
the figure is smaller: 100 % for a figure in percent, 1 for a ratio or a relative drift
(:data:`UNIT_SCALES`; a relative error of 1e-9 % changing by 2e-9 % is a change of 2e-11
of the force it measures). Figures in physical units whose reference magnitude is below
``--floor`` (default 1e-12, in the claim's unit) are compared absolutely against that
floor: they are rounding noise of a quantity that is zero in exact arithmetic.

The configs are copied to a temporary folder and only ``integrator_step = ...`` is
rewritten there, so the HIL configs (``scenario = "../ch4/..."``) and the derived runs
(a shipped config with keys overridden) pick up the change as they would in the
checkout. Runs are made one after another without plots.

Usage::

    python scripts/check_integrator_step.py [--groups impedance_wall ch4/pic_exact ...]
        [--json out.json] [--refine 10] [--tolerance 1e-9]

It prints a table (group, step, substeps, worst relative change, the figure that
changes most, pass) and the chosen step per group; ``--apply`` writes the chosen step
into the shipped configs of each group.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.experiments import claims as claims_module  # noqa: E402
from hfcosim.experiments.reproduce import _variant_config, config_root  # noqa: E402
from hfcosim.experiments.run import run_scenario  # noqa: E402

_STEP = re.compile(r"(integrator_step\s*=\s*)([0-9.eE+-]+)")
_HIL_SCENARIO = re.compile(r'^\s*(?:scenario|extends)\s*=\s*"([^"]+)"', re.MULTILINE)


def base_config(name):
    """The shipped config a run is made from (``ch4/case2_pic_errors`` for its path study)."""
    return claims_module.VARIANTS[name].base if name in claims_module.VARIANTS else name


def stepped_configs(configs):
    """{config name: shipped integrator_step} of the configs that set one."""
    out = {}
    for path in sorted(configs.rglob("*.toml")):
        found = _STEP.findall(path.read_text(encoding="utf-8"))
        if found:
            values = {float(v) for _, v in found}
            if len(values) != 1:
                raise SystemExit(f"{path}: several integrator_step values {sorted(values)}; check by hand")
            out[path.relative_to(configs).with_suffix("").as_posix()] = values.pop()
    return out


def hil_targets(configs, name):
    """Config names a HIL config drives (its ``scenario = "..."``, through ``extends = "..."``)."""
    path = configs / f"{name}.toml"
    out = []
    for ref in _HIL_SCENARIO.findall(path.read_text(encoding="utf-8")):
        target = (path.parent / ref).resolve()
        try:
            target_name = target.relative_to(configs.resolve()).with_suffix("").as_posix()
        except ValueError:
            continue
        out.append(target_name)
        if target_name.startswith("hil/") and target_name != name:
            out += hil_targets(configs, target_name)
    return out


def groups(configs, stepped):
    """Groups of runs (lists) that share claims, with the configs to rewrite in each."""
    parent = {}

    def find(x):
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    def union(a, b):
        parent[find(a)] = find(b)

    def touches(run):
        base = base_config(run)
        cfgs = {base}
        if base.startswith("hil/"):
            cfgs.update(hil_targets(configs, base))
        return cfgs

    runs = claims_module.scenarios()
    for claim in claims_module.CLAIMS:
        for a in claim.scenarios:
            union(a, claim.scenarios[0])
            for cfg in touches(a):
                union(a, "config:" + cfg)
    out = {}
    for run in runs:
        cfgs = {c for c in touches(run) if c in stepped}
        key = find(run)
        entry = out.setdefault(key, {"runs": [], "configs": set()})
        entry["runs"].append(run)
        entry["configs"] |= cfgs
    result = []
    for entry in out.values():
        if entry["configs"]:
            cfgs = sorted(entry["configs"])
            claims = [c for c in claims_module.CLAIMS if set(c.scenarios) & set(entry["runs"])]
            result.append({"name": cfgs[0], "runs": entry["runs"], "configs": cfgs, "claims": claims})
    return sorted(result, key=lambda g: g["name"])


def write_step(configs, names, step):
    for name in names:
        path = configs / f"{name}.toml"
        text = path.read_text(encoding="utf-8")
        path.write_text(_STEP.sub(lambda m: m.group(1) + repr(float(step)), text), encoding="utf-8")


def run_one(name, configs, outdir):
    """metrics of one run (no plots)."""
    if name.startswith("hil/"):
        from hfcosim.hil import run_hil
        outcome = run_hil(str(configs / f"{name}.toml"), mode="lockstep", outdir=outdir, plots=False)
    elif name in claims_module.VARIANTS:
        outcome = run_scenario(_variant_config(configs, claims_module.VARIANTS[name], name), outdir, plots=False)
    else:
        outcome = run_scenario(load_config(configs / f"{name}.toml"), outdir, plots=False)
    if outcome.error:
        raise SystemExit(f"{name}: {outcome.error}")
    return outcome.metrics


def figures(group, configs, step, workdir):
    """{claim id / figure name: value} with ``integrator_step = step`` in the group's configs."""
    write_step(configs, group["configs"], step)
    metrics = {}
    for run in group["runs"]:
        metrics[run] = run_one(run, configs, workdir / run)
    out, units = {}, {}
    for claim in group["claims"]:
        row = claims_module.evaluate(claim, metrics)
        out[f"{claim.id}: value"] = row["value"]
        units[f"{claim.id}: value"] = claim.unit
        for key, number in sorted(row["numbers"].items()):
            value = number.get("value") if isinstance(number, dict) else number
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                out[f"{claim.id}: {key}"] = float(value)
                units[f"{claim.id}: {key}"] = number.get("unit", "") if isinstance(number, dict) else ""
    group.setdefault("units", {}).update(units)
    return out


def candidate_substeps(n_shipped):
    """Substep counts to try, coarsest first, up to the shipped one."""
    out = [k for k in (1, 2, 4, 5, 10, 20) if k <= n_shipped]
    return out if n_shipped in out else out + [n_shipped]


def run_group(group, source, refine, log, judge=None):
    """Figures of the group at the reference step and at the candidate steps, coarsest first.

    With ``judge`` (``judge(reference, figures) -> bool``) the candidates stop at the first
    that passes (the coarser ones that fail are kept in the result).
    """
    shipped = set(group["shipped"].values())
    if len(shipped) != 1:
        raise SystemExit(f"group {group['name']}: configs with different steps {group['shipped']}")
    shipped = shipped.pop()
    comm = {float(load_config(source / f"{c}.toml")["scenario"]["step"]) for c in group["configs"]}
    if len(comm) != 1:
        raise SystemExit(f"group {group['name']}: communication steps differ {sorted(comm)}")
    h = comm.pop()
    n_shipped = math.ceil(h / shipped - 1e-12)
    out = {"group": group["name"], "configs": group["configs"], "runs": group["runs"],
           "claims": {c.id: {"unit": c.unit, "bound": c.bound} for c in group["claims"]},
           "communication_step": h, "shipped_step": shipped, "shipped_substeps": n_shipped,
           "reference_step": shipped / refine, "steps": [], "units": group.setdefault("units", {})}
    with tempfile.TemporaryDirectory(prefix="hfcosim-step-") as tmp:
        tmp = Path(tmp)
        configs = tmp / "configs"
        shutil.copytree(source, configs)
        settings = [("reference", shipped / refine)] + [(n, h / n) for n in candidate_substeps(n_shipped)]
        for label, step in settings:
            t0 = time.perf_counter()
            values = figures(group, configs, step, tmp / str(label))
            log(f"{group['name']}: step {step:g} s ({label}): {len(values)} figures, "
                f"{time.perf_counter() - t0:.0f} s")
            if label == "reference":
                out["reference"] = values
                continue
            out["steps"].append({"step": step, "substeps": label, "figures": values})
            if judge is not None and judge(out, values):
                break
    return out


#: Magnitude of the quantity a relative figure measures, by unit: a percentage is a fraction of
#: 100 %, a ratio or relative drift (unit "1", "x", "HIL/direct") a fraction of 1.
UNIT_SCALES = {"%": 100.0, "1": 1.0, "x": 1.0, "HIL/direct": 1.0}


def unit_scale(unit):
    """Magnitude a figure in ``unit`` is relative to when the figure itself is smaller (0: none)."""
    return UNIT_SCALES.get(unit, 0.0)


def compare(result, candidate, floor):
    """(worst relative change, figure) of ``candidate`` against the group's reference figures.

    A figure's change is relative to the larger of its reference magnitude, its unit's scale
    (:func:`unit_scale`: a percentage is relative to 100 %) and ``floor``.
    """
    worst, which = 0.0, ""
    for key, ref in result["reference"].items():
        got = candidate.get(key)
        unit = result.get("units", {}).get(key)
        if unit is None:  # a claim's value is in the claim's unit; a number without its unit: none
            unit = result["claims"].get(key.split(": ")[0], {}).get("unit", "") if key.endswith(": value") else ""
        if ref is None or got is None:
            change = 0.0 if ref is got else math.inf
        elif not (math.isfinite(ref) and math.isfinite(got)):
            change = 0.0 if ref == got else math.inf
        else:
            change = abs(got - ref) / max(abs(ref), unit_scale(unit), floor)
        if change > worst or not which:
            worst, which = change, key
    return worst, which


def choose(result, tolerance, floor):
    """Judge each candidate against the reference; the coarsest passing step (or None).

    A figure that the shipped step itself changes by more than ``tolerance`` against the
    reference is not resolved by the reference (its change does not come from the step):
    for it, a candidate passes when it changes the figure by at most ``tolerance`` against
    the shipped step. Such figures are listed under ``unresolved``.
    """
    shipped = next((r for r in result["steps"] if r["substeps"] == result["shipped_substeps"]), None)
    unresolved = set()
    if shipped is not None:
        for key in result["reference"]:
            if compare(result, {k: v for k, v in shipped["figures"].items() if k == key} | {
                    k: v for k, v in result["reference"].items() if k != key}, floor)[0] > tolerance:
                unresolved.add(key)
    result["unresolved"] = sorted(unresolved)
    chosen = None
    for row in result["steps"]:
        resolved = {k: (v if k not in unresolved else result["reference"][k]) for k, v in row["figures"].items()}
        worst, which = compare(result, resolved, floor)
        row.update(worst_relative_change=worst, figure=which, passes=worst <= tolerance,
                   reference=result["reference"].get(which), value=row["figures"].get(which))
        for key in sorted(unresolved):
            against = dict(result, reference=shipped["figures"])
            change = compare(against, {k: (row["figures"][k] if k == key else v)
                                       for k, v in shipped["figures"].items()}, floor)[0]
            row.setdefault("unresolved_changes", {})[key] = {
                "against_reference": compare(result, {k: (row["figures"][k] if k == key else v)
                                                      for k, v in result["reference"].items()}, floor)[0],
                "against_shipped": change}
            if change > tolerance:
                row["passes"] = False
        if row["passes"] and chosen is None:
            chosen = row["step"]
    result["chosen_step"] = chosen
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--groups", nargs="*", help="check only these groups (first config name of each)")
    parser.add_argument("--refine", type=float, default=10.0, help="reference step = shipped / REFINE")
    parser.add_argument("--tolerance", type=float, default=1e-9, help="largest relative change allowed")
    parser.add_argument("--floor", type=float, default=1e-12, help="magnitude below which a change is absolute")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    parser.add_argument("--apply", action="store_true", help="write the chosen steps into the shipped configs")
    parser.add_argument("--list", action="store_true", help="print the groups and exit")
    parser.add_argument("--load", metavar="PATH", help="judge the figures of an earlier --json instead of running")
    parser.add_argument("--all", action="store_true", help="run every candidate (default: stop at the first pass)")
    args = parser.parse_args(argv)
    source = config_root()
    stepped = stepped_configs(source)
    todo = groups(source, stepped)
    for g in todo:
        g["shipped"] = {c: stepped[c] for c in g["configs"]}
    if args.list:
        for g in todo:
            print(f"{g['name']}: configs {g['configs']}; {len(g['runs'])} runs; "
                  f"claims {[c.id for c in g['claims']]}")
        return 0
    if args.groups:
        unknown = set(args.groups) - {g["name"] for g in todo}
        if unknown:
            raise SystemExit(f"unknown groups {sorted(unknown)}; known: {[g['name'] for g in todo]}")
        todo = [g for g in todo if g["name"] in args.groups]

    def log(line):
        print(line, file=sys.stderr, flush=True)

    def save(groups):
        if args.json:
            Path(args.json).write_text(json.dumps({"tolerance": args.tolerance, "refine": args.refine,
                                                   "floor": args.floor, "groups": groups}, indent=2) + "\n")

    def judge(result, values):
        return compare(result, values, args.floor)[0] <= args.tolerance

    if args.load:
        raw = json.loads(Path(args.load).read_text())["groups"]
    else:
        raw = []
        for g in todo:
            raw.append(run_group(g, source, args.refine, log, None if args.all else judge))
            save(raw)  # after each group: a long check keeps what it has
    results = [choose(r, args.tolerance, args.floor) for r in raw]
    save(results)
    print(f"{'group':<28} {'step s':>9} {'n':>3} {'worst rel.':>10}  pass  figure")
    for r in results:
        for row in r["steps"]:
            print(f"{r['group']:<28} {row['step']:>9.3g} {row['substeps']:>3} "
                  f"{row['worst_relative_change']:>10.2e}  {'yes' if row['passes'] else 'no ':<4}  {row['figure']}")
        print(f"{r['group']:<28} chosen: {r['chosen_step']!r} (shipped {r['shipped_step']:g})")
    if args.apply:
        for r in results:
            if r["chosen_step"] is not None:
                write_step(source, r["configs"], r["chosen_step"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
