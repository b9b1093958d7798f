"""The F/T sensor model (hal.ftmodel) and its co-simulation component (ft_sensor)."""

import math

import numpy as np
import pytest

from hal.errors import HalConfigError
from hal.ftmodel import INT16_LIMITS, FTSensorModel
from hfcosim.cosim.component import Component
from hfcosim.cosim.master import Connection, System
from hfcosim.errors import ConfigError
from hfcosim.estimation.sensor import WRENCH_PORTS, ForceTorqueSensor

TRUE = [3.0, -17.25, 0.4, 0.012, 2.5, -0.3]


def reference_sample(true, rng, sigma, bias, lsb, limits=INT16_LIMITS):
    """The documented formula, written out: noise, bias, round half to even, clip."""
    measured = np.asarray(true) + bias + rng.normal(0.0, 1.0, 6) * sigma
    counts = np.clip(np.round(measured / lsb), *limits)
    return counts * lsb


def test_samples_follow_the_documented_formula_and_stream():
    sigma = np.array([0.05] * 3 + [0.0025] * 3)
    bias = np.array([0.1, -0.2, 0.3, 0.001, -0.002, 0.003])
    lsb = np.array([0.02] * 3 + [0.001] * 3)
    model = FTSensorModel(bias_force=bias[:3], bias_moment=bias[3:], rng=7, block=1)
    fast = FTSensorModel(bias_force=bias[:3], bias_moment=bias[3:], rng=7, block=333)
    rng = np.random.default_rng(7)
    for _ in range(500):
        expected = reference_sample(TRUE, rng, sigma, bias, lsb)
        assert np.array_equal(model.measure(TRUE[:3], TRUE[3:]).wrench, expected)
        assert fast.measure_values(TRUE)[0] == expected.tolist()
    model_block = FTSensorModel(bias_force=bias[:3], bias_moment=bias[3:], rng=7)
    block = model_block.measure_block(np.tile(TRUE, (500, 1)))[1]
    again = FTSensorModel(bias_force=bias[:3], bias_moment=bias[3:], rng=7)
    assert np.array_equal(block, np.array([again.measure(TRUE[:3], TRUE[3:]).wrench for _ in range(500)]))


def test_noise_statistics_bias_and_quantisation():
    model = FTSensorModel(sigma_force=0.05, sigma_moment=0.0025, bias_force=(0.5, 0, 0), rng=1, block=4096)
    samples = np.array([model.measure_values(TRUE)[0] for _ in range(40000)])
    err = samples - TRUE
    assert err.mean(axis=0) == pytest.approx([0.5, 0, 0, 0, 0, 0], abs=4 * 0.051 / math.sqrt(40000))
    # effective variance sigma^2 + lsb^2/12 (rounding), within 3 %
    assert err.var(axis=0) == pytest.approx(model.variance, rel=0.03)
    assert model.variance == pytest.approx([0.05 ** 2 + 0.02 ** 2 / 12] * 3 + [0.0025 ** 2 + 0.001 ** 2 / 12] * 3)
    counts = samples / model.lsb
    assert np.abs(counts - np.round(counts)).max() < 1e-9  # on the count grid


def test_rounding_clipping_saturation_and_errors():
    exact = FTSensorModel(sigma_force=0, sigma_moment=0, rng=0)
    # round half to even at the LSB: 0.01 N is half a count of 0.02 N
    assert exact.measure([0.01, 0.03, -0.01], [0.0005, 0.0015, 0.0]).counts.tolist() == [0, 2, 0, 0, 2, 0]
    big = exact.measure([700.0, 0, 0], [0, 0, 0])
    assert big.saturated and big.counts[0] == INT16_LIMITS[1] and big.wrench[0] == pytest.approx(655.34)
    rated = FTSensorModel(sigma_force=0, sigma_moment=0, force_range=10.0, rng=0)
    assert rated.measure([10.5, 0, 0], [0, 0, 0]).saturated and not rated.measure([9.5, 0, 0], [0, 0, 0]).saturated
    bad = exact.measure([math.nan, 0, 0], [0, 0, 0])
    assert bad.error and not bad.wrench.any() and not bad.counts.any()
    assert exact.measure_values([0, math.inf, 0, 0, 0, 0]) == ([0.0] * 6, False, True)
    # finite readings whose count overflows a double: saturated at the count limit on both paths
    for huge in (1e307, 1.7e308, -1.7e308):
        row = [huge, 0.0, 0.0, 0.0, 0.0, huge / 1e300]
        sample = exact.measure(row[:3], row[3:])
        assert sample.saturated and abs(int(sample.counts[0])) in (INT16_LIMITS[1], -INT16_LIMITS[0])
        assert exact.measure_values(row) == (sample.wrench.tolist(), True, False)
    ideal = FTSensorModel(sigma_force=0, sigma_moment=0, quantise=False, rng=0)
    assert ideal.measure_values(TRUE)[0] == TRUE  # passes the true wrench through
    for kwargs in (dict(sigma_force=-1), dict(counts_per_force=0), dict(sample_rate=math.nan),
                   dict(bias_force=(1, 2)), dict(count_limits=(5, 1)), dict(block=0)):
        with pytest.raises(HalConfigError):
            FTSensorModel(**kwargs)


class Source(Component):
    undefined_outputs = "*"  # plays NaN and inf on purpose
    """Plays a list of wrenches, one per step."""

    stateful = False

    def __init__(self, rows):
        super().__init__("src", [], WRENCH_PORTS, feedthrough=False)
        self.rows = rows

    def setup(self, t0, h):
        self.k = 0

    def output(self, t):
        self.y[:] = self.rows[min(self.k, len(self.rows) - 1)]
        self.k += 1


def run_sensor(sensor, rows, steps):
    conns = [Connection(("src", p), (sensor.name, p)) for p in WRENCH_PORTS]
    with System([Source(rows), sensor], conns, 0.0, steps * 1e-3, 1e-3) as system:
        result = system.run()
    return result, system


def test_component_samples_at_its_rate_and_holds_between_samples():
    rows = [[float(k), 0, 0, 0, 0, 0] for k in range(11)]
    sensor = ForceTorqueSensor("s", sigma_force=0, sigma_moment=0, quantise=False, sample_rate=500.0)
    result, _ = run_sensor(sensor, rows, 10)
    assert result.column("s.fx").tolist() == [0, 0, 2, 2, 4, 4, 6, 6, 8, 8, 10]
    assert result.column("s.seq").tolist() == [1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6]
    assert sensor.ideal and sensor.metrics()["s.samples"] == 6


def test_component_flags_non_finite_input_and_never_emits_nan():
    rows = [TRUE, [math.nan] + TRUE[1:], TRUE]
    sensor = ForceTorqueSensor("s", rng=3)
    result, _ = run_sensor(sensor, rows, 2)
    assert result.column("s.valid").tolist() == [1.0, 0.0, 1.0]
    assert np.isfinite([result.column(f"s.{p}") for p in sensor.outputs]).all()
    assert [result.column(f"s.{p}")[1] for p in WRENCH_PORTS] == [0.0] * 6
    assert sensor.metrics() == {"s.samples": 3, "s.error_samples": 1, "s.saturated_samples": 0}
    assert not sensor.ideal


def test_component_config_errors_name_the_component():
    with pytest.raises(ConfigError, match="component 'bad'"):
        ForceTorqueSensor("bad", sigma_force=-0.1)
