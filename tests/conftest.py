"""Shared fixtures: FMUs built once per test session (the build cache makes it cheap)."""

from pathlib import Path

import _vm
import pytest

ROOT = Path(__file__).resolve().parents[1]


def pytest_collection_modifyitems(config, items):
    """The SocketCAN VM tests run last: the VM, started after collection, works meanwhile."""
    vm = [item for item in items if item.get_closest_marker(_vm.MARKER)]
    if vm:
        items[:] = [item for item in items if not item.get_closest_marker(_vm.MARKER)] + vm


def pytest_collection_finish(session):
    """Start the VM of tests/test_socketcan_vm.py in the background when its tests are selected."""
    if session.config.option.collectonly or not any(i.get_closest_marker(_vm.MARKER) for i in session.items):
        return
    share = session.config._tmp_path_factory.mktemp("vm")    # pytest's tmp_path_factory
    session.config.stash[_vm.STASH_KEY] = _vm.VMRun(share).start()


def pytest_sessionfinish(session):
    vm = session.config.stash.get(_vm.STASH_KEY, None)
    if vm is not None:
        vm.stop()


def pytest_terminal_summary(terminalreporter, config):
    vm = config.stash.get(_vm.STASH_KEY, None)
    if vm is not None:
        terminalreporter.write_line(vm.summary())


class _BuiltFMUs(dict):
    """Model name -> built .fmu path, building a model on first access."""

    def __missing__(self, name):
        from hfcosim.fmu import build as fmubuild
        self[name] = fmubuild.fmu_path(name)
        return self[name]


@pytest.fixture(scope="session")
def fmu_paths():
    """Paths of the built FMUs, by model name (TwoLinkArm and Wall built up front)."""
    built = _BuiltFMUs()
    built["TwoLinkArm"], built["Wall"]
    return built


def open_fmu(folder, description, fmi_type="CoSimulation", values=None, logger=None,
             initialize=True):
    """Instantiate an unpacked FMU, set ``values`` by name before initialization, initialize.

    Returns ``(fmu, value reference by name)``; a Model Exchange instance is left in
    Continuous-Time Mode.
    """
    from fmpy import instantiate_fmu

    fmu = instantiate_fmu(folder, description, fmi_type, logger=logger)
    refs = {v.name: v.valueReference for v in description.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    for key, value in (values or {}).items():
        fmu.setReal([refs[key]], [float(value)])
    if initialize:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        if fmi_type == "ModelExchange":
            fmu.newDiscreteStates()
            fmu.enterContinuousTimeMode()
    return fmu, refs


def readme_commands():
    """The README's two set-up commands: the main job and the test command."""
    import re
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    return [b.strip() for b in blocks if "scripts/setup.sh" in b]


class MainJob:
    """The README's main job, run once in a clean clone of HEAD.

    Attributes
    ----------
    result : subprocess.CompletedProcess
    out : Path
        The report folder (``runs/reproduce`` in the clone).
    runs : Path
        Its run folders, ``<chapter>/<scenario>/`` (results.csv, metrics.json, plots).
    """

    def __init__(self, result, out):
        self.result, self.out, self.runs = result, out, out / "runs"


@pytest.fixture(scope="session")
def main_job(tmp_path_factory):
    """Run the README's main-job command once per test session, from a clean clone.

    The tests that check the report, and those that check the thesis scenarios the report
    runs, share these run folders instead of running the scenarios again.
    """
    import re
    import shutil
    import subprocess

    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True).returncode:
        pytest.skip("not a git checkout with commits")
    clone = tmp_path_factory.mktemp("main_job") / "clone"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
    main = readme_commands()[0]
    res = subprocess.run(["bash", "-c", main], cwd=clone, capture_output=True, text=True, timeout=1500)
    return MainJob(res, clone / re.search(r"-o (\S+)", main).group(1))
