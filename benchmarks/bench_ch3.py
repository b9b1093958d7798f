"""Speed of the chapter-3 estimation chain, side by side in one run.

1. Single-contact estimate: the closed form (:func:`hfcosim.estimation.estimate_contact`)
   against scipy's SLSQP on problem (3.1.6), on the same seeded inputs. The inputs, the
   optimiser and the timer come from ``benchmarks/bench_estimation.py``, reused rather
   than copied.
2. Per filtered sample: the six-channel Kalman filter (:class:`KalmanBank`, random walk
   and constant velocity), alone and as the ``wrench_filter`` component.
3. The chain sensor -> filter -> estimate for **two** sensors (both arms) up to the CoG,
   for one and for two contacts per arm (and, for reference, up to the contacts only).
   It is timed by direct calls and inside the co-simulation master (``System`` with the
   ``ft_sensor``, ``wrench_filter``, ``contact_estimator`` and ``cog_estimator``
   components, fed by a constant source of the plant's true wrenches). The rate is
   reported in kHz. The filter row also gives filterpy's ``KalmanFilter``, one per
   channel, as a baseline from the same run.

4. Every shipped ``configs/ch3`` scenario through the master (``build_system`` and
   ``System.run``, no plots, no metrics): the realtime factor (simulated over wall-clock
   time of the stepping loop) and the CPU time per step, with the per-step path of today
   (the compiled sensor, filter, contact and CoG steps as kernels of the FMU stepper:
   whole steps in one call) and, in the same run, with each component calling its own
   compiled step (``HFCOSIM_FMU_STEPPER=off``: one ctypes call per component and step) and
   with the former implementation (:func:`hfcosim.estimation._reference.use_reference`),
   over the same simulated time unless ``--reference-time`` shortens it.

Targets: closed form >= 100x faster than the optimiser and <= 20 us per estimate; the
two-sensor chain >= 5 kHz on one core; every chapter-3 scenario >= 20x real time (issue
15). Not a test: it prints a table and writes JSON (to stdout, or to ``--json PATH``).

Usage::

    python benchmarks/bench_ch3.py [--json results.json] [--repeat 5] [--steps 4000]
        [--scenario-time T] [--reference-time T]
"""

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

import bench_estimation  # noqa: E402  (make_inputs, optimiser, best_time)
from _env import env  # noqa: E402

from hfcosim.fmu import build as fmubuild  # noqa: E402
from hfcosim.cosim.component import Component  # noqa: E402
from hfcosim.fmu.component import FMUComponent  # noqa: E402
from hfcosim.cosim.master import Connection, System  # noqa: E402
from hfcosim.estimation import estimate_contact  # noqa: E402
from hfcosim.estimation.components import CogEstimator, ContactEstimator, WrenchFilter  # noqa: E402
from hfcosim.estimation.kalman import KalmanBank, design_filter  # noqa: E402
from hfcosim.estimation.sensor import WRENCH_PORTS, ForceTorqueSensor  # noqa: E402

TARGET_RATIO = bench_estimation.TARGET_RATIO
TARGET_US = bench_estimation.TARGET_US
TARGET_CHAIN_KHZ = 5.0
TARGET_REALTIME = 20.0
CH3_CONFIGS = sorted((HERE.parent / "configs" / "ch3").glob("*.toml"))
JOINTS = ("qA", "qB", "qD", "qE", "qH")
VARIANCE = [0.05 ** 2 + 0.02 ** 2 / 12] * 3 + [0.0025 ** 2 + 0.001 ** 2 / 12] * 3


def plant_values(mode):
    """True sensor wrenches and joint angles of the DualArmHold posture ``mode``."""
    fmu = FMUComponent("arms", fmubuild.fmu_path("DualArmHold"), {"mode": mode, "u": 0.1, "cog_offset": 0.05})
    fmu.bind(np.zeros(2), np.zeros(len(fmu.outputs)))
    try:
        fmu.setup(0.0, 1e-3)
        fmu.output(0.0)
        y = dict(zip(fmu.outputs, fmu.y.tolist()))
    finally:
        fmu.close()
    return {s: ([y[f"{s}_{p}"] for p in WRENCH_PORTS], [y[f"{s}_{j}"] for j in JOINTS]) for s in "RL"}


def per_call_us(fn, n, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def bench_single_contact(repeat, n_closed, n_opt):
    inputs = bench_estimation.make_inputs(n_closed)
    us_closed = bench_estimation.best_time(estimate_contact, inputs, repeat)
    us_opt = bench_estimation.best_time(bench_estimation.optimiser, inputs[:n_opt], max(1, repeat // 2))
    return {"closed_form_us": us_closed, "scipy_slsqp_us": us_opt, "speedup": us_opt / us_closed,
            "n_closed_form": n_closed, "n_optimiser": n_opt}


def bench_filter(repeat, n):
    rng = np.random.default_rng(1)
    z = (rng.normal(size=(n, 6)) * np.sqrt(VARIANCE) + [1, 2, 3, 0.1, 0.2, 0.3]).tolist()
    out = {}
    for model in ("random_walk", "constant_velocity"):
        design = design_filter(model, 1e-3, VARIANCE, 0.2)

        def run_bank():
            bank = KalmanBank(design)
            for row in z:
                bank.update(row)

        best = min(_timed(run_bank) for _ in range(repeat))
        out[f"bank_{model}_us"] = best / n * 1e6
    comp = WrenchFilter("kf", model="random_walk", time_constant=0.2)
    comp.bind(np.zeros(8), np.zeros(7))
    comp.setup(0.0, 1e-3)
    seq = [0]

    def step():
        seq[0] += 1
        comp.u[:6] = z[seq[0] % n]
        comp.u[6] = 1.0
        comp.u[7] = seq[0]
        comp.output(seq[0] * 1e-3)

    out["component_random_walk_us"] = per_call_us(step, n, repeat)
    # baseline: filterpy's KalmanFilter, one per channel, predict + update per sample
    design = design_filter("random_walk", 1e-3, VARIANCE, 0.2)
    kfs = [design.to_filterpy(i, z[0][i]) for i in range(6)]
    m = min(n, 1000)

    def run_filterpy():
        for row in z[:m]:
            for i, kf in enumerate(kfs):
                kf.predict()
                kf.update(row[i])

    out["filterpy_6_channels_us"] = min(_timed(run_filterpy) for _ in range(max(1, repeat // 2))) / m * 1e6
    return out


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def chain_components(contacts):
    sensors = {s: ForceTorqueSensor(f"sensor_{s}", rng=i + 1) for i, s in enumerate("RL")}
    filters = {s: WrenchFilter(f"kf_{s}", time_constant=0.2) for s in "RL"}
    contacts_est = {s: ContactEstimator(f"contact_{s}", side, contacts=contacts)
                    for s, side in (("R", "right"), ("L", "left"))}
    cog = CogEstimator("cog", contacts=contacts)
    return sensors, filters, contacts_est, cog


def bench_chain_direct(contacts, values, repeat, n, with_cog=True):
    """sensor -> filter -> contact estimate for both arms (then the CoG): direct calls."""
    sensors, filters, est, cog = chain_components(contacts)
    banks = {s: KalmanBank(filters[s].design) for s in "RL"}

    def sample():
        arms = {}
        for s in "RL":
            wrench, q = values[s]
            measured, _, _ = sensors[s].model.measure_values(wrench)
            filtered = banks[s].update(measured)
            ok, _, arms[s], _ = est[s].estimate(filtered, q)
        if with_cog:
            ok, _, _ = cog.estimate(arms["R"], arms["L"])

    sample()
    return per_call_us(sample, n, repeat)


class ConstantSource(Component):
    """The plant's true wrenches and joint angles, held (a stand-in for the FMU)."""

    stateful = False

    def __init__(self, values):
        ports = [f"{s}_{p}" for s in "RL" for p in WRENCH_PORTS + JOINTS]
        super().__init__("arms", [], ports, feedthrough=False)
        self.values = [v for s in "RL" for v in values[s][0] + values[s][1]]

    def output(self, t):
        self.y[:] = self.values


def chain_system(contacts, values, steps):
    sensors, filters, est, cog = chain_components(contacts)
    conns = []
    for s, p in (("R", "r"), ("L", "l")):
        for w in WRENCH_PORTS:
            conns.append(Connection(("arms", f"{s}_{w}"), (f"sensor_{s}", w)))
        for w in WRENCH_PORTS + ("valid", "seq"):
            conns.append(Connection((f"sensor_{s}", w), (f"kf_{s}", w)))
        for w in WRENCH_PORTS + ("valid",):
            conns.append(Connection((f"kf_{s}", w), (f"contact_{s}", w)))
        for j in JOINTS:
            conns.append(Connection(("arms", f"{s}_{j}"), (f"contact_{s}", j)))
        for port in est[s].outputs[:-1]:
            conns.append(Connection((f"contact_{s}", port), ("cog", f"{p}_{port}")))
    components = [ConstantSource(values), *sensors.values(), *filters.values(), *est.values(), cog]
    return System(components, conns, 0.0, steps * 1e-3, 1e-3, record=["cog.*"])


def bench_chain_master(contacts, values, repeat, steps):
    best = float("inf")
    for _ in range(repeat):
        with chain_system(contacts, values, steps) as system:
            result = system.run()
        assert result.status == "complete" and result.column("cog.valid").all()
        best = min(best, result.wall_time_s / result.steps)
    return best * 1e6


def run_scenario_timed(path, stop_time, reference, stepper=True):
    """(realtime factor, wall us per step, CPU us per step) of one run of a ch3 config.

    ``stepper = False``: each component calls its own compiled step (``HFCOSIM_FMU_STEPPER=off``)."""
    import os

    from hfcosim.cosim.builder import build_system, load_config
    from hfcosim.estimation._reference import use_reference
    from hfcosim.fmu import stepper as fmu_stepper

    config = load_config(path)
    if stop_time is not None:
        config["scenario"]["stop_time"] = min(stop_time, config["scenario"]["stop_time"])
    system = build_system(config)
    if reference:
        use_reference(system)
    with env(fmu_stepper.ENV, os.environ.get(fmu_stepper.ENV) if stepper else "off"), system:
        cpu0 = time.process_time()
        result = system.run()
        cpu = time.process_time() - cpu0
    assert result.status == "complete", result.error
    return {"realtime_factor": result.realtime_factor, "wall_us_per_step": result.wall_time_s / result.steps * 1e6,
            "cpu_us_per_step": cpu / result.steps * 1e6, "simulated_s": result.simulated_time_s}


def per_component_us(path, stop_time=None):
    """CPU us per step of each component's ``output`` in one run of a ch3 config (timer overhead included)."""
    from hfcosim.cosim.builder import build_system, load_config

    config = load_config(path)
    if stop_time is not None:
        config["scenario"]["stop_time"] = min(stop_time, config["scenario"]["stop_time"])
    system = build_system(config)
    spent = {c.name: 0.0 for c in system.components}
    clock = time.process_time
    for c in system.components:
        def timed(t, _output=c.output, _name=c.name):
            t0 = clock()
            _output(t)
            spent[_name] += clock() - t0
        c.output = timed
    with system:
        cpu0 = clock()
        result = system.run()
        total = clock() - cpu0
    return {"total": total / result.steps * 1e6,
            **{k: v / result.steps * 1e6 for k, v in sorted(spent.items(), key=lambda kv: -kv[1])}}


def bench_scenarios(stop_time, reference_time):
    out = {}
    for path in CH3_CONFIGS:
        fast = run_scenario_timed(path, stop_time, reference=False)
        own = run_scenario_timed(path, stop_time, reference=False, stepper=False)
        ref = run_scenario_timed(path, stop_time if reference_time is None else reference_time, reference=True)
        out[path.stem] = {"current": fast, "own_calls": own, "former": ref,
                          "speedup_cpu": ref["cpu_us_per_step"] / fast["cpu_us_per_step"],
                          "speedup_cpu_own_calls": own["cpu_us_per_step"] / fast["cpu_us_per_step"]}
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON to PATH (default: stdout)")
    parser.add_argument("--repeat", type=int, default=5, help="timing repetitions; the best is reported")
    parser.add_argument("--steps", type=int, default=4000, help="samples per chain / filter timing")
    parser.add_argument("--n-closed", type=int, default=1000)
    parser.add_argument("--n-optimiser", type=int, default=100)
    parser.add_argument("--scenario-time", type=float, default=None,
                        help="simulated seconds of each ch3 scenario (default: its stop time)")
    parser.add_argument("--reference-time", type=float, default=None,
                        help="simulated seconds of the former implementation's run of each scenario "
                             "(default: as --scenario-time)")
    parser.add_argument("--no-scenarios", action="store_true", help="skip the ch3 scenario runs")
    parser.add_argument("--per-component", action="store_true",
                        help="also time each component's output in one run of every ch3 scenario")
    args = parser.parse_args(argv)

    single = bench_single_contact(args.repeat, args.n_closed, args.n_optimiser)
    filt = bench_filter(args.repeat, args.steps)
    chain = {}
    for contacts in (1, 2):
        values = plant_values(float(contacts))
        direct = bench_chain_direct(contacts, values, args.repeat, args.steps)
        no_cog = bench_chain_direct(contacts, values, args.repeat, args.steps, with_cog=False)
        master = bench_chain_master(contacts, values, max(1, args.repeat // 2), args.steps)
        chain[f"{contacts}_contact"] = {"direct_us": direct, "direct_khz": 1e3 / direct,
                                        "master_us": master, "master_khz": 1e3 / master,
                                        "direct_without_cog_us": no_cog, "direct_without_cog_khz": 1e3 / no_cog}
    slowest_khz = min(min(c["direct_khz"], c["master_khz"]) for c in chain.values())
    scenarios = {} if args.no_scenarios else bench_scenarios(args.scenario_time, args.reference_time)
    components = ({p.stem: per_component_us(p, args.scenario_time) for p in CH3_CONFIGS}
                  if args.per_component else {})
    rows = {  # one row each of benchmarks/collect.py's table
        "row_closed_form": {
            "figure": "single-contact estimate, closed form (bench_estimation inputs)",
            "value": single["closed_form_us"], "unit": "us", "baseline": "scipy SLSQP on the same inputs",
            "baseline_value": single["scipy_slsqp_us"],
            "target": f"<= {TARGET_US:g} us and >= {TARGET_RATIO:g}x faster",
            "met": bool(single["closed_form_us"] <= TARGET_US and single["speedup"] >= TARGET_RATIO)},
        "row_filter": {
            "figure": "Kalman filter, one sample of the 6 channels of a sensor (KalmanBank, random walk)",
            "value": filt["bank_random_walk_us"], "unit": "us",
            "baseline": "filterpy KalmanFilter per channel, predict + update", "baseline_value":
                filt["filterpy_6_channels_us"], "target": None, "met": None},
    }
    for key, c in chain.items():
        n = key.split("_")[0]
        rows[f"row_chain_{n}"] = {
            "figure": f"2 sensors -> Kalman -> contact -> CoG, {n} contact(s) per arm, in the master",
            "value": c["master_khz"], "unit": "kHz", "baseline": "the same chain by direct calls",
            "baseline_value": c["direct_khz"], "target": f">= {TARGET_CHAIN_KHZ:g} kHz",
            "met": bool(c["master_khz"] >= TARGET_CHAIN_KHZ)}
    for name, sc in scenarios.items():
        cur, old = sc["current"], sc["former"]
        rows[f"row_scenario_{name}"] = {
            "figure": f"ch3/{name}: realtime factor (wall; CPU {cur['cpu_us_per_step']:.1f} us/step, "
                      f"{sc['speedup_cpu']:.1f}x less than the former path, "
                      f"{sc['speedup_cpu_own_calls']:.1f}x less than one call per component)",
            "value": cur["realtime_factor"], "unit": "x",
            "baseline": f"the former per-step path, {old['simulated_s']:g} s simulated, same run "
                        f"(CPU {old['cpu_us_per_step']:.1f} us/step)",
            "baseline_value": old["realtime_factor"], "target": f">= {TARGET_REALTIME:g}x",
            "met": bool(cur["realtime_factor"] >= TARGET_REALTIME)}
    results = {
        "benchmark": "chapter 3 estimation chain",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "single_contact_estimate": single,
        "filtered_sample": filt,
        "two_sensor_chain": chain,
        "scenarios": scenarios,
        "per_component_us": components,
        **rows,
        "targets": {"ratio_min": TARGET_RATIO, "closed_form_us_max": TARGET_US, "chain_khz_min": TARGET_CHAIN_KHZ},
        "targets_met": {
            "closed_form_vs_optimiser": bool(single["speedup"] >= TARGET_RATIO),
            "closed_form_us": bool(single["closed_form_us"] <= TARGET_US),
            "chain_rate": bool(slowest_khz >= TARGET_CHAIN_KHZ),
        },
    }
    out = sys.stderr if args.json is None else sys.stdout
    rows = [
        ("single-contact estimate, closed form", single["closed_form_us"], ""),
        ("single-contact estimate, scipy SLSQP", single["scipy_slsqp_us"], f"{single['speedup']:.0f}x slower"),
        ("Kalman, 6 channels, random walk", filt["bank_random_walk_us"], ""),
        ("Kalman, 6 channels, constant velocity", filt["bank_constant_velocity_us"], ""),
        ("wrench_filter component (random walk)", filt["component_random_walk_us"], ""),
        ("filterpy KalmanFilter x 6 channels (baseline)", filt["filterpy_6_channels_us"], ""),
    ]
    for key, c in chain.items():
        rows.append((f"2-sensor chain to CoG, {key.replace('_', ' ')}, direct", c["direct_us"],
                     f"{c['direct_khz']:.1f} kHz"))
        rows.append((f"2-sensor chain to CoG, {key.replace('_', ' ')}, master", c["master_us"],
                     f"{c['master_khz']:.1f} kHz"))
        rows.append((f"2-sensor chain to contacts only, {key.replace('_', ' ')}, direct",
                     c["direct_without_cog_us"], f"{c['direct_without_cog_khz']:.1f} kHz"))
    for name, sc in scenarios.items():
        cur, old = sc["current"], sc["former"]
        rows.append((f"ch3/{name}: us per step (CPU), former path", old["cpu_us_per_step"],
                     f"{old['realtime_factor']:.1f}x real time (wall)"))
        own = sc["own_calls"]
        rows.append((f"ch3/{name}: us per step (CPU), one call per component", own["cpu_us_per_step"],
                     f"{own['realtime_factor']:.1f}x real time (wall)"))
        rows.append((f"ch3/{name}: us per step (CPU), this code", cur["cpu_us_per_step"],
                     f"{cur['realtime_factor']:.1f}x real time (wall), {sc['speedup_cpu']:.1f}x less CPU"))
    for name, comps in components.items():
        for comp, us in comps.items():
            rows.append((f"ch3/{name}: {comp} output, CPU per step", us, "timed one by one"))
    print(f"{'measurement':<52} {'us':>9}  note", file=out)
    for name, us, note in rows:
        print(f"{name:<52} {us:>9.2f}  {note}", file=out)
    met = results["targets_met"]
    print(f"targets: closed form >= {TARGET_RATIO:.0f}x faster ({met['closed_form_vs_optimiser']}), "
          f"<= {TARGET_US:.0f} us "
          f"({met['closed_form_us']}); chain >= {TARGET_CHAIN_KHZ:.0f} kHz ({met['chain_rate']})", file=out)
    text = json.dumps(results, indent=2)
    if args.json is None:
        print(text)
    else:
        Path(args.json).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
