"""Shared fixtures: FMUs built once per test session (the build cache makes it cheap)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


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
