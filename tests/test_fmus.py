"""Tests of the C FMUs (fmus/) and their build toolchain (hfcosim.fmu.build).

The TwoLinkArm dynamics are checked against an independent numpy implementation of
the equations in fmus/TwoLinkArm/README.md, the Wall against its formulas, and the
ModelStructure against the dependencies the binaries really have.
"""

import ctypes
import math
import re
import shutil
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

import hfcosim
from hfcosim.fmu import build as fmubuild
from hfcosim.fmu import compiler
from hfcosim.errors import CompilerNotFoundError, FMUBuildError

from conftest import open_fmu

NO_COMPILER_MESSAGE = (
    "no C compiler found (looked for $CC, cc, gcc, clang): install one, e.g. "
    "`apt-get install gcc` on Debian/Ubuntu, Xcode command line tools on macOS, or set CC"
)

ARM_DEFAULTS = dict(m1=1.0, m2=1.0, L1=1.0, L2=1.0, lc1=0.5, lc2=0.5, I1=1 / 12, I2=1 / 12,
                    gravity=0.0, damping=0.0)
#: Generic values (no zero, no symmetry) so that every structural dependency shows.
ARM_GENERIC = dict(m1=1.3, m2=0.9, L1=0.8, L2=1.1, lc1=0.35, lc2=0.6, I1=0.05, I2=0.07,
                   gravity=9.81, damping=0.2, q1_0=0.3, q2_0=0.7, qd1_0=0.4, qd2_0=-0.6,
                   tau1=0.5, tau2=-0.3, fx=1.5, fy=-2.0)
WALL_GENERIC = dict(nx=3.0, ny=4.0, c=0.5, ke=375.0, de=20.0, x=0.5, y=0.4, xd=0.3, yd=0.2)


# ---------------------------------------------------------------- fixtures and helpers

@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Both FMUs, built once into a private cache: {name: path}."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HFCOSIM_FMU_CACHE", str(tmp_path_factory.mktemp("fmu-cache")))
        return fmubuild.build()


@pytest.fixture(scope="module")
def unpacked(built, tmp_path_factory):
    """{name: (unzipped folder, model description)} of the built FMUs."""
    result = {}
    for name, path in built.items():
        folder = extract(str(path), tmp_path_factory.mktemp(name))
        result[name] = (folder, read_model_description(folder))
    return result


@pytest.fixture
def sources(tmp_path, monkeypatch):
    """A private copy of fmus/ as the source root, with a private cache."""
    root = tmp_path / "fmus"
    shutil.copytree(fmubuild.source_root(), root)
    monkeypatch.setattr(fmubuild, "source_root", lambda: root)
    monkeypatch.setenv("HFCOSIM_FMU_CACHE", str(tmp_path / "cache"))
    return root


class LogCollector:
    """fmpy logger callback that keeps the messages."""

    def __init__(self):
        self.messages = []

    def __call__(self, environment, instance_name, status, category, message):
        self.messages.append(message.decode())


def open_instance(unpacked, name, fmi_type, values=None, logger=None, initialize=True):
    """:func:`conftest.open_fmu` on the unpacked model ``name``."""
    folder, description = unpacked[name]
    return open_fmu(folder, description, fmi_type, values, logger, initialize)


def arm_parameters(**changes):
    return {**ARM_DEFAULTS, **changes}


def arm_derivatives(p, state, tau=(0.0, 0.0), force=(0.0, 0.0)):
    """Independent reference: d/dt [q1, q2, qd1, qd2] of the README equations."""
    q1, q2, qd1, qd2 = state
    c2, s2 = math.cos(q2), math.sin(q2)
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    m1, m2, L1, L2, lc1, lc2, I1, I2 = (p[k] for k in ("m1", "m2", "L1", "L2", "lc1", "lc2",
                                                       "I1", "I2"))
    mass = np.array([
        [m1 * lc1**2 + I1 + m2 * (L1**2 + lc2**2 + 2 * L1 * lc2 * c2) + I2,
         m2 * (lc2**2 + L1 * lc2 * c2) + I2],
        [m2 * (lc2**2 + L1 * lc2 * c2) + I2, m2 * lc2**2 + I2],
    ])
    h = -m2 * L1 * lc2 * s2
    coriolis = np.array([[h * qd2, h * (qd1 + qd2)], [-h * qd1, 0.0]])
    g = p["gravity"]
    gravity = np.array([(m1 * lc1 + m2 * L1) * g * c1 + m2 * lc2 * g * c12, m2 * lc2 * g * c12])
    jacobian = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    qd = np.array([qd1, qd2])
    rhs = (np.asarray(tau) + jacobian.T @ np.asarray(force) - coriolis @ qd - gravity
           - p["damping"] * qd)
    return np.concatenate([qd, np.linalg.solve(mass, rhs)])


def arm_energies(p, q1, q2, qd1, qd2):
    """Kinetic and potential energy (J) of the README equations, vectorised."""
    c2 = np.cos(q2)
    m11 = (p["m1"] * p["lc1"]**2 + p["I1"]
           + p["m2"] * (p["L1"]**2 + p["lc2"]**2 + 2 * p["L1"] * p["lc2"] * c2) + p["I2"])
    m12 = p["m2"] * (p["lc2"]**2 + p["L1"] * p["lc2"] * c2) + p["I2"]
    m22 = p["m2"] * p["lc2"]**2 + p["I2"]
    kinetic = 0.5 * (m11 * qd1**2 + 2 * m12 * qd1 * qd2 + m22 * qd2**2)
    potential = p["gravity"] * (p["m1"] * p["lc1"] * np.sin(q1)
                                + p["m2"] * (p["L1"] * np.sin(q1) + p["lc2"] * np.sin(q1 + q2)))
    return kinetic, potential


def rk4_reference(p, state, tau, step, substeps):
    """One fmi2DoStep of `step` s done as `substeps` RK4 steps of the reference model."""
    x, dt = np.asarray(state, float), step / substeps
    for _ in range(substeps):
        k1 = arm_derivatives(p, x, tau)
        k2 = arm_derivatives(p, x + 0.5 * dt * k1, tau)
        k3 = arm_derivatives(p, x + 0.5 * dt * k2, tau)
        k4 = arm_derivatives(p, x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def constant_input(stop_time, **values):
    """fmpy input array holding `values` (by input name) from 0 to stop_time."""
    dtype = [("time", float)] + [(key, float) for key in values]
    return np.array([(0.0, *values.values()), (stop_time, *values.values())], dtype=dtype)


# ---------------------------------------------------------------- build toolchain

def test_models_are_listed_and_validate_without_problems(built, monkeypatch):
    monkeypatch.setenv("HFCOSIM_FMU_CACHE", str(built["Wall"].parent))
    lines = []
    models = fmubuild.list_models()
    assert {"TwoLinkArm", "Wall"} <= set(models) and models == sorted(built)
    assert fmubuild.validate(progress=lines.append) == {name: [] for name in models}
    assert lines == [f"{name}: valid" for name in models]


def test_archive_layout_and_guid(built):
    for name, path in built.items():
        with zipfile.ZipFile(path) as archive:
            files = set(archive.namelist())
            description = archive.read("modelDescription.xml").decode()
        assert {"modelDescription.xml", f"binaries/{fmpy.platform}/{name}{fmpy.sharedLibraryExtension}",
                "documentation/README.md", "sources/fmi2.c", "sources/model.c",
                "sources/config.h", "sources/model.h", "sources/twolink.h"} <= files
        guid = fmubuild.source_hash(name)
        assert f'guid="{guid}"' in description and "@GUID@" not in description
        assert path.name == f"{name}-{guid[:12]}.fmu"


def test_second_build_reuses_the_cached_fmu(sources, monkeypatch):
    first = fmubuild.build("Wall")["Wall"]
    stamp = first.stat().st_mtime_ns
    real_compile, calls = fmubuild._compile, []

    def counting_compile(*args):
        calls.append(args)
        real_compile(*args)

    monkeypatch.setattr(fmubuild, "_compile", counting_compile)
    assert fmubuild.build("Wall") == {"Wall": first}
    assert fmubuild.fmu_path("Wall") == first
    assert calls == [] and first.stat().st_mtime_ns == stamp

    lines = []
    assert fmubuild.build("Wall", force=True, progress=lines.append) == {"Wall": first}
    assert len(calls) == 1 and lines == [f"Wall: built {first}"]
    assert not list(first.parent.glob("*.part"))


def test_source_changes_change_the_hash(sources, monkeypatch):
    arm, wall = fmubuild.source_hash("TwoLinkArm"), fmubuild.source_hash("Wall")
    assert len(arm) == 64 and arm != wall

    with open(sources / "TwoLinkArm" / "model.c", "a") as stream:
        stream.write("/* edited */\n")
    arm_edited = fmubuild.source_hash("TwoLinkArm")
    assert arm_edited != arm and fmubuild.source_hash("Wall") == wall
    assert fmubuild.build("TwoLinkArm")["TwoLinkArm"].name == f"TwoLinkArm-{arm_edited[:12]}.fmu"

    with open(sources / "common" / "twolink.h", "a") as stream:
        stream.write("/* edited */\n")
    assert fmubuild.source_hash("TwoLinkArm") != arm_edited
    assert fmubuild.source_hash("Wall") != wall

    wall_edited = fmubuild.source_hash("Wall")
    monkeypatch.setattr(compiler, "CFLAGS", compiler.CFLAGS + ("-g",))
    assert fmubuild.source_hash("Wall") != wall_edited


def test_warnings_are_errors(sources, monkeypatch):
    model = sources / "Wall" / "model.c"
    text = model.read_text()
    model.write_text(text.replace("void setStartValues(ModelInstance *comp)\n{\n",
                                  "void setStartValues(ModelInstance *comp)\n{\n"
                                  "    int unused_variable = 0;\n", 1))
    assert "unused_variable" in model.read_text()
    with pytest.raises(FMUBuildError) as info:
        fmubuild.build("Wall")
    message = str(info.value)
    assert "'Wall'" in message and "unused_variable" in message and "error" in message
    assert not list(fmubuild.cache_dir().glob("*"))  # nothing half-written

    # The same source builds without -Werror: the warning is what failed the build.
    monkeypatch.setattr(compiler, "CFLAGS", tuple(f for f in compiler.CFLAGS if f != "-Werror"))
    assert fmubuild.build("Wall")["Wall"].is_file()


@pytest.mark.parametrize("edit, reason", [
    (lambda folder: (folder / "README.md").unlink(), "missing README.md"),
    (lambda folder: (folder / "modelDescription.xml").write_text(
        (folder / "modelDescription.xml").read_text().replace('guid="@GUID@"', 'guid="{1}"')),
     'the guid attribute must be "@GUID@"'),
    (lambda folder: (folder / "modelDescription.xml").write_text(
        (folder / "modelDescription.xml").read_text().replace('modelIdentifier="Wall"',
                                                              'modelIdentifier="Wal"', 1)),
     '<ModelExchange> must exist with modelIdentifier="Wall"'),
])
def test_inconsistent_model_folder_is_reported(sources, edit, reason):
    edit(sources / "Wall")
    with pytest.raises(FMUBuildError, match=re.escape(reason)):
        fmubuild.build("Wall")


def test_unknown_model_lists_the_known_ones():
    known = ", ".join(fmubuild.list_models())
    assert "TwoLinkArm" in known and "Wall" in known
    with pytest.raises(FMUBuildError, match=f"unknown FMU model 'Arm3': known models are {known} "):
        fmubuild.build("Arm3")


def test_missing_compiler_raises_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty folder: no compiler on PATH
    monkeypatch.setattr(compiler.sysconfig, "get_config_var", lambda name: "gcc")
    monkeypatch.setenv("HFCOSIM_FMU_CACHE", str(tmp_path / "cache"))
    with pytest.raises(CompilerNotFoundError) as info:
        compiler.find_compiler()
    assert str(info.value) == NO_COMPILER_MESSAGE
    with pytest.raises(CompilerNotFoundError) as info:
        fmubuild.build("Wall")
    assert str(info.value) == NO_COMPILER_MESSAGE


def test_cc_may_carry_arguments(monkeypatch):
    gcc = shutil.which("gcc") or pytest.skip("gcc not on PATH")
    monkeypatch.setenv("CC", "gcc -pipe")
    assert compiler.find_compiler() == [gcc, "-pipe"]


def test_source_root_and_cache_dir_locations(tmp_path, monkeypatch):
    package = tmp_path / "hfcosim"
    package.mkdir()
    monkeypatch.setattr(hfcosim, "__file__", str(package / "__init__.py"))
    assert fmubuild.source_root() == tmp_path / "fmus"
    (package / "_fmu_sources").mkdir()
    assert fmubuild.source_root() == package / "_fmu_sources"

    monkeypatch.delenv("HFCOSIM_FMU_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert fmubuild.cache_dir() == tmp_path / "xdg" / "hfcosim" / "fmus"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert fmubuild.cache_dir() == Path.home() / ".cache" / "hfcosim" / "fmus"
    monkeypatch.setenv("HFCOSIM_FMU_CACHE", str(tmp_path / "mine"))
    assert fmubuild.cache_dir() == tmp_path / "mine"


# ---------------------------------------------------------------- framework and model description

@pytest.mark.parametrize("name", ["TwoLinkArm", "Wall"])
def test_value_references_match_config_h(unpacked, name):
    config = (fmubuild.source_root() / name / "config.h").read_text()
    body = re.search(r"typedef enum \{([^{}]*)\} ValueReference;", config).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    enum = [item.strip() for item in body.split(",") if item.strip()]
    variables = unpacked[name][1].modelVariables
    assert enum[-1] == "NUMBER_OF_VARIABLES"
    assert enum[:-1] == ["vr_" + re.sub(r"der\((\w+)\)", r"der_\1", v.name) for v in variables]
    assert [v.valueReference for v in variables] == list(range(len(variables)))

    # The framework's causality ranges: parameters, then inputs, then calculated variables.
    first_input = re.search(r"#define VR_FIRST_INPUT (\w+)", config).group(1)
    first_calculated = re.search(r"#define VR_FIRST_CALCULATED (\w+)", config).group(1)
    kinds = [v.causality for v in variables]
    inputs = enum.index(first_input)
    calculated = enum.index(first_calculated)
    assert set(kinds[:inputs]) == {"parameter"} and set(kinds[inputs:calculated]) == {"input"}
    assert set(kinds[calculated:]) <= {"output", "local"}


@pytest.mark.parametrize("name", ["TwoLinkArm", "Wall"])
def test_start_values_match_model_description(unpacked, name):
    fmu, refs = open_instance(unpacked, name, "CoSimulation", initialize=False)
    fmu.enterInitializationMode()
    for variable in unpacked[name][1].modelVariables:
        if variable.start is not None:
            assert fmu.getReal([refs[variable.name]])[0] == float(variable.start), variable.name
    fmu.freeInstance()


def changed(before, after):
    return {name for name in before if before[name] != after[name]}


@pytest.mark.parametrize("name, generic", [("TwoLinkArm", ARM_GENERIC), ("Wall", WALL_GENERIC)])
def test_model_structure_lists_exactly_the_real_dependencies(unpacked, name, generic):
    description = unpacked[name][1]
    inputs = [v.name for v in description.modelVariables if v.causality == "input"]
    states = [d.variable.derivative.name for d in description.derivatives]
    declared_outputs = {u.variable.name: {d.name for d in u.dependencies}
                        for u in description.outputs}
    declared_derivatives = {u.variable.name: {d.name for d in u.dependencies}
                            for u in description.derivatives}

    # Continuous-Time Mode: outputs and derivatives against states and inputs.
    fmu, refs = open_instance(unpacked, name, "ModelExchange", generic)
    state = (ctypes.c_double * max(1, len(states)))()
    fmu.getContinuousStates(state, len(states))
    base_state = list(state)[:len(states)]

    def evaluate(state_values):
        state[:len(states)] = state_values
        fmu.setContinuousStates(state, len(states))
        derivatives = (ctypes.c_double * max(1, len(states)))()
        fmu.getDerivatives(derivatives, len(states))
        values = dict(zip(declared_outputs, fmu.getReal([refs[n] for n in declared_outputs])))
        values.update(zip(declared_derivatives, list(derivatives)))
        return values

    base = evaluate(base_state)
    found = {unknown: set() for unknown in base}
    for i, known in enumerate(states):
        perturbed = list(base_state)
        perturbed[i] += 1e-6 * (1 + abs(perturbed[i]))
        for unknown in changed(base, evaluate(perturbed)):
            found[unknown].add(known)
    for known in inputs:
        fmu.setReal([refs[known]], [generic[known] + 1e-6 * (1 + abs(generic[known]))])
        for unknown in changed(base, evaluate(base_state)):
            found[unknown].add(known)
        fmu.setReal([refs[known]], [generic[known]])
    fmu.freeInstance()
    assert found == {**declared_outputs, **declared_derivatives}

    # Initialization Mode: initial unknowns against parameters and inputs.
    declared_initial = {u.variable.name: {d.name for d in u.dependencies}
                        for u in description.initialUnknowns}

    def initial_values(values):
        fmu, refs = open_instance(unpacked, name, "CoSimulation", values, initialize=False)
        fmu.enterInitializationMode()
        result = dict(zip(declared_initial, fmu.getReal([refs[n] for n in declared_initial])))
        fmu.freeInstance()
        return result

    knowns = [v.name for v in description.modelVariables if v.causality in ("parameter", "input")]
    base = initial_values(generic)
    found = {unknown: set() for unknown in declared_initial}
    for known in knowns:
        value = generic.get(known, float(description.modelVariables[refs[known]].start))
        for unknown in changed(base, initial_values({**generic, known: value * (1 + 1e-6) + 1e-6})):
            found[unknown].add(known)
    assert found == declared_initial


def test_instances_keep_their_own_state(unpacked):
    settings = [dict(qd1_0=1.0, qd2_0=-0.5), dict(qd1_0=-2.0, m2=2.0, gravity=9.81)]
    alone = []
    for values in settings:
        fmu, refs = open_instance(unpacked, "TwoLinkArm", "CoSimulation", values)
        for k in range(20):
            fmu.doStep(k * 0.01, 0.01)
        alone.append(fmu.getReal([refs["q1"], refs["q2"]]))
        fmu.freeInstance()
    pair = [open_instance(unpacked, "TwoLinkArm", "CoSimulation", values) for values in settings]
    for k in range(20):
        for fmu, _ in pair:
            fmu.doStep(k * 0.01, 0.01)
    assert [fmu.getReal([refs["q1"], refs["q2"]]) for fmu, refs in pair] == alone

    # Reset returns to the start values: the same run again gives the same result.
    fmu, refs = pair[0]
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    for key, value in settings[0].items():
        fmu.setReal([refs[key]], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(20):
        fmu.doStep(k * 0.01, 0.01)
    assert fmu.getReal([refs["q1"], refs["q2"]]) == alone[0]
    for fmu, _ in pair:
        fmu.freeInstance()


def test_invalid_calls_fail_and_log_the_reason(unpacked):
    log = LogCollector()
    fmu, refs = open_instance(unpacked, "TwoLinkArm", "CoSimulation", logger=log)
    attempts = {
        "cannot be set": lambda: fmu.setReal([refs["q1"]], [1.0]),
        "fixed parameter": lambda: fmu.setReal([refs["m1"]], [2.0]),
        "unknown value reference 999": lambda: fmu.getReal([999]),
        "only Real variables": lambda: fmu.getInteger([0]),
        "canGetAndSetFMUstate": fmu.getFMUstate,
        "communicationStepSize must be > 0": lambda: fmu.doStep(0.0, 0.0),
        "currentCommunicationPoint = 5": lambda: fmu.doStep(5.0, 0.01),
    }
    for reason, call in attempts.items():
        log.messages.clear()
        with pytest.raises(FMICallException):
            call()
        assert any(reason in message for message in log.messages), (reason, log.messages)
    # A Model Exchange function on a Co-Simulation instance (fmpy binds none of them).
    log.messages.clear()
    assert fmu.dll.fmi2SetTime(ctypes.c_void_p(fmu.component), ctypes.c_double(0.0)) == 3
    assert "fmi2SetTime is not available" in log.messages[-1]
    fmu.freeInstance()

    with pytest.raises(Exception, match="Failed to instantiate"):
        folder, description = unpacked["Wall"]
        description.guid = "wrong"
        try:
            instantiate_fmu(folder, description, "CoSimulation", logger=log)
        finally:
            description.guid = fmubuild.source_hash("Wall")
    assert "does not match" in log.messages[-1]


@pytest.mark.parametrize("name, values, reason", [
    ("Wall", dict(nx=0.0, ny=0.0), "must be nonzero"),
    ("Wall", dict(ke=-1.0), "must be >= 0"),
    ("TwoLinkArm", dict(m1=0.0), "must be > 0"),
    ("TwoLinkArm", dict(I2=0.0, lc2=0.0), "inertia about its joint"),
    ("TwoLinkArm", dict(integrator_step=0.0), "integrator_step must be > 0"),
])
def test_invalid_parameters_fail_initialization(unpacked, name, values, reason):
    log = LogCollector()
    fmu, _ = open_instance(unpacked, name, "CoSimulation", values, logger=log, initialize=False)
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.exitInitializationMode()
    assert any(reason in message for message in log.messages), log.messages
    fmu.freeInstance()


# ---------------------------------------------------------------- TwoLinkArm

def test_arm_matches_the_reference_equations(unpacked):
    rng = np.random.default_rng(1)
    fmu, refs = open_instance(unpacked, "TwoLinkArm", "ModelExchange", ARM_GENERIC)
    p = {k: ARM_GENERIC[k] for k in ARM_DEFAULTS}
    names = ["x", "y", "xd", "yd", "kinetic_energy"]
    state, derivatives = (ctypes.c_double * 4)(), (ctypes.c_double * 4)()
    for _ in range(20):
        x = rng.uniform(-3, 3, 4)
        tau, force = rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
        state[:] = list(x)
        fmu.setContinuousStates(state, 4)
        fmu.setReal([refs[n] for n in ("tau1", "tau2", "fx", "fy")], [*tau, *force])
        fmu.getDerivatives(derivatives, 4)
        np.testing.assert_allclose(list(derivatives), arm_derivatives(p, x, tau, force),
                                   rtol=1e-12, atol=1e-12)
        q1, q2, qd1, qd2 = x
        jacobian = np.array([[-p["L1"] * math.sin(q1) - p["L2"] * math.sin(q1 + q2),
                              -p["L2"] * math.sin(q1 + q2)],
                             [p["L1"] * math.cos(q1) + p["L2"] * math.cos(q1 + q2),
                              p["L2"] * math.cos(q1 + q2)]])
        expected = [p["L1"] * math.cos(q1) + p["L2"] * math.cos(q1 + q2),
                    p["L1"] * math.sin(q1) + p["L2"] * math.sin(q1 + q2),
                    *(jacobian @ [qd1, qd2]), arm_energies(p, q1, q2, qd1, qd2)[0]]
        np.testing.assert_allclose(fmu.getReal([refs[n] for n in names]), expected,
                                   rtol=1e-12, atol=1e-12)
    fmu.freeInstance()


def test_arm_model_exchange_and_co_simulation_agree(built):
    """CVode at rtol 1e-10 against RK4 at the default integrator_step: within 1e-6 rad."""
    values = dict(q1_0=0.3, q2_0=0.8, qd1_0=1.0, qd2_0=-0.5, gravity=9.81, damping=0.1)
    inputs = constant_input(5.0, tau1=0.4, tau2=-0.2, fx=0.5, fy=-1.0)
    common = dict(start_values=values, stop_time=5.0, output_interval=0.01, input=inputs,
                  output=["q1", "q2", "qd1", "qd2"])
    me = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=1e-10, **common)
    cs = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="CoSimulation", **common)
    np.testing.assert_array_equal(me["time"], cs["time"])
    for name in ("q1", "q2"):
        assert np.max(np.abs(me[name] - cs[name])) < 1e-6, name
    assert np.ptp(cs["q2"]) > 0.5  # the arm really moved


def test_arm_free_motion_conserves_kinetic_energy(built):
    values = dict(q2_0=0.5, qd1_0=1.0, qd2_0=-2.0)
    result = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="CoSimulation", start_values=values,
                          stop_time=10.0, output_interval=0.01, output=["q2", "kinetic_energy"])
    energy = result["kinetic_energy"]
    assert energy[0] == pytest.approx(arm_energies(ARM_DEFAULTS, 0.0, 0.5, 1.0, -2.0)[0])
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-6
    assert np.ptp(result["q2"]) > 1.0  # not a trivially stationary configuration


def test_arm_with_gravity_and_damping_dissipates_energy(built):
    values = dict(gravity=9.81, damping=0.3, q1_0=0.2, q2_0=0.5, qd1_0=1.0, qd2_0=-1.0)
    p = arm_parameters(gravity=9.81, damping=0.3)
    result = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="CoSimulation", start_values=values,
                          stop_time=10.0, output_interval=1e-3,
                          output=["q1", "q2", "qd1", "qd2", "kinetic_energy"])
    kinetic, potential = arm_energies(p, result["q1"], result["q2"], result["qd1"], result["qd2"])
    np.testing.assert_allclose(result["kinetic_energy"], kinetic, rtol=1e-12, atol=1e-12)
    energy = kinetic + potential
    assert np.max(np.diff(energy)) < 1e-9  # non-increasing (up to rounding)
    assert energy[0] - energy[-1] > 1.0
    # Energy balance dE/dt = -damping |qd|^2, integrated with the trapezoidal rule.
    dissipation = p["damping"] * (result["qd1"]**2 + result["qd2"]**2)
    dissipated = np.concatenate([[0], np.cumsum(np.diff(result["time"])
                                                 * 0.5 * (dissipation[1:] + dissipation[:-1]))])
    np.testing.assert_allclose(energy[0] - energy, dissipated, atol=1e-5 * energy[0])


@pytest.mark.parametrize("step, integrator_step, substeps", [
    (0.125, 0.05, 3),   # not a multiple: three substeps of 0.041666 s
    (0.07, 0.01, 7),    # 0.07 / 0.01 = 7.000000000000001: still 7 substeps, not 8
    (0.3, 0.1, 3),      # 0.3 / 0.1 = 2.9999999999999996
    (0.02, 0.05, 1),    # a step below integrator_step is one RK4 step
])
def test_do_step_substep_rule(unpacked, step, integrator_step, substeps):
    values = dict(gravity=9.81, q1_0=0.3, q2_0=0.8, qd1_0=2.0, qd2_0=-3.0, tau1=0.5, tau2=-0.2,
                  integrator_step=integrator_step)
    p = arm_parameters(gravity=9.81)
    start = [0.3, 0.8, 2.0, -3.0]
    fmu, refs = open_instance(unpacked, "TwoLinkArm", "CoSimulation", values)
    fmu.doStep(0.0, step)
    state = np.array(fmu.getReal([refs[n] for n in ("q1", "q2", "qd1", "qd2")]))
    fmu.freeInstance()
    expected = rk4_reference(p, start, [0.5, -0.2], step, substeps)
    other = rk4_reference(p, start, [0.5, -0.2], step, substeps + 1)
    assert np.max(np.abs(state - expected)) < 1e-12
    assert np.max(np.abs(other - expected)) > 1e-10  # the test tells the counts apart


def test_communication_step_off_the_integrator_grid_keeps_rk4_accuracy(built):
    """h = 1.25 ms with integrator_step = 0.1 ms: 13 substeps, still within 1e-7 rad."""
    values = dict(q1_0=0.3, q2_0=0.8, qd1_0=1.0, qd2_0=-0.5, gravity=9.81)
    common = dict(start_values=values, stop_time=2.0, output_interval=1.25e-3,
                  output=["q1", "q2"])
    fine = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="ModelExchange", solver="CVode",
                        relative_tolerance=1e-11, **common)
    coarse = simulate_fmu(str(built["TwoLinkArm"]), fmi_type="CoSimulation", **common)
    for name in ("q1", "q2"):
        assert np.max(np.abs(fine[name] - coarse[name])) < 1e-7, name


# ---------------------------------------------------------------- Wall

def wall_expected(parameters, x, y, xd, yd):
    """Wall outputs from the README formulas, vectorised."""
    norm = math.hypot(parameters["nx"], parameters["ny"])
    nx, ny = parameters["nx"] / norm, parameters["ny"] / norm
    penetration = np.maximum(0.0, nx * x + ny * y - parameters["c"])
    fn = np.where(penetration > 0,
                  np.maximum(0.0, parameters["ke"] * penetration
                             + parameters["de"] * (nx * xd + ny * yd)), 0.0)
    fx, fy = -fn * nx, -fn * ny
    return dict(penetration=penetration, fn=fn, fx=fx, fy=fy, power=fx * xd + fy * yd)


def test_wall_force_matches_the_formula_and_never_pulls(unpacked):
    parameters = dict(nx=3.0, ny=4.0, c=0.5, ke=375.0, de=20.0)
    fmu, refs = open_instance(unpacked, "Wall", "CoSimulation", parameters)
    outputs = ["penetration", "fn", "fx", "fy", "power"]
    cases = [
        (0.0, 0.0, 1.0, 1.0),     # outside, moving in
        (0.3, 0.4, 0.5, 0.0),     # n.p = 0.5: on the surface, no force
        (0.5, 0.4, 0.3, 0.2),     # penetrating, moving in: spring + damper
        (0.5, 0.4, 0.0, 0.0),     # penetrating at rest: spring only
        (0.5, 0.4, -0.3, -0.2),   # penetrating, moving out slowly
        (0.5, 0.4, -30.0, -40.0), # moving out fast: the damper would pull, clamped at 0
        (1.0, -0.2, 0.1, 2.0),    # penetrating with tangential velocity
    ]
    for x, y, xd, yd in cases:
        fmu.setReal([refs[n] for n in ("x", "y", "xd", "yd")], [x, y, xd, yd])
        got = dict(zip(outputs, fmu.getReal([refs[n] for n in outputs])))
        expected = wall_expected(parameters, x, y, xd, yd)
        for name in outputs:
            assert got[name] == pytest.approx(float(expected[name]), rel=1e-14, abs=1e-14), name
        assert got["fn"] >= 0.0
        assert got["power"] == pytest.approx(got["fx"] * xd + got["fy"] * yd, rel=1e-14)
        # the force points out of the wall (against the unit normal (0.6, 0.8))
        assert got["fx"] * 0.6 + got["fy"] * 0.8 == pytest.approx(-got["fn"], rel=1e-14)
    fmu.setReal([refs[n] for n in ("x", "y", "xd", "yd")], [0.5, 0.4, -30.0, -40.0])
    assert fmu.getReal([refs["penetration"], refs["fn"]]) == [pytest.approx(0.12), 0.0]
    fmu.freeInstance()


def test_wall_model_exchange_and_co_simulation_give_identical_outputs(built):
    time = np.linspace(0.0, 1.0, 201)
    script = np.zeros(time.size, dtype=[("time", float), ("x", float), ("y", float),
                                        ("xd", float), ("yd", float)])
    script["time"] = time
    script["x"] = 1.0 + 0.05 * np.sin(2 * np.pi * 2 * time)  # in and out of the wall
    script["xd"] = 0.05 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * time)
    script["y"], script["yd"] = 0.2 * time, 0.2
    common = dict(start_values=dict(de=5.0), stop_time=1.0, output_interval=0.01, input=script,
                  output=["x", "xd", "penetration", "fn", "fx", "fy", "power"])
    me = simulate_fmu(str(built["Wall"]), fmi_type="ModelExchange", **common)
    cs = simulate_fmu(str(built["Wall"]), fmi_type="CoSimulation", **common)
    expected = wall_expected(dict(nx=1.0, ny=0.0, c=1.0, ke=375.0, de=5.0),
                             me["x"], np.interp(me["time"], time, script["y"]), me["xd"], 0.2)
    assert np.max(me["penetration"]) > 0.04 and np.min(me["penetration"]) == 0.0
    for name in ("penetration", "fn", "fx", "fy", "power"):
        np.testing.assert_allclose(me[name], expected[name], rtol=1e-12, atol=1e-12)
        # fmpy samples a Co-Simulation output after doStep, computed from the inputs
        # set at the start of the step: row k + 1 of CS is row k of ME.
        np.testing.assert_array_equal(cs[name][1:], me[name][:-1])
