"""Two-process HIL runs (hfcosim emulate + hfcosim control) over a shared bus.

Over ``remote`` (python-can-remote on localhost, a virtual bus in the server) the split
lockstep run must reproduce the one-process lockstep run exactly: the controller side's
columns and the plant side's columns equal the in-process run's (CSV precision), fault
detection included (the config injects a frame drop at cycle 200 and a delay at 400).
The socketcan variant runs where the kernel offers vcan0 and skips with the reason
elsewhere.
"""

import csv
import socket
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "hil" / "pric_case4_faults.toml"
STOP = "0.45"


def _table(folder):
    with open(Path(folder) / "results.csv") as f:
        header = next(csv.reader(f))
    return header, np.loadtxt(Path(folder) / "results.csv", delimiter=",", skiprows=1, ndmin=2)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _hil(*args, env=None):
    return [sys.executable, "-m", "hfcosim.hil", *args]


def _env():
    import os
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    from hfcosim.hil import run_hil
    out = tmp_path_factory.mktemp("inproc")
    outcome = run_hil(CONFIG, outdir=out, plots=False, stop_time=float(STOP))
    assert outcome.status == "complete"
    return out


def _split_run(tmp_path, interface, channel):
    env = _env()
    emu_dir, ctl_dir = tmp_path / "emulate", tmp_path / "control"
    common = ["--interface", interface, "--channel", channel, "--stop-time", STOP, "--no-plots", "-q"]
    emu = subprocess.Popen(_hil("emulate", str(CONFIG), "-o", str(emu_dir), *common), env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ctl = subprocess.run(_hil("control", str(CONFIG), "-o", str(ctl_dir), *common), env=env,
                             capture_output=True, text=True, timeout=120)
        out, err = emu.communicate(timeout=60)
    finally:
        if emu.poll() is None:
            emu.kill()
            emu.wait()
    assert ctl.returncode == 0, ctl.stdout + ctl.stderr
    assert emu.returncode == 0, out + err
    return emu_dir, ctl_dir


def _check_same_as_in_process(in_process, emu_dir, ctl_dir):
    import json
    hi, di = _table(in_process)
    sides = {}
    for name, folder in (("emulate", emu_dir), ("control", ctl_dir)):
        h, d = _table(folder)
        assert d.shape[0] == di.shape[0], name
        sides[name] = set(h[1:])
        for j, col in enumerate(h[1:], 1):
            ref = di[:, hi.index(col)]
            assert np.allclose(d[:, j], ref, rtol=1e-9, atol=1e-12), (name, col)
    # the controller side records the controller, the plant side the plant; the
    # energy monitor (reads both) cannot run in either
    assert {c.split(".")[0] for c in sides["control"]} == {"ctrl"}
    assert {c.split(".")[0] for c in sides["emulate"]} == {"arm", "wall"}
    mc = json.loads((ctl_dir / "metrics.json").read_text())
    me = json.loads((emu_dir / "metrics.json").read_text())
    assert mc["hil_left_out"] == ["energy"]
    assert mc["status"] == me["status"] == "complete"
    # every frame the emulators sent reached the host; the host's last frames (deactivate)
    # come after the emulate side's last cycle
    assert mc["frames_received"] == me["frames_sent"]
    for m, folder in ((mc, ctl_dir), (me, emu_dir)):   # each side logs every frame it sent and received
        frames = list(can.ASCReader(str(folder / "can.asc")))
        assert sum(not f.is_rx for f in frames) == m["frames_sent"]
        assert sum(f.is_rx for f in frames) == m["frames_received"]
    rows = {r["kind"]: r for r in mc["faults"] if r["injected"]}
    assert set(rows) == {"drop", "delay"}
    for r in rows.values():
        assert r["detected"] and r["detected_within_bound"] and r["safe_state_at_detection"], r
    mi = json.loads((in_process / "metrics.json").read_text())
    ri = {r["kind"]: r for r in mi["faults"] if r["injected"]}
    assert {k: r["detected_cycle"] for k, r in rows.items()} == {k: r["detected_cycle"] for k, r in ri.items()}
    assert {r["kind"] for r in me["faults"] if r["injected"]} == {"drop", "delay"}


def test_emulate_and_control_over_remote_reproduce_the_in_process_run(in_process, tmp_path, monkeypatch):
    pytest.importorskip("can_remote", reason="python-can-remote is not installed")
    port = _free_port()
    monkeypatch.setenv("HAL_BRIDGE_TOKEN", "rehearsal-token-0123456789")  # the bridge and both sides
    server = subprocess.Popen([sys.executable, "-m", "hal.bridge", "--interface=virtual", "--channel=0",
                               "--port", str(port)], env=_env(),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 15
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                if time.monotonic() > deadline or server.poll() is not None:
                    pytest.fail("the bridge did not start")
                time.sleep(0.1)
        emu_dir, ctl_dir = _split_run(tmp_path, "remote", f"ws://127.0.0.1:{port}/")
    finally:
        server.terminate()
        server.wait(timeout=10)
    _check_same_as_in_process(in_process, emu_dir, ctl_dir)


def test_emulate_and_control_over_socketcan(in_process, tmp_path):
    from hal.bus import vcan_available
    ok, reason = vcan_available("vcan0")
    if not ok:
        pytest.skip(f"socketcan: {reason}")
    emu_dir, ctl_dir = _split_run(tmp_path, "socketcan", "vcan0")
    _check_same_as_in_process(in_process, emu_dir, ctl_dir)


def test_two_processes_refuse_the_in_process_virtual_bus(tmp_path):
    from hfcosim.hil import HILConfigError, run_emulate
    with pytest.raises(HILConfigError) as info:
        run_emulate(CONFIG, outdir=tmp_path, plots=False, stop_time=0.01)
    assert "hal.bus.interface" in str(info.value) and "remote" in str(info.value)
