"""Compiled FMU stepper: the FMU side of one phase of a step in one foreign call.

In the Python path every FMI call of a co-simulation FMU is one ctypes call (about 1 us
each: a step of two FMUs makes seven).  The master (:mod:`hfcosim.cosim.master`, "Batches")
hands each maximal run of consecutive FMU components of a phase to :func:`fuse`, which
returns one callable: a single call of ``hf_stepper_run`` in ``_stepper.c`` that makes
the connection copies and the ``SetReal`` / ``GetReal`` / ``DoStep`` calls of the whole run
(FMI 2.0 ``fmi2...Real`` or FMI 3.0 ``fmi3...Float64``) through the function pointers fmpy
loaded, in the order and with the checks of the Python path
(:class:`hfcosim.fmu.component.FMUComponent`): an input set is skipped when the inputs are
bit for bit the values last set, each status above Warning stops the run and raises the
error the Python path raises (naming the FMU and the call), fmi3DoStep's
``terminateSimulation`` too.  fmpy still loads, instantiates, initialises and terminates.

Only co-simulation FMUs whose ports are all 64-bit reals, driven by the class's own step
methods (no wrapper set on the instance, no subclass override), take part
(:meth:`FMUComponent.step_batch`); every other component keeps its Python path between the
runs, unless it has a compiled step of its own and hands it over as a :class:`Kernel`
(``int kernel(void *context, const double *u, double *y, double t, double h)``): then it
runs inside the same call as its FMU neighbours.  A kernel that computes only the usual
case of a step (the chapter-3 estimators: valid estimates only) hands the other steps
back: its hand-back status stops the call, the component's Python path makes that step,
and the call resumes at the next operation, so the order of every computation stays that
of the Python path.

When every component of a system is in these calls (each phase one call, no Python
component in the loop), :func:`steps` gives the master one call for whole steps:
``hf_stepper_steps`` makes the output call, the recorded row and the advance call of up to
255 steps in C, the master keeping the steps at which it has more to do (the master's
docstring, "Batches").

The C source is compiled once with :func:`hfcosim.fmu.compiler.cached_library` into
``<cache>/kernels/`` (like the cable kernel): as a CPython extension when Python's headers
are installed (its ``run`` costs about a tenth of a ctypes call), else as a plain library
called through ctypes.  Without a compiler, or
when the build or the layout check fails, :func:`load` returns ``None`` and says so in one
line (a warning of the ``hfcosim`` logger, once per process); the Python path runs, with
the same results.  ``HFCOSIM_FMU_STEPPER=off`` (:data:`ENV`) forces the Python path;
``HFCOSIM_FMU_STEPPER=phases`` keeps one call per phase of each step (no :func:`steps`).
"""

from __future__ import annotations

import ctypes
import functools
import importlib.machinery
import importlib.util
import logging
import os
import subprocess
import sysconfig
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CompilerNotFoundError, FMUError
from . import compiler

if TYPE_CHECKING:
    from .component import FMUComponent

__all__ = ["ENV", "PHASES", "SOURCE", "KERNEL_TYPE", "load", "enabled", "Unit", "Kernel", "fuse", "steps",
           "layout_mismatches"]

#: Environment variable: ``off`` (or ``python``, ``0``) forces the Python path; ``phases``
#: keeps one call per phase of each step (no :func:`steps`).
ENV = "HFCOSIM_FMU_STEPPER"
#: The value of :data:`ENV` that keeps one call per phase.
PHASES = "phases"
#: The C source of the stepper.
SOURCE = Path(__file__).with_name("_stepper.c")

SET, GET, STEP, TERMINATE, KERNEL, HANDBACK = 1, 2, 4, 8, 16, 32  # HF_SET ... in _stepper.c
#: The C type of a compiled component's step that a :class:`Kernel` hands to the stepper:
#: ``int kernel(void *context, const double *u, double *y, double t, double h)``, 0 for success.
KERNEL_TYPE = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_double),
                               ctypes.POINTER(ctypes.c_double), ctypes.c_double, ctypes.c_double)
_LOG = logging.getLogger("hfcosim")


class Fmu(ctypes.Structure):
    """Mirror of ``hf_fmu`` in ``_stepper.c``."""

    _fields_ = [("instance", ctypes.c_void_p), ("set_real", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("vr_in", ctypes.c_void_p), ("vr_out", ctypes.c_void_p),
                ("u", ctypes.c_void_p), ("y", ctypes.c_void_p), ("last", ctypes.c_void_p),
                ("n_in", ctypes.c_int64), ("n_out", ctypes.c_int64),
                ("fmi3", ctypes.c_int32), ("have_last", ctypes.c_int32)]


class Op(ctypes.Structure):
    """Mirror of ``hf_op`` in ``_stepper.c``."""

    _fields_ = [("fmu", ctypes.c_void_p), ("src", ctypes.c_void_p), ("dst", ctypes.c_void_p),
                ("n_copy", ctypes.c_int64), ("what", ctypes.c_int32), ("handback", ctypes.c_int32),
                ("kernel", ctypes.c_void_p), ("context", ctypes.c_void_p),
                ("u", ctypes.c_void_p), ("y", ctypes.c_void_p)]


class Plan(ctypes.Structure):
    """Mirror of ``hf_plan`` in ``_stepper.c``."""

    _fields_ = [("ops", ctypes.c_void_p), ("signals", ctypes.c_void_p), ("n_ops", ctypes.c_int64),
                ("failed_op", ctypes.c_int64), ("failed_call", ctypes.c_int32),
                ("failed_status", ctypes.c_int32)]


class Loop(ctypes.Structure):
    """Mirror of ``hf_loop`` in ``_stepper.c``."""

    _fields_ = [("output", ctypes.c_void_p), ("advance", ctypes.c_void_p), ("rec_idx", ctypes.c_void_p),
                ("rec", ctypes.c_void_p), ("times", ctypes.c_void_p), ("t0", ctypes.c_double),
                ("h", ctypes.c_double), ("n_rec", ctypes.c_int64), ("rows", ctypes.c_int64),
                ("every", ctypes.c_int64),
                ("k", ctypes.c_int64), ("row", ctypes.c_int64), ("failed", ctypes.c_int32),
                ("reserved", ctypes.c_int32)]


_STATE: dict[str, Any] = {}


def layout_mismatches(lib: ctypes.CDLL) -> list[str]:
    """Where the ctypes mirrors differ in size from the structs of the compiled stepper."""
    return [f"{mirror.__name__}: {ctypes.sizeof(mirror)} bytes, C: {lib.hf_stepper_sizes(k)}"
            for k, mirror in enumerate((Fmu, Op, Plan, Loop)) if ctypes.sizeof(mirror) != lib.hf_stepper_sizes(k)]


def _open(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.hf_stepper_run.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_double, ctypes.c_double]
    lib.hf_stepper_run.restype = ctypes.c_int
    lib.hf_stepper_steps.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_int64]
    lib.hf_stepper_steps.restype = ctypes.c_int
    lib.hf_stepper_sizes.argtypes = [ctypes.c_int]
    lib.hf_stepper_sizes.restype = ctypes.c_int
    return lib


def _python_headers() -> tuple[list[str], list[str]] | None:
    """(include folders, defines) of a build as a CPython extension, or None without Python.h."""
    include = sysconfig.get_paths().get("include")
    if not include or not (Path(include) / "Python.h").is_file():
        return None
    # the ABI tag only enters the cache hash: a library built for another Python is never loaded
    return [include], ["HF_PYTHON_MODULE=1", f"HF_PYTHON_ABI={sysconfig.get_config_var('SOABI') or 'none'}"]


def _import_extension(path: Path) -> Any:
    loader = importlib.machinery.ExtensionFileLoader("hfcosim_fmu_stepper", str(path))
    spec = importlib.util.spec_from_file_location("hfcosim_fmu_stepper", str(path), loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def _build() -> tuple[ctypes.CDLL | None, Any, str]:
    """(library, extension module or None, why not built)."""
    from .build import cache_dir
    folder = cache_dir().parent / "kernels"
    python = _python_headers()
    try:
        target = None
        if python is not None:  # as a CPython extension (its run() is a cheaper call than ctypes')
            target = compiler.cached_library("fmu_stepper_py", [SOURCE], folder, include_dirs=python[0],
                                             defines=python[1], timeout=300)
        extension = target is not None
        if target is None:  # plain C, called through ctypes
            target = compiler.cached_library("fmu_stepper", [SOURCE], folder, timeout=300)
    except CompilerNotFoundError:
        return None, None, "no C compiler found (set CC or install gcc)"
    except (OSError, subprocess.SubprocessError) as exc:
        return None, None, f"the C compiler could not be run ({exc})"
    if target is None:
        return None, None, f"the compiler rejected {SOURCE.name}"
    lib = _open(target)
    problems = layout_mismatches(lib)
    if problems:
        return None, None, f"its structs differ from their mirrors ({'; '.join(problems)})"
    module = None
    if extension:
        try:
            module = _import_extension(target)
        except ImportError:
            module = None
    return lib, module, ""


def load() -> ctypes.CDLL | None:
    """The compiled stepper (ctypes), built on first use; ``None`` when it cannot be built.

    The first failure is reported in one line (a warning of the ``hfcosim`` logger); the
    FMUs then run through the Python path, with the same results.
    """
    if "lib" not in _STATE:
        lib, module, why = _build()
        _STATE["lib"], _STATE["extension"] = lib, module
        if lib is None:
            _LOG.warning("hfcosim: FMU stepper not compiled: %s; the FMU calls run through Python "
                         "(same results, slower)", why)
    return _STATE["lib"]


def enabled() -> bool:
    """False when :data:`ENV` forces the Python path (``off``, ``python``, ``0``, ``false``, ``no``)."""
    return os.environ.get(ENV, "").strip().lower() not in ("off", "python", "0", "false", "no")


class Unit:
    """One FMU component as the stepper drives it (what :meth:`FMUComponent.step_batch` returns).

    Holds the ``hf_fmu`` struct (its pointers into the component's value-reference arrays
    and the master's signal array, the buffer of the inputs last set) and turns a failed
    call into the component's own error.

    Parameters
    ----------
    comp : FMUComponent
        Set up (instantiated and initialised), co-simulation, 64-bit real ports only.
    """

    def __init__(self, comp: FMUComponent) -> None:
        self.comp = comp
        self.fuse = fuse  # the master fuses consecutive batches with the same fuse
        self.steps = steps  # and runs whole steps in one call when its phases are one call each
        self.feed = bool(comp._feed)
        self.fmi3 = bool(comp.fmi3)
        self._last = (ctypes.c_double * max(comp._n_in, 1))()
        f = Fmu()
        c = comp._c
        f.instance = c if isinstance(c, int) else ctypes.cast(c, ctypes.c_void_p).value
        f.set_real = ctypes.cast(comp._set_real, ctypes.c_void_p).value
        f.get_real = ctypes.cast(comp._get_real, ctypes.c_void_p).value
        f.do_step = ctypes.cast(comp._do_step, ctypes.c_void_p).value
        f.vr_in, f.vr_out = ctypes.addressof(comp._vr_in), ctypes.addressof(comp._vr_out)
        f.u = comp.u.ctypes.data if comp._n_in else None
        f.y = comp.y.ctypes.data if comp._n_out else None
        f.last = ctypes.addressof(self._last)
        f.n_in, f.n_out = comp._n_in, comp._n_out
        f.fmi3 = int(self.fmi3)
        f.have_last = 0
        self.struct = f

    def error(self, call: int, status: int, t: float, h: float) -> FMUError:
        """The error the Python path raises when ``call`` returned ``status`` at ``t``."""
        comp = self.comp
        comp._time = t
        if call == TERMINATE:
            return comp._terminated_by_fmu(t + h)
        names = {SET: "SetFloat64", GET: "GetFloat64", STEP: "DoStep"} if self.fmi3 else \
            {SET: "SetReal", GET: "GetReal", STEP: "DoStep"}
        return comp._fail(("fmi3" if self.fmi3 else "fmi2") + names[call], status)


class Kernel:
    """A compiled (non-FMU) component as the stepper drives it, beside the FMUs of its phase.

    A component with a C step returns one from its ``step_batch()`` (and None when
    :func:`enabled` is False or :func:`load` is None, so that ``HFCOSIM_FMU_STEPPER=off``
    gives the Python reference); the master then fuses it with its FMU neighbours into one
    call per phase, which runs without the GIL (as a ctypes call does).  The kernel must
    compute what the component's ``output`` / ``advance`` computes, from ``u`` into ``y``
    (and its own state), and return 0, or a nonzero status that ``error`` turns into the
    exception the Python path raises.

    Parameters
    ----------
    comp : Component
        Bound to the master's array (its ``u`` and ``y`` are the kernel's arguments).
    output, advance : int or None
        Addresses of the kernel functions (:data:`KERNEL_TYPE`) of the output and the advance
        phase (None: nothing to do in that phase).
    context : int or None
        The first argument of both (the component's C state).
    error : callable
        ``error(status, t, h)``: the exception to raise for a nonzero status.
    handback : (int, callable) or None
        ``(status, python_step)``: the nonzero status with which the kernel hands a step
        back, and ``python_step(phase, t, h)``, which makes that step on the component's
        Python path (and may raise as the component does); the call then goes on with the
        next operation.  None: every nonzero status is an error.
    """

    def __init__(self, comp: Any, output: int | None, advance: int | None, context: int | None,
                 error: Callable[[int, float, float], BaseException],
                 handback: tuple[int, Callable[[str, float, float], None]] | None = None) -> None:
        self.comp, self.fuse, self.steps = comp, fuse, steps
        self.kernels = {"output": output, "advance": advance}
        self.context, self._error = context, error
        if handback is not None and not (isinstance(handback[0], int) and handback[0] != 0):
            raise ValueError(f"a hand-back status must be a nonzero int, got {handback[0]!r}")
        self.handback = handback

    def error(self, call: int, status: int, t: float, h: float) -> BaseException:
        """The component's exception for the nonzero ``status`` of its kernel."""
        return self._error(status, t, h)


def fuse(phase: str, items: Sequence[tuple[Unit | None, np.ndarray | None, np.ndarray | None]],
         signals: np.ndarray) -> Callable[..., None]:
    """One call for a run of the master's phase ``phase``.

    Parameters
    ----------
    phase : {"output", "advance"}
        Output phase: each unit sets its inputs (direct feedthrough only) and gets its
        outputs; advance phase: each unit sets its inputs and does its step.
    items : sequence of (unit, dst, src)
        In order: copy ``signals[dst] = signals[src]`` (index arrays, or None for no copy),
        then the calls of ``unit`` (a :class:`Unit` or a :class:`Kernel`; None: copies only).
    signals : numpy.ndarray
        The master's float64 signal array (its address must not change).

    Returns
    -------
    callable
        ``call(t)`` for the output phase, ``call(t, h)`` for the advance phase; raises the
        component's :class:`~hfcosim.errors.FMUError` when a call fails.
    """
    lib = load()
    if lib is None:
        raise FMUError("the FMU stepper is not compiled")
    if phase not in ("output", "advance"):
        raise ValueError(f"unknown phase {phase!r}")
    if signals.dtype != np.float64 or not signals.flags.c_contiguous:
        raise ValueError("signals must be a contiguous float64 array")
    ops = (Op * len(items))()
    keep: list[Any] = [ops, items, signals]
    for k, (unit, dst, src) in enumerate(items):
        op = ops[k]
        if dst is not None and len(dst):
            d = np.ascontiguousarray(dst, dtype=np.int64)
            s = np.ascontiguousarray(src, dtype=np.int64)
            if d.shape != s.shape or d.ndim != 1:
                raise ValueError(f"copy of {s.shape} sources into {d.shape} targets")
            if min(d.min(), s.min()) < 0 or max(d.max(), s.max()) >= signals.size:
                raise ValueError(f"copy index outside the {signals.size} signals")
            keep += [d, s]
            op.dst, op.src, op.n_copy = d.ctypes.data, s.ctypes.data, len(d)
        if isinstance(unit, Kernel):
            kernel = unit.kernels[phase]
            if kernel is not None:
                comp = unit.comp
                op.what, op.kernel, op.context = KERNEL, kernel, unit.context
                if unit.handback is not None:
                    op.handback = unit.handback[0]
                op.u = comp.u.ctypes.data if len(comp.u) else None
                op.y = comp.y.ctypes.data if len(comp.y) else None
        elif unit is not None:
            op.fmu = ctypes.addressof(unit.struct)
            op.what = ((SET if unit.feed else 0) | GET) if phase == "output" else (SET | STEP)
    plan = Plan()
    plan.ops, plan.signals, plan.n_ops = ctypes.addressof(ops), signals.ctypes.data, len(items)
    keep.append(plan)
    ref = ctypes.addressof(plan)

    def error(t, h=0.0):
        unit = items[plan.failed_op][0]
        return unit.error(plan.failed_call, plan.failed_status, t, h)

    def fail(t, h=0.0):
        """After a stopped run: the hand-back's Python step (then return), or raise the failure."""
        if plan.failed_call == HANDBACK:
            items[plan.failed_op][0].handback[1](phase, t, h)
            return
        raise error(t, h)

    run = lib.hf_stepper_run

    def resume(t, h=0.0):
        """The rest of a run stopped by a hand-back (or a failure, raised): as the call would go on."""
        while True:
            fail(t, h)
            if not run(ref, plan.failed_op + 1, t, h):
                return

    extension = _STATE.get("extension")
    if extension is not None:  # run(ref, fail, t[, h]) in C: no Python frame per call
        call = functools.partial(extension.run, ref, fail)
    elif phase == "output":
        def call(t):
            if run(ref, 0, t, 0.0):
                resume(t)
    else:
        def call(t, h):
            if run(ref, 0, t, h):
                resume(t, h)
    call.keep = keep  # the structs and arrays the C side points into live as long as the call
    # what steps() needs: the plan, its signals, the error of its failed call, the rest of a stopped run
    call.plan_address, call.signals, call.phase, call.error, call.resume = ref, signals, phase, error, resume
    return call


def steps(output: Callable[..., None], advance: Callable[..., None], rec: np.ndarray, times: np.ndarray,
          rec_idx: np.ndarray, every: int, t0: float, h: float) -> Callable[[int, int, int], tuple] | None:
    """One call for whole steps of a master whose phases are one :func:`fuse` call each.

    When every component of a system is in the stepper's output call and in its advance
    call (``output`` and ``advance``, what :func:`fuse` returned; the advance call makes
    every input copy), the master's step ``k`` is: run ``output`` at ``t = t0 + k h``,
    record ``signals[rec_idx]`` into the next row of ``rec`` and ``t`` into ``times`` when
    ``k % every == 0``, run ``advance`` at ``t``.  ``hf_stepper_steps`` in ``_stepper.c``
    makes those steps in C, with the same arithmetic, so the results are bit for bit the
    master's; the master keeps every step at which it has more to do (module docstring of
    :mod:`hfcosim.cosim.master`, "Batches").

    Parameters
    ----------
    output, advance : callable
        The output and advance calls of :func:`fuse` over the master's signal array.
    rec, times : numpy.ndarray
        The recorder's buffers: float64, C-contiguous, ``rec`` of shape ``(rows, len(rec_idx))``,
        ``times`` of shape ``(rows,)``.
    rec_idx : numpy.ndarray
        Indices of the recorded signals.
    every : int
        Record every ``every`` steps.
    t0, h : float
        The start time and the step.

    Returns
    -------
    callable or None
        ``call(k, stop, row)`` runs steps ``k .. stop - 1``, recording from row ``row`` of
        the buffers on (the caller makes sure the rows fit), and returns ``(k, row, error)``:
        the step and row reached and None, or, when a call failed, the failed step, its
        row and the exception the master raises for it (the one the Python path raises,
        also one raised by a hand-back's Python step).  A step in which a kernel hands
        its step back is finished here as the master would make it, and the loop goes on.
        None when the buffers or the calls do not fit, when the stepper is not compiled, or
        when ``HFCOSIM_FMU_STEPPER=phases`` asks for one call per phase.
    """
    lib = load()
    if lib is None or os.environ.get(ENV, "").strip().lower() == PHASES:
        return None
    try:
        out_ref, adv_ref = output.plan_address, advance.plan_address
        signals = output.signals
        fits = (output.phase == "output" and advance.phase == "advance" and advance.signals is signals)
    except AttributeError:
        return None
    idx = np.ascontiguousarray(rec_idx, dtype=np.int64)
    fits = (fits and isinstance(rec, np.ndarray) and isinstance(times, np.ndarray)
            and rec.dtype == np.float64 and times.dtype == np.float64 and rec.ndim == 2 and times.ndim == 1
            and rec.flags.c_contiguous and times.flags.c_contiguous and rec.flags.writeable
            and times.flags.writeable and rec.shape == (len(times), len(idx)) and len(idx) > 0
            and idx.ndim == 1 and int(idx.min()) >= 0 and int(idx.max()) < signals.size
            and int(every) >= 1)
    if not fits:
        return None
    loop = Loop()
    loop.output, loop.advance = out_ref, adv_ref
    loop.rec_idx, loop.rec, loop.times = idx.ctypes.data, rec.ctypes.data, times.ctypes.data
    loop.t0, loop.h, loop.n_rec, loop.rows, loop.every = float(t0), float(h), len(idx), len(times), int(every)
    ref, run = ctypes.addressof(loop), lib.hf_stepper_steps
    t0, h, every = float(t0), float(h), int(every)

    def call(k, stop, row):
        while True:
            failed = run(ref, k, stop, row)
            k, row = loop.k, loop.row
            if not failed:
                return k, row, None
            if failed == 3 or (failed == 4 and k % every == 0 and row >= len(times)):
                raise FMUError(f"the FMU stepper was asked to record past the recorder's {len(times)} rows "
                               f"at step {k} (a fault of the caller)")
            t = t0 + k * h
            if failed < 4:
                return k, row, (output.error(t) if failed == 1 else advance.error(t, h))
            try:  # the rest of step k as the loop makes it, after the hand-back
                if failed == 4:
                    output.resume(t)
                    if k % every == 0:
                        rec[row] = signals[idx]
                        times[row] = t
                        row += 1
                    advance(t, h)
                else:
                    advance.resume(t, h)
            except BaseException as exc:  # a failed call after the hand-back, the component's exception, Ctrl-C:
                return k, row, exc        # the master raises it knowing the steps and rows made
            k += 1
            if k >= stop:
                return k, row, None

    call.keep = (loop, idx, rec, times, output, advance)
    return call
