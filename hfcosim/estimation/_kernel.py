"""Compiled per-step path of the contact and CoG estimators (``_ch3_kernel.c``), built and loaded once.

:func:`load` compiles ``_ch3_kernel.c`` with :func:`hfcosim.fmu.compiler.cached_library` (the
compiler and flags of the FMU builds) into ``<cache>/kernels/`` beside the FMU cache, the
file name carrying a hash of the source, the flags and the compiler, and loads it with
ctypes.  Without a compiler, or when the build fails, :func:`load` returns ``None``, one
line on stderr says so (once per process), and the estimators run their Python path.

The kernel only computes valid estimates: for an invalid input, a new arm posture or any
condition under which the Python path reports ``valid = False``, it returns a status code
and writes nothing, and the component runs its Python path (which names the reason).
:class:`ContactKernel` and :class:`CogKernel` hold the flat parameter arrays of one
component (layout ``C_*`` / ``G_*``, checked against the library by
:func:`layout_mismatches`) and call the library on the component's port arrays.

In a run with the compiled FMU stepper (:mod:`hfcosim.fmu.stepper`), :func:`stepper_kernel`
hands the same steps to the stepper (``hf_*_fused``, the context a :class:`Fused`): they
run inside its one call per phase beside the FMUs, and every step the compiled step does
not make is handed back to the component's Python path (the stepper's hand-back status
:data:`PYTHON`), exactly where the component's own ``output`` would run it.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import CompilerNotFoundError
from ..fmu import compiler

if TYPE_CHECKING:
    from .components import CogEstimator, ContactEstimator

__all__ = ["load", "layout_mismatches", "ContactKernel", "CogKernel", "SensorKernel", "FilterKernel", "SOURCE",
           "OK", "INPUT_INVALID", "POSES", "PYTHON", "NOISE", "Fused", "stepper_kernel"]

SOURCE = Path(__file__).with_name("_ch3_kernel.c")
#: Status codes of ``hf_contact_step`` / ``hf_cog_step``.
OK, INPUT_INVALID, POSES, PYTHON, NOISE = range(5)

# parameter layouts (the C_* and G_* defines of _ch3_kernel.c)
C_CONTACTS, C_RADIUS, C_OBJECT_RADIUS, C_MIN_FORCE, C_AXIAL_TOL, C_NA, C_NB, C_Q = 0, 1, 2, 3, 4, 5, 8, 11
C_HAVE_POSES, C_R_HS, C_P_HS, C_R_OH, C_P_OH, C_SIZE = 16, 17, 26, 29, 38, 41
G_CONTACTS, G_RADIUS, G_MASS, G_HAS_MASS, G_LENGTH, G_HAS_LENGTH = 0, 1, 2, 3, 4, 5
G_DISTANCE, G_HAS_DISTANCE, G_GRAVITY, G_MIN_FORCE, G_MIN_SEPARATION, G_SIZE = 6, 7, 8, 11, 12, 13
S_SIGMA, S_BIAS, S_LSB, S_RATED, S_LO, S_HI, S_QUANTISE, S_NOISY, S_PASS = 0, 6, 12, 18, 24, 25, 26, 27, 28
S_T0, S_RATE, S_HAVE_INDEX, S_INDEX, S_SAMPLES, S_ERRORS, S_SATURATED = 29, 30, 31, 32, 33, 34, 35
S_NEXT, S_ROWS, S_HELD, S_SIZE = 36, 37, 38, 47
K_N, K_DT, K_MODE, K_K, K_SEQ_LEN, K_HAVE_SEQ, K_LAST_SEQ, K_UPDATES = 0, 1, 2, 3, 4, 5, 6, 7
K_X, K_V, K_STEADY, K_OUT, K_RTS, K_TOTAL, K_PENDING, K_GRID, K_CAP, K_SIZE = 8, 14, 20, 32, 39, 40, 41, 42, 43, 44
#: Rows of the smoother logs of a :class:`FilterKernel` (taken over by the Python lists when full).
LOG_ROWS = 4096

_LIBRARY = None
_TRIED = False
_DEG = math.pi / 180.0  # as in .components


class Fused(ctypes.Structure):
    """Mirror of ``hf_ch3_fused`` in ``_ch3_kernel.c``: one estimator's step as a kernel of the FMU stepper."""

    _fields_ = [("p", ctypes.c_void_p), ("aux", ctypes.c_void_p), ("zlog", ctypes.c_void_p),
                ("glog", ctypes.c_void_p), ("ok", ctypes.c_int64)]


def _open(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    for name in ("hf_contact_step", "hf_cog_step"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.hf_contact_poses.restype = None
    lib.hf_contact_poses.argtypes = [ctypes.c_void_p] * 3
    lib.hf_ft_step.restype = ctypes.c_int
    lib.hf_ft_step.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double]
    lib.hf_kf_step.restype = ctypes.c_int
    lib.hf_kf_step.argtypes = [ctypes.c_void_p] * 6
    lib.hf_ch3_layout.restype = ctypes.c_int
    lib.hf_ch3_layout.argtypes = [ctypes.c_int]
    return lib


def layout_mismatches(lib: ctypes.CDLL) -> list[str]:
    """Where the parameter layouts here differ from the compiled kernel's ([] if nowhere)."""
    expected = {0: C_SIZE, 1: G_SIZE, 2: C_R_HS, 3: G_GRAVITY, 4: S_SIZE, 5: K_SIZE, 6: ctypes.sizeof(Fused)}
    return [f"hf_ch3_layout({k}) = {lib.hf_ch3_layout(k)}, expected {v}"
            for k, v in expected.items() if lib.hf_ch3_layout(k) != v]


def compile_library() -> ctypes.CDLL | None:
    """Compile (or find in the cache) and load the kernel; ``None`` when the compiler rejects it.

    Raises
    ------
    CompilerNotFoundError
        Without a C compiler.
    """
    target = compiler.cached_kernel("ch3_kernel", SOURCE)
    return None if target is None else _open(target)


def load() -> ctypes.CDLL | None:
    """The compiled kernel (ctypes), or ``None`` (with one line on stderr) when it cannot be built."""
    global _LIBRARY, _TRIED
    if not _TRIED:
        _TRIED = True
        why = ""
        try:
            _LIBRARY = compile_library()
            if _LIBRARY is None:
                why = "the C compiler rejected hfcosim/estimation/_ch3_kernel.c"
            elif layout_mismatches(_LIBRARY):
                why = "its parameter layout differs: " + "; ".join(layout_mismatches(_LIBRARY))
                _LIBRARY = None
        except CompilerNotFoundError:
            why = "no C compiler found"
        except (OSError, subprocess.SubprocessError) as exc:
            why = f"the build failed ({exc})"
            _LIBRARY = None
        if _LIBRARY is None:
            sys.stderr.write(f"hfcosim: chapter-3 estimators: compiled path not available ({why}); "
                             "running the Python path\n")
    return _LIBRARY


def _address(array: np.ndarray) -> int | None:
    """Data address of a contiguous float64 array, else None."""
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        return None
    return array.ctypes.data


class ContactKernel:
    """The C step of one :class:`~hfcosim.estimation.components.ContactEstimator`.

    Parameters
    ----------
    est : ContactEstimator
        Read once (contacts, radii, min_force, unit normals); its port arrays must be bound.
    lib : ctypes.CDLL
        From :func:`load`.
    axial_tol : float
        ``axial_tol`` of the estimates.
    """

    def __init__(self, est: ContactEstimator, lib: ctypes.CDLL, axial_tol: float) -> None:
        p = np.zeros(C_SIZE)
        p[C_CONTACTS] = est.contacts
        p[C_RADIUS] = est.radius
        p[C_OBJECT_RADIUS] = est.object_radius
        p[C_MIN_FORCE] = est.min_force
        p[C_AXIAL_TOL] = axial_tol
        if est.contacts == 2:
            p[C_NA:C_NA + 3] = est._units[0]
            p[C_NB:C_NB + 3] = est._units[1]
        self.params = p
        self.fused = None  # the stepper's context while the step runs in the stepper (stepper_kernel)
        self.fn = lib.hf_contact_step
        self.args = (p.ctypes.data, _address(est.u), _address(est.y))
        k = est.kinematics
        # the constants of the arm's chain, as _chain_floats combines them
        self.kinematics = np.array([k.sign, *k.links, k.sign * k.shoulder_offset * _DEG, k.sensor_roll])
        self.poses = lib.hf_contact_poses
        self.pose_args = (p.ctypes.data, self.args[1], self.kinematics.ctypes.data)
        self.usable = None not in self.args and len(est.u) == 12 and len(est.y) == 6 * est.contacts + 2

    def set_pose_block(self, block: Any) -> None:
        """Cache the poses as one block: q (5), 1, hR_s (9, rows), h p_s (3), oR_h (9), o p_h (3)."""
        self.params[C_Q:C_SIZE] = block

    def set_poses(self, q: tuple[float, ...], r_hs: Any, p_hs: Any, r_oh: Any, p_oh: Any) -> None:
        """Cache the poses of the joint angles ``q`` (rotations as row tuples)."""
        p = self.params
        p[C_Q:C_Q + 5] = q
        p[C_R_HS:C_R_HS + 9] = [v for row in r_hs for v in row]
        p[C_P_HS:C_P_HS + 3] = p_hs
        p[C_R_OH:C_R_OH + 9] = [v for row in r_oh for v in row]
        p[C_P_OH:C_P_OH + 3] = p_oh
        p[C_HAVE_POSES] = 1.0


class CogKernel:
    """The C step of one :class:`~hfcosim.estimation.components.CogEstimator`.

    Parameters
    ----------
    est : CogEstimator
        Read once (contacts, cylinder, gravity, min_force); its port arrays must be bound.
    lib : ctypes.CDLL
        From :func:`load`.
    min_separation : float
        ``min_separation`` of the estimate, m.
    """

    def __init__(self, est: CogEstimator, lib: ctypes.CDLL, min_separation: float) -> None:
        cyl = est.cylinder
        p = np.zeros(G_SIZE)
        p[G_CONTACTS] = est.contacts
        p[G_RADIUS] = cyl.radius
        for value, key, flag in ((cyl.mass, G_MASS, G_HAS_MASS), (cyl.length, G_LENGTH, G_HAS_LENGTH),
                                 (cyl.contact_distance, G_DISTANCE, G_HAS_DISTANCE)):
            if value is not None:
                p[key], p[flag] = value, 1.0
        p[G_GRAVITY:G_GRAVITY + 3] = est.gravity
        p[G_MIN_FORCE] = est.min_force
        p[G_MIN_SEPARATION] = min_separation
        self.params = p
        self.fused = None
        self.fn = lib.hf_cog_step
        self.args = (p.ctypes.data, _address(est.u), _address(est.y))
        self.usable = (None not in self.args and math.isfinite(float(p.sum()))
                       and len(est.u) == 2 * (6 * est.contacts + 1))


class SensorKernel:
    """The C step of one :class:`~hfcosim.estimation.sensor.ForceTorqueSensor`.

    The noise block is drawn by the model's generator with the same call as
    :meth:`hal.ftmodel.FTSensorModel._standard_normals` (``block`` rows of six standard
    normals, drawn when the last block is used up), so the stream is the same numbers in
    the same order; the rows the model had drawn and not used yet are taken over first.
    The sample counters live in :attr:`params` while the kernel runs (:meth:`counters`).
    """

    def __init__(self, sensor: Any, lib: ctypes.CDLL, t0: float, passthrough: bool) -> None:
        m = sensor.model
        p = np.zeros(S_SIZE)
        p[S_SIGMA:S_SIGMA + 6] = m._sigma_f
        p[S_BIAS:S_BIAS + 6] = m._bias_f
        p[S_LSB:S_LSB + 6] = m._lsb_f
        p[S_RATED:S_RATED + 6] = m._rated_f
        p[S_LO], p[S_HI] = m._lo, m._hi
        p[S_QUANTISE], p[S_NOISY], p[S_PASS] = float(m.quantise), float(m._noisy), float(passthrough)
        p[S_T0], p[S_RATE] = t0, m.sample_rate
        self.model = m
        left = m._rows[m._next:]  # rows the model drew and did not use
        self.noise = np.zeros((max(m.block, len(left)), 6))
        self.params = p
        self.fused = None
        self.fn = lib.hf_ft_step
        self.address = (p.ctypes.data, _address(sensor.u), _address(sensor.y), self.noise.ctypes.data)
        self.usable = None not in self.address and len(sensor.u) == 6 and len(sensor.y) == 9
        if self.usable:  # the kernel uses them from here
            if left:
                self.noise[:len(left)] = left
            p[S_NEXT], p[S_ROWS] = 0.0, float(len(left))
            m._rows, m._next = [], 0

    def refill(self) -> None:
        """The next block of standard normals from the model's generator."""
        m = self.model
        self.noise[:m.block] = m.rng.normal(0.0, 1.0, (m.block, 6))
        self.params[S_NEXT], self.params[S_ROWS] = 0.0, float(m.block)

    def unused_rows(self) -> list:
        """The rows of the noise block not used yet (Python floats)."""
        p = self.params
        return self.noise[int(p[S_NEXT]):int(p[S_ROWS])].tolist()

    def counters(self) -> tuple[int, int, int]:
        """Samples, error samples and saturated samples so far."""
        p = self.params
        return int(p[S_SAMPLES]), int(p[S_ERRORS]), int(p[S_SATURATED])


#: Gain sequences as arrays, by ``id`` of the (shared, read-only) sequence list, kept alive here.
_GAIN_ARRAYS = {}


def _gain_array(sequence: list) -> np.ndarray:
    """The gains of a bank's precomputed sequence as one array (samples, 6 n), made once per sequence."""
    found = _GAIN_ARRAYS.get(id(sequence))
    if found is None or found[0] is not sequence:
        if len(_GAIN_ARRAYS) >= 16:
            _GAIN_ARRAYS.clear()
        array = np.array(sequence, dtype=float).reshape(len(sequence), -1) if sequence else np.zeros(1)
        found = _GAIN_ARRAYS[id(sequence)] = (sequence, array)
    return found[1]


class FilterKernel:
    """The C step of one :class:`~hfcosim.estimation.components.WrenchFilter` (no smoother).

    It runs the held samples and the next valid sample while the bank reads its gains from
    the precomputed sequence or runs at the steady gain; for anything else (the first
    sample, a gap, an invalid input, the end of the sequence) the component runs its Python
    path after :meth:`pull` and hands the state back with :meth:`push`.
    """

    def __init__(self, filt: Any, lib: ctypes.CDLL) -> None:
        bank = filt.bank
        self.bank = bank
        p = np.zeros(K_SIZE)
        p[K_N], p[K_DT] = bank.n, bank.dt
        p[K_RTS], p[K_CAP] = float(filt.smoother == "rts"), LOG_ROWS
        self.params = p
        self.sequence = np.zeros(1)
        self.zlog = np.zeros((LOG_ROWS, 6))
        self.glog = np.zeros(LOG_ROWS)
        self.fused = None
        self.fn = lib.hf_kf_step
        self.usable = (bank.m == 6 and len(filt.u) == 8 and len(filt.y) == 7
                       and None not in (_address(filt.u), _address(filt.y)))
        self.args = (p.ctypes.data, _address(filt.u), _address(filt.y), self.sequence.ctypes.data,
                     self.zlog.ctypes.data, self.glog.ctypes.data)

    def push(self, filt: Any) -> None:
        """Hand the Python state of ``filt`` and its bank to the kernel."""
        bank, p = self.bank, self.params
        if bank._sequence is not None and p[K_SEQ_LEN] != len(bank._sequence):
            n = len(bank._sequence)
            self.sequence = _gain_array(bank._sequence)
            p[K_SEQ_LEN] = n
            self.args = self.args[:3] + (self.sequence.ctypes.data,) + self.args[4:]
            if self.fused is not None:
                self.fused.aux = self.sequence.ctypes.data
        p[K_MODE] = 1.0 if bank._lazy else 2.0 if bank._steady is not None else 0.0
        if bank._steady is not None:
            p[K_STEADY:K_STEADY + 6 * bank.n] = np.array(bank._steady, dtype=float).ravel()
        p[K_K] = bank._k
        p[K_X:K_X + 6] = bank.x
        p[K_V:K_V + 6] = bank.v
        p[K_HAVE_SEQ] = filt._last_seq is not None
        p[K_LAST_SEQ] = 0.0 if filt._last_seq is None else filt._last_seq
        p[K_UPDATES] = filt.updates
        p[K_OUT:K_OUT + 7] = filt._out
        p[K_TOTAL] = len(filt._samples)

    def pull(self, filt: Any) -> None:
        """Take the kernel's state back into ``filt`` and its bank."""
        bank, p = self.bank, self.params
        bank._k = int(p[K_K])
        bank.x = p[K_X:K_X + 6].tolist()
        bank.v = p[K_V:K_V + 6].tolist()
        if p[K_HAVE_SEQ]:
            filt._last_seq = float(p[K_LAST_SEQ])
        filt.updates = int(p[K_UPDATES])
        filt._out = p[K_OUT:K_OUT + 7].tolist()
        pending, grid = int(p[K_PENDING]), int(p[K_GRID])
        if pending:  # valid samples, as the Python path logs them
            filt._samples.extend((z, True) for z in self.zlog[:pending].tolist())
        if grid:
            filt._grid_index.extend(int(i) for i in self.glog[:grid].tolist())
        p[K_PENDING] = p[K_GRID] = 0.0


def stepper_kernel(comp: Any, own_output: Any, name: str, aux: int | None,
                   python_step: Any) -> Any:
    """The compiled step of ``comp`` as a kernel of the FMU stepper, or None (its own ``output`` runs).

    Not None while ``comp`` runs its compiled step (``comp._ck``), its ``output`` is
    ``own_output`` (a wrapper set on the instance or a subclass's override keeps the Python
    call), and the stepper is compiled and not switched off (``HFCOSIM_FMU_STEPPER=off``).

    Parameters
    ----------
    comp : Component
        A set-up chapter-3 component with a compiled step.
    own_output : function
        The class's ``output``.
    name : {"contact", "cog", "ft", "kf"}
        The kernel ``hf_<name>_fused`` of ``_ch3_kernel.c``.
    aux : int or None
        The address of the step's second array (``Fused.aux``).
    python_step : callable
        ``python_step(phase, t, h)``: a step the kernel hands back, on the Python path.
    """
    ck = comp._ck
    if ck is None or "output" in comp.__dict__ or type(comp).output is not own_output:
        return None
    from ..fmu import stepper
    lib = load()
    if lib is None or not stepper.enabled() or stepper.load() is None:
        return None
    fused = Fused(ck.params.ctypes.data, aux, None, None, 0)
    if name == "kf":
        fused.zlog, fused.glog = ck.zlog.ctypes.data, ck.glog.ctypes.data
    ck.fused = fused
    address = ctypes.cast(getattr(lib, f"hf_{name}_fused"), ctypes.c_void_p).value

    def error(status, t, h):  # the kernels return 0 or the hand-back status only
        from ..errors import SimulationError
        return SimulationError(f"component {comp.name!r}: compiled step status {status} at t = {t:g} s")

    handle = stepper.Kernel(comp, address, None, ctypes.addressof(fused), error, handback=(PYTHON, python_step))
    handle.keep = (fused, ck)  # what the C side points into, alive with the plan
    return handle
