"""The streaming recorder: results equal to the in-memory path, memory bounded in rows,
decimation that keeps every line's envelope, and commands that import only what they use."""

import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from hfcosim.api import Scenario
from hfcosim.cosim.component import Component
from hfcosim.cosim.master import System
from hfcosim.cosim.recorder import MemoryRecord, Recorder, StreamRecorder, decimate
from hfcosim.experiments.run import prepare, run_scenario

SCENARIOS = [("impedance_wall.toml", 0.6), ("ch4/case4_pric_errors.toml", 0.4), ("ch5/gamma5_rule_a.toml", 0.3)]


def _config(name, stop_time):
    return Scenario.from_toml(ROOT / "configs" / name).set("scenario.stop_time", stop_time).config()


def _savetxt(result):
    """results.csv as the in-memory path wrote it: numpy.savetxt of the whole record."""
    buf = io.BytesIO()
    table = np.column_stack([result.time, result.data]) if len(result.time) else np.empty((0, 1 + len(result.names)))
    np.savetxt(buf, table, delimiter=",", header=",".join(["time"] + result.names), comments="", fmt="%.10g")
    return buf.getvalue()


def _run(config, recorder=None):
    kind, system = prepare(config)
    with system:
        result = system.run(recorder=recorder)
        metrics = kind.metrics(config, system, result)
    return result, metrics


@pytest.mark.parametrize("name,stop_time", SCENARIOS)
def test_streamed_results_equal_the_in_memory_ones(tmp_path, fmu_paths, name, stop_time):
    """Chunks of 7 rows (many flushes, a short last chunk): the same CSV bytes as numpy.savetxt
    of the in-memory record, the same values in full precision (spill file and Parquet) and
    the same kind metrics."""
    config = _config(name, stop_time)
    memory, memory_metrics = _run(config)
    csv = tmp_path / "results.csv"
    recorder = StreamRecorder(csv, tmp_path / "results.parquet", chunk_rows=7)
    streamed, streamed_metrics = _run(config, recorder)
    recorder.commit()
    assert memory.rows % 7 != 0 and memory.rows > 20
    assert csv.read_bytes() == _savetxt(memory)
    assert streamed.names == memory.names and streamed.rows == memory.rows
    assert np.array_equal(streamed.time, memory.time)
    assert np.array_equal(streamed.data, memory.data)
    assert json.dumps(streamed_metrics, sort_keys=True, default=str) == \
        json.dumps(memory_metrics, sort_keys=True, default=str)
    import pyarrow.parquet as pq
    table = pq.read_table(tmp_path / "results.parquet")
    assert table.column_names == ["time"] + memory.names
    assert np.array_equal(table.column("time").to_numpy(), memory.time)
    assert np.array_equal(np.column_stack([table.column(n).to_numpy() for n in memory.names]), memory.data)
    streamed.record.close()
    assert not recorder.spill_path.exists()


def test_run_folder_streams_and_removes_its_spill_file(tmp_path, fmu_paths):
    config = _config("impedance_wall.toml", 0.6)
    memory, _ = _run(config)
    outcome = run_scenario(config, tmp_path / "run", plots=False, parquet=True)
    names = {p.name for p in (tmp_path / "run").iterdir()}
    assert {"results.csv", "results.parquet", "metrics.json"} <= names
    assert not [n for n in names if n.endswith((".f64", ".tmp"))], names
    assert (tmp_path / "run" / "results.csv").read_bytes() == _savetxt(memory)
    assert outcome.metrics["recorded_rows"] == memory.rows


class Ramp(Component):
    """y = t, and NaN from ``bad_at`` on (a signal that may not be undefined)."""

    stateful = False

    def __init__(self, name, bad_at=math.inf, stop_at=math.inf):
        super().__init__(name, [], ["y", "z"], feedthrough=False)
        self.bad_at, self.stop_at = bad_at, stop_at

    def output(self, t):
        if t >= self.stop_at - 1e-12:
            raise KeyboardInterrupt
        self.y[0] = math.nan if t >= self.bad_at - 1e-12 else t
        self.y[1] = -t


class Holes(Component):
    """Declares its outputs possibly undefined and plays NaN every third and fifth step."""

    undefined_outputs = "*"
    stateful = False

    def __init__(self, name):
        super().__init__(name, [], ["u", "w"], feedthrough=False)
        self.k = 0

    def output(self, t):
        self.y[0] = math.nan if self.k % 3 == 0 else t
        self.y[1] = math.inf if self.k % 5 == 1 else -t
        self.k += 1


def _system(**ramp):
    return System([Holes("h"), Ramp("r", **ramp)], [], 0.0, 1.0, 0.01)


@pytest.mark.parametrize("ramp", [{}, {"bad_at": 0.37}, {"stop_at": 0.5}, {"stop_at": 0.7, "bad_at": 0.3}])
def test_cut_rows_interrupts_and_undefined_counts_are_the_in_memory_ones(tmp_path, ramp):
    """A non-finite value cuts the rows at the same place with the same error, an interrupt
    keeps the same rows (none twice), and the undefined samples are counted alike."""
    with _system(**ramp) as s:
        memory = s.run()
        counts = s.undefined_samples
    recorder = StreamRecorder(tmp_path / "results.csv", chunk_rows=8)
    with _system(**ramp) as s:
        streamed = s.run(recorder=recorder)
        assert s.undefined_samples == counts and counts["h.u"] > counts["h.w"] > 0
    recorder.commit()
    assert (streamed.status, streamed.error, streamed.rows) == (memory.status, memory.error, memory.rows)
    assert (tmp_path / "results.csv").read_bytes() == _savetxt(memory)
    assert np.array_equal(streamed.data, memory.data, equal_nan=True)
    if "bad_at" in ramp:
        assert memory.status == "failed" and "r.y" in memory.error
        assert memory.time[-1] < ramp["bad_at"]
    if "stop_at" in ramp and "bad_at" not in ramp:
        assert memory.status == "interrupted" and memory.time[-1] == pytest.approx(ramp["stop_at"] - 0.01)


def test_the_streaming_buffer_stays_bounded_in_rows(tmp_path):
    """However long the run, the recorder hands the master the same few rows to fill."""
    seen = []

    class Watch(StreamRecorder):
        def flush(self, rows):
            seen.append((self._data.shape[0], rows))
            return super().flush(rows)

    recorder = Watch(tmp_path / "results.csv", chunk_rows=64)
    with System([Ramp("r")], [], 0.0, 50.0, 0.01) as s:
        result = s.run(recorder=recorder)
    assert result.rows == 5001
    assert len(seen) == 5001 // 64 and all(size == 64 for size, _ in seen)
    assert [rows for _, rows in seen] == [64 * (i + 1) for i in range(len(seen))]
    assert np.array_equal(result.column("r.z"), -result.time)
    memory = Recorder()
    buffers = memory.start(["a"], 5001)
    assert buffers[0].shape == (5001, 1), "the in-memory recorder holds the whole run"


def test_a_run_that_does_not_stream_writes_only_after_the_last_step(tmp_path, fmu_paths, monkeypatch):
    """``stream=False`` (the real-time HIL runs): no chunk is written while the loop runs, same file."""
    config = _config("impedance_wall.toml", 10.0)          # 10 001 rows: more than one chunk
    flushes = []
    original = StreamRecorder.flush

    def watch(self, rows):
        flushes.append((rows, self.capacity))
        return original(self, rows)

    monkeypatch.setattr(StreamRecorder, "flush", watch)
    run_scenario(config, tmp_path / "stream", plots=False)
    streamed = list(flushes)
    flushes.clear()
    run_scenario(config, tmp_path / "held", plots=False, stream=False)
    assert len(streamed) >= 1 and streamed[0][0] < streamed[0][1]     # chunks went out during the run
    assert all(rows == capacity for rows, capacity in flushes)          # only the full record, at the end
    assert (tmp_path / "held" / "results.csv").read_bytes() == (tmp_path / "stream" / "results.csv").read_bytes()


def test_decimation_keeps_each_buckets_first_last_min_and_max():
    rng = np.random.default_rng(7)
    n, buckets = 100_003, 97
    time = np.arange(n) * 1e-3
    data = np.column_stack([np.cumsum(rng.normal(size=n)), rng.normal(size=n), np.sin(time * 40)])
    data[500:900, 1] = np.nan
    record = MemoryRecord(["a", "b", "c"], time, data)
    small = decimate(record, buckets)
    assert small.rows < n / 50
    size = -(-n // buckets)
    kept = np.searchsorted(time, small.time)
    assert np.array_equal(time[kept], small.time) and np.array_equal(data[kept], small.data, equal_nan=True)
    for lo in range(0, n, size):
        hi = min(lo + size, n)
        inside = (kept >= lo) & (kept < hi)
        assert kept[inside][0] == lo and kept[inside][-1] == hi - 1
        for c in range(3):
            full, mine = data[lo:hi, c], small.data[inside, c]
            if np.isfinite(full).any():
                assert np.nanmin(mine) == np.nanmin(full) and np.nanmax(mine) == np.nanmax(full)
            assert np.isnan(mine).any() == np.isnan(full).any(), "a gap stays a gap"
    short = MemoryRecord(["a"], time[:300], data[:300, :1])
    assert decimate(short, buckets) is short


_IMPORT_CHECK = """
import sys
from hfcosim.cli import main
code = main(["run", sys.argv[1], "-o", sys.argv[2], "-q"] + sys.argv[3:])
heavy = sorted({m.split(".")[0] for m in sys.modules} & {"matplotlib", "dask", "distributed", "can", "cantools"})
print(f"{code}|{','.join(heavy)}")
"""


@pytest.mark.parametrize("plots", [False, True])
def test_run_without_plots_imports_no_matplotlib_dask_or_can(tmp_path, fmu_paths, plots):
    config = tmp_path / "short.toml"
    config.write_text((ROOT / "configs" / "impedance_wall.toml").read_text().replace("stop_time = 5.0",
                                                                                      "stop_time = 0.2"))
    args = [sys.executable, "-c", _IMPORT_CHECK, str(config), str(tmp_path / "run")] + ([] if plots else ["--no-plots"])
    out = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    code, heavy = out.stdout.strip().splitlines()[-1].split("|")
    assert code == "0"
    assert heavy == ("matplotlib" if plots else ""), "only the plots load matplotlib; nothing loads dask or CAN"


def _pixels(time, values):
    """The line of ``values`` against ``time`` drawn as the signal plots draw it (RGB array)."""
    from hfcosim.plotting import pyplot
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 2.2))
    ax.plot(time, values, lw=1)
    ax.set_xlim(time[0], time[-1])
    ax.set_ylim(-3.5, 3.5)
    ax.set_axis_off()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
    plt.close(fig)
    return image


def test_a_decimated_line_draws_the_same_pixels():
    """Drawn at the plots' size, the decimated rows of a noisy 200,000-row signal differ from
    every row in a small fraction of the pixels the line covers; keeping every k-th row
    (the same number of rows) misses the envelope and differs in many more."""
    rng = np.random.default_rng(3)
    n = 200_000
    time = np.arange(n) * 1e-3
    values = np.sin(time / 7) * 2 + rng.normal(scale=0.3, size=n) + (np.abs(time - 120) < 0.05) * 1.2
    record = MemoryRecord(["s"], time, values[:, None])
    small = decimate(record, 2048)
    stride = np.arange(0, n, -(-n // small.rows))
    full = _pixels(time, values)
    ink = (np.abs(full - 255).sum(axis=2) > 60).sum()

    def differing(t, v):
        return (np.abs(_pixels(t, v) - full).sum(axis=2) > 60).sum() / ink

    ours, naive = differing(small.time, small.column(0)), differing(time[stride], values[stride])
    assert small.rows < n / 20
    assert ours < 0.02, ours
    assert naive > 5 * ours, (naive, ours)


def test_a_folder_the_results_cannot_be_written_to_fails_in_one_line(tmp_path, fmu_paths):
    config = _config("impedance_wall.toml", 0.2)
    out = tmp_path / "run"
    out.mkdir()
    (out / ".results.f64").mkdir()      # the spill file's name is taken by a folder
    from hfcosim.errors import SimulationError
    with pytest.raises(SimulationError, match="cannot write the run's results"):
        run_scenario(config, out, plots=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and "cannot write" in metrics["error"]
    assert not (out / ".results.csv.tmp").exists()


@pytest.mark.parametrize("at_chunk", [3, "last"])
def test_a_signal_while_a_chunk_is_written_waits_for_the_whole_chunk(tmp_path, at_chunk):
    """Ctrl-C arriving inside a chunk's write (mid-run, or the last chunk after the loop)
    is held until the chunk is out: the run says interrupted and results.csv holds every
    row it counts, each once."""
    import os
    import signal

    class Writer:
        def __init__(self, f):
            self.f, self.chunks = f, 0

        def write(self, text):
            if text.startswith("time,"):
                return self.f.write(text)
            self.chunks += 1
            if self.chunks == at_chunk or (at_chunk == "last" and text.count("\n") < 8):
                os.kill(os.getpid(), signal.SIGINT)
            return self.f.write(text)

        def close(self):
            self.f.close()

    class Signalled(StreamRecorder):
        def _buffers(self):
            out = super()._buffers()
            self._csv = Writer(self._csv)
            return out

    with _system() as s:
        memory = s.run()
    recorder = Signalled(tmp_path / "results.csv", chunk_rows=8)
    with _system() as s:
        streamed = s.run(recorder=recorder)
    recorder.commit()
    assert streamed.status == "interrupted"
    rows = (tmp_path / "results.csv").read_bytes()
    assert rows.count(b"\n") - 1 == streamed.rows == (24 if at_chunk == 3 else memory.rows)
    assert _savetxt(memory).startswith(rows)
