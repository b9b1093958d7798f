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
