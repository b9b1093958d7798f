"""Benchmark: bounded memory of a long run, start-up of `hfcosim run`, cost of the plots.

Figures (each command runs in its own process, one after the other):

* peak RSS (``resource``: ``ru_maxrss`` of the child, from ``os.wait4``) of
  ``hfcosim run`` of impedance_wall for one simulated hour (``--simulated``), with plots,
  next to the same command for 10 simulated seconds measured in the same run; the
  recorder streams to disk, so the two should be close (target: the hour below 150 MB);
* wall time of ``hfcosim run --no-plots`` of the 5 s impedance_wall scenario (best of
  ``--repeat``, after one warm-up run, with compiled bytecode cached as an installed
  package has it: ``PYTHONPYCACHEPREFIX`` in the temporary folder), next to the bare
  interpreter importing numpy and fmpy (the floor of any run); target below 1 s on an
  idle machine.  The CPU time (user + system) of the same runs is reported too: on a
  shared machine it is the closer figure to the wall time of an idle one;
* CPU time of the impedance_wall plots of a 10 s run with the fixed layout, next to the
  same plots with ``tight_layout`` before each save (what ``plotting.save`` did before),
  best of two, interleaved;
* CPU time of the plots of a long run (``--plot-seconds``) from its decimated rows (the
  decimation included), next to the same plots from every row.

Usage: python benchmarks/bench_memory.py [--json PATH] [--simulated 3600] [--repeat 3]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "impedance_wall.toml"


def _config(folder, stop_time):
    path = Path(folder) / f"impedance_wall_{stop_time:g}.toml"
    text = CONFIG.read_text()
    if "stop_time = 5.0" not in text:
        raise SystemExit(f"{CONFIG}: no 'stop_time = 5.0' line to replace")
    path.write_text(text.replace("stop_time = 5.0", f"stop_time = {float(stop_time)!r}"))
    return path


def _child(args, pycache=None, cpu=False):
    """(wall time s, peak RSS MB) of one child process, or (wall, CPU s) with ``cpu``.

    ``pycache``: a folder for cached bytecode (else the environment decides)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    with tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=err, cwd=ROOT)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            err.seek(0)
            text = err.read().decode(errors="replace").strip()[-500:]
            raise SystemExit(f"{' '.join(map(str, args))} exited {proc.returncode}: {text}")
    if cpu:
        return wall, usage.ru_utime + usage.ru_stime
    return wall, usage.ru_maxrss / 1024.0   # Linux: kilobytes


def _run(folder, stop_time, plots, tag, **child):
    out = Path(folder) / f"run_{tag}"
    args = [sys.executable, "-m", "hfcosim", "run", str(_config(folder, stop_time)), "-o", str(out), "-q"]
    return _child(args + ([] if plots else ["--no-plots"]), **child)


_PLOTS = r"""
import json, sys, time
from pathlib import Path
import hfcosim.plotting as plotting
from hfcosim.api import Scenario
from hfcosim.experiments.run import prepare

config = Scenario.from_toml(sys.argv[1]).set("scenario.stop_time", float(sys.argv[2])).config()
out = Path(sys.argv[3])
kind, system = prepare(config)
with system:
    result = system.run()
    plt = plotting.pyplot()
    fixed = plotting.save

    def tight(fig, path):
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path

    def timed(label, save=None, decimate=True):
        plotting.save = save or fixed
        sys.modules[kind.__name__].save = plotting.save
        plotting.DECIMATE_ABOVE = plotting.DECIMATE_ABOVE if decimate else float("inf")
        folder = out / label
        folder.mkdir(parents=True, exist_ok=True)
        start = time.process_time()   # CPU time of this process: less shaken by other jobs than the wall
        kind.plots(config, system, result, folder)
        return time.process_time() - start

    above = plotting.DECIMATE_ABOVE
    times = {}
    for label in sys.argv[4].split(","):
        plotting.DECIMATE_ABOVE = above
        if label == "fixed":
            took = timed("fixed")
        elif label == "tight":
            took = timed("tight", tight)
        elif label == "decimated":
            took = timed("decimated")
        else:
            took = timed("every_row", decimate=False)
        times[label] = min(took, times.get(label, took))   # best of the repetitions
    print(json.dumps({"rows": result.rows, **times}))
"""


def _plot_times(folder, stop_time, labels):
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    res = subprocess.run([sys.executable, "-c", _PLOTS, str(CONFIG), str(stop_time), str(Path(folder) / "plots"),
                          ",".join(labels)], env=env, capture_output=True, text=True, cwd=ROOT)
    if res.returncode != 0:
        raise SystemExit(f"plot timing failed: {res.stderr.strip()[-500:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--simulated", type=float, default=3600.0, help="simulated seconds of the long run")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of the start-up timing")
    parser.add_argument("--plot-seconds", type=float, default=200.0, help="simulated seconds of the long plot run")
    args = parser.parse_args(argv)
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "pycache"
        _child([sys.executable, "-c", "import numpy, fmpy"], pycache=cache)
        _run(tmp, 5.0, False, "warm", pycache=cache)
        floor = [_child([sys.executable, "-c", "import numpy, fmpy"], pycache=cache, cpu=True)
                 for _ in range(args.repeat)]
        start = [_run(tmp, 5.0, False, f"start{i}", pycache=cache, cpu=True) for i in range(args.repeat)]
        figures["start_up"] = {
            "figure": "hfcosim run --no-plots, impedance_wall 5 s simulated: wall time (best of "
                      f"{args.repeat}; machine shared)", "value": min(w for w, _ in start), "unit": "s",
            "baseline": "python -c 'import numpy, fmpy' (best of the same count)",
            "baseline_value": min(w for w, _ in floor), "target": "< 1 s on an idle machine",
            "met": min(w for w, _ in start) < 1.0}
        figures["start_up_cpu"] = {
            "figure": "hfcosim run --no-plots, impedance_wall 5 s simulated: CPU time, user + system "
                      f"(best of {args.repeat})", "value": min(c for _, c in start), "unit": "s",
            "baseline": "python -c 'import numpy, fmpy'", "baseline_value": min(c for _, c in floor),
            "target": None, "met": None}
        plots = _plot_times(tmp, 10.0, ["tight", "fixed", "tight", "fixed"])
        figures["plots_layout"] = {
            "figure": "impedance_wall 10 s: CPU time of its plots, fixed layout", "value": plots["fixed"], "unit": "s",
            "baseline": "the same plots with tight_layout (the previous save)", "baseline_value": plots["tight"],
            "target": "faster than tight_layout", "met": plots["fixed"] < plots["tight"]}
        long_plots = _plot_times(tmp, args.plot_seconds, ["decimated", "every_row", "decimated", "every_row"])
        figures["plots_long_run"] = {
            "figure": f"impedance_wall {args.plot_seconds:g} s ({long_plots['rows']} rows): time of its plots "
                      "from the decimated rows (CPU time)", "value": long_plots["decimated"], "unit": "s",
            "baseline": "the same plots from every row", "baseline_value": long_plots["every_row"],
            "target": "faster than every row", "met": long_plots["decimated"] < long_plots["every_row"]}
        short_wall, short_rss = _run(tmp, 10.0, True, "short")
        long_wall, long_rss = _run(tmp, args.simulated, True, "long")
        figures["peak_rss_long_run"] = {
            "figure": f"hfcosim run impedance_wall, {args.simulated:g} s simulated, with plots: peak RSS",
            "value": long_rss, "unit": "MB", "baseline": "the same command for 10 s simulated",
            "baseline_value": short_rss, "target": "< 150 MB", "met": long_rss < 150.0,
            "wall_time_s": long_wall}
    for item in figures.values():
        print(f"{item['figure']}: {item['value']:.3g} {item['unit']} "
              f"({item['baseline']}: {item['baseline_value']:.3g})")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return figures


if __name__ == "__main__":
    main()
