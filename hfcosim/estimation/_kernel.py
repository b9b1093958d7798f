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

__all__ = ["load", "layout_mismatches", "ContactKernel", "CogKernel", "SOURCE", "OK", "INPUT_INVALID", "POSES",
           "PYTHON"]

SOURCE = Path(__file__).with_name("_ch3_kernel.c")
#: Status codes of ``hf_contact_step`` / ``hf_cog_step``.
OK, INPUT_INVALID, POSES, PYTHON = range(4)

# parameter layouts (the C_* and G_* defines of _ch3_kernel.c)
C_CONTACTS, C_RADIUS, C_OBJECT_RADIUS, C_MIN_FORCE, C_AXIAL_TOL, C_NA, C_NB, C_Q = 0, 1, 2, 3, 4, 5, 8, 11
C_HAVE_POSES, C_R_HS, C_P_HS, C_R_OH, C_P_OH, C_SIZE = 16, 17, 26, 29, 38, 41
G_CONTACTS, G_RADIUS, G_MASS, G_HAS_MASS, G_LENGTH, G_HAS_LENGTH = 0, 1, 2, 3, 4, 5
G_DISTANCE, G_HAS_DISTANCE, G_GRAVITY, G_MIN_FORCE, G_MIN_SEPARATION, G_SIZE = 6, 7, 8, 11, 12, 13

_LIBRARY = None
_TRIED = False


def _open(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    for name in ("hf_contact_step", "hf_cog_step"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.hf_ch3_layout.restype = ctypes.c_int
    lib.hf_ch3_layout.argtypes = [ctypes.c_int]
    return lib


def layout_mismatches(lib: ctypes.CDLL) -> list[str]:
    """Where the parameter layouts here differ from the compiled kernel's ([] if nowhere)."""
    expected = {0: C_SIZE, 1: G_SIZE, 2: C_R_HS, 3: G_GRAVITY}
    return [f"hf_ch3_layout({k}) = {lib.hf_ch3_layout(k)}, expected {v}"
            for k, v in expected.items() if lib.hf_ch3_layout(k) != v]


def compile_library() -> ctypes.CDLL | None:
    """Compile (or find in the cache) and load the kernel; ``None`` when the compiler rejects it.

    Raises
    ------
    CompilerNotFoundError
        Without a C compiler.
    """
    from ..fmu.build import cache_dir
    target = compiler.cached_library("ch3_kernel", [SOURCE], cache_dir().parent / "kernels", timeout=300)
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
        self.fn = lib.hf_contact_step
        self.args = (p.ctypes.data, _address(est.u), _address(est.y))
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
        self.fn = lib.hf_cog_step
        self.args = (p.ctypes.data, _address(est.u), _address(est.y))
        self.usable = (None not in self.args and math.isfinite(float(p.sum()))
                       and len(est.u) == 2 * (6 * est.contacts + 1))
