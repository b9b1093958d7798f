"""The hfcosim command: help, exit codes, one-line errors, interrupted runs."""

import json
import os
import signal
import subprocess
import sys

import pytest

from conftest import ROOT

ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def hfcosim(*args, **kw):
    return subprocess.run([sys.executable, "-m", "hfcosim", *args], capture_output=True,
                          text=True, env=ENV, cwd=kw.pop("cwd", ROOT), timeout=300, **kw)


@pytest.mark.parametrize("args", [[], ["run"], ["fmus"], ["fmus", "build"], ["fmus", "list"],
                                  ["fmus", "validate"]])
def test_every_command_has_help(args):
    res = hfcosim(*args, "--help")
    assert res.returncode == 0
    assert res.stdout.startswith("usage: hfcosim")


def test_fmus_list_names_the_models():
    res = hfcosim("fmus", "list")
    assert res.returncode == 0
    assert {"TwoLinkArm", "Wall"} <= set(res.stdout.split())


def test_fmus_validate_reports_every_model_valid(fmu_paths):
    res = hfcosim("fmus", "validate")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "TwoLinkArm: valid" in res.stdout and "Wall: valid" in res.stdout


def test_bad_config_is_one_line_exit_2_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "configs" / "impedance_wall.toml").read_text()
                   .replace("step = 1e-3", "step = -1e-3"))
    res = hfcosim("run", str(bad), "-o", str(tmp_path / "out"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"hfcosim: error: {bad}: scenario.step:")
    assert "Traceback" not in res.stderr


def test_missing_config_and_unknown_fmu_model(tmp_path):
    res = hfcosim("run", str(tmp_path / "none.toml"))
    assert res.returncode == 2 and "config file not found" in res.stderr
    res = hfcosim("fmus", "build", "NoSuchModel")
    assert res.returncode == 2 and "NoSuchModel" in res.stderr and "Traceback" not in res.stderr


def test_unknown_argument_exits_2():
    assert hfcosim("run", "--frobnicate").returncode == 2


def test_run_writes_run_folder_with_default_name(tmp_path, fmu_paths):
    config = tmp_path / "short.toml"
    config.write_text((ROOT / "configs" / "impedance_wall.toml").read_text()
                      .replace("stop_time = 5.0", "stop_time = 0.2"))
    res = hfcosim("run", str(config), "--no-plots", "-q", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    folders = list((tmp_path / "runs").glob("impedance_wall-*"))
    assert len(folders) == 1
    metrics = json.loads((folders[0] / "metrics.json").read_text())
    assert metrics["status"] == "complete" and metrics["steps"] == 200
    header = (folders[0] / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "arm.q1" in header and "ctrl.tau1" in header


def test_ctrl_c_leaves_partial_results(tmp_path, fmu_paths):
    # long enough that no machine finishes it before the interrupt (10^9 steps), and Ctrl-C
    # only once the first progress line shows the loop stepping: no sleep to guess with
    stop = 1.0e6
    config = tmp_path / "long.toml"
    config.write_text((ROOT / "configs" / "impedance_wall.toml").read_text()
                      .replace("stop_time = 5.0", f"stop_time = {stop}")
                      .replace("output_interval = 1e-3", "output_interval = 1e-1"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "hfcosim", "run", str(config), "-o", str(out),
                             "--no-plots"], env=ENV, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stderr.readline()
        assert "%" in first and "t = " in first, first
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, first + err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["partial"] is True
    rows = (out / "results.csv").read_text().strip().splitlines()
    assert len(rows) > 10  # what was recorded before Ctrl-C is kept
    last_t = float(rows[-1].split(",")[0])
    # every row up to the progress line's time is kept (rows every 0.1 s, so the last may be
    # up to one interval before it)
    assert float(first.split("t = ")[1].split()[0]) - 0.1 - 1e-9 <= last_t < stop
    assert metrics["steps"] >= int(round(last_t / 1e-3))
