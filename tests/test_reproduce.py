"""The reproduction report: verdicts, failed claims shown as failed, the whole report
written, parameters marked as chosen, non-zero exit on a failed claim."""

import json
import re

import pytest

from hfcosim.experiments import reproduce as rep
from hfcosim.cli import main

from conftest import ROOT


@pytest.fixture
def config_dir(tmp_path):
    folder = tmp_path / "configs"
    folder.mkdir()
    text = (ROOT / "configs" / "impedance_wall.toml").read_text()
    text = text.replace('stop_time = 5.0', 'stop_time = 3.0')
    text, n = re.subn(r'chosen = \[\n(?:.*\n)*?\]\n', 'chosen = ["components.wall.parameters"]\n', text)
    assert n == 1
    (folder / "impedance_wall.toml").write_text(text)
    return folder


def claims(passing):
    holds = rep.CLAIMS[0]
    fails = rep.Claim("Foundation", "a claim that cannot hold", "never",
                      ("impedance_wall",), lambda m: ("force is finite", False),
                      "impedance_wall/contact_force.png")
    missing = rep.Claim("Chapter 9", "needs a scenario that does not exist", "n/a",
                        ("ch9/none",), lambda m: ("", True), "ch9/none/x.png")
    return [holds] if passing else [holds, fails, missing]


def test_report_lists_verdicts_figures_and_chosen_parameters(tmp_path, config_dir, monkeypatch,
                                                            fmu_paths):
    monkeypatch.setattr(rep, "CLAIMS", claims(passing=False))
    out = tmp_path / "report"
    summary = rep.reproduce(out, jobs=1, progress=None, configs=config_dir)
    verdicts = [c["passed"] for c in summary["claims"]]
    assert verdicts == [True, False, False] and summary["passed"] is False
    assert "not run" in summary["claims"][2]["measured"]
    md = (out / "report.md").read_text()
    assert "| claim | thesis | measured | verdict |" in md
    assert md.count("**FAILED**") == 2 and "holds" in md
    assert "![impedance_wall/contact_force.png](runs/impedance_wall/contact_force.png)" in md
    assert "| `components.wall.parameters.ke` | 375 | **chosen** |" in md
    assert "| `components.ctrl.Dd` | [20, 20] |  |" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 1  # figures embedded, self-contained
    assert "figure ch9/none/x.png was not produced" in page
    saved = json.loads((out / "claims.json").read_text())
    assert [c["passed"] for c in saved["claims"]] == verdicts


def test_cli_exits_nonzero_on_a_failed_claim_and_zero_when_all_hold(tmp_path, config_dir,
                                                                   monkeypatch, fmu_paths):
    monkeypatch.setattr(rep, "config_root", lambda: config_dir)
    monkeypatch.setattr(rep, "CLAIMS", claims(passing=False))
    assert main(["reproduce", "-o", str(tmp_path / "a"), "--jobs", "1"]) == 1
    assert (tmp_path / "a" / "report.html").exists()
    monkeypatch.setattr(rep, "CLAIMS", claims(passing=True))
    assert main(["reproduce", "-o", str(tmp_path / "b"), "--jobs", "1"]) == 0
