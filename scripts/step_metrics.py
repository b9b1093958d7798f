"""Every metric of one scenario at several FMU ``integrator_step`` values, side by side.

For a scenario that no claim reads, ``scripts/check_integrator_step.py`` has no figures to
judge; this script compares all of its numeric metrics (metrics.json, without the timing
keys) and results.csv instead.  Each ``integrator_step`` of the config's FMU parameters is
set to each value of ``--steps`` in turn (runs without plots, one after another); the
first value is the reference.  Printed per candidate: every metric's value and its change
relative to the reference (absolute below ``--floor``), and the largest change of a
results.csv column relative to max(1, |reference|).

Usage::

    python scripts/step_metrics.py configs/ch5/qp_baseline.toml --steps 1e-6 1e-5 1e-4 1e-3
        [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.experiments.run import run_scenario  # noqa: E402

#: Metrics that measure the machine, not the run.
TIMING = ("wall_time_s", "cpu_time_s", "realtime_factor", "us_per_step", "cpu_us_per_step",
          "results_write_s")


def run(path: Path, step: float, outdir: Path) -> tuple[dict, list[str], np.ndarray]:
    """(numeric metrics, results.csv header, results.csv data) with every integrator_step = step."""
    cfg = load_config(path)
    found = False
    for comp in cfg["components"].values():
        params = comp.get("parameters", {})
        if "integrator_step" in params:
            params["integrator_step"] = step
            found = True
    if not found:
        raise SystemExit(f"{path}: no component sets integrator_step")
    outcome = run_scenario(cfg, outdir, plots=False)
    if outcome.error:
        raise SystemExit(f"{path} at integrator_step = {step:g}: {outcome.error}")
    metrics = json.loads((outdir / "metrics.json").read_text())
    numeric = {k: float(v) for k, v in metrics.items()
               if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in TIMING}
    header = (outdir / "results.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(outdir / "results.csv", delimiter=",", skiprows=1)
    return numeric, header, data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", type=Path)
    parser.add_argument("--steps", type=float, nargs="+", required=True,
                        help="integrator steps, s; the first is the reference")
    parser.add_argument("--floor", type=float, default=1e-12,
                        help="magnitude below which a change is absolute")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = parser.parse_args(argv)
    runs = {}
    with tempfile.TemporaryDirectory(prefix="hfcosim-steps-") as tmp:
        for i, step in enumerate(args.steps):
            runs[step] = run(args.config, step, Path(tmp) / str(i))
    ref_metrics, header, ref_data = runs[args.steps[0]]
    report = {"config": str(args.config), "reference_step": args.steps[0], "steps": []}
    for step in args.steps[1:]:
        metrics, _, data = runs[step]
        changes = {k: abs(metrics[k] - v) / max(abs(v), args.floor) for k, v in ref_metrics.items()}
        rel = np.abs(data - ref_data) / np.maximum(1.0, np.abs(ref_data))
        col = int(np.argmax(rel.max(axis=0)))
        report["steps"].append({"step": step, "metrics": metrics, "changes": changes,
                                "results_max_change": float(rel.max()), "results_column": header[col]})
        print(f"integrator_step = {step:g} s against {args.steps[0]:g} s")
        for k in sorted(ref_metrics):
            print(f"  {k}: {ref_metrics[k]!r} -> {metrics[k]!r} (change {changes[k]:.3g})")
        print(f"  results.csv: largest change {rel.max():.3g} ({header[col]})")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
