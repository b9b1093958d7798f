"""Chapter 4 scenarios with the FMUs: the simulation claims of thesis 4.5 and PVFC.

Each scenario of configs/ch4 runs once per module (in-process, no files); a test then
checks one claim of the thesis against the measured metric, plus invariants that do
not depend on the claim (energy balance, an independent recomputation of E + S, the
passivity bound of the static force, the impact force of the damped wall).  Where the
thesis is imprecise or does not reproduce, the test asserts what was found instead, and
the claim's verdict in :mod:`hfcosim.experiments.claims`.  docs/passivity.md discusses every number.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.experiments.claims import (
    IMPACT_WINDOW_S,
    IMPRECISE,
    NOT_REPRODUCED,
    REPRODUCED,
    CLAIMS,
    evaluate,
    force_passivity_bound,
)
from hfcosim.cosim.builder import load_config, resolve_config
from hfcosim.config import set_key
from hfcosim.errors import ConfigError
from hfcosim.cosim.builder import build_system
from hfcosim.experiments.kinds import ch4
from hfcosim.experiments.run import run_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "ch4"
ORDER = ["pic_exact", "pic_exact_slow", "pic_mass18", "rpic_mass18", "case1_pic_exact",
         "case2_pic_errors", "case2_pic_errors_free", "case3_rpic_errors", "case4_pric_errors",
         "pvfc_circle", "pvfc_wall"]


def run(name, **overrides):
    """Run configs/ch4/<name>.toml in-process; returns (metrics, result, system)."""
    config = load_config(CONFIGS / f"{name}.toml")
    for key, value in overrides.items():
        set_key(config, key, value)
    with build_system(config) as system:
        result = system.run()
        assert result.status == "complete", result.error
        metrics = {**result.metrics, **ch4.metrics(config, system, result),
                   "realtime_factor": result.realtime_factor}
    return metrics, result, system


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ORDER:
        out[name] = run(name)
    return out


def claim_by_id(cid):
    return next(c for c in CLAIMS if c.id == cid)


def M(runs, name):
    return runs[name][0]


# -- 4.5.1 ----------------------------------------------------------------------------

def test_pic_exact_is_passive(runs):
    m, result, _ = runs["pic_exact"]
    assert m["passivity_margin_J"] <= m["passivity_tolerance_J"]
    assert m["passive"]
    # E + S recomputed from the recorded signals, independently of the monitor
    col = result.column
    E = (0.5 * (col("arm.xd") ** 2 + col("arm.yd") ** 2)
         + 0.5 * 25.0 * ((col("arm.x") - col("ctrl.xc")) ** 2 + (col("arm.y") - col("ctrl.yc")) ** 2))
    np.testing.assert_allclose(E + col("ctrl.S"), col("energy.E_plus_S"), atol=1e-12)
    assert (E + col("ctrl.S")).max() - 0.02 <= 0.01 * 0.02
    assert col("ctrl.S").min() > 0.0                           # the alpha rule kept S > 0


def test_pic_exact_energy_balance_converges_with_step():
    """With the exact model, E + S - (E0 + S0) + E_env is a sampling error: O(h)."""
    a, _, _ = run("pic_exact", **{"scenario.stop_time": 6.0})
    b, _, _ = run("pic_exact", **{"scenario.stop_time": 6.0, "scenario.step": 5e-4})
    assert abs(a["model_error_work_J"]) < 0.01 * 0.02
    assert abs(b["model_error_work_J"]) == pytest.approx(abs(a["model_error_work_J"]) / 2, rel=0.15)


def test_pic_exact_force_is_below_1N_and_below_the_bound_computed_from_the_config(runs):
    """4.5.1 "converges to 1 N" is imprecise: passivity caps the static force."""
    m = M(runs, "pic_exact")
    config = load_config(CONFIGS / "pic_exact.toml")
    bound = force_passivity_bound(config)                # from Kd, ke, S0 of the config only
    assert bound == pytest.approx(m["force_passivity_bound_N"], rel=1e-9)
    assert bound < 0.98                                  # the thesis' 1 N is out of reach
    assert m["steady_contact_force_N"] <= bound
    assert abs(m["steady_contact_force_N"] - 1.0) > 0.02


def test_slow_approach_reaches_the_passivity_bound(runs):
    """Slower impact, less energy into the wall damper: the force comes closer to the bound."""
    fast = M(runs, "pic_exact")
    slow = M(runs, "pic_exact_slow")
    bound = force_passivity_bound(load_config(CONFIGS / "pic_exact_slow.toml"))
    assert fast["steady_contact_force_N"] < slow["steady_contact_force_N"] <= bound
    assert slow["steady_contact_force_N"] >= 0.98 * bound
    row = evaluate(claim_by_id("4.5.1-pic-exact-force"), {"ch4/pic_exact": fast,
                                                        "ch4/pic_exact_slow": slow})
    assert row["verdict"] == row["expected"] == IMPRECISE


def test_pic_exact_force_is_the_passivity_limited_value(runs):
    m = M(runs, "pic_exact")
    F, bound = m["steady_contact_force_N"], m["force_passivity_bound_N"]
    assert bound == pytest.approx(math.sqrt(2 * 0.02 / (1 / 25 + 1 / 375)))
    assert m["ideal_steady_contact_force_N"] == pytest.approx(1.0)
    assert 0.9 * bound < F <= bound
    # in static contact the impedance spring holds F: E_final = F^2 / (2 kd), S -> 0
    assert m["final_storage_J"] - m["S_final_J"] == pytest.approx(F ** 2 / 50, rel=1e-3)


def test_pic_mass18_loses_passivity(runs):
    m, result, _ = runs["pic_mass18"]
    assert m["passivity_margin_J"] > 3 * m["passivity_tolerance_J"]
    assert not m["passive"]
    # analytic reference (docs/passivity.md): with M_hat = k M the loop is the impedance with
    # inertia Md / k, so in free motion E + S - (E0 + S0) = (1 - 1/k) 1/2 xdot^T Md xdot
    kin = 0.5 * (result.column("arm.xd") ** 2 + result.column("arm.yd") ** 2)
    assert m["passivity_margin_J"] == pytest.approx((1 - 1 / 1.8) * kin.max(), rel=0.02)
    # a model effect, not a sampling one: it persists when the step is halved
    b, _, _ = run("pic_mass18", **{"scenario.stop_time": 3.4, "scenario.step": 5e-4})
    assert b["passivity_margin_J"] == pytest.approx(m["passivity_margin_J"], rel=0.05)


def test_pic_mass18_force_overshoots_1N(runs):
    m = M(runs, "pic_mass18")
    assert m["max_contact_force_N"] > 1.0


def test_impact_force_is_the_wall_damping_spike_with_either_model(runs):
    """The peak is de * v at the first contact sample, with or without the model error."""
    for name in ("pic_exact", "pic_mass18"):
        m, result, _ = runs[name]
        force = np.hypot(result.column("wall.fx"), result.column("wall.fy"))
        k = np.nonzero(force > 0)[0][0]
        v = result.column("arm.xd")[k]
        assert m["max_contact_force_N"] == pytest.approx(200.0 * v, rel=0.05)
    assert M(runs, "pic_exact")["max_contact_force_N"] > 1.0


def test_pic_mass18_force_after_impact_stays_below_1N(runs):
    """Judged after the impact spike, the m_hat = 1.8 m force does not exceed 1 N."""
    m, exact = M(runs, "pic_mass18"), M(runs, "pic_exact")
    assert ch4.IMPACT_WINDOW_S == IMPACT_WINDOW_S
    assert exact["max_contact_force_after_impact_N"] < m["max_contact_force_after_impact_N"] < 1.0
    row = evaluate(claim_by_id("4.5.1-pic-mass18-force"), {"ch4/pic_mass18": m,
                                                         "ch4/pic_exact": exact})
    assert row["verdict"] == row["expected"] == NOT_REPRODUCED


def test_rpic_mass18_is_passive_and_settles_at_or_below_1N(runs):
    m = M(runs, "rpic_mass18")
    assert m["passive"]
    assert m["steady_contact_force_N"] <= 1.0 * 1.02
    assert m["steady_contact_force_N"] <= m["force_passivity_bound_N"]
    # premise: M - J^T Md J > 0 along the run (plant), hence E_m = K - 1/2 xdot^T Md xdot >= 0
    assert m["min_eig_M_minus_Mhat"] > 0
    assert m["min_E_m_J"] >= -1e-12
    assert m["storage_kind"].startswith("E(4.3.1")


# -- 4.5.2 ----------------------------------------------------------------------------

def test_case1_pic_exact_is_passive(runs):
    m = M(runs, "case1_pic_exact")
    assert m["passive"]
    assert abs(m["model_error_work_J"]) < 0.001 * 0.5            # exact model: no f_m work
    assert m["rms_error_to_reference_m"] < 1e-4                    # it realises the impedance


def test_case2_wall_path_hides_the_loss_and_the_free_path_shows_it(runs):
    """The thesis' case (2) claim reproduces, but not on every path (docs/passivity.md)."""
    wall, free = M(runs, "case2_pic_errors"), M(runs, "case2_pic_errors_free")
    assert wall["passive"]
    assert not free["passive"]
    assert free["passivity_margin_J"] > free["passivity_tolerance_J"]
    # the free path is the study's 300 deg path: same model errors, same gains
    raw = load_config(CONFIGS / "case2_pic_errors_free.toml")["components"]["ctrl"]
    ref = load_config(CONFIGS / "case2_pic_errors.toml")["components"]["ctrl"]
    for key in ("Md", "Dd", "Kd", "S0", "mass_scale", "com_scale", "model"):
        assert raw[key] == ref[key], key


def test_case2_model_errors_degrade_the_impedance(runs):
    m1, m2 = M(runs, "case1_pic_exact"), M(runs, "case2_pic_errors")
    assert m2["rms_error_to_reference_m"] > 100 * m1["rms_error_to_reference_m"]
    assert abs(m2["model_error_work_J"]) > 10 * abs(m1["model_error_work_J"])


def test_case3_rpic_errors_is_passive(runs):
    m = M(runs, "case3_rpic_errors")
    assert m["passive"]
    assert m["min_eig_M_minus_Mhat"] > 0
    # the controller's own (wrong, lighter) model would say the premise fails
    assert m["min_eig_M_minus_Mhat_model"] < 0 and not m["premise_holds_by_model"]


def test_case4_pric_is_passive_and_10x_closer_to_the_reference(runs):
    m4 = M(runs, "case4_pric_errors")
    assert m4["passive"]
    for other in ("case2_pic_errors", "case3_rpic_errors"):
        assert M(runs, other)["rms_error_to_reference_m"] >= 10 * m4["rms_error_to_reference_m"]
    # the claim reads the three runs in the claims module, not inside a run
    row = evaluate(claim_by_id("4.5.2-rms-ratio"), {f"ch4/{n}": M(runs, n) for n in ORDER})
    assert row["value"] == pytest.approx(min(
        M(runs, n)["rms_error_to_reference_m"] for n in ("case2_pic_errors", "case3_rpic_errors"))
        / m4["rms_error_to_reference_m"])
    assert row["verdict"] == row["expected"] == REPRODUCED
    assert m4["observer_saturated_steps"] == 0


def test_case4_observer_cancels_the_model_error_force(runs):
    """f_c ~ -f_m: the residual of the impedance equation without f_c is f_m = -f_c."""
    _, result, system = runs["case4_pric_errors"]
    config = load_config(CONFIGS / "case4_pric_errors.toml")
    fmx, _ = ch4._impedance_residual(config, system, result)
    fcx = result.column("ctrl.fcx")
    t = result.time
    free = t < 4.0                                 # before contact: no differentiation of the wall
    assert np.abs(fcx[free]).max() > 0.1           # there is something to cancel
    assert np.abs(fmx[free] + fcx[free]).max() < 0.05 * np.abs(fcx[free]).max()


# -- PVFC -----------------------------------------------------------------------------

def test_pvfc_circle_energy_constant_and_contour_converges(runs):
    m = M(runs, "pvfc_circle")
    assert m["augmented_energy_drift_rel"] < 1e-4
    assert m["contour_error_final_m"] < 1e-3
    # the arm is really moving round the circle (energy went from the flywheel to the arm)
    _, result, _ = runs["pvfc_circle"]
    speed = np.hypot(result.column("arm.xd"), result.column("arm.yd"))[result.time > 5]
    assert np.allclose(speed, 0.5, rtol=0.02)


def test_pvfc_without_sampling_correction_drifts():
    m, _, _ = run("pvfc_circle", **{"components.ctrl.sampling_correction": "none",
                                    "scenario.stop_time": 5.0})
    assert m["augmented_energy_drift_rel"] > 1e-4


def test_pvfc_wall_never_exceeds_initial_kinetic_energy(runs):
    m, result, _ = runs["pvfc_wall"]
    assert m["passivity_margin_J"] <= m["passivity_tolerance_J"] and m["passive"]
    assert m["max_contact_force_N"] > 1.0 and m["energy_to_environment_J"] > 0.01   # it hit the wall
    K = result.column("energy.augmented_energy")
    assert K.max() <= K[0] * (1 + 1e-9)              # never above its initial value
    # what the arm lost went into the wall: K + int -xdot^T fe stays K(0) up to the
    # sampled contact (the wall spring returns energy, so K alone is not monotone)
    assert m["balance_error_J"] < 1e-3 * m["augmented_energy_initial_J"]


# -- run folder, performance, errors ----------------------------------------------------

def test_run_folder_has_metrics_and_plots(tmp_path):
    config = load_config(CONFIGS / "rpic_mass18.toml")
    set_key(config, "scenario.stop_time", 4.0)
    outcome = run_scenario(config, tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("passivity_margin_J", "passive", "steady_contact_force_N", "max_contact_force_N",
                "min_eig_M_minus_Mhat", "realtime_factor", "max_contact_force_after_impact_N"):
        assert key in metrics
    assert not any(k.startswith("claim") for k in metrics)     # claims live in hfcosim.experiments.claims
    names = {p.name for p in outcome.plots}
    assert {"trajectory.png", "contact_force.png", "energy.png", "model_error_force.png"} <= names
    assert all((tmp_path / n).stat().st_size > 1000 for n in names)


def test_every_run_reports_a_verdict(runs):
    for name in ORDER:
        m = M(runs, name)
        assert isinstance(m["passive"], bool) and "passivity_margin_J" in m


def _raw(name):
    import tomllib
    return tomllib.loads((CONFIGS / f"{name}.toml").read_text())


@pytest.mark.parametrize("name, key, value, match", [
    ("case4_pric_errors", "T", 0.0, "components.ctrl.T"),
    ("case4_pric_errors", "b", -0.02, "components.ctrl.b"),
    ("case1_pic_exact", "Kd", [1.0, -1.0], "components.ctrl.Kd"),
    ("case1_pic_exact", "Md", [0.0, 1.0], "components.ctrl.Md"),
    ("case1_pic_exact", "Dd", [2.0], "components.ctrl.Dd"),
    ("case2_pic_errors", "mass_scale", 0.0, "components.ctrl.mass_scale"),
    ("case2_pic_errors", "com_scale", -0.5, "components.ctrl.com_scale"),
    ("pic_exact", "S0", 0.0, "components.ctrl.S0"),
    ("pic_exact", "gamma_S", -1.0, "components.ctrl.gamma_S"),
    ("pic_exact", "alpha_rule", "none", "components.ctrl.alpha_rule"),
    ("pic_exact", "alpha_sharpness", 1.0, "components.ctrl.alpha_sharpness"),
    ("pvfc_circle", "E_bar", -1.0, "components.ctrl.E_bar"),
])
def test_bad_input_is_a_config_error_naming_the_key(name, key, value, match):
    raw = _raw(name)
    raw["components"]["ctrl"][key] = value
    with pytest.raises(ConfigError, match=match.replace(".", r"\.")):
        resolve_config(raw, file="x.toml")


def test_monitor_gains_must_match_the_controller():
    raw = _raw("pic_exact")
    raw["components"]["energy"]["Kd"] = [20.0, 25.0]
    raw["scenario"]["stop_time"] = 0.1
    config = resolve_config(raw, file="x.toml", base_dir=str(CONFIGS))
    with build_system(config) as system:
        result = system.run()
        with pytest.raises(ConfigError, match="components.energy.Kd"):
            ch4.metrics(config, system, result)


def test_E_bar_below_the_field_energy_fails_the_run_naming_the_key():
    config = load_config(CONFIGS / "pvfc_circle.toml")
    set_key(config, "components.ctrl.E_bar", 0.1)
    set_key(config, "scenario.stop_time", 1.0)
    with build_system(config) as system:
        result = system.run()
    assert result.status == "failed" and "components.ctrl.E_bar" in result.error
