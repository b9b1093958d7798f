"""Kalman filters and the RTS smoother of hfcosim.estimation.kalman, against filterpy."""

import math

import numpy as np
import pytest

from hfcosim.cosim.component import Component
from hfcosim.cosim.master import Connection, System
from hfcosim.errors import ConfigError
from hfcosim.estimation.components import WrenchFilter
from hfcosim.estimation.kalman import MODELS, KalmanBank, design_filter, rts_smooth
from hfcosim.estimation.sensor import WRENCH_PORTS

DT = 1e-3
VAR = [0.05 ** 2, 0.05 ** 2, 0.0025 ** 2]


def filterpy_run(design, channel, z, present):
    """Reference: filterpy's KalmanFilter, predict every sample, update when present."""
    kf = design.to_filterpy(channel, z[0])
    out = [z[0]]
    for zk, ok in zip(z[1:], present[1:]):
        kf.predict()
        if ok:
            kf.update(np.array([[zk]]))
        out.append(kf.x[0, 0])
    return np.array(out), kf


@pytest.mark.parametrize("model", MODELS)
def test_bank_is_the_exact_kalman_filter_including_missing_samples(model):
    design = design_filter(model, DT, VAR, 0.05)
    rng = np.random.default_rng(4)
    n = 1500
    truth = np.column_stack([np.full(n, 2.0), np.linspace(-1, 1, n), 0.1 * np.sin(np.arange(n) * 0.01)])
    z = truth + rng.normal(size=(n, 3)) * np.sqrt(VAR)
    present = rng.random(n) > 0.05
    present[0] = True
    everywhere = np.ones(n, bool)
    for mask in (present, everywhere):
        bank = KalmanBank(design)
        ours = np.array([bank.update(row if ok else None) for row, ok in zip(z.tolist(), mask)])
        for ch in range(3):
            ref, kf = filterpy_run(design, ch, z[:, ch], mask)
            assert ours[:, ch] == pytest.approx(ref, abs=1e-12 * (1 + abs(ref).max()))
    # without gaps the recursion stops at the steady-state gain, without changing the results
    assert bank.steps_to_converge is not None and bank.steps_to_converge < n
    # the steady-state gain is the fixed point of filterpy's recursion
    for _ in range(20000):
        kf.predict()
        kf.update(np.array([[0.0]]))
    assert design.steady_gain[2] == pytest.approx(kf.K.ravel(), rel=1e-9)


@pytest.mark.parametrize("model", MODELS)
def test_rts_smoother_matches_filterpy(model):
    design = design_filter(model, DT, VAR, 0.1)
    rng = np.random.default_rng(5)
    z = np.cumsum(rng.normal(size=(800, 3)), axis=0) * 0.01 + rng.normal(size=(800, 3)) * np.sqrt(VAR)
    ours = rts_smooth(z, design)
    for ch in range(3):
        kf = design.to_filterpy(ch, z[0, ch])
        means, covs, _, _ = kf.batch_filter(z[1:, ch].reshape(-1, 1, 1))
        means = np.concatenate([design.to_filterpy(ch, z[0, ch]).x[None], means])
        covs = np.concatenate([design.P0[ch][None], covs])
        xs, _, _, _ = kf.rts_smoother(means, covs)
        assert ours[:, ch] == pytest.approx(xs[:, 0, 0], abs=1e-12)


def test_rts_smoother_bridges_missing_samples_and_rejects_empty_input():
    design = design_filter("constant_velocity", DT, [1e-4], 0.05)
    t = np.arange(400) * DT
    z = (2.0 * t)[:, None] + np.random.default_rng(2).normal(scale=0.01, size=(400, 1))
    valid = np.ones(400, bool)
    valid[150:250] = False
    clean = z[:, 0].copy()
    z[150:250] = 1e9  # must be ignored
    out = rts_smooth(z, design, valid)
    kf = design.to_filterpy(0, z[0, 0])
    zs = [None if not ok else np.array([[v]]) for v, ok in zip(z[1:, 0], valid[1:])]
    means, covs, _, _ = kf.batch_filter(zs)
    means = np.concatenate([design.to_filterpy(0, z[0, 0]).x[None], means])
    covs = np.concatenate([design.P0[0][None], covs])
    xs, _, _, _ = kf.rts_smoother(means, covs)
    assert out[:, 0] == pytest.approx(xs[:, 0, 0], abs=1e-12)
    assert np.abs(out[150:250, 0] - 2.0 * t[150:250]).max() < 0.02  # the ramp is bridged
    assert np.abs(out[:, 0] - clean).max() < 0.05
    with pytest.raises(ValueError, match="no valid sample"):
        rts_smooth(z, design, np.zeros(400, bool))


@pytest.mark.parametrize("model, tau", [("random_walk", 0.2), ("random_walk", 0.05), ("constant_velocity", 0.2)])
def test_noise_gain_prediction_matches_simulation(model, tau):
    design = design_filter(model, DT, [VAR[0]], tau)
    if model == "random_walk":  # closed form of the first-order filter: sqrt(K / (2 - K))
        k = design.steady_gain[0, 0]
        assert design.noise_gain[0] == pytest.approx(math.sqrt(k / (2 - k)), rel=1e-9)
        assert k == pytest.approx(DT / tau, rel=0.01)  # bandwidth 1/tau
    rng = np.random.default_rng(6)
    bank = KalmanBank(design)
    z = rng.normal(scale=math.sqrt(VAR[0]), size=(120000, 1))
    out = np.array([bank.update(row) for row in z.tolist()])[int(20 * tau / DT):, 0]
    assert out.std() / math.sqrt(VAR[0]) == pytest.approx(design.noise_gain[0], rel=0.05)


def test_constant_signals_pass_exactly_and_ramps_lag_only_with_the_random_walk():
    t = np.arange(4000) * DT
    for model in MODELS:
        bank = KalmanBank(design_filter(model, DT, [1e-4, 1e-4], 0.1))
        const = [bank.update([3.25, -1.5])[0] for _ in range(100)]
        assert const == [3.25] * 100
    ramp = (0.5 * t)[:, None]
    rw = KalmanBank(design_filter("random_walk", DT, [1e-4], 0.1))
    cv = KalmanBank(design_filter("constant_velocity", DT, [1e-4], 0.1))
    lag_rw = ramp[-1, 0] - [rw.update(r) for r in ramp.tolist()][-1][0]
    lag_cv = ramp[-1, 0] - [cv.update(r) for r in ramp.tolist()][-1][0]
    k = rw.design.steady_gain[0, 0]
    assert lag_rw == pytest.approx(0.5 * DT * (1 - k) / k, rel=1e-6)  # velocity x time constant
    assert abs(lag_cv) < 1e-9


def test_design_rejects_bad_settings():
    with pytest.raises(ConfigError, match="unknown filter model"):
        design_filter("kalman", DT, VAR, 0.1)
    with pytest.raises(ConfigError, match="must be finite and > 0"):
        design_filter("random_walk", DT, [0.0], 0.1)
    with pytest.raises(ConfigError, match="time_constant"):
        design_filter("random_walk", DT, VAR, -1.0)
    with pytest.raises(ConfigError, match="component 'kf'"):
        WrenchFilter("kf", sigma_force=0.0, lsb_force=0.0)


@pytest.mark.parametrize("model", MODELS)
def test_time_constants_outside_the_designable_range_are_refused_cleanly(model):
    """Tiny or huge time constants (an underflowing tau^4, scipy's Riccati solver failing on subnormal
    process noise) are one ConfigError, not a numpy warning; at the edges of the range the steady gain
    still has its closed-form limit."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for tau in (1e-308, 1e-10, 1001.0 * DT * 1e3, 1e150, 1e300):
            with pytest.raises(ConfigError, match=r"time_constant = .* sample periods"):
                design_filter(model, DT, VAR, tau)
        with pytest.raises(ConfigError, match="component 'kf': time_constant"):
            WrenchFilter("kf", model=model, time_constant=1e-300)
        tau = 1e6 * DT  # the upper edge: the gain of a very slow filter, dt/tau or sqrt(2) dt/tau
        gain = design_filter(model, DT, VAR, tau).steady_gain[0, 0]
        assert gain == pytest.approx(DT / tau * (1.0 if model == "random_walk" else math.sqrt(2.0)), rel=1e-5)
        # the lower edge: a filter much faster than its samples passes each sample through
        assert design_filter(model, DT, VAR, 1e-6 * DT).steady_gain[0, 0] == pytest.approx(1.0, abs=1e-9)


class Player(Component):
    undefined_outputs = "*"  # plays NaN and inf on purpose
    """Plays rows of (fx..mz, valid, seq)."""

    stateful = False

    def __init__(self, rows):
        super().__init__("src", [], WRENCH_PORTS + ("valid", "seq"), feedthrough=False)
        self.rows = rows

    def setup(self, t0, h):
        self.k = 0

    def output(self, t):
        self.y[:] = self.rows[min(self.k, len(self.rows) - 1)]
        self.k += 1


def test_filter_component_updates_on_new_samples_predicts_through_gaps_and_smooths():
    rng = np.random.default_rng(8)
    n = 600
    clean = np.tile([1.0, 2.0, 3.0, 0.1, 0.2, 0.3], (n, 1))
    noisy = clean + rng.normal(size=(n, 6)) * 0.01
    rows = [list(noisy[k]) + [1.0, float(k + 1)] for k in range(n)]
    for k in range(200, 220):
        rows[k][6] = 0.0            # invalid samples
    for k in range(300, 310):
        rows[k][7] = rows[299][7]   # a held sample (no new seq) ...
    for k in range(310, n):
        rows[k][7] += 5.0           # ... then five skipped samples
    kf = WrenchFilter("kf", model="random_walk", time_constant=0.05, sigma_force=0.01, sigma_moment=0.01,
                      lsb_force=0.0, lsb_moment=0.0, smoother="rts")
    conns = [Connection(("src", p), ("kf", p)) for p in WRENCH_PORTS + ("valid", "seq")]
    with System([Player(rows), kf], conns, 0.0, (n - 1) * DT, DT) as system:
        result = system.run()
    valid = result.column("kf.valid")
    assert valid[200:220].tolist() == [0.0] * 20 and valid[:200].all() and valid[220:].all()
    m = kf.metrics()
    # 10 held rows, then seq jumps by 16: 15 samples were never seen
    assert m["kf.updates"] == n - 10 and m["kf.missing_samples"] == 20 + 15
    # a reference bank fed the same samples (gaps as None) gives the same output
    ref = KalmanBank(kf.design)
    expected = []
    for k in range(n):
        if 300 <= k < 310:
            expected.append(expected[-1])
            continue
        if k == 310:
            for _ in range(15):
                ref.update(None)
        expected.append(ref.update(noisy[k].tolist() if rows[k][6] else None))
    assert result.column("kf.fx") == pytest.approx(np.array(expected)[:, 0], abs=1e-13)
    smooth = kf.smoothed_on_grid()
    assert smooth.shape == (n, 6)
    filt_err = np.abs(np.column_stack([result.column(f"kf.{p}") for p in WRENCH_PORTS]) - clean)[100:].mean()
    assert np.abs(smooth - clean)[100:].mean() < 0.8 * filt_err  # smoothing beats filtering
