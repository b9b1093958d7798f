"""Shared fixtures: FMUs built once per test session (the build cache makes it cheap)."""

import contextlib
import os
import signal
import time
from pathlib import Path

import _vm
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _uses_main_job(item):
    return "main_job" in getattr(item, "fixturenames", ())


def pytest_collection_modifyitems(config, items):
    """The order of the suite: first the tests that need neither the main job nor the VM, then
    the modules with a test on the main job's runs, then the SocketCAN VM tests.  The main job
    and the VM, both started after collection, work meanwhile."""
    vm = [item for item in items if item.get_closest_marker(_vm.MARKER)]
    rest = [item for item in items if not item.get_closest_marker(_vm.MARKER)]
    on_main = {item.module for item in rest if _uses_main_job(item)}   # whole modules: their fixtures stay shared
    items[:] = [i for i in rest if i.module not in on_main] + [i for i in rest if i.module in on_main] + vm


def pytest_collection_finish(session):
    """Start the VM of tests/test_socketcan_vm.py and the README's main job in the background
    when tests that need them are selected."""
    if session.config.option.collectonly:
        return
    factory = session.config._tmp_path_factory    # pytest's tmp_path_factory
    if any(_uses_main_job(i) for i in session.items):
        session.config.stash[MAIN_JOB_KEY] = MainJobRun(factory.mktemp("main_job")).start()
    if any(i.get_closest_marker(_vm.MARKER) for i in session.items):
        session.config.stash[_vm.STASH_KEY] = _vm.VMRun(factory.mktemp("vm")).start()


def pytest_sessionfinish(session):
    for key in (MAIN_JOB_KEY, _vm.STASH_KEY):
        run = session.config.stash.get(key, None)
        if run is not None:
            run.stop()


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


class MainJobRun:
    """The README's main-job command, run once per test session in a clean clone of HEAD.

    ``start()`` clones and returns; the command then runs in the background, at a lower CPU
    priority (``NICE``), so that it takes the CPU time the serial test session and the VM
    leave, and the tests on its runs come after the others (``pytest_collection_modifyitems``).
    ``wait()`` gives the ``MainJob`` or skips with the reason it could not start.
    """

    NICE = 10     # chosen: the serial suite and the VM keep their CPUs; the main job's result does not depend on time
    TIMEOUT = 1500.0

    def __init__(self, folder):
        self.folder = Path(folder)
        self.reason = None
        self._proc = None

    def start(self):
        import shutil
        import subprocess

        if shutil.which("git") is None:
            self.reason = "git is not installed"
            return self
        if subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True).returncode:
            self.reason = "not a git checkout with commits"
            return self
        self.clone = self.folder / "clone"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(self.clone)], check=True)
        self.command = readme_commands()[0]
        with open(self.folder / "stdout", "w") as out, open(self.folder / "stderr", "w") as err:
            self._proc = subprocess.Popen(["bash", "-c", self.command], cwd=self.clone, stdout=out, stderr=err,
                                          stdin=subprocess.DEVNULL, start_new_session=True,
                                          preexec_fn=lambda: os.nice(self.NICE))
        self._started = time.monotonic()
        return self

    def wait(self):
        import re
        import subprocess

        if self.reason is not None:
            pytest.skip(self.reason)
        left = self.TIMEOUT - (time.monotonic() - self._started)
        try:
            rc = self._proc.wait(max(left, 1.0))
        except subprocess.TimeoutExpired:
            self.stop()
            pytest.fail(f"the main job did not end within {self.TIMEOUT:.0f} s: {self.command}")
        res = subprocess.CompletedProcess(self._proc.args, rc, (self.folder / "stdout").read_text(errors="replace"),
                                          (self.folder / "stderr").read_text(errors="replace"))
        return MainJob(res, self.clone / re.search(r"-o (\S+)", self.command).group(1))

    def stop(self):
        """Kill the main job and its children if it still runs (end of the test session)."""
        if self._proc is not None and self._proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self._proc.pid, signal.SIGKILL)
            self._proc.wait()


MAIN_JOB_KEY = pytest.StashKey[MainJobRun]()


@pytest.fixture(scope="session")
def main_job(request):
    """The README's main job, run once per test session from a clean clone (``MainJobRun``).

    The tests that check the report, and those that check the thesis scenarios the report
    runs, share these run folders instead of running the scenarios again.
    """
    run = request.config.stash.get(MAIN_JOB_KEY, None)
    if run is None:        # not started after collection (pytest_collection_finish): start it now
        run = request.config.stash[MAIN_JOB_KEY] = MainJobRun(
            request.config._tmp_path_factory.mktemp("main_job")).start()
    return run.wait()
