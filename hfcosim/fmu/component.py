"""FMU component: any FMI 2.0 or 3.0 FMU, co-simulation or model exchange, driven through fmpy.

The common case, an FMI 2.0 (or 3.0) co-simulation FMU whose ports are all 64-bit
reals, calls the FMU's ``fmi2SetReal``, ``fmi2GetReal`` and ``fmi2DoStep`` (or the
``fmi3...Float64`` and ``fmi3DoStep`` functions) directly through the ctypes functions
fmpy loaded, with value-reference arrays built once and value pointers into the
master's signal array, so no Python list is built per step.

Ports of the other types (Float32, Integer and the FMI 3.0 integer types, Boolean,
Enumeration) are carried as float64 values in the master's array and converted on the
way in and out of the FMU; String variables can be parameters, not ports.

A model-exchange FMU is integrated by the component inside each communication step:
classical RK4 on a fixed substep (``solver = "rk4"``) or CVode from fmpy's SUNDIALS
binding (``solver = "cvode"``), with time events (``nextEventTime``), state events
(sign changes of the event indicators, located by bisection for RK4 and by CVode's
root finding) and step events (``completedIntegratorStep``) handled as the standard
prescribes.

Every instance gets a logger callback: the FMU's messages are kept (:attr:`FMUComponent.log`)
and the last ones are put into the error raised when a call fails.  After a call
returned Error or Fatal the instance is treated as terminated: further calls are
refused and ``close`` only frees it.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import itertools
import math
import shutil
import tempfile
import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import numpy as np

from ..errors import ConfigError, FMUError
from ..cosim.builder import port_type_class
from ..cosim.component import Component
from .files import check_fmu_file, extract_fmu, kept_cwd

if TYPE_CHECKING:
    from fmpy.model_description import ModelDescription

__all__ = ["FMUComponent", "parameter_value", "read_model_description_once", "type_class",
           "INTERFACES", "SOLVERS"]

_c_double_p = ctypes.POINTER(ctypes.c_double)

#: Interfaces a config can choose; ``None`` means co-simulation if the FMU has it.
INTERFACES = ("co_simulation", "model_exchange")
#: Model-exchange solvers.
SOLVERS = ("rk4", "cvode")

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_LOG_KEEP = 10  # messages quoted in an error
_LOG_MAX = 10000  # messages kept per instance (a chatty FMU must not fill the memory)

# Variable type -> (class, ctypes type of FMI 2.0, ctypes type of FMI 3.0, fmi3 function suffix)
_TYPES = {
    "Real": ("real", ctypes.c_double, None, None),
    "Float64": ("real", None, ctypes.c_double, "Float64"),
    "Float32": ("real", None, ctypes.c_float, "Float32"),
    "Integer": ("integer", ctypes.c_int, None, None),
    "Int8": ("integer", None, ctypes.c_int8, "Int8"),
    "UInt8": ("integer", None, ctypes.c_uint8, "UInt8"),
    "Int16": ("integer", None, ctypes.c_int16, "Int16"),
    "UInt16": ("integer", None, ctypes.c_uint16, "UInt16"),
    "Int32": ("integer", None, ctypes.c_int32, "Int32"),
    "UInt32": ("integer", None, ctypes.c_uint32, "UInt32"),
    "Int64": ("integer", None, ctypes.c_int64, "Int64"),
    "UInt64": ("integer", None, ctypes.c_uint64, "UInt64"),
    "Boolean": ("boolean", ctypes.c_int, ctypes.c_bool, "Boolean"),
    "Enumeration": ("enumeration", ctypes.c_int, ctypes.c_int64, "Int64"),
}
_FMI2_FUNCTION = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "Enumeration": "Integer"}


type_class = port_type_class  # the class of a port type, for connection checks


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
    check_model_description(md, path)
    return md


def check_model_description(md: ModelDescription, where: str | Path) -> None:
    """FMUError unless the FMI version is 2.0 or 3.x and an interface the master drives exists."""
    if md.fmiVersion != "2.0" and not str(md.fmiVersion).startswith("3."):
        raise FMUError(f"{where}: FMI version {md.fmiVersion} is not supported (need 2.0 or 3.0)")
    if md.coSimulation is None and md.modelExchange is None:
        raise FMUError(f"{where}: the FMU implements neither Co-Simulation nor Model Exchange")


def choose_interface(md: ModelDescription, interface: str | None, where: str | Path) -> str:
    """``interface`` if the FMU has it; by default co-simulation where it exists, else model exchange."""
    has = {"co_simulation": md.coSimulation is not None, "model_exchange": md.modelExchange is not None}
    if interface is None:
        return "co_simulation" if has["co_simulation"] else "model_exchange"
    if interface not in has:
        raise FMUError(f"{where}: unknown interface {interface!r}; allowed: {', '.join(INTERFACES)}")
    if not has[interface]:
        raise FMUError(f"{where}: the FMU does not implement {interface.replace('_', ' ')}; it has "
                       f"{', '.join(k for k, v in has.items() if v)}")
    return interface


def port_variables(md: ModelDescription) -> tuple[list, list]:
    """(inputs, outputs): the variables that become ports, 64-bit reals first, each in XML order."""
    def ports(causality):
        chosen = [v for v in md.modelVariables if v.causality == causality and v.type in _TYPES
                  and not getattr(v, "dimensions", None)]
        return ([v for v in chosen if v.type in ("Real", "Float64")]
                + [v for v in chosen if v.type not in ("Real", "Float64")])
    return ports("input"), ports("output")


def start_value(var: Any) -> Any:
    """The start value of a model variable as a Python value, or None."""
    start = var.start
    if start is None:
        return None
    kind = type_class(var.type)
    if kind == "real":
        return float(start)
    if kind in ("integer", "enumeration"):
        return int(start)
    if kind == "boolean":
        return start in (True, "true", "1", 1)
    return start


_LOG_KEYS = itertools.count(1)
_LOGGING: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
_FMI2_LOGGER = []


def _route_fmi2_message(environment, instance_name, status, category, message):
    """The FMI 2.0 logger of every instance: to the component whose key is the environment."""
    component = _LOGGING.get(environment or 0)
    if component is not None:
        component._log_message(status, category, message)
    else:  # an FMU instantiated by other code in this process: fmpy's default behaviour
        from fmpy.fmi1 import printLogMessage
        printLogMessage(environment, instance_name, status, category, message)


def _fmi2_logger():
    """The one ctypes logger function (created once, kept alive for the process)."""
    if not _FMI2_LOGGER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE
        _FMI2_LOGGER.append(fmi2CallbackLoggerTYPE(_route_fmi2_message))
    return _FMI2_LOGGER[0]


class _Group:
    """Ports of one non-float64 type: value references, a C buffer and a numpy view of it."""

    def __init__(self, type_name, vrs, index, fmi3):
        self.type_name = type_name
        ctype = _TYPES[type_name][2 if fmi3 else 1]
        self.vr = (ctypes.c_uint * len(vrs))(*vrs)
        self.buf = (ctype * len(vrs))()
        self.view = np.ctypeslib.as_array(self.buf)
        self.index = np.array(index, dtype=np.intp)
        self.boolean = type_class(type_name) == "boolean"
        self.n = len(vrs)
        self.fn = None

    def load(self, values):
        v = values[self.index]
        if self.boolean:
            self.view[:] = v != 0.0
        else:
            self.view[:] = np.rint(v) if self.view.dtype.kind in "iub" else v


class FMUComponent(Component):
    """An FMU as a component.

    Ports are the FMU's variables of causality ``input`` and ``output`` of the types
    Real / Float64 / Float32, Integer / Int8 ... UInt64, Boolean and Enumeration (the
    port type is in :attr:`input_types` / :attr:`output_types`); direct feedthrough
    comes from the ``<ModelStructure>`` output dependencies (an output without a
    ``dependencies`` attribute depends on every input).

    Parameters
    ----------
    name : str
        Component name.
    path : str or Path
        The .fmu file.
    parameters : mapping, optional
        Start values for variables of causality ``parameter`` (by name), of any type.
    interface : {"co_simulation", "model_exchange"} or None, optional
        Default: co-simulation if the FMU has it, else model exchange.
    solver : {"rk4", "cvode"}, optional
        Model exchange: fixed-step RK4 on ``solver_step`` or variable-step CVode.
    solver_step : float or None, optional
        Model exchange with RK4: the largest substep, s (default: the communication step);
        with CVode: the largest internal step (default: the communication step).
    tolerance : float, optional
        Model exchange with CVode: relative tolerance.

    Ports
    -----
    inputs : the FMU's variables of causality ``input`` (every numeric, Boolean and
        Enumeration type), by name and in the units of its modelDescription.xml.
    outputs : its variables of causality ``output``, likewise.
    """

    def __init__(self, name: str, path: str | Path, parameters: Mapping[str, Any] | None = None,
                 interface: str | None = None, solver: str = "rk4", solver_step: float | None = None,
                 tolerance: float = 1e-6) -> None:
        self.path = Path(path)
        md = _read_model_description(self.path)
        self.model_description = md
        self.fmi3 = md.fmiVersion != "2.0"
        self.interface = choose_interface(md, interface, self.path)
        if solver not in SOLVERS:
            raise FMUError(f"component {name!r}: unknown solver {solver!r}; allowed: {', '.join(SOLVERS)}")
        self.solver, self.solver_step, self.tolerance = solver, solver_step, float(tolerance)
        inputs, outputs = port_variables(md)
        input_names = {v.name for v in inputs}
        port_names = input_names | {v.name for v in outputs}
        feedthrough = {}
        for unknown in md.outputs:
            var = unknown.variable
            if var.name not in port_names:
                continue
            if unknown.dependencies is None:
                feedthrough[var.name] = [v.name for v in inputs]
            else:
                feedthrough[var.name] = [d.name for d in unknown.dependencies if d.name in input_names]
        super().__init__(name, [v.name for v in inputs], [v.name for v in outputs], feedthrough)
        self.input_types = {v.name: v.type for v in inputs}
        self.output_types = {v.name: v.type for v in outputs}
        self._in_vars, self._out_vars = inputs, outputs
        real = ("Real", "Float64")
        self._n_in = sum(v.type in real for v in inputs)
        self._n_out = sum(v.type in real for v in outputs)
        self._vr_in = (ctypes.c_uint * self._n_in)(*[v.valueReference for v in inputs[:self._n_in]])
        self._vr_out = (ctypes.c_uint * self._n_out)(*[v.valueReference for v in outputs[:self._n_out]])
        self._in_groups = self._groups(inputs, self._n_in)
        self._out_groups = self._groups(outputs, self._n_out)
        self._feed = self.has_feedthrough
        self._bind_step_methods()
        params = {v.name: v for v in md.modelVariables
                  if v.causality in ("parameter", "structuralParameter")}
        self.parameters = {}
        for key, value in (parameters or {}).items():
            var = params.get(key)
            if var is None:
                raise ConfigError(f"FMU {md.modelName!r} has no parameter {key!r}; "
                                  f"parameters: {', '.join(sorted(params))}",
                                  key=f"components.{name}.parameters.{key}")
            self.parameters[key] = (var, value)
        #: The FMU's messages, (status, category, message), the last ``_LOG_MAX`` of them.
        self.log: collections.deque[tuple[str, str, str]] = collections.deque(maxlen=_LOG_MAX)
        self.log_dropped = 0
        self._log_key = next(_LOG_KEYS)
        _LOGGING[self._log_key] = self
        self._fmu = None
        self._unzipdir = None
        self._time = None
        self._failed = False
        self._last_in = None  # the bytes of the real inputs last set by the hot path

    def _bind_step_methods(self):
        """Choose ``output`` and ``advance`` once: the class's own methods are the FMI 2.0
        co-simulation hot path with float64 ports only; every other case is bound here, at
        construction, so that a wrapper set on the instance later stays in place."""
        typed = bool(self._in_groups or self._out_groups)
        if typed:
            self.output = self._output_any
        elif self.fmi3:
            self.output = self._output3
        if self.interface == "model_exchange":
            self.output = self._output_me
            self.advance = self._advance_me
        elif self.fmi3:
            self.advance = self._advance_cs3 if typed else self._advance3
        elif typed:
            self.advance = self._advance_cs2

    def _advance_me(self, t, h):
        self._me.advance(t, h)

    def _groups(self, variables, first):
        by_type = {}
        for i, v in enumerate(variables[first:], start=first):
            by_type.setdefault(v.type, []).append((v.valueReference, i))
        return [_Group(t, [vr for vr, _ in items], [i for _, i in items], self.fmi3)
                for t, items in by_type.items()]

    # -- diagnostics --------------------------------------------------------------

    def start_value(self, port: str) -> Any:
        """The model's start value of input ``port`` (None if it declares none)."""
        for v in self._in_vars:
            if v.name == port:
                return start_value(v)
        return None

    def _log_message(self, status, category, message):
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        cat = category.decode("utf-8", "replace") if isinstance(category, bytes) else str(category or "")
        if len(self.log) == self.log.maxlen:
            self.log_dropped += 1
        self.log.append((label, cat, text))

    def _fail(self, function, status):
        """The FMUError of a failed call; the instance counts as terminated from now on."""
        self._failed = status > 2  # Error or Fatal: only freeing is allowed afterwards
        label = _STATUS[status] if 0 <= status < len(_STATUS) else f"status {status}"
        reasons = [text for level, _, text in list(self.log)[-_LOG_KEEP:] if level in ("Error", "Fatal", "Warning")]
        reason = "; ".join(reasons[-3:]) or "the FMU gave no reason"
        return FMUError(f"{function} of {self.name} failed ({label}) at t = {self._time}: {reason} "
                        f"({self.path.name})")

    def _check(self, status, what):
        if status > 1:  # OK = 0, Warning = 1
            raise self._fail(what, status)

    def _call(self, function, method, *args):
        """One non-hot-path call through fmpy's checked wrapper, errors as FMUError."""
        from fmpy.fmi1 import FMICallException
        if self._failed:
            raise FMUError(f"{function} of {self.name}: refused, the FMU is terminated after an error")
        try:
            return method(*args)
        except FMICallException as exc:
            raise self._fail(exc.function, exc.status) from None

    # -- life cycle -------------------------------------------------------------

    def bind(self, u: np.ndarray, y: np.ndarray) -> None:
        super().bind(u, y)
        self._u_ptr = u.ctypes.data_as(_c_double_p) if len(u) else None
        self._y_ptr = y.ctypes.data_as(_c_double_p) if len(y) else None

    def _instantiate(self):
        md = self.model_description
        cs = self.interface == "co_simulation"
        identifier = (md.coSimulation if cs else md.modelExchange).modelIdentifier
        kwargs = dict(guid=md.guid, unzipDirectory=self._unzipdir, modelIdentifier=identifier,
                      instanceName=self.name)
        if self.fmi3:
            from fmpy.fmi3 import FMU3Model, FMU3Slave
            fmu = (FMU3Slave if cs else FMU3Model)(**kwargs)

            def log3(env, status, category, message):
                self._log_message(status, category, message)
            self._logger = log3
            return fmu, lambda: fmu.instantiate(loggingOn=False, logMessage=log3)
        from fmpy import calloc, free
        from fmpy.fmi2 import (FMU2Model, FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions)
        from fmpy.logging import addLoggerProxy
        fmu = (FMU2Slave if cs else FMU2Model)(**kwargs)
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _fmi2_logger()
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        callbacks.componentEnvironment = self._log_key
        # fmpy's proxy formats the variadic message and calls the one Python logger it
        # holds (a process-wide pointer): ours, which routes by componentEnvironment.
        # Registered again at every setup, in case other fmpy code replaced it.
        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks  # kept alive as long as the instance
        return fmu, lambda: fmu.instantiate(callbacks=callbacks)

    def setup(self, t0: float, h: float) -> None:
        self._unzipdir = tempfile.mkdtemp(prefix=f"hfcosim-{self.name}-")
        try:
            extract_fmu(self.path, self._unzipdir)
            with kept_cwd():
                fmu, instantiate = self._instantiate()
        except Exception as exc:  # missing binary, wrong platform, bad zip member
            self.close()
            raise FMUError(f"{self.path}: cannot load the FMU binary: {exc}") from None
        self._time = t0
        self._failed = False
        self.log.clear()
        self.log_dropped = 0
        try:
            instantiate()
        except Exception as exc:
            reason = "; ".join(text for _, _, text in list(self.log)[-3:]) or str(exc)
            fmu.freeLibrary()
            self.close()
            raise FMUError(f"instantiating {self.name} failed: {reason} ({self.path.name})") from None
        self._fmu = fmu
        try:
            self._initialise(fmu, t0, h)
        except FMUError:
            self.close()
            raise
        except Exception as exc:
            msg = str(exc)
            self.close()
            raise FMUError(f"component {self.name!r} ({self.path.name}): initialisation "
                           f"failed: {msg}") from None

    def _set_value(self, fmu, var, value):
        kind = type_class(var.type)
        vr = [var.valueReference]
        if self.fmi3:
            if var.type == "String":
                return self._call("fmi3SetString", fmu.setString, vr, [str(value)])
            if kind == "boolean":
                return self._call("fmi3SetBoolean", fmu.setBoolean, vr, [bool(value)])
            suffix = _TYPES[var.type][3]
            cast = float if kind == "real" else int
            return self._call(f"fmi3Set{suffix}", getattr(fmu, f"set{suffix}"), vr, [cast(value)])
        if var.type == "String":
            return self._call("fmi2SetString", fmu.setString, vr, [str(value)])
        if kind == "real":
            return self._call("fmi2SetReal", fmu.setReal, vr, [float(value)])
        if kind == "boolean":
            return self._call("fmi2SetBoolean", fmu.setBoolean, vr, [bool(value)])
        return self._call("fmi2SetInteger", fmu.setInteger, vr, [int(value)])

    def _initialise(self, fmu, t0, h):
        dll = fmu.dll
        self._c = fmu.component
        if self.fmi3:
            for var, value in self.parameters.values():
                self._set_value(fmu, var, value)
            self._call("fmi3EnterInitializationMode", fmu.enterInitializationMode, None, t0)
            self._set_real, self._get_real = dll.fmi3SetFloat64, dll.fmi3GetFloat64
        else:
            self._call("fmi2SetupExperiment", fmu.setupExperiment, None, t0)
            for var, value in self.parameters.values():
                self._set_value(fmu, var, value)
            self._call("fmi2EnterInitializationMode", fmu.enterInitializationMode)
            self._set_real, self._get_real = dll.fmi2SetReal, dll.fmi2GetReal
        prefix = "fmi3" if self.fmi3 else "fmi2"
        for group in self._in_groups:
            name = f"{prefix}Set{_TYPES[group.type_name][3] if self.fmi3 else _FMI2_FUNCTION[group.type_name]}"
            group.fn, group.name = getattr(dll, name), name
        for group in self._out_groups:
            name = f"{prefix}Get{_TYPES[group.type_name][3] if self.fmi3 else _FMI2_FUNCTION[group.type_name]}"
            group.fn, group.name = getattr(dll, name), name
        self._push_all()  # inputs of t0 (connected values are copied later; fixed ones are here)
        self._last_in = None
        self._call(f"{prefix}ExitInitializationMode", fmu.exitInitializationMode)
        if self.interface == "co_simulation":
            self._do_step = dll.fmi3DoStep if self.fmi3 else dll.fmi2DoStep
            if self.fmi3:
                self._flags = [ctypes.c_bool() for _ in range(3)] + [ctypes.c_double()]
                self._flag_refs = [ctypes.byref(f) for f in self._flags]
        else:
            self._me = _ModelExchange(self, fmu, t0, h)

    # -- stepping -----------------------------------------------------------------
    # ``output`` and ``advance`` below are the hot path of an FMI 2.0 co-simulation FMU
    # with float64 ports only; every other case gets ``_output_any`` / ``_advance_*``
    # bound on the instance by ``_initialise``.

    def output(self, t: float) -> None:
        self._time = t
        if self._feed and self._n_in:
            values = self.u.tobytes()
            if values != self._last_in:  # an input set is skipped when nothing changed
                status = self._set_real(self._c, self._vr_in, self._n_in, self._u_ptr)
                if status > 1:  # OK = 0, Warning = 1
                    raise self._fail("fmi2SetReal", status)
                self._last_in = values
        if self._n_out:
            status = self._get_real(self._c, self._vr_out, self._n_out, self._y_ptr)
            if status > 1:
                raise self._fail("fmi2GetReal", status)

    def advance(self, t: float, h: float) -> None:
        if self._n_in:
            values = self.u.tobytes()
            if values != self._last_in:
                status = self._set_real(self._c, self._vr_in, self._n_in, self._u_ptr)
                if status > 1:
                    raise self._fail("fmi2SetReal", status)
                self._last_in = values
        status = self._do_step(self._c, t, h, 1)
        if status > 1:
            raise self._fail("fmi2DoStep", status)

    def step_batch(self) -> Any:
        """The compiled stepper's handle of this FMU (:class:`hfcosim.fmu.stepper.Unit`), or None.

        Not None for a set-up co-simulation FMU whose ports are all 64-bit reals and whose
        ``output`` and ``advance`` are the class's own FMI 2.0 / 3.0 methods (a wrapper set on
        the instance or a subclass's override keeps the Python path), when the stepper is
        compiled and not switched off (``HFCOSIM_FMU_STEPPER=off``).
        """
        if (self.interface != "co_simulation" or self._in_groups or self._out_groups
                or self._fmu is None or self._failed):
            return None
        own = (FMUComponent._output3, FMUComponent._advance3) if self.fmi3 else \
            (FMUComponent.output, FMUComponent.advance)
        for method, func in zip((self.output, self.advance), own):
            if getattr(method, "__func__", None) is not func or getattr(method, "__self__", None) is not self:
                return None
        from . import stepper
        if not stepper.enabled() or stepper.load() is None:
            return None
        self._last_in = None  # the stepper keeps its own record of the inputs last set
        return stepper.Unit(self)

    def _push_reals(self):
        if self._failed:
            raise FMUError(f"{self.name}: refused, the FMU is terminated after an error")
        if self._n_in:
            c, n = self._c, self._n_in
            if self.fmi3:
                self._check(self._set_real(c, self._vr_in, n, self._u_ptr, n), "fmi3SetFloat64")
            else:
                self._check(self._set_real(c, self._vr_in, n, self._u_ptr), "fmi2SetReal")

    def _push_groups(self):
        c, fmi3, u = self._c, self.fmi3, self.u
        for g in self._in_groups:
            g.load(u)
            status = g.fn(c, g.vr, g.n, g.buf, g.n) if fmi3 else g.fn(c, g.vr, g.n, g.buf)
            self._check(status, g.name)

    def _groups_changed(self):
        """True if a non-real input differs from the value last set in the FMU."""
        u = self.u
        for g in self._in_groups:
            before = g.view.copy()
            g.load(u)
            if (before != g.view).any():
                return True
        return False

    def _push_all(self):
        self._push_reals()
        self._push_groups()

    def _pull_outputs(self):
        c, fmi3 = self._c, self.fmi3
        if self._n_out:
            n = self._n_out
            if fmi3:
                self._check(self._get_real(c, self._vr_out, n, self._y_ptr, n), "fmi3GetFloat64")
            else:
                self._check(self._get_real(c, self._vr_out, n, self._y_ptr), "fmi2GetReal")
        y = self.y
        for g in self._out_groups:
            status = g.fn(c, g.vr, g.n, g.buf, g.n) if fmi3 else g.fn(c, g.vr, g.n, g.buf)
            self._check(status, g.name)
            y[g.index] = g.view

    def _output_any(self, t):
        self._time = t
        if self._feed:
            self._push_all()
        self._pull_outputs()

    def _output_me(self, t):
        self._time = t
        self._me.sync_inputs(t, self._feed)
        self._pull_outputs()

    def _output3(self, t):
        self._time = t
        c = self._c
        if self._feed and self._n_in:
            values = self.u.tobytes()
            if values != self._last_in:
                status = self._set_real(c, self._vr_in, self._n_in, self._u_ptr, self._n_in)
                if status > 1:
                    raise self._fail("fmi3SetFloat64", status)
                self._last_in = values
        if self._n_out:
            status = self._get_real(c, self._vr_out, self._n_out, self._y_ptr, self._n_out)
            if status > 1:
                raise self._fail("fmi3GetFloat64", status)

    def _advance3(self, t, h):
        c, r = self._c, self._flag_refs
        if self._n_in:
            values = self.u.tobytes()
            if values != self._last_in:
                status = self._set_real(c, self._vr_in, self._n_in, self._u_ptr, self._n_in)
                if status > 1:
                    raise self._fail("fmi3SetFloat64", status)
                self._last_in = values
        status = self._do_step(c, t, h, True, r[0], r[1], r[2], r[3])
        if status > 1:
            raise self._fail("fmi3DoStep", status)
        if self._flags[1].value:
            raise self._terminated_by_fmu(t + h)

    def _advance_cs2(self, t, h):
        self._push_all()
        self._check(self._do_step(self._c, t, h, 1), "fmi2DoStep")

    def _advance_cs3(self, t, h):
        self._push_all()
        r = self._flag_refs
        self._check(self._do_step(self._c, t, h, True, r[0], r[1], r[2], r[3]), "fmi3DoStep")
        if self._flags[1].value:
            raise self._terminated_by_fmu(t + h)

    def _terminated_by_fmu(self, t):
        self._failed = True
        reason = "; ".join(text for _, _, text in list(self.log)[-3:]) or "no reason given"
        return FMUError(f"{self.name} requested termination at t = {t:g}: {reason} ({self.path.name})")

    def get(self, names: Iterable[str]) -> np.ndarray:
        """Current values of any real variables by name (not for the hot path)."""
        variables = {v.name: v for v in self.model_description.modelVariables}
        try:
            vrs = [variables[n].valueReference for n in names]
        except KeyError as exc:
            raise FMUError(f"component {self.name!r}: no variable {exc.args[0]!r}") from None
        if self.fmi3:
            return np.array(self._call("fmi3GetFloat64", self._fmu.getFloat64, vrs))
        return np.array(self._call("fmi2GetReal", self._fmu.getReal, vrs))

    def metrics(self) -> dict[str, Any]:
        me = getattr(self, "_me", None)
        return me.metrics() if me is not None else {}

    def close(self) -> None:
        fmu, self._fmu = self._fmu, None
        if fmu is not None:
            if not self._failed:  # after Error or Fatal only freeing is allowed
                try:
                    fmu.terminate()
                except Exception:
                    pass
            try:
                fmu.freeInstance()
            except Exception:
                pass
        self._me = None
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None


class _ModelExchange:
    """The integrator of a model-exchange FMU inside the communication steps."""

    def __init__(self, comp, fmu, t0, h):
        self.comp, self.fmu = comp, fmu
        md = comp.model_description
        self.fmi3 = comp.fmi3
        dll, c = fmu.dll, fmu.component
        self.c = c
        self.nx = md.numberOfContinuousStates
        self.nz = md.numberOfEventIndicators
        self.step_events = bool(md.modelExchange.needsCompletedIntegratorStep)
        p = "fmi3" if self.fmi3 else "fmi2"
        self._set_time = getattr(dll, f"{p}SetTime")
        self._set_x = getattr(dll, f"{p}SetContinuousStates")
        self._get_x = getattr(dll, f"{p}GetContinuousStates")
        self._get_dx = getattr(dll, "fmi3GetContinuousStateDerivatives" if self.fmi3 else "fmi2GetDerivatives")
        self._get_z = getattr(dll, f"{p}GetEventIndicators")
        # ctypes arrays: a few states are cheaper in Python floats than in numpy calls
        vector = ctypes.c_double * max(self.nx, 1)
        self.x = vector()
        self.z = (ctypes.c_double * max(self.nz, 1))()
        self._zt = (ctypes.c_double * max(self.nz, 1))()
        self._px, self._pz = self.x, self.z
        self.events = {"state": 0, "time": 0, "step": 0, "input": 0}
        self.h_max = float(comp.solver_step or h)
        self.next_event = math.inf
        self.time = t0
        self._discrete_update()
        self._call("EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._check(self._get_x(c, self._px, self.nx), "GetContinuousStates")
        self._read_z()
        self._k = [vector() for _ in range(4)]
        self._x0, self._xs, self._x1 = vector(), vector(), vector()
        from . import _integrator
        kernel = _integrator.load() if self.nx else None
        self.compiled = kernel is not None
        if kernel is not None:  # the RK4 step in C, calling the FMU's functions directly
            self._work = (ctypes.c_double * (5 * self.nx))()
            pointers = [ctypes.cast(f, ctypes.c_void_p) for f in (self._set_time, self._set_x, self._get_dx)]
            self._kernel, self._kernel_head = kernel, (c, *pointers)
            self._rk4 = self._rk4_compiled
            self._states_at = self._indicators_after_compiled_step
        self.cvode = None
        if comp.solver == "cvode":
            from fmpy.sundials import CVodeSolver

            class _Held:  # the inputs are held over the step; nothing to apply
                @staticmethod
                def apply(t, discrete=False):
                    return None
            # fmpy's fmi2/fmi3 wrappers take (pointer, n) like the solver expects
            get_dx = fmu.getContinuousStateDerivatives if self.fmi3 else fmu.getDerivatives
            self.cvode = CVodeSolver(nx=self.nx, nz=self.nz, get_x=fmu.getContinuousStates,
                                     set_x=fmu.setContinuousStates, get_dx=get_dx,
                                     get_z=fmu.getEventIndicators,
                                     get_nominals=fmu.getNominalsOfContinuousStates,
                                     set_time=fmu.setTime, input=_Held, startTime=t0,
                                     maxStep=self.h_max, relativeTolerance=comp.tolerance)

    def _name(self, what):
        return ("fmi3" if self.fmi3 else "fmi2") + what

    def _check(self, status, what):
        if status > 1:
            self.comp._check(status, self._name(what))

    def _call(self, what, method, *args):
        return self.comp._call(self._name(what), method, *args)

    def _read_z(self):
        if self.nz:
            self._check(self._get_z(self.c, self._pz, self.nz), "GetEventIndicators")

    def _discrete_update(self):
        """Event iteration (in Event Mode or Initialization Mode left just before)."""
        fmu = self.fmu
        needed, changed = True, False
        while needed:
            if self.fmi3:
                needed, terminate, _, values_changed, defined, t_next = self._call(
                    "UpdateDiscreteStates", fmu.updateDiscreteStates)
            else:
                needed, terminate, _, values_changed, defined, t_next = self._call(
                    "NewDiscreteStates", fmu.newDiscreteStates)
            if terminate:
                raise self.comp._terminated_by_fmu(self.time)
            changed = changed or values_changed
            self.next_event = t_next if defined else math.inf
        return changed

    def _event(self, t, in_event_mode=None):
        """Handle an event at ``t``: Event Mode, ``in_event_mode()`` (setting discrete inputs),
        the discrete update, back to Continuous-Time Mode."""
        fmu = self.fmu
        self._check(self._set_time(self.c, t), "SetTime")
        self._call("EnterEventMode", fmu.enterEventMode)
        if in_event_mode is not None:
            in_event_mode()
        self._discrete_update()
        self._call("EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        self._check(self._get_x(self.c, self._px, self.nx), "GetContinuousStates")
        self._read_z()
        if self.cvode is not None:
            self.cvode.reset(t)

    def sync_inputs(self, t, reals):
        """Set the inputs at ``t``: the real ones (if ``reals``) in Continuous-Time Mode; the
        discrete ones, when one changed, in Event Mode, as an event at ``t`` (FMI 2.0, 3.2.3)."""
        comp = self.comp
        if reals:
            comp._push_reals()
        if comp._in_groups and comp._groups_changed():
            self.events["input"] += 1
            self._event(t, comp._push_groups)

    def _completed_step(self, t):
        if not self.step_events:
            return
        enter, terminate = self._call("CompletedIntegratorStep", self.fmu.completedIntegratorStep)
        if terminate:
            raise self.comp._terminated_by_fmu(t)
        if enter:
            self.events["step"] += 1
            self._event(t)

    def _deriv(self, t, px, pdx):
        c, n = self.c, self.nx
        self._set_time(c, t)
        status = self._set_x(c, px, n)
        if status > 1:
            self._check(status, "SetContinuousStates")
        status = self._get_dx(c, pdx, n)
        if status > 1:
            self._check(status, "GetDerivatives")

    def _rk4(self, t, dt):
        """Classical RK4 from ``self._x0`` at ``t`` over ``dt`` into ``self._x1``."""
        k1, k2, k3, k4 = self._k
        x0, xs, d, n = self._x0, self._xs, self._deriv, self.nx
        if n == 0:  # a model without states: only the time moves
            return
        half = 0.5 * dt
        d(t, x0, k1)
        xs[:n] = [a + half * b for a, b in zip(x0, k1)]
        d(t + half, xs, k2)
        xs[:n] = [a + half * b for a, b in zip(x0, k2)]
        d(t + half, xs, k3)
        xs[:n] = [a + dt * b for a, b in zip(x0, k3)]
        d(t + dt, xs, k4)
        sixth = dt / 6.0
        self._x1[:n] = [a + sixth * (2.0 * (b2 + b3) + b1 + b4)
                        for a, b1, b2, b3, b4 in zip(x0, k1, k2, k3, k4)]

    def _rk4_compiled(self, t, dt):
        """:meth:`_rk4` by the compiled step (:mod:`hfcosim.fmu._integrator`)."""
        status = self._kernel(*self._kernel_head, t, dt, self._x0, self._x1, self.nx, self._work)
        if status > 1:
            self._check(status, "GetDerivatives (an RK4 stage)")

    def _indicators_after_compiled_step(self, t, x):
        """:meth:`_states_at` after :meth:`_rk4_compiled`, which left the FMU at ``t`` with ``x``."""
        if self.nz:
            self._check(self._get_z(self.c, self._zt, self.nz), "GetEventIndicators")
            return self._zt[:self.nz]
        return None

    def _states_at(self, t, x):
        """Set time and states; the event indicators there (a list), or None."""
        self._check(self._set_time(self.c, t), "SetTime")
        if self.nx:
            self._check(self._set_x(self.c, x, self.nx), "SetContinuousStates")
        if self.nz:
            self._check(self._get_z(self.c, self._zt, self.nz), "GetEventIndicators")
            return self._zt[:self.nz]
        return None

    @staticmethod
    def _crossed(z0, z1):
        """A strict sign change of an event indicator (leaving zero after an event is none)."""
        return any((a > 0.0 and b <= 0.0) or (a < 0.0 and b >= 0.0) for a, b in zip(z0, z1))

    def _rk4_substep(self, time, dt):
        """One RK4 substep from ``time``; a state event shortens it to the first crossing.

        Returns (dt taken, state event found).  The FMU is left at the end of the substep.
        """
        n = self.nx
        self._x0[:n] = self.x[:n]
        self._rk4(time, dt)
        z1 = self._states_at(time + dt, self._x1)
        found = bool(self.nz) and self._crossed(self.z[:self.nz], z1)
        if found:  # bisection on the substep length: the crossing lies in (lo, hi]
            lo, hi = 0.0, dt
            tol = 1e-12 * max(1.0, abs(time))
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                self._rk4(time, mid)
                if self._crossed(self.z[:self.nz], self._states_at(time + mid, self._x1)):
                    hi = mid
                else:
                    lo = mid
            dt = hi
            self._rk4(time, dt)
            z1 = self._states_at(time + dt, self._x1)
        self.x[:n] = self._x1[:n]
        if self.nz:
            self.z[:self.nz] = z1
        return dt, found

    def advance(self, t, h):
        """Integrate from ``t`` to ``t + h`` with the inputs held, handling every event on the way."""
        self.sync_inputs(t, True)
        t_end = t + h
        eps = 1e-12 * max(1.0, abs(t_end))
        time = t
        while t_end - time > eps:
            target = min(t_end, self.next_event)
            if self.cvode is not None:
                state_event, _, time = self.cvode.step(time, target)
                self._check(self._set_time(self.c, time), "SetTime")
            else:
                dt = min(self.h_max, target - time)
                if target - (time + dt) < eps:
                    dt = target - time
                dt, state_event = self._rk4_substep(time, dt)
                time = target if abs(target - (time + dt)) <= eps else time + dt
                self._check(self._set_time(self.c, time), "SetTime")
            self._completed_step(time)
            if state_event:
                self.events["state"] += 1
                self._event(time)
            elif abs(time - self.next_event) <= eps:
                self.events["time"] += 1
                self._event(time)
        self.time = t_end

    def metrics(self):
        return {f"{self.comp.name}.{kind}_events": n for kind, n in self.events.items()}


def parameter_value(component: FMUComponent, name: str) -> Any:
    """Value of FMU parameter ``name`` as configured, else its start value."""
    if name in component.parameters:
        return component.parameters[name][1]
    for var in component.model_description.modelVariables:
        if var.name == name:
            return start_value(var)
    raise FMUError(f"component {component.name!r}: no variable {name!r}")
