"""Chapter 5 scenarios end to end: the thesis' claims in metrics.json and results.csv."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hfcosim.experiments.claims import CHOSEN, CLAIMS, GAP, VARIANTS, evaluate
from hfcosim.cli import main
from hfcosim.cosim.builder import load_config
from hfcosim.experiments.run import run_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "ch5"
NAMES = ["gamma1", "gamma5_fixed", "gamma5_rule_a", "gamma5_rule_b", "gamma5_rule_c",
         "gamma1_wall", "qp_baseline"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for name in NAMES:
        outdir = tmp_path_factory.mktemp(name)
        outcome = run_scenario(load_config(CONFIGS / f"{name}.toml"), outdir,
                               plots=name in ("gamma5_rule_c", "gamma1_wall"))
        assert outcome.status == "complete", outcome.error
        with open(outdir / "results.csv") as f:
            header = next(csv.reader(f))
        data = np.loadtxt(outdir / "results.csv", delimiter=",", skiprows=1)
        out[name] = {"m": json.loads((outdir / "metrics.json").read_text()),
                     "cols": {h: data[:, i] for i, h in enumerate(header)},
                     "plots": outcome.plots, "dir": outdir}
    return out


def tensions(run):
    return np.column_stack([run["cols"][f"ctrl.T{i}"] for i in range(1, 7)])


def test_results_and_metrics_have_the_documented_names(runs):
    for name, run in runs.items():
        for i in range(1, 7):
            assert f"ctrl.T{i}" in run["cols"], name
        for key in ("max_tension_violation_N", "gamma_infeasible_steps", "gamma_at_t0_interval",
                    "contour_error_final_m", "passivity_margin_J", "passive",
                    "realtime_factor"):
            assert key in run["m"], (name, key)
        assert run["m"]["routing_matches_plant"], name
        T = tensions(run)
        recomputed = max(0.0, float(np.max(np.maximum(T - 5.0, -T))))
        assert run["m"]["recorded_max_tension_violation_N"] == pytest.approx(recomputed)
        assert run["m"]["max_tension_violation_N"] >= recomputed - 1e-8  # csv: 10 digits


def test_gamma1_stays_in_the_limits_and_tracks_the_circle(runs):
    m = runs["gamma1"]["m"]
    assert m["max_tension_violation_N"] == 0.0
    assert m["gamma_infeasible_steps"] == 0 and m["gamma_adapted_steps"] == 0
    assert all(m["gamma_nominal_admissible_at_t0"].values())
    assert m["contour_error_final_m"] < 5e-3
    T = tensions(runs["gamma1"])
    assert T.min() >= 0.0 and T.max() <= 5.0
    # it really started off the circle and converged
    d = np.abs(runs["gamma1"]["cols"]["ctrl.contour_error"])
    assert d[0] > 0.09
    assert m["passive"] and m["passivity_margin_J"] <= m["passivity_tolerance_J"]


def test_gamma5_is_outside_the_admissible_interval_at_t0_and_forcing_it_violates(runs):
    m = runs["gamma5_fixed"]["m"]
    for rule, (lo, hi) in m["gamma_at_t0_interval"].items():
        assert not lo <= 5.0 <= hi, rule
    assert not any(m["gamma_nominal_admissible_at_t0"].values())
    assert m["max_tension_violation_N"] > 0.5
    # the interval over time is recorded: at t = 0 it excludes 5, later it includes it
    cols = runs["gamma5_fixed"]["cols"]
    assert cols["ctrl.gamma_c_hi"][0] < 5.0 and cols["ctrl.gamma_c_hi"][-1] > 5.0
    assert np.all(cols["ctrl.gamma"] == 5.0)


def test_ball_and_box_rules_keep_every_tension_in_the_limits(runs):
    for rule in ("b", "c"):
        m = runs[f"gamma5_rule_{rule}"]["m"]
        assert m["max_tension_violation_N"] == 0.0, rule
        assert m["gamma_infeasible_steps"] == 0, rule
        assert m["gamma_adapted_steps"] > 0, rule
        g = runs[f"gamma5_rule_{rule}"]["cols"]["ctrl.gamma"]
        assert g[0] == pytest.approx(m["gamma_at_t0_interval"][rule][1])  # closest to 5
        assert g[-1] == 5.0  # the nominal gamma once the arm is on the field
        assert m["contour_error_final_m"] < 5e-3
    # the box is larger than the ball: rule c adapts gamma less than rule b
    assert (runs["gamma5_rule_c"]["m"]["gamma_adapted_steps"]
            < runs["gamma5_rule_b"]["m"]["gamma_adapted_steps"])


def test_thesis_range_is_not_sufficient_in_the_run(runs):
    """Rule (a) starts at its upper bound, which lies outside the exact ball interval, and
    the tensions leave the box: (5.3.21) is only a necessary condition."""
    m = runs["gamma5_rule_a"]["m"]
    a, b = m["gamma_at_t0_interval"]["a"], m["gamma_at_t0_interval"]["b"]
    assert a[1] > b[1]
    assert runs["gamma5_rule_a"]["cols"]["ctrl.gamma"][0] == pytest.approx(a[1])
    assert m["max_tension_violation_N"] > 0.0


def test_rule_a_counterexample_state_is_inside_its_interval_and_outside_the_box(runs):
    ce = runs["gamma5_rule_a"]["m"]["first_violation"]
    assert ce["rule"] == "a" and ce["violation_N"] > 0
    lo, hi = ce["rule_interval"]
    assert lo <= ce["gamma"] <= hi and ce["gamma_in_rule_interval"]
    assert ce["gamma"] > ce["box_interval"][1] and not ce["gamma_in_box_interval"]
    # the state is the recorded one at that time
    cols = runs["gamma5_rule_a"]["cols"]
    k = int(np.argmin(np.abs(cols["time"] - ce["t_s"])))
    assert cols["arm.q1"][k] == pytest.approx(ce["q1"])           # csv: 10 digits
    assert cols["ctrl.gamma"][k] == pytest.approx(ce["gamma"], rel=1e-9)
    claim = next(c for c in CLAIMS if c.id == "5.3.3-rule-a")
    row = evaluate(claim, {"ch5/gamma5_rule_a": runs["gamma5_rule_a"]["m"]})
    assert row["verdict"] == row["expected"] == GAP and row["counterexample"] == ce
    # the rules that keep the limits report no violating state
    for rule in ("b", "c"):
        assert "first_violation" not in runs[f"gamma5_rule_{rule}"]["m"]


def test_gamma1_violates_the_limits_with_heavier_links(runs, tmp_path):
    """The gamma = 1 claim holds for the chosen 0.5 kg links only."""
    from hfcosim.experiments.reproduce import _variant_config

    metrics = {"ch5/gamma1": runs["gamma1"]["m"]}
    # the shipped run never adapted gamma, so it is the gamma-held-at-1 run at 0.5 kg
    assert runs["gamma1"]["m"]["gamma_adapted_steps"] == 0
    metrics["studies/gamma1_mass/m0.5kg"] = runs["gamma1"]["m"]
    for mass in ("1", "2"):
        name = f"studies/gamma1_mass/m{mass}kg"
        config = _variant_config(CONFIGS.parent, VARIANTS[name], name)
        assert config["components"]["arm"]["parameters"]["m1"] == float(mass)
        assert config["components"]["ctrl"]["model"]["m2"] == float(mass)  # model = plant
        assert config["components"]["ctrl"]["gamma_rule"] == "fixed"
        metrics[name] = run_scenario(config, tmp_path / mass, plots=False).metrics
    v1 = metrics["studies/gamma1_mass/m1kg"]["max_tension_violation_N"]
    v2 = metrics["studies/gamma1_mass/m2kg"]["max_tension_violation_N"]
    assert 0.0 < v1 < v2 and v2 > 1.0
    claim = next(c for c in CLAIMS if c.id == "5.4-gamma1-tensions")
    row = evaluate(claim, metrics)
    assert row["holds"] and row["verdict"] == row["expected"] == CHOSEN
    assert row["numbers"]["violation_links_2kg"]["value"] == v2


def test_wall_keeps_the_limits_and_the_augmented_energy_below_its_initial_value(runs):
    run = runs["gamma1_wall"]
    m = run["m"]
    assert m["max_tension_violation_N"] == 0.0
    assert m["max_contact_force_N"] > 1.0 and m["energy_to_environment_J"] > 0.0
    K = run["cols"]["energy.augmented_energy"]
    assert K.max() <= K[0] + m["passivity_tolerance_J"]
    assert m["passive"]
    assert K[-1] < K[0] - 0.5 * m["energy_to_environment_J"]  # the wall took energy
    x, y = run["cols"]["arm.x"], run["cols"]["arm.y"]
    assert np.min(x + y) < 1.0  # it touched the wall
    names = {Path(p).name for p in run["plots"]}
    assert {"velocity_field.png", "trajectory.png", "gamma_bounds.png", "tensions.png",
            "energy.png"} <= names


def test_qp_baseline_tracks_within_limits_but_is_not_passive(runs):
    m = runs["qp_baseline"]["m"]
    assert m["max_tension_violation_N"] == 0.0 and m["saturated_steps"] == 0
    assert m["max_torque_error_Nm"] < 1e-8
    assert m["contour_error_final_m"] < 5e-3
    assert m["gamma_infeasible_steps"] is None
    assert m["passive"] is False  # computed torque injects energy from rest


def test_bad_config_fails_before_the_run(tmp_path, capsys):
    text = (CONFIGS / "gamma1.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("tension_max = [5.0]", "tension_max = [-1.0]"))
    assert main(["run", str(bad), "-o", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "components.ctrl.tension_min" in err and "exceeds T_max" in err
    assert not (tmp_path / "out").exists()
    bad.write_text(text.replace("gamma = 1.0", "gamma = 0.0"))
    assert main(["run", str(bad), "-o", str(tmp_path / "out"), "-q"]) == 2
    assert "components.ctrl.gamma" in capsys.readouterr().err
