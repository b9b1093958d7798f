"""Importing any FMU: model exchange against co-simulation and an analytic solution, ports of
every type checked, unconnected inputs, the FMU's own log in errors and fmu.log, the Jacobi
algorithm against its recurrence, and the shipped sources rebuilt by fmpy."""

import math
import re
import zipfile

import numpy as np
import pytest

from hfcosim.cosim.builder import build_system, load_config, resolve_config
from hfcosim.cosim.component import Component
from hfcosim.cosim.master import System, parse_connection
from hfcosim.errors import ConfigError, FMUError, WiringError
from hfcosim.experiments.run import run_scenario
from hfcosim.fmu.component import FMUComponent

from conftest import ROOT

G, E, H0, RELEASE = 9.81, 0.7, 1.0, 0.25


def ball_analytic(t, max_bounces, g=G, e=E, h0=H0, release=RELEASE):
    """Height and bounce count of the ball: parabolas between impacts, v+ = -e v-."""
    if t < release:
        return h0, 0
    t_impact = release + math.sqrt(2 * h0 / g)
    if t < t_impact:
        return h0 - 0.5 * g * (t - release) ** 2, 0
    v, k = g * (t_impact - release), 0
    while True:
        k += 1
        v *= e
        if k >= max_bounces:
            return 0.0, k
        flight = 2 * v / g
        if t < t_impact + flight:
            s = t - t_impact
            return v * s - 0.5 * g * s * s, k
        t_impact += flight


def ball_phase(t, max_bounces, g=G, e=E, h0=H0, release=RELEASE):
    """The Enumeration Phase of the ball: 1 held, 2 falling, 3 rising, 4 resting."""
    if t < release:
        return 1
    _, k = ball_analytic(t, max_bounces, g, e, h0, release)
    if k >= max_bounces:
        return 4
    if k == 0:
        return 2
    t_impact = release + math.sqrt(2 * h0 / g)
    v = g * (t_impact - release)
    for _ in range(k):
        v *= e
        t_last, t_impact = t_impact, t_impact + 2 * v / g
    return 3 if v - g * (t - t_last) > 0 else 2


def scenario(components, connections=(), step=0.01, stop=3.0, **scenario_keys):
    raw = {"scenario": {"name": "t", "start_time": 0.0, "stop_time": stop, "step": step, **scenario_keys},
           "components": components, "wiring": {"connections": list(connections)}}
    return resolve_config(raw, file="t.toml", base_dir=ROOT)


@pytest.mark.parametrize("solver, tolerance", [("rk4", 1e-9), ("cvode", 1e-4)])
def test_model_exchange_ball_matches_the_analytic_solution(fmu_paths, solver, tolerance):
    """State events (bounces) and the time event (release) land where the parabolas say.

    RK4 integrates a parabola exactly and the bisection locates an impact to 1e-12 s, so
    only rounding remains; CVode runs at its relative tolerance 1e-6.
    """
    ball = FMUComponent("ball", fmu_paths["BouncingBall"], {"release_time": RELEASE},
                        solver=solver, solver_step=1e-3)
    assert ball.interface == "model_exchange"  # the only interface the FMU has
    with System([ball], [], 0.0, 3.0, 0.01,
                input_values={("ball", "held"): 0.0, ("ball", "max_bounces"): 5}) as system:
        result = system.run()
    assert result.status == "complete", result.error
    reference = np.array([ball_analytic(t, 5) for t in result.time])
    assert np.abs(result.column("ball.h") - reference[:, 0]).max() < tolerance
    assert np.array_equal(result.column("ball.bounces"), reference[:, 1])
    assert result.column("ball.resting")[-1] == 1.0
    assert ball.output_types["phase"] == "Enumeration"
    assert np.array_equal(result.column("ball.phase"), [ball_phase(t, 5) for t in result.time])
    assert result.metrics["ball.state_events"] == 5
    assert result.metrics["ball.time_events"] == 1


def test_model_exchange_arm_matches_its_co_simulation(fmu_paths):
    """The same TwoLinkArm binary: the master's RK4 on 1e-4 s substeps against fmi2DoStep's."""
    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    runs = {}
    for interface in ("co_simulation", "model_exchange"):
        arm = {**config["components"]["arm"], "interface": interface, "solver_step": 1e-4}
        with build_system({**config, "components": {**config["components"], "arm": arm}}) as system:
            runs[interface] = system.run()
        assert runs[interface].status == "complete"
    a, b = runs["co_simulation"], runs["model_exchange"]
    assert a.names == b.names
    assert np.abs(a.data - b.data).max() < 1e-9
    assert np.ptp(a.column("arm.x")) > 0.15  # the arm moved into the wall


def test_interface_choice(fmu_paths):
    arm = FMUComponent("arm", fmu_paths["TwoLinkArm"])
    assert arm.interface == "co_simulation"  # both: co-simulation
    with pytest.raises(FMUError, match="does not implement co simulation; it has model_exchange"):
        FMUComponent("ball", fmu_paths["BouncingBall"], interface="co_simulation")
    with pytest.raises(ConfigError, match="components.ball.interface"):
        scenario({"ball": {"type": "fmu", "model": "BouncingBall", "interface": "co_simulation"}})


def test_typed_ports_pass_through_the_master_and_are_type_checked(fmu_paths):
    """ball1.resting (Boolean) holds ball2; ball1.bounces (Integer) limits ball2's bounces."""
    balls = {name: {"type": "fmu", "model": "BouncingBall", "parameters": {"release_time": 0.0}}
             for name in ("ball1", "ball2")}
    balls["ball1"]["inputs"] = {"held": False, "max_bounces": 2}
    config = scenario(balls, ["ball1.resting -> ball2.held", "ball1.bounces -> ball2.max_bounces"])
    with build_system(config) as system:
        result = system.run()
    assert result.status == "complete", result.error
    t = result.time
    rest = t[np.argmax(result.column("ball1.resting") > 0)]
    h1 = np.array([ball_analytic(x, 2, release=0.0)[0] for x in t])
    assert np.abs(result.column("ball1.h") - h1).max() < 1e-9
    assert abs(rest - (math.sqrt(2 / G) * (1 + 2 * E))) < 0.011  # second impact
    h2 = result.column("ball2.h")
    after = t > rest + 0.02
    assert np.ptp(h2[after]) == 0.0  # held still once ball1 rests
    assert result.column("ball2.bounces")[-1] <= 2
    # a Boolean output into an Integer input, and an Integer output into a Real one
    for wrong, types in (("ball1.resting -> ball2.max_bounces", "is Boolean, input ball2.max_bounces is Integer"),
                         ("ball1.bounces -> ball2.held", "is Integer, input ball2.held is Boolean"),
                         ("ball1.phase -> ball2.max_bounces", "is Enumeration, input ball2.max_bounces is Integer")):
        cfg = scenario({**balls, "ball2": {**balls["ball2"], "use_start": True}}, [wrong])
        with pytest.raises(ConfigError, match=f"wiring.connections\\[0\\]: connection .*{types}"):
            build_system(cfg)


def test_unconnected_inputs(fmu_paths, tmp_path):
    ball = {"type": "fmu", "model": "BouncingBall", "parameters": {"release_time": 0.0}}
    with pytest.raises(WiringError, match=r"unwired input\(s\): ball.held, ball.max_bounces; .*use_start"):
        build_system(scenario({"ball": ball}))
    # the model's start values: held = false, max_bounces = 1000000
    config = scenario({"ball": {**ball, "use_start": True}}, stop=1.0)
    outcome = run_scenario(config, tmp_path / "start", plots=False)
    assert outcome.status == "complete"
    assert outcome.metrics["unconnected_inputs"] == {"ball.held": 0.0, "ball.max_bounces": 1000000.0}
    # a value given in the config wins over the start value
    config = scenario({"ball": {**ball, "use_start": True, "inputs": {"max_bounces": 1}}})
    with build_system(config) as system:
        result = system.run()
    assert result.column("ball.bounces")[-1] == 1.0
    assert result.metrics["unconnected_inputs"] == {"ball.max_bounces": 1.0, "ball.held": 0.0}
    with pytest.raises(ConfigError, match="components.ball.inputs.speed: ball has no input 'speed'"):
        build_system(scenario({"ball": {**ball, "inputs": {"speed": 1.0}}}))


def test_the_fmus_own_reason_is_in_the_error_and_in_fmu_log(fmu_paths, tmp_path):
    ball = {"type": "fmu", "model": "BouncingBall", "inputs": {"held": False, "max_bounces": -1}}
    outcome = run_scenario(scenario({"ball": ball}), tmp_path, plots=False)
    assert outcome.status == "failed"
    assert "fmi2SetInteger of ball failed (Error)" in outcome.error
    assert "max_bounces must be >= 0, got -1" in outcome.error
    log = (tmp_path / "fmu.log").read_text()
    assert "ball [Error] logStatusError: max_bounces must be >= 0, got -1" in log
    # after an error the instance is terminated: further calls are refused
    comp = FMUComponent("ball", fmu_paths["BouncingBall"], {"e": 2.0})
    with pytest.raises(FMUError, match=r"fmi2ExitInitializationMode of ball failed \(Error\).*0 <= e <= 1"):
        comp.setup(0.0, 0.01)
    comp.close()


class Integrator(Component):
    """x' = -u (explicit Euler on the communication step); output x (no feedthrough)."""

    def __init__(self):
        super().__init__("plant", ["u"], ["x"], feedthrough=False)
        self.x = 1.0

    def output(self, t):
        self.y[0] = self.x

    def advance(self, t, h):
        self.x -= h * self.u[0]


class Gain(Component):
    """u = k x, direct feedthrough."""

    stateful = False

    def __init__(self, k):
        super().__init__("ctrl", ["x"], ["u"])
        self.k = k

    def output(self, t):
        self.y[0] = self.k * self.u[0]


@pytest.mark.parametrize("algorithm", ["gauss_seidel", "jacobi"])
def test_master_algorithms_follow_their_recurrence(algorithm):
    """Gauss-Seidel: x_{k+1} = x_k - h k x_k; Jacobi: the gain sees x_{k-1} (u_0 from x_0)."""
    h, k, n = 0.01, 5.0, 200
    connections = [parse_connection("plant.x -> ctrl.x"), parse_connection("ctrl.u -> plant.u")]
    with System([Integrator(), Gain(k)], connections, 0.0, n * h, h, algorithm=algorithm) as system:
        result = system.run()
    x = [1.0]
    u_prev = k * 1.0
    for _ in range(n):
        if algorithm == "gauss_seidel":
            u = k * x[-1]
        else:
            u = u_prev
            u_prev = k * x[-1]
        x.append(x[-1] - h * u)
    assert np.array_equal(result.column("plant.x"), np.array(x))


def test_algorithm_is_chosen_in_the_scenario():
    with pytest.raises(ConfigError, match="scenario.algorithm"):
        scenario({"c": {"type": "ramp", "start": [0.0, 0.0], "end": [1.0, 1.0]}}, algorithm="newton")


def test_shipped_sources_rebuild_with_fmpy_to_the_same_results(fmu_paths, tmp_path):
    """fmpy.build (CMake) compiles sources/ alone: the GUID is compiled in from guid.h."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.build import build_platform_binary

    from hfcosim.fmu.build import check_rebuild

    path = fmu_paths["Wall"]
    md = read_model_description(str(path))
    assert md.buildConfigurations[0].sourceFileSets[0].sourceFiles == ["fmi2.c", "model.c"]
    with zipfile.ZipFile(path) as archive:
        assert "sources/guid.h" in archive.namelist()
        assert md.guid in archive.read("sources/guid.h").decode()
    unzipped = tmp_path / "wall"
    with zipfile.ZipFile(path) as archive:
        archive.extractall(unzipped)
    library = next((unzipped / "binaries").rglob("Wall.*"))
    library.unlink()
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, tmp_path / "build")
    assert library.is_file()
    inputs = np.array([(0.0, 1.3, 0.0, -0.5, 0.0), (1.0, 1.1, 0.0, 0.5, 0.0)],
                      dtype=[("time", float), ("x", float), ("y", float), ("xd", float), ("yd", float)])
    ours = simulate_fmu(str(path), stop_time=1.0, output_interval=0.1, input=inputs)
    rebuilt = simulate_fmu(str(unzipped), stop_time=1.0, output_interval=0.1, input=inputs)
    assert np.abs(ours["fx"]).max() > 1.0
    assert np.array_equal(ours["fx"], rebuilt["fx"])
    assert check_rebuild("Wall") == []


def test_fmi3_builds_of_the_same_sources(fmu_paths):
    """FMI 3.0 co-simulation gives the FMI 2.0 results bit for bit; the FMI 3.0 ball (model
    exchange, Int32 and Boolean ports) follows the analytic solution and agrees with
    fmpy's own simulation of the same FMU."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.validation import validate_fmu

    from hfcosim.fmu import build as fmubuild

    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    runs = {}
    for version in (2, 3):
        comps = {k: ({**v, "fmi_version": version} if v["type"] == "fmu" else v)
                 for k, v in config["components"].items()}
        with build_system({**config, "components": comps}) as system:
            runs[version] = system.run()
            assert system["arm"].fmi3 == (version == 3)
    assert np.array_equal(runs[2].data, runs[3].data)

    path = fmubuild.fmu_path("BouncingBall", 3)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0" and md.numberOfEventIndicators == 1
    ball = FMUComponent("ball", path, {"release_time": RELEASE})
    assert ball.input_types == {"held": "Boolean", "max_bounces": "Int32"}
    with System([ball], [], 0.0, 3.0, 0.01,
                input_values={("ball", "held"): 0.0, ("ball", "max_bounces"): 5}) as system:
        result = system.run()
    reference = np.array([ball_analytic(t, 5) for t in result.time])
    assert np.abs(result.column("ball.h") - reference[:, 0]).max() < 1e-9
    assert np.array_equal(result.column("ball.bounces"), reference[:, 1])
    assert np.array_equal(result.column("ball.phase"), [ball_phase(t, 5) for t in result.time])  # via Int64
    theirs = simulate_fmu(str(path), stop_time=1.5, output_interval=0.01,
                          start_values={"release_time": RELEASE}, output=["h", "bounces"])
    with System([FMUComponent("ball", path, {"release_time": RELEASE})], [], 0.0, 1.5, 0.01,
                input_values={("ball", "held"): 0.0, ("ball", "max_bounces"): 1000000}) as system:
        ours = system.run()
    # fmpy also records at the events: take its last row at or before each grid point
    rows = np.searchsorted(theirs["time"], ours.time + 1e-9, side="right") - 1
    assert np.array_equal(ours.column("ball.bounces"), theirs["bounces"][rows])
    assert ours.column("ball.bounces")[-1] >= 2
    assert np.abs(ours.column("ball.h") - theirs["h"][rows]).max() < 1e-3  # fmpy's CVode, rtol 1e-5


@pytest.mark.parametrize("table, key, message", [
    ({"parameters": {"e": 2.0}}, "components.ball.parameters.e", "out of range; allowed: >= 0 and <= 1"),
    ({"parameters": {"g": True}}, "components.ball.parameters.g", "is not a number (Real parameter)"),
    ({"parameters": {"mass": 1.0}}, "components.ball.parameters.mass", "has no parameter 'mass'"),
    ({"inputs": {"held": "yes"}}, "components.ball.inputs.held", "is not a number or true/false"),
    ({"fmi_version": 4}, "components.ball.fmi_version", "one of 2, 3"),
])
def test_parameters_and_values_are_checked_against_the_model_description(fmu_paths, table, key, message):
    with pytest.raises(ConfigError, match=re.escape(f"{key}: ") + ".*" + re.escape(message)):
        scenario({"ball": {"type": "fmu", "model": "BouncingBall", **table}})


def test_parameters_of_the_integer_and_boolean_kinds(tmp_path, fmu_paths):
    """Integer parameters must be integral and inside the type's range; Boolean ones true/false."""
    from types import SimpleNamespace

    from hfcosim.fmu.config import _check_parameter

    int32 = SimpleNamespace(type="Int32", min=None, max=None, unit=None, description="count")
    _check_parameter(int32, "n", 7, "t.toml", "k")
    for bad, why in ((7.5, "not an integer"), (2**31, "out of range"), (True, "not a number")):
        with pytest.raises(ConfigError, match=why):
            _check_parameter(int32, "n", bad, "t.toml", "k")
    flag = SimpleNamespace(type="Boolean", min=None, max=None, unit=None, description="")
    _check_parameter(flag, "on", False, "t.toml", "k")
    with pytest.raises(ConfigError, match="not true or false"):
        _check_parameter(flag, "on", 1, "t.toml", "k")


def test_each_instance_gets_its_own_messages(fmu_paths):
    """fmpy's logging proxy holds one process-wide logger: messages are routed per instance."""
    a = FMUComponent("ball_a", fmu_paths["BouncingBall"])
    b = FMUComponent("ball_b", fmu_paths["BouncingBall"])
    try:
        for comp in (a, b):
            comp.bind(np.zeros(2), np.zeros(4))
            comp.setup(0.0, 0.01)
        a.u[a.input_index("max_bounces")] = -5.0
        with pytest.raises(FMUError, match=r"fmi2SetInteger of ball_a failed \(Error\).*got -5"):
            a.output(0.0)
        assert any("got -5" in text for _, _, text in a.log)
        assert not any("got -5" in text for _, _, text in b.log)
        with pytest.raises(FMUError, match="refused, the FMU is terminated after an error"):
            a.advance(0.0, 0.01)
        b.advance(0.0, 0.01)  # the other instance runs on
    finally:
        a.close()
        b.close()


def test_compiled_rk4_step_matches_the_python_step(fmu_paths, monkeypatch):
    """The C step of the model-exchange integrator and its Python fallback: one formula."""
    from hfcosim.fmu import _integrator

    def run():
        ball = FMUComponent("ball", fmu_paths["BouncingBall"], {"release_time": RELEASE}, solver_step=1e-3)
        with System([ball], [], 0.0, 3.0, 0.01,
                    input_values={("ball", "held"): 0.0, ("ball", "max_bounces"): 5}) as system:
            result = system.run()
            return result, ball._me.compiled

    compiled, used_c = run()
    monkeypatch.setattr(_integrator, "load", lambda: None)
    python, used_python_c = run()
    assert used_c and not used_python_c
    assert compiled.status == python.status == "complete"
    assert np.abs(compiled.data - python.data).max() < 1e-12
    assert np.array_equal(compiled.column("ball.bounces"), python.column("ball.bounces"))
