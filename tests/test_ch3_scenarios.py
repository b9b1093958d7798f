"""Thesis chapter 3 claims on the three shipped scenarios (10 s at 1 kHz each).

* 3.2.3: with noise and the Kalman filter, the maximum error of each CoG component after
  the first second is <= 0.2 mm (one contact per arm) and <= 0.3 mm (two per arm);
* without noise the estimate is exact (1e-9 m);
* the raw (unfiltered) error is much larger, and the error grows with u (section 3.3);
* an independent reference: the raw and filtered error levels predicted by linear noise
  propagation (finite-difference Jacobian of the estimator chain times the sensor noise
  covariance, times the filter's noise gain) match the simulated ones.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.experiments.claims import CHOSEN, CLAIMS, evaluate, noise_crossing
from hfcosim.cosim.builder import load_config
from hfcosim.errors import ConfigError
from hfcosim.estimation.kalman import design_filter
from hfcosim.estimation.sensor import WRENCH_PORTS
from hfcosim.cosim.builder import build_system
from hfcosim.experiments.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ("single_u010", "single_u025", "dual")
JOINTS = ("qA", "qB", "qD", "qE", "qH")


class _Run:
    """A run folder of the main job: its metrics, folder and plots."""

    def __init__(self, outdir):
        self.outdir = outdir
        self.metrics = json.loads((outdir / "metrics.json").read_text())
        self.plots = sorted(outdir.glob("*.png"))


@pytest.fixture(scope="module")
def runs(main_job):
    """The three scenarios as the main job ran them (``hfcosim reproduce`` runs each once)."""
    out = {}
    for name in CONFIGS:
        config = load_config(ROOT / "configs" / "ch3" / f"{name}.toml")
        outdir = main_job.runs / "ch3" / name
        assert (outdir / "metrics.json").is_file(), main_job.result.stderr[-3000:]
        out[name] = (config, _Run(outdir))
    return out


def claim_by_id(cid):
    return next(c for c in CLAIMS if c.id == cid)


def metrics(runs, name):
    return runs[name][1].metrics


@pytest.mark.parametrize("name", CONFIGS)
def test_thesis_claims_reproduce(runs, name):
    m = metrics(runs, name)
    assert m["status"] == "complete" and m["steps"] == 10000
    limit = 3e-4 if name == "dual" else 2e-4
    assert m["claim_limit_m"] == limit
    assert m["cog_max_error_m"] <= limit                  # 3.2.3, filtered, after 1 s
    assert m["cog_max_error_noise_free_m"] <= 1e-9        # exact without noise
    assert m["cog_max_error_raw_m"] > 5 * m["cog_max_error_m"]   # the filter is what makes it
    assert m["cog_max_error_smoothed_m"] < m["cog_max_error_m"]  # offline RTS does better still
    # the first second is excluded by choice: over the full run the filtered max is larger
    assert m["cog_max_error_full_run_m"] > m["cog_max_error_m"]
    assert m["cog_max_error_raw_full_run_m"] >= m["cog_max_error_raw_m"]
    assert "claims" not in m                               # claims live in hfcosim.experiments.claims
    row = evaluate(claim_by_id("3.2.3-" + name.replace("_", "-")),
                   {f"ch3/{name}": m})
    assert row["verdict"] == row["expected"] == CHOSEN   # holds, on chosen conditions only
    assert row["numbers"]["raw_after_1s"]["value"] == pytest.approx(1e3 * m["cog_max_error_raw_m"])
    for key, value in m.items():  # no estimator lost a sample
        if key.endswith(".invalid_samples"):
            assert value == 0, key
    written = json.loads((runs[name][1].outdir / "metrics.json").read_text())
    for key in ("cog_max_error_m", "cog_max_error_raw_m", "cog_max_error_noise_free_m"):
        assert written[key] == m[key]


def test_error_grows_with_u_along_the_arm_but_not_along_the_object(runs):
    """Section 3.3: 'error becomes larger with the increase of the value u'. The along-arm
    (x) error of the contact point and of the CoG grows with the lever 0.115 m + u from the
    sensor; the along-object (z) error comes from the load ratio and does not depend on u."""
    near = metrics(runs, "single_u010")
    far = metrics(runs, "single_u025")
    for path in ("cog_raw", "cog_kf"):
        rms = {k: metrics(runs, k)["cog_error_by_estimator"][path]["right"] for k in ("single_u010", "single_u025")}
        assert rms["single_u025"]["x"]["rms"] > 1.2 * rms["single_u010"]["x"]["rms"]
        assert rms["single_u025"]["z"]["rms"] == pytest.approx(rms["single_u010"]["z"]["rms"], rel=0.1)
        contact = {k: metrics(runs, k)["contact_error_by_estimator"][path]["right"]["x"]["rms"]
                   for k in ("single_u010", "single_u025")}
        assert contact["single_u025"] > 1.3 * contact["single_u010"]
    assert near["u_m"] == 0.1 and far["u_m"] == 0.25
    assert far["cog_rms_error_raw_m"]["x"] > 1.2 * near["cog_rms_error_raw_m"]["x"]
    assert far["contact_rms_error_raw_m"] > 1.2 * near["contact_rms_error_raw_m"]
    assert far["contact_rms_error_m"] > 1.2 * near["contact_rms_error_m"]


def test_dual_contact_errors_come_mainly_from_z(runs):
    """Section 3.2.3 b): 'the errors of the estimated vectors mainly come from the z-component'."""
    errors = metrics(runs, "dual")["cog_error_by_estimator"]
    for path in ("cog_raw", "cog_kf"):
        for estimate in ("ra", "rb", "la", "lb"):
            e = errors[path][estimate]
            assert e["z"]["max"] > max(e["x"]["max"], e["y"]["max"])


def chain(system):
    """The raw estimator chain as a function of the two sensor wrenches (12 values)."""
    cr, cl, cog = system["contact_raw_R"], system["contact_raw_L"], system["cog_raw"]

    def estimate(w, qr, ql):
        ok_r, _, right, _ = cr.estimate(list(w[:6]), qr)
        ok_l, _, left, _ = cl.estimate(list(w[6:]), ql)
        ok, _, values = cog.estimate(right, left)
        assert ok_r and ok_l and ok
        return np.array(values[:3 * len(names)])

    names = ["cog", "right", "left"] + (["ra", "rb", "la", "lb"] if cog.contacts == 2 else [])
    return estimate, names


@pytest.mark.parametrize("name", CONFIGS)
def test_error_levels_match_linear_noise_propagation(runs, name):
    config, outcome = runs[name]
    m = outcome.metrics
    with build_system(config) as system:
        estimate, names = chain(system)
        sensor, kf = system["sensor_R"], system["kf_R"]
        noise_var = np.concatenate([sensor.model.variance, system["sensor_L"].model.variance])
        noise_gain = kf.design.noise_gain[0]
    with open(outcome.outdir / "results.csv") as f:  # the plant's noise-free values at t = 0
        row = dict(zip(f.readline().strip().split(","), map(float, f.readline().split(","))))
    w0 = np.array([row[f"arms.{s}_{p}"] for s in "RL" for p in WRENCH_PORTS])
    qr = [row[f"arms.R_{j}"] for j in JOINTS]
    ql = [row[f"arms.L_{j}"] for j in JOINTS]
    jac = np.zeros((3 * len(names), 12))
    for i in range(12):
        step = 1e-5 if i % 6 < 3 else 1e-6
        dw = np.zeros(12)
        dw[i] = step
        jac[:, i] = (estimate(w0 + dw, qr, ql) - estimate(w0 - dw, qr, ql)) / (2 * step)
    predicted = np.sqrt((jac ** 2) @ noise_var).reshape(len(names), 3)
    checked = 0
    for k, est in enumerate(names):
        if est == "cog":
            continue
        for i, c in enumerate("xyz"):
            if predicted[k, i] < 2e-5:  # second-order components (e.g. the height y for one contact)
                continue
            raw = m["cog_error_by_estimator"]["cog_raw"][est][c]["rms"]
            filtered = m["cog_error_by_estimator"]["cog_kf"][est][c]["rms"]
            assert raw == pytest.approx(predicted[k, i], rel=0.1), (est, c)
            assert filtered == pytest.approx(noise_gain * predicted[k, i], rel=0.4), (est, c)
            checked += 1
    assert checked >= 4


def test_plots_and_run_folder(runs):
    outdir = runs["dual"][1].outdir
    names = {p.name for p in runs["dual"][1].plots}
    assert names == {"cog.png", "cog_by_left_A.png", "cog_by_left_B.png", "cog_by_right_A.png",
                     "cog_by_right_B.png"}
    for p in names:
        assert (outdir / p).stat().st_size > 10000
    assert (outdir / "results.csv").is_file() and (outdir / "config.toml").is_file()


def test_kind_needs_the_plant_and_an_estimator(tmp_path):
    config = load_config(ROOT / "configs" / "ch3" / "single_u010.toml")
    config["components"] = {"lift": config["components"]["lift"]}
    config["wiring"]["connections"] = []
    del config["scenario"]["record"]
    config["scenario"]["stop_time"] = 0.01
    with pytest.raises(ConfigError, match="DualArmHold FMU component named 'arms'"):
        run_scenario(config, tmp_path, plots=False)


def test_default_filter_tuning_is_the_documented_one():
    """docs/cog_estimation.md: random walk, tau = 0.2 s: noise gain sqrt(dt/(2 tau)) = 0.05."""
    for name in CONFIGS:
        config = load_config(ROOT / "configs" / "ch3" / f"{name}.toml")
        kf = config["components"]["kf_R"]
        assert (kf["model"], kf["time_constant"], kf["smoother"]) == ("random_walk", 0.2, "rts")
    design = design_filter("random_walk", 1e-3, [0.05 ** 2], 0.2)
    assert design.noise_gain[0] == pytest.approx(math.sqrt(1e-3 / 0.4), rel=1e-3)


def test_lifting_keeps_the_noise_free_estimate_exact_and_the_filtered_one_within_the_claim(tmp_path):
    """configs/ch3/dual_lift.toml: the shoulders raise the cradled object by 0.35 rad. The
    estimators follow the encoders (exact without noise) and the sensor-frame filter does not
    lag a rigid lift (docs/cog_estimation.md), so the 0.3 mm bound still holds."""
    config = load_config(ROOT / "configs" / "ch3" / "dual_lift.toml")
    config["scenario"]["stop_time"] = 5.5  # the lift runs from 2 s to 5 s
    outcome = run_scenario(config, tmp_path, plots=False)
    m = outcome.metrics
    with open(tmp_path / "results.csv") as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(tmp_path / "results.csv", delimiter=",", skiprows=1)
    cog = data[:, [header.index(f"arms.cog_{c}") for c in "xy"]]
    assert np.linalg.norm(cog[-1] - cog[0]) > 0.05  # the object really moved
    assert data[:, header.index("arms.equilibrium_residual")].max() < 1e-12  # and stayed cradled
    assert m["cog_max_error_noise_free_m"] <= 1e-9
    assert m["cog_max_error_m"] <= 3e-4
    assert m["cog_error_by_estimator"]["cog_cv"]["path"] == "filtered"


def test_raw_estimate_meets_the_bound_only_at_lower_sensor_noise(tmp_path):
    """The noise sweep of the report, on two of its points: the per-sample estimate (the
    thesis' method) meets 0.2 mm at 0.03 x the chosen noise, not at 0.1 x, so the crossing
    lies between them."""
    from hfcosim.experiments.claims import VARIANTS
    from hfcosim.experiments.reproduce import _variant_config

    raw = {}
    for f in (0.03, 0.1):
        name = f"studies/ch3_noise/single_u010_x{f:g}"
        config = _variant_config(ROOT / "configs", VARIANTS[name], name)
        assert "cog_kf" not in config["components"]          # only the raw chain runs
        raw[f] = 1e3 * run_scenario(config, tmp_path / str(f), plots=False).metrics[
            "cog_max_error_raw_m"]
    assert raw[0.03] <= 0.2 < raw[0.1]
    cross = noise_crossing([0.03, 0.1], [raw[0.03], raw[0.1]], 0.2)
    assert 0.03 < cross < 0.1


def test_noise_crossing_interpolates_in_log_log():
    assert noise_crossing([0.1, 1.0], [0.1, 1.0], 0.3) == pytest.approx(0.3)
    assert noise_crossing([0.1, 1.0], [0.5, 5.0], 0.3) is None
    assert noise_crossing([0.1, 1.0], [0.01, 0.1], 0.3) == 1.0
