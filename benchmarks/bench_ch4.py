"""Benchmark: chapter-4 controllers and scenarios at h = 1 ms.

1. Controller cost per step (us): ``output`` + ``advance`` of the ``ctrl`` component of
   PIC (pic_exact), RPIC (rpic_mass18), PRIC (case4_pric_errors) and PVFC (pvfc_circle),
   next to the plain impedance controller of eq. 2.4.2 (impedance_wall) as baseline,
   timed inside a full run on the states it actually meets, best of ``--repeat`` runs,
   with the cost of the timing wrapper itself (measured on an empty call) subtracted.
2. Realtime factor (simulated s per wall-clock s) and us per step of every configs/ch4
   scenario, the best of ``--repeat`` runs (FMUs, controller, monitors, recording).

Target (chapter 4 issue): every chapter-4 scenario >= 30x real time on one core.

Usage: python benchmarks/bench_ch4.py [--repeat 3] [--json PATH]
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.cosim.builder import build_system  # noqa: E402

CONFIGS = ROOT / "configs" / "ch4"
SCENARIOS = ["pic_exact", "pic_mass18", "rpic_mass18", "case1_pic_exact", "case2_pic_errors",
             "case3_rpic_errors", "case4_pric_errors", "pvfc_circle", "pvfc_wall"]
CONTROLLERS = {"PIC": "pic_exact", "RPIC": "rpic_mass18", "PRIC": "case4_pric_errors",
               "PVFC": "pvfc_circle"}
TARGET = 30.0


def _wrapper_overhead(n=200000):
    def empty(*args):
        pass
    box = [0.0]

    def wrapped(*args, _f=empty):
        t = time.perf_counter()
        _f(*args)
        box[0] += time.perf_counter() - t
    for _ in range(n):
        wrapped(0.0)
    return box[0] / n


def controller_cost(path, repeat):
    """Best per-step cost (us) of ctrl.output + ctrl.advance in a full run of config ``path``."""
    overhead = _wrapper_overhead()
    best = float("inf")
    for _ in range(repeat):
        config = load_config(path)
        with build_system(config) as system:
            ctrl = system["ctrl"]
            box = [0.0]
            for method in ("output", "advance"):
                original = getattr(ctrl, method)

                def wrapper(*args, _f=original):
                    t = time.perf_counter()
                    _f(*args)
                    box[0] += time.perf_counter() - t
                setattr(ctrl, method, wrapper)
            result = system.run()
        per_step = box[0] / max(result.steps, 1) - 2 * overhead
        best = min(best, per_step)
    return 1e6 * best


def scenario_speed(name, repeat):
    """Best realtime factor and us per step of a full run of ``name``."""
    best = None
    for _ in range(repeat):
        config = load_config(CONFIGS / f"{name}.toml")
        with build_system(config) as system:
            result = system.run()
        if result.status != "complete":
            raise SystemExit(f"{name}: run {result.status}: {result.error}")
        if best is None or result.wall_time_s < best.wall_time_s:
            best = result
    return best.realtime_factor, 1e6 * best.wall_time_s / best.steps, best.simulated_time_s


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    out = {"controller_us_per_step": {}, "scenarios": {}, "target_realtime_factor": TARGET}
    print("controller cost per step (output + advance, on the run's own states)")
    for label, name in CONTROLLERS.items():
        us = controller_cost(CONFIGS / f"{name}.toml", args.repeat)
        out["controller_us_per_step"][label] = us
        print(f"  {label:5s} {us:6.2f} us   ({name})")
    base = controller_cost(ROOT / "configs" / "impedance_wall.toml", args.repeat)
    out["baseline_impedance_controller_us"] = base
    print(f"  baseline: impedance control (eq. 2.4.2) {base:6.2f} us   (impedance_wall)")
    print(f"scenario speed at h = 1 ms (best of {args.repeat}); target >= {TARGET:g}x")
    ok = True
    for name in SCENARIOS:
        rtf, us, sim = scenario_speed(name, args.repeat)
        out["scenarios"][name] = {"realtime_factor": rtf, "us_per_step": us, "simulated_s": sim}
        flag = "ok" if rtf >= TARGET else "BELOW TARGET"
        ok &= rtf >= TARGET
        print(f"  {name:20s} {rtf:6.1f}x  {us:6.2f} us/step  ({sim:g} s simulated)  {flag}")
    out["all_above_target"] = ok
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
