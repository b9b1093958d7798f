"""The README's two commands: CI runs the test one; the main job runs from a clean clone."""

import json
import re

from conftest import ROOT, readme_commands


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one_and_the_linter():
    commands = readme_commands()
    assert len(commands) == 2, commands
    main, tests = commands
    assert "hfcosim reproduce" in main and "pytest" in tests
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith("#") and not line.startswith(("set ", "cd "))]
    assert ci[0] == tests, "CI runs the README's test command first"
    assert ci[1:] == [".venv/bin/ruff check ."], "and then only the linter"


def test_main_job_runs_from_a_clean_clone(main_job):
    """The README's main-job command, run in a clean clone of HEAD (committed work only)."""
    res, out = main_job.result, main_job.out
    claims = json.loads((out / "claims.json").read_text())
    # every verdict equals its expectation: the main job succeeds
    assert res.returncode == 0, res.stderr[-4000:]
    assert claims["as_expected"] and all(c["as_expected"] for c in claims["claims"])
    assert len(claims["claims"]) >= 25
    assert {c["verdict"] for c in claims["claims"]} == {
        "reproduced", "reproduced under chosen conditions", "thesis imprecise", "method gap",
        "not reproduced"}
    assert all(isinstance(c["value"], float) and c["figure_exists"] for c in claims["claims"])
    # the case (2) study finds passivity lost on at least one path
    case2 = next(c for c in claims["claims"] if c["id"] == "4.5.2-case2")
    assert case2["numbers"]["fraction_of_paths_losing_passivity"]["value"] > 0
    assert case2["numbers"]["worst_excess"]["value"] > case2["value"] * 0.999
    report = (out / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("| ") and " (bound " in line]
    assert len(rows) == len(claims["claims"])
    html = (out / "report.html").read_text()
    assert "was not produced" not in html
    assert html.count("data:image/png;base64,") == len({c["figure"] for c in claims["claims"]})
    # the command's warnings are one line each, not Python warnings with file paths (the
    # setup's pip output comes before the command's first line)
    own = res.stderr[res.stderr.index("reproduce: "):]
    assert not re.search(r"\.py:\d+: \w*Warning", own)
    assert all(re.fullmatch(r"warning: \S+: \w+: .+", line)
               for line in own.splitlines() if "Warning" in line)
