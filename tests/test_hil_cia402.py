"""The PRIC rehearsal with CiA 402 joint drives (configs/hil/pric_case4_cia402.toml), short.

The host configures both drives by SDO and NMT before cycle 0 (in the CAN log, before the
first SYNC), the classical layout carries two TPDOs per drive and cycle, and the
quantisation bound is derived from the profile (half an encoder count)."""

from __future__ import annotations

import json
import math

import can
import pytest

from conftest import ROOT
from hfcosim.hil import load_hil_config, run_hil
from hfcosim.hil.effort import quantisation_bounds

CONFIG = ROOT / "configs" / "hil" / "pric_case4_cia402.toml"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pric_cia402")
    outcome = run_hil(CONFIG, mode="lockstep", outdir=out, plots=False, stop_time=0.3)
    assert outcome.status == "complete", outcome.error
    return out


def test_drives_are_configured_by_sdo_before_the_first_sync(short_run):
    frames = list(can.ASCReader(str(short_run / "can.asc")))
    first_sync = next(i for i, f in enumerate(frames) if f.arbitration_id == 0x080 and not f.dlc)
    before = frames[:first_sync]
    for node in (1, 2):
        requests = [f for f in before if f.arbitration_id == 0x600 + node]
        answers = [f for f in before if f.arbitration_id == 0x580 + node]
        assert len(requests) == len(answers) > 20
        assert not [f for f in answers if f.data[0] == 0x80]          # no SDO abort
        # the last controlword written: enable operation (0x2B = expedited 2-byte download of 0x6040)
        cw = [f for f in requests if f.data[0] == 0x2B and bytes(f.data[1:4]) == bytes((0x40, 0x60, 0))]
        assert [int.from_bytes(f.data[4:6], "little") for f in cw] == [0x06, 0x07, 0x0F]
        assert any(f.arbitration_id == 0 and bytes(f.data) == bytes((1, node)) for f in before)
    assert not any(f.arbitration_id in (0x601, 0x602, 0x581, 0x582) for f in frames[first_sync:])


def test_every_logged_frame_decodes_with_the_run_dbc(short_run):
    """cantools decodes the whole log with the run's DBC, the SDO frames of the configure step too;
    the positions are whole encoder counts."""
    import cantools

    db = cantools.database.load_file(str(short_run / "can.dbc"))
    n_sdo = n_pos = 0
    for frame in can.ASCReader(str(short_run / "can.asc")):
        decoded = db.decode_message(frame.arbitration_id, frame.data)
        name = db.get_message_by_frame_id(frame.arbitration_id).name
        if name.endswith("SDO_Response"):
            n_sdo += 1
        if name.endswith("CiA402_TxPDO1"):
            assert isinstance(decoded["PositionActual"], int)
            n_pos += 1
    assert n_sdo == 2 * 44 and n_pos == 2 * 301


def test_two_tpdos_per_drive_and_cycle_and_no_drive_state_event(short_run):
    m = json.loads((short_run / "metrics.json").read_text())
    frames = list(can.ASCReader(str(short_run / "can.asc")))
    n = m["hil_cycles"]
    for node in (1, 2):
        assert sum(f.arbitration_id == 0x180 + node for f in frames) == n
        assert sum(f.arbitration_id == 0x280 + node for f in frames) == n
    assert m["faults_detected_events"] == 0 and not m["safe_state_entered"]
    # the log holds every frame counted, the configure step's included
    assert sum(not f.is_rx for f in frames) == m["frames_sent"]
    assert sum(f.is_rx for f in frames) == m["frames_received"]


def test_quantisation_bound_is_half_an_encoder_count():
    bounds = quantisation_bounds(load_hil_config(CONFIG))
    assert bounds["joint1.position"] == pytest.approx(math.pi / 2**17, rel=1e-12)
    assert bounds["joint2.velocity"] == pytest.approx(math.pi / 2**17, rel=1e-12)
    assert bounds["ft.force_x"] == pytest.approx(0.01)      # the coarse F/T: 50 counts/N


def test_emulate_and_control_configure_the_drives_across_processes(tmp_path, monkeypatch):
    """`hfcosim emulate` / `hfcosim control` over the remote bridge: the host's configure step runs
    against drives in another process (canopen answered through a Notifier), then the run completes."""
    import os
    import socket
    import subprocess
    import sys
    import time

    pytest.importorskip("can_remote", reason="python-can-remote is not installed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ, HAL_BRIDGE_TOKEN="rehearsal-token-0123456789")
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    server = subprocess.Popen([sys.executable, "-m", "hal.bridge", "--interface=virtual", "--channel=0",
                               "--port", str(port)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    common = ["--interface", "remote", "--channel", f"ws://127.0.0.1:{port}/", "--stop-time", "0.2",
              "--no-plots", "-q"]
    emu = None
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
        emu = subprocess.Popen([sys.executable, "-m", "hfcosim.hil", "emulate", str(CONFIG), "-o",
                                str(tmp_path / "emulate"), *common], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
        ctl = subprocess.run([sys.executable, "-m", "hfcosim.hil", "control", str(CONFIG), "-o",
                              str(tmp_path / "control"), *common], env=env, capture_output=True, text=True,
                             timeout=180)
        out, err = emu.communicate(timeout=60)
    finally:
        if emu is not None and emu.poll() is None:
            emu.kill()
            emu.wait()
        server.terminate()
        server.wait(timeout=10)
    assert ctl.returncode == 0, ctl.stdout + ctl.stderr
    assert emu.returncode == 0, out + err
    mc = json.loads((tmp_path / "control" / "metrics.json").read_text())
    assert mc["status"] == "complete" and not mc["safe_state_entered"]
    frames = list(can.ASCReader(str(tmp_path / "control" / "can.asc")))
    for node in (1, 2):
        answers = [f for f in frames if f.arbitration_id == 0x580 + node]
        assert answers and not [f for f in answers if f.data[0] == 0x80]
