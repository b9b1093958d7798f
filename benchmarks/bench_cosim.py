"""Benchmark: co-simulation speed of the impedance_wall scenario at h = 1 ms.

Reports the realtime factor (simulated s per wall-clock s) and microseconds per macro
step including the two FMUs, the controller, the monitor and recording, the best of
``--repeat`` runs, and an instrumented run that attributes the step time to each
component (the instrumentation adds its own overhead, reported as such).

Target (issue: foundation): >= 50x real time, <= 20 us per step on one core.

Usage: python benchmarks/bench_cosim.py [--repeat 5] [--json PATH]
"""

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.cosim.builder import build_system  # noqa: E402


def timed_run(config):
    with build_system(config) as system:
        result = system.run()
    return result


def instrumented(config):
    costs = {}
    with build_system(config) as system:
        for c in system.components:
            for method in ("output", "advance"):
                original = getattr(c, method)
                key = f"{c.name}.{method}"
                costs[key] = 0.0

                def wrapper(*args, _f=original, _k=key):
                    t = time.perf_counter()
                    _f(*args)
                    costs[_k] += time.perf_counter() - t
                setattr(c, method, wrapper)
        result = system.run()
    steps = max(result.steps, 1)
    per_step = {k: 1e6 * v / steps for k, v in costs.items() if v > 0}
    total = 1e6 * result.wall_time_s / steps
    return per_step, total


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--config", default=str(ROOT / "configs" / "impedance_wall.toml"))
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    config = load_config(args.config)
    assert config["scenario"]["step"] == 1e-3
    runs = [timed_run(config) for _ in range(args.repeat)]
    us = [1e6 * r.wall_time_s / r.steps for r in runs]
    best = min(us)
    per_component, instrumented_total = instrumented(config)
    figures = {
        "scenario": config["scenario"]["name"],
        "step_s": config["scenario"]["step"],
        "steps": runs[0].steps,
        "us_per_step_best": best,
        "us_per_step_median": statistics.median(us),
        "realtime_factor_best": 1e3 / best,
        "realtime_factor_median": 1e3 / statistics.median(us),
        "target_realtime_factor": 50.0,
        "target_us_per_step": 20.0,
        "instrumented_us_per_step": instrumented_total,
        "instrumented_per_component_us": per_component,
    }
    print(f"impedance_wall, h = 1 ms, {runs[0].steps} steps, best of {args.repeat}:")
    print(f"  {best:.2f} us/step  ({1e3 / best:.1f}x real time)   "
          f"median {statistics.median(us):.2f} us/step   target <= 20 us/step (>= 50x)")
    print(f"  instrumented run: {instrumented_total:.2f} us/step, of which")
    for k, v in sorted(per_component.items(), key=lambda kv: -kv[1]):
        print(f"    {k:24s} {v:6.2f} us")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
