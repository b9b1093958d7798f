"""Compiled per-step paths of the arm controllers, references and monitors (``_arm_kernel.c``).

The Python classes are the reference and the fallback; when the library builds, each of
these components does its whole step (inputs -> outputs, state update) in one C call:

=================================================  =========================
component                                          C struct and functions
=================================================  =========================
``control.impedance.ImpedanceController``          ``hf_imp`` output
``control.references.Ramp2D``                      ``hf_ramp`` output
``control.pic`` / ``rpic`` / ``pric`` (variant 0/1/2) ``hf_pic`` output, advance
``control.pvfc.PassiveVelocityFieldController``    ``hf_pvfc`` output, advance
``monitors.contact.ContactMonitor``                ``hf_contact`` output
``monitors.energy.PassivityMonitor``               ``hf_passive`` output
``monitors.energy.AugmentedEnergyMonitor``         ``hf_augm`` output
``control.observer.ImpedanceReference``            ``hf_impref`` output, advance
=================================================  =========================

:func:`load` compiles ``_arm_kernel.c`` once with :func:`hfcosim.fmu.compiler.cached_library`
(the compiler and flags of the FMU builds) into ``<cache>/kernels/`` beside the cable
kernel, checks the ctypes mirrors below member by member against the compiled structs
(:func:`layout_mismatches`) and loads it; without a compiler, or when the build or the
check fails, it returns ``None``.

A component chooses its path in ``setup`` (:meth:`CompiledStep._attach`), after its
Python setup has run, and copies its parameters and initial state into its C struct:

- ``kernel = "python"`` (component parameter or config key), or the environment variable
  ``HFCOSIM_KERNEL=python`` with ``kernel = "auto"``: the Python step;
- a subclass (a user's own controller built on one of these classes), or a configuration
  the C step does not cover (PRIC with ``measurement_filter_hz``): the Python step, silently;
- ``kernel = "auto"`` (default) without a library: the Python step, and one line on
  stderr (once per process) saying so; ``kernel = "c"`` without a library: ConfigError.

When the FMU stepper (:mod:`hfcosim.fmu.stepper`) is compiled and on, a compiled
component answers :meth:`CompiledStep.step_batch` with a stepper ``Kernel``
(``hf_fused_output`` / ``hf_fused_advance``, the steps in the stepper's kernel
signature, context a :class:`Fused`): the master then runs it inside the stepper's one
call per phase with its FMU neighbours, with the same values as the ctypes calls.

While compiled, the state lives in the C struct: ``metrics()`` first copies it back into
the Python attributes (:meth:`CompiledStep._sync`), so the figures come from the Python
code either way.  The struct points at the component's ``u`` and ``y`` arrays; assigning
a new array to ``u`` or ``y`` moves the pointer, and an array the C step cannot read in
place (not float64, not contiguous) sends the component back to its Python step, with
its state.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Field
from ..errors import CompilerNotFoundError, ConfigError, SimulationError
from ..fmu import compiler

__all__ = ["SOURCE", "KERNELS", "KERNEL_FIELD", "ENV_VAR", "STRUCTS", "load", "compile_library",
           "layout_mismatches", "c_layout", "CompiledStep", "Arm", "Stats", "Impedance", "Ramp",
           "Contact", "PIC", "PVFC", "Passive", "Augmented", "ImpedanceRef", "Fused"]

SOURCE = Path(__file__).with_name("_arm_kernel.c")

#: Values of a component's ``kernel`` parameter.
KERNELS = ("auto", "c", "python")

#: Environment variable: ``python`` makes every ``kernel = "auto"`` component use its Python step.
ENV_VAR = "HFCOSIM_KERNEL"

#: The ``kernel`` config key of every component with a compiled step.
KERNEL_FIELD = Field(str, "auto", choices=KERNELS,
                     doc="per-step implementation: compiled C when it builds ('auto'), "
                         "always C ('c', error without a compiler) or the Python reference "
                         "('python'); HFCOSIM_KERNEL=python forces Python for 'auto'")

OK, JACOBIAN_SINGULAR, NONFINITE, FIELD_AT_CENTRE, EBAR_BELOW_FIELD, UNKNOWN_KIND = range(6)

_D, _I, _L, _P = ctypes.c_double, ctypes.c_int, ctypes.c_long, ctypes.c_void_p
_D2 = _D * 2


class Arm(ctypes.Structure):
    """Mirror of ``hf_arm``: the controller's TwoLinkArm estimate."""

    _fields_ = [(n, _D) for n in ("m1", "m2", "L1", "L2", "lc1", "lc2", "I1", "I2", "gravity")]


class Stats(ctypes.Structure):
    """Mirror of ``hf_stats``: energy to the environment and force statistics."""

    _fields_ = [("h", _D), ("energy", _D), ("power", _D), ("has_power", _I),
                ("hypot_force", _I), ("max_force", _D), ("recent", _P), ("window", _I),
                ("count", _I), ("pos", _I)]


class Impedance(ctypes.Structure):
    """Mirror of ``hf_imp`` (ImpedanceController)."""

    _fields_ = [("arm", Arm), ("Md", _D2), ("Dd", _D2), ("Kd", _D2), ("u", _P), ("y", _P)]


class Ramp(ctypes.Structure):
    """Mirror of ``hf_ramp`` (Ramp2D)."""

    _fields_ = [(n, _D) for n in ("t", "x0", "y0", "x1", "y1", "t_start", "duration")] + [("y", _P)]


class Contact(ctypes.Structure):
    """Mirror of ``hf_contact`` (ContactMonitor)."""

    _fields_ = [("stats", Stats), ("max_penetration", _D), ("u", _P), ("y", _P)]


class PIC(ctypes.Structure):
    """Mirror of ``hf_pic`` (PIC, RPIC and PRIC: ``variant`` 0, 1, 2)."""

    _fields_ = [("t", _D), ("step", _D), ("arm", Arm), ("Md", _D2), ("Dd", _D2), ("Kd", _D2),
                ("variant", _I), ("force_feedback", _I), ("clip", _I), ("sharpness", _D),
                ("gamma_h", _D),
                ("started", _I), ("path_start", _D2), ("path_end", _D2),
                ("t_start", _D), ("duration", _D),
                ("tau", _D), ("S", _D), ("centre", _D * 4), ("alpha", _D),
                ("Sdot", _D), ("alpha_min", _D), ("S_min", _D), ("last_t", _D),
                ("eig", _D), ("min_eig", _D),
                ("ref_step", (_D * 8) * 2), ("ref", _D * 4), ("ref_started", _I)] + [
        (f"obs_{n}", _D2) for n in ("a1", "a2", "b1", "b2", "c1", "c2", "d", "limit", "s1",
                                    "s2", "xe")] + [
        ("obs_frozen", _I * 2),
        ("h", _D), ("t_on", _D), ("active", _I), ("sum_sq", _D), ("n", _L),
        ("max_e2", _D), ("max_fc", _D), ("saturated_steps", _L), ("u", _P), ("y", _P)]


class PVFC(ctypes.Structure):
    """Mirror of ``hf_pvfc`` (PassiveVelocityFieldController)."""

    _fields_ = [("step", _D), ("arm", Arm), ("centre", _D2), ("radius", _D), ("sigma", _D), ("speed", _D),
                ("normal_gain", _D), ("direction", _I), ("MF", _D), ("E_bar", _D),
                ("gamma", _D), ("midpoint", _I), ("h", _D), ("qd3", _D), ("tau3", _D),
                ("min_margin", _D), ("margin", _D), ("u", _P), ("y", _P)]


class Passive(ctypes.Structure):
    """Mirror of ``hf_passive`` (PassivityMonitor)."""

    _fields_ = [("stats", Stats), ("Md", _D2), ("Kd", _D2), ("plant", _I), ("has_E0", _I),
                ("E0", _D), ("S0", _D), ("max_storage", _D), ("storage", _D), ("min_S", _D),
                ("min_Em", _D), ("work_m", _D), ("max_work_m", _D), ("u", _P), ("y", _P)]


class Augmented(ctypes.Structure):
    """Mirror of ``hf_augm`` (AugmentedEnergyMonitor)."""

    _fields_ = [("stats", Stats), ("contact", _I), ("has_K0", _I), ("K0", _D), ("K_max", _D),
                ("max_dev", _D), ("max_balance", _D), ("u", _P), ("y", _P)]


class ImpedanceRef(ctypes.Structure):
    """Mirror of ``hf_impref`` (ImpedanceReference)."""

    _fields_ = [("ref_step", (_D * 8) * 2), ("ref", _D * 4), ("started", _I), ("sum_sq", _D),
                ("n", _L), ("max_e2", _D), ("u", _P), ("y", _P)]


class Fused(ctypes.Structure):
    """Mirror of ``hf_fused``: a component's struct handed to the FMU stepper.

    ``state`` is the address of the component's struct, ``kind`` its index in
    :data:`STRUCTS`, ``outputs`` the outputs made inside the stepper since the last
    :meth:`CompiledStep._sync` (a monitor's grid index).
    """

    _fields_ = [("state", _P), ("kind", _I), ("outputs", _L)]


#: The mirrors in the order of the C tables (``hf_arm_field(which, ...)``).
STRUCTS = (Arm, Stats, Impedance, Ramp, Contact, PIC, PVFC, Passive, Augmented, ImpedanceRef, Fused)

#: C function prefix of each component struct.
PREFIX = {Impedance: "hf_imp", Ramp: "hf_ramp", Contact: "hf_contact", PIC: "hf_pic",
          PVFC: "hf_pvfc", Passive: "hf_passive", Augmented: "hf_augm", ImpedanceRef: "hf_impref"}
_ADVANCE = (PIC, PVFC, ImpedanceRef)


def _mirror(structure: type[ctypes.Structure]) -> list[tuple[str, int, int]]:
    return [(name, getattr(structure, name).offset, getattr(structure, name).size)
            for name, _ in structure._fields_]


def c_layout(lib: ctypes.CDLL, which: int) -> list[tuple[str, int, int]]:
    """(name, offset, size) of every member of C struct number ``which`` (see :data:`STRUCTS`)."""
    offset, size = ctypes.c_int(), ctypes.c_int()
    members = []
    while True:
        name = lib.hf_arm_field(which, len(members), ctypes.byref(offset), ctypes.byref(size))
        if name is None:
            return members
        members.append((name.decode(), offset.value, size.value))


def layout_mismatches(lib: ctypes.CDLL, structs: tuple[type[ctypes.Structure], ...] = STRUCTS
                      ) -> list[str]:
    """Where the ctypes mirrors differ from the compiled structs ([] if nowhere).

    Compares the number of structs, each struct's size and every member's name, byte
    offset and size.
    """
    problems = []
    if lib.hf_arm_structs() != len(structs):
        problems.append(f"{lib.hf_arm_structs()} structs in C, {len(structs)} mirrors")
    for which, mirror in enumerate(structs):
        size = lib.hf_arm_struct_size(which)
        if ctypes.sizeof(mirror) != size:
            problems.append(f"{mirror.__name__}: {ctypes.sizeof(mirror)} bytes, C: {size}")
        c_members, py_members = c_layout(lib, which), _mirror(mirror)
        for k in range(max(len(c_members), len(py_members))):
            c = c_members[k] if k < len(c_members) else None
            py = py_members[k] if k < len(py_members) else None
            if c != py:
                problems.append(f"{mirror.__name__} member {k}: (name, offset, size) = {py}, C: {c}")
    return problems


def _open(path: Path) -> ctypes.CDLL:
    # PyDLL: the calls keep the GIL (they last a microsecond).  The step functions take
    # one argument, ``ctypes.byref`` of their struct, passed without argtypes: the
    # cheapest ctypes call (argument conversion costs more than the step itself);
    # CompiledStep._attach is the only caller and passes the right struct.
    lib = ctypes.PyDLL(str(path))
    for struct, prefix in PREFIX.items():
        fn = getattr(lib, f"{prefix}_output")
        fn.restype, fn.argtypes = _I, None
        if struct in _ADVANCE:
            fn = getattr(lib, f"{prefix}_advance")
            fn.restype, fn.argtypes = _I, None
    for phase in ("output", "advance"):  # only their addresses are used (by the FMU stepper)
        fn = getattr(lib, f"hf_fused_{phase}")
        fn.restype, fn.argtypes = _I, [_P, _P, _P, _D, _D]
    lib.hf_arm_structs.restype, lib.hf_arm_structs.argtypes = _I, []
    lib.hf_arm_struct_size.restype, lib.hf_arm_struct_size.argtypes = _I, [_I]
    lib.hf_arm_field.restype = ctypes.c_char_p
    lib.hf_arm_field.argtypes = [_I, _I, ctypes.POINTER(_I), ctypes.POINTER(_I)]
    return lib


def compile_library() -> ctypes.CDLL | None:
    """Compile (or find in the cache) and load the library, without the layout check.

    Returns ``None`` when the compiler rejects the source.

    Raises
    ------
    CompilerNotFoundError
        Without a C compiler.
    """
    target = compiler.cached_kernel("arm_kernel", SOURCE)
    return None if target is None else _open(target)


_LIBRARY: ctypes.CDLL | None = None
_TRIED = False
_WHY = ""
_NOTICED = False


def _build() -> tuple[ctypes.CDLL | None, str]:
    try:
        lib = compile_library()
    except CompilerNotFoundError:
        return None, "no C compiler found"
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"the C compiler failed to run ({exc})"
    if lib is None:
        return None, "the C compiler rejected hfcosim/control/_arm_kernel.c"
    if layout_mismatches(lib):
        return None, "the compiled structs differ from their ctypes mirrors"
    return lib, ""


def load() -> ctypes.CDLL | None:
    """The compiled library (ctypes), or ``None`` when it cannot be built (built once per process)."""
    global _LIBRARY, _TRIED, _WHY
    if not _TRIED:
        _TRIED = True
        _LIBRARY, _WHY = _build()
    return _LIBRARY


def notice_fallback() -> None:
    """Say once per process, in one line on stderr, that the Python steps are used.

    Shared by every compiled path (also the cable PVFC kernel of :mod:`._kernel`).
    """
    global _NOTICED
    if not _NOTICED:
        _NOTICED = True
        print(f"hfcosim: compiled control steps unavailable ({_WHY or 'the C build failed'}): "
              f"using the Python steps (same results, slower)", file=sys.stderr)


def _array_ok(a: Any) -> bool:
    return isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous


def set_arm(arm: Arm, model: Any) -> None:
    """Copy a TwoLinkArm estimate into an :class:`Arm` struct."""
    for name, _ in Arm._fields_:
        setattr(arm, name, float(getattr(model, name)))


def fill_stats(st: Stats, py: Any, h: float, window: int, hypot_force: bool) -> np.ndarray:
    """Initialise a :class:`Stats` struct; returns the settle-window buffer it points at."""
    st.h = float(h)
    st.energy = 0.0
    st.power = 0.0
    st.has_power = 0
    st.hypot_force = 1 if hypot_force else 0
    st.max_force = 0.0
    buf = np.zeros(window)
    st.recent = buf.ctypes.data
    st.window = window
    st.count = 0
    st.pos = 0
    return buf


def stats_recent(st: Stats, buf: np.ndarray) -> deque:
    """The settle-window values of a :class:`Stats` struct as the deque of the Python path."""
    if st.count < st.window:
        values = buf[:st.count].tolist()
    else:
        values = buf[st.pos:].tolist() + buf[:st.pos].tolist()
    return deque(values, maxlen=st.window)


class CompiledStep:
    """Mixin of the components with a compiled step (put before the component base class).

    A class sets :attr:`_c_struct` (its ctypes mirror) and implements ``_c_fill(struct)``
    (parameters and initial state from the Python attributes, after the Python setup),
    ``_c_sync(struct)`` (state back into the Python attributes) and, if needed,
    ``_c_supported()``; its ``setup`` calls :meth:`_attach` last, its ``output`` and
    ``advance`` begin with the compiled call when ``self._ck`` is set, and ``metrics``
    calls :meth:`_sync` first.
    """

    _c_struct: type[ctypes.Structure] | None = None
    #: Exact classes that may use the compiled step (a subclass keeps its Python step).
    _c_classes: tuple[type, ...] = ()
    _ck = None          # the struct while compiled, else None
    _c_ref = None
    _c_out = None
    _c_adv = None
    _c_fused = None     # the Fused struct while the FMU stepper runs the compiled step
    kernel = "auto"

    # u and y: the struct points at them, so an assignment moves the pointer
    @property
    def u(self) -> np.ndarray:
        return self._u_arr

    @u.setter
    def u(self, value: np.ndarray) -> None:
        self._u_arr = value
        if self._ck is not None:
            self._repoint()

    @property
    def y(self) -> np.ndarray:
        return self._y_arr

    @y.setter
    def y(self, value: np.ndarray) -> None:
        self._y_arr = value
        if self._ck is not None:
            self._repoint()

    def _repoint(self) -> None:
        ck = self._ck
        u, y = self._u_arr, self._y_arr
        if not (_array_ok(u) and _array_ok(y)):
            self._sync()
            self._detach()
            return
        if hasattr(ck, "u"):
            ck.u = u.ctypes.data
        ck.y = y.ctypes.data

    def _check_kernel(self, kernel: str, file: str | None) -> str:
        if kernel not in KERNELS:
            raise ConfigError(f"unknown kernel {kernel!r}; allowed: {', '.join(KERNELS)}",
                              file=file, key=f"components.{self.name}.kernel")
        return kernel

    def _c_supported(self) -> bool:
        return True

    def _detach(self) -> None:
        self._ck = self._c_ref = self._c_out = self._c_adv = None
        self._c_fused = None

    def _attach(self) -> None:
        """Choose the step (compiled or Python) for this run; called at the end of setup."""
        self._detach()
        kernel = self.kernel
        if kernel == "python" or (kernel == "auto" and os.environ.get(ENV_VAR, "") == "python"):
            return
        if type(self) not in self._c_classes or not self._c_supported():
            if kernel == "c":
                raise ConfigError("the compiled step does not cover this component "
                                  "(a subclass, or an option the C step lacks); allowed: "
                                  "\"auto\" or \"python\"", file=getattr(self, "_file", None),
                                  key=f"components.{self.name}.kernel")
            return
        lib = load()
        if lib is None:
            if kernel == "c":
                raise ConfigError(f"the compiled C step is not available ({_WHY}); allowed: "
                                  "\"auto\" or \"python\"", file=getattr(self, "_file", None),
                                  key=f"components.{self.name}.kernel")
            notice_fallback()
            return
        struct = self._c_struct()
        self._c_keep = self._c_fill(struct)
        u, y = self._u_arr, self._y_arr
        if not (_array_ok(u) and _array_ok(y)):
            return
        self._ck = struct
        self._repoint()
        self._c_ref = ctypes.byref(struct)
        prefix = PREFIX[self._c_struct]
        self._c_out = getattr(lib, f"{prefix}_output")
        if self._c_struct in _ADVANCE:
            self._c_adv = getattr(lib, f"{prefix}_advance")

    @property
    def compiled(self) -> bool:
        """True while this component runs its compiled step."""
        return self._ck is not None

    def _sync(self) -> None:
        """Copy the C state into the Python attributes (no-op on the Python step)."""
        if self._ck is not None:
            self._c_sync(self._ck)
        fused = self._c_fused
        if fused is not None and fused.outputs:  # the grid index of the outputs made in the stepper
            if hasattr(self, "_k"):
                self._k += fused.outputs
            fused.outputs = 0

    def step_batch(self) -> Any:
        """The compiled step as a kernel of the FMU stepper (:class:`hfcosim.fmu.stepper.Kernel`), or None.

        Not None while the component runs its compiled step (:attr:`compiled`), its
        ``output`` and ``advance`` are the class's own (a wrapper set on the instance keeps
        the Python call), and the stepper is compiled and not switched off
        (``HFCOSIM_FMU_STEPPER=off``): the master then runs the step inside the stepper's
        one call per phase with its FMU neighbours (``hf_fused_output`` /
        ``hf_fused_advance`` in ``_arm_kernel.c``, which also write the time or the step
        into the struct as ``output`` / ``advance`` do); a nonzero status raises the
        exception the component raises (:meth:`_c_error`).
        """
        self._c_fused = None
        if self._ck is None or "output" in self.__dict__ or "advance" in self.__dict__:
            return None
        from ..fmu import stepper
        lib = load()
        if lib is None or not stepper.enabled() or stepper.load() is None:
            return None
        fused = Fused()
        fused.state = ctypes.addressof(self._ck)
        fused.kind = STRUCTS.index(self._c_struct)
        fused.outputs = 0
        self._c_fused = fused
        address = {phase: ctypes.cast(getattr(lib, f"hf_fused_{phase}"), _P).value
                   for phase in ("output", "advance")}
        advance = address["advance"] if self._c_struct in _ADVANCE else None
        handle = stepper.Kernel(self, address["output"], advance, ctypes.addressof(fused),
                                lambda status, t, h: self._c_error(status, t))
        handle.keep = (fused, self._ck, self._c_keep)  # what the C side points into, alive with the plan
        return handle

    def _c_fail(self, status: int, t: float) -> None:
        """Raise the exception the Python step raises for a nonzero status."""
        raise self._c_error(status, t)

    def _c_error(self, status: int, t: float) -> Exception:
        """The exception the Python step raises for a nonzero status (the C state synced first)."""
        self._sync()
        u = self._u_arr
        where = f"at q = ({float(u[0]):.4f}, {float(u[1]):.4f}) rad" if len(u) >= 2 else ""
        if status == JACOBIAN_SINGULAR:
            return SimulationError(f"component {self.name!r}: arm Jacobian singular {where}")
        if status == NONFINITE:
            return SimulationError(f"component {self.name!r}: non-finite torque at t = {t:g} s")
        if status == FIELD_AT_CENTRE:
            return SimulationError(f"component {self.name!r}: the velocity field is undefined at "
                                   f"the circle centre {where}")
        if status == EBAR_BELOW_FIELD:
            E_bar, margin = self._ck.E_bar, self._ck.margin
            return ConfigError(f"E_bar = {E_bar} J is below the field's kinetic energy "
                               f"1/2 V^T M V = {E_bar - margin:.6g} J {where}: raise E_bar",
                               file=getattr(self, "_file", None),
                               key=f"components.{self.name}.E_bar")
        return SimulationError(f"component {self.name!r}: C step status {status}")
