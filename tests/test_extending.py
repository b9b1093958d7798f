"""User code without editing the package: component types and scenario kinds by import
path and by entry points of an installed distribution; the Python API against the CLI."""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import hfcosim
from conftest import ROOT
from hfcosim.cosim import Component
from hfcosim.cosim.registry import COMPONENTS
from hfcosim.errors import ConfigError

GAIN = '''
from hfcosim.config import Field
from hfcosim.cosim import Component


class Gain(Component):
    """y = k u, a static gain.

    Ports
    -----
    inputs : u (any unit).
    outputs : y (the unit of u times that of k).
    """

    stateful = False
    config_schema = {"k": Field(float, 1.0, doc="gain")}

    def __init__(self, name, k):
        super().__init__(name, ["u"], ["y"], feedthrough=True)
        self.k = k

    @classmethod
    def from_config(cls, name, cfg, context):
        return cls(name, cfg["k"])

    def output(self, t):
        self.y[0] = self.k * self.u[0]


class NotAComponent:
    pass
'''

KIND = '''
"""A user kind: the peak of the gain's output."""


def check(config, system):
    if "gain" not in {c.name for c in system.components}:
        from hfcosim.errors import ConfigError
        raise ConfigError("kind 'peak' needs a component named gain", key="components")


def metrics(config, system, result):
    return {"peak_gain_output": float(abs(result.column("gain.y")).max())}


def plots(config, system, result, outdir):
    return []
'''

SCENARIO = '''
[scenario]
name = "user_gain"
kind = "{kind}"
stop_time = 0.5
step = 0.01

[components.centre]
type = "ramp"
start = [0.0, 0.0]
end = [2.0, 0.0]
t_start = 0.0
duration = 0.5

[components.gain]
type = "{type}"
k = 3.0

[wiring]
connections = ["centre.x -> gain.u"]
'''


@pytest.fixture
def site(tmp_path):
    """A folder holding package ``mylab`` and, as if pip-installed, its dist-info with entry points."""
    site = tmp_path / "site"
    (site / "mylab").mkdir(parents=True)
    (site / "mylab" / "__init__.py").write_text("")
    (site / "mylab" / "controllers.py").write_text(GAIN)
    (site / "mylab" / "kinds.py").write_text(KIND)
    dist = site / "mylab-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mylab\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(textwrap.dedent("""\
        [hfcosim.components]
        gain = mylab.controllers:Gain

        [hfcosim.kinds]
        peak = mylab.kinds
        """))
    return site


def _cli(site, *args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    return subprocess.run([sys.executable, "-m", "hfcosim", *args], capture_output=True, text=True,
                          env=env, cwd=cwd or ROOT, timeout=300)


def _check_gain_run(out):
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "complete", m
    table = np.loadtxt(out / "results.csv", delimiter=",", skiprows=1)
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    x, y = table[:, header.index("centre.x")], table[:, header.index("gain.y")]
    np.testing.assert_allclose(y, 3.0 * x, rtol=1e-9, atol=1e-12)
    assert np.ptp(x) > 1.0       # the ramp moved, so the comparison has something to compare
    return m


def test_component_by_import_path(site, tmp_path):
    config = tmp_path / "by_path.toml"
    config.write_text(SCENARIO.format(kind="generic", type="mylab.controllers:Gain"))
    res = _cli(site, "run", str(config), "-o", str(tmp_path / "out"), "--no-plots", "-q")
    assert res.returncode == 0, res.stderr
    _check_gain_run(tmp_path / "out")


def test_component_and_kind_by_entry_point(site, tmp_path):
    config = tmp_path / "by_entry_point.toml"
    config.write_text(SCENARIO.format(kind="peak", type="gain"))
    res = _cli(site, "run", str(config), "-o", str(tmp_path / "out"), "--no-plots", "-q")
    assert res.returncode == 0, res.stderr
    m = _check_gain_run(tmp_path / "out")
    assert m["peak_gain_output"] == pytest.approx(6.0, rel=1e-9)   # k * end of the ramp


def test_listings_say_where_each_type_comes_from(site):
    res = _cli(site, "components", "list")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    gain = [i for i, line in enumerate(lines) if line.startswith("gain  ")]
    assert gain and "mylab.controllers:Gain; entry point of mylab" in lines[gain[0]]
    assert "inputs : u" in lines[gain[0] + 1]            # its Ports section
    assert any(line.startswith("pic  (hfcosim.control.pic:") and line.endswith("; hfcosim)") for line in lines)
    res = _cli(site, "kinds", "list")
    assert res.returncode == 0 and any(line.startswith("peak  (mylab.kinds; entry point of mylab)")
                                       for line in res.stdout.splitlines())


@pytest.mark.parametrize("type_name, message", [
    ("mylab.nothing:Gain", "cannot import module 'mylab.nothing'"),
    ("mylab.controllers:Missing", "has no attribute 'Missing'"),
    ("mylab.controllers:NotAComponent", "not a subclass of hfcosim.cosim.Component"),
    ("gian", "unknown component type 'gian'"),
])
def test_a_bad_user_type_is_one_line_naming_the_key(site, tmp_path, type_name, message):
    config = tmp_path / "bad.toml"
    config.write_text(SCENARIO.format(kind="generic", type=type_name))
    res = _cli(site, "run", str(config), "-o", str(tmp_path / "out"), "-q")
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert f"{config}: components.gain.type:" in res.stderr and message in res.stderr


def test_a_user_kind_checks_its_roles_before_the_run(site, tmp_path):
    config = tmp_path / "no_gain.toml"
    config.write_text(SCENARIO.format(kind="peak", type="gain").replace("[components.gain]", "[components.g]")
                      .replace("gain.u", "g.u"))
    res = _cli(site, "run", str(config), "-o", str(tmp_path / "out"), "-q")
    assert res.returncode == 2 and "kind 'peak' needs a component named gain" in res.stderr
    assert not (tmp_path / "out" / "results.csv").exists()


class Doubler(Component):
    """y = 2 u.

    Ports
    -----
    inputs : u.
    outputs : y.
    """

    stateful = False
    config_schema = {}

    @classmethod
    def from_config(cls, name, cfg, context):
        obj = cls(name, ["u"], ["y"])
        return obj

    def output(self, t):
        self.y[0] = 2.0 * self.u[0]


def test_a_class_passed_directly_runs_and_the_registry_keeps_no_stale_entry():
    s = hfcosim.Scenario("direct", stop_time=0.2, step=0.01)
    s.add("centre", "ramp", start=[0.0, 0.0], end=[1.0, 0.0], t_start=0.0, duration=0.2)
    s.add("twice", Doubler)
    s.connect("centre.x", "twice.u")
    r = s.run()
    assert r.status == "complete"
    np.testing.assert_allclose(r["twice.y"], 2.0 * r["centre.x"], rtol=1e-12)
    assert f"{__name__}:Doubler" in COMPONENTS
    with pytest.raises(ConfigError, match="already in the scenario"):
        s.add("twice", Doubler)


def test_api_result_equals_the_cli_results_csv(tmp_path, fmu_paths):
    config = ROOT / "configs" / "impedance_wall.toml"
    res = subprocess.run([sys.executable, "-m", "hfcosim", "run", str(config), "-o", str(tmp_path / "cli"),
                          "--no-plots", "-q"], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert res.returncode == 0, res.stderr
    cli = hfcosim.read_run(tmp_path / "cli")
    api = hfcosim.run(config)                      # in memory
    assert api.names == cli.names and len(api.time) == len(cli.time) == 5001
    df = api.to_pandas()
    assert df.index.name == "time" and list(df.columns) == cli.names
    # results.csv keeps 10 significant digits
    np.testing.assert_allclose(df.to_numpy(), cli.data, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(df.index.to_numpy(), cli.time, rtol=1e-12, atol=1e-12)
    for key in ("steady_contact_force_N", "predicted_contact_force_N", "steps"):
        assert api.metrics[key] == pytest.approx(cli.metrics[key], rel=1e-12)


def test_a_scenario_built_in_code_equals_its_toml(fmu_paths):
    from hfcosim.config import read_toml
    raw = read_toml(ROOT / "configs" / "impedance_wall.toml")
    sc = raw["scenario"]
    s = hfcosim.Scenario(sc["name"], kind=sc["kind"], stop_time=1.0, step=sc["step"])
    for name, table in raw["components"].items():
        s.add(name, table.pop("type"), **table)
    for item in raw["wiring"]["connections"]:
        a, b = (p.strip() for p in item.split("->"))
        s.connect(a, b)
    built = s.run()
    loaded = hfcosim.load(ROOT / "configs" / "impedance_wall.toml").run(stop_time=1.0)
    assert built.names == loaded.names
    np.testing.assert_array_equal(built.data, loaded.data)


def test_a_user_can_device_from_an_entry_point_runs_in_a_lockstep_hil(site, tmp_path):
    """The toy temperature sensor of tests/test_hal_registry.py, published by package
    ``labdev`` through the ``hal.devices`` entry point, samples the plant over CAN."""
    import can

    (site / "labdev").mkdir()
    (site / "labdev" / "__init__.py").write_text(
        "from test_hal_registry import TEMP_SENSOR  # the toy device: DBC, codec, driver, emulator\n")
    dist = site / "labdev-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: labdev\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[hal.devices]\ntemp_sensor = labdev:TEMP_SENSOR\n")
    hil = tmp_path / "with_temp.toml"
    hil.write_text(textwrap.dedent(f"""\
        extends = "{ROOT / 'configs' / 'hil' / 'impedance_wall.toml'}"

        [hil]
        name = "with_temp"

        [hal.devices.temp]
        type = "temp_sensor"
        node_id = 5

        [devices.temp]
        temperature = "arm.x"
        """))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT / "tests"), str(ROOT)])}
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "hfcosim", "hil", str(hil), "--mode", "lockstep", "-o", str(out),
                          "--stop-time", "0.05", "--no-plots", "-q"], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=300)
    assert res.returncode == 0, res.stderr
    from test_hal_registry import _CODEC
    sampled = [_CODEC.decode(bytes(m.data))[0] for m in can.ASCReader(str(out / "can.asc"))
               if m.arbitration_id == 0x385]
    x = hfcosim.read_run(out)["arm.x"]
    assert len(sampled) == len(x) == 51
    assert sampled == pytest.approx(list(x), abs=0.0051)     # quantised to 0.01 by its DBC
