"""Kills and interrupts: real signals to a child `hfcosim run`, folder locks, complete result files.

Each case checks what must survive: exit status 130, metrics.json saying "interrupted",
results.csv complete (every row metrics.json counts, a full last line), and no unzipped
FMU copy left in the child's temp folder.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT
from hfcosim.cosim.interrupts import LOCK_NAME, RunLock, Terminated, deferred_interrupts
from hfcosim.errors import ConfigError


def _long_config(tmp_path, stop_time):
    text = (ROOT / "configs" / "impedance_wall.toml").read_text()
    text = text.replace("stop_time = 5.0", f"stop_time = {stop_time}")
    path = tmp_path / "long.toml"
    path.write_text(text)
    return path


def _start(tmp_path, config, out):
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "hfcosim", "run", str(config), "-o", str(out), "-q",
                             "--no-plots"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, tmp


def _wait_for(predicate, proc, limit=120.0):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.002)
    return False


def _status(out):
    try:
        return json.loads((out / "metrics.json").read_text()).get("status")
    except (OSError, ValueError):
        return None


def _assert_survived(proc, out, tmp):
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["partial"]
    data = (out / "results.csv").read_bytes()
    assert data.startswith(b"time,") and data.endswith(b"\n")
    assert data.count(b"\n") - 1 == metrics["recorded_rows"] > 0
    assert not [p for p in tmp.iterdir() if p.name.startswith("hfcosim-")], "unzipped FMU copies left"
    assert not (out / LOCK_NAME).exists()
    return metrics


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_signal_during_the_loop_keeps_the_data(tmp_path, fmu_paths, signum):
    out = tmp_path / "run"
    proc, tmp = _start(tmp_path, _long_config(tmp_path, 3000.0), out)
    assert _wait_for(lambda: _status(out) == "running", proc), proc.communicate()[1]
    time.sleep(0.3)
    proc.send_signal(signum)
    metrics = _assert_survived(proc, out, tmp)
    assert metrics["steps"] > 0


def test_signal_while_results_are_streamed_leaves_a_complete_file(tmp_path, fmu_paths):
    """The rows go to results.csv in chunks while the run goes; a signal once several
    chunks are out (one may be being written) leaves every counted row, each once, whole."""
    out = tmp_path / "run"
    proc, tmp = _start(tmp_path, _long_config(tmp_path, 3000.0), out)
    partial = out / ".results.csv.tmp"
    assert _wait_for(lambda: partial.exists() and partial.stat().st_size > 500_000, proc), proc.communicate()[1]
    proc.send_signal(signal.SIGTERM)
    metrics = _assert_survived(proc, out, tmp)
    assert metrics["recorded_rows"] > 5_000
    rows = (out / "results.csv").read_text().splitlines()[1:]
    times = [float(r.split(",", 1)[0]) for r in rows]
    assert times == [round(k * 1e-3, 10) for k in range(len(rows))], "each row once, in order"


def test_deferred_interrupts_hold_a_real_signal_until_the_block_ends():
    done = []
    with pytest.raises(Terminated):
        with deferred_interrupts():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
            done.append(True)
    assert done == [True]


def test_a_second_run_into_a_folder_in_use_is_refused(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f"{child.pid}\n")
        with pytest.raises(ConfigError, match=f"in use by process {child.pid}"):
            RunLock(tmp_path).acquire()
    finally:
        child.kill()
        child.wait()
    with RunLock(tmp_path) as lock:  # the lock of an ended process is stale and taken over
        assert lock.path.read_text().strip() == str(os.getpid())
    assert not (tmp_path / LOCK_NAME).exists()


def test_output_naming_a_file_is_one_line(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("x")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-m", "hfcosim", "run", str(ROOT / "configs" / "impedance_wall.toml"),
                          "-o", str(target), "-q", "--no-plots"], env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.count("\n") == 1 and "not a folder" in run.stderr


def test_two_real_runs_into_one_folder_one_refused_one_complete(tmp_path, fmu_paths):
    config = _long_config(tmp_path, 3000.0)
    config.write_text(config.read_text().replace("output_interval = 1e-3", "output_interval = 1e-2"))
    out = tmp_path / "shared"
    first, _ = _start(tmp_path, config, out)
    try:
        assert _wait_for(lambda: _status(out) == "running", first), "the first run did not start"
        second, _ = _start(tmp_path, config, out)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2, err
        assert err.count("\n") == 1 and "Traceback" not in err and str(out) in err
        assert _status(out) == "running", "the refused run touched the first run's folder"
    finally:
        first.send_signal(signal.SIGINT)
    metrics = _assert_survived(first, out, tmp_path / "tmp")
    assert metrics["steps"] > 0


def test_ctrl_c_while_a_command_imports_its_modules_is_one_line(tmp_path, monkeypatch, capsys):
    """A KeyboardInterrupt raised inside an import that the command does is exit 130, no traceback."""
    import builtins

    import hfcosim.cli as cli

    real_import = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if "experiments.run" in name or name == "run":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "hfcosim.experiments.run", raising=False)   # restored afterwards
    monkeypatch.setattr(builtins, "__import__", interrupted)
    status = cli.main(["run", str(ROOT / "configs" / "impedance_wall.toml"), "-o", str(tmp_path / "out"), "-q"])
    monkeypatch.setattr(builtins, "__import__", real_import)
    err = capsys.readouterr().err
    assert status == 130 and err == "hfcosim: interrupted\n"


def test_the_lock_of_a_killed_process_not_yet_reaped_is_stale(tmp_path):
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / LOCK_NAME).write_text(f"{child.pid}\n")
        child.kill()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:       # SIGKILL delivered: the child is a zombie now
            state = open(f"/proc/{child.pid}/stat").read().rsplit(")", 1)[1].split()[0]
            if state == "Z":
                break
            time.sleep(0.01)
        assert state == "Z"
        with RunLock(tmp_path) as lock:          # taken over although the zombie's pid exists
            assert lock.path.read_text().strip() == str(os.getpid())
    finally:
        child.wait()
