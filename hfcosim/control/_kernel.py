"""Compiled hot path of the chapter-5 cable PVFC (``_cable_kernel.c``), built and loaded once.

:func:`load` compiles ``_cable_kernel.c`` with :func:`hfcosim.fmu.compiler.cached_library`
(the compiler and flags of the FMU builds) into ``<cache>/kernels/`` (a sibling of the FMU
cache, :func:`hfcosim.fmu.build.cache_dir`), the file name carrying a hash of the source,
the flags and the compiler, written atomically; it loads the library with ctypes.  When no
compiler is found or the build fails, :func:`load` returns ``None`` and the controller
uses its Python reference path (nothing is logged, nothing raised).

:class:`CableKernel` holds the parameters of one :class:`CablePVFCController` in the C
struct and evaluates one control step: :meth:`CableKernel.call` (flat output buffer, the
controller's ``output()``) and :meth:`CableKernel.step` (the same dict as
``CablePVFCController.step``, for tests).
"""

import ctypes
import subprocess
from pathlib import Path

import numpy as np

from ..fmu import compiler
from ..errors import CompilerNotFoundError, ConfigError, SimulationError

__all__ = ["load", "CableKernel", "SOURCE", "MAX_CABLES"]

SOURCE = Path(__file__).with_name("_cable_kernel.c")
MAX_CABLES = 16
_RULES = {"fixed": 0, "a": 1, "b": 2, "c": 3}
OK, FIELD_AT_CENTRE, JACOBIAN_SINGULAR, EBAR_BELOW_FIELD, RANK_LOST, NONFINITE, BAD_SIZE = range(7)

_c_double_p = ctypes.POINTER(ctypes.c_double)
_ARR_D = ctypes.c_double * MAX_CABLES
_ARR_I = ctypes.c_int * MAX_CABLES


class Params(ctypes.Structure):
    """Mirror of ``hf_cable_params`` in ``_cable_kernel.c`` (same order and types)."""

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


_LIBRARY = None
_TRIED = False


def _build():
    from ..fmu.build import cache_dir
    try:
        target = compiler.cached_library("cable_kernel", [SOURCE], cache_dir().parent / "kernels",
                                         timeout=300)
    except CompilerNotFoundError:  # fall back to the Python step
        return None
    if target is None:
        return None
    lib = ctypes.CDLL(str(target))
    lib.hf_cable_step.restype = ctypes.c_int
    lib.hf_cable_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                  ctypes.c_double, ctypes.c_double, ctypes.c_void_p,
                                  ctypes.c_double, ctypes.c_void_p]
    for name in ("hf_cable_params_size", "hf_cable_max_cables"):
        getattr(lib, name).restype = ctypes.c_int
        getattr(lib, name).argtypes = []
    lib.hf_cable_out_size.restype = ctypes.c_int
    lib.hf_cable_out_size.argtypes = [ctypes.c_int]
    if (lib.hf_cable_params_size() != ctypes.sizeof(Params)
            or lib.hf_cable_max_cables() != MAX_CABLES):
        return None
    return lib


def load():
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

    Raises
    ------
    ValueError
        More cables than the kernel holds (:data:`MAX_CABLES`).
    """

    def __init__(self, ctrl, lib):
        n, nv = ctrl.n, ctrl.nv
        if not 3 <= n <= MAX_CABLES:
            raise ValueError(f"the C kernel holds 3 to {MAX_CABLES} cables, got {n}")
        m, f, lim = ctrl.model, ctrl.field, ctrl.limits
        p = Params()
        for name in ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2", "gravity"):
            setattr(p, name, float(getattr(m, name)))
        p.centre_x, p.centre_y = f.centre
        p.radius, p.sigma, p.speed, p.normal_gain = f.radius, f.sigma, f.speed, f.normal_gain
        p.direction = f.direction
        p.n, p.nv = n, nv
        for i, (a, ax, ay, b, bx, by) in enumerate(ctrl.cables._spec):
            p.from_body[i], p.from_x[i], p.from_y[i] = a, ax, ay
            p.to_body[i], p.to_x[i], p.to_y[i] = b, bx, by
            p.T_min[i], p.T_max[i], p.T0[i] = lim.T_min[i], lim.T_max[i], lim.T0[i]
        p.r = lim.r
        p.gamma_min, p.gamma_max = ctrl.gamma_min, ctrl.gamma_max
        p.gamma_nominal = ctrl.gamma_nominal
        p.rule = _RULES[ctrl.rule]
        p.E_bar, p.mf, p.h = ctrl.E_bar, ctrl.mf, float(ctrl.h)
        p.midpoint = 1 if ctrl.sampling_correction == "midpoint" else 0
        self.ctrl, self.lib, self.params = ctrl, lib, p
        self.n, self.nv = n, nv
        self.out = np.zeros(lib.hf_cable_out_size(n))
        self.qdv = np.zeros(max(nv, 1))
        self._fn = lib.hf_cable_step
        self._p = ctypes.addressof(p)
        self._out_p = self.out.ctypes.data
        self._qdv_p = self.qdv.ctypes.data

    def call(self, q1, q2, qd1, qd2, qdv, gamma_pred):
        """Run one step into :attr:`out` (layout in ``_cable_kernel.c``); the status code."""
        self.qdv[:self.nv] = qdv
        return self._fn(self._p, q1, q2, qd1, qd2, self._qdv_p, gamma_pred, self._out_p)

    def raise_for(self, status, q1, q2, t=None):
        """Raise the exception the Python path raises for a nonzero status."""
        c = self.ctrl
        where = f"at q = ({q1:.4f}, {q2:.4f}) rad"
        if status == FIELD_AT_CENTRE:
            raise SimulationError(f"component {c.name!r}: the velocity field is undefined at "
                                  f"the circle centre {where}")
        if status == JACOBIAN_SINGULAR:
            raise SimulationError(f"component {c.name!r}: arm Jacobian singular {where}")
        if status == EBAR_BELOW_FIELD:
            margin = float(self.out[self.n + 17])
            raise ConfigError(f"E_bar = {c.E_bar} J is below the field's kinetic energy "
                              f"1/2 V^T M V = {c.E_bar - margin:.6g} J {where}: raise E_bar",
                              file=c._file, key=f"components.{c.name}.E_bar")
        if status == RANK_LOST:
            det = float(self.out[self.n + 22])
            raise SimulationError(f"component {c.name!r}: structure matrix A(q) lost rank "
                                  f"(det A A^T = {det:.3g}) {where}")
        if status == NONFINITE:
            raise SimulationError(f"component {c.name!r}: non-finite tension at t = {t:g} s")
        raise SimulationError(f"component {c.name!r}: C kernel status {status}")

    def step(self, q1, q2, qd1, qd2, qdv, gamma_pred=None):
        """Same result as ``CablePVFCController.step`` (a dict), computed by the C kernel."""
        c = self.ctrl
        gp = c.gamma_nominal if gamma_pred is None else gamma_pred
        status = self.call(q1, q2, qd1, qd2, qdv, gp)
        if status not in (OK, NONFINITE):
            self.raise_for(status, q1, q2)
        n, o = self.n, self.out.tolist()
        intervals = {key: (None if o[n + 18 + j] else (o[n + 5 + 2 * j], o[n + 6 + 2 * j]))
                     for j, key in enumerate("abc")}
        return {"T": o[:n], "tau": (o[n], o[n + 1]), "tau_v": o[n + 23:n + 23 + self.nv],
                "gamma": o[n + 2], "intervals": intervals,
                "interval": intervals["abc"[int(o[n + 21])]], "saturated": bool(o[n + 11]),
                "violation": o[n + 12], "x": o[n + 15], "y": o[n + 16], "margin": o[n + 17]}
