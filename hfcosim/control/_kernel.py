"""Compiled hot paths of the chapter-5 cable controllers (``_cable_kernel.c``), built and loaded once.

:func:`load` compiles ``_cable_kernel.c`` with :func:`hfcosim.fmu.compiler.cached_library`
(the compiler and flags of the FMU builds) into ``<cache>/kernels/`` (a sibling of the FMU
cache, :func:`hfcosim.fmu.build.cache_dir`), the file name carrying a hash of the source,
the flags and the compiler, written atomically; it loads the library with ctypes.  When no
compiler is found or the build fails, :func:`load` returns ``None`` and the controller
uses its Python reference path (with ``kernel = "auto"`` it says so in one line on stderr,
once per process: :func:`hfcosim.control._arm_kernel.notice_fallback`; nothing raised).

:class:`CableKernel` holds the parameters of one :class:`CablePVFCController` in the C
struct and evaluates one control step: :meth:`CableKernel.call` (flat output buffer, the
controller's ``output()``) and :meth:`CableKernel.step` (the same dict as
``CablePVFCController.step``, for tests).

:class:`ComputedTorqueKernel` does the same for a
:class:`~hfcosim.control.cable_baselines.CableComputedTorqueController` (``hf_ct_step``:
the computed-torque law and the QP tensions by an exact active-set method, or the clipped
closed form); :func:`tension_qp` runs the compiled QP alone (``hf_tension_qp``, the
problem of :func:`hfcosim.control.tension.qp_tensions`).
"""

from __future__ import annotations

import ctypes
import math
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..fmu import compiler
from ..errors import CompilerNotFoundError, ConfigError, SimulationError

if TYPE_CHECKING:
    from .cable_pvfc import CablePVFCController

__all__ = ["load", "kernel_for", "CableKernel", "SOURCE", "MAX_CABLES", "Params", "Outputs", "Fused",
           "layout_mismatches", "CTParams", "CTOutputs", "CTFused", "CT_PORT_FIELDS",
           "ComputedTorqueKernel", "tension_qp"]

SOURCE = Path(__file__).with_name("_cable_kernel.c")
MAX_CABLES = 16
_RULES = {"fixed": 0, "a": 1, "b": 2, "c": 3}
(OK, FIELD_AT_CENTRE, JACOBIAN_SINGULAR, EBAR_BELOW_FIELD, RANK_LOST, NONFINITE, BAD_SIZE,
 KINETIC_ABOVE_EBAR, QP_FAILED) = range(9)
_DISTRIBUTIONS = {"qp": 0, "closed_form": 1}

_c_double_p = ctypes.POINTER(ctypes.c_double)
_ARR_D = ctypes.c_double * MAX_CABLES
_ARR_I = ctypes.c_int * MAX_CABLES


class Params(ctypes.Structure):
    """Mirror of ``hf_cable_params`` in ``_cable_kernel.c`` (checked by :func:`layout_mismatches`)."""

    _fields_ = [(name, ctypes.c_double) for name in
                ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2", "gravity",
                 "centre_x", "centre_y", "radius", "sigma", "speed", "normal_gain")] + [
        ("direction", ctypes.c_int), ("n", ctypes.c_int), ("nv", ctypes.c_int),
        ("from_body", _ARR_I), ("to_body", _ARR_I),
        ("from_x", _ARR_D), ("from_y", _ARR_D), ("to_x", _ARR_D), ("to_y", _ARR_D),
        ("T_min", _ARR_D), ("T_max", _ARR_D), ("T0", _ARR_D), ("r", ctypes.c_double),
        ("gamma_min", ctypes.c_double), ("gamma_max", ctypes.c_double),
        ("gamma_nominal", ctypes.c_double), ("rule", ctypes.c_int),
        ("E_bar", ctypes.c_double), ("mf", ctypes.c_double), ("h", ctypes.c_double),
        ("midpoint", ctypes.c_int)]


#: Members of :class:`Outputs` that are the controller's outputs after ``T1 ... Tn``, in
#: port order (one contiguous block of doubles).
PORT_FIELDS = ("tau1", "tau2", "gamma", "gamma_lo", "gamma_hi", "gamma_a_lo", "gamma_a_hi",
               "gamma_b_lo", "gamma_b_hi", "gamma_c_lo", "gamma_c_hi", "saturated",
               "tension_violation", "virtual_energy", "contour_error")


class Outputs(ctypes.Structure):
    """Mirror of ``hf_cable_out`` in ``_cable_kernel.c``: the results of one step.

    ``T`` (N, first n used), then :data:`PORT_FIELDS`; ``x``, ``y`` (m) end effector;
    ``margin`` (J) ``E_bar - 1/2 V^T M V``; ``rule_empty`` (rules a, b, c: 1 if empty);
    ``active_rule`` (0 a, 1 b, 2 c); ``rank_det`` (det A A^T when A lost rank);
    ``tau_v`` (first n - 2 used).  Checked by :func:`layout_mismatches`.
    """

    _fields_ = ([("T", _ARR_D)] + [(name, ctypes.c_double) for name in PORT_FIELDS] + [
        ("x", ctypes.c_double), ("y", ctypes.c_double), ("margin", ctypes.c_double),
        ("rule_empty", ctypes.c_int * 3), ("active_rule", ctypes.c_int),
        ("rank_det", ctypes.c_double), ("tau_v", _ARR_D)])


class Fused(ctypes.Structure):
    """Mirror of ``hf_cable_fused`` in ``_cable_kernel.c``: the controller's state between steps.

    What ``hf_cable_fused_output`` / ``hf_cable_fused_advance`` (the step in the FMU
    stepper's kernel signature) keep: the parameters' address, the last and the first
    step's results, the virtual velocities (and their initial values), the gamma of the
    previous step, the accounting of ``CablePVFCController._account``.  Checked by
    :func:`layout_mismatches`.
    """

    _fields_ = [("params", ctypes.c_void_p), ("out", Outputs), ("first", Outputs),
                ("qdv", _ARR_D), ("qdv0", _ARR_D)] + [
        (name, ctypes.c_double) for name in ("gamma_prev", "speed0", "kinetic0", "max_violation",
                                             "gamma_lo_applied", "gamma_hi_applied", "min_margin")] + [
        (name, ctypes.c_long) for name in ("steps", "infeasible_steps", "adapted_steps")] + [
        (name, ctypes.c_int) for name in ("has_speed0", "initialised", "have_first")]


class CTParams(ctypes.Structure):
    """Mirror of ``hf_ct_params``: the parameters of the computed-torque step.

    ``cable`` (:class:`Params`: model, field, routing, box; the PVFC members unused), ``Kv``
    (1/s), ``relax_weight`` (w of the relaxed QP), ``distribution`` (0 qp, 1 closed form).
    """

    _fields_ = [("cable", Params), ("Kv", ctypes.c_double), ("relax_weight", ctypes.c_double),
                ("distribution", ctypes.c_int)]


#: Members of :class:`CTOutputs` that are the computed-torque controller's outputs after
#: ``T1 ... Tn``, in port order.
CT_PORT_FIELDS = ("tau1", "tau2", "saturated", "tension_violation", "torque_error",
                  "virtual_energy", "contour_error")


class CTOutputs(ctypes.Structure):
    """Mirror of ``hf_ct_out``: ``T`` (N, first n used), :data:`CT_PORT_FIELDS`, ``x``,
    ``y`` (m), ``rank_det`` (det A A^T when A lost rank), ``iterations`` (active-set steps),
    ``feasible`` (qp: 1 when ``A T = tau`` was met inside the box)."""

    _fields_ = ([("T", _ARR_D)] + [(name, ctypes.c_double) for name in CT_PORT_FIELDS]
                + [("x", ctypes.c_double), ("y", ctypes.c_double), ("rank_det", ctypes.c_double),
                   ("iterations", ctypes.c_int), ("feasible", ctypes.c_int)])


class CTFused(ctypes.Structure):
    """Mirror of ``hf_ct_fused``: the computed-torque controller's accounting between steps."""

    _fields_ = [("params", ctypes.c_void_p), ("out", CTOutputs),
                ("max_violation", ctypes.c_double), ("max_torque_error", ctypes.c_double),
                ("steps", ctypes.c_long), ("saturated_steps", ctypes.c_long)]


def _mirror(structure: type[ctypes.Structure]) -> list[tuple[str, int, int]]:
    """(name, offset, size) of every member of a ctypes mirror, in declaration order."""
    return [(name, getattr(structure, name).offset, getattr(structure, name).size)
            for name, _ in structure._fields_]


def c_layout(lib: ctypes.CDLL, which: int) -> list[tuple[str, int, int]]:
    """(name, offset, size) of every member of ``hf_cable_params`` (``which = 0``),
    ``hf_cable_out`` (1), ``hf_cable_fused`` (2), ``hf_ct_params`` (3), ``hf_ct_out`` (4)
    or ``hf_ct_fused`` (5), as the compiled kernel declares them."""
    offset, size = ctypes.c_int(), ctypes.c_int()
    members = []
    while True:
        if which >= 3:
            name = lib.hf_ct_field(which - 3, len(members), ctypes.byref(offset), ctypes.byref(size))
        elif which == 2:
            name = lib.hf_cable_fused_field(len(members), ctypes.byref(offset), ctypes.byref(size))
        else:
            name = lib.hf_cable_field(which, len(members), ctypes.byref(offset), ctypes.byref(size))
        if name is None:
            return members
        members.append((name.decode(), offset.value, size.value))


def layout_mismatches(lib: ctypes.CDLL, params: type[ctypes.Structure] = Params,
                      outputs: type[ctypes.Structure] = Outputs,
                      fused: type[ctypes.Structure] = Fused,
                      ct_params: type[ctypes.Structure] = CTParams,
                      ct_outputs: type[ctypes.Structure] = CTOutputs,
                      ct_fused: type[ctypes.Structure] = CTFused) -> list[str]:
    """Where the ctypes mirrors differ from the structs of the compiled kernel ([] if nowhere).

    Compares every member's name, byte offset and size, the struct sizes and
    :data:`MAX_CABLES`, for the cable PVFC's structs and the computed torque's.
    """
    problems = []
    if lib.hf_cable_max_cables() != MAX_CABLES:
        problems.append(f"HF_MAX_CABLES = {lib.hf_cable_max_cables()}, MAX_CABLES = {MAX_CABLES}")
    for which, mirror, size in ((0, params, lib.hf_cable_params_size()),
                                (1, outputs, lib.hf_cable_out_size()),
                                (2, fused, lib.hf_cable_fused_size()),
                                (3, ct_params, lib.hf_ct_size(0)),
                                (4, ct_outputs, lib.hf_ct_size(1)),
                                (5, ct_fused, lib.hf_ct_size(2))):
        c_members, py_members = c_layout(lib, which), _mirror(mirror)
        if ctypes.sizeof(mirror) != size:
            problems.append(f"{mirror.__name__}: {ctypes.sizeof(mirror)} bytes, C: {size}")
        for k in range(max(len(c_members), len(py_members))):
            c = c_members[k] if k < len(c_members) else None
            py = py_members[k] if k < len(py_members) else None
            if c != py:
                problems.append(f"{mirror.__name__} member {k}: (name, offset, size) = {py}, "
                                f"C: {c}")
    return problems


_LIBRARY = None
_TRIED = False


def _open(path: Path) -> ctypes.CDLL:
    """Load the compiled kernel and declare its functions."""
    lib = ctypes.CDLL(str(path))
    lib.hf_cable_step.restype = ctypes.c_int
    lib.hf_cable_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                  ctypes.c_double, ctypes.c_double, ctypes.c_void_p,
                                  ctypes.c_double, ctypes.c_void_p]
    for phase in ("output", "advance"):  # only their addresses are used (by the FMU stepper)
        fn = getattr(lib, f"hf_cable_fused_{phase}")
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double,
                       ctypes.c_double]
    lib.hf_cable_fused_field.restype = ctypes.c_char_p
    lib.hf_cable_fused_field.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_int),
                                         ctypes.POINTER(ctypes.c_int)]
    for name in ("hf_cable_params_size", "hf_cable_out_size", "hf_cable_max_cables",
                 "hf_cable_fused_size"):
        getattr(lib, name).restype = ctypes.c_int
        getattr(lib, name).argtypes = []
    lib.hf_cable_field.restype = ctypes.c_char_p
    lib.hf_cable_field.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_int),
                                   ctypes.POINTER(ctypes.c_int)]
    lib.hf_ct_field.restype = ctypes.c_char_p
    lib.hf_ct_field.argtypes = lib.hf_cable_field.argtypes
    lib.hf_ct_size.restype = ctypes.c_int
    lib.hf_ct_size.argtypes = [ctypes.c_int]
    lib.hf_ct_step.restype = ctypes.c_int
    lib.hf_ct_step.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 4 + [ctypes.c_void_p]
    lib.hf_ct_fused_output.restype = ctypes.c_int
    lib.hf_ct_fused_output.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_double, ctypes.c_double]
    lib.hf_tension_qp.restype = ctypes.c_int
    lib.hf_tension_qp.argtypes = ([ctypes.c_int, _c_double_p, _c_double_p, ctypes.c_double,
                                   ctypes.c_double] + [_c_double_p] * 3
                                  + [ctypes.c_double, _c_double_p, ctypes.POINTER(ctypes.c_int)])
    return lib


def compile_library() -> ctypes.CDLL | None:
    """Compile (or find in the cache) and load the kernel, without the layout check.

    Returns ``None`` when the compiler rejects the source.

    Raises
    ------
    CompilerNotFoundError
        Without a C compiler.
    """
    target = compiler.cached_kernel("cable_kernel", SOURCE)
    return None if target is None else _open(target)


def _build() -> ctypes.CDLL | None:
    try:
        lib = compile_library()
    except CompilerNotFoundError:  # fall back to the Python step
        return None
    if lib is None or layout_mismatches(lib):
        return None
    return lib


def load() -> ctypes.CDLL | None:
    """The compiled kernel library (ctypes), or ``None`` when it cannot be built."""
    global _LIBRARY, _TRIED
    if not _TRIED:
        _TRIED = True
        try:
            _LIBRARY = _build()
        except (OSError, subprocess.SubprocessError):
            _LIBRARY = None
    return _LIBRARY


class CableKernel:
    """The C step of one :class:`~hfcosim.control.cable_pvfc.CablePVFCController`.

    Parameters
    ----------
    ctrl : CablePVFCController
        Read once (model, field, routing, limits, gamma settings, E_bar, m_f, h,
        sampling correction); the controller must be set up (``h`` known).
    lib : ctypes.CDLL
        From :func:`load`.

    Attributes
    ----------
    out : Outputs
        The results of the last :meth:`call`.
    tensions, ports, tau_v : numpy.ndarray
        Views of ``out``: the n tensions (N), the :data:`PORT_FIELDS` block (the
        controller's outputs after the tensions) and the n - 2 virtual torques.

    Raises
    ------
    ValueError
        More cables than the kernel holds (:data:`MAX_CABLES`), or controller outputs
        that are not ``T1 ... Tn`` followed by :data:`PORT_FIELDS`.
    """

    def __init__(self, ctrl: CablePVFCController, lib: ctypes.CDLL) -> None:
        n, nv = ctrl.n, ctrl.nv
        if not 3 <= n <= MAX_CABLES:
            raise ValueError(f"the C kernel holds 3 to {MAX_CABLES} cables, got {n}")
        if list(ctrl.outputs[n:]) != list(PORT_FIELDS):
            raise ValueError(f"controller outputs after the tensions are {ctrl.outputs[n:]}, "
                             f"the kernel writes {list(PORT_FIELDS)}")
        p = Params()
        _fill_cable(p, ctrl.model, ctrl.field, ctrl.cables, ctrl.limits)
        p.gamma_min, p.gamma_max = ctrl.gamma_min, ctrl.gamma_max
        p.gamma_nominal = ctrl.gamma_nominal
        p.rule = _RULES[ctrl.rule]
        p.E_bar, p.mf, p.h = ctrl.E_bar, ctrl.mf, float(ctrl.h)
        p.midpoint = 1 if ctrl.sampling_correction == "midpoint" else 0
        self.ctrl, self.lib, self.params = ctrl, lib, p
        self.n, self.nv = n, nv
        fused = Fused()  # the state of the step in the FMU stepper (fused_kernel)
        fused.params = ctypes.addressof(p)
        fused.gamma_prev = ctrl.gamma_nominal
        fused.has_speed0 = 0 if ctrl.virtual_speed0 is None else 1
        fused.speed0 = 0.0 if ctrl.virtual_speed0 is None else float(ctrl.virtual_speed0)
        fused.max_violation = 0.0
        fused.gamma_lo_applied, fused.gamma_hi_applied = math.inf, -math.inf
        fused.min_margin = math.inf
        self.fused = fused
        out = fused.out  # a view: the ctypes call and the fused step write the same results
        self.out = out
        self.tensions = np.ctypeslib.as_array(out.T)[:n]
        block = ctypes.c_double * len(PORT_FIELDS)
        self.ports = np.ctypeslib.as_array(block.from_buffer(out, Outputs.tau1.offset))
        self.tau_v = np.ctypeslib.as_array(out.tau_v)[:nv]
        self.qdv = np.zeros(max(nv, 1))
        self._fn = lib.hf_cable_step
        self._p = ctypes.addressof(p)
        self._out_p = ctypes.addressof(out)
        self._qdv_p = self.qdv.ctypes.data

    def call(self, q1: float, q2: float, qd1: float, qd2: float, qdv: Sequence[float],
             gamma_pred: float) -> int:
        """Run one step into :attr:`out`; the status code (0: OK)."""
        self.qdv[:self.nv] = qdv
        return self._fn(self._p, q1, q2, qd1, qd2, self._qdv_p, gamma_pred, self._out_p)

    def raise_for(self, status: int, q1: float, q2: float, t: float | None = None) -> None:
        """Raise the exception the Python path raises for a nonzero status."""
        raise self.error(status, q1, q2, t)

    def error(self, status: int, q1: float, q2: float, t: float | None = None) -> Exception:
        """The exception the Python path raises for a nonzero status."""
        c = self.ctrl
        where = f"at q = ({q1:.4f}, {q2:.4f}) rad"
        if status == KINETIC_ABOVE_EBAR:
            return ConfigError(f"the arm's initial kinetic energy {self.fused.kinetic0:.6g} J "
                               f"exceeds E_bar = {c.E_bar} J", file=c._file,
                               key=f"components.{c.name}.E_bar")
        if status == FIELD_AT_CENTRE:
            return SimulationError(f"component {c.name!r}: the velocity field is undefined at "
                                  f"the circle centre {where}")
        if status == JACOBIAN_SINGULAR:
            return SimulationError(f"component {c.name!r}: arm Jacobian singular {where}")
        if status == EBAR_BELOW_FIELD:
            margin = self.out.margin
            return ConfigError(f"E_bar = {c.E_bar} J is below the field's kinetic energy "
                               f"1/2 V^T M V = {c.E_bar - margin:.6g} J {where}: raise E_bar",
                               file=c._file, key=f"components.{c.name}.E_bar")
        if status == RANK_LOST:
            det = self.out.rank_det
            return SimulationError(f"component {c.name!r}: structure matrix A(q) lost rank "
                                  f"(det A A^T = {det:.3g}) {where}")
        if status == NONFINITE:
            return SimulationError(f"component {c.name!r}: non-finite tension at t = {t:g} s")
        return SimulationError(f"component {c.name!r}: C kernel status {status}")

    def intervals(self, o: Outputs | None = None) -> dict[str, tuple[float, float] | None]:
        """The gamma interval of each rule ("a", "b", "c") of the last step (or of ``o``),
        ``None`` if empty."""
        o = self.out if o is None else o
        empty = o.rule_empty
        return {"a": None if empty[0] else (o.gamma_a_lo, o.gamma_a_hi),
                "b": None if empty[1] else (o.gamma_b_lo, o.gamma_b_hi),
                "c": None if empty[2] else (o.gamma_c_lo, o.gamma_c_hi)}

    def step(self, q1: float, q2: float, qd1: float, qd2: float, qdv: Sequence[float],
             gamma_pred: float | None = None) -> dict[str, Any]:
        """Same result as ``CablePVFCController.step`` (a dict), computed by the C kernel."""
        c = self.ctrl
        gp = c.gamma_nominal if gamma_pred is None else gamma_pred
        status = self.call(q1, q2, qd1, qd2, qdv, gp)
        if status not in (OK, NONFINITE):
            self.raise_for(status, q1, q2)
        o = self.out
        intervals = self.intervals()
        return {"T": self.tensions.tolist(), "tau": (o.tau1, o.tau2),
                "tau_v": self.tau_v.tolist(), "gamma": o.gamma, "intervals": intervals,
                "interval": intervals["abc"[o.active_rule]], "saturated": bool(o.saturated),
                "violation": o.tension_violation, "x": o.x, "y": o.y, "margin": o.margin}


def kernel_for(component: Any, make: Any) -> Any:
    """The compiled step of a cable controller ``component``, ``make(component, lib)``, or None.

    ``component.kernel`` ``"python"`` (or ``"auto"`` with ``HFCOSIM_KERNEL=python``): None;
    ``"auto"``: None with one line saying so when the library cannot be built; ``"c"``: a
    :class:`ConfigError` naming the key then.  More than :data:`MAX_CABLES` cables: None.
    """
    import os
    from ..errors import ConfigError
    from ._arm_kernel import ENV_VAR, notice_fallback
    if component.kernel == "python" or (component.kernel == "auto" and os.environ.get(ENV_VAR, "") == "python"):
        return None
    lib = load() if component.n <= MAX_CABLES else None
    if lib is not None:
        return make(component, lib)
    if component.kernel == "auto" and component.n <= MAX_CABLES:
        notice_fallback()
    elif component.kernel == "c":
        raise ConfigError("the compiled C kernel is not available (no C compiler, or more "
                          f"than {MAX_CABLES} cables); allowed: \"auto\" or \"python\"",
                          file=component._file, key=f"components.{component.name}.kernel")
    return None


def _fill_cable(p: Params, model: Any, field: Any, cables: Any, limits: Any) -> None:
    """The model, field, routing and box members of ``p``."""
    for name in ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2", "gravity"):
        setattr(p, name, float(getattr(model, name)))
    p.centre_x, p.centre_y = field.centre
    p.radius, p.sigma, p.speed, p.normal_gain = field.radius, field.sigma, field.speed, field.normal_gain
    p.direction = field.direction
    p.n, p.nv = cables.n, cables.n - 2
    for i, (a, ax, ay, b, bx, by) in enumerate(cables._spec):
        p.from_body[i], p.from_x[i], p.from_y[i] = a, ax, ay
        p.to_body[i], p.to_x[i], p.to_y[i] = b, bx, by
        p.T_min[i], p.T_max[i], p.T0[i] = limits.T_min[i], limits.T_max[i], limits.T0[i]
    p.r = limits.r


def tension_qp(lib: ctypes.CDLL, row1: Sequence[float], row2: Sequence[float], tau: Sequence[float],
               T_min: Sequence[float], T_max: Sequence[float], T_ref: Sequence[float],
               relax_weight: float = 1e6) -> tuple[np.ndarray, int, int]:
    """The compiled tension QP (``hf_tension_qp``) on one problem, for tests.

    Returns ``(T, status, iterations)``: status 1 (``A T = tau`` met in the box), 0 (the
    relaxed problem was solved, T clipped to the box), negative on a failure (-1 rank,
    -2 iteration cap, -3 size); the same problem as
    :func:`hfcosim.control.tension.qp_tensions`.
    """
    n = len(row1)
    if not 1 <= n <= MAX_CABLES or not len(row2) == len(T_min) == len(T_max) == len(T_ref) == n:
        raise ValueError(f"tension_qp: rows, limits and T_ref need 1 to {MAX_CABLES} equal lengths")
    arrays = [np.ascontiguousarray(v, dtype=float) for v in (row1, row2, T_ref, T_min, T_max)]
    T = np.zeros(n)
    iterations = ctypes.c_int()
    ptr = [a.ctypes.data_as(_c_double_p) for a in arrays]
    status = lib.hf_tension_qp(n, ptr[0], ptr[1], float(tau[0]), float(tau[1]), ptr[2], ptr[3],
                               ptr[4], float(relax_weight), T.ctypes.data_as(_c_double_p),
                               ctypes.byref(iterations))
    return T, status, iterations.value


class ComputedTorqueKernel:
    """The C step of one :class:`~hfcosim.control.cable_baselines.CableComputedTorqueController`.

    Parameters
    ----------
    ctrl : CableComputedTorqueController
        Read once (model, field, routing, limits, Kv, distribution).
    lib : ctypes.CDLL
        From :func:`load`.

    Attributes
    ----------
    out : CTOutputs
        The results of the last :meth:`call` (inside :attr:`fused`).
    fused : CTFused
        The state of the step run by the FMU stepper (``hf_ct_fused_output``).
    tensions, ports : numpy.ndarray
        Views of ``out``: the n tensions (N) and the :data:`CT_PORT_FIELDS` block.

    Raises
    ------
    ValueError
        More cables than the kernel holds, an unknown distribution, or controller outputs
        that are not ``T1 ... Tn`` followed by :data:`CT_PORT_FIELDS`.
    """

    def __init__(self, ctrl: Any, lib: ctypes.CDLL) -> None:
        n = ctrl.n
        if not 3 <= n <= MAX_CABLES:
            raise ValueError(f"the C kernel holds 3 to {MAX_CABLES} cables, got {n}")
        if list(ctrl.outputs[n:]) != list(CT_PORT_FIELDS):
            raise ValueError(f"controller outputs after the tensions are {ctrl.outputs[n:]}, "
                             f"the kernel writes {list(CT_PORT_FIELDS)}")
        if ctrl.distribution not in _DISTRIBUTIONS:
            raise ValueError(f"unknown distribution {ctrl.distribution!r}")
        p = CTParams()
        _fill_cable(p.cable, ctrl.model, ctrl.field, ctrl.cables, ctrl.limits)
        p.Kv = ctrl.Kv
        p.relax_weight = ctrl.relax_weight
        p.distribution = _DISTRIBUTIONS[ctrl.distribution]
        self.ctrl, self.lib, self.params, self.n = ctrl, lib, p, n
        fused = CTFused()
        fused.params = ctypes.addressof(p)
        self.fused = fused
        out = fused.out
        self.out = out
        self.tensions = np.ctypeslib.as_array(out.T)[:n]
        block = ctypes.c_double * len(CT_PORT_FIELDS)
        self.ports = np.ctypeslib.as_array(block.from_buffer(out, CTOutputs.tau1.offset))
        self._fn = lib.hf_ct_step
        self._p = ctypes.addressof(p)
        self._out_p = ctypes.addressof(out)

    def call(self, q1: float, q2: float, qd1: float, qd2: float) -> int:
        """Run one step into :attr:`out`; the status code (0: OK)."""
        return self._fn(self._p, q1, q2, qd1, qd2, self._out_p)

    def error(self, status: int, q1: float, q2: float, t: float | None = None) -> Exception:
        """The exception the Python path raises for a nonzero status."""
        name = self.ctrl.name
        where = f"at q = ({q1:.4f}, {q2:.4f}) rad"
        if status == FIELD_AT_CENTRE:
            return SimulationError(f"component {name!r}: the velocity field is undefined at "
                                   f"the circle centre {where}")
        if status == JACOBIAN_SINGULAR:
            return SimulationError(f"component {name!r}: arm Jacobian singular {where}")
        if status == RANK_LOST:
            return SimulationError(f"component {name!r}: structure matrix A(q) lost rank "
                                   f"(det A A^T = {self.out.rank_det:.3g}) {where}")
        if status == NONFINITE:
            return SimulationError(f"component {name!r}: non-finite tension at t = {t:g} s")
        if status == QP_FAILED:
            return SimulationError(f"component {name!r}: the tension QP's active-set method did "
                                   f"not end {where}")
        return SimulationError(f"component {name!r}: C kernel status {status}")

    def step(self, q1: float, q2: float, qd1: float, qd2: float) -> dict[str, Any]:
        """Same result as ``CableComputedTorqueController.step`` (a dict), computed in C."""
        status = self.call(q1, q2, qd1, qd2)
        if status not in (OK, NONFINITE):
            raise self.error(status, q1, q2)
        o = self.out
        return {"T": self.tensions.tolist(), "tau": (o.tau1, o.tau2),
                "saturated": bool(o.saturated), "violation": o.tension_violation,
                "torque_error": o.torque_error, "x": o.x, "y": o.y}
