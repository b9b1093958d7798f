"""The shipped FMU integrator steps against finer ones, on the claims' figures (scripts/check_integrator_step.py).

The full check (every group, ``docs/fmus.md#choosing-integrator_step``) takes many minutes;
here the cheap groups are checked at the shipped step against one ten times finer, and the
grouping that makes the check sound (every run that shares a claim, HIL rehearsals
through ``scenario``/``extends``) is checked on the shipped configs.
"""

import importlib.util
import math

import pytest

from conftest import ROOT

_spec = importlib.util.spec_from_file_location("check_integrator_step", ROOT / "scripts" / "check_integrator_step.py")
check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check)

TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def groups():
    source = check.config_root()
    stepped = check.stepped_configs(source)
    out = check.groups(source, stepped)
    for g in out:
        g["shipped"] = {c: stepped[c] for c in g["configs"]}
    return {g["name"]: g for g in out}


def test_groups_hold_every_run_that_shares_a_claim(groups):
    case2 = groups["ch4/case2_pic_errors"]
    # the rms-ratio claim reads cases 2-4; the HIL rehearsals drive case 4 (pric_case4_faults via extends)
    assert {"ch4/case3_rpic_errors", "ch4/case4_pric_errors"} <= set(case2["configs"])
    assert {"hil/pric_case4", "hil/pric_case4_faults", "hil/pric_case4_encoder"} <= set(case2["runs"])
    assert "studies/case2_paths/dir000" in case2["runs"]
    assert "hil/cable_gamma1_fd" in groups["ch5/gamma1"]["runs"]
    claims = [c for g in groups.values() for c in g["claims"]]
    assert len(claims) == len({c.id for c in claims})  # a claim belongs to one group
    for g in groups.values():
        for c in g["claims"]:
            assert set(c.scenarios) <= set(g["runs"]), (g["name"], c.id)


def test_relative_change_uses_the_scale_of_the_measured_quantity():
    result = {"claims": {"a": {"unit": "%"}, "b": {"unit": "mJ"}, "c": {"unit": "1"}},
              "reference": {"a: value": 2e-9, "b: value": 0.5, "c: value": 3e-8}}
    # 2e-9 % -> 0 %: a change of 2e-11 of the force; 0.5 mJ -> 0.5 + 1e-9 mJ: 2e-9 relative
    worst, which = check.compare(result, {"a: value": 0.0, "b: value": 0.5 + 1e-9, "c: value": 3e-8}, 1e-12)
    assert which == "b: value" and math.isclose(worst, 2e-9, rel_tol=1e-6)
    worst, which = check.compare(result, {"a: value": 0.0, "b: value": 0.5, "c: value": 3e-8 + 6e-15}, 1e-12)
    assert which == "a: value" and math.isclose(worst, 2e-11, rel_tol=1e-6)
    assert check.compare(result, {"a: value": None, "b: value": 0.5, "c: value": 3e-8}, 1e-12)[0] == math.inf


@pytest.mark.parametrize("name", ["impedance_wall", "ch4/rpic_mass18", "ch5/gamma5_rule_b"])
def test_the_shipped_step_changes_no_figure_against_a_finer_one(groups, name):
    group = groups[name]
    # the reference (shipped / 10) and the coarsest candidate, one substep per communication step
    result = check.run_group(group, check.config_root(), 10.0, lambda line: None,
                             judge=lambda result, values: True)
    check.choose(result, TOLERANCE, 1e-12)
    (row,) = result["steps"]
    assert result["shipped_substeps"] == row["substeps"] == 1  # the shipped step is that candidate
    assert result["reference"] and row["passes"], row
