"""Precompiled ``struct`` codecs generated from the DBC files.

cantools is the reference for every frame layout (the DBC files in ``hal/dbc``
are the specification), but ``Message.encode``/``decode`` cost tens of
microseconds per frame.  :class:`MessageCodec` compiles a cantools message into
two small Python functions built around one :class:`struct.Struct`:

* byte-aligned signals of 8, 16, 32 or 64 bits become one struct field each;
* signals that lie inside a single byte (flags, 4-bit counters) share one
  ``B`` field and are extracted with shifts and masks;
* bytes that carry no signal become pad bytes (``x``, encoded as 0).

Scaling follows cantools exactly (``raw * scale + offset`` on decode,
``round((value - offset) / scale)`` on encode, Python's ``round`` i.e. round
half to even), so the codecs are byte-identical to cantools for every in-range
value; ``tests/test_hal_codecs.py`` proves it.  Messages that do not fit the
scheme (big endian, float or multiplexed signals, signals crossing a byte
boundary without being byte aligned) are refused with :class:`HalConfigError`.

End-to-end protection
---------------------
A message whose last byte is an 8-bit signal named ``CRC`` is E2E protected
(in the manner of AUTOSAR E2E profile 1): the CRC is CRC-8 SAE J1850
(polynomial 0x1D, init 0xFF, final xor 0xFF) over the CAN id as two bytes,
little endian (the "data id"), followed by all payload bytes but the last.
:meth:`MessageCodec.encode` computes it, :meth:`MessageCodec.decode` checks it.
"""

from __future__ import annotations

import functools
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import cantools

from .errors import HalConfigError, HalDecodeError, HalRangeError

__all__ = [
    "DBC_DIR",
    "DBC_FILES",
    "load_database",
    "crc8_sae_j1850",
    "e2e_crc",
    "SignalSpec",
    "MessageCodec",
    "get_codec",
]

#: Folder holding the DBC files shipped with hal.
DBC_DIR = Path(__file__).resolve().parent / "dbc"

#: Database names (file stems) shipped with hal: every ``.dbc`` file of :data:`DBC_DIR`.
DBC_FILES = tuple(sorted(p.stem for p in DBC_DIR.glob("*.dbc")))

_CRC_POLY = 0x1D


def _crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc8_table(_CRC_POLY)
if len(set(_CRC_TABLE)) != 256:  # pragma: no cover - a polynomial with the x^0 term gives a bijection
    raise RuntimeError("CRC-8 table is not a bijection")
#: The CRC register after a frame that ends with its correct CRC byte: T[r ^ (r ^ 0xFF)] = T[0xFF].
_CRC_RESIDUE = _CRC_TABLE[0xFF]
#: ``bytes((i,))`` for every byte value (the CRC byte appended to a frame, without a new object)
_ONE_BYTE = tuple(bytes((i,)) for i in range(256))


def crc8_sae_j1850(data: bytes | bytearray | memoryview, crc: int = 0xFF) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF, not reflected).

    Parameters
    ----------
    data : bytes-like
        Bytes to protect.
    crc : int, optional
        Start value (0xFF for SAE J1850).

    Returns
    -------
    int
        CRC in 0..255; ``crc8_sae_j1850(b"123456789") == 0x4B`` (the check value).
    """
    table = _CRC_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ 0xFF


def e2e_crc(can_id: int, body: bytes | bytearray | memoryview) -> int:
    """E2E CRC of one frame: CRC-8 SAE J1850 over the CAN id (2 bytes LE) and ``body``.

    Parameters
    ----------
    can_id : int
        11-bit arbitration id of the frame (the per-node id, so a frame that
        reaches a receiver under a wrong id fails the check).
    body : bytes-like
        Payload without the trailing CRC byte.
    """
    table = _CRC_TABLE
    crc = table[0xFF ^ (can_id & 0xFF)]
    crc = table[crc ^ ((can_id >> 8) & 0xFF)]
    for byte in body:
        crc = table[crc ^ byte]
    return crc ^ 0xFF


@functools.lru_cache(maxsize=None)
def load_database(name: str) -> cantools.database.can.Database:
    """Load one of hal's DBC files with cantools (cached, strict).

    Parameters
    ----------
    name : str
        File stem, one of :data:`DBC_FILES` (``"ft_sensor"``, ``"motor_driver_fd"``, ...),
        or a path to another ``.dbc`` file.
    """
    path = Path(name)
    if name in DBC_FILES:
        path = DBC_DIR / f"{name}.dbc"
    if not path.is_file():
        raise HalConfigError(
            f"no CAN database '{name}'", allowed=", ".join(DBC_FILES) + " or a path to a .dbc file"
        )
    try:
        return cantools.database.load_file(str(path), strict=True)
    except Exception as exc:  # cantools raises several unrelated types
        raise HalConfigError(f"cannot load CAN database {path}: {exc}") from exc


_STRUCT_CODES = {
    (8, True): "b", (8, False): "B",
    (16, True): "h", (16, False): "H",
    (32, True): "i", (32, False): "I",
    (64, True): "q", (64, False): "Q",
}


@dataclass(frozen=True)
class SignalSpec:
    """One signal of a compiled message, as read from the DBC.

    Attributes
    ----------
    name : str
        Signal name.
    start, length : int
        Little-endian start bit and length in bits.
    signed : bool
        Two's-complement raw value.
    scale, offset : float
        ``physical = raw * scale + offset``.
    minimum, maximum : float
        Physical range from the DBC (encode refuses values outside).
    unit : str
        Physical unit from the DBC.
    raw_min, raw_max : int
        Range of the raw integer.
    kind : str
        cantools conversion: ``"identity"``, ``"linear_int"`` or ``"linear"``.
    """

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    unit: str
    raw_min: int
    raw_max: int
    kind: str

    @property
    def resolution(self) -> float:
        """Physical value of one raw count."""
        return abs(self.scale)


def _signal_spec(message: Any, signal: Any) -> SignalSpec:
    where = dict(signal=signal.name, can_id=message.frame_id)
    if signal.byte_order != "little_endian":
        raise HalConfigError(f"message {message.name}: only little-endian signals are supported", **where)
    if signal.is_float:
        raise HalConfigError(f"message {message.name}: float signals are not supported", **where)
    if signal.is_multiplexer or signal.multiplexer_ids:
        raise HalConfigError(f"message {message.name}: multiplexed signals are not supported", **where)
    length = signal.length
    raw_min = -(1 << (length - 1)) if signal.is_signed else 0
    raw_max = (1 << (length - 1)) - 1 if signal.is_signed else (1 << length) - 1
    conv = signal.conversion
    conv_name = type(getattr(conv, "_conversion", conv)).__name__
    kind = {"IdentityConversion": "identity",
            "LinearIntegerConversion": "linear_int"}.get(conv_name, "linear")
    scale, offset = conv.scale, conv.offset
    minimum = signal.minimum if signal.minimum is not None else raw_min * scale + offset
    maximum = signal.maximum if signal.maximum is not None else raw_max * scale + offset
    lo, hi = sorted((raw_min * scale + offset, raw_max * scale + offset))
    tol = abs(scale) * 1e-6
    if minimum < lo - tol or maximum > hi + tol:
        raise HalConfigError(
            f"message {message.name}: DBC range [{minimum}, {maximum}] exceeds what {length} bits "
            f"{'signed' if signal.is_signed else 'unsigned'} can hold",
            allowed=f"[{lo}, {hi}]", **where,
        )
    return SignalSpec(
        name=signal.name, start=signal.start, length=length, signed=bool(signal.is_signed),
        scale=scale, offset=offset, minimum=minimum, maximum=maximum, unit=signal.unit or "",
        raw_min=raw_min, raw_max=raw_max, kind=kind,
    )


def _narrower_than_raw(spec: SignalSpec) -> bool:
    lo, hi = sorted((spec.raw_min * spec.scale + spec.offset, spec.raw_max * spec.scale + spec.offset))
    tol = abs(spec.scale) * 1e-6
    return lo < spec.minimum - tol or hi > spec.maximum + tol


def _decode_expr(var: str, spec: SignalSpec) -> str:
    if spec.kind == "identity":
        return var
    if spec.offset == 0:  # x + 0 == x exactly for the products of an int and a float
        return f"{var} * {spec.scale!r}"
    return f"{var} * {spec.scale!r} + {spec.offset!r}"


def _encode_lines(var: str, raw: str, index: int, spec: SignalSpec) -> list[str]:
    tol = abs(spec.scale) * 1e-6
    lines = [
        f"    if not ({spec.minimum - tol!r} <= {var} <= {spec.maximum + tol!r}):",
        f"        _range_error({index}, {var})",
    ]
    if spec.kind == "identity":
        lines.append(f"    {raw} = round({var})")
    elif spec.kind == "linear_int":
        lines += [
            f"    _t = {var} - {spec.offset!r}",
            f"    _q, _r = divmod(_t, {spec.scale!r})",
            f"    {raw} = round(_q if _r == 0 else _t / {spec.scale!r})",
        ]
    elif spec.offset == 0:
        lines.append(f"    {raw} = round({var} / {spec.scale!r})")
    else:
        lines.append(f"    {raw} = round(({var} - {spec.offset!r}) / {spec.scale!r})")
    return lines


class MessageCodec:
    """Fast encoder/decoder for one DBC message, byte-identical to cantools.

    Values are passed as tuples in the DBC signal order (:attr:`signal_names`),
    in physical units; use :meth:`index` to find a signal's position.

    Parameters
    ----------
    message : cantools.database.can.Message
        The DBC message to compile.

    Attributes
    ----------
    name : str
        Message name.
    base_id : int
        Arbitration id in the DBC (for node id 0); the per-node id is ``base_id + node_id``.
    length : int
        Payload length in bytes.
    is_fd : bool
        The DBC marks the message as a CAN FD frame (``VFrameFormat``).
    signals : tuple of SignalSpec
        Signals in DBC order.
    signal_names : tuple of str
        Names of :attr:`signals`.
    e2e : bool
        Last byte is an E2E CRC signal named ``CRC``.
    value_names : tuple of str
        Signal names without the CRC: the order used by :meth:`encode`/:meth:`decode`.
    source : str
        The generated Python source (for inspection).
    """

    def __init__(self, message: Any) -> None:
        self.message = message
        self.name: str = message.name
        self.base_id: int = message.frame_id
        self.length: int = message.length
        self.is_fd: bool = bool(message.is_fd)
        self.is_extended_id: bool = bool(message.is_extended_frame)
        self.signals: tuple[SignalSpec, ...] = tuple(_signal_spec(message, s) for s in message.signals)
        self.signal_names: tuple[str, ...] = tuple(s.name for s in self.signals)
        self._index = {n: i for i, n in enumerate(self.signal_names)}
        last = self.signals[-1] if self.signals else None
        self.e2e: bool = bool(
            last is not None and last.name == "CRC" and last.length == 8
            and last.start == 8 * (self.length - 1) and not last.signed
        )
        self.value_names = self.signal_names[:-1] if self.e2e else self.signal_names
        # signals whose DBC range is narrower than their raw range are range-checked on decode
        self._narrow = tuple(i for i, spec in enumerate(self.signals) if _narrower_than_raw(spec))
        self._compile()

    # ----------------------------------------------------------------- build
    def _layout(self) -> list[tuple[str, list[tuple[int, SignalSpec]]]]:
        """Struct fields: (code, [(signal index, spec), ...]) per field."""
        by_byte: dict[int, list[tuple[int, SignalSpec]]] = {}
        aligned: dict[int, tuple[int, SignalSpec]] = {}
        for i, spec in enumerate(self.signals):
            first, last = spec.start // 8, (spec.start + spec.length - 1) // 8
            if last >= self.length:
                raise HalConfigError(f"message {self.name}: signal exceeds the {self.length}-byte payload",
                                     signal=spec.name, can_id=self.base_id)
            if spec.start % 8 == 0 and spec.length in (8, 16, 32, 64):
                aligned[first] = (i, spec)
            elif first == last:
                by_byte.setdefault(first, []).append((i, spec))
            else:
                raise HalConfigError(
                    f"message {self.name}: signal is neither byte aligned (8/16/32/64 bits) "
                    f"nor inside one byte",
                    signal=spec.name, can_id=self.base_id,
                    allowed="byte-aligned 8/16/32/64-bit signals or bit fields within one byte",
                )
        fields: list[tuple[str, list[tuple[int, SignalSpec]]]] = []
        byte = 0
        while byte < self.length:
            if byte in aligned:
                i, spec = aligned[byte]
                if byte in by_byte:
                    raise HalConfigError(f"message {self.name}: overlapping signals", signal=spec.name,
                                         can_id=self.base_id)
                fields.append((_STRUCT_CODES[(spec.length, spec.signed)], [(i, spec)]))
                byte += spec.length // 8
            elif byte in by_byte:
                fields.append(("B", sorted(by_byte[byte], key=lambda t: t[1].start)))
                byte += 1
            else:
                fields.append(("x", []))
                byte += 1
        return fields

    def _compile(self) -> None:
        fields = self._layout()
        n = len(self.signals)
        fmt = "<" + "".join(code for code, _ in fields)
        self._struct = struct.Struct(fmt)
        if self._struct.size != self.length:  # pragma: no cover - guarded by _layout
            raise HalConfigError(f"message {self.name}: internal layout error")
        src: list[str] = []

        # ---- unpack(data) -> tuple of physical values, all signals
        field_vars = [f"f{k}" for k, (code, _) in enumerate(fields) if code != "x"]
        exprs: list[str] = [""] * n
        real_fields = [(code, sigs) for code, sigs in fields if code != "x"]
        for var, (code, sigs) in zip(field_vars, real_fields, strict=False):
            if code != "B" or (len(sigs) == 1 and sigs[0][1].length == 8):
                i, spec = sigs[0]
                exprs[i] = _decode_expr(var, spec)
                continue
            for i, spec in sigs:
                shift, mask = spec.start % 8, (1 << spec.length) - 1
                raw = f"(({var} >> {shift}) & {mask})" if shift else f"({var} & {mask})"
                if spec.signed:
                    sign = 1 << (spec.length - 1)
                    raw = f"(({raw} ^ {sign}) - {sign})"
                exprs[i] = _decode_expr(raw, spec)
        unpack_target = ", ".join(field_vars) + ("," if len(field_vars) == 1 else "")
        src.append("def unpack(data):")
        src.append(f"    if len(data) != {self.length}:")
        src.append("        _length_error(data)")
        if field_vars:
            src.append(f"    {unpack_target} = _unpack(data)")
        src.append(f"    return ({', '.join(exprs)}{',' if n == 1 else ''})")
        src.append("")
        if self.e2e:   # ---- unpack_values(data) -> tuple of physical values without the CRC
            src.append("def unpack_values(data):")
            src.append(f"    if len(data) != {self.length}:")
            src.append("        _length_error(data)")
            if field_vars:
                src.append(f"    {unpack_target} = _unpack(data)")
            src.append(f"    return ({', '.join(exprs[:-1])}{',' if n == 2 else ''})")
            src.append("")

        # ---- unpack_raw(data) -> tuple of raw integers
        raw_exprs = [""] * n
        for var, (code, sigs) in zip(field_vars, real_fields, strict=False):
            for i, spec in sigs:
                if code != "B" or spec.length == 8:
                    raw_exprs[i] = var
                    continue
                shift, mask = spec.start % 8, (1 << spec.length) - 1
                raw = f"(({var} >> {shift}) & {mask})"
                if spec.signed:
                    sign = 1 << (spec.length - 1)
                    raw = f"(({raw} ^ {sign}) - {sign})"
                raw_exprs[i] = raw
        src.append("def unpack_raw(data):")
        src.append(f"    if len(data) != {self.length}:")
        src.append("        _length_error(data)")
        if field_vars:
            src.append(f"    {unpack_target} = _unpack(data)")
        src.append(f"    return ({', '.join(raw_exprs)}{',' if n == 1 else ''})")
        src.append("")

        # ---- pack(values) -> bytes, all signals; body(values) for E2E (no CRC)
        def pack_function(fname: str, skip_last: bool) -> list[str]:
            count = n - 1 if skip_last else n
            lines = [f"def {fname}(values):"]
            if count:
                names = [f"v{i}" for i in range(count)]
                lines.append("    try:")
                lines.append(f"        {', '.join(names)}{',' if count == 1 else ''} = values")
                lines.append("    except (TypeError, ValueError):")
                lines.append(f"        _count_error(values, {count})")
                lines.append("    try:")
                for i in range(count):
                    lines += ["    " + ln for ln in _encode_lines(f"v{i}", f"r{i}", i, self.signals[i])]
                lines.append("    except TypeError:")
                lines.append("        _type_error(values)")
            args = []
            use_fields = real_fields[:-1] if skip_last else real_fields
            for code, sigs in use_fields:
                if code != "B" or (len(sigs) == 1 and sigs[0][1].length == 8):
                    args.append(f"r{sigs[0][0]}")
                    continue
                parts = []
                for i, spec in sigs:
                    shift, mask = spec.start % 8, (1 << spec.length) - 1
                    part = f"(r{i} & {mask})"
                    parts.append(f"({part} << {shift})" if shift else part)
                args.append(" | ".join(parts))
            lines.append(f"    return {'_pack_body' if skip_last else '_pack'}({', '.join(args)})")
            lines.append("")
            return lines

        src += pack_function("pack", skip_last=False)
        if self.e2e:
            body_fmt = "<" + "".join(code for code, _ in fields[:-1])
            self._body_struct = struct.Struct(body_fmt)
            src += pack_function("pack_body", skip_last=True)
        self.source = "\n".join(src)
        namespace: dict[str, Any] = {
            "_unpack": self._struct.unpack,
            "_pack": self._struct.pack,
            "_pack_body": self._body_struct.pack if self.e2e else None,
            "_length_error": self._length_error,
            "_range_error": self._range_error,
            "_count_error": self._count_error,
            "_type_error": self._type_error,
            "round": round,
        }
        exec(compile(self.source, f"<hal codec {self.name}>", "exec"), namespace)  # noqa: S102
        self.pack = namespace["pack"]
        self.unpack = namespace["unpack"]
        self.unpack_raw = namespace["unpack_raw"]
        self._pack_body_fn = namespace.get("pack_body")
        # decode of an E2E frame: the values without the CRC at once (unless the CRC is range-checked)
        self._unpack_values = namespace.get("unpack_values") if n - 1 not in self._narrow else None

    # ----------------------------------------------------------------- errors
    def _length_error(self, data: bytes) -> None:
        raise HalDecodeError(
            f"frame {self.name} has {len(data)} data bytes", reason="length",
            can_id=self.base_id, allowed=f"exactly {self.length}",
        )

    def _range_error(self, index: int, value: Any) -> None:
        spec = self.signals[index]
        unit = f" {spec.unit}" if spec.unit else ""
        raise HalRangeError(
            f"value {value!r}{unit} out of the frame range of {self.name}",
            signal=spec.name, can_id=self.base_id, allowed=f"[{spec.minimum}, {spec.maximum}]{unit}",
        )

    def _type_error(self, values: Any) -> None:
        raise HalRangeError(f"values {values!r} for {self.name} are not all real numbers",
                            can_id=self.base_id, allowed="int or float per signal")

    def _count_error(self, values: Any, count: int) -> None:
        raise HalConfigError(f"{self.name} takes {count} values, got {values!r}", can_id=self.base_id,
                             allowed=", ".join(self.signal_names[:count]))

    # -------------------------------------------------------------- public API
    def index(self, name: str) -> int:
        """Position of signal ``name`` in value tuples."""
        try:
            return self._index[name]
        except KeyError:
            raise HalConfigError(f"message {self.name} has no signal '{name}'",
                                 can_id=self.base_id, allowed=", ".join(self.signal_names)) from None

    def encode(self, values: Sequence[Any], can_id: int | None = None) -> bytes:
        """Encode the values of :attr:`value_names`; compute the E2E CRC if the message has one.

        Parameters
        ----------
        values : sequence
            Physical values in :attr:`value_names` order.
        can_id : int, optional
            Arbitration id used as E2E data id (default :attr:`base_id`).

        Raises
        ------
        HalRangeError
            A value lies outside its DBC range (nothing is encoded).
        """
        if not self.e2e:
            return self.pack(values)
        body = self._pack_body_fn(values)
        # e2e_crc, inline (once per frame sent)
        if can_id is None:
            can_id = self.base_id
        table = _CRC_TABLE
        crc = table[table[0xFF ^ (can_id & 0xFF)] ^ ((can_id >> 8) & 0xFF)]
        for byte in body:
            crc = table[crc ^ byte]
        return body + _ONE_BYTE[crc ^ 0xFF]

    def decode(self, data: bytes | bytearray, can_id: int | None = None) -> tuple:
        """Check length, DBC ranges and E2E CRC; decode to physical values (:attr:`value_names` order).

        Raises
        ------
        HalDecodeError
            Wrong length (``reason="length"``), a value outside its DBC range
            (``reason="value"``) or CRC mismatch (``reason="crc"``).
        """
        unpack_values = self._unpack_values
        values = self.unpack(data) if unpack_values is None else unpack_values(data)
        for i in self._narrow:
            spec = self.signals[i]
            if not spec.minimum <= values[i] <= spec.maximum:
                raise HalDecodeError(
                    f"frame {self.name}: {spec.name} = {values[i]!r} outside its DBC range", reason="value",
                    can_id=self.base_id if can_id is None else can_id, signal=spec.name,
                    allowed=f"[{spec.minimum}, {spec.maximum}]",
                )
        if self.e2e:
            cid = self.base_id if can_id is None else can_id
            # e2e_crc inline, over the whole frame: the register after a frame whose last byte is
            # its CRC is always _CRC_RESIDUE (the table is a bijection, so only then)
            table = _CRC_TABLE
            crc = table[table[0xFF ^ (cid & 0xFF)] ^ ((cid >> 8) & 0xFF)]
            for byte in data:
                crc = table[crc ^ byte]
            if crc != _CRC_RESIDUE:
                expected = e2e_crc(cid, memoryview(data)[:-1])
                raise HalDecodeError(
                    f"frame {self.name}: CRC 0x{data[-1]:02X} does not match 0x{expected:02X}",
                    reason="crc", can_id=cid,
                )
            return values if unpack_values is not None else values[:-1]
        return values

    def decode_own(self, data: bytes | bytearray, can_id: int | None = None) -> tuple:
        """:meth:`decode` of a frame this process has just encoded with :meth:`encode`: the same
        values and range checks, without checking the E2E CRC again (it is the one encode
        computed over these bytes)."""
        unpack_values = self._unpack_values
        if not self.e2e or unpack_values is None:
            return self.decode(data, can_id)
        values = unpack_values(data)
        for i in self._narrow:
            spec = self.signals[i]
            if not spec.minimum <= values[i] <= spec.maximum:
                return self.decode(data, can_id)   # (raises the decode's error)
        return values

    def encode_dict(self, values: Mapping[str, Any], can_id: int | None = None) -> bytes:
        """Like :meth:`encode` with a mapping signal name -> value (convenience, slower)."""
        missing = [n for n in self.value_names if n not in values]
        unknown = [n for n in values if n not in self._index or (self.e2e and n == "CRC")]
        if missing or unknown:
            raise HalConfigError(
                f"message {self.name}: missing signals {missing}, unknown signals {unknown}",
                can_id=self.base_id, allowed=", ".join(self.value_names),
            )
        return self.encode([values[n] for n in self.value_names], can_id)

    def decode_dict(self, data: bytes | bytearray, can_id: int | None = None) -> dict[str, Any]:
        """Like :meth:`decode`, returning a dict signal name -> value."""
        return dict(zip(self.value_names, self.decode(data, can_id), strict=False))

    def measurement_span(self, names: Sequence[str]) -> tuple[int, int]:
        """Byte range ``[first, stop)`` covered by the signals ``names``."""
        specs = [self.signals[self.index(n)] for n in names]
        first = min(s.start // 8 for s in specs)
        stop = max((s.start + s.length - 1) // 8 for s in specs) + 1
        return first, stop

    def check_value(self, name: str, value: float) -> None:
        """Raise :class:`HalRangeError` if ``value`` is outside the DBC range of ``name``."""
        i = self.index(name)
        spec = self.signals[i]
        if not (isinstance(value, (int, float)) and math.isfinite(value)
                and spec.minimum <= value <= spec.maximum):
            self._range_error(i, value)

    def __repr__(self) -> str:
        return (f"MessageCodec({self.name}, id=0x{self.base_id:03X}, {self.length} bytes, "
                f"{'FD' if self.is_fd else 'classic'}, signals={list(self.signal_names)})")


@functools.lru_cache(maxsize=None)
def get_codec(database: str, message: str) -> MessageCodec:
    """Compiled codec for ``message`` of the hal database ``database`` (cached).

    Examples
    --------
    >>> codec = get_codec("ft_sensor", "FT_Force")
    >>> codec.value_names
    ('Fx', 'Fy', 'Fz', 'Counter', 'Saturated', 'Warning', 'Error')
    """
    db = load_database(database)
    try:
        msg = db.get_message_by_name(message)
    except KeyError:
        raise HalConfigError(f"CAN database '{database}' has no message '{message}'",
                             allowed=", ".join(m.name for m in db.messages)) from None
    return MessageCodec(msg)
