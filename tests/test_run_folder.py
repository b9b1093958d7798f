"""A run folder never claims to be running once the process is done with it."""

import json

import pytest

from conftest import ROOT
from hfcosim.cosim.builder import load_config
from hfcosim.errors import ConfigError
from hfcosim.experiments.run import run_scenario


def _renamed_ctrl(tmp_path):
    text = (ROOT / "configs" / "impedance_wall.toml").read_text()
    text = text.replace("[components.ctrl]", "[components.controller]")
    text = text.replace("-> ctrl.", "-> controller.").replace('"ctrl.', '"controller.')
    path = tmp_path / "renamed.toml"
    path.write_text(text)
    return path


def test_kind_roles_are_checked_before_the_run(tmp_path, fmu_paths):
    config = load_config(_renamed_ctrl(tmp_path))
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match="ctrl"):
        run_scenario(config, out, plots=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed"
    assert metrics["failed_before_start"]
    assert "ctrl" in metrics["error"]
    assert not (out / "results.csv").exists(), "no simulated time is spent on a config the kind rejects"


def test_a_build_failure_is_recorded(tmp_path, fmu_paths):
    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    config["wiring"]["connections"].append("arm.q1 -> nobody.u")
    out = tmp_path / "run"
    with pytest.raises(Exception, match="nobody"):
        run_scenario(config, out, plots=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and metrics["failed_before_start"]
    assert "nobody" in metrics["error"]


def test_a_failing_kind_metric_is_recorded(tmp_path, fmu_paths, monkeypatch):
    from hfcosim.experiments.kinds import impedance_wall

    def broken(config, system, result):
        raise ValueError("no steady state")

    monkeypatch.setattr(impedance_wall, "metrics", broken)
    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    config["scenario"]["stop_time"] = 0.05
    out = tmp_path / "run"
    with pytest.raises(ValueError):
        run_scenario(config, out, plots=False)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and "no steady state" in metrics["error"]
    assert metrics["steps"] == 50, "the run's own figures are kept beside the reason"
    assert (out / "results.csv").exists()
