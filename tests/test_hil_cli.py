"""The command-line parts: exit codes, one-line errors, the run folder."""

import argparse
import json
from pathlib import Path

import pytest

from hfcosim.cli import main
from hfcosim.hil.cli import add_parsers

pytestmark = pytest.mark.filterwarnings("ignore::hal.errors.BusLoadWarning")

ROOT = Path(__file__).resolve().parents[1]


def test_add_parsers_adds_the_three_commands():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    add_parsers(sub)
    args = parser.parse_args(["hil", "x.toml", "--mode", "realtime", "--stop-time", "2"])
    assert args.command == "hil" and args.mode == "realtime" and args.stop_time == 2.0
    args = parser.parse_args(["emulate", "x.toml", "--interface", "remote", "--channel", "ws://h:1/"])
    assert (args.interface, args.channel) == ("remote", "ws://h:1/")
    args = parser.parse_args(["control", "x.toml", "--mode", "lockstep", "--no-faults"])
    assert args.no_faults and callable(args.func)


def test_hil_command_writes_the_run_folder(tmp_path, capsys):
    rc = main(["hil", str(ROOT / "configs" / "hil" / "impedance_wall.toml"), "-o", str(tmp_path),
               "--stop-time", "0.5", "--no-plots", "-q", "--log", "run.blf"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "status complete" in out and "frames sent" in out and "latency" in out
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "complete" and m["can_log"] == "run.blf"
    assert (tmp_path / "run.blf").stat().st_size > 0
    import can
    assert len(list(can.BLFReader(str(tmp_path / "run.blf")))) == m["frames_sent"] + m["frames_received"]


def test_bad_config_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "configs" / "hil" / "impedance_wall.toml").read_text()
                   .replace('"../impedance_wall.toml"', f'"{ROOT / "configs" / "impedance_wall.toml"}"')
                   .replace("rate_hz = 1000.0", "rate_hz = 250.0"))
    rc = main(["hil", str(bad), "-o", str(tmp_path / "run"), "-q"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("hfcosim: error: ") and "hal.rate_hz" in err and "Traceback" not in err
