"""Run every benchmark of benchmarks/ and write one table (markdown and JSON).

Each benchmark runs in its own process, one after the other (they measure speed, so
they never share the machine with each other), and writes its own JSON; an adapter
here turns that JSON into rows::

    issue | figure | measured | baseline (same run) | target | met

Usage: python benchmarks/collect.py [--out benchmarks/results] [--quick]
(``benchmarks/run`` calls this with the project's virtual environment.)
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _row(issue, figure, value, unit, baseline=None, baseline_value=None, target=None, met=None):
    return {"issue": issue, "figure": figure, "value": value, "unit": unit,
            "baseline": baseline, "baseline_value": baseline_value, "target": target, "met": met}


def rows_cosim(d):
    fmu_only = sum(v for k, v in d["instrumented_per_component_us"].items()
                   if k.split(".")[0] in ("arm", "wall"))
    return [
        _row("foundation", "impedance_wall, h = 1 ms: time per co-simulation step",
             d["us_per_step_best"], "us", "the two FMUs' calls alone (instrumented run, Python path)",
             fmu_only, "<= 20 us", d["us_per_step_best"] <= 20.0),
        _row("foundation", "impedance_wall: realtime factor", d["realtime_factor_best"], "x",
             None, None, ">= 50x", d["realtime_factor_best"] >= 50.0),
    ] + rows_stepper(d.get("stepper"))


def rows_stepper(s):
    """Issue 15: the master loop with the compiled FMU stepper against the bare fmpy loop and the C floor."""
    if not s:
        return []
    kind = "compiled FMU stepper" if s["stepper_compiled"] else "FMU stepper NOT compiled: Python path"
    return [
        _row("15", f"impedance_wall master loop ({kind}) / bare fmpy loop", s["stepper_to_bare_fmpy"], "x",
             "bare fmpy loop, us/step", s["bare_fmpy_loop_us_per_step_best"], "<= 0.35x bare fmpy",
             s["stepper_to_bare_fmpy"] <= s["target_stepper_to_bare_fmpy"]),
        _row("15", f"impedance_wall master loop ({kind}) / C floor", s["stepper_to_c_floor"], "x",
             "C floor (benchmarks/c_floor.c), us/step", s["c_floor_us_per_step_best"],
             "within 2x of C floor (stretch)", s["stepper_to_c_floor"] <= s["target_stepper_to_c_floor"]),
        _row("15", "the same ratio by CPU time of the loop (steadier on a loaded machine)",
             s["cpu_stepper_to_bare_fmpy"], "x", "bare fmpy loop, CPU us/step", s["cpu_us_per_step_best"]["bare"],
             None, None),
        _row("15", "the same ratio to the C floor by CPU time", s["cpu_stepper_to_c_floor"], "x",
             "C floor, CPU us/step", s["cpu_us_per_step_best"]["c_floor"], None, None),
        _row("15", "master loop with the stepper, compiled ramp, controller and monitor called one by one "
             f"(not in the stepper's call; results equal: {'yes' if s['stepper_unfused_results_equal'] else 'NO'})"
             " / bare fmpy loop", s["stepper_unfused_to_bare_fmpy"], "x", "bare fmpy loop, us/step",
             s["bare_fmpy_loop_us_per_step_best"], None, None),
        _row("15", "master loop with the stepper, one call per phase of each step (HFCOSIM_FMU_STEPPER=phases; "
             f"results equal: {'yes' if s.get('stepper_phases_results_equal') else 'NO'}) / C floor",
             s.get("stepper_phases_to_c_floor"), "x", "C floor, us/step", s["c_floor_us_per_step_best"], None, None),
        _row("15", "impedance_wall master loop with the stepper: time per step",
             s["master_stepper_us_per_step_best"], "us", "master, Python path (HFCOSIM_FMU_STEPPER=off)",
             s["master_python_path_us_per_step_best"], None, None),
        _row("15", "C floor: largest difference of the final outputs from the master's",
             s["c_floor_max_abs_difference_vs_master"], "", None, None, "<= 1e-9 (same trajectory)",
             s["c_floor_max_abs_difference_vs_master"] <= 1e-9),
    ]


def rows_estimation(d):
    us = d["us_per_estimate"]
    closed, opt = us["closed_form_floats_ndarray_input"], us["scipy_slsqp_single_start"]
    return [
        _row("chapter 3", "single-contact estimate, closed form", closed, "us",
             "scipy SLSQP on the same inputs", opt, "<= 20 us and >= 100x faster",
             closed <= 20.0 and opt / closed >= 100.0),
        _row("chapter 3", "closed form with numpy 3-vectors (design alternative)",
             us["closed_form_numpy_vectors"], "us", "closed form, plain floats", closed, None, None),
    ]


def rows_ch3(d):
    out = []
    for key, value in d.items():
        if isinstance(value, dict) and "value" in value:
            out.append(_row("chapter 3", value.get("figure", key), value["value"],
                            value.get("unit", ""), value.get("baseline"),
                            value.get("baseline_value"), value.get("target"), value.get("met")))
    return out


def rows_ch4(d):
    out = [_row("chapter 4", f"{name} controller cost per step", us, "us",
                "impedance controller (eq. 2.4.2)", d["baseline_impedance_controller_us"],
                None, None)
           for name, us in d["controller_us_per_step"].items()]
    for name, s in d["scenarios"].items():
        out.append(_row("chapter 4", f"{name}: realtime factor at h = 1 ms", s["realtime_factor"],
                        "x", None, None, f">= {d['target_realtime_factor']:g}x",
                        s["realtime_factor"] >= d["target_realtime_factor"]))
    out += rows_compiled_steps(d, "chapter 4")
    return out


def rows_compiled_steps(d, chapter):
    """Issue 15 rows of bench_ch4 / bench_ch5: Python vs compiled steps, realtime factors."""
    out = []
    for scenario, comps in d.get("components_us_per_step", {}).items():
        for comp, figs in comps.items():
            out.append(_row("speed (15)", f"{scenario} {comp}: compiled step, output + advance",
                            figs["c"], "us", "the Python step", figs["python"], None, None))
    target = d.get("target_realtime_factor_compiled")
    for name, figs in d.get("scenarios_by_kernel", {}).items():
        rtf = figs["c"]["realtime_factor"]
        out.append(_row("speed (15)", f"{chapter} {name}: realtime factor, compiled steps", rtf, "x",
                        "Python steps", figs["python"]["realtime_factor"], f">= {target:g}x",
                        rtf >= target))
        if "cpu_realtime_factor" in figs["c"]:
            out.append(_row("speed (15)", f"{chapter} {name}: realtime factor on CPU time, compiled "
                            "steps", figs["c"]["cpu_realtime_factor"], "x", "Python steps",
                            figs["python"]["cpu_realtime_factor"], None, None))
    return out


def rows_ch5(d):
    t = d["timing_us_per_step"]
    qp = t["qp_baseline"]
    out = []
    # the targets apply to the kernel the controller uses by default: compiled C when it
    # was built (pvfc_c_rule_*), else the Python step; the Python figures are extra rows
    compiled = all(f"pvfc_c_rule_{rule}" in t for rule in ("fixed", "a", "b", "c"))
    for rule in ("fixed", "a", "b", "c"):
        key = f"pvfc_c_rule_{rule}" if compiled else f"pvfc_rule_{rule}"
        us = t[key]
        kind = "compiled C kernel" if compiled else "plain Python"
        out.append(_row("chapter 5", f"cable PVFC, gamma rule {rule} ({kind}, the default): "
                        "time per control step", us, "us", "computed torque + QP (quadprog)",
                        qp, ">= 5x faster than QP", qp / us >= 5.0))
    if compiled:
        for rule in ("fixed", "a", "b", "c"):
            out.append(_row("chapter 5", f"cable PVFC, gamma rule {rule} (plain Python "
                            "reference): time per control step", t[f"pvfc_rule_{rule}"], "us",
                            "computed torque + QP (quadprog)", qp, None, None))
    if "qp_baseline_c" in t:
        out.append(_row("speed (15)", "computed torque + QP, compiled C step (the default): time per "
                        "control step", t["qp_baseline_c"], "us", "computed torque + QP (quadprog)", qp,
                        None, None))
    out.append(_row("chapter 5", "Pott's closed form + clipping: time per control step",
                    t["pott_closed_form"], "us", "computed torque + QP (quadprog)", qp, None, None))
    for gamma, methods in d["in_limit"].items():
        for method, figs in methods.items():
            out.append(_row("chapter 5", f"{gamma}, {method}: states with in-limit tensions",
                            figs["in_limit_fraction"], "fraction", None, None, None, None))
        rc = methods.get("pvfc_rule_c")
        if rc is not None:
            out.append(_row("chapter 5", f"{gamma}, rule (c): out-of-limit tensions where an "
                            "admissible gamma exists", rc["out_of_limit_where_admissible"],
                            "states", None, None, "0", rc["out_of_limit_where_admissible"] == 0))
    out += rows_compiled_steps(d, "chapter 5")
    share = d.get("fmu_share")
    if share:
        out.append(_row("speed (15)", "chapter 5: CableArm fmi2DoStep alone (h = 1 ms, 10 RK4 substeps)",
                        share["cable_arm_dostep_us"], "us", "the whole compiled gamma1 step",
                        share["gamma1_compiled_step_us"], None, None))
        if "gamma1_compiled_cpu_step_us" in share:
            out.append(_row("speed (15)", "chapter 5: CableArm fmi2DoStep alone (h = 1 ms)",
                            share["cable_arm_dostep_us"], "us", "the whole compiled gamma1 step on CPU time",
                            share["gamma1_compiled_cpu_step_us"], None, None))
    return out


def rows_hal(d):
    out = []
    for item in d["lockstep"]:
        out.append(_row("HAL", f"lockstep cycles/s, {item['layout']} layout (no plant)",
                        item["best_cycles_per_s"], "cycles/s", None, None, None, None))
    for c in d["codecs"]:
        for op in ("encode", "decode"):
            out.append(_row("HAL", f"{c['message']}: {op} per frame", c[f"hal_{op}_us"], "us",
                            f"cantools {op}", c.get(f"cantools_{op}_us"), None, None))
    for layout, load in d["bus_load_6_drivers_ft_sync_1kHz"].items():
        out.append(_row("HAL", f"bus load, 6 drivers + F/T + SYNC at 1 kHz, {layout}",
                        load["total_percent"], "%", None, None,
                        "does not fit" if layout == "classic" else "fits (<= 100 %)",
                        (not load["fits"]) if layout == "classic" else load["fits"]))
    return out


def rows_hil(d):
    out = []
    for key, value in d.items():
        if isinstance(value, dict) and "value" in value:
            out.append(_row(value.get("issue", "HIL"), value.get("figure", key), value["value"], value.get("unit", ""),
                            value.get("baseline"), value.get("baseline_value"),
                            value.get("target"), value.get("met")))
    return out


def rows_sweep(d):
    return [_row("main job", f"sweep of {d['points']} points, 2 Dask workers: wall time",
                 d["wall_time_2_workers_s"], "s", "1 worker", d["wall_time_1_worker_s"],
                 "report efficiency", None),
            _row("main job", "sweep parallel efficiency T1 / (2 T2)", d["parallel_efficiency"],
                 "fraction", None, None, None, None)]


def rows_memory(d):
    return [_row("issue 15", v["figure"], v["value"], v["unit"], v.get("baseline"), v.get("baseline_value"),
                 v.get("target"), v.get("met")) for v in d.values() if isinstance(v, dict) and "value" in v]


# name: (script, arguments (JSON path appended as PATH placeholder), quick arguments, adapter)
BENCHMARKS = [
    ("cosim", "bench_cosim.py", ["--json", "{json}"], ["--repeat", "2"], rows_cosim),
    ("estimation", "bench_estimation.py", ["--json", "{json}"], ["--repeat", "2"], rows_estimation),
    ("ch3", "bench_ch3.py", ["--json", "{json}"], ["--scenario-time", "3"], rows_ch3),
    ("ch4", "bench_ch4.py", ["--json", "{json}"], ["--repeat", "1"], rows_ch4),
    ("ch5", "bench_ch5.py", ["--json", "{json}"], ["--states", "1000", "--repeat", "2"], rows_ch5),
    ("hal", "bench_hal.py", ["--json"], ["--cycles", "2000", "--repeats", "1"], rows_hal),
    ("hil", "bench_hil.py", ["--json", "{json}"], [], rows_hil),
    ("sweep", "bench_sweep.py", ["--json", "{json}"], [], rows_sweep),
    ("memory", "bench_memory.py", ["--json", "{json}"], ["--simulated", "360", "--repeat", "2"], rows_memory),
]


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(HERE / "results"))
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--only", nargs="*", help="run only these benchmarks")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, errors = [], {}
    for name, script, argv_json, quick, adapter in BENCHMARKS:
        if args.only and name not in args.only:
            continue
        if not (HERE / script).is_file():
            errors[name] = f"{script} not found"
            continue
        path = out / f"{name}.json"
        cmd = [sys.executable, str(HERE / script)] + [a.format(json=path) for a in argv_json]
        cmd += quick if args.quick else []
        print(f"benchmark {name}: {' '.join(cmd[1:])}", file=sys.stderr, flush=True)
        start = time.perf_counter()
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode not in (0, 1):
            errors[name] = res.stderr.strip().splitlines()[-1] if res.stderr.strip() else f"exit {res.returncode}"
            continue
        if "{json}" not in " ".join(argv_json):  # writes its JSON to stdout
            path.write_text(res.stdout)
        try:
            rows += adapter(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            errors[name] = f"cannot read its figures: {exc!r}"
        print(f"benchmark {name}: {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    table = {"rows": rows, "errors": errors, "python": sys.version.split()[0]}
    (out / "benchmarks.json").write_text(json.dumps(table, indent=2) + "\n")
    lines = ["# Benchmarks", "", "Measured on one machine in one run; each baseline was "
             "measured in the same run.", "",
             "| issue | figure | measured | unit | baseline (same run) | baseline value | target | met |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['issue']} | {r['figure']} | {_fmt(r['value'])} | {r['unit']} | "
                     f"{_fmt(r['baseline'])} | {_fmt(r['baseline_value'])} | {_fmt(r['target'])} | "
                     f"{_fmt(r['met'])} |")
    if errors:
        lines += ["", "Benchmarks that did not report:", ""]
        lines += [f"- {k}: {v}" for k, v in errors.items()]
    (out / "benchmarks.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
