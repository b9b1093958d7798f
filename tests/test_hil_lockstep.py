"""Lockstep HIL of the PRIC case (thesis 4.5.2) against the direct co-simulation.

The claim and its bound (docs/hil.md, "Reproducing the direct run"):

1. A lockstep HIL run *is* the direct co-simulation with the frames' quantisation and
   nothing else: inserting quantisers (round half to even to the frame resolution:
   position 1e-3 rad, velocity 1e-3 rad/s, force 0.02 N; torque command 1e-3 N m,
   clamped to the drivers' effort_limits) between the plant and the controller of the
   direct scenario gives the HIL results to CSV precision (relative 1e-9).
2. The deviation from the unquantised direct run is what that quantisation does to the
   closed loop: every sample is within half a resolution step, and over the 20 s run the
   end effector stays within 5 mm and the joints within 0.01 rad of the direct run
   (classical frames; measured 3.3 mm and 7.5 mrad: the observer's high-frequency gain
   Md/T = 1e4 N/m turns the ~1 mm position quantisation into ~10 N of f_c chatter).  With
   the CAN FD layouts (1000x finer position, 100x velocity, 50x force) the bound is
   0.05 mm / 0.1 mrad and the deviation shrinks by more than 50x.
"""

import csv
import json
from pathlib import Path

import can
import numpy as np
import pytest

from hfcosim.cosim.builder import load_config
from hfcosim.cosim.component import Component
from hfcosim.cosim.master import System, parse_connection
from hfcosim.hil import load_hil_config, run_hil
from hfcosim.cosim.builder import build_system
from hfcosim.cosim.registry import BuildContext, component_class

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "configs" / "hil" / "pric_case4.toml"
DIRECT = ROOT / "configs" / "ch4" / "case4_pric_errors.toml"
MEASURED = {"ctrl.q1": "arm.q1", "ctrl.q2": "arm.q2", "ctrl.qd1": "arm.qd1", "ctrl.qd2": "arm.qd2",
            "ctrl.fx": "wall.fx", "ctrl.fy": "wall.fy"}
COMMANDED = {"arm.tau1": "ctrl.tau1", "arm.tau2": "ctrl.tau2"}
CLASSIC_LSB = {"q1": 1e-3, "q2": 1e-3, "qd1": 1e-3, "qd2": 1e-3, "fx": 0.02, "fy": 0.02}


class Quantiser(Component):
    """Rounds each input half to even to its resolution (after clamping to [lo, hi])."""

    stateful = False

    def __init__(self, name, lsb, lo=None, hi=None):
        ports = list(lsb)
        super().__init__(name, ports, ports, feedthrough={p: [p] for p in ports})
        self.lsb, self.lo, self.hi = list(lsb.values()), lo, hi

    def output(self, t):
        for i, step in enumerate(self.lsb):
            v = float(self.u[i])
            if self.lo is not None:
                v = min(max(v, self.lo), self.hi)
            self.y[i] = round(v / step) * step


def quantised_direct_run(lsb, lsb_command, limit):
    """The direct case-4 scenario with quantisers on the measurements and the torques."""
    config = load_config(DIRECT)
    sc = config["scenario"]
    ctx = BuildContext(config["_dir"], config["_file"])
    comps = [component_class(c["type"]).from_config(n, c, ctx) for n, c in config["components"].items()]
    q_in = Quantiser("q_in", {t.split(".")[1]: lsb[t.split(".")[1]] for t in MEASURED})
    q_out = Quantiser("q_out", {"tau1": lsb_command, "tau2": lsb_command}, -limit, limit)
    conns = [c for c in (parse_connection(x) for x in config["wiring"]["connections"])
             if ".".join(c.target) not in MEASURED and ".".join(c.target) not in COMMANDED]
    for target, source in MEASURED.items():
        port = target.split(".")[1]
        conns += [parse_connection(f"{source} -> q_in.{port}"), parse_connection(f"q_in.{port} -> {target}")]
    for target, source in COMMANDED.items():
        port = target.split(".")[1]
        conns += [parse_connection(f"{source} -> q_out.{port}"), parse_connection(f"q_out.{port} -> {target}")]
    system = System(comps + [q_in, q_out], conns, sc["start_time"], sc["stop_time"], sc["step"],
                    sc.get("output_interval"), [f"{c.name}.*" for c in comps if c.outputs])
    with system:
        return system.run()


def _results(folder):
    """Column names (time first) and the table of a run folder's results.csv."""
    with open(folder / "results.csv") as f:
        header = next(csv.reader(f))
    return header, np.loadtxt(folder / "results.csv", delimiter=",", skiprows=1)


@pytest.fixture(scope="module")
def direct():
    with build_system(load_config(DIRECT)) as system:
        return system.run()


@pytest.fixture(scope="module")
def classic(main_job):
    """The main job's 20 s lockstep rehearsal of configs/hil/pric_case4.toml (shared, not re-run)."""
    out = main_job.runs / "hil" / "pric_case4"
    assert (out / "metrics.json").is_file(), main_job.result.stderr[-3000:]
    assert json.loads((out / "metrics.json").read_text())["status"] == "complete"
    return out, None


def _max_dev(direct, header, data, names):
    return max(float(np.max(np.abs(data[:, header.index(n)] - direct.column(n)))) for n in names)


def test_same_columns_as_the_direct_run(classic, direct):
    out, _ = classic
    header, data = _results(out)
    assert header == ["time"] + direct.names
    assert data.shape == (len(direct.time), len(direct.names) + 1)
    assert np.allclose(data[:, 0], direct.time, rtol=0, atol=1e-12)


def test_hil_is_the_direct_run_with_the_frames_quantisation(classic):
    out, _ = classic
    header, data = _results(out)
    ref = quantised_direct_run(CLASSIC_LSB, 1e-3, 20.0)
    assert ref.status == "complete"
    for name in ref.names:
        a, b = ref.column(name), data[:, header.index(name)]
        assert np.allclose(b, a, rtol=1e-9, atol=1e-12), name


def test_deviation_from_the_direct_run_within_the_quantisation_bound(classic, direct, tmp_path):
    out, _ = classic
    header, data = _results(out)
    dx = _max_dev(direct, header, data, ["arm.x", "arm.y"])
    dq = _max_dev(direct, header, data, ["arm.q1", "arm.q2"])
    assert dx <= 5e-3 and dq <= 0.01, (dx, dq)
    assert dx > 1e-4   # the quantisation is visible: this is not the direct run
    fd = run_hil(HIL, mode="lockstep", outdir=tmp_path, plots=False,
                 overrides={"hal": {"bus": {"fd": True}}, "hil": {"compare_direct": False}})
    assert fd.status == "complete"
    hf, df = _results(tmp_path)
    dx_fd = _max_dev(direct, hf, df, ["arm.x", "arm.y"])
    dq_fd = _max_dev(direct, hf, df, ["arm.q1", "arm.q2"])
    assert dx_fd <= 5e-5 and dq_fd <= 1e-4, (dx_fd, dq_fd)
    assert dx_fd < dx / 50 and dq_fd < dq / 50


def test_metrics_and_every_frame_in_the_can_log(classic):
    from hal.devices import system_bus_load
    out, _ = classic
    m = json.loads((out / "metrics.json").read_text())
    for key in ("frames_sent", "frames_received", "bus_load_percent", "latency_p50_us", "latency_p99_us",
                "latency_max_us", "faults_injected", "faults_detected"):
        assert key in m, key
    # a lockstep cycle has no release time: no deadline figures
    assert not {"deadline_misses", "deadline_us", "late_releases"} & set(m)
    frames = list(can.ASCReader(str(out / "can.asc")))
    sent = sum(not f.is_rx for f in frames)
    received = sum(f.is_rx for f in frames)
    assert (sent, received) == (m["frames_sent"], m["frames_received"])
    n = m["hil_cycles"]
    assert n == 20001
    # per cycle: SYNC + 2 commands out, 2 feedback + 2 F/T frames in; plus NMT, heartbeats,
    # and the deactivation frames
    assert m["frames_sent"] == 3 * n + 3 + 2 + 3
    assert m["frames_received"] == 4 * n + 2 * 200   # heartbeats: 2 drivers, 10 Hz, 20 s
    cfg_load = system_bus_load({**load_hil_config(HIL).hal, "check_bus_load": False}).total_percent
    assert m["bus_load_percent"] == pytest.approx(cfg_load)
    assert m["bus_load_measured_percent"] == pytest.approx(cfg_load, rel=0.01)
    assert m["faults_injected"] == m["faults_detected"] == 0 and not m["safe_state_entered"]
    lat = np.loadtxt(out / "hil_cycles.csv", delimiter=",", skiprows=1, usecols=2)
    assert np.all(np.isfinite(lat)) and len(lat) == n
    assert m["latency_max_us"] == pytest.approx(lat.max(), rel=1e-6)
    config = (out / "config.toml").read_text()
    assert 'mode = "lockstep"' in config and "case4_pric_errors.toml" in config
    assert (out / "scenario.toml").exists()


def test_lockstep_is_deterministic(tmp_path):
    faults = ROOT / "configs" / "hil" / "pric_case4_faults.toml"
    a = run_hil(faults, outdir=tmp_path / "a", plots=False, stop_time=0.7)
    b = run_hil(faults, outdir=tmp_path / "b", plots=False, stop_time=0.7)
    assert a.status == b.status == "complete"
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()
    log_a = (tmp_path / "a" / "can.asc").read_text().splitlines()[1:]   # the first line is the date
    log_b = (tmp_path / "b" / "can.asc").read_text().splitlines()[1:]
    assert log_a == log_b
    assert a.metrics["faults_injected"] == 3   # drop (200), delay (400), corrupt (600)


def test_the_loopback_path_runs_what_python_cans_virtual_bus_runs(tmp_path):
    """The reference path: python-can's own ``virtual`` bus (a deep copy per receiver, python-can's
    receive loop) gives the same results.csv byte for byte and the same frames in the CAN log."""
    runs = {}
    for bus in ("loopback", "python-can"):
        outcome = run_hil(HIL, mode="lockstep", outdir=tmp_path / bus, plots=False, stop_time=0.4,
                          overrides={"hil": {"virtual_bus": bus, "compare_direct": False}})
        assert outcome.status == "complete", outcome.error
        runs[bus] = tmp_path / bus
    fast, ref = runs["loopback"], runs["python-can"]
    assert (fast / "results.csv").read_bytes() == (ref / "results.csv").read_bytes()
    frames = {k: list(can.ASCReader(str(p / "can.asc"))) for k, p in runs.items()}
    assert len(frames["loopback"]) == len(frames["python-can"]) > 7 * 400
    for a, b in zip(frames["loopback"], frames["python-can"], strict=True):
        assert (a.timestamp, a.arbitration_id, bytes(a.data), a.is_rx, a.dlc, a.is_fd) == \
               (b.timestamp, b.arbitration_id, bytes(b.data), b.is_rx, b.dlc, b.is_fd)
    # and python-can's ASCWriter, given the frames of the log, writes the log byte for byte
    rewritten = tmp_path / "rewritten.asc"
    writer = can.ASCWriter(str(rewritten))
    for m in frames["loopback"]:
        writer.on_message_received(m)
    writer.stop()
    # the first line carries the wall-clock date of opening
    assert (fast / "can.asc").read_bytes().splitlines()[1:] == rewritten.read_bytes().splitlines()[1:]
    cycles = {k: np.loadtxt(p / "hil_cycles.csv", delimiter=",", skiprows=1) for k, p in runs.items()}
    keep = [0, 1, 3, 4, 5, 6, 7]   # every column but the measured latency
    assert np.array_equal(cycles["loopback"][:, keep], cycles["python-can"][:, keep])
