"""Benchmark: co-simulation speed of the impedance_wall scenario at h = 1 ms.

Reports the realtime factor (simulated s per wall-clock s) and microseconds per macro
step including the two FMUs, the controller, the monitor and recording, the best of
``--repeat`` runs, and an instrumented run that attributes the step time to each
component (the instrumentation adds its own overhead, reported as such).

Side by side in the same run:

- baseline: the loop a user would write with fmpy alone (``FMU2Slave.setReal`` /
  ``getReal`` / ``doStep`` for the two FMUs, the same controller and ramp called
  directly, no monitor, no recording);
- ``--before REV``: the same master loop with the code of git revision REV (exported
  into a temporary folder and run in a subprocess, its FMUs built from its own sources);
- the arm as a model-exchange FMU (the master's RK4 on the FMU's own 1e-4 s substep, and
  CVode) against the same binary as co-simulation, and the FMI 3.0 build against FMI 2.0.

Target (issue: foundation): >= 50x real time, <= 20 us per step on one core.

Usage: python benchmarks/bench_cosim.py [--repeat 5] [--json PATH] [--before REV]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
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


def with_arm(config, **keys):
    """The config with keys added to the arm's table (and the wall's fmi_version, if given)."""
    comps = dict(config["components"])
    comps["arm"] = {**comps["arm"], **keys}
    if "fmi_version" in keys:
        comps["wall"] = {**comps["wall"], "fmi_version": keys["fmi_version"]}
    return {**config, "components": comps}


def bare_fmpy_loop(config):
    """us per step of the plain fmpy loop over the same arm, wall, ramp and controller."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    with build_system(config) as system:  # the Python components, built from the config
        arm_c, wall_c, centre, ctrl = (system[n] for n in ("arm", "wall", "centre", "ctrl"))
        sc = config["scenario"]
        h, n = sc["step"], round((sc["stop_time"] - sc["start_time"]) / sc["step"])
        fmus = {}
        for comp in (arm_c, wall_c):
            md = read_model_description(str(comp.path))
            unzipped = tempfile.mkdtemp(prefix="bench-fmpy-")
            with zipfile.ZipFile(comp.path) as zf:
                zf.extractall(unzipped)
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp.name)
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            refs = {v.name: v.valueReference for v in md.modelVariables}
            for var, value in comp.parameters.values():
                fmu.setReal([var.valueReference], [float(value)])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmus[comp.name] = (fmu, refs)
        arm, ra = fmus["arm"]
        wall, rw = fmus["wall"]
        q_refs = [ra[k] for k in ("q1", "q2", "qd1", "qd2", "x", "y", "xd", "yd")]
        tau_refs, f_refs = [ra["tau1"], ra["tau2"]], [ra["fx"], ra["fy"]]
        wall_in, wall_out = [rw[k] for k in ("x", "y", "xd", "yd")], [rw["fx"], rw["fy"]]
        for c in (centre, ctrl):
            c.setup(0.0, h)
        ctrl_inputs = list(ctrl.inputs)
        start = time.perf_counter()
        for k in range(n):
            t = k * h
            q1, q2, qd1, qd2, x, y, xd, yd = arm.getReal(q_refs)
            wall.setReal(wall_in, [x, y, xd, yd])
            fx, fy = wall.getReal(wall_out)
            centre.output(t)
            values = {"q1": q1, "q2": q2, "qd1": qd1, "qd2": qd2, "fx": fx, "fy": fy,
                      "xc": centre.y[0], "yc": centre.y[1]}
            for i, name in enumerate(ctrl_inputs):
                ctrl.u[i] = values[name]
            ctrl.output(t)
            arm.setReal(tau_refs, [ctrl.y[0], ctrl.y[1]])
            arm.setReal(f_refs, [fx, fy])
            arm.doStep(t, h)
            wall.doStep(t, h)
        elapsed = time.perf_counter() - start
        for fmu, _ in fmus.values():
            fmu.terminate()
            fmu.freeInstance()
    return 1e6 * elapsed / n


_BEFORE_SCRIPT = """
import json, sys
from hfcosim.cosim.builder import build_system, load_config
config = load_config(sys.argv[1])
us = []
for _ in range(int(sys.argv[2])):
    with build_system(config) as system:
        r = system.run()
    us.append(1e6 * r.wall_time_s / r.steps)
print(json.dumps(us))
"""


def before_runs(rev, config_path, repeat):
    """us per step of the master loop of git revision ``rev`` (its own tree and FMUs)."""
    with tempfile.TemporaryDirectory(prefix="bench-before-") as tree:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", tree], input=archive.stdout, check=True)
        relative = Path(config_path).resolve().relative_to(ROOT)
        out = subprocess.run([sys.executable, "-c", _BEFORE_SCRIPT, str(Path(tree) / relative), str(repeat)],
                             check=True, capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": tree}, cwd=tree)
    return json.loads(out.stdout.strip().splitlines()[-1])


def per_step(config, repeat):
    runs = [timed_run(config) for _ in range(repeat)]
    assert all(r.status == "complete" for r in runs), [r.error for r in runs]
    return [1e6 * r.wall_time_s / r.steps for r in runs]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--config", default=str(ROOT / "configs" / "impedance_wall.toml"))
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--before", metavar="REV", help="also time the master loop of git revision REV")
    args = parser.parse_args(argv)
    config = load_config(args.config)
    assert config["scenario"]["step"] == 1e-3
    half = max(args.repeat // 2, 1)
    us = per_step(config, half)
    before = before_runs(args.before, args.config, args.repeat) if args.before else None
    us += per_step(config, args.repeat - half) if args.repeat > half else []
    best = min(us)
    bare = min(bare_fmpy_loop(config) for _ in range(args.repeat))
    variants = {
        "arm_model_exchange_rk4": with_arm(config, interface="model_exchange", solver_step=1e-4),
        "arm_model_exchange_cvode": with_arm(config, interface="model_exchange", solver="cvode"),
        "fmi3_co_simulation": with_arm(config, fmi_version=3),
    }
    variant_us = {name: min(per_step(cfg, max(args.repeat // 2, 1))) for name, cfg in variants.items()}
    per_component, instrumented_total = instrumented(config)
    me_component, _ = instrumented(variants["arm_model_exchange_rk4"])
    figures = {
        "scenario": config["scenario"]["name"],
        "step_s": config["scenario"]["step"],
        "steps": round(config["scenario"]["stop_time"] / config["scenario"]["step"]),
        "us_per_step_best": best,
        "us_per_step_median": statistics.median(us),
        "realtime_factor_best": 1e3 / best,
        "realtime_factor_median": 1e3 / statistics.median(us),
        "target_realtime_factor": 50.0,
        "target_us_per_step": 20.0,
        "bare_fmpy_loop_us_per_step_best": bare,
        "instrumented_us_per_step": instrumented_total,
        "instrumented_per_component_us": per_component,
        "variants_us_per_step_best": variant_us,
        "arm_advance_us_co_simulation": per_component.get("arm.advance"),
        "arm_advance_us_model_exchange_rk4": me_component.get("arm.advance"),
    }
    if before is not None:
        figures["before_revision"] = args.before
        figures["before_us_per_step_best"] = min(before)
        figures["before_us_per_step_median"] = statistics.median(before)
    print(f"impedance_wall, h = 1 ms, {figures['steps']} steps, best of {args.repeat}:")
    print(f"  {best:.2f} us/step  ({1e3 / best:.1f}x real time)   "
          f"median {statistics.median(us):.2f} us/step   target <= 20 us/step (>= 50x)")
    if before is not None:
        print(f"  before ({args.before}): {min(before):.2f} us/step best, "
              f"median {statistics.median(before):.2f} us/step (same run, interleaved)")
    print(f"  baseline, the bare fmpy loop (no monitor, no recording): {bare:.2f} us/step")
    for name, value in variant_us.items():
        print(f"  {name:28s} {value:8.2f} us/step")
    print(f"  arm.advance alone: co-simulation {per_component.get('arm.advance', float('nan')):.2f} us, "
          f"model exchange (RK4, 1e-4 s) {me_component.get('arm.advance', float('nan')):.2f} us (instrumented)")
    print(f"  instrumented run: {instrumented_total:.2f} us/step, of which")
    for k, v in sorted(per_component.items(), key=lambda kv: -kv[1]):
        print(f"    {k:24s} {v:6.2f} us")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
