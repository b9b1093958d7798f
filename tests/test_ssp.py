"""SSP archives: an exported system run in libcosim and in hfcosim (Jacobi on both sides),
Python components left as system connectors, parameters from .ssv files and inline
bindings, and the command line."""

import os
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ElementTree
import zipfile

import numpy as np
import pytest

from hfcosim.cosim.builder import build_system, load_config, resolve_config
from hfcosim.errors import ConfigError
from hfcosim.fmu.ssp import export_ssp, load_ssp

from conftest import ROOT

FALL = textwrap.dedent("""\
    # A two-link arm falls under gravity onto a stiff, damped floor (y = -0.8 m).
    [scenario]
    name = "arm_on_floor"
    start_time = 0.0
    stop_time = 2.0
    step = 1e-3
    algorithm = "jacobi"

    [components.arm]
    type = "fmu"
    model = "TwoLinkArm"
    parameters = { gravity = 9.81, damping = 0.2, q1_0 = 0.0, q2_0 = 0.0, integrator_step = 2.5e-4 }
    use_start = true

    [components.floor]
    type = "fmu"
    model = "Wall"
    parameters = { nx = 0.0, ny = -1.0, c = 0.8, ke = 2000.0, de = 20.0 }

    [wiring]
    connections = ["arm.x -> floor.x", "arm.y -> floor.y", "arm.xd -> floor.xd", "arm.yd -> floor.yd",
                   "floor.fx -> arm.fx", "floor.fy -> arm.fy"]
    """)

SIGNALS = [("arm", "q1"), ("arm", "q2"), ("arm", "qd1"), ("arm", "y"), ("floor", "fy")]


@pytest.fixture
def fall(tmp_path, fmu_paths):
    path = tmp_path / "fall.toml"
    path.write_text(FALL)
    archive = tmp_path / "fall.ssp"
    notes = export_ssp(load_config(path), archive)
    assert notes == []  # FMUs only: nothing left out
    return path, archive


def libcosim_run(archive, step, stop, signals):
    """Trajectories of ``signals`` from libcosim's own SSP loader and fixed-step (Jacobi) master."""
    libcosim = pytest.importorskip("libcosimpy")  # noqa: F841
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(archive), step_size=round(step * 1e9))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer)
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()}
    for component, port in signals:
        observer.start_time_series(index[component], refs[component][port], CosimVariableType.REAL)
    assert execution.simulate_until(round(stop * 1e9))
    n = round(stop / step)
    out = {}
    for component, port in signals:
        _, steps, values = observer.time_series_real_samples(
            index[component], refs[component][port], from_step=0, sample_count=n + 1)
        out[f"{component}.{port}"] = (np.array(steps), np.array(values))
    return out


def test_exported_archive_runs_the_same_in_libcosim(fall):
    """Jacobi on both sides, the same FMU binaries: the trajectories agree to 1e-9 (rad, m, N).

    Both masters step every FMU from the outputs of the previous communication point, so
    only rounding separates them (libcosim counts time in integer nanoseconds); the
    tolerance is far below the one-step Jacobi/Gauss-Seidel difference, which the second
    half checks is large enough to be caught.
    """
    _, archive = fall
    theirs = libcosim_run(archive, 1e-3, 2.0, SIGNALS)
    config = load_ssp(archive)
    assert config["scenario"]["algorithm"] == "jacobi" and config["scenario"]["step"] == 1e-3
    runs = {}
    for algorithm in ("jacobi", "gauss_seidel"):
        with build_system(load_ssp(archive, algorithm=algorithm)) as system:
            runs[algorithm] = system.run()
        assert runs[algorithm].status == "complete"
    assert np.abs(theirs["floor.fy"][1]).max() > 50.0  # the arm hit the floor
    worst_gs = 0.0
    for name, (steps, values) in theirs.items():
        assert len(steps) >= 1999
        assert np.abs(runs["jacobi"].column(name)[steps] - values).max() < 1e-9, name
        worst_gs = max(worst_gs, np.abs(runs["gauss_seidel"].column(name)[steps] - values).max())
    assert worst_gs > 1e-6


def test_export_leaves_python_components_as_system_connectors(tmp_path, fmu_paths):
    config = load_config(ROOT / "configs" / "impedance_wall.toml")
    archive = tmp_path / "iw.ssp"
    notes = export_ssp(config, archive)
    assert any(n.startswith("ctrl (impedance) is a Python component") and "arm.tau1" in n for n in notes)
    assert any(n.startswith("contact (contact_monitor)") for n in notes)
    with zipfile.ZipFile(archive) as zf:
        assert {"SystemStructure.ssd", "resources/TwoLinkArm.fmu", "resources/Wall.fmu",
                "resources/arm.ssv", "resources/wall.ssv"} <= set(zf.namelist())
        ssd = ElementTree.fromstring(zf.read("SystemStructure.ssd"))
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    system_connectors = {c.get("name"): c.get("kind")
                         for c in ssd.findall("ssd:System/ssd:Connectors/ssd:Connector", ns)}
    assert system_connectors["arm.tau1"] == "input" and system_connectors["arm.q1"] == "output"
    links = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", ns)]
    assert ("arm", "x", "wall", "x") in links and (None, "arm.tau1", "arm", "tau1") in links
    # back in: the FMUs with their parameters; the controller's torques keep their start value (0)
    back = load_ssp(archive)
    assert back["components"]["arm"]["parameters"] == config["components"]["arm"]["parameters"]
    assert back["components"]["arm"]["use_start"] is True
    assert any("joins a system connector" in n for n in back["_ssp_notes"])
    with build_system(back) as system:
        result = system.run()
    assert result.metrics["unconnected_inputs"]["arm.tau1"] == 0.0
    assert np.ptp(result.column("arm.q1")) == 0.0  # no torque, no gravity: the arm stays


def test_inline_parameter_values_and_ssv_files(tmp_path, fmu_paths):
    """A hand-written SSD (other prefixes, inline values, an .ssv file) against the same config."""
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    (folder / "resources" / "ball.fmu").write_bytes(fmu_paths["BouncingBall"].read_bytes())
    (folder / "resources" / "ball.ssv").write_text(textwrap.dedent("""\
        <?xml version="1.0" encoding="UTF-8"?>
        <v:ParameterSet xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">
          <v:Parameters>
            <v:Parameter name="e"><v:Real value="0.5"/></v:Parameter>
            <v:Parameter name="max_bounces"><v:Integer value="3"/></v:Parameter>
          </v:Parameters>
        </v:ParameterSet>"""))
    (folder / "SystemStructure.ssd").write_text(textwrap.dedent("""\
        <?xml version="1.0" encoding="UTF-8"?>
        <d:SystemStructureDescription xmlns:d="http://ssp-standard.org/SSP1/SystemStructureDescription"
            xmlns:v="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="drop">
          <d:System name="drop">
            <d:Elements>
              <d:Component name="ball" source="resources/ball.fmu">
                <d:ParameterBindings>
                  <d:ParameterBinding source="resources/ball.ssv"/>
                  <d:ParameterBinding>
                    <d:ParameterValues>
                      <v:ParameterSet version="1.0" name="inline">
                        <v:Parameters>
                          <v:Parameter name="h0"><v:Real value="2.0"/></v:Parameter>
                          <v:Parameter name="held"><v:Boolean value="false"/></v:Parameter>
                        </v:Parameters>
                      </v:ParameterSet>
                    </d:ParameterValues>
                  </d:ParameterBinding>
                </d:ParameterBindings>
              </d:Component>
            </d:Elements>
          </d:System>
          <d:DefaultExperiment startTime="0" stopTime="4"/>
        </d:SystemStructureDescription>"""))
    with pytest.raises(ConfigError, match="no communication step .*--step"):
        load_ssp(folder)
    config = load_ssp(folder / "SystemStructure.ssd", step=0.01)
    ball = config["components"]["ball"]
    assert ball["parameters"] == {"e": 0.5, "h0": 2.0}
    assert ball["inputs"] == {"max_bounces": 3, "held": False}
    with build_system(config) as system:
        result = system.run()
    direct = {"scenario": {"name": "d", "start_time": 0.0, "stop_time": 4.0, "step": 0.01},
              "components": {"ball": {"type": "fmu", "path": str(fmu_paths["BouncingBall"]),
                                      "parameters": {"e": 0.5, "h0": 2.0},
                                      "inputs": {"max_bounces": 3, "held": False}}}}
    with build_system(resolve_config(direct)) as system:
        reference = system.run()
    assert np.array_equal(result.data, reference.data)
    assert result.column("ball.bounces")[-1] == 3.0


def test_cli_run_and_export(tmp_path, fall):
    path, _ = fall
    archive = tmp_path / "cli.ssp"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    res = subprocess.run([sys.executable, "-m", "hfcosim", "export", "ssp",
                          str(ROOT / "configs" / "impedance_wall.toml"), "-o", str(archive)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "note: ctrl (impedance) is a Python component" in res.stdout
    res = subprocess.run([sys.executable, "-m", "hfcosim", "run", str(archive), "-o", str(tmp_path / "run"),
                          "--stop-time", "0.2", "--no-plots", "-q"], capture_output=True, text=True, env=env,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert "status: complete" in res.stdout and "joins a system connector" in res.stderr
    assert (tmp_path / "run" / "results.csv").is_file()
    res = subprocess.run([sys.executable, "-m", "hfcosim", "run", str(path), "--step", "0.01"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 2 and "--step, --stop-time and --algorithm are for SSP systems" in res.stderr
