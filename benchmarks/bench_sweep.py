"""Benchmark: scaling of `hfcosim sweep` from 1 to 2 Dask workers.

Runs the same sweep (the wall-stiffness grid of configs/sweeps/wall_stiffness.toml,
12 impedance_wall runs, no per-point plots) once with 1 worker and once with 2, each
into a fresh folder, and reports wall times, points per second and the parallel
efficiency T1 / (2 T2).  Cluster start-up is included in neither time (the clock
starts when the first point is submitted).

Usage: python benchmarks/bench_sweep.py [--json PATH]
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.experiments.sweep import run_sweep  # noqa: E402


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default=str(ROOT / "configs" / "sweeps" / "wall_stiffness.toml"))
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            summary = run_sweep(args.sweep, Path(tmp) / f"w{workers}", workers=workers,
                                progress=False)
            assert summary["failed"] == 0, summary
            times[workers] = summary["wall_time_s"]
            points = summary["points"]
    efficiency = times[1] / (2 * times[2])
    figures = {"points": points, "wall_time_1_worker_s": times[1],
               "wall_time_2_workers_s": times[2], "speedup": times[1] / times[2],
               "parallel_efficiency": efficiency}
    print(f"sweep of {points} points: 1 worker {times[1]:.2f} s, 2 workers {times[2]:.2f} s, "
          f"speed-up {times[1] / times[2]:.2f}, efficiency {100 * efficiency:.0f} %")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
