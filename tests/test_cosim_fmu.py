"""The master driving the FMUs: model agreement, feedthrough from ModelStructure,
bad FMU files, and the impedance_wall scenario against its analytic prediction."""

import math
import zipfile

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hfcosim.cosim.builder import load_config
from hfcosim.cosim.component import Component
from hfcosim.fmu.component import FMUComponent
from hfcosim.cosim.master import Connection, System, parse_connection
from hfcosim.errors import ConfigError, FMUError, WiringError
from hfcosim.models import TwoLinkArm
from hfcosim.experiments.run import run_scenario

from conftest import ROOT

ARM = dict(m1=1.3, m2=0.8, L1=0.9, L2=0.7, lc1=0.4, lc2=0.3, I1=0.09, I2=0.04,
           gravity=9.81, damping=0.05)


class TorqueSource(Component):
    """tau(t) = a sin(w t) + b, f(t) = c cos(w t), sampled at t_k and held."""

    stateful = False

    def __init__(self):
        super().__init__("src", [], ["tau1", "tau2", "fx", "fy"], feedthrough=False)

    @staticmethod
    def value(t):
        return np.array([2.0 * math.sin(3 * t) + 4.0, 0.5 * math.cos(2 * t), 1.5 * math.cos(t), -0.7])

    def output(self, t):
        self.y[:] = self.value(t)


class Gain(Component):
    stateful = False

    def __init__(self, name):
        super().__init__(name, ["u"], ["y"])

    def output(self, t):
        self.y[0] = 0.0 * self.u[0]


def conn(text):
    return parse_connection(text)


def test_python_model_matches_fmu_under_same_torque(fmu_paths):
    """Max joint error < 1e-6 rad over 2 s, with gravity, damping and an external force."""
    h, stop = 0.01, 2.0
    q0 = (0.3, -0.6)
    arm = FMUComponent("arm", fmu_paths["TwoLinkArm"], {**ARM, "q1_0": q0[0], "q2_0": q0[1],
                                                        "qd1_0": 0.5, "qd2_0": -0.2})
    conns = [conn(f"src.{p} -> arm.{p}") for p in ("tau1", "tau2", "fx", "fy")]
    with System([TorqueSource(), arm], conns, 0.0, stop, h) as system:
        res = system.run()
    model = TwoLinkArm(**ARM)
    state = np.array([q0[0], q0[1], 0.5, -0.2])
    ref = [state.copy()]
    for k in range(int(round(stop / h))):
        u = TorqueSource.value(k * h)
        sol = solve_ivp(lambda t, s: np.r_[s[2:], model.forward_dynamics(s[:2], s[2:], u[:2], u[2:])],
                        (k * h, (k + 1) * h), state, method="DOP853", rtol=1e-12, atol=1e-12)
        state = sol.y[:, -1]
        ref.append(state.copy())
    ref = np.array(ref)
    err = np.abs(np.column_stack([res.column("arm.q1"), res.column("arm.q2")]) - ref[:, :2]).max()
    assert err < 1e-6
    # and the outputs the FMU derives from the state agree with the model
    k = len(ref) // 2
    x, y = model.fk(ref[k, :2])
    assert res.column("arm.x")[k] == pytest.approx(x, abs=1e-6)
    assert res.column("arm.kinetic_energy")[k] == pytest.approx(
        model.kinetic_energy(ref[k, :2], ref[k, 2:]), rel=1e-6)


def test_feedthrough_comes_from_model_structure(fmu_paths):
    wall = FMUComponent("wall", fmu_paths["Wall"])
    arm = FMUComponent("arm", fmu_paths["TwoLinkArm"])
    assert set(wall.feedthrough["fx"]) == {"x", "y", "xd", "yd"}
    assert all(not deps for deps in arm.feedthrough.values())
    # wall.fx -> g -> wall.x is an algebraic loop ...
    loop = [conn("wall.fx -> g.u"), conn("g.y -> wall.x"), conn("g.y -> wall.y"),
            conn("g.y -> wall.xd"), conn("g.y -> wall.yd")]
    with pytest.raises(WiringError, match=r"algebraic loop: .*wall\.fx"):
        System([wall, Gain("g")], loop, 0, 1, 0.1)
    # ... and a one-step delay breaks it
    delayed = [Connection(("wall", "fx"), ("g", "u"), delay=1)] + loop[1:]
    System([wall, Gain("g")], delayed, 0, 1, 0.1).close()
    # through the arm (outputs are states) a loop is not algebraic
    through_arm = [conn("arm.x -> g.u"), conn("g.y -> arm.fx"), conn("g.y -> arm.fy"),
                   conn("g.y -> arm.tau1"), conn("g.y -> arm.tau2")]
    System([arm, Gain("g")], through_arm, 0, 1, 0.1).close()


def test_bad_fmu_files_give_fmu_errors(tmp_path, fmu_paths):
    with pytest.raises(FMUError, match="FMU file not found"):
        FMUComponent("x", tmp_path / "missing.fmu")
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    with pytest.raises(FMUError, match="not a zip archive"):
        FMUComponent("x", junk)
    no_md = tmp_path / "empty.fmu"
    with zipfile.ZipFile(no_md, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(FMUError, match="cannot read modelDescription.xml"):
        FMUComponent("x", no_md)
    no_binary = tmp_path / "nobin.fmu"
    with zipfile.ZipFile(fmu_paths["Wall"]) as src, zipfile.ZipFile(no_binary, "w") as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    comp = FMUComponent("x", no_binary)
    with pytest.raises(FMUError, match="cannot load the FMU binary"):
        comp.setup(0.0, 0.1)
    with pytest.raises(ConfigError, match="has no parameter 'mass'"):
        FMUComponent("x", fmu_paths["Wall"], {"mass": 1.0})


def test_fmu_parameter_out_of_declared_range_is_a_config_error(tmp_path):
    text = (ROOT / "configs" / "impedance_wall.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("m1 = 1.0, m2 = 1.0, L1", "m1 = -1.0, m2 = 1.0, L1", 1))
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    assert info.value.key == "components.arm.parameters.m1"
    assert str(info.value).startswith(str(bad)) and "out of range" in str(info.value)
    bad.write_text(text.replace("ke = 375.0", "stiffness = 375.0"))
    with pytest.raises(ConfigError, match=r"components\.wall\.parameters\.stiffness: FMU 'Wall' "
                                          r"has no parameter"):
        load_config(bad)


@pytest.fixture(scope="module")
def impedance_run(tmp_path_factory):
    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    out = tmp_path_factory.mktemp("impedance_wall")
    return config, run_scenario(config, out)


def test_impedance_wall_force_settles_to_series_stiffness_prediction(impedance_run):
    config, outcome = impedance_run
    m = outcome.metrics
    kd = config["components"]["ctrl"]["Kd"][0]
    wall = config["components"]["wall"]["parameters"]
    depth = config["components"]["centre"]["end"][0] - wall["c"]
    # independent of the code's own formula: two springs in series along x
    expected = depth * wall["ke"] * kd / (wall["ke"] + kd)
    assert m["predicted_contact_force_N"] == pytest.approx(expected, rel=1e-12)
    assert m["steady_contact_force_N"] == pytest.approx(expected, rel=1e-3)
    assert m["max_penetration_m"] == pytest.approx(expected / wall["ke"], rel=0.05)
    assert m["status"] == "complete" and m["steps"] == 5000 and m["realtime_factor"] > 0
    for name in ("results.csv", "metrics.json", "config.toml", "trajectory.png", "contact_force.png"):
        assert (outcome.outdir / name).stat().st_size > 0


def test_impedance_wall_free_motion_follows_the_target_impedance(impedance_run):
    """Before contact, x obeys Md xdd + Dd xd + Kd (x - xc) = 0 (eq. 2.4.1 with fe = 0)."""
    config, outcome = impedance_run
    data = np.genfromtxt(outcome.outdir / "results.csv", delimiter=",", names=True)
    t, x, xc = data["time"], data["armx"], data["centrex"]
    free = data["wallpenetration"] == 0
    end = np.argmax(~free)  # first contact sample
    ctrl = config["components"]["ctrl"]
    md, dd, kd = ctrl["Md"][0], ctrl["Dd"][0], ctrl["Kd"][0]
    sol = solve_ivp(lambda s, z: [z[1], (-dd * z[1] - kd * (z[0] - np.interp(s, t, xc))) / md],
                    (0, t[end - 1]), [x[0], 0.0], t_eval=t[:end], rtol=1e-10, atol=1e-12,
                    max_step=1e-3)
    err = np.abs(sol.y[0] - x[:end]).max()
    travel = np.ptp(x[:end])
    assert travel > 0.15  # the arm really moved
    assert err < 2e-3 * travel  # sampled (1 ms, zero-order hold) vs continuous impedance
