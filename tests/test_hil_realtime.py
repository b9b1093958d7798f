"""Real-time mode: cycles paced by the wall clock, latency recorded per cycle, deadline
misses counted (the 1 kHz / 10 s figures are in benchmarks/bench_hil.py)."""

import json
from pathlib import Path

import can
import numpy as np
import pytest

from hfcosim.hil import run_hil

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
HIL = ROOT / "configs" / "hil" / "pric_case4.toml"


class FakeClock:
    """perf_counter and sleep of a machine where each clock read takes 1 us."""

    def __init__(self):
        self.now = 100.0
        self.slept = 0.0

    def perf_counter(self):
        self.now += 1e-6
        return self.now

    def sleep(self, seconds):
        self.slept += seconds
        self.now += seconds


@pytest.fixture
def clock(monkeypatch):
    from hfcosim.hil import timing
    fake = FakeClock()
    monkeypatch.setattr(timing.time, "perf_counter", fake.perf_counter)
    monkeypatch.setattr(timing.time, "sleep", fake.sleep)
    return fake


def test_realtime_releases_are_never_early(clock):
    from hfcosim.hil.timing import CycleTimer
    timer = CycleTimer(1e-3, 50, realtime=True, spin=0.2e-3, freeze_gc=False)
    timer.start(delay=1e-3)
    origin = timer._wall0
    for k in range(50):
        if k == 20:
            clock.now += 3.5e-3           # a cycle that overran by 3.5 periods
        timer.release(k)
        assert clock.now >= origin + k * 1e-3 - 1e-12, f"cycle {k} released early"
        timer.commands_sent(k)
    assert timer.late_releases == 3       # cycles 20, 21, 22 found their release already past
    assert clock.slept > 0                # it slept rather than spun through every period


def test_lockstep_timer_never_waits(clock):
    from hfcosim.hil.timing import CycleTimer
    timer = CycleTimer(1e-3, 50, realtime=False, freeze_gc=False)
    timer.start(delay=0.0)
    before = clock.now
    for k in range(50):
        timer.release(k)
        timer.commands_sent(k)
    assert clock.slept == 0.0
    assert clock.now - before < 50 * 1e-3 / 10, "lockstep releases do not follow the period"


def test_realtime_run_records_every_cycle(tmp_path):
    outcome = run_hil(HIL, mode="realtime", outdir=tmp_path, plots=True, stop_time=0.4)
    assert outcome.status == "complete"
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["hil_mode"] == "realtime" and m["hil_cycles"] == 401
    # 400 periods of 1 ms between the first and the last release
    lat = np.loadtxt(tmp_path / "hil_cycles.csv", delimiter=",", skiprows=1, usecols=2)
    assert len(lat) == 401 and np.all(np.isfinite(lat)) and np.all(lat > 0)
    assert abs(m["latency_p50_us"] - np.percentile(lat, 50)) < 1e-3   # hil_cycles.csv: 10 digits
    assert abs(m["latency_max_us"] - lat.max()) < 1e-3
    assert m["deadline_misses"] == int(np.count_nonzero(lat > 1000.0))
    # every frame in the log, written after each cycle's commands; the warm-up cycles on a
    # private bus before cycle 0 are not there
    frames = list(can.ASCReader(str(tmp_path / "can.asc")))
    assert sum(not f.is_rx for f in frames) == m["frames_sent"] == 3 * 401 + 3 + 2 + 3
    assert sum(f.is_rx for f in frames) == m["frames_received"]
    syncs = [f.timestamp for f in frames if f.arbitration_id == 0x080]
    # one SYNC per cycle, in order (the pacing itself is tested with a fake clock above and
    # measured in benchmarks/bench_hil.py)
    assert len(syncs) == 401 and np.all(np.diff(syncs) >= 0)
    # one monotonic clock stamps sent and received frames: the log never runs backwards
    assert np.all(np.diff([f.timestamp for f in frames]) >= 0)
    assert (tmp_path / "hil_latency.png").stat().st_size > 1000
    assert (tmp_path / "contact_force.png").exists()   # the scenario kind's plots as in the direct run


def test_deadline_misses_are_counted(tmp_path):
    # a 1 us deadline: no cycle makes it
    outcome = run_hil(HIL, mode="realtime", outdir=tmp_path, plots=False, stop_time=0.05,
                      overrides={"hil": {"deadline_us": 1.0}})
    m = outcome.metrics
    assert m["deadline_us"] == 1.0
    assert m["deadline_misses"] == m["cycles_timed"] == 51
