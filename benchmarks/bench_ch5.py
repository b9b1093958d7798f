"""Benchmark: chapter-5 tension control, measured side by side in one run.

1. Microseconds per control step (torque law + tension distribution, one state) for the
   cable PVFC with each gamma rule (fixed, a, b, c) in plain Python (``pvfc_rule_<r>``:
   ``CablePVFCController.step``) and with the compiled C kernel the controller uses by
   default (``pvfc_c_rule_<r>``: the whole C branch of ``output()``: kernel call, outputs,
   accounting), the computed-torque baseline with the QP distribution (quadprog) and with Pott's
   closed form plus clipping; the computed-torque baseline's compiled step (``qp_baseline_c``:
   the whole compiled branch of its ``output()``, the QP by the C active-set method); and the
   distribution stage alone (given the torques).
2. Over ``--states`` random states on the task circle (joint velocities around the field,
   virtual velocities giving the augmented energy E_bar), how often each method delivers
   in-limit tensions, and for the PVFC rules how often an admissible gamma exists.

3. Realtime factor of every configs/ch5 scenario at h = 1 ms with the Python steps
   (``HFCOSIM_KERNEL=python`` and ``kernel = "python"`` for the cable PVFC) and with the
   compiled steps (the default), interleaved, best of ``--scenario-repeat`` runs
   (``--scenario-repeat 0`` skips this part); and the CableArm FMU's ``fmi2DoStep`` alone
   (h = 1 ms, the gamma1 arm, best of 15 blocks of 1000 steps through fmpy), as a share
   of the compiled gamma1 step, wall and CPU (``fmu_share``).

Targets (issue: chapter 5): the thesis method with any rule >= 5x faster per step than
the QP baseline; rule (c) never outputs an out-of-limit tension at a state where an
admissible gamma exists.  Issue 15: every chapter-5 scenario >= 100x real time with the
compiled steps.

Usage: python benchmarks/bench_ch5.py [--states 10000] [--repeat 5] [--scenario-repeat 2]
[--json PATH]
"""

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hfcosim.cosim.builder import load_config  # noqa: E402
from hfcosim.control import _kernel  # noqa: E402
from hfcosim.control.cable_baselines import CableComputedTorqueController  # noqa: E402
from hfcosim.control.cable_pvfc import CablePVFCController  # noqa: E402
from hfcosim.control.tension import (  # noqa: E402
    closed_form,
    gamma_intervals,
    qp_tensions,
    saturate,
    violation,
)
from hfcosim.models.cables import circle_path  # noqa: E402
from hfcosim.cosim.registry import BuildContext  # noqa: E402


def controllers(gamma, kernel="auto"):
    ctx = BuildContext(ROOT / "configs" / "ch5")
    cfg = dict(load_config(ROOT / "configs" / "ch5" / "gamma1.toml")["components"]["ctrl"])
    pvfc = {}
    for rule in ("fixed", "a", "b", "c"):
        c = CablePVFCController.from_config("ctrl", {**cfg, "gamma": gamma, "gamma_rule": rule,
                                                     "kernel": kernel}, ctx)
        pvfc[rule] = c.prepare(1e-3)
    base = dict(load_config(ROOT / "configs" / "ch5" / "qp_baseline.toml")["components"]["ctrl"])
    qp = CableComputedTorqueController.from_config("ctrl", {**base, "distribution": "qp"}, ctx)
    pott = CableComputedTorqueController.from_config(
        "ctrl", {**base, "distribution": "closed_form"}, ctx)
    for c in (qp, pott):
        c.setup(0.0, 1e-3)
    return pvfc, qp, pott


def random_states(pvfc, count, seed=2024):
    """States on the task circle: q on it, qd = s V(q) + noise, virtual speeds at E_bar."""
    rng = np.random.default_rng(seed)
    model, field = pvfc.model, pvfc.field
    path = circle_path(model, field.centre, field.radius, count)
    states = []
    for q in path[rng.permutation(count)]:
        t = model.terms(q[0], q[1], 0.0, 0.0)
        V1, V2, _, _ = field.joint_field(t.x, t.y, 0.0, 0.0, t.J11, t.J12, t.J21, t.J22,
                                         0.0, 0.0, 0.0, 0.0)
        qd = rng.uniform(0.0, 1.5) * np.array([V1, V2]) + rng.normal(scale=0.2, size=2)
        kin = 0.5 * qd @ model.M(q) @ qd
        spare = max(pvfc.E_bar - kin, 1e-3)
        rho = math.sqrt(2 * spare / (pvfc.nv * pvfc.mf))
        qdv = list(rho * rng.uniform(0.8, 1.2, pvfc.nv))
        states.append((float(q[0]), float(q[1]), float(qd[0]), float(qd[1]), qdv))
    return states


def per_step(fn, states, repeat):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for s in states:
            fn(s)
        best = min(best, time.perf_counter() - t)
    return 1e6 * best / len(states)


def batch_rule_c(pre, lim, repeat):
    """Rule (c) and its tensions for all states at once (numpy), us per state: the cost of
    the arithmetic itself, without the interpreter's per-call overhead (not a control step).
    """
    A = np.array([[p[0], p[1]] for p in pre])                       # (N, 2, n)
    tG = np.array([p[2][:2] for p in pre])
    tR = np.array([p[3][:2] for p in pre])
    T0, lo, hi = (np.asarray(v) for v in (lim.T0, lim.T_min, lim.T_max))
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        S = np.linalg.inv(A @ A.transpose(0, 2, 1))
        TG = T0 + np.einsum("kij,kj->ki", A.transpose(0, 2, 1),
                            np.einsum("kij,kj->ki", S, tG - A @ T0))
        TR = np.einsum("kij,kj->ki", A.transpose(0, 2, 1), np.einsum("kij,kj->ki", S, tR))
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (lo - TG) / TR, (hi - TG) / TR
        low = np.where(TR > 0, a, np.where(TR < 0, b, -np.inf)).max(axis=1).clip(0.0)
        high = np.where(TR > 0, b, np.where(TR < 0, a, np.inf)).min(axis=1).clip(max=100.0)
        gamma = np.clip(1.0, low, high)
        TG + gamma[:, None] * TR  # the tensions at the chosen gamma
        best = min(best, time.perf_counter() - t)
    return 1e6 * best / len(pre)


def fmu_dostep_us(blocks=15, steps=1000):
    """Best time of one CableArm ``fmi2DoStep`` (h = 1 ms, gamma1's arm and tensions of 1 N), us."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from hfcosim.fmu import build as fmubuild
    import tempfile
    arm = load_config(ROOT / "configs" / "ch5" / "gamma1.toml")["components"]["arm"]["parameters"]
    with tempfile.TemporaryDirectory() as folder:
        unzipped = extract(str(fmubuild.fmu_path("CableArm")), folder)
        md = read_model_description(unzipped)
        refs = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="arm")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.setReal([refs[k] for k in arm], [float(v) for v in arm.values()])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([refs[f"T{i}"] for i in range(1, 7)], [1.0] * 6)
        t, best = 0.0, math.inf
        for _ in range(blocks):
            start = time.perf_counter()
            for _ in range(steps):
                fmu.doStep(t, 1e-3)
                t += 1e-3
            best = min(best, (time.perf_counter() - start) / steps * 1e6)
        fmu.terminate()
        fmu.freeInstance()
    return best


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=10000)
    parser.add_argument("--timing-states", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--scenario-repeat", type=int, default=2)
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    figures = {"timing_us_per_step": {}, "distribution_stage_us": {}, "in_limit": {}}

    # -- 1. timing, one state per call as in the control loop -------------------------
    pvfc, qp, pott = controllers(gamma=1.0)
    states = random_states(pvfc["c"], args.timing_states)
    timing = figures["timing_us_per_step"]
    for rule, c in pvfc.items():
        timing[f"pvfc_rule_{rule}"] = per_step(lambda s, c=c: c.step(*s), states, args.repeat)
    c_available = _kernel.load() is not None
    figures["default_kernel"] = "c" if c_available else "python"
    if c_available:
        for rule, c in controllers(gamma=1.0, kernel="c")[0].items():
            def control_step(s, c=c):
                # what output() does per step once the inputs are read
                c.qdv = s[4]
                c._output_c(0.0, s[0], s[1], s[2], s[3])
            timing[f"pvfc_c_rule_{rule}"] = per_step(control_step, states, args.repeat)
    timing["qp_baseline"] = per_step(lambda s: qp.step(*s[:4]), states, args.repeat)
    if c_available:
        qp_c = controllers(gamma=1.0)[1]   # kernel "auto": the compiled step
        inputs = [np.array(s[:4]) for s in states]

        def qp_c_step(u, c=qp_c):
            # the whole compiled branch of output(): kernel call, outputs, accounting
            c.u = u
            c.output(0.0)
        timing["qp_baseline_c"] = per_step(qp_c_step, inputs, args.repeat)
    timing["pott_closed_form"] = per_step(lambda s: pott.step(*s[:4]), states, args.repeat)
    # distribution stage alone: from the torques to the tensions
    c = pvfc["c"]
    pre = []
    for s in states:
        parts = c.torque_parts(*s)
        row1, row2, _ = c.cables.structure_rows(s[0], s[1])
        tau = qp.torque(*s[:4])[:2]
        pre.append((row1, row2, parts["tau_G"], parts["tau_R"], tau))
    lim = c.limits

    def pvfc_stage(p):
        row1, row2, tG, tR, _ = p
        TG = closed_form(row1, row2, tG[0], tG[1], lim.T0)
        A = (row1, row2)
        iv = gamma_intervals(TG, closed_form(*A, tR[0], tR[1], [0.0] * 6), lim, 0.0, 100.0)
        return iv

    def qp_stage(p):
        return qp_tensions(np.array([p[0], p[1]]), np.array(p[4]), lim)

    def pott_stage(p):
        T = closed_form(p[0], p[1], p[4][0], p[4][1], lim.T0)
        return saturate(T, lim)

    stage = figures["distribution_stage_us"]
    stage["pvfc_gamma_rules_and_tensions"] = per_step(pvfc_stage, pre, args.repeat)
    stage["qp_quadprog"] = per_step(qp_stage, pre, args.repeat)
    stage["pott_closed_form_clip"] = per_step(pott_stage, pre, args.repeat)
    stage["pvfc_rule_c_numpy_batch_per_state"] = batch_rule_c(pre, lim, args.repeat)
    qp_us = timing["qp_baseline"]
    figures["speedup_vs_qp"] = {k: qp_us / v for k, v in timing.items() if k.startswith("pvfc")}
    default = "pvfc_c_rule_" if c_available else "pvfc_rule_"
    figures["target_5x_met"] = all(v >= 5.0 for k, v in figures["speedup_vs_qp"].items()
                                   if k.startswith(default))

    # -- 2. in-limit rates over random states ------------------------------------------
    for gamma in (1.0, 5.0):
        pvfc, qp, pott = controllers(gamma)
        states = random_states(pvfc["c"], args.states, seed=7)
        rates = {}
        for rule, c in pvfc.items():
            ok = exact = admissible = bad_with_admissible = 0
            for s in states:
                r = c.step(*s)
                T = r["T"]
                inside = violation(list(T), c.limits) == 0.0
                ok += inside
                exact += inside and not r["saturated"]
                if r["interval"] is not None:
                    admissible += 1
                    bad_with_admissible += not inside
            rates[f"pvfc_rule_{rule}"] = {
                "in_limit_fraction": ok / len(states),
                "in_limit_with_exact_torque_fraction": exact / len(states),
                "admissible_gamma_fraction": admissible / len(states),
                "out_of_limit_where_admissible": bad_with_admissible}
        for name, ctrl in (("qp_baseline", qp), ("pott_closed_form", pott)):
            exact = inside = 0
            for s in states:
                r = ctrl.step(*s[:4])
                inside += r["violation"] == 0.0
                exact += (not r["saturated"]) and r["violation"] == 0.0
            rates[name] = {"in_limit_fraction": inside / len(states),
                           "in_limit_with_exact_torque_fraction": exact / len(states)}
        figures["in_limit"][f"gamma_{gamma:g}"] = rates
    figures["rule_c_never_out_of_limit_where_admissible"] = all(
        figures["in_limit"][g]["pvfc_rule_c"]["out_of_limit_where_admissible"] == 0
        for g in figures["in_limit"])

    # -- 3. scenarios: Python steps vs compiled steps -----------------------------------
    if args.scenario_repeat > 0:
        from bench_ch4 import TARGET_COMPILED, scenario_speeds
        names = sorted(p.stem for p in (ROOT / "configs" / "ch5").glob("*.toml"))
        figures["target_realtime_factor_compiled"] = TARGET_COMPILED
        figures["scenarios_by_kernel"] = scenario_speeds(
            names, lambda name: ROOT / "configs" / "ch5" / f"{name}.toml", args.scenario_repeat)
        dostep = fmu_dostep_us()
        gamma1 = figures["scenarios_by_kernel"]["gamma1"]["c"]
        step = gamma1["us_per_step"]
        cpu_step = 1e3 / gamma1["cpu_realtime_factor"]  # h = 1 ms: CPU us per step, setup included
        figures["fmu_share"] = {"cable_arm_dostep_us": dostep, "gamma1_compiled_step_us": step,
                                "gamma1_compiled_cpu_step_us": cpu_step, "fraction": dostep / step,
                                "fraction_of_cpu_step": dostep / cpu_step}
    print(json.dumps(figures, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
