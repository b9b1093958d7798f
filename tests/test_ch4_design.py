"""``hfcosim design bode``: the PRIC observer's Bode data against closed-form values."""

import argparse
import csv
import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.design import cli as design_cli
from hfcosim.design.bode import designs_from_config
from hfcosim.cosim.builder import load_config

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "ch4" / "case4_pric_errors.toml"
T, B, MD, DD, KD = 1e-4, 0.02, 1.0, 2.0, 1.0


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("bode")
    assert design_cli.main(["bode", str(CONFIG), "-o", str(out)]) == 0
    return out


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows and \
        all(_isnum(v) for v in rows[0].values()) else rows


def _isnum(v):
    try:
        float(v)
        return True
    except ValueError:
        return False


def test_writes_bode_plots_and_tables(report):
    for system in ("Q", "disturbance_path", "admittance"):
        png = report / f"bode_ctrl_xy_{system}.png"
        assert png.stat().st_size > 5000
        assert (report / f"bode_ctrl_xy_{system}.csv").exists()
    assert (report / "margins.csv").exists()


def test_continuous_responses_match_closed_form(report):
    q = read_csv(report / "bode_ctrl_xy_Q.csv")
    s = 1j * q["omega_rad_s"]
    Q = (MD * s ** 2 + DD * s + KD) / (T * s ** 2 + B * s)
    np.testing.assert_allclose(q["mag_dB_continuous"], 20 * np.log10(np.abs(Q)), atol=1e-5)
    h = read_csv(report / "bode_ctrl_xy_disturbance_path.csv")
    s = 1j * h["omega_rad_s"]
    H = 1 / (T * s ** 2 + B * s + 1)
    np.testing.assert_allclose(h["mag_dB_continuous"], 20 * np.log10(np.abs(H)), atol=1e-5)
    np.testing.assert_allclose(np.radians(h["phase_deg_continuous"]), np.unwrap(np.angle(H)), atol=1e-6)
    # the discretised path follows the continuous one well below Nyquist (< 0.5 dB to 100 rad/s)
    low = h["omega_rad_s"] < 100
    assert np.abs(h["mag_dB_discrete"][low] - h["mag_dB_continuous"][low]).max() < 0.5


def test_margins_and_bandwidths_match_closed_form(report):
    (row,) = read_csv(report / "margins.csv")
    # loop 1/(T s^2 + b s): |L(j w)| = 1 at w^2 (b^2 + T^2 w^2) = 1
    u = (-B ** 2 + math.sqrt(B ** 4 + 4 * T ** 2)) / (2 * T ** 2)
    wc = math.sqrt(u)
    pm = 90 - math.degrees(math.atan(T * wc / B))
    assert float(row["gain_crossover_rad_s_continuous"]) == pytest.approx(wc, rel=1e-4)
    assert float(row["phase_margin_deg_continuous"]) == pytest.approx(pm, abs=0.01)
    assert abs(float(row["phase_margin_deg_discrete"]) - pm) < 3.0     # ZOH and Tustin cost < 3 deg
    # (0.01 s + 1)^2 and (s + 1)^2: -3 dB at w = w_n sqrt(10^0.15 - 1)
    k = math.sqrt(10 ** 0.15 - 1)
    assert float(row["bandwidth_rad_s_disturbance_path_continuous"]) == pytest.approx(100 * k, rel=1e-3)
    assert float(row["bandwidth_rad_s_admittance_continuous"]) == pytest.approx(k, rel=1e-3)
    assert float(row["bandwidth_rad_s_disturbance_path_discrete"]) == pytest.approx(100 * k, rel=0.05)
    assert float(row["bandwidth_rad_s_admittance_discrete"]) == pytest.approx(k, rel=0.01)
    # Tustin is the closest of the offered methods (the reason it is the default)
    dev = {m: float(row[f"max_deviation_disturbance_path_{m}"]) for m in ("tustin", "zoh", "foh")}
    assert min(dev, key=dev.get) == "tustin"


def test_one_design_per_distinct_axis():
    config = load_config(CONFIG)
    assert [d.label for d in designs_from_config(config)] == ["ctrl.x=y"]
    config["components"]["ctrl"]["Kd"] = [1.0, 4.0]
    assert [d.label for d in designs_from_config(config)] == ["ctrl.x", "ctrl.y"]


def test_config_without_pric_is_an_error(capsys):
    path = CONFIG.parent / "case3_rpic_errors.toml"
    assert design_cli.main(["bode", str(path), "-o", "/tmp/unused-bode"]) == 2
    err = capsys.readouterr().err
    assert "no PRIC controller" in err and "components" in err


def test_add_parser_plugs_into_the_main_cli():
    parser = argparse.ArgumentParser(prog="hfcosim")
    sub = parser.add_subparsers(dest="command")
    design_cli.add_parser(sub)
    args = parser.parse_args(["design", "bode", "x.toml", "-o", "out"])
    assert args.config == "x.toml" and args.output == "out" and callable(args.func)


# -- the measurement path: the encoder estimator and the filter on x_e -------------------------

H = 1e-3
COUNT = 2 * math.pi / 2**17


def test_encoder_estimator_gain_is_the_scalar_riccati_solution():
    """``encoder_estimator_gain`` (control.dlqe) against the closed-form scalar DARE."""
    from hfcosim.design.observer import encoder_estimator_gain

    for sigma_v in (1e-5, 1e-4, 1e-3, 1e-2):
        W, R = (H * sigma_v) ** 2, COUNT ** 2 / 12
        P = (W + math.sqrt(W * W + 4 * W * R)) / 2        # P = P - P^2 / (P + R) + W
        assert encoder_estimator_gain(2**17, sigma_v, H) == pytest.approx(P / (P + R), rel=1e-9)
    # more trust in the velocity: a smaller gain
    assert encoder_estimator_gain(2**17, 1e-4, H) < encoder_estimator_gain(2**17, 1e-3, H)
    for bad in ((0, 1e-4, H), (2**17, 0.0, H), (2**17, math.nan, H), (2**17, 1e-4, 0.0)):
        with pytest.raises(ValueError):
            encoder_estimator_gain(*bad)


def test_run_time_estimator_is_its_designed_transfer_and_complementary():
    """EncoderEstimator = encoder_estimator_tf; a position consistent with the velocity comes back unchanged."""
    import control as ct

    from hfcosim.control.observer import EncoderEstimator
    from hfcosim.design.observer import encoder_estimator_gain, encoder_estimator_tf

    K = encoder_estimator_gain(2**17, 1e-4, H)
    rng = np.random.default_rng(5)
    n = 600
    v = np.cumsum(rng.normal(scale=0.05, size=n))              # a velocity, rad/s
    q = np.concatenate([[0.3], 0.3 + np.cumsum(H / 2 * (v[1:] + v[:-1]))])   # its Tustin integral
    counts = np.round(q / COUNT) * COUNT
    est = EncoderEstimator(K, H)
    out = []
    for y, w in zip(counts, v):
        out.append(est.output(float(y), float(w)))
        est.advance()
    out = np.array(out)
    Fy, Fv = encoder_estimator_tf(K, H)
    # linear from the first sample on: q_hat - q is the count error through Fy, started at the count
    err = counts - q
    ref = np.ravel(ct.forced_response(Fy, U=err[1:], X0=0.0).outputs) + err[0] * (1 - K) ** np.arange(1, n)
    np.testing.assert_allclose(out[1:] - q[1:], ref, atol=1e-12)
    # the two transfers add up to the identity for a velocity that is the Tustin derivative
    z = np.exp(1j * np.linspace(0.01, 3.1, 50))
    tustin = 2 / H * (z - 1) / (z + 1)
    np.testing.assert_allclose(Fy(z) + Fv(z) * tustin, 1.0, atol=1e-9)
    # the count error is filtered: RMS of q_hat - q well below that of the counts after the start
    assert np.std(out[300:] - q[300:]) < 0.2 * np.std(err[300:])


def test_estimator_cuts_the_closed_noise_gain_and_the_filter_in_the_loop_peaks():
    """Closed gain from a measurement error to f_c: the filter on x_e resonates, the estimator does not."""
    from hfcosim.design.bode import ObserverDesign

    plain = ObserverDesign("x", MD, DD, KD, T, B, H).margins()
    filt = ObserverDesign("x", MD, DD, KD, T, B, H, cutoff_hz=20.0).margins()
    est = ObserverDesign("x", MD, DD, KD, T, B, H, counts_per_rev=2**17, velocity_noise=1e-4).margins()
    assert plain["closed_noise_gain_peak_N_per_m"] == pytest.approx(MD / T, rel=0.01)   # Md / T at Nyquist
    # the 20 Hz filter: a phase crossover below 100 rad/s, a small gain margin, a resonant peak there
    assert filt["gain_margin_dB_discrete_filtered"] < 10.0
    assert filt["closed_noise_gain_peak_rad_s_filtered"] < 100.0
    assert filt["closed_noise_gain_peak_N_per_m_filtered"] > 0.5 * MD / T
    # the estimator: the loop is untouched (its margins are the plain ones), the gain a twentieth
    assert est["phase_margin_deg_discrete"] == plain["phase_margin_deg_discrete"]
    assert est["closed_noise_gain_peak_N_per_m_estimator"] < 0.05 * plain["closed_noise_gain_peak_N_per_m"]
    assert est["closed_noise_gain_peak_N_per_m_estimator"] < 0.1 * filt["closed_noise_gain_peak_N_per_m_filtered"]
    assert est["encoder_estimator_bandwidth_rad_s"] < 0.2 * est["gain_crossover_rad_s_discrete"]


def test_bode_of_a_hil_config_shows_its_estimator(tmp_path, capsys):
    """``hfcosim design bode`` on the rehearsal: the scenario with its scenario_parameters."""
    from hfcosim.cli import main

    hil = Path(__file__).resolve().parent.parent / "configs" / "hil" / "pric_case4_encoder.toml"
    assert main(["design", "bode", str(hil), "-o", str(tmp_path)]) == 0
    assert "encoder estimator (131072 counts/rev" in capsys.readouterr().out
    assert (tmp_path / "bode_ctrl_xy_closed_noise_to_force_estimator.csv").is_file()
    rows = read_csv(tmp_path / "margins.csv")
    assert float(rows[0]["encoder_estimator_gain"]) == pytest.approx(0.0072, rel=0.01)
