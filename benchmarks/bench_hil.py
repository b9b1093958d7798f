"""Speed of HIL runs of the PRIC case (configs/hil/pric_case4.toml), one process, virtual bus.

1. Lockstep cycles per second: the whole 20 s case (20 001 cycles: SYNC, 4 sensor and
   feedback frames, the PRIC controller, 2 command frames, the TwoLinkArm and Wall FMUs,
   the energy monitor, the CAN log), median and best of ``--repeats`` runs, on the
   in-process loopback bus; baselines measured in the same run: python-can's ``virtual``
   bus, and the direct co-simulation (no CAN at all).  Target: >= 5 000 cycles/s.
1b. The classic device profile against the code before the lockstep speed work (issue 15,
   deliverable 4): ``--repeats`` runs each of this tree (its compiled lockstep cycles, and its
   Python fused cycles with ``HFCOSIM_HIL_COMPILED=off``) and of ``--reference`` (a git
   revision, extracted with ``git archive``), alternating, each in a fresh process; the
   median of each.  Target: >= 10 000 cycles/s.  Besides, the CPU time per cycle of those runs
   and of the session alone (no master, FMUs, controller), and the session's function calls
   per cycle counted by cProfile (a figure the machine's load does not change).
2. Real time at 1 kHz for ``--realtime-seconds`` (10 s), ``--realtime-repeats`` runs (3, each
   in a fresh process as ``hfcosim hil`` runs it; the one with the median p99 is reported,
   every run listed): cycle latency (release -> command
   frames on the bus) p50 / p99 / max and deadline misses (latency > 1 ms).  Targets:
   p99 <= 300 us, 0 misses.  ``--priority`` / ``--cpus`` run it with SCHED_FIFO / a CPU
   affinity (``[hil] realtime_priority`` / ``cpus``).
3. The frame floor: the 7 frames of a classic cycle through the codec, ``can.Message``, the
   loopback bus, the CAN log and back, with no emulator or device logic, us per cycle, and
   the cycles/s bound it sets for a device layer written in Python (see :func:`frame_floor`;
   the compiled cycles are not bound by it).

Usage::

    python benchmarks/bench_hil.py                       # table
    python benchmarks/bench_hil.py --json results.json   # also a JSON file (benchmarks/collect.py)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CONFIG = ROOT / "configs" / "hil" / "pric_case4.toml"
DIRECT = ROOT / "configs" / "ch4" / "case4_pric_errors.toml"


ENCODER = ROOT / "configs" / "hil" / "pric_case4_encoder.toml"
CIA402 = ROOT / "configs" / "hil" / "pric_case4_cia402.toml"
#: The device profiles measured: classic frames, CAN FD frames, CAN FD with 2**17-count encoders,
#: CiA 402 joint drives (2**17 counts) on classic CAN (2 TPDOs per drive) and on CAN FD.
PROFILES = {"classic": (CONFIG, None), "fd": (CONFIG, {"hal": {"bus": {"fd": True}}}), "fd_encoder": (ENCODER, None),
            "cia402": (CIA402, None), "cia402_fd": (CIA402, {"hal": {"bus": {"fd": True}}})}


def _run(mode, stop_time, overrides=None, config=CONFIG):
    from hfcosim.hil import run_hil
    overrides = {**(overrides or {}), "hil": {**(overrides or {}).get("hil", {}), "compare_direct": False}}
    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        outcome = run_hil(config, mode=mode, outdir=tmp, plots=False, stop_time=stop_time,
                          overrides=overrides)
    if outcome.status != "complete":
        raise SystemExit(f"HIL run failed: {outcome.error}")
    return outcome.metrics


def direct_us_per_step(stop_time):
    from hfcosim.cosim.builder import load_config
    from hfcosim.cosim.builder import build_system
    config = load_config(DIRECT)
    config["scenario"]["stop_time"] = stop_time
    with build_system(config) as system:
        result = system.run()
    return 1e6 * result.wall_time_s / result.steps


def lockstep(repeats, stop_time):
    runs = [_run("lockstep", stop_time) for _ in range(repeats)]
    rates = [m["hil_cycles_per_s"] for m in runs]
    virtual = _run("lockstep", stop_time, {"hil": {"virtual_bus": "python-can"}})
    fd = _run("lockstep", stop_time, {"hal": {"bus": {"fd": True}}})
    profiles = {}
    for name, (config, overrides) in PROFILES.items():
        m = _run("lockstep", stop_time, overrides, config)
        profiles[name] = {"cycles_per_s": m["hil_cycles_per_s"], "bus_load_percent": m["bus_load_percent"],
                          "bus_load_measured_percent": m["bus_load_measured_percent"]}
    return {"profiles": profiles, "cycles": runs[0]["hil_cycles"], "rates": rates, "median": statistics.median(rates),
            "best": max(rates), "python_can_virtual": virtual["hil_cycles_per_s"],
            "fd": fd["hil_cycles_per_s"], "latency_p50_us": statistics.median(m["latency_p50_us"] for m in runs),
            "latency_p99_us": statistics.median(m["latency_p99_us"] for m in runs),
            "frames_per_cycle": (runs[0]["frames_sent"] + runs[0]["frames_received"]) / runs[0]["hil_cycles"]}


#: The revision before the lockstep speed work (chosen as the "before" of issue 15, deliverable 4).
REFERENCE_REV = "1e3d563"

# One lockstep run; besides the session's cycles/s, the CPU time of the process between the
# session's first cycle and its end (the same span), which a loaded machine distorts less.
_CHILD = """
import json, sys, tempfile, time, warnings
from hfcosim.hil import run_hil
from hfcosim.hil.session.base import Session
cpu = []
start, finish = Session._start_clock, Session._finish_paced
def _start(self):
    cpu.append(time.process_time())
    start(self)
def _finish(self, *a, **k):
    if len(cpu) == 1:
        cpu.append(time.process_time())
    finish(self, *a, **k)
Session._start_clock, Session._finish_paced = _start, _finish
warnings.simplefilter("ignore")
with tempfile.TemporaryDirectory() as tmp:
    o = run_hil(sys.argv[1], mode="lockstep", outdir=tmp, plots=False, stop_time=float(sys.argv[2]),
                overrides={"hil": {"compare_direct": False}})
n = o.metrics.get("hil_cycles") or 0
print(json.dumps({"status": o.status, "cycles_per_s": o.metrics.get("hil_cycles_per_s"),
                  "cpu_us_per_cycle": 1e6 * (cpu[1] - cpu[0]) / n if len(cpu) == 2 and n else None}))
"""


# The session alone: host, emulators, bus and CAN log of the classic profile, without the master,
# the FMUs and the controller (plant outputs and commands are fixed sequences); CPU time per cycle.
_SESSION_CHILD = """
import json, sys, tempfile, time, warnings
from pathlib import Path
import numpy as np
from hfcosim.hil.config import load_hil_config
from hfcosim.hil.session import InProcessSession
warnings.simplefilter("ignore")
cfg = load_hil_config(sys.argv[1], stop_time=float(sys.argv[2]))
index = {s: i for i, s in enumerate(cfg.sampled_signals())}
u = np.linspace(0.1, 0.5, len(index))
with tempfile.TemporaryDirectory() as tmp:
    session = InProcessSession(cfg, "lockstep", Path(tmp))
    session.start(session.t0, session.h, u, index)
    drivers = list(session.host.actuators)
    profile = None
    if len(sys.argv) > 3 and sys.argv[3] == "calls":   # count the function calls instead (cProfile)
        import cProfile
        profile = cProfile.Profile()
        profile.enable()
    c0 = time.process_time()
    for k in range(session.n_cycles):
        t = session.t0 + k * session.h
        u[0] = 0.1 + 1e-5 * k
        session.read_cycle(t)
        session.write_cycle(t, {d: 0.01 * ((k % 50) - 25) for d in drivers})
    cpu = time.process_time() - c0
    if profile is not None:
        import pstats
        profile.disable()
        calls = pstats.Stats(profile).total_calls
    session.close()
print(json.dumps({"cpu_us_per_cycle": 1e6 * cpu / session.n_cycles,
                  "calls_per_cycle": calls / session.n_cycles if profile is not None else None}))
"""


def _env(tree, compiled=True):
    env = {**os.environ, "PYTHONPATH": str(tree) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if not compiled:
        env["HFCOSIM_HIL_COMPILED"] = "off"
    return env


def _session_process(tree, stop_time, config=CONFIG, calls=False, compiled=True):
    """CPU time per cycle of the session alone (host, emulators, bus, log) with the code of ``tree``;
    ``calls``: the function calls per cycle instead (Python and built-in, counted by cProfile: a
    figure the machine's load does not change); ``compiled=False``: the Python fused cycles."""
    import subprocess
    env = _env(tree, compiled)
    res = subprocess.run([sys.executable, "-c", _SESSION_CHILD, str(Path(tree) / config.relative_to(ROOT)),
                          str(stop_time)] + (["calls"] if calls else []),
                         capture_output=True, text=True, env=env, cwd=str(tree))
    if res.returncode != 0:
        raise SystemExit(f"session run of {tree} failed: {res.stderr.strip()[-2000:]}")
    out = json.loads(res.stdout.strip().splitlines()[-1])
    return out["calls_per_cycle"] if calls else out["cpu_us_per_cycle"]


def _lockstep_process(tree, stop_time, config=CONFIG, compiled=True):
    """cycles/s of one lockstep run of ``config`` with the code of ``tree``, in a fresh process
    (``compiled=False``: the Python fused cycles, ``HFCOSIM_HIL_COMPILED=off``)."""
    import subprocess
    env = _env(tree, compiled)
    res = subprocess.run([sys.executable, "-c", _CHILD, str(Path(tree) / config.relative_to(ROOT)),
                          str(stop_time)], capture_output=True, text=True, env=env, cwd=str(tree))
    if res.returncode != 0:
        raise SystemExit(f"lockstep run of {tree} failed: {res.stderr.strip()[-2000:]}")
    out = json.loads(res.stdout.strip().splitlines()[-1])
    if out["status"] != "complete":
        raise SystemExit(f"lockstep run of {tree}: {out['status']}")
    return out


def reference_tree(rev, into):
    """The files of git revision ``rev`` of this repository extracted into ``into`` (None if git cannot)."""
    import subprocess
    import tarfile
    archive = Path(into) / "ref.tar"
    res = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev],
                         capture_output=True, text=True)
    if res.returncode != 0:
        print(f"note: no reference run: git archive {rev}: {res.stderr.strip()}", file=sys.stderr)
        return None
    tree = Path(into) / "tree"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def classic_against_reference(rev, repeats, stop_time):
    """PRIC classic lockstep cycles/s of this tree and of revision ``rev``, alternating fresh processes."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = reference_tree(rev, tmp) if rev else None
        now, before, python, session, session_before, session_python = [], [], [], [], [], []
        for _ in range(repeats):
            if tree is not None:
                before.append(_lockstep_process(tree, stop_time))
            now.append(_lockstep_process(ROOT, stop_time))
            python.append(_lockstep_process(ROOT, stop_time, compiled=False))
        for _ in range(repeats):
            if tree is not None:
                session_before.append(_session_process(tree, min(stop_time, 5.0)))
            session.append(_session_process(ROOT, min(stop_time, 5.0)))
            session_python.append(_session_process(ROOT, min(stop_time, 5.0), compiled=False))
        calls = _session_process(ROOT, min(stop_time, 2.0), calls=True)
        calls_before = _session_process(tree, min(stop_time, 2.0), calls=True) if tree is not None else None

    def med(runs, key):
        values = [r[key] for r in runs if r[key] is not None]
        return statistics.median(values) if values else None
    return {"reference": rev if tree is not None else None,
            "rates": [r["cycles_per_s"] for r in now], "reference_rates": [r["cycles_per_s"] for r in before],
            "cpu_us": [r["cpu_us_per_cycle"] for r in now],
            "reference_cpu_us": [r["cpu_us_per_cycle"] for r in before],
            "median": med(now, "cycles_per_s"), "reference_median": med(before, "cycles_per_s"),
            "cpu_us_median": med(now, "cpu_us_per_cycle"), "reference_cpu_us_median": med(before, "cpu_us_per_cycle"),
            "session_cpu_us": session, "reference_session_cpu_us": session_before,
            "session_calls_per_cycle": calls, "reference_session_calls_per_cycle": calls_before,
            "python_rates": [r["cycles_per_s"] for r in python], "python_median": med(python, "cycles_per_s"),
            "python_cpu_us_median": med(python, "cpu_us_per_cycle"),
            "session_python_cpu_us": session_python,
            "session_python_cpu_us_median": statistics.median(session_python),
            "session_cpu_us_median": statistics.median(session),
            "reference_session_cpu_us_median": statistics.median(session_before) if session_before else None}


def _realtime_process(seconds, config):
    """One real-time run as its own process, the way ``hfcosim hil`` runs a rehearsal."""
    import subprocess
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        res = subprocess.run([sys.executable, "-m", "hfcosim", "hil", str(config), "--mode", "realtime",
                              "--stop-time", str(seconds), "-o", tmp, "--no-plots", "-q"],
                             capture_output=True, text=True, env=env)
        if res.returncode != 0:
            raise SystemExit(f"HIL real-time run failed: {res.stderr.strip()}")
        return json.loads((Path(tmp) / "metrics.json").read_text())


def realtime(seconds, priority, cpus, repeats):
    """``repeats`` real-time runs, each in a fresh process; the one with the median p99, plus all runs.

    A real-time rehearsal is its own process (``hfcosim hil CONFIG --mode realtime``): running
    it inside this benchmark's process, after the lockstep runs, would time a heap and
    garbage that a rehearsal never has.
    """
    over = {}
    if priority:
        over["realtime_priority"] = priority
    if cpus:
        over["cpus"] = cpus
    keys = ("hil_cycles", "latency_p50_us", "latency_p99_us", "latency_max_us", "latency_mean_us",
            "deadline_misses", "deadline_us", "late_releases", "realtime_scheduling", "realtime_scheduling_note")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        config = CONFIG
        if over:
            config = Path(tmp) / "realtime.toml"
            lines = [f'extends = "{CONFIG.as_posix()}"', "[hil]"]
            lines += [f"{k} = {json.dumps(v)}" for k, v in over.items()]
            config.write_text("\n".join(lines) + "\n")
        for _ in range(repeats):
            m = _realtime_process(seconds, config)
            runs.append({k: m[k] for k in keys if k in m})
    ordered = sorted(runs, key=lambda r: r["latency_p99_us"])
    median = dict(ordered[(len(ordered) - 1) // 2])
    median["runs"] = runs
    return median


def frame_floor(number=20000):
    """The per-frame work of one PRIC classic cycle alone, in this process (us per cycle).

    The 7 frames of a cycle (SYNC, 2 F/T frames and 2 drive feedback frames up, 2 command
    frames down), each through only what any Python device layer does to a frame: the hal
    codec's encode, a ``can.Message``, the loopback bus (send and receive), the run's CAN log
    and the codec's decode (no emulator or device logic, no checks, no state).  Best of 5
    blocks of ``number`` cycles.  The bound it gives: a Python session costs at least this per
    cycle, so the lockstep runs at most 1e6 / (floor + the direct step) cycles/s.
    """
    import timeit
    import can
    from hal.codecs import get_codec
    from hal.interfaces.loopback import LoopbackBus
    from hfcosim.hil.canlog import open_run_log
    fb, cmd = get_codec("motor_driver", "MD_Feedback"), get_codec("motor_driver", "MD_Command")
    force, moment = get_codec("ft_sensor", "FT_Force"), get_codec("ft_sensor", "FT_Moment")
    frames = [(force, 0x190, (1.24, -0.5, 0.0, 3, 0, 0, 0)), (moment, 0x290, (0.0, 0.0, 0.0, 3, 0, 0, 0)),
              (fb, 0x181, (0.512, -0.031, 0.7, 3, 1, 0, 0, 0)), (fb, 0x182, (1.03, 0.002, -0.25, 3, 1, 0, 0, 0)),
              (cmd, 0x201, (0.7, 10, 1, 0, 3)), (cmd, 0x202, (-0.25, 10, 1, 0, 3))]
    channel = f"floor-{os.getpid()}"
    with tempfile.TemporaryDirectory() as tmp:
        a, b = LoopbackBus(channel, copy=False), LoopbackBus(channel, copy=False)
        log = open_run_log(Path(tmp) / "floor.asc")
        try:
            def cycle():
                sync = can.Message(arbitration_id=0x80, data=b"", is_extended_id=False, check=False)
                a.send(sync)
                log.on_message_received(b.recv(timeout=0.0))
                for codec, cid, values in frames:
                    msg = can.Message(arbitration_id=cid, data=codec.encode(values, cid), is_extended_id=False,
                                      is_fd=False, bitrate_switch=False, check=False)
                    b.send(msg)
                    got = a.recv(timeout=0.0)
                    log.on_message_received(got)
                    codec.decode(got.data, cid)
            cycle()
            best = min(timeit.repeat(cycle, number=number, repeat=5)) / number
        finally:
            log.stop()
            a.shutdown()
            b.shutdown()
    return 1e6 * best


def _fig(figure, value, unit, target=None, met=None, baseline=None, baseline_value=None, issue=None):
    out = {"figure": figure, "value": value, "unit": unit, "target": target, "met": met,
           "baseline": baseline, "baseline_value": baseline_value}
    if issue is not None:
        out["issue"] = issue
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON to PATH")
    parser.add_argument("--repeats", type=int, default=3, help="lockstep runs (median and best)")
    parser.add_argument("--stop-time", type=float, default=20.0, help="simulated seconds per lockstep run")
    parser.add_argument("--realtime-seconds", type=float, default=10.0, help="length of the real-time run")
    parser.add_argument("--realtime-repeats", type=int, default=3, help="real-time runs (the median one is reported)")
    parser.add_argument("--priority", type=int, default=0, help="SCHED_FIFO priority of the real-time run")
    parser.add_argument("--cpus", type=int, nargs="*", help="CPU affinity of the real-time run")
    parser.add_argument("--skip-realtime", action="store_true")
    parser.add_argument("--pin", type=int, default=None, metavar="CPU",
                        help="pin the benchmark and the processes it starts to this CPU (default: the CPU it "
                             "starts on; -1: no pinning): the two CPUs of a shared machine can differ by 1.5x")
    parser.add_argument("--reference", default=REFERENCE_REV,
                        help=f"git revision run as the 'before' of the classic profile (default {REFERENCE_REV}; "
                             "empty: none)")
    args = parser.parse_args(argv)

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_cosim import pin
    cpu = pin(args.pin)
    started = time.time()
    direct = direct_us_per_step(args.stop_time)
    ls = lockstep(args.repeats, args.stop_time)
    ref = classic_against_reference(args.reference, args.repeats, args.stop_time)
    floor = frame_floor()
    rt = None if args.skip_realtime else realtime(args.realtime_seconds, args.priority, args.cpus,
                                                  args.realtime_repeats)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    out = {
        "python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(), "pinned_cpu": cpu,
        "load_average_after": load, "wall_time_s": time.time() - started,
        "lockstep_cycles_per_s": _fig(
            f"PRIC case lockstep, {ls['cycles']} cycles, loopback bus: cycles per second (median of "
            f"{args.repeats})", ls["median"], "cycles/s", ">= 5000", ls["median"] >= 5000.0,
            "python-can virtual bus, same run", ls["python_can_virtual"]),
        "lockstep_classic_cycles_per_s": _fig(
            f"PRIC case lockstep, classic profile, fresh processes: cycles per second (median of {args.repeats})",
            ref["median"], "cycles/s", ">= 10000", ref["median"] >= 10000.0,
            f"the same, code of revision {ref['reference']} (before the speed work), same run"
            if ref["reference"] else None, ref["reference_median"], issue="#15"),
        "lockstep_classic_python_cycles_per_s": _fig(
            "PRIC case lockstep, classic profile, the Python fused cycles (HFCOSIM_HIL_COMPILED=off): cycles per "
            f"second (median of {args.repeats})", ref["python_median"], "cycles/s", None, None,
            "compiled cycles (the default), same run", ref["median"], issue="#15"),
        "session_classic_python_cpu_us_per_cycle": _fig(
            "PRIC case, classic profile: the session alone with the Python fused cycles, CPU time per cycle "
            "(median)", ref["session_python_cpu_us_median"], "us", None, None,
            "compiled cycles, same run", ref["session_cpu_us_median"], issue="#15"),
        "lockstep_classic_speedup": _fig(
            "PRIC case lockstep, classic profile: cycles/s against the revision before the speed work",
            ref["median"] / ref["reference_median"] if ref["reference_median"] else None, "x",
            issue="#15"),
        "lockstep_classic_cpu_us_per_cycle": _fig(
            "PRIC case lockstep, classic profile: CPU time per cycle (median; less distorted by a loaded machine)",
            ref["cpu_us_median"], "us", None, None,
            f"the same, revision {ref['reference']}, same run" if ref["reference"] else None,
            ref["reference_cpu_us_median"], issue="#15"),
        "session_classic_cpu_us_per_cycle": _fig(
            "PRIC case, classic profile: the session alone (host, emulators, bus, CAN log; no master, FMUs, "
            "controller), CPU time per cycle (median)", ref["session_cpu_us_median"], "us", None, None,
            f"the same, revision {ref['reference']}, same run" if ref["reference"] else None,
            ref["reference_session_cpu_us_median"], issue="#15"),
        "session_classic_calls_per_cycle": _fig(
            "PRIC case, classic profile: the session alone, function calls per cycle (cProfile; not a timing)",
            ref["session_calls_per_cycle"], "calls", None, None,
            f"the same, revision {ref['reference']}" if ref["reference"] else None,
            ref["reference_session_calls_per_cycle"], issue="#15"),
        "frame_floor_us_per_cycle": _fig(
            "PRIC case, classic profile: the 7 frames of a cycle through encode, can.Message, loopback bus, "
            "CAN log and decode only (no device logic), us per cycle (best of 5)", floor, "us", None, None,
            "session alone, CPU per cycle (median), same run", ref["session_cpu_us_median"], issue="#15"),
        "frame_floor_cycles_per_s": _fig(
            "PRIC case lockstep: the most a Python device layer could reach, 1e6 / (frame floor + direct step)",
            1e6 / (floor + direct), "cycles/s", None, None, "lockstep, classic profile (median), same run",
            ref["median"], issue="#15"),
        "lockstep_cycles_per_s_best": _fig("PRIC case lockstep: best run", ls["best"], "cycles/s"),
        "lockstep_us_per_cycle": _fig("PRIC case lockstep: time per cycle (median)", 1e6 / ls["median"], "us",
                                      None, None, "direct co-simulation, us per step", direct),
        "lockstep_fd_cycles_per_s": _fig("PRIC case lockstep, CAN FD layouts", ls["fd"], "cycles/s"),
        "lockstep": ls,
        "classic_against_reference": ref,
    }
    if rt is not None:
        n = rt["hil_cycles"]
        sched = ((f", SCHED_FIFO {args.priority}" if args.priority else "")
                 + (f", cpus {args.cpus}" if args.cpus else ""))
        out["realtime_latency_p99_us"] = _fig(
            f"PRIC case real time 1 kHz, {args.realtime_seconds:g} s{sched}: latency p99 (release -> commands), "
            f"median of {args.realtime_repeats} runs",
            rt["latency_p99_us"], "us", "<= 300", rt["latency_p99_us"] <= 300.0,
            "lockstep latency p99, same run", ls["latency_p99_us"])
        out["realtime_deadline_misses"] = _fig(
            f"PRIC case real time 1 kHz: deadline misses in {n} cycles (that run)", rt["deadline_misses"], "cycles",
            "0",
            rt["deadline_misses"] == 0)
        out["realtime_latency_p50_us"] = _fig("real time: latency p50", rt["latency_p50_us"], "us")
        out["realtime_latency_max_us"] = _fig("real time: latency max", rt["latency_max_us"], "us")
        out["realtime"] = rt
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(f"HIL benchmark, PRIC case (Python {out['python']}, {out['cpus']} CPUs, pinned to {cpu}, "
          f"load average after {load[0]:.2f})" if load else "HIL benchmark, PRIC case")
    print(f"  direct co-simulation:          {direct:8.1f} us/step")
    print(f"  lockstep, loopback bus:        {ls['median']:8.0f} cycles/s median  (best {ls['best']:.0f}; "
          f"runs {', '.join(f'{r:.0f}' for r in ls['rates'])})  target >= 5000")
    print(f"  lockstep, classic, processes:  {ref['median']:8.0f} cycles/s median  (runs "
          f"{', '.join(f'{r:.0f}' for r in ref['rates'])})  target >= 10000")
    print(f"  the same, Python fused cycles: {ref['python_median']:8.0f} cycles/s median  (runs "
          f"{', '.join(f'{r:.0f}' for r in ref['python_rates'])}); CPU per cycle {ref['python_cpu_us_median']:.1f} us, "
          f"session alone {ref['session_python_cpu_us_median']:.1f} us")
    if ref["reference"]:
        print(f"  the same, revision {ref['reference']}:  {ref['reference_median']:8.0f} cycles/s median  (runs "
              f"{', '.join(f'{r:.0f}' for r in ref['reference_rates'])}): "
              f"{ref['median'] / ref['reference_median']:.2f}x")
        print(f"  CPU per cycle, this / revision: {ref['cpu_us_median']:8.1f} / "
              f"{ref['reference_cpu_us_median']:.1f} us")
        print(f"  session alone, CPU per cycle:   {ref['session_cpu_us_median']:8.1f} / "
              f"{ref['reference_session_cpu_us_median']:.1f} us  (runs "
              f"{', '.join(f'{r:.0f}' for r in ref['session_cpu_us'])} / "
              f"{', '.join(f'{r:.0f}' for r in ref['reference_session_cpu_us'])})")
        print(f"  session alone, calls per cycle: {ref['session_calls_per_cycle']:8.0f} / "
              f"{ref['reference_session_calls_per_cycle']:.0f}  (cProfile)")
    print(f"  frames alone (no device logic): {floor:8.1f} us/cycle: at most {1e6 / (floor + direct):.0f} "
          f"cycles/s for a Python device layer")
    print(f"  lockstep, python-can virtual:  {ls['python_can_virtual']:8.0f} cycles/s")
    print(f"  lockstep, CAN FD layouts:      {ls['fd']:8.0f} cycles/s")
    for name, p in ls["profiles"].items():
        print(f"  profile {name:<11} lockstep {p['cycles_per_s']:8.0f} cycles/s, bus load "
              f"{p['bus_load_percent']:.1f} % worst case, {p['bus_load_measured_percent']:.1f} % measured")
    print(f"  lockstep latency p50 / p99:    {ls['latency_p50_us']:8.0f} / {ls['latency_p99_us']:.0f} us")
    if rt is not None:
        print(f"  real time 1 kHz, {args.realtime_seconds:g} s{sched}: latency p50 {rt['latency_p50_us']:.0f} us, "
              f"p99 {rt['latency_p99_us']:.0f} us (target <= 300), max {rt['latency_max_us']:.0f} us, "
              f"deadline misses {rt['deadline_misses']} (target 0)")
        for i, r in enumerate(rt["runs"]):
            print(f"    run {i + 1}: p50 {r['latency_p50_us']:.0f} us, p99 {r['latency_p99_us']:.0f} us, "
                  f"max {r['latency_max_us']:.0f} us, misses {r['deadline_misses']}")
        if rt.get("realtime_scheduling_note"):
            print(f"  note: {rt['realtime_scheduling_note']}")
    met = [v["met"] for v in out.values() if isinstance(v, dict) and v.get("met") is not None]
    return 0 if all(met) else 1


if __name__ == "__main__":
    sys.exit(main())
