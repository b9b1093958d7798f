"""Benchmark: co-simulation speed of the impedance_wall scenario at h = 1 ms.

Reports the realtime factor (simulated s per wall-clock s) and microseconds per macro
step including the two FMUs, the controller, the monitor and recording, the best of
``--repeat`` runs, and an instrumented run that attributes the step time to each
component (the instrumentation adds its own overhead, reported as such; its wrappers
keep the FMUs on the Python path, so it shows the Python path's costs).

Side by side in the same run (interleaved, best of ``--repeat`` each):

- the master with the compiled FMU stepper (the default, ``hfcosim.fmu.stepper``), in which
  the compiled ramp, controller and contact monitor (``hfcosim/control/_arm_kernel.c``) run
  as kernels inside the FMUs' call (``CompiledStep.step_batch``: one foreign call per phase)
  and, every component being in those calls, whole steps run in one call (``stepper.steps``,
  up to 255 steps a call); the same with one call per phase of each step
  (``HFCOSIM_FMU_STEPPER=phases``, the master before whole steps went to C; its results are
  checked equal to the default's);
  the same with those three called one by one, each from its own ``output`` (one Python
  method call and one ctypes call each: ``step_batch`` switched off on the instances, the
  master before the compiled components joined the stepper; its results are checked equal
  to the default's); and the master's Python path (``HFCOSIM_FMU_STEPPER=off``);
- baseline: the loop a user would write with fmpy alone (``FMU2Slave.setReal`` /
  ``getReal`` / ``doStep`` for the two FMUs, the same controller and ramp called
  directly, no monitor, no recording);
- the C floor: ``benchmarks/c_floor.c``, the same two FMU binaries loaded with dlopen and
  the same ramp and controller in C, no monitor, no recording (its trajectory is checked
  against the master's: the largest difference of the outputs at the end is reported);
- ``--before REV``: the same master loop with the code of git revision REV (exported
  into a temporary folder and run in a subprocess, its FMUs built from its own sources);
- the arm as a model-exchange FMU (the master's RK4 on the FMU's own 1e-4 s substep, and
  CVode) against the same binary as co-simulation, and the FMI 3.0 build against FMI 2.0.

Every run of one benchmark is pinned to one CPU (``--cpu``, default the CPU it starts on;
the C floor and ``--before`` subprocesses inherit it): on the shared 2-CPU machine the two
CPUs were seen to differ by up to 1.5x at the same moment (the C floor 0.59 us/step on one,
0.90 on the other), so figures taken on different CPUs do not compare.

Targets: >= 50x real time, <= 20 us per step on one core (issue: foundation); the master
loop with the stepper at most 0.35x the bare fmpy loop, stretch within 2x of the C floor
(issue 15).

Usage: python benchmarks/bench_cosim.py [--repeat 5] [--json PATH] [--before REV] [--cpu N]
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

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _env import env  # noqa: E402
from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.cosim.builder import build_system  # noqa: E402
from hfcosim.fmu import compiler, stepper  # noqa: E402

C_FLOOR = Path(__file__).resolve().with_name("c_floor.c")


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


def bare_fmpy_loop(config, cpu=False):
    """us per step of the plain fmpy loop over the same arm, wall, ramp and controller
    (with ``cpu``: (wall clock, CPU time of the process))."""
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
        start, cpu_start = time.perf_counter(), time.process_time()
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
        elapsed, cpu_elapsed = time.perf_counter() - start, time.process_time() - cpu_start
        for fmu, _ in fmus.values():
            fmu.terminate()
            fmu.freeInstance()
    return (1e6 * elapsed / n, 1e6 * cpu_elapsed / n) if cpu else 1e6 * elapsed / n


def build_c_floor(folder):
    """Compile benchmarks/c_floor.c into an executable in ``folder`` (the project's compiler)."""
    exe = Path(folder) / "c_floor"
    flags = [f for f in compiler.CFLAGS if f not in ("-shared", "-fPIC")]
    subprocess.run([*compiler.find_compiler(), *flags, f"-I{ROOT / 'fmus' / 'common'}", "-o", str(exe),
                    str(C_FLOOR), "-ldl", *compiler.LIBRARIES], check=True, capture_output=True, text=True)
    return exe


def c_floor_spec(config, folder):
    """The specification c_floor.c reads on stdin, and the FMUs' output names, from the built system."""
    from fmpy import platform, sharedLibraryExtension

    with build_system(config) as system:
        arm, wall, centre, ctrl = (system[n] for n in ("arm", "wall", "centre", "ctrl"))
        assert arm.outputs[:8] == ("q1", "q2", "qd1", "qd2", "x", "y", "xd", "yd"), arm.outputs
        assert arm.inputs == ("tau1", "tau2", "fx", "fy") and wall.inputs == ("x", "y", "xd", "yd")
        assert {"fx", "fy"} <= set(wall.outputs) and ctrl.inputs[-2:] == ("xc", "yc")
        words, names = [], {}
        for comp in (arm, wall):
            md = comp.model_description
            unzipped = Path(tempfile.mkdtemp(prefix=f"floor-{comp.name}-", dir=folder))
            with zipfile.ZipFile(comp.path) as zf:
                zf.extractall(unzipped)
            lib = unzipped / "binaries" / platform / (md.coSimulation.modelIdentifier + sharedLibraryExtension)
            words += [str(lib), md.guid, (unzipped / "resources").as_uri(), str(len(comp.parameters))]
            for var, value in comp.parameters.values():
                assert var.type == "Real", var.name
                words += [str(var.valueReference), repr(float(value))]
            outputs = list(comp.outputs[:len(comp._vr_out)])
            if comp is wall:  # fx, fy first: the order c_floor.c reads them in
                outputs = ["fx", "fy"] + [o for o in outputs if o not in ("fx", "fy")]
            vr = dict(zip(comp.outputs, comp._vr_out))
            words += [str(len(outputs))] + [str(vr[o]) for o in outputs]
            words += [str(len(comp._vr_in))] + [str(v) for v in comp._vr_in]
            names[comp.name] = [f"{comp.name}.{o}" for o in outputs]
        m = ctrl.model
        words += [repr(float(getattr(m, k))) for k in ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2", "gravity")]
        words += [repr(float(v)) for v in (*ctrl.Md, *ctrl.Dd, *ctrl.Kd)]
        words += [repr(float(v)) for v in (*centre.start, *centre.end, centre.t_start, centre.duration)]
        sc = config["scenario"]
        steps = round((sc["stop_time"] - sc["start_time"]) / sc["step"])
        words += [repr(float(sc["step"])), str(steps)]
    return " ".join(words) + "\n", names


def unfused_run(config):
    """(wall us, CPU us per step, result) of the master with the FMU stepper and the compiled
    components called one by one (their ``step_batch`` switched off on the instances)."""
    from hfcosim.control._arm_kernel import CompiledStep

    with build_system(config) as system:
        for comp in system.components:
            if isinstance(comp, CompiledStep):
                comp.step_batch = lambda: None
        result = system.run()
        batches = system.batches
    assert result.status == "complete", result.error
    assert ("output", ["arm", "wall"]) in batches, batches
    return 1e6 * result.wall_time_s / result.steps, 1e6 * result.cpu_time_s / result.steps, result


def c_floor_run(exe, spec):
    """(us per step, CPU us per step, controller us per step, {output name: value at the end}) of one C run."""
    out = subprocess.run([str(exe)], input=spec[0], capture_output=True, text=True, check=True).stdout
    lines = {line.split()[0]: line.split()[1:] for line in out.splitlines()}
    finals = {}
    for comp, names in spec[1].items():
        finals.update(zip(names, map(float, lines[comp])))
    return (float(lines["us_per_step"][0]), float(lines["cpu_us_per_step"][0]),
            float(lines["controller_us_per_step"][0]), finals)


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


def per_step(config, repeat, fmu_stepper="auto", cpu=False, results=False):
    """us per step of ``repeat`` master runs (wall clock, or with ``cpu`` (wall, CPU) pairs);
    with ``results`` also the result of the last run."""
    with env(stepper.ENV, fmu_stepper):
        runs = [timed_run(config) for _ in range(repeat)]
    assert all(r.status == "complete" for r in runs), [r.error for r in runs]
    if cpu:
        out = [(1e6 * r.wall_time_s / r.steps, 1e6 * r.cpu_time_s / r.steps) for r in runs]
    else:
        out = [1e6 * r.wall_time_s / r.steps for r in runs]
    return (out, runs[-1]) if results else out


def stepper_comparison(config, repeat):
    """Interleaved runs: master with the stepper, master's Python path, bare fmpy loop, C floor.

    Each figure is the best of ``repeat`` runs, by wall clock (the targets) and by the CPU
    time of the process (steadier on a loaded machine).
    """
    wall = {"stepper": [], "python": [], "bare": [], "c_floor": [], "stepper_unfused": [], "stepper_phases": []}
    cpu = {k: [] for k in wall}
    controller = []
    check = timed_run(config)
    assert check.status == "complete", check.error
    with build_system(config) as system:  # the compiled components in the FMUs' call
        system.run()
        fused = [names for phase, names in system.batches if phase == "output" and "arm" in names]
        loop_steps = system.loop_steps
    assert fused and {"centre", "ctrl", "contact"} <= set(fused[0]), system.batches
    with tempfile.TemporaryDirectory(prefix="bench-floor-") as folder:
        exe = build_c_floor(folder)
        spec = c_floor_spec(config, folder)
        finals, same, same_phases = {}, True, True
        for _ in range(repeat):
            for key, mode in (("stepper", "auto"), ("python", "off"), ("stepper_phases", stepper.PHASES)):
                [(w, c)], result = per_step(config, 1, mode, cpu=True, results=True)
                wall[key].append(w)
                cpu[key].append(c)
                if key == "stepper_phases":
                    same_phases = same_phases and np.array_equal(result.data, check.data)
            w, c = bare_fmpy_loop(config, cpu=True)
            wall["bare"].append(w)
            cpu["bare"].append(c)
            w, c, ctrl_us, finals = c_floor_run(exe, spec)
            wall["c_floor"].append(w)
            cpu["c_floor"].append(c)
            controller.append(ctrl_us)
            w, c, result = unfused_run(config)
            wall["stepper_unfused"].append(w)
            cpu["stepper_unfused"].append(c)
            same = same and np.array_equal(result.data, check.data)
    last = check.data[-1]
    diff = max(abs(finals[name] - last[check.names.index(name)]) for name in finals)
    best = {k: min(v) for k, v in wall.items()}
    best_cpu = {k: min(v) for k, v in cpu.items()}
    ctrl_best = min(controller)  # timed in a loop of its own: its own best (a preemption there is not the floor's)
    return {
        "master_stepper_us_per_step_best": best["stepper"],
        "master_python_path_us_per_step_best": best["python"],
        "bare_fmpy_loop_us_per_step_best": best["bare"],
        "c_floor_us_per_step_best": best["c_floor"],
        "c_floor_controller_us_per_step": ctrl_best,
        "c_floor_fmu_calls_us_per_step": best["c_floor"] - ctrl_best,
        "c_floor_max_abs_difference_vs_master": diff,
        "stepper_to_bare_fmpy": best["stepper"] / best["bare"],
        "python_path_to_bare_fmpy": best["python"] / best["bare"],
        "stepper_to_c_floor": best["stepper"] / best["c_floor"],
        "fused_batch": fused[0],
        "master_stepper_unfused_us_per_step_best": best["stepper_unfused"],
        "stepper_unfused_results_equal": bool(same),
        "stepper_unfused_to_bare_fmpy": best["stepper_unfused"] / best["bare"],
        "stepper_unfused_to_c_floor": best["stepper_unfused"] / best["c_floor"],
        "master_stepper_phases_us_per_step_best": best["stepper_phases"],
        "stepper_phases_results_equal": bool(same_phases),
        "stepper_phases_to_c_floor": best["stepper_phases"] / best["c_floor"],
        "cpu_stepper_phases_to_c_floor": best_cpu["stepper_phases"] / best_cpu["c_floor"],
        "loop_steps": loop_steps,
        "steps": check.steps,
        "cpu_us_per_step_best": best_cpu,
        "cpu_stepper_to_bare_fmpy": best_cpu["stepper"] / best_cpu["bare"],
        "cpu_stepper_to_c_floor": best_cpu["stepper"] / best_cpu["c_floor"],
        "target_stepper_to_bare_fmpy": 0.35,
        "target_stepper_to_c_floor": 2.0,
        "stepper_compiled": stepper.load() is not None,
        "runs_each": repeat,
    }


def pin(cpu):
    """Pin this process (and the subprocesses it starts) to ``cpu``: None, the CPU it runs on;
    -1, no pinning.  Returns the CPU, or None when not pinned."""
    if cpu == -1 or not hasattr(os, "sched_setaffinity"):
        return None
    if cpu is None:
        try:  # field 39 of /proc/self/stat: the CPU the process last ran on
            cpu = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[36])
        except (OSError, ValueError, IndexError):
            cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--config", default=str(ROOT / "configs" / "impedance_wall.toml"))
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--before", metavar="REV", help="also time the master loop of git revision REV")
    parser.add_argument("--cpu", type=int, default=None,
                        help="pin the run to this CPU (default: the CPU it starts on; -1: no pinning)")
    args = parser.parse_args(argv)
    cpu = pin(args.cpu)
    config = load_config(args.config)
    assert config["scenario"]["step"] == 1e-3
    half = max(args.repeat // 2, 1)
    us = per_step(config, half)
    before = before_runs(args.before, args.config, args.repeat) if args.before else None
    us += per_step(config, args.repeat - half) if args.repeat > half else []
    best = min(us)
    comparison = stepper_comparison(config, args.repeat)
    bare = comparison["bare_fmpy_loop_us_per_step_best"]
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
        "cpu": cpu,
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
        "stepper": comparison,
    }
    if before is not None:
        figures["before_revision"] = args.before
        figures["before_us_per_step_best"] = min(before)
        figures["before_us_per_step_median"] = statistics.median(before)
    print(f"impedance_wall, h = 1 ms, {figures['steps']} steps, best of {args.repeat}"
          f"{'' if cpu is None else f', pinned to CPU {cpu}'}:")
    print(f"  {best:.2f} us/step  ({1e3 / best:.1f}x real time)   "
          f"median {statistics.median(us):.2f} us/step   target <= 20 us/step (>= 50x)")
    if before is not None:
        print(f"  before ({args.before}): {min(before):.2f} us/step best, "
              f"median {statistics.median(before):.2f} us/step (same run, interleaved)")
    print(f"  baseline, the bare fmpy loop (no monitor, no recording): {bare:.2f} us/step")
    cmp = comparison
    print(f"  interleaved, best of {args.repeat} each: master with the FMU stepper "
          f"{cmp['master_stepper_us_per_step_best']:.2f} us/step "
          f"({cmp['stepper_to_bare_fmpy']:.3f}x bare fmpy, target <= 0.35x; "
          f"{cmp['stepper_to_c_floor']:.2f}x the C floor, stretch <= 2x)")
    print(f"    master, Python path {cmp['master_python_path_us_per_step_best']:.2f} us/step "
          f"({cmp['python_path_to_bare_fmpy']:.3f}x bare fmpy); C floor {cmp['c_floor_us_per_step_best']:.2f} "
          f"us/step (FMU calls {cmp['c_floor_fmu_calls_us_per_step']:.2f}, ramp + controller "
          f"{cmp['c_floor_controller_us_per_step']:.2f}); C floor vs master at the end: "
          f"max |difference| {cmp['c_floor_max_abs_difference_vs_master']:.3g}")
    print(f"    the stepper's call: {' + '.join(cmp['fused_batch'])}; with the compiled components called one by one "
          f"{cmp['master_stepper_unfused_us_per_step_best']:.2f} us/step "
          f"({cmp['stepper_unfused_to_bare_fmpy']:.3f}x bare fmpy, {cmp['stepper_unfused_to_c_floor']:.2f}x "
          f"the C floor; results equal: {cmp['stepper_unfused_results_equal']})")
    print(f"    whole steps in one call for {cmp['loop_steps']} of {cmp['steps']} steps; one call per phase "
          f"(HFCOSIM_FMU_STEPPER=phases) {cmp['master_stepper_phases_us_per_step_best']:.2f} us/step "
          f"({cmp['stepper_phases_to_c_floor']:.2f}x the C floor; "
          f"results equal: {cmp['stepper_phases_results_equal']})")
    print(f"    by CPU time: {', '.join(f'{k} {v:.2f}' for k, v in cmp['cpu_us_per_step_best'].items())} "
          f"us/step; stepper {cmp['cpu_stepper_to_bare_fmpy']:.3f}x bare fmpy, "
          f"{cmp['cpu_stepper_to_c_floor']:.2f}x the C floor")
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
