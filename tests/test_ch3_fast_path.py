"""The chapter-3 per-step path (plain floats) against the reference implementation it replaced.

``hfcosim.estimation._reference`` keeps the former code callable: the CoG estimate on numpy
arrays, the components that called the public functions and converted their results, and the
Kalman bank with its per-sample group loop. Both must agree to 1e-12 on random inputs (valid
and invalid, with the same reasons) and on every chapter-3 scenario (the recorded signals
and the kind's metrics, the offline RTS chain included).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from hfcosim.cosim.builder import build_system, load_config
from hfcosim.estimation import THESIS_CYLINDER, CylinderObject, estimate_cog
from hfcosim.estimation._reference import (
    ReferenceCogEstimator,
    ReferenceContactEstimator,
    ReferenceKalmanBank,
    estimate_cog_reference,
    use_reference,
)
from hfcosim.estimation.components import CogEstimator, ContactEstimator, WrenchFilter
from hfcosim.estimation.sensor import ForceTorqueSensor
from hfcosim.estimation.kalman import KalmanBank, design_filter
from hfcosim.experiments.kinds import ch3 as ch3_kind

TOL = 1e-12
CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs" / "ch3").glob("*.toml"))


def close(a, b, tol=TOL):
    """Recursive comparison: numbers to ``tol`` (absolute below 1, else relative), the rest equal."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(close(a[k], b[k], tol) for k in a)
    if isinstance(a, (list, tuple, np.ndarray)):
        a, b = list(np.asarray(a, dtype=object).ravel()), list(np.asarray(b, dtype=object).ravel())
        return len(a) == len(b) and all(close(x, y, tol) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            return a is b
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return abs(a - b) <= tol * max(1.0, abs(a), abs(b))
    return a == b


FIELDS = ("point", "by_right", "by_left", "by_contact_right", "by_contact_left", "axis", "lever_right",
          "lever_left", "load_right", "load_left", "separation", "moment_residual", "force_residual", "valid",
          "reason")


def random_arms(rng, k):
    """Contact points and pushing forces of a cylinder held by two arms, with noise (k contacts per arm)."""
    g = np.array([0.0, 9.8, 0.0])
    axis = np.array([rng.normal(0.1), rng.normal(0.1), 1.0])
    axis /= np.linalg.norm(axis)
    centre = rng.normal(scale=0.2, size=3)
    arms = []
    for side in (-1.0, 1.0):
        pts, frc = [], []
        for _ in range(k):
            n = np.cross(axis, rng.normal(size=3))
            n /= np.linalg.norm(n)
            pts.append(centre + side * rng.uniform(0.2, 0.4) * axis + 0.0825 * n + rng.normal(scale=1e-3, size=3))
            frc.append(rng.uniform(1.0, 20.0) * n + rng.normal(scale=0.2, size=3))
        arms += [np.array(pts), np.array(frc)]
    return arms, g


@pytest.mark.parametrize("k", [1, 2])
def test_cog_estimate_equals_the_numpy_reference_on_random_inputs(k):
    rng = np.random.default_rng(k)
    cylinders = (THESIS_CYLINDER, CylinderObject(0.0825), CylinderObject(0.0825, 3.8, 0.5, None))
    invalid = 0
    for i in range(300):
        (p_r, f_r, p_l, f_l), g = random_arms(rng, k)
        if i % 10 == 1:
            f_l = f_l * 1e-9                              # below min_force
        if i % 10 == 2:
            p_r = p_r.copy()
            p_r[0, 1] = np.nan                            # not finite
        if i % 10 == 3:
            p_l, f_l = p_r, f_r                           # no separation
        cyl = cylinders[i % 3]
        args = [x.tolist() if i % 2 else x for x in (p_r, f_r, p_l, f_l)]
        new = estimate_cog(*args, cyl, gravity=g, min_force=1e-3)
        ref = estimate_cog_reference(*args, cyl, gravity=g, min_force=1e-3)
        invalid += not ref.valid
        for name in FIELDS:
            assert close(getattr(new, name), getattr(ref, name)), (i, name, getattr(new, name), getattr(ref, name))
    assert 50 < invalid < 250  # both branches exercised


def test_cog_estimate_rejects_malformed_input_as_the_reference():
    good = [[0.0, 0.0, -0.3]], [[0.0, 5.0, 0.0]], [[0.0, 0.0, 0.3]], [[0.0, 5.0, 0.0]]
    cases = [
        (good[0], [[0.0, 5.0, 0.0], [0.0, 1.0, 0.0]], good[2], good[3]),   # 1 point, 2 forces
        ([[0.0, 0.0]], good[1], good[2], good[3]),                         # shape
        (good[0], good[1], [["a", "b", "c"]], good[3]),                    # type
        (good[0], good[1], good[2], [[0.0, math.inf, 0.0]]),               # not finite
        ([[1e300, 0.0, 0.0]], [[1e300, 1e300, 0.0]], good[2], good[3]),    # overflow
    ]
    for args in cases:
        new = estimate_cog(*args, THESIS_CYLINDER, gravity=(0.0, 9.8, 0.0))
        ref = estimate_cog_reference(*args, THESIS_CYLINDER, gravity=(0.0, 9.8, 0.0))
        assert not new.valid and new.reason == ref.reason, (args, new.reason, ref.reason)


def random_wrench(rng):
    f = rng.normal(scale=8.0, size=3) + (0.0, 6.0, 0.0)
    m = rng.normal(scale=1.0, size=3)
    return f.tolist() + m.tolist()


@pytest.mark.parametrize("contacts", [1, 2])
@pytest.mark.parametrize("arm", ["right", "left"])
def test_contact_component_equals_the_reference_on_random_wrenches(contacts, arm):
    rng = np.random.default_rng(contacts + 7 * (arm == "left"))
    new = ContactEstimator("c", arm, contacts=contacts)
    ref = ReferenceContactEstimator("c", arm, contacts=contacts)
    outcomes = set()
    for i in range(400):
        w = random_wrench(rng)
        q = (rng.normal(scale=1.0, size=5)).tolist()
        if i % 25 == 3:
            w[4] = math.nan
        if i % 25 == 4:
            w = [1e-3 * v for v in w]
        if i % 25 == 5:
            q[2] = math.inf
        a, b = new.estimate(w, q), ref.estimate(w, q)
        outcomes.add(b[0])
        assert a[0] == b[0] and a[1] == b[1], (i, a, b)
        assert close(a[2], b[2]) and close(a[3], b[3]), (i, a, b)
    assert outcomes == {True, False}


@pytest.mark.parametrize("contacts", [1, 2])
def test_cog_component_equals_the_reference(contacts):
    rng = np.random.default_rng(10 + contacts)
    new, ref = CogEstimator("g", contacts=contacts), ReferenceCogEstimator("g", contacts=contacts)
    outcomes = set()
    for i in range(300):
        (p_r, f_r, p_l, f_l), _ = random_arms(rng, contacts)
        right = np.hstack([p_r, f_r]).ravel().tolist()
        left = np.hstack([p_l, f_l]).ravel().tolist()
        if i % 20 == 1:
            left[3] = math.nan
        if i % 20 == 2:
            right = [1e-3 * v for v in right]
        a, b = new.estimate(right, left), ref.estimate(right, left)
        outcomes.add(b[0])
        assert a[0] == b[0] and a[1] == b[1] and close(a[2], b[2]), (i, a, b)
    assert outcomes == {True, False}


@pytest.mark.parametrize("model", ["random_walk", "constant_velocity"])
@pytest.mark.parametrize("gaps", [(), (300,), (2500, 2501, 2502, 9000)])
def test_kalman_bank_equals_the_reference_with_gaps(model, gaps):
    """Gaps before, during and after convergence; a reset; the precomputed gains and the recursion."""
    var = [0.05 ** 2 + 0.02 ** 2 / 12] * 3 + [0.0025 ** 2 + 0.001 ** 2 / 12] * 3
    design = design_filter(model, 1e-3, var, 0.2 if model == "random_walk" else 0.05)
    new, ref = KalmanBank(design), ReferenceKalmanBank(design)
    rng = np.random.default_rng(3)
    lazy = steady = 0
    for k in range(12000):
        if k == 11000:
            assert ref.steps_to_converge is not None
            new.reset()
            ref.reset()
        z = (rng.normal(size=6) * np.sqrt(var) + np.sin(1e-3 * k) * np.arange(1, 7)).tolist()
        missing = k in (0, 1) or k in gaps
        a = new.update(None if missing else z)
        b = ref.update(None if missing else z)
        lazy += new._lazy
        steady += new._steady is not None
        assert close(a, b), (k, a, b)
        assert new.converged == ref.converged and new.steps_to_converge == ref.steps_to_converge, k
    assert lazy > 500 and steady > 500  # both shortcuts ran


def short_run(path, reference):
    config = load_config(path)
    config["scenario"]["stop_time"] = 2.6 if "lift" in path.stem else 1.3  # the lift starts at 2 s
    system = build_system(config)
    changed = use_reference(system) if reference else []
    with system:
        result = system.run()
        assert result.status == "complete", result.error
        metrics = ch3_kind.metrics(config, system, result)
        # estimators whose compiled step computed most outputs (they are valid on nearly every step)
        kernels = [c.name for c in system.components if getattr(c, "kernel_steps", 0) > 0.9 * result.steps]
        # sensors and filters on the compiled step (the filters leave few steps to the Python path)
        kernels += [c.name for c in system.components if isinstance(c, (ForceTorqueSensor, WrenchFilter))
                    and c._ck is not None and getattr(c, "python_steps", 0) < 0.1 * result.steps]
    return result, metrics, changed, kernels


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_ch3_scenario_equals_the_reference(path):
    new, new_metrics, _, new_kernels = short_run(path, reference=False)
    ref, ref_metrics, changed, ref_kernels = short_run(path, reference=True)
    assert any(c.startswith("cog") for c in changed) and any(c.startswith("contact") for c in changed)
    system = build_system(load_config(path))
    compiled = [c.name for c in system.components if isinstance(c, (ContactEstimator, CogEstimator, WrenchFilter,
                                                                     ForceTorqueSensor))]
    assert any(isinstance(c, ForceTorqueSensor) for c in system.components)
    assert any(isinstance(c, WrenchFilter) for c in system.components)
    assert ref_kernels == [] and sorted(new_kernels) == sorted(compiled), (ref_kernels, new_kernels, compiled)
    assert new.names == ref.names
    for name in new.names:
        np.testing.assert_allclose(new.column(name), ref.column(name), rtol=TOL, atol=TOL, err_msg=name)
    assert close(new_metrics, ref_metrics), (new_metrics, ref_metrics)
    assert close(new.metrics, ref.metrics), (new.metrics, ref.metrics)
    assert ref.column("cog_kf.valid")[-1] == 1.0


# -- the compiled step ----------------------------------------------------------------------


def bound(component):
    component.bind(np.zeros(len(component.inputs)), np.zeros(len(component.outputs)))
    component.setup(0.0, 1e-3)
    return component


def contact_inputs(rng, i, q):
    u = random_wrench(rng) + [1.0] + list(q)
    if i % 30 == 3:
        u[4] = math.nan          # not finite: the Python path names it
    if i % 30 == 4:
        u = [1e-3 * v for v in u[:6]] + u[6:]   # below min_force
    if i % 30 == 5:
        u[6] = 0.0               # input flagged invalid
    return u


@pytest.mark.parametrize("contacts", [1, 2])
def test_compiled_contact_step_equals_the_reference_outputs(contacts):
    new = bound(ContactEstimator("c", "right", contacts=contacts, kernel="c"))
    ref = bound(ReferenceContactEstimator("c", "right", contacts=contacts, kernel="python"))
    assert new._ck is not None and ref._ck is None
    rng = np.random.default_rng(20 + contacts)
    q = rng.normal(size=5).tolist()
    for i in range(600):
        if i % 50 == 0:
            q = rng.normal(size=5).tolist()        # a new posture: the kernel asks for the poses
        new.u[:] = ref.u[:] = contact_inputs(rng, i, q)
        new.output(i * 1e-3)
        ref.output(i * 1e-3)
        np.testing.assert_allclose(new.y, ref.y, rtol=TOL, atol=TOL, err_msg=str(i))
    assert new.metrics() == ref.metrics() and ref.metrics()["c.invalid_samples"] > 40


@pytest.mark.parametrize("contacts", [1, 2])
def test_compiled_cog_step_equals_the_reference_outputs(contacts):
    new = bound(CogEstimator("g", contacts=contacts, kernel="c"))
    ref = bound(ReferenceCogEstimator("g", contacts=contacts, kernel="python"))
    assert new._ck is not None and ref._ck is None
    rng = np.random.default_rng(30 + contacts)
    for i in range(600):
        (p_r, f_r, p_l, f_l), _ = random_arms(rng, contacts)
        right = np.hstack([p_r, f_r]).ravel().tolist()
        left = np.hstack([p_l, f_l]).ravel().tolist()
        r_valid = l_valid = 1.0
        if i % 20 == 1:
            left[3] = math.nan
        if i % 20 == 2:
            right = [1e-3 * v for v in right]
        if i % 20 == 3:
            l_valid = 0.0
        new.u[:] = ref.u[:] = right + [r_valid] + left + [l_valid]
        new.output(i * 1e-3)
        ref.output(i * 1e-3)
        np.testing.assert_allclose(new.y, ref.y, rtol=TOL, atol=TOL, err_msg=str(i))
    assert new.metrics() == ref.metrics() and ref.metrics()["g.invalid_samples"] > 60


def test_without_a_compiler_the_estimators_fall_back_with_one_line(monkeypatch, capsys):
    from hfcosim.errors import CompilerNotFoundError, ConfigError
    from hfcosim.estimation import _kernel
    from hfcosim.fmu import compiler

    def no_compiler():
        raise CompilerNotFoundError("no C compiler found (tried cc, gcc, clang)")

    monkeypatch.setattr(compiler, "find_compiler", no_compiler)
    monkeypatch.setattr(_kernel, "_TRIED", False)
    monkeypatch.setattr(_kernel, "_LIBRARY", None)
    auto = bound(ContactEstimator("c", "left", contacts=2))
    cog = bound(CogEstimator("g", contacts=2))
    assert auto._ck is None and cog._ck is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no C compiler found" in err and "Python path" in err
    with pytest.raises(ConfigError, match='kernel = "c"'):
        bound(CogEstimator("g", contacts=1, kernel="c"))
    assert capsys.readouterr().err == ""  # said once per process
    ref = bound(ReferenceContactEstimator("c", "left", contacts=2, kernel="python"))
    rng = np.random.default_rng(5)
    q = rng.normal(size=5).tolist()
    for i in range(50):
        auto.u[:] = ref.u[:] = contact_inputs(rng, i, q)
        auto.output(0.0)
        ref.output(0.0)
        np.testing.assert_allclose(auto.y, ref.y, rtol=TOL, atol=TOL)


def test_the_kernel_layout_matches_the_library():
    from hfcosim.estimation import _kernel
    lib = _kernel.compile_library()
    assert lib is not None and _kernel.layout_mismatches(lib) == []


def test_ideal_sensor_pass_through_equals_the_sensor_model():
    from hal.ftmodel import FTSensorModel

    options = dict(sigma_force=0.0, sigma_moment=0.0, quantise=False)
    sensor = bound(ForceTorqueSensor("s", **options))
    ranged = bound(ForceTorqueSensor("r", **options, force_range=5.0))   # rated range: the model decides
    model = FTSensorModel(**options, block=1024)
    assert sensor._pass and not ranged._pass
    rng = np.random.default_rng(8)
    for i in range(300):
        u = (rng.normal(scale=10.0, size=6)).tolist()
        if i % 10 == 1:
            u[2] = math.nan
        if i % 10 == 2:
            u[5] = -math.inf
        if i % 10 == 3:
            u = [1e308, 1e308, -0.0, 0.0, 1e308, 1e308]   # the sum overflows, each value is finite
        sensor.u[:] = ranged.u[:] = u
        sensor.output(i * 1e-3)
        ranged.output(i * 1e-3)
        wrench, saturated, error = model.measure_values(u)
        expected = wrench + [0.0 if error else 1.0, float(i + 1), 1.0 if saturated else 0.0]
        assert sensor.y.tolist() == expected, (i, sensor.y.tolist(), expected)
    assert sensor.metrics() == {"s.samples": 300, "s.error_samples": 60, "s.saturated_samples": 0}


# -- the compiled F/T sensor and wrench filter ------------------------------------------------


def sensor_inputs(rng, i):
    u = (rng.normal(scale=20.0, size=6) * np.array([1, 1, 1, 0.05, 0.05, 0.05])).tolist()
    if i % 37 == 1:
        u[3] = math.nan            # error sample: zero counts, the noise row is used all the same
    if i % 37 == 2:
        u[1] = math.inf
    if i % 23 == 5:
        u[0] = 900.0               # beyond the 16-bit count range at 50 counts/N: clipped
    if i % 29 == 7:
        u[4] = -0.5 * (i % 3)      # beyond the rated moment range (when set)
    if i % 41 == 3:
        u[2] = 0.01 + 0.5 / 50.0   # near a half count
    if i % 2:
        u[5] = 0.125 * (i % 7)     # exact half counts at 4 counts/(N m) without noise: round half to even
    return u


@pytest.mark.parametrize("options", [
    dict(),                                                        # the defaults: noise, counts, int16
    dict(sigma_force=0.3, bias_force=[0.1, -0.2, 0.3], bias_moment=[0.01, 0.0, -0.01], force_range=300.0,
         moment_range=0.4, block=7),                               # a block boundary every 7 samples
    dict(sigma_force=0.0, sigma_moment=0.0, quantise=False, moment_range=0.4),   # ideal, with a rated range
    dict(quantise=False, count_limits=None),
    dict(sigma_moment=0.0, counts_per_force=3.0, count_limits=(-100, 100), sample_rate=400.0),
    dict(sigma_moment=0.0, counts_per_moment=4.0),
])
def test_compiled_sensor_equals_the_python_path_bit_for_bit(options):
    """Same noise numbers in the same order (across blocks and a second run), rounding, clipping, errors."""
    options = {"rng": 11, **options}
    new = bound(ForceTorqueSensor("s", kernel="c", **options))
    ref = bound(ForceTorqueSensor("s", kernel="python", **options))
    assert new._ck is not None and ref._ck is None
    rng = np.random.default_rng(4)
    for run in range(2):
        if run:   # the generator goes on; the rows the compiled step drew ahead are used first
            new.setup(0.0, 1e-3)
            ref.setup(0.0, 1e-3)
        for i in range(1500):
            new.u[:] = ref.u[:] = sensor_inputs(rng, i)
            t = i * 1e-3 + 1e-4 * (i % 3)   # steps off the sample clock hold the last sample
            new.output(t)
            ref.output(t)
            assert new.y.tolist() == ref.y.tolist(), (run, i, new.y.tolist(), ref.y.tolist())
        assert new.metrics() == ref.metrics()
    metrics = ref.metrics()
    assert metrics["s.error_samples"] > 0 and 0 < metrics["s.samples"] <= 1500


def test_compiled_sensor_draws_the_stream_of_one_sample_at_a_time():
    """The block of the compiled step gives the numbers of ``FTSensorModel.measure`` drawn one sample at a time."""
    from hal.ftmodel import FTSensorModel
    sensor = bound(ForceTorqueSensor("s", kernel="c", rng=5))
    model = FTSensorModel(rng=5, block=1)
    rng = np.random.default_rng(6)
    for i in range(2100):   # over two blocks of 1024
        u = rng.normal(scale=5.0, size=6).tolist()
        sensor.u[:] = u
        sensor.output(i * 1e-3)
        sample = model.measure(u[:3], u[3:])
        assert sensor.y[:6].tolist() == sample.wrench.tolist(), i
        assert sensor.y[8] == float(sample.saturated)


def filter_inputs(rng, i, seq, gaps):
    """Sensor samples: mostly one new sample a step, some held steps; with ``gaps`` skipped, invalid and NaN
    samples (none between 1202 and 4949: the recursion converges there)."""
    if i % 5 != 2:
        seq += 1.0
    if gaps and i in (1200, 1201, 5500):
        seq += 3.0                                 # skipped samples
    z = (rng.normal(size=6) * [0.05, 0.05, 0.05, 0.0025, 0.0025, 0.0025] + np.sin(1e-3 * i)).tolist()
    valid = 0.0 if gaps and i in (300, 5200, 5201) else 1.0
    if gaps and i in (4950, 5800):
        z[2] = math.nan
    return z + [valid, seq], seq


@pytest.mark.parametrize("model", ["random_walk", "constant_velocity"])
@pytest.mark.parametrize("smoother", ["none", "rts"])
def test_compiled_wrench_filter_equals_the_reference(model, smoother, monkeypatch):
    """Holds, gaps, invalid samples, convergence, the end of the gain sequence (the gap-free second run), full
    smoother logs."""
    from hfcosim.estimation import _kernel
    from hfcosim.estimation._reference import ReferenceWrenchFilter
    monkeypatch.setattr(_kernel, "LOG_ROWS", 333)   # the logs fill up many times
    tau = 0.2 if model == "random_walk" else 0.05
    new = bound(WrenchFilter("f", model=model, time_constant=tau, smoother=smoother, kernel="c"))
    ref = bound(ReferenceWrenchFilter("f", model=model, time_constant=tau, smoother=smoother))
    assert new._ck is not None and ref._ck is None
    rng = np.random.default_rng(9)
    for run in range(2):
        if run:
            new.setup(0.0, 1e-3)
            ref.setup(0.0, 1e-3)
        seq = 0.0
        for i in range(6000 - 2000 * run):
            u, seq = filter_inputs(rng, i, seq, gaps=run == 0)
            new.u[:] = ref.u[:] = u
            new.output(i * 1e-3)
            ref.output(i * 1e-3)
            np.testing.assert_allclose(new.y, ref.y, rtol=TOL, atol=TOL, err_msg=f"{run} {i}")
        assert close(new.metrics(), ref.metrics()), (new.metrics(), ref.metrics())
        if smoother == "rts":
            np.testing.assert_allclose(new.smoothed_on_grid(), ref.smoothed_on_grid(), rtol=TOL, atol=TOL)
        if run == 0:  # converged, with gaps; the compiled step ran nearly every step
            assert ref.metrics()["f.steps_to_converge"] is not None and ref.metrics()["f.missing_samples"] > 10
        else:
            assert ref.metrics()["f.steps_to_converge"] is not None and ref.metrics()["f.missing_samples"] == 0
            assert 0 < new.python_steps < 0.05 * 6000, new.python_steps


def test_without_a_compiler_the_sensor_and_the_filter_fall_back(monkeypatch):
    from hfcosim.errors import CompilerNotFoundError, ConfigError
    from hfcosim.estimation import _kernel
    from hfcosim.fmu import compiler

    def no_compiler():
        raise CompilerNotFoundError("no C compiler found (tried cc, gcc, clang)")

    monkeypatch.setattr(compiler, "find_compiler", no_compiler)
    monkeypatch.setattr(_kernel, "_TRIED", False)
    monkeypatch.setattr(_kernel, "_LIBRARY", None)
    sensor, filt = bound(ForceTorqueSensor("s", rng=3)), bound(WrenchFilter("f"))
    assert sensor._ck is None and filt._ck is None
    for make in (lambda: ForceTorqueSensor("s", kernel="c"), lambda: WrenchFilter("f", kernel="c")):
        with pytest.raises(ConfigError, match='kernel = "c"'):
            bound(make())
    reference = bound(ForceTorqueSensor("r", rng=3, kernel="python"))
    rng = np.random.default_rng(2)
    for i in range(100):
        sensor.u[:] = reference.u[:] = sensor_inputs(rng, i)
        sensor.output(i * 1e-3)
        reference.output(i * 1e-3)
        filt.u[:] = sensor.y[:8]
        filt.output(i * 1e-3)
        assert sensor.y.tolist() == reference.y.tolist()
    assert filt.metrics()["f.updates"] == 100


@pytest.mark.parametrize("arm", ["right", "left"])
def test_compiled_arm_poses_equal_the_python_chain(arm):
    """The compiled chain (new joint angles while the arms move) gives the pose block of ``_poses`` bit for bit."""
    est = bound(ContactEstimator("c", arm, contacts=2, kernel="c", sensor_roll=0.3, shoulder_offset=7.5,
                                 links=(0.21, 0.1, 0.12, 0.11, 0.045, 0.07)))
    ck = est._ck
    rng = np.random.default_rng(12)
    for _ in range(200):
        q = tuple(rng.normal(scale=1.5, size=5).tolist())
        est.u[7:12] = q
        ck.poses(*ck.pose_args)
        est._q = None
        est._poses(q)
        assert ck.params[11:41].tolist() == list(est._poses_cache[4]), q
