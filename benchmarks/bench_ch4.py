"""Benchmark: chapter-4 controllers and scenarios at h = 1 ms.

1. Controller cost per step (us): ``output`` + ``advance`` of the ``ctrl`` component of
   PIC (pic_exact), RPIC (rpic_mass18), PRIC (case4_pric_errors) and PVFC (pvfc_circle),
   next to the plain impedance controller of eq. 2.4.2 (impedance_wall) as baseline,
   timed inside a full run on the states it actually meets, best of ``--repeat`` runs,
   with the cost of the timing wrapper itself (measured on an empty call) subtracted.
2. Per component, the cost with the Python step (``HFCOSIM_KERNEL=python``) and with
   the compiled step (``hfcosim/control/_arm_kernel.c``, the default): the controllers, the
   impedance_wall ramp and contact monitor, the passivity / augmented-energy monitors and
   the impedance reference; the median call of each method (robust to preemption on a
   busy machine) minus the median cost of timing an empty call.  The timer is a wrapper
   on the instance, which keeps a component out of the FMU stepper's call: these are the
   costs of a compiled step called on its own (one Python method call and one ctypes call).
3. Realtime factor (simulated s per wall-clock s) and us per step of every configs/ch4
   scenario and impedance_wall, the best of ``--repeat`` runs (FMUs, controller, monitors,
   recording), with the Python steps and with the compiled steps (which run inside the FMU
   stepper's one call per phase with the FMUs, ``CompiledStep.step_batch``), interleaved; next to it
   the realtime factor on CPU time (simulated s per CPU s of the process), which a
   machine shared with other jobs does not dilute.

Targets: every chapter-4 scenario >= 30x real time on one core (chapter 4 issue) and
>= 100x with the compiled steps (issue 15; the FMU side of the step is another part of
that issue).

Usage: python benchmarks/bench_ch4.py [--repeat 3] [--json PATH]
"""

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from _env import env  # noqa: E402
from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.cosim.builder import build_system  # noqa: E402

CONFIGS = ROOT / "configs" / "ch4"
SCENARIOS = ["pic_exact", "pic_mass18", "rpic_mass18", "case1_pic_exact", "case2_pic_errors",
             "case3_rpic_errors", "case4_pric_errors", "pvfc_circle", "pvfc_wall"]
CONTROLLERS = {"PIC": "pic_exact", "RPIC": "rpic_mass18", "PRIC": "case4_pric_errors",
               "PVFC": "pvfc_circle"}
TARGET = 30.0
TARGET_COMPILED = 100.0
#: Components timed per scenario in section 2 (those with a compiled step).
COMPONENTS = {"impedance_wall": ("ctrl", "centre", "contact"), "pic_exact": ("ctrl", "energy"),
              "rpic_mass18": ("ctrl", "energy"), "case4_pric_errors": ("ctrl", "energy"),
              "case1_pic_exact": ("reference",), "pvfc_circle": ("ctrl", "energy")}
ENV = "HFCOSIM_KERNEL"


def kernel(name):
    """Run the block with the compiled steps ("c") or the Python steps ("python")."""
    return env(ENV, "python" if name == "python" else None)


def _timed(f, samples):
    def wrapper(*args, _f=f, _append=samples.append, _clock=time.perf_counter):
        t = _clock()
        _f(*args)
        _append(_clock() - t)
    return wrapper


def _median_overhead(n=100000):
    samples = []
    wrapped = _timed(lambda *a: None, samples)
    for _ in range(n):
        wrapped(0.0)
    return float(np.median(samples))


def component_costs(path, names, repeat, overhead=None):
    """Per-step cost (us) of output + advance of each component ``names`` in full runs.

    Every call is timed; the figure is the median call of each method (a call the busy
    machine preempted is an outlier the median ignores), summed over output and advance,
    minus the median cost of timing an empty call; the best of ``repeat`` runs.
    """
    overhead = _median_overhead() if overhead is None else overhead
    best = {name: float("inf") for name in names}
    for _ in range(repeat):
        config = load_config(path)
        with build_system(config) as system:
            samples = {}
            for name in names:
                comp = system[name]
                methods = ("output", "advance") if comp.stateful else ("output",)
                for method in methods:
                    samples[name, method] = []
                    setattr(comp, method, _timed(getattr(comp, method), samples[name, method]))
            result = system.run()
        if result.status != "complete":
            raise SystemExit(f"{path}: run {result.status}: {result.error}")
        for name in names:
            per_step = sum(float(np.median(v)) - overhead for (n, _), v in samples.items()
                           if n == name)
            best[name] = min(best[name], per_step)
    return {name: 1e6 * v for name, v in best.items()}


def controller_cost(path, repeat):
    """Best per-step cost (us) of ctrl.output + ctrl.advance in a full run of config ``path``."""
    return component_costs(path, ("ctrl",), repeat)["ctrl"]


def config_path(name):
    return ROOT / "configs" / f"{name}.toml" if name == "impedance_wall" else CONFIGS / f"{name}.toml"


def per_component(repeat):
    """{scenario: {component: {"python": us, "c": us}}} (section 2), kernels interleaved."""
    out = {}
    overhead = _median_overhead()
    for name, comps in COMPONENTS.items():
        figs = {c: {} for c in comps}
        for _ in range(repeat):
            for k in ("python", "c"):
                with kernel(k):
                    costs = component_costs(config_path(name), comps, 1, overhead)
                for c, us in costs.items():
                    figs[c][k] = min(figs[c].get(k, float("inf")), us)
        out[name] = figs
    return out


def scenario_speeds(names, path_of, repeat):
    """{name: {"python": {...}, "c": {...}}}: best realtime factor of each kernel, interleaved."""
    out = {}
    for name in names:
        best = {}
        for _ in range(repeat):
            for k in ("python", "c"):
                with kernel(k):
                    rtf, us, sim, cpu_rtf = scenario_speed(path_of(name), 1, cpu=True)
                if k not in best or rtf > best[k]["realtime_factor"]:
                    best[k] = {**best.get(k, {}), "realtime_factor": rtf, "us_per_step": us,
                               "simulated_s": sim}
                best[k]["cpu_realtime_factor"] = max(best[k].get("cpu_realtime_factor", 0.0), cpu_rtf)
        out[name] = best
    return out


def scenario_speed(name, repeat, cpu=False):
    """Best realtime factor and us per step of a full run of ``name`` (a ch4 name or a path).

    With ``cpu``, also the realtime factor on the process's CPU time of ``System.run``
    (which includes the components' setup): on a machine shared with other jobs the
    wall-clock figure counts the time the process waited for a core.
    """
    best = best_cpu = None
    for _ in range(repeat):
        config = load_config(name if isinstance(name, Path) else CONFIGS / f"{name}.toml")
        with build_system(config) as system:
            cpu0 = time.process_time()
            result = system.run()
            cpu_s = time.process_time() - cpu0
        if result.status != "complete":
            raise SystemExit(f"{name}: run {result.status}: {result.error}")
        if best is None or result.wall_time_s < best.wall_time_s:
            best = result
        best_cpu = cpu_s if best_cpu is None else min(best_cpu, cpu_s)
    figures = best.realtime_factor, 1e6 * best.wall_time_s / best.steps, best.simulated_time_s
    if cpu:
        return (*figures, best.simulated_time_s / best_cpu)
    return figures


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
    print("per component: Python step vs compiled step (output + advance per step)")
    out["components_us_per_step"] = per_component(args.repeat)
    for name, comps in out["components_us_per_step"].items():
        for comp, figs in comps.items():
            print(f"  {name:18s} {comp:10s} python {figs['python']:6.2f} us   compiled "
                  f"{figs['c']:6.2f} us   ({figs['python'] / figs['c']:.1f}x)")
    print(f"scenario speed at h = 1 ms, Python vs compiled steps (best of {args.repeat}); "
          f"targets >= {TARGET:g}x (default steps), >= {TARGET_COMPILED:g}x (compiled)")
    out["target_realtime_factor_compiled"] = TARGET_COMPILED
    by_kernel = scenario_speeds(SCENARIOS + ["impedance_wall"], config_path, args.repeat)
    out["scenarios_by_kernel"] = by_kernel
    ok = True
    for name, figs in by_kernel.items():
        p, c = figs["python"], figs["c"]
        if name in SCENARIOS:
            out["scenarios"][name] = c          # the default steps (compiled when built)
            ok &= c["realtime_factor"] >= TARGET
        flag = "ok" if c["realtime_factor"] >= TARGET_COMPILED else "BELOW 100x"
        print(f"  {name:20s} python {p['realtime_factor']:6.1f}x ({p['cpu_realtime_factor']:6.1f}x CPU)"
              f"   compiled {c['realtime_factor']:6.1f}x ({c['cpu_realtime_factor']:6.1f}x CPU) "
              f"{c['us_per_step']:6.1f} us/step  {flag}")
    out["all_above_target"] = ok
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
