"""The fused lockstep cycles of :mod:`hal.lockstep`, compiled: :class:`CompiledLockstep`.

:class:`hal.lockstep.FusedLockstep` makes a regular lockstep cycle in a few Python calls on
the hal objects.  :class:`CompiledLockstep` makes the same cycles in C
(``_lockstep_kernel.c``, built with :func:`hfcosim.fmu.compiler.cached_kernel`) on a copy of
the state they change, held in a C struct: while it runs (``active``), the hal objects are
not updated; :meth:`CompiledLockstep.leave` writes the copy back to them (the same values and
types the Python path leaves) and writes out the CAN log lines made meanwhile.  A phase the
kernel finds not regular changes nothing; the engine leaves and the caller makes the phase
the ordinary way; the next regular cycle enters again (:meth:`CompiledLockstep.enter` copies
the hal objects' state in).  The session leaves before every ordinary phase, before its
metrics and when it finishes, so that nothing outside sees the hal objects out of date.

What it supports is what :class:`~hal.lockstep.FusedLockstep` supports, less: codecs with a
``linear_int`` conversion, an F/T emulator listed before a drive's, devices with a cyclic
frame no emulator sends each cycle, plant sources other than sampled plant outputs or
constants, more than 8 drives or 4 F/T sensors, log line parts longer than 95 characters.
:meth:`CompiledLockstep.build` says why not.  No compiler, a failed build or a struct
layout that differs from the ctypes mirror: the Python fused path runs (one line on
stderr).  ``HFCOSIM_HIL_COMPILED=off`` keeps the Python fused path (docs/hil.md, *Fourth
pass*).
"""

from __future__ import annotations

import ctypes
import math
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from hal.codecs import _CRC_TABLE, MessageCodec
from hal.devices.hardware_interface import HardwareState
from hal.emulators.motor_driver import MotorDriverEmulator
from hal.lockstep import _NO_FAULTS, FusedLockstep
from hal.protocol import SYNC_ID, Mode

__all__ = ["CompiledLockstep", "EngineState", "KernelCodec", "load"]

SOURCE = Path(__file__).with_name("_lockstep_kernel.c")
_MAX_SIG, _MAX_LEN, _MAX_MD, _MAX_FT, _MAX_FTF = 16, 64, 8, 4, 3
_TEXT_CAP = 1 << 18        # bytes of log text held in C at most
_FLUSH_AT = 16 << 10       # written out once this much is held (about the CAN log's own chunk)
_ROLES = {"force": 0, "moment": 1, "wrench": 2}

_D, _I, _L = ctypes.c_double, ctypes.c_int, ctypes.c_int64
_new_object = object.__new__


class Codec(ctypes.Structure):
    _fields_ = [("n", _I), ("length", _I), ("e2e", _I)] + [
        (f, _I * _MAX_SIG) for f in ("byte", "width", "is_signed", "shift", "bits", "kind", "narrow")] + [
        (f, _D * _MAX_SIG) for f in ("scale", "offset", "enc_lo", "enc_hi", "dec_lo", "dec_hi")]


class Track(ctypes.Structure):
    _fields_ = [("modulus", _I), ("counter_index", _I), ("span0", _I), ("span1", _I), ("stuck_cycles", _I),
                ("has_counter", _I), ("last_counter", _L), ("has_measure", _I),
                ("measure", ctypes.c_uint8 * _MAX_LEN), ("repeats", _L), ("last_cycle", _L), ("received", _L)]


class Entry(ctypes.Structure):
    _fields_ = [("prefix", ctypes.c_char * 96), ("suffix", ctypes.c_char * 96), ("count", _L)]


class MD(ctypes.Structure):
    _fields_ = [
        ("pos_index", _I), ("vel_index", _I), ("pos_const", _D), ("vel_const", _D), ("count", _D),
        ("command_timeout", _I), ("range_lo", _D * 3), ("range_hi", _D * 3), ("fb_modulus", _I),
        ("fb_has_bits", _I), ("tau", _D), ("emu_lo", _D), ("emu_hi", _D), ("mode_expected", _I),
        ("heartbeat_hz", _D), ("next_heartbeat", _L),
        ("cycle", _L), ("last_command_cycle", _L), ("cmd_cycle", _L), ("last_cmd_counter", _L),
        ("enabled", _I), ("limited", _I), ("warning", _I),
        ("target", _D), ("applied", _D), ("time", _D), ("alpha_dt", _D), ("alpha", _D),
        ("rx_frames", _L), ("tx_frames", _L), ("commands_received", _L), ("last_fb", _D * 3),
        ("fb_id", _I), ("fb", Codec),
        ("fb_index", _I * 8), ("fb_fault_bits", _I), ("has_pos_limits", _I), ("has_vel_limit", _I),
        ("sync_mode", _I), ("pos_lo", _D), ("pos_hi", _D), ("vel_limit", _D), ("eff_lo", _D), ("eff_hi", _D),
        ("eff_margin", _D), ("timeout_cycles", _L), ("heartbeat_timeout", _L), ("last_heartbeat", _L),
        ("position", _D), ("velocity", _D), ("effort", _D), ("flags", _I * 4),
        ("counter", _L), ("sample_cycle", _L), ("dev_cycle", _L), ("changes_mark", _L), ("cmd_changes", _L),
        ("command", _D), ("last_sent", _D), ("cmd_resolution", _D), ("drv_lo", _D), ("drv_hi", _D),
        ("has_last_sent", _I), ("mode", _I), ("cmd_counter", _L), ("cmd_modulus", _L), ("cmd_id", _I),
        ("cmd", Codec), ("track", Track), ("fb_entry", Entry), ("cmd_entry", Entry)]


class FT(ctypes.Structure):
    _fields_ = [
        ("src_index", _I * 6), ("src_const", _D * 6), ("bias", _D * 6), ("sigma", _D * 6), ("lsb", _D * 6),
        ("rated", _D * 6), ("lo", _D), ("hi", _D), ("counts", _D * 6), ("quantise", _I), ("has_counts", _I),
        ("modulus", _I), ("n_frames", _I), ("cycle", _L), ("rx_frames", _L), ("tx_frames", _L),
        ("time", _D), ("heartbeat_hz", _D), ("next_heartbeat", _L), ("last_wrench", _D * 6),
        ("frame_id", _I * _MAX_FTF), ("first", _I * _MAX_FTF), ("n_axes", _I * _MAX_FTF),
        ("codec", Codec * _MAX_FTF), ("role", _I * _MAX_FTF), ("idx", (_I * 6) * _MAX_FTF),
        ("i_sat", _I * _MAX_FTF), ("i_warn", _I * _MAX_FTF), ("i_err", _I * _MAX_FTF), ("i_cnt", _I * _MAX_FTF),
        ("has_per_count", _I), ("sync_mode", _I), ("per_count", (_D * 6) * _MAX_FTF), ("force_range", _D),
        ("moment_range", _D), ("timeout_cycles", _L), ("force", _D * 3), ("moment", _D * 3),
        ("warn", _I * _MAX_FTF), ("counter", _L), ("sample_cycle", _L), ("dev_cycle", _L),
        ("track", Track * _MAX_FTF), ("entry", Entry * _MAX_FTF)]


class LS(ctypes.Structure):
    _fields_ = [("n_md", _I), ("n_ft", _I), ("md", MD * _MAX_MD), ("ft", FT * _MAX_FT),
                ("crc_table", ctypes.c_uint8 * 256), ("hw_cycle", _L), ("frames_sent", _L),
                ("frames_received", _L), ("phases", _L), ("reads", _L), ("writes", _L), ("advances", _L),
                ("started", _D), ("sync_entry", Entry), ("text", ctypes.c_void_p), ("text_len", _L),
                ("text_cap", _L), ("flush_at", _L), ("u", ctypes.POINTER(_D)), ("why", _I)]


#: The members whose offsets the kernel lists (hf_ls_offset), in its order.
_OFFSETS = [(Codec, f) for f in ("n", "width", "narrow", "scale", "dec_hi")] + [
    (Track, f) for f in ("modulus", "last_counter", "measure", "received")] + [
    (MD, f) for f in ("pos_const", "command_timeout", "next_heartbeat", "last_cmd_counter", "alpha", "last_fb", "fb",
                      "fb_index", "eff_margin", "last_heartbeat", "flags", "cmd_changes", "drv_hi", "cmd_modulus",
                      "cmd", "track", "cmd_entry")] + [
    (FT, f) for f in ("src_const", "counts", "n_frames", "time", "last_wrench", "codec", "idx", "i_cnt", "per_count",
                      "timeout_cycles", "warn", "dev_cycle", "track", "entry")] + [
    (LS, f) for f in ("md", "ft", "crc_table", "advances", "started", "text", "flush_at", "u", "why")]

_LIB: Any = None
_NOTICE: list[str] = []


def load() -> Any:
    """The kernel library (ctypes), compiled once per source and compiler; None when it cannot be
    built (no compiler, a failed build, a layout mismatch), with one line on stderr saying so."""
    global _LIB
    if _LIB is not None:
        return _LIB or None
    from ...errors import CompilerNotFoundError
    from ...fmu import compiler
    reason = None
    try:
        path = compiler.cached_kernel("hf_lockstep", SOURCE)
        if path is None:
            reason = "the compiler rejected _lockstep_kernel.c"
    except (CompilerNotFoundError, OSError, Exception) as exc:  # noqa: BLE001 - any build failure falls back
        path, reason = None, f"no compiled lockstep ({exc})"
    lib = False
    if path is not None:
        lib = ctypes.CDLL(str(path))
        for name in ("hf_ls_size", "hf_md_size", "hf_ft_size", "hf_codec_size"):
            getattr(lib, name).restype = ctypes.c_size_t
        lib.hf_ls_offset.restype, lib.hf_ls_offset.argtypes = ctypes.c_size_t, [_I]
        sizes = (lib.hf_ls_size(), lib.hf_md_size(), lib.hf_ft_size(), lib.hf_codec_size())
        offsets = [lib.hf_ls_offset(i) for i in range(len(_OFFSETS))]
        if sizes != tuple(ctypes.sizeof(c) for c in (LS, MD, FT, Codec)) \
                or offsets != [getattr(c, f).offset for c, f in _OFFSETS]:
            reason, lib = "the kernel's struct layout differs from its ctypes mirror", False
        else:
            for name in ("hf_ls_read", "hf_ls_advance"):
                fn = getattr(lib, name)
                fn.argtypes, fn.restype = [ctypes.POINTER(LS), _D], _I
            lib.hf_ls_write.argtypes = [ctypes.POINTER(LS), _D, ctypes.POINTER(_D)]
            lib.hf_ls_write.restype = _I
            lib.hf_codec_encode.argtypes = [ctypes.POINTER(LS), ctypes.POINTER(Codec), _I, ctypes.POINTER(_D),
                                            ctypes.POINTER(ctypes.c_uint8)]
            lib.hf_codec_decode.argtypes = [ctypes.POINTER(Codec), ctypes.POINTER(ctypes.c_uint8),
                                            ctypes.POINTER(_D)]
    if reason is not None and not _NOTICE:
        _NOTICE.append(reason)
        print(f"hfcosim: HIL lockstep: {reason}; the Python fused cycles run instead", file=sys.stderr)
    _LIB = lib
    return lib or None


def _codec(c: Codec, codec: MessageCodec) -> str | None:
    """Fill ``c`` from ``codec``; the reason it cannot be compiled, or None."""
    n = len(codec.value_names)
    if n > _MAX_SIG or codec.length > _MAX_LEN:
        return f"{codec.name}: more than {_MAX_SIG} signals or {_MAX_LEN} bytes"
    c.n, c.length, c.e2e = n, codec.length, int(codec.e2e)
    narrow = set(codec._narrow)
    if codec.e2e and n in narrow:
        return f"{codec.name}: its CRC has a DBC range narrower than a byte"
    if "Counter" in codec.value_names and codec.signals[codec.index("Counter")].kind != "identity":
        return f"{codec.name}: its Counter is scaled"
    for code, sigs in codec._layout():
        if code == "x":
            continue
        for i, spec in sigs:
            if i >= n:
                continue
            if spec.kind not in ("identity", "linear"):
                return f"{codec.name}: signal {spec.name} has a {spec.kind} conversion"
            aligned = code != "B" or (len(sigs) == 1 and spec.length == 8)
            if spec.length > 32:
                return f"{codec.name}: signal {spec.name} has {spec.length} bits"
            c.byte[i] = spec.start // 8
            c.width[i] = spec.length // 8 if aligned else 0
            c.is_signed[i] = int(spec.signed)
            c.shift[i], c.bits[i] = spec.start % 8, spec.length
            c.kind[i] = 0 if spec.kind == "identity" else 1
            c.narrow[i] = int(i in narrow)
            c.scale[i], c.offset[i] = float(spec.scale), float(spec.offset)
            tol = abs(spec.scale) * 1e-6
            c.enc_lo[i], c.enc_hi[i] = spec.minimum - tol, spec.maximum + tol
            c.dec_lo[i], c.dec_hi[i] = spec.minimum, spec.maximum
    return None


class KernelCodec:
    """One :class:`~hal.codecs.MessageCodec` in the kernel's form, encoded and decoded by the kernel
    (for tests: the kernel's codec against the hal one)."""

    def __init__(self, codec: MessageCodec, lib: Any) -> None:
        self.codec, self.lib = codec, lib
        self._c = Codec()
        why = _codec(self._c, codec)
        if why is not None:
            raise ValueError(why)
        self._s = LS()
        for i, b in enumerate(_CRC_TABLE):
            self._s.crc_table[i] = b

    def encode(self, values: Any, can_id: int) -> bytes | None:
        """The frame's bytes, or None where the kernel finds a value out of range."""
        v = (_D * _MAX_SIG)(*[float(x) for x in values])
        out = (ctypes.c_uint8 * _MAX_LEN)()
        if not self.lib.hf_codec_encode(ctypes.byref(self._s), ctypes.byref(self._c), can_id, v, out):
            return None
        return bytes(out[:self.codec.length])

    def decode(self, data: bytes) -> tuple | None:
        """The values (floats), or None where a value is outside its DBC range."""
        d = (ctypes.c_uint8 * _MAX_LEN)(*data)
        v = (_D * _MAX_SIG)()
        if not self.lib.hf_codec_decode(ctypes.byref(self._c), d, v):
            return None
        return tuple(v[:self._c.n])


def _entry(e: Entry, entry: list) -> str | None:
    prefix, suffix = entry[0].encode("ascii"), entry[1].encode("ascii")
    if len(prefix) >= 96 or len(suffix) >= 96:
        return "a CAN log line longer than the kernel holds"
    e.prefix, e.suffix, e.count = prefix, suffix, 0
    return None


def _track_constants(tr: Track, track: Any, stuck_cycles: int | None) -> None:
    tr.modulus = track.modulus or 0
    tr.counter_index = track.counter_index or 0
    tr.span0, tr.span1 = track.span if track.span is not None else (0, 0)
    tr.stuck_cycles = stuck_cycles or 0


def _sources(cfg_device: Any, index: Mapping[tuple[str, str], int], names: tuple[str, ...]):
    """[(u index or -1, constant)] per scalar of the device's source signals, or None."""
    signals = list(cfg_device.signals)
    if tuple(n for n, _ in signals) != names:
        return None
    out = []
    for _, axes in signals:
        for s in axes:
            if s.component is None:
                out.append((-1, float(s.value)))
            else:
                out.append((index[(s.component, s.port)], 0.0))
    return out


class EngineState(HardwareState):
    """The :class:`~hal.devices.HardwareState` of a compiled cycle: ``engine`` holds the values;
    its ``devices`` (made on demand) first write the engine's state back to the devices."""

    __slots__ = ()

    @property
    def engine(self) -> CompiledLockstep:
        return self.devices._engine


class CompiledLockstep:
    """Regular lockstep cycles in C (module docstring).  Use :meth:`build`."""

    def __init__(self, fused: FusedLockstep, lib: Any, u: Any, sources: dict[str, list]) -> None:
        self.fused, self.lib = fused, lib
        self.hw, self.log = fused.hw, fused.log
        self.active = False
        self.disabled: str | None = None
        self.entries = 0
        #: phases made by the kernel (read, write and advance counted separately), as of the last leave
        self.phases = 0
        self._u = u
        self._s = LS()
        self._p = ctypes.pointer(self._s)
        self._read, self._write, self._advance = lib.hf_ls_read, lib.hf_ls_write, lib.hf_ls_advance
        #: the lanes' structs (views into the kernel's state, made once: each index makes a new view)
        self._views = [self._s.md[i] for i in range(_MAX_MD)]
        self._ft_views = [self._s.ft[i] for i in range(_MAX_FT)]
        self._text = ctypes.create_string_buffer(_TEXT_CAP)
        s = self._s
        s.text, s.text_cap, s.flush_at = ctypes.cast(self._text, ctypes.c_void_p), _TEXT_CAP, _FLUSH_AT
        s.u = u.ctypes.data_as(ctypes.POINTER(_D))
        for i, b in enumerate(_CRC_TABLE):
            s.crc_table[i] = b
        self._mds = [e for e in fused._emus if type(e) is MotorDriverEmulator]
        self._fts = [e for e in fused._emus if type(e) is not MotorDriverEmulator]
        self._drivers = fused._drivers
        self._md_of: list[tuple[Any, Any, Any]] = []   # (emulator, host driver, track) per lane
        self._ft_of: list[tuple[Any, Any, list]] = []  # (emulator, host sensor, [(role, track)]) per lane
        # the CAN log lines' entries, (kernel entry, can id, length, rx, fd) in the order of a cycle's
        # lines, resolved at the first enter (the log makes an entry when its first line is written:
        # resolving them in that order keeps the log's own order of entries, which its counts sum in)
        self._specs: list[tuple[Entry, int, int, bool, bool]] = []
        self._entry_lists: list[tuple[Entry, list]] = []
        s.n_md, s.n_ft = len(self._mds), len(self._fts)
        self._lane_views = self._views[:s.n_md]
        self._cmd_specs: list[tuple[Entry, int, int, bool, bool]] = []
        if fused._emus != self._mds + self._fts:
            raise _NotEligible("the F/T sensors' emulators come before a drive's (the kernel logs the drives first)")
        self._cmd = (_D * max(1, len(self._mds)))()
        for i, e in enumerate(self._mds):
            self._md_constants(s.md[i], e, sources[e.name])
        for i, e in enumerate(self._fts):
            self._ft_constants(s.ft[i], e, sources[e.name])
        self._specs.insert(0, (s.sync_entry, SYNC_ID, 0, False, False))
        self._specs += self._cmd_specs
        # the drivers in command order are the lanes in order (the kernel sends lane by lane)
        self._names = [d.name for d in self._drivers]
        if [fused._by_id[d.command_id] for d in self._drivers] != self._mds:
            raise _NotEligible("the drivers' command order differs from the emulators' order")

    # ------------------------------------------------------------- building
    @classmethod
    def build(cls, fused: FusedLockstep | None, u: Any, index: Mapping[tuple[str, str], int],
              cfg_devices: Mapping[str, Any]) -> tuple[CompiledLockstep | None, str | None]:
        """``(engine, None)`` or ``(None, reason)``."""
        if fused is None:
            return None, "no fused cycles"
        if os.environ.get("HFCOSIM_HIL_COMPILED", "").lower() in ("off", "0", "no"):
            return None, "HFCOSIM_HIL_COMPILED=off"
        mds = [e for e in fused._emus if type(e) is MotorDriverEmulator]
        fts = [e for e in fused._emus if type(e) is not MotorDriverEmulator]
        if len(mds) > _MAX_MD or len(fts) > _MAX_FT:
            return None, f"more than {_MAX_MD} drives or {_MAX_FT} F/T sensors"
        if u is None or getattr(u, "dtype", None) is None or u.dtype.kind != "f" or u.itemsize != 8 \
                or not u.flags.c_contiguous:
            return None, "the sampled plant outputs are not a float64 array"
        sources = {}
        for e in fused._emus:
            d = cfg_devices.get(e.name)
            names = ("position", "velocity") if e in mds else ("force", "moment")
            src = None if d is None else _sources(d, index, names)
            if src is None or len(src) != (2 if e in mds else 6):
                return None, f"{e.name}: its plant source is not ({', '.join(names)}) of sampled outputs"
            sources[e.name] = src
        emitted = {cid for e in fused._emus for cid, _, _ in fused._tx[e.name]}
        for dev in fused._devices:
            for track in dev._tracks:
                if track.can_id not in emitted:
                    return None, f"{dev.name}: a cyclic frame (0x{track.can_id:X}) no emulator sends each cycle"
        lib = load()
        if lib is None:
            return None, "the lockstep kernel could not be built"
        try:
            return cls(fused, lib, u, sources), None
        except _NotEligible as exc:
            return None, str(exc)

    def _resolve_entries(self) -> bool:
        """The log's entries of the kernel's lines (made now if the log has none yet); False when a
        line is longer than the kernel holds (the kernel is then disabled)."""
        fused = self.fused
        for e, cid, length, is_rx, is_fd in self._specs:
            entry = fused._sync_entry if cid == SYNC_ID and not is_rx else None
            if entry is None:
                entry = fused._entry(cid, b"\0" * length, is_rx, is_fd)
            if cid == SYNC_ID and not is_rx:
                fused._sync_entry = entry
            why = _entry(e, entry)
            if why is not None:
                self.disabled = why
                return False
            self._entry_lists.append((e, entry))
        return True

    def _md_constants(self, m: MD, e: MotorDriverEmulator, src: list) -> None:
        fused = self.fused
        (m.pos_index, m.pos_const), (m.vel_index, m.vel_const) = src
        m.count = e._count or 0.0
        timeout = e.config.command_timeout_cycles
        m.command_timeout = -1 if timeout is None else int(timeout)
        if len(e._ranges) != 3:
            raise _NotEligible(f"{e.name}: a feedback frame without position, velocity and effort")
        for k, spec in enumerate(e._ranges):
            m.range_lo[k], m.range_hi[k] = spec.minimum, spec.maximum
        m.fb_modulus, m.fb_has_bits = e._fb_modulus, int(e._fb_has_bits)
        m.tau = e.config.time_constant
        m.emu_lo, m.emu_hi = e.config.effort_limits
        m.mode_expected = int(e.mode_expected)
        m.heartbeat_hz = float(e.config.heartbeat_hz)
        (cid, codec, is_fd), = fused._tx[e.name]
        m.fb_id = cid
        why = _codec(m.fb, codec)
        dev, (rx_fdef, track) = fused._rx[cid]
        if why is None and rx_fdef.codec is not codec:
            why = f"{e.name}: the host decodes its feedback with another codec"
        if why is None and (rx_fdef.role != "feedback" or track is None):
            why = f"{e.name}: its feedback frame is not the host's cyclic feedback"
        if why is not None:
            raise _NotEligible(why)
        self._specs.append((m.fb_entry, cid, codec.length, True, is_fd))
        m.fb_index[:] = list(dev._fb_index)
        m.fb_fault_bits = -1 if dev._fb_fault_bits is None else dev._fb_fault_bits
        cfg = dev.config
        m.has_pos_limits = int(cfg.position_limits is not None)
        if cfg.position_limits is not None:
            m.pos_lo, m.pos_hi = cfg.position_limits
        m.has_vel_limit = int(cfg.velocity_limit is not None)
        m.vel_limit = cfg.velocity_limit or 0.0
        m.eff_lo, m.eff_hi = cfg.effort_limits
        m.eff_margin = cfg.effort_margin
        m.sync_mode = int(dev._sync_mode)
        m.timeout_cycles = int(cfg.timeout_cycles)
        m.heartbeat_timeout = -1 if dev.heartbeat_timeout_cycles is None else int(dev.heartbeat_timeout_cycles)
        m.cmd_resolution = dev._cmd_resolution
        m.drv_lo, m.drv_hi = cfg.effort_limits
        m.mode = int(dev.mode)
        m.cmd_modulus = dev._cmd_modulus
        m.cmd_id = dev.command_id
        if fused._by_id.get(dev.command_id) is not e:
            raise _NotEligible(f"{dev.name}: its commands go to another emulator")
        why = _codec(m.cmd, dev._cmd_codec)
        if why is None and e._rx_roles[dev.command_id].codec is not dev._cmd_codec:
            why = f"{e.name}: decodes its commands with another codec"
        if why is not None:
            raise _NotEligible(why)
        self._cmd_specs.append((m.cmd_entry, dev.command_id, dev._cmd_codec.length, False, dev._is_fd))
        _track_constants(m.track, track, cfg.stuck_cycles)
        self._md_of.append((e, dev, track))

    def _ft_constants(self, g: FT, e: Any, src: list) -> None:
        fused = self.fused
        for k, (i, c) in enumerate(src):
            g.src_index[k], g.src_const[k] = i, c
        model = e.model
        if model._noisy:
            raise _NotEligible(f"{e.name}: sensor noise")
        for k in range(6):
            g.bias[k], g.sigma[k] = model._bias_f[k], model._sigma_f[k]
            g.lsb[k], g.rated[k] = model._lsb_f[k], model._rated_f[k]
        g.lo, g.hi, g.quantise = model._lo, model._hi, int(model.quantise)
        g.has_counts = int(e._counts is not None)
        if e._counts is not None:
            for k in range(6):
                g.counts[k] = e._counts[k]
        g.modulus = e._modulus
        g.heartbeat_hz = float(e.config.heartbeat_hz)
        tx = fused._tx[e.name]
        if len(tx) > _MAX_FTF:
            raise _NotEligible(f"{e.name}: more than {_MAX_FTF} frames")
        g.n_frames = len(tx)
        dev = None
        tracks = []
        for j, ((cid, codec, is_fd), (_, sl)) in enumerate(zip(tx, e._frames, strict=True)):
            g.frame_id[j] = cid
            g.first[j], g.n_axes[j] = sl.start, sl.stop - sl.start
            if codec.value_names[g.n_axes[j]:] != ("Counter", "Saturated", "Warning", "Error"):
                raise _NotEligible(f"{e.name}: a frame whose signals are not the measurement, Counter, "
                                   "Saturated, Warning, Error")
            why = _codec(g.codec[j], codec)
            if why is not None:
                raise _NotEligible(why)
            d, (rx_fdef, track) = fused._rx[cid]
            if rx_fdef.codec is not codec or track is None or (dev is not None and d is not dev):
                raise _NotEligible(f"{e.name}: its frames are not one host sensor's cyclic frames")
            dev = d
            role = rx_fdef.role
            idx, i_sat, i_warn, i_err, i_cnt = dev._roles[role]
            g.role[j] = _ROLES[role]
            for k, ix in enumerate(idx):
                g.idx[j][k] = ix
            if len(idx) != (6 if role == "wrench" else 3):
                raise _NotEligible(f"{e.name}: a {role} frame with {len(idx)} axes")
            g.i_sat[j], g.i_warn[j], g.i_err[j], g.i_cnt[j] = i_sat, i_warn, i_err, i_cnt
            if dev._per_count is not None:
                for k, unit in enumerate(dev._per_count[role]):
                    g.per_count[j][k] = unit
            _track_constants(g.track[j], track, dev.config.stuck_cycles)
            self._specs.append((g.entry[j], cid, codec.length, True, is_fd))
            tracks.append((role, track))
        g.has_per_count = int(dev._per_count is not None)
        g.sync_mode = int(dev._sync_mode)
        g.force_range, g.moment_range = dev.config.force_range, dev.config.moment_range
        g.timeout_cycles = int(dev.config.timeout_cycles)
        self._ft_of.append((e, dev, tracks))

    # ------------------------------------------------------------ enter / leave
    def can_enter(self) -> bool:
        """The hal objects are in a state the kernel's regular cycle starts from."""
        if self.disabled is not None or not self.fused._regular_now():
            return False
        if not self._entry_lists and not self._resolve_entries():
            return False
        for e, dev, track in self._md_of:
            if e._reported_faults or e.latched_faults or dev._fault_reset_pending or track.timed_out \
                    or track.stuck or e.mode_expected == Mode.NO_MODE:
                return False
        for e, _, tracks in self._ft_of:
            if e._error_bits:
                return False
            for _, track in tracks:
                if track.timed_out or track.stuck:
                    return False
        return True

    def enter(self) -> None:
        """Copy the state the regular cycles change from the hal objects into the kernel."""
        s = self._s
        hw = self.hw
        s.hw_cycle, s.frames_sent, s.frames_received = hw._cycle, hw.frames_sent, hw.frames_received
        s.phases = s.reads = s.writes = s.advances = 0
        s.started = self.log.started
        s.text_len = 0
        for e, _ in self._entry_lists:
            e.count = 0
        for i, (e, dev, track) in enumerate(self._md_of):
            m = s.md[i]
            m.next_heartbeat = e._next_heartbeat
            m.cycle, m.last_command_cycle, m.cmd_cycle = e.cycle, e._last_command_cycle, e._cmd_cycle
            m.last_cmd_counter = -1 if e._last_cmd_counter is None else e._last_cmd_counter
            m.enabled, m.limited, m.warning = int(e.enabled), int(e.limited), int(e.warning)
            m.target, m.applied, m.time = e.target_effort, e.applied_effort, e.time
            m.alpha_dt, m.alpha = e._alpha_cache
            m.rx_frames, m.tx_frames, m.commands_received = e.rx_frames, e.tx_frames, e.commands_received
            m.last_heartbeat = dev._last_heartbeat
            m.mode_expected, m.mode = int(e.mode_expected), int(dev.mode)
            limit = dev.heartbeat_timeout_cycles
            m.heartbeat_timeout = -1 if limit is None else int(limit)
            m.position, m.velocity, m.effort = dev._position, dev._velocity, dev._effort
            m.changes_mark, m.cmd_changes = dev._changes_mark, dev._cmd_changes
            m.command = dev.command
            m.has_last_sent = int(dev._last_sent is not None)
            m.last_sent = dev._last_sent if dev._last_sent is not None else 0.0
            m.cmd_counter = dev._cmd_counter
            self._load_track(m.track, track)
        for i, (e, _, tracks) in enumerate(self._ft_of):
            g = s.ft[i]
            g.cycle, g.rx_frames, g.tx_frames = e.cycle, e.rx_frames, e.tx_frames
            g.time, g.next_heartbeat = e.time, e._next_heartbeat
            for j, (_, track) in enumerate(tracks):
                self._load_track(g.track[j], track)
        self.active = True
        self.entries += 1

    @staticmethod
    def _load_track(tr: Track, track: Any) -> None:
        tr.has_counter = int(track.last_counter is not None)
        tr.last_counter = track.last_counter if track.last_counter is not None else 0
        m = track.last_measure
        tr.has_measure = int(m is not None)
        if m is not None:
            ctypes.memmove(tr.measure, m, len(m))
        tr.repeats, tr.last_cycle, tr.received = track.repeats, track.last_cycle, track.received

    @staticmethod
    def _store_track(tr: Track, track: Any) -> None:
        if tr.modulus:
            track.last_counter = tr.last_counter if tr.has_counter else None
        if tr.span1 and tr.stuck_cycles and tr.has_measure:
            track.repeats = tr.repeats
            track.stuck = False
            track.last_measure = bytes(tr.measure[tr.span0:tr.span1])
        track.last_cycle, track.received = tr.last_cycle, tr.received

    def flush_text(self) -> None:
        """Write the CAN log lines the kernel made so far to the log."""
        s = self._s
        if s.text_len:
            log = self.log
            log.flush_lines()
            log.file.write(ctypes.string_at(self._text, s.text_len).decode("ascii"))
            s.text_len = 0
            for e, entry in self._entry_lists:
                entry[2] += e.count
                e.count = 0

    def leave(self) -> None:
        """Write the kernel's state back to the hal objects (what the Python fused cycles would
        have left) and its CAN log lines to the log; nothing when not active."""
        if not self.active:
            return
        self.active = False
        s = self._s
        self.flush_text()
        hw = self.hw
        hw._cycle, hw.frames_sent, hw.frames_received = s.hw_cycle, s.frames_sent, s.frames_received
        self.fused.cycles += s.phases
        self.phases += s.phases
        reads, writes, advances = s.reads, s.writes, s.advances
        for i, (e, dev, track) in enumerate(self._md_of):
            m = s.md[i]
            e.rx_frames, e.tx_frames, e.commands_received = m.rx_frames, m.tx_frames, m.commands_received
            if reads:
                e.cycle = m.cycle
                e._last_feedback = (m.last_fb[0], m.last_fb[1], m.last_fb[2])
                self._store_track(m.track, track)
                dev._position, dev._velocity, dev._effort = m.position, m.velocity, m.effort
                dev._flags = (bool(m.flags[0]), bool(m.flags[1]), bool(m.flags[2]), False)
                if dev._fb_fault_bits is not None:
                    dev._fault_bits = _NO_FAULTS
                dev._changes_mark = m.changes_mark
                dev._counter = m.counter
                dev._sample_cycle = m.sample_cycle
                dev._cycle = m.dev_cycle
            if writes:
                dev.command = m.command
                dev._cmd_changes = m.cmd_changes
                if m.has_last_sent:
                    dev._last_sent = m.last_sent
                dev._cmd_counter = m.cmd_counter
                e._cmd_cycle, e._last_command_cycle = m.cmd_cycle, m.last_command_cycle
                e._last_cmd_counter = m.last_cmd_counter if m.last_cmd_counter >= 0 else None
                e.limited, e.warning, e.enabled = bool(m.limited), bool(m.warning), bool(m.enabled)
                e.target_effort = m.target
            if advances:
                e.applied_effort, e.time = m.applied, m.time
                e._alpha_cache = (m.alpha_dt, m.alpha)
        for i, (e, dev, tracks) in enumerate(self._ft_of):
            g = s.ft[i]
            e.rx_frames, e.tx_frames = g.rx_frames, g.tx_frames
            if reads:
                e.cycle = g.cycle
                wrench = list(g.last_wrench)
                e._last_wrench, e._last_flags, e.last_wrench = wrench, (0, 0), wrench
                for j, (role, track) in enumerate(tracks):
                    self._store_track(g.track[j], track)
                    dev._flags[role] = (False, bool(g.warn[j]), False)
                    if role == "force":
                        dev._force = list(g.force)
                    elif role == "moment":
                        dev._moment = list(g.moment)
                    else:
                        dev._force, dev._moment = list(g.force), list(g.moment)
                dev._counter = g.counter
                dev._sample_cycle = g.sample_cycle
                dev._cycle = g.dev_cycle
            if advances:
                e.time = g.time

    def disable(self, reason: str) -> None:
        """Stop using the kernel for this run (leaving it first)."""
        self.leave()
        self.disabled = reason

    # --------------------------------------------------------------- phases
    def read(self, t: float) -> EngineState | None:
        """SYNC at ``t``, the emulators' frames and the host's read in the kernel; None: not regular
        (the kernel has left: the hal objects are up to date, nothing of this cycle changed)."""
        if not self.active:
            if not self.can_enter():
                return None
            self.enter()
        r = self._read(self._p, t)
        if r < 0:
            self.flush_text()
            r = self._read(self._p, t)
        if r <= 0:
            self.leave()
            return None
        if r == 2:
            self.flush_text()
        # (a frozen dataclass: its fields set at once, as the devices make their states)
        state = _new_object(EngineState)
        state.__dict__.update(cycle=self._s.hw_cycle - 1, devices=_EngineDevices(self), events=(),
                              safe_state=False)
        return state

    def write(self, t: float, commands: Mapping[str, float]) -> bool:
        """The command frames of ``commands`` (by driver) at ``t`` and the emulators taking them;
        False: not regular (the kernel has left, nothing changed)."""
        if not self.active:
            return False
        cmd = self._cmd
        names = self._names
        found = 0
        for i, name in enumerate(names):
            v = commands.get(name)
            if v is None:
                cmd[i] = math.nan
            else:
                if type(v) is not float or v != v:
                    self.leave()
                    return False
                cmd[i] = v
                found += 1
        if found != len(commands):
            self.leave()
            return False
        r = self._write(self._p, t, cmd)
        if r < 0:
            self.flush_text()
            r = self._write(self._p, t, cmd)
        if r <= 0:
            self.leave()
            return False
        if r == 2:
            self.flush_text()
        return True

    def advance(self, t: float) -> bool:
        """Every emulator to ``t``; False: a heartbeat is due or ``t`` is not ahead (the kernel has left)."""
        if not self.active:
            return False
        if self._advance(self._p, t) <= 0:
            self.leave()
            return False
        return True

    # ---------------------------------------------------------------- values
    def getter(self, device: str, quantity: str) -> Callable[[], float] | None:
        """``() -> float`` of a device quantity while active (what the device's state gives), or None."""
        for i, (_, dev, _) in enumerate(self._md_of):
            if dev.name == device:
                m = self._views[i]
                if quantity == "position":
                    return lambda m=m: m.position
                if quantity == "velocity":
                    return lambda m=m: m.velocity
                if quantity == "effort":
                    return lambda m=m: m.effort
                if quantity == "sample_cycle":
                    return lambda m=m: float(m.sample_cycle)
                if quantity == "fault":
                    return lambda m=m: float(bool(m.flags[3]))
                if quantity == "valid":   # (no track in timeout or stuck while the kernel runs)
                    return lambda m=m: float(m.sample_cycle >= 0 and not m.flags[3])
                return None
        for i, (_, dev, _) in enumerate(self._ft_of):
            if dev.name == device:
                g = self._ft_views[i]
                if quantity.startswith(("force_", "moment_")) and len(quantity.split("_")) == 2:
                    part, axis = quantity.split("_")
                    if axis not in ("x", "y", "z"):
                        return None
                    k = "xyz".index(axis)
                    arr = g.force if part == "force" else g.moment
                    return lambda arr=arr, k=k: arr[k]
                if quantity == "sample_cycle":
                    return lambda g=g: float(g.sample_cycle)
                if quantity == "valid":   # (error flags are clear while the kernel runs)
                    return lambda g=g: float(g.sample_cycle >= 0)
                return None
        return None

    def sent_efforts(self) -> tuple[float, ...]:
        """The setpoints the host sends now, by driver (HostSide.sent_efforts, not in the safe state)."""
        return tuple([m.command for m in self._lane_views])

    def applied_of(self, names: list[str]) -> Callable[[], list[float]]:
        """``() -> [applied effort]`` of the emulators named ``names``."""
        lanes = [next(i for i, (e, _, _) in enumerate(self._md_of) if e.name == n) for n in names]
        views = [self._views[i] for i in lanes]
        return lambda: [m.applied for m in views]

    def __repr__(self) -> str:
        return f"CompiledLockstep(active={self.active}, entries={self.entries})"


class _NotEligible(Exception):
    pass


class _EngineDevices(Mapping):
    """``devices`` of an :class:`EngineState`: asking for them writes the engine's state back
    to the hal objects (it leaves) and makes their states."""

    __slots__ = ("_engine", "_states")

    def __init__(self, engine: CompiledLockstep) -> None:
        self._engine = engine
        self._states: dict[str, Any] | None = None

    @property
    def materialized(self) -> bool:
        return self._states is not None

    def materialize(self) -> dict[str, Any]:
        if self._states is None:
            self._engine.leave()
            self._states = {n: d.state for n, d in self._engine.hw.devices.items()}
        return self._states

    def __getitem__(self, name: str) -> Any:
        return self.materialize()[name]

    def __iter__(self):
        return iter(self._engine.hw.devices)

    def __len__(self) -> int:
        return len(self._engine.hw.devices)

