"""FMU component: an FMI 2.0 Co-Simulation FMU driven through fmpy.

The hot path calls the FMU's ``fmi2SetReal``, ``fmi2GetReal`` and ``fmi2DoStep``
directly through the ctypes functions fmpy loaded, with value-reference arrays built
once and value pointers into the master's signal array, so no Python list is built
per step.
"""

from __future__ import annotations

import ctypes
import functools
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from ..cosim.component import Component
from ..errors import ConfigError, FMUError
from .files import check_fmu_file, extract_fmu, kept_cwd

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

__all__ = ["FMUComponent", "parameter_value"]

_c_double_p = ctypes.POINTER(ctypes.c_double)


@functools.lru_cache(maxsize=64)
def _parse_model_description(path, mtime_ns, size):
    """fmpy's model description of a file, parsed once per file version and process."""
    from fmpy import read_model_description
    return read_model_description(path, validate=False)


def read_model_description_once(path: str | Path) -> ModelDescription:
    """The model description of an .fmu or modelDescription.xml file, parsed once.

    The result is cached by path, modification time and size, so the config check, the
    component and the scenario kinds share one parse.  Treat it as read-only.
    """
    stat = Path(path).stat()
    return _parse_model_description(str(path), stat.st_mtime_ns, stat.st_size)


def _read_model_description(path):
    path = check_fmu_file(path, trusted=True)  # regular .fmu file, bounded size and members
    try:
        md = read_model_description_once(path)
    except Exception as exc:  # fmpy raises bare Exception / lxml errors
        raise FMUError(f"{path}: cannot read modelDescription.xml: {exc}") from None
    if md.fmiVersion != "2.0":
        raise FMUError(f"{path}: FMI version {md.fmiVersion} is not supported (need 2.0)")
    if md.coSimulation is None:
        raise FMUError(f"{path}: the FMU does not implement Co-Simulation")
    return md


class FMUComponent(Component):
    """A Co-Simulation FMU as a component.

    Ports are the FMU's real variables with causality ``input`` and ``output``;
    direct feedthrough comes from the ``<ModelStructure><Outputs>`` dependencies
    (an output without a ``dependencies`` attribute depends on every input).

    Parameters
    ----------
    name : str
        Component name.
    path : str or Path
        The .fmu file.
    parameters : mapping, optional
        Start values for variables of causality ``parameter`` (by name).
    """

    def __init__(self, name: str, path: str | Path, parameters: Mapping[str, Any] | None = None) -> None:
        self.path = Path(path)
        md = _read_model_description(self.path)
        self.model_description = md
        reals = [v for v in md.modelVariables if v.type == "Real"]
        inputs = [v for v in reals if v.causality == "input"]
        outputs = [v for v in reals if v.causality == "output"]
        input_names = {v.name for v in inputs}
        feedthrough = {}
        for unknown in md.outputs:
            var = unknown.variable
            if var.type != "Real":
                continue
            if unknown.dependencies is None:
                feedthrough[var.name] = [v.name for v in inputs]
            else:
                feedthrough[var.name] = [d.name for d in unknown.dependencies
                                         if d.name in input_names]
        super().__init__(name, [v.name for v in inputs], [v.name for v in outputs],
                         feedthrough)
        self._vr_in = (ctypes.c_uint * len(inputs))(*[v.valueReference for v in inputs])
        self._vr_out = (ctypes.c_uint * len(outputs))(*[v.valueReference for v in outputs])
        params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        self.parameters = {}
        for key, value in (parameters or {}).items():
            var = params.get(key)
            if var is None:
                raise ConfigError(f"FMU {md.modelName!r} has no parameter {key!r}; "
                                  f"parameters: {', '.join(sorted(params))}",
                                  key=f"components.{name}.parameters.{key}")
            self.parameters[key] = (var, value)
        self._fmu = None
        self._unzipdir = None
        self._time = None

    def _check(self, status, what):
        if status > 1:  # fmi2OK = 0, fmi2Warning = 1
            raise FMUError(f"component {self.name!r} ({self.path.name}): {what} "
                           f"returned status {status} at t = {self._time}")

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        super().bind(u, y)
        self._u_ptr = u.ctypes.data_as(_c_double_p) if len(u) else None
        self._y_ptr = y.ctypes.data_as(_c_double_p) if len(y) else None

    def setup(self, t0: float, h: float) -> None:
        from fmpy.fmi2 import FMU2Slave
        md = self.model_description
        self._unzipdir = tempfile.mkdtemp(prefix=f"hfcosim-{self.name}-")
        try:
            extract_fmu(self.path, self._unzipdir)
            with kept_cwd():
                fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._unzipdir,
                                modelIdentifier=md.coSimulation.modelIdentifier,
                                instanceName=self.name)
        except Exception as exc:  # missing binary, wrong platform, bad zip member
            self.close()
            raise FMUError(f"{self.path}: cannot load the FMU binary: {exc}") from None
        self._fmu = fmu
        self._time = t0
        try:
            fmu.instantiate()
            fmu.setupExperiment(startTime=t0)
            for var, value in self.parameters.values():
                if var.type == "Real":
                    fmu.setReal([var.valueReference], [float(value)])
                elif var.type in ("Integer", "Enumeration"):
                    fmu.setInteger([var.valueReference], [int(value)])
                elif var.type == "Boolean":
                    fmu.setBoolean([var.valueReference], [bool(value)])
                else:
                    fmu.setString([var.valueReference], [str(value)])
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        except Exception as exc:
            msg = str(exc)
            self.close()
            raise FMUError(f"component {self.name!r} ({self.path.name}): initialisation "
                           f"failed: {msg}") from None
        dll = fmu.dll
        self._c = fmu.component
        self._set_real = dll.fmi2SetReal
        self._get_real = dll.fmi2GetReal
        self._do_step = dll.fmi2DoStep
        self._n_in = len(self.inputs)
        self._n_out = len(self.outputs)

    def _push_inputs(self):
        if self._n_in:
            self._check(self._set_real(self._c, self._vr_in, self._n_in, self._u_ptr), "fmi2SetReal")

    def output(self, t: float) -> None:
        self._time = t
        if self.has_feedthrough:
            self._push_inputs()
        if self._n_out:
            self._check(self._get_real(self._c, self._vr_out, self._n_out, self._y_ptr), "fmi2GetReal")

    def advance(self, t: float, h: float) -> None:
        self._push_inputs()
        self._check(self._do_step(self._c, t, h, 1), "fmi2DoStep")

    def get(self, names: Iterable[str]) -> np.ndarray:
        """Current values of any real variables by name (not for the hot path)."""
        variables = {v.name: v for v in self.model_description.modelVariables}
        try:
            vrs = [variables[n].valueReference for n in names]
        except KeyError as exc:
            raise FMUError(f"component {self.name!r}: no variable {exc.args[0]!r}") from None
        return np.array(self._fmu.getReal(vrs))

    def close(self) -> None:
        fmu, self._fmu = self._fmu, None
        if fmu is not None:
            try:
                fmu.terminate()
            except Exception:
                pass
            try:
                fmu.freeInstance()
            except Exception:
                pass
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None


def _start_value(var):
    start = var.start
    if start is None:
        return None
    if var.type == "Real":
        return float(start)
    if var.type in ("Integer", "Enumeration"):
        return int(start)
    if var.type == "Boolean":
        return start in (True, "true", "1", 1)
    return start


def parameter_value(component: FMUComponent, name: str) -> Any:
    """Value of FMU parameter ``name`` as configured, else its start value."""
    if name in component.parameters:
        return component.parameters[name][1]
    for var in component.model_description.modelVariables:
        if var.name == name:
            return _start_value(var)
    raise FMUError(f"component {component.name!r}: no variable {name!r}")
