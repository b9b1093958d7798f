"""Actuator effort and the HIL claims: figures against hand computation, the quantisation
bound derived from the frames, the run DBC, and the claims of the PRIC rehearsals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from hfcosim.experiments.claims import CLAIMS, evaluate
from hfcosim.hil.config import load_hil_config
from hfcosim.hil.effort import HIL_CLAIM_BOUNDS, effort_figures, quantisation_bounds, read_columns
from hfcosim.hil.runner import run_hil

ROOT = Path(__file__).resolve().parents[1]
CLASSIC = ROOT / "configs" / "hil" / "pric_case4.toml"
ENCODER = ROOT / "configs" / "hil" / "pric_case4_encoder.toml"


def test_effort_figures_by_hand():
    u = np.array([0.0, 1.0, -1.0, 3.0, 2.0])
    applied = np.clip(u, -2.0, 2.0)
    v = np.array([1.0, 1.0, 2.0, 0.5, -1.0])
    f = effort_figures(u, applied, v, (-2.0, 2.0), 0.01)
    assert f["peak"] == 3.0
    assert f["rms"] == pytest.approx(math.sqrt((0 + 1 + 1 + 9 + 4) / 5))
    assert f["chatter_rms"] == pytest.approx(math.sqrt((1 + 4 + 16 + 1) / 4))
    assert f["time_at_limit_s"] == pytest.approx(0.02)          # 3.0 beyond, 2.0 at the limit
    assert f["energy_J"] == pytest.approx(0.01 * (0 + 1 - 2 + 1 - 2))
    assert effort_figures(u, applied, None, None, 0.01)["energy_J"] is None


def test_quantisation_bound_is_half_a_step_of_the_frame_plus_half_a_count():
    classic = quantisation_bounds(load_hil_config(CLASSIC))
    assert classic["joint1.position"] == pytest.approx(0.5e-3)   # 16 bit at 1e-3 rad
    assert classic["joint1.velocity"] == pytest.approx(0.5e-3)
    assert classic["ft.force_x"] == pytest.approx(0.01)          # 0.02 N
    enc = quantisation_bounds(load_hil_config(ENCODER))
    assert enc["joint2.position"] == pytest.approx(0.5e-6 + math.pi / 2**17)


@pytest.fixture(scope="module")
def short_encoder_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("enc_short")
    outcome = run_hil(ENCODER, mode="lockstep", outdir=out, plots=False, stop_time=1.0,
                      overrides={"hil": {"compare_direct": False}})
    assert outcome.status == "complete", outcome.error
    return out


def test_logged_positions_are_whole_counts_within_the_bound(short_encoder_run):
    """Decode every feedback frame of the log with the run's DBC; compare with the plant."""
    out = short_encoder_run
    db = cantools.database.load_file(str(out / "can.dbc"))
    res = read_columns(out / "results.csv")
    bound = quantisation_bounds(load_hil_config(ENCODER))["joint1.position"]
    count = 2 * math.pi / 2**17
    n = 0
    for frame in can.ASCReader(str(out / "can.asc")):
        decoded = db.decode_message(frame.arbitration_id, frame.data)   # every frame decodes
        msg = db.get_message_by_frame_id(frame.arbitration_id)
        if msg.name not in ("joint1_MD_FeedbackFD", "joint2_MD_FeedbackFD"):
            continue
        k = int(round(frame.timestamp / 1e-3))
        true = res["arm.q1" if msg.name.startswith("joint1") else "arm.q2"][k]
        pos = decoded["Position"]
        assert abs(pos - true) <= bound * (1 + 1e-9), (k, pos, true)
        assert abs(pos / count - round(pos / count)) * count <= 0.5e-6 + 1e-12   # a count, to the frame
        n += 1
    assert n == 2 * 1001


def test_run_dbc_has_the_node_ids(short_encoder_run):
    db = cantools.database.load_file(str(short_encoder_run / "can.dbc"))
    ids = {m.name: m.frame_id for m in db.messages}
    assert ids["joint1_MD_CommandFD"] == 0x201 and ids["joint2_MD_FeedbackFD"] == 0x182
    assert ids["ft_FT_WrenchFD"] == 0x190 and ids["SYNC"] == 0x080


def _main_job_run(main_job, name):
    """metrics.json of the main job's 20 s rehearsal ``hil/<name>`` and of its direct run (shared, not re-run)."""
    folder = main_job.runs / "hil" / name
    assert (folder / "metrics.json").is_file(), main_job.result.stderr[-3000:]
    return (json.loads((folder / "metrics.json").read_text()),
            json.loads((folder / "direct" / "metrics.json").read_text()))


@pytest.fixture(scope="module")
def classic_claims(main_job):
    return _main_job_run(main_job, "pric_case4")[0]


def test_classic_rehearsal_is_failed_with_its_figures(classic_claims):
    """1e-3 rad positions straight into the observer: the torque chatters at the clamp."""
    m = classic_claims
    assert m["claim_hil_peak_effort"] is False and m["claim_hil_chatter"] is False
    assert m["hil_claim_figures"]["peak_effort"]["figure"] > 10 * HIL_CLAIM_BOUNDS["peak_ratio"]
    assert m["hil_effort"]["joint1"]["time_at_limit_s"] > 0          # the driver clamps at 20 N m
    assert m["hil_effort"]["joint1"]["peak"] > 20.0
    assert m["claim_hil_passive"] is True and m["hil_claims_hold"] is False
    # the direct run's own figures: no chatter there
    assert m["direct_effort"]["joint1"]["chatter_rms"] < 0.01


@pytest.fixture(scope="module")
def encoder_claims(main_job):
    return _main_job_run(main_job, "pric_case4_encoder")


def test_encoder_and_estimator_rehearsal(encoder_claims):
    """2**17 counts and the encoder estimator: every HIL claim holds, and case (4)'s thesis claim."""
    m, direct = encoder_claims
    assert m["hil_claims_hold"] is True, m["hil_claim_figures"]
    # the 20 Hz filter on x_e failed here with 1.27 (a limit cycle at rest, docs/hil.md); the estimator
    # keeps the command within a few per cent of the direct run's
    assert m["hil_direct_ratio"]["joint1"]["peak"] < 1.05
    assert m["hil_effort"]["joint1"]["chatter_rms"] < 0.2 * HIL_CLAIM_BOUNDS["chatter_rms"]
    # the thesis' passivity claim of case (4), judged by the claims table on the HIL run and
    # on the direct run with the estimator on
    claim = next(c for c in CLAIMS if c.id == "4.5.2-case4")
    for run in (m, direct):
        row = evaluate(claim, {"ch4/case4_pric_errors": run})
        assert row["holds"] is True, row["details"]
    assert direct["encoder_estimator_gain"] == pytest.approx(0.0072, rel=0.01)


def test_estimator_with_one_cycle_of_delay(main_job, encoder_claims):
    """One cycle of measurement delay (the main job's 20 s rehearsal): the claims hold."""
    m = _main_job_run(main_job, "pric_case4_encoder_delay")[0]
    assert m["hil_claims_hold"] is True, m["hil_claim_figures"]
    # the delay shows: the joints lag the direct run more than without it
    assert m["hil_position_deviation"]["arm.q2"] > \
        2 * encoder_claims[0]["hil_position_deviation"]["arm.q2"]


def test_ft_noise_rehearsal_fails_the_chatter_bound(main_job, encoder_claims):
    """F/T noise (0.05 N) reaches the command through the force feedback: chatter FAILED, positions hold."""
    m = _main_job_run(main_job, "pric_case4_encoder_ftnoise")[0]
    assert m["claim_hil_chatter"] is False
    assert m["hil_claim_figures"]["chatter"]["figure"] > 2 * HIL_CLAIM_BOUNDS["chatter_rms"]
    assert m["claim_hil_position_joint"] is True and m["claim_hil_passive"] is True
    # the noise-free rehearsal, same devices and estimator, does not chatter
    assert encoder_claims[0]["hil_effort"]["joint1"]["chatter_rms"] < 0.2 * HIL_CLAIM_BOUNDS["chatter_rms"]


def test_measurement_delay_shows_the_previous_cycle():
    """``[hil] measurement_delay_cycles``: hil_in outputs the state of n cycles before."""
    from types import SimpleNamespace

    from hfcosim.hil.bridges import HostReadBridge

    class Session:
        role = "hil"
        k = 0

        def __init__(self, delay):
            dev = SimpleNamespace(name="j", type="motor_driver")
            self.cfg = SimpleNamespace(file=None, run={"measurement_delay_cycles": delay},
                                       system=SimpleNamespace(devices=[dev]))

        def read_cycle(self, t):
            self.k += 1
            if self.k == 3:          # a cycle without a new state: the last one holds
                return None
            return SimpleNamespace(devices={"j": SimpleNamespace(position=float(self.k), velocity=0.0)})

    seen = {}
    for delay in (0, 1, 2):
        bridge = HostReadBridge("hil_in", Session(delay), reads=[("j", "position")])
        bridge.y = np.zeros(2)
        out = []
        for k in range(6):
            bridge.output(k * 1e-3)
            out.append(float(bridge.y[1]))
        seen[delay] = out
    assert seen[0] == [1, 2, 2, 4, 5, 6]
    assert seen[1] == [1, 1, 2, 2, 4, 5]
    assert seen[2] == [1, 1, 1, 2, 2, 4]


def test_measurement_filter_against_python_control():
    """The run-time filter is the designed transfer function; it cuts the observer's noise gain."""
    import control as ct

    from hfcosim.control.observer import MeasurementFilter
    from hfcosim.design.bode import ObserverDesign
    from hfcosim.design.observer import measurement_filter, measurement_filter_tf

    h, fc = 1e-3, 20.0
    filt = MeasurementFilter(*measurement_filter(fc, h))
    rng = np.random.default_rng(3)
    u = rng.normal(size=400)
    y = []
    for v in u:
        y.append(filt.output(float(v)))
        filt.advance()
    ref = ct.forced_response(ct.sample_system(measurement_filter_tf(fc), h, method="tustin"), U=u).outputs
    np.testing.assert_allclose(y, np.ravel(ref), rtol=1e-9, atol=1e-12)
    filt.reset(2.5)
    assert filt.output(2.5) == pytest.approx(2.5)          # at rest at a constant input
    # the thesis' observer (case 4): one count of position error at the Nyquist frequency
    d = ObserverDesign("x", 1.0, 2.0, 1.0, 1e-4, 0.02, h, cutoff_hz=fc).margins()
    assert d["noise_gain_nyquist_N_per_m"] > 5e3                    # ~ Md / T = 1e4 N/m
    assert d["noise_gain_nyquist_N_per_m_filtered"] < d["noise_gain_nyquist_N_per_m"] / 100
    assert d["noise_gain_quarter_rate_N_per_m_filtered"] < d["noise_gain_quarter_rate_N_per_m"] / 100
    assert d["phase_margin_deg_discrete_filtered"] > 30.0           # the observer loop keeps a margin
    with pytest.raises(ValueError, match="Nyquist"):
        measurement_filter(600.0, h)
