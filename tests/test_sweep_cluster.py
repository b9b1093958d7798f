"""The distributed engine for real: `dask scheduler` and two `dask worker` processes on 127.0.0.1,
one worker killed mid-sweep; its points rerun on the other, none lost or duplicated."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

DASK = Path(sys.executable).with_name("dask")
pytestmark = pytest.mark.skipif(not DASK.exists(), reason="the dask command is not installed")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "default"}


def _sweep(tmp_path):
    shutil.copy(ROOT / "configs" / "impedance_wall.toml", tmp_path / "base.toml")
    path = tmp_path / "sweep.toml"
    path.write_text('[sweep]\nname = "cluster"\nbase = "base.toml"\nmode = "grid"\npoint_plots = false\n'
                    '[sweep.parameters]\n"components.wall.parameters.ke" = [100.0, 200.0, 375.0, 1000.0, 2000.0, '
                    '3000.0]\n')
    return path


def _wait_port(port, proc, limit=60):
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            assert proc.poll() is None, "the scheduler ended"
            time.sleep(0.1)
    pytest.fail("the scheduler did not start")


def test_a_killed_worker_loses_no_point(tmp_path, fmu_paths):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        _wait_port(port, procs[0])
        workers = [subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                     "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}"], env=_env(),
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
                   for i in range(2)]
        procs += workers
        out = tmp_path / "out"
        sweep = subprocess.Popen([sys.executable, "-m", "hfcosim", "sweep", str(_sweep(tmp_path)), "-o", str(out),
                                  "--scheduler", address, "-q"], env=_env(), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True)
        # kill one worker (its whole process group: the nanny and its child) while it runs a point
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not list((out / "points").glob("*/metrics.json")):
            assert sweep.poll() is None, sweep.communicate()
            time.sleep(0.02)
        os.killpg(workers[0].pid, signal.SIGKILL)
        stdout, stderr = sweep.communicate(timeout=240)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert sweep.returncode == 0, stderr
    assert "Traceback" not in stderr and "Warning" not in stderr.replace("plain TCP", ""), stderr
    assert "plain TCP" in stderr  # said once, on the command's own line
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["points"] == 6 and summary["failed"] == 0
    rows = (out / "results.csv").read_text().strip().splitlines()[1:]
    assert len(rows) == 6  # none lost, none twice
    for point in (out / "points").iterdir():
        metrics = json.loads((point / "metrics.json").read_text())
        assert metrics["status"] == "complete"
        data = (point / "results.csv").read_bytes()
        assert data.count(b"\n") - 1 == metrics["recorded_rows"]


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    port = _free_port()
    run = subprocess.run([sys.executable, "-m", "hfcosim", "sweep", str(_sweep(tmp_path)), "-o", str(tmp_path / "o"),
                          "--scheduler", f"tcp://127.0.0.1:{port}", "-q"], env=_env(), capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.startswith("hfcosim: error")]
    assert len(lines) == 1 and "--scheduler" in lines[0] and "Traceback" not in run.stderr, run.stderr


def test_a_tls_scheduler_needs_certificates(tmp_path):
    run = subprocess.run([sys.executable, "-m", "hfcosim", "sweep", str(_sweep(tmp_path)), "-o", str(tmp_path / "o"),
                          "--scheduler", "tls://127.0.0.1:1", "-q"], env=_env(), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and "--tls-ca-file" in run.stderr and "Traceback" not in run.stderr, run.stderr
