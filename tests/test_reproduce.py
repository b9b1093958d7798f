"""The reproduction report: verdict kinds and their expectations, exit status (plain and
strict), claims.json round trip, each claim's figure, the parameter section, and the
claim table itself (every entry complete and consistent)."""

import json
import re

import pytest

from hfcosim.experiments import claims as cl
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


def _force(m):
    return m["impedance_wall"]["steady_contact_force_N"]


def _claim(cid, measure, expected, figure="impedance_wall/contact_force.png", **kw):
    return cl.Claim(cid, "Test", "0.0", f"statement {cid}", kw.pop("scenarios", ("impedance_wall",)),
                    measure, "N", "<= 100", expected, "reason", "docs/passivity.md", figure,
                    "what to look at", **kw)


def _draw(runs, metrics, path):
    from hfcosim.plotting import plt, save
    fig, ax = plt.subplots()
    ax.axhline(_force(metrics))
    save(fig, path)


def make_claims(passing=True):
    """One claim per verdict kind, each with its expectation; optionally one wrong one."""
    out = [
        _claim("holds", lambda m: cl.Measurement(_force(m), _force(m) < 100), cl.REPRODUCED),
        _claim("chosen", lambda m: cl.Measurement(_force(m), True), cl.CHOSEN,
               conditions=("wall stiffness chosen",)),
        _claim("imprecise", lambda m: cl.Measurement(_force(m), False, corrected=True),
               cl.IMPRECISE, corrected_statement="at most the bound",
               figure="claims/force.png", draw=_draw),
        _claim("gap", lambda m: cl.Measurement(_force(m), False,
                                               counterexample={"t_s": 0.0}), cl.GAP),
        _claim("not", lambda m: cl.Measurement(_force(m), False), cl.NOT_REPRODUCED),
        _claim("absent", lambda m: cl.Measurement(1.0, True), cl.NOT_REPRODUCED,
               scenarios=("ch9/none",), figure="ch9/none/x.png"),
    ]
    if not passing:   # a claim that now holds although it was expected not to: a regression
        out.append(_claim("regression", lambda m: cl.Measurement(_force(m), True),
                          cl.NOT_REPRODUCED))
    return out




@pytest.fixture
def summary(tmp_path, config_dir, fmu_paths):
    out = tmp_path / "report"
    return out, rep.reproduce(out, jobs=1, progress=None, configs=config_dir,
                              claims=make_claims(passing=False))


def test_every_verdict_kind_and_its_expectation(summary):
    _, s = summary
    rows = {r["id"]: r for r in s["claims"]}
    assert {k: r["verdict"] for k, r in rows.items()} == {
        "holds": cl.REPRODUCED, "chosen": cl.CHOSEN, "imprecise": cl.IMPRECISE,
        "gap": cl.GAP, "not": cl.NOT_REPRODUCED, "absent": cl.NOT_REPRODUCED,
        "regression": cl.REPRODUCED}
    assert [k for k, r in rows.items() if not r["as_expected"]] == ["regression"]
    assert rows["absent"]["details"].startswith("not run: ch9/none")
    assert rows["absent"]["value"] is None
    assert rep.exit_status(s) == 1
    s_ok = dict(s, claims=[r for r in s["claims"] if r["id"] != "regression"])
    assert rep.exit_status(s_ok) == 0
    assert rep.exit_status(s_ok, strict=True) == 1          # imprecise, gap, not reproduced
    only = [r for r in s["claims"] if r["id"] in ("holds", "chosen")]
    assert rep.exit_status(dict(s, claims=only), strict=True) == 0


def test_claims_json_round_trips_with_numbers_units_and_bounds(summary):
    out, s = summary
    saved = json.loads((out / "claims.json").read_text())
    assert saved == json.loads(json.dumps({k: v for k, v in s.items() if k != "report"}))
    holds = next(r for r in saved["claims"] if r["id"] == "holds")
    force = json.loads((out / "runs" / "impedance_wall" / "metrics.json").read_text())[
        "steady_contact_force_N"]
    assert isinstance(holds["value"], float) and holds["value"] == force
    assert holds["unit"] == "N" and holds["bound"] == "<= 100"
    assert holds["expected"] == cl.REPRODUCED and holds["verdict"] == cl.REPRODUCED
    p = saved["provenance"]
    assert p["python"].count(".") == 2 and "numpy" in p["packages"] and p["wall_time_s"] > 0
    assert set(saved["verdicts"]) == set(cl.VERDICTS)


def test_each_claim_figure_exists_and_is_the_one_named(summary):
    out, s = summary
    rows = {r["id"]: r for r in s["claims"]}
    assert rows["holds"]["figure_exists"] and rows["imprecise"]["figure_exists"]
    assert (out / "runs" / "claims" / "force.png").stat().st_size > 1000   # drawn by the claim
    assert not rows["absent"]["figure_exists"]
    page = (out / "report.html").read_text()
    # each figure is embedded under its own name, with the claim's caption
    for name in ("impedance_wall/contact_force.png", "claims/force.png"):
        assert re.search(rf"<figure id='{re.escape(name)}'><img src='data:image/png;base64,"
                         rf"[A-Za-z0-9+/=]+'><figcaption><b>{re.escape(name)}</b>: what to look at",
                         page)
    assert "figure ch9/none/x.png was not produced" in page
    md = (out / "report.md").read_text()
    assert "![claims/force.png](runs/claims/force.png)" in md


def test_report_is_readable(summary):
    out, s = summary
    md = (out / "report.md").read_text()
    force = next(r for r in s["claims"] if r["id"] == "holds")["value"]
    # the value in the claim's unit, the bound beside it
    assert f"| {force:.4g} N (bound <= 100 N) | reproduced |" in md
    assert "chosen conditions: wall stiffness chosen" in md
    assert "corrected statement: at most the bound" in md
    assert "**(differs)**" in md and md.count("**(differs)**") == 1
    assert re.search(r"^- hfcosim \S+, commit \S+; Python 3\.\d+\.\d+; numpy ", md, re.M)
    for verdict in cl.VERDICTS:
        assert f"**{verdict}**" in md
    # parameters: physical values with units only, chosen ones marked
    assert "| `components.wall.parameters.ke` | 375 | N/m | **chosen** |" in md
    assert "| `components.ctrl.Dd` | [20, 20] | N s/m | thesis |" in md
    assert "type" not in re.findall(r"\| `[^`]*\.(\w+)` \|", md)
    assert "fmu" not in [c.strip() for line in md.splitlines() if line.startswith("| `")
                         for c in line.split("|")]


def test_progress_lines_and_cli_exit_status(tmp_path, config_dir, monkeypatch, fmu_paths, capsys):
    import io
    buf = io.StringIO()
    rep.reproduce(tmp_path / "p", jobs=1, progress=buf, configs=config_dir,
                  claims=make_claims()[:1])
    lines = buf.getvalue().splitlines()
    assert re.fullmatch(r"\[1/1\] impedance_wall: ok \(\d+\.\d s; about 0 s left\)", lines[1])
    monkeypatch.setattr(rep, "config_root", lambda: config_dir)
    monkeypatch.setattr(cl, "CLAIMS", make_claims(passing=False))
    assert main(["reproduce", "-o", str(tmp_path / "a"), "--jobs", "1"]) == 1
    assert "differs: regression: verdict 'reproduced', expected 'not reproduced'" in \
        capsys.readouterr().err
    assert (tmp_path / "a" / "report.html").exists()
    monkeypatch.setattr(cl, "CLAIMS", make_claims(passing=True))
    assert main(["reproduce", "-o", str(tmp_path / "b"), "--jobs", "1"]) == 0
    assert main(["reproduce", "-o", str(tmp_path / "c"), "--jobs", "1", "--strict"]) == 1


# -- the claim table --------------------------------------------------------------------

def _slug(heading):
    text = heading.strip().lstrip("#").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


@pytest.mark.parametrize("claim", cl.CLAIMS, ids=lambda c: c.id)
def test_every_declared_claim_is_complete_and_consistent(claim):
    assert claim.expected in cl.VERDICTS
    assert claim.reason and claim.caption and claim.unit and claim.bound
    # conditions exactly when the expectation needs them, a correction when imprecise
    assert bool(claim.conditions) == (claim.expected == cl.CHOSEN)
    assert bool(claim.corrected_statement) == (claim.expected == cl.IMPRECISE)
    # the docs link names an existing page and heading
    page, _, anchor = claim.docs.partition("#")
    text = (ROOT / page).read_text()
    if anchor:
        assert anchor in {_slug(line) for line in text.splitlines() if line.startswith("#")}
    # the figure is drawn by the claim, or is a plot of a run the claim reads
    if claim.figure.startswith("claims/"):
        assert claim.draw is not None
    else:
        assert claim.figure.rsplit("/", 1)[0] in claim.scenarios and claim.draw is None
    for s in claim.scenarios:
        assert s in cl.VARIANTS or (ROOT / "configs" / f"{s}.toml").is_file(), s


def test_claim_ids_are_unique_and_every_chapter_is_covered():
    ids = [c.id for c in cl.CLAIMS]
    assert len(ids) == len(set(ids))
    assert {c.chapter for c in cl.CLAIMS} >= {"Chapter 3", "Chapter 4", "Chapter 5", "HIL"}


def test_verdict_rule():
    c = _claim("x", None, cl.REPRODUCED)
    chosen = _claim("y", None, cl.CHOSEN, conditions=("a",))
    assert cl.verdict(c, cl.Measurement(1.0, True)) == cl.REPRODUCED
    assert cl.verdict(chosen, cl.Measurement(1.0, True)) == cl.CHOSEN
    assert cl.verdict(c, cl.Measurement(1.0, False, counterexample={})) == cl.GAP
    assert cl.verdict(c, cl.Measurement(1.0, False, corrected=True)) == cl.IMPRECISE
    assert cl.verdict(c, cl.Measurement(1.0, False, corrected=False)) == cl.NOT_REPRODUCED


def test_a_claim_on_a_non_finite_metric_is_not_reproduced_with_the_reason():
    claim = next(c for c in cl.CLAIMS if c.id == "4.1.3-pvfc-energy")
    row = cl.evaluate(claim, {"ch4/pvfc_circle": {"augmented_energy_drift_rel": float("nan")}})
    assert row["verdict"] == cl.NOT_REPRODUCED and row["value"] is None
    assert "augmented_energy_drift_rel" in row["details"] and "not a finite number" in row["details"]


def test_study_variants_stay_in_the_workspace_and_the_loss_scenario_is_a_study_path():
    from hfcosim.cosim.builder import load_config
    for d in cl.PATH_DIRECTIONS_DEG:
        v = dict(cl.VARIANTS[f"studies/case2_paths/dir{d:03d}"].overrides)
        x, y = v["components.ctrl.centre_end"]
        assert (x * x + y * y) ** 0.5 < 2.0 - 0.05           # reach of the 2 x 1 m arm
    assert len(cl.PATH_DIRECTIONS_DEG) >= 24
    shown = load_config(ROOT / "configs" / "ch4" / "case2_pic_errors_free.toml")
    study = rep._variant_config(ROOT / "configs", cl.VARIANTS["studies/case2_paths/dir300"],
                                "studies/case2_paths/dir300")
    for key in ("wall", "ctrl", "arm", "energy"):
        assert shown["components"][key] == study["components"][key], key
    assert shown["scenario"]["stop_time"] == study["scenario"]["stop_time"]


def test_force_bound_from_the_config():
    from hfcosim.cosim.builder import load_config
    for name in ("pic_exact", "case2_pic_errors"):
        config = load_config(ROOT / "configs" / "ch4" / f"{name}.toml")
        assert cl.force_passivity_bound(config) == pytest.approx(0.968246, abs=1e-6)


def test_passivity_docs_no_longer_claim_a_lighter_model_stays_passive():
    text = (ROOT / "docs" / "passivity.md").read_text()
    assert "E + S stays *below* E0 + S0" not in text
    assert "not as a loss of passivity" not in text
    assert "passivity lost" in text.lower()
