"""Seeded fault injection, applied where the device emulators transmit.

Configuration (a dict, e.g. a TOML table)::

    {"seed": 7, "faults": [
        {"kind": "drop",      "device": "ft",     "rate": 0.2, "start_cycle": 100, "end_cycle": 200},
        {"kind": "delay",     "device": "joint1", "cycles": 3, "rate": 1.0, "start_cycle": 50},
        {"kind": "corrupt",   "device": "ft",     "rate": 0.05, "mode": "bitflip", "n_bits": 1},
        {"kind": "stuck",     "device": "ft",     "start_cycle": 300},
        {"kind": "fault_bit", "device": "joint2", "bits": ["OverCurrent"], "start_cycle": 400,
         "end_cycle": 410},
        {"kind": "silent",    "device": "joint2", "start_cycle": 500, "end_cycle": 520},
    ]}

A bare list of fault tables is accepted too.  Cycles are the emulator's own
transmission cycles (SYNCs answered, or periodic samples); in a lockstep run
they equal the host cycles counted from activation.  ``end_cycle`` is
exclusive (None: until the end); ``duration`` may replace it.

Kinds and what they do to a device:

``drop``
    each affected frame is lost with probability ``rate``;
``delay``
    each affected frame is, with probability ``rate``, held back and sent ``cycles``
    transmission cycles later (before that cycle's own frames);
``corrupt``
    each affected frame is, with probability ``rate``, corrupted: ``bitflip``
    flips ``n_bits`` distinct payload bits, ``random`` replaces the payload by
    random bytes, ``truncate`` removes the last byte;
``stuck``
    the sensor repeats its last measurement (counter and CRC stay valid, as a
    frozen ADC would);
``fault_bit``
    the driver latches the fault ``bits`` (names of :class:`hal.protocol.FaultBits`
    or an int); an F/T sensor sets its Error flag;
``silent``
    the node sends nothing at all.

``frames`` (list of frame roles such as ``"force"``, ``"feedback"``,
``"heartbeat"``, or DBC message names) limits drop/delay/corrupt/silent to
some frames; by default drop, delay and corrupt hit the cyclic frames and
silent hits every frame.  Every injected fault is counted in
:attr:`DeviceFaults.counts` / :attr:`FaultInjector.counts`: per frame for
drop, delay and corrupt, per cycle for stuck, fault_bit and silent.
"""

from __future__ import annotations

import collections
import zlib
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import can
import numpy as np

from .errors import HalConfigError
from .schema import Field, hal_error_factory, validate_table
from .protocol import FaultBits

__all__ = ["FAULT_KINDS", "FAULT_SCHEMA", "FaultSpec", "DeviceFaults", "FaultInjector", "NO_FAULTS"]

#: Kinds of injectable faults.
FAULT_KINDS = ("drop", "delay", "corrupt", "stuck", "fault_bit", "silent")

_CORRUPT_MODES = ("bitflip", "random", "truncate")
_CYCLIC_ROLES = ("force", "moment", "wrench", "feedback")


#: Keys of one ``[[faults]]`` table (``kind`` and ``device`` are checked first, by name).
FAULT_SCHEMA = {
    "kind": Field(str, choices=FAULT_KINDS, doc="fault kind"),
    "device": Field(str, doc="device name"),
    "start_cycle": Field(int, 0, ge=0, doc="first host cycle of the fault"),
    "end_cycle": Field(int, None, ge=0, doc="first cycle without the fault"),
    "duration": Field(int, None, ge=1, doc="cycles, instead of end_cycle"),
    "rate": Field(float, 1.0, gt=0.0, le=1.0, doc="probability per frame"),
    "cycles": Field(int, 1, ge=1, doc="delay: cycles a frame is held back"),
    "frames": Field("any", None, doc="frame roles or DBC message names the fault applies to"),
    "bits": Field("any", None, doc="fault_bit: FaultBits names or a number"),
    "mode": Field(str, "bitflip", choices=_CORRUPT_MODES, doc="corrupt: how"),
    "n_bits": Field(int, 1, ge=1, doc="corrupt bitflip: bits flipped per frame"),
}


@dataclass(frozen=True)
class FaultSpec:
    """One validated fault table.

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    device : str
        Device name.
    start_cycle : int
        First affected cycle.
    end_cycle : int or None
        First cycle no longer affected (None: never ends).
    rate : float
        Probability per frame (drop, delay, corrupt).
    cycles : int
        Delay in transmission cycles.
    frames : tuple of str or None
        Frame roles or message names affected (None: the default of the kind).
    bits : int
        Fault bits (fault_bit).
    mode : str
        Corruption mode.
    n_bits : int
        Bits flipped per corrupted frame (bitflip).
    """

    kind: str
    device: str
    start_cycle: int = 0
    end_cycle: int | None = None
    rate: float = 1.0
    cycles: int = 1
    frames: tuple[str, ...] | None = None
    bits: int = int(FaultBits.INTERNAL)
    mode: str = "bitflip"
    n_bits: int = 1

    def active(self, cycle: int) -> bool:
        """The fault applies in ``cycle``."""
        return cycle >= self.start_cycle and (self.end_cycle is None or cycle < self.end_cycle)

    def applies_to(self, role: str, message_name: str) -> bool:
        """The fault applies to a frame of ``role`` / ``message_name``."""
        if self.frames is None:
            return self.kind == "silent" or role in _CYCLIC_ROLES
        return role in self.frames or message_name in self.frames

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], index: int = 0) -> "FaultSpec":
        """Validate one fault table (``index`` is used in error messages)."""
        key = f"faults[{index}]"
        if not isinstance(table, Mapping):
            raise HalConfigError(f"fault entry {table!r} is not a table", key=key,
                                 allowed="a table with kind, device")
        kind = table.get("kind")
        if kind not in FAULT_KINDS:
            raise HalConfigError(f"unknown fault kind {kind!r}", key=f"{key}.kind",
                                 allowed=", ".join(FAULT_KINDS))
        device = table.get("device")
        if not isinstance(device, str) or not device:
            raise HalConfigError(f"fault device {device!r}", key=f"{key}.device", allowed="a device name")
        v = validate_table(table, FAULT_SCHEMA, key, hal_error_factory(device))
        start, end, duration = v["start_cycle"], v.get("end_cycle"), v.get("duration")
        if duration is not None:
            if end is not None:
                raise HalConfigError("give end_cycle or duration, not both", key=key, device=device)
            end = start + duration
        if end is not None and end <= start:
            raise HalConfigError(f"end_cycle {end} is not after start_cycle {start}", key=f"{key}.end_cycle",
                                 device=device, allowed=f"> {start}")
        return cls(kind=kind, device=device, start_cycle=start, end_cycle=end, rate=v["rate"],
                   cycles=v["cycles"], frames=_frames(v.get("frames"), f"{key}.frames", device),
                   bits=int(FaultBits.parse(v["bits"])) if "bits" in v else int(FaultBits.INTERNAL),
                   mode=v["mode"], n_bits=v["n_bits"])


def _frames(frames: Any, key: str, device: str) -> tuple[str, ...] | None:
    if frames is None:
        return None
    if isinstance(frames, str):
        frames = [frames]
    if not isinstance(frames, Sequence) or not frames or not all(isinstance(f, str) for f in frames):
        raise HalConfigError(f"frames {frames!r}", key=key, device=device,
                             allowed="a list of frame roles or DBC message names")
    return tuple(frames)


class DeviceFaults:
    """The faults of one device, as used by its emulator.

    Parameters
    ----------
    device : str
        Device name.
    specs : iterable of FaultSpec
        Faults of this device.
    rng : numpy.random.Generator
        Random source (seeded by :class:`FaultInjector`).

    Attributes
    ----------
    counts : collections.Counter
        Injected faults by kind.
    """

    def __init__(self, device: str, specs: Iterable[FaultSpec] = (),
                 rng: np.random.Generator | None = None) -> None:
        self.device = device
        self.specs = tuple(specs)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.counts: collections.Counter[str] = collections.Counter()
        self._held: list[tuple[int, can.Message]] = []
        self._frame_specs = [s for s in self.specs if s.kind in ("drop", "delay", "corrupt", "silent")]

    @property
    def enabled(self) -> bool:
        """Any fault is configured."""
        return bool(self.specs)

    def _any(self, kind: str, cycle: int) -> list[FaultSpec]:
        return [s for s in self.specs if s.kind == kind and s.active(cycle)]

    def silent(self, cycle: int, count: bool = True) -> bool:
        """The whole node sends nothing in ``cycle`` (counted once per cycle if ``count``)."""
        if not self.specs:
            return False
        if any(s.frames is None for s in self._any("silent", cycle)):
            if count:
                self.counts["silent"] += 1
            return True
        return False

    def stuck(self, cycle: int) -> bool:
        """The measurement freezes in ``cycle`` (counted once per cycle)."""
        if self.specs and self._any("stuck", cycle):
            self.counts["stuck"] += 1
            return True
        return False

    def fault_bits(self, cycle: int) -> int:
        """Fault bits to latch in ``cycle`` (counted once per cycle with bits)."""
        bits = 0
        if not self.specs:
            return 0
        for spec in self._any("fault_bit", cycle):
            bits |= spec.bits
        if bits:
            self.counts["fault_bit"] += 1
        return bits

    def release(self, cycle: int) -> list[can.Message]:
        """Delayed frames due in ``cycle`` (oldest first)."""
        if not self._held:
            return []
        due = [m for c, m in self._held if c <= cycle]
        self._held = [(c, m) for c, m in self._held if c > cycle]
        return due

    def filter(self, cycle: int, role: str, msg: can.Message, name: str = "") -> can.Message | None:
        """Apply drop, corrupt, delay and frame-selective silence to one frame to be sent in ``cycle``.

        ``role`` is the frame role (``"force"``, ``"feedback"``, ...) and ``name`` the DBC message name.

        Returns
        -------
        can.Message or None
            The frame to send now (possibly corrupted), or None if dropped or held back.
        """
        if not self._frame_specs:
            return msg
        for spec in self._frame_specs:
            if not spec.active(cycle) or not spec.applies_to(role, name):
                continue
            kind = spec.kind
            if kind == "silent":
                if spec.frames is not None:
                    self.counts["silent"] += 1
                    return None
            elif kind == "drop":
                if spec.rate >= 1.0 or self.rng.random() < spec.rate:
                    self.counts["drop"] += 1
                    return None
            elif kind == "corrupt":
                if spec.rate >= 1.0 or self.rng.random() < spec.rate:
                    msg = self._corrupt(msg, spec)
            elif kind == "delay":
                if spec.rate >= 1.0 or self.rng.random() < spec.rate:
                    self.counts["delay"] += 1
                    self._held.append((cycle + spec.cycles, msg))
                    return None
        return msg

    def _corrupt(self, msg: can.Message, spec: FaultSpec) -> can.Message:
        data = bytearray(msg.data)
        if not data:
            return msg
        if spec.mode == "bitflip":
            n = min(spec.n_bits, 8 * len(data))
            for bit in self.rng.choice(8 * len(data), size=n, replace=False):
                data[int(bit) // 8] ^= 1 << (int(bit) % 8)
        elif spec.mode == "random":
            data = bytearray(self.rng.integers(0, 256, size=len(data), dtype=np.uint8).tobytes())
        else:
            data = data[:-1]
        self.counts["corrupt"] += 1
        out = can.Message(arbitration_id=msg.arbitration_id, data=bytes(data),
                          is_extended_id=msg.is_extended_id, is_fd=msg.is_fd,
                          bitrate_switch=msg.bitrate_switch, check=False)
        return out


#: A shared "no faults" object (emulators use it when no injector is given).
NO_FAULTS = DeviceFaults("")


class FaultInjector:
    """Parse a fault configuration and hand each emulator its :class:`DeviceFaults`.

    Parameters
    ----------
    config : mapping, list or None
        ``{"seed": int, "faults": [table, ...]}`` or a list of tables.
    seed : int, optional
        Overrides ``config["seed"]`` (default 0).

    Examples
    --------
    >>> inj = FaultInjector({"seed": 1, "faults": [{"kind": "drop", "device": "ft", "rate": 0.5}]})
    >>> inj.devices
    ('ft',)
    """

    def __init__(self, config: Mapping[str, Any] | Sequence[Mapping[str, Any]] | None = None,
                 seed: int | None = None) -> None:
        tables: Sequence[Any]
        cfg_seed = 0
        if config is None:
            tables = []
        elif isinstance(config, Mapping):
            unknown = sorted(set(config) - {"seed", "faults"})
            if unknown:
                raise HalConfigError(f"unknown keys {unknown} in the fault configuration", key="faults",
                                     allowed="seed, faults")
            tables = config.get("faults", []) or []
            cfg_seed = config.get("seed", 0)
        elif isinstance(config, Sequence) and not isinstance(config, (str, bytes)):
            tables = config
        else:
            raise HalConfigError(f"fault configuration {config!r}", key="faults",
                                 allowed="a table {seed, faults} or a list of fault tables")
        seed = Field(int, ge=0, doc="seed of the fault injector").check(
            cfg_seed if seed is None else seed, "faults.seed")
        if isinstance(tables, (str, bytes)) or not isinstance(tables, Sequence):
            raise HalConfigError(f"faults {tables!r} is not a list", key="faults",
                                 allowed="a list of fault tables")
        self.seed = seed
        self.specs = tuple(FaultSpec.from_dict(t, i) for i, t in enumerate(tables))
        self._devices: dict[str, DeviceFaults] = {}

    @property
    def devices(self) -> tuple[str, ...]:
        """Names of the devices that have faults."""
        return tuple(dict.fromkeys(s.device for s in self.specs))

    def for_device(self, name: str) -> DeviceFaults:
        """The faults of device ``name`` (an empty set if none), created once per name."""
        if name not in self._devices:
            rng = np.random.default_rng([self.seed, zlib.crc32(name.encode())])
            self._devices[name] = DeviceFaults(name, [s for s in self.specs if s.device == name], rng)
        return self._devices[name]

    def check_devices(self, names: Iterable[str], layouts: Mapping[str, Any] | None = None,
                      n_cycles: int | None = None) -> None:
        """Raise :class:`HalConfigError` if a fault does not fit the bus it is injected into.

        Parameters
        ----------
        names : iterable of str
            The configured devices: a fault must name one of them.
        layouts : mapping, optional
            Device name -> :class:`~hal.protocol.DeviceLayout`: ``frames`` must be roles or
            DBC message names of the device, and ``n_bits`` at most the bits of its frames.
        n_cycles : int, optional
            Cycles of the run: ``start_cycle`` and a delay's ``cycles`` must fall within it.
        """
        known = set(names)
        for i, spec in enumerate(self.specs):
            if spec.device not in known:
                raise HalConfigError(f"fault for unknown device '{spec.device}'", key=f"faults[{i}].device",
                                     allowed=", ".join(sorted(known)))
            layout = (layouts or {}).get(spec.device)
            if layout is not None:
                frames = {role: fdef for role, fdef in layout.frames.items()}
                names_ = {fdef.codec.name: fdef for fdef in frames.values()}
                for f in spec.frames or ():
                    if f not in frames and f not in names_:
                        raise HalConfigError(f"device '{spec.device}' has no frame {f!r}", key=f"faults[{i}].frames",
                                             device=spec.device, allowed=", ".join(sorted(frames) + sorted(names_)))
                hit = [frames.get(f) or names_[f] for f in spec.frames] if spec.frames else list(frames.values())
                bits = 8 * max(fdef.codec.length for fdef in hit)
                if spec.kind == "corrupt" and spec.n_bits > bits:
                    raise HalConfigError(f"{spec.n_bits} bit flips in frames of {bits} bits",
                                         key=f"faults[{i}].n_bits", device=spec.device, allowed=f"1..{bits}")
            if n_cycles is not None:
                if spec.start_cycle >= n_cycles:
                    raise HalConfigError(f"start_cycle {spec.start_cycle} is after the run's {n_cycles} cycles",
                                         key=f"faults[{i}].start_cycle", device=spec.device,
                                         allowed=f"0..{n_cycles - 1}")
                if spec.kind == "delay" and spec.cycles >= n_cycles:
                    raise HalConfigError(f"a delay of {spec.cycles} cycles exceeds the run's {n_cycles} cycles",
                                         key=f"faults[{i}].cycles", device=spec.device,
                                         allowed=f"1..{n_cycles - 1}")

    @property
    def counts(self) -> dict[str, dict[str, int]]:
        """Injected faults per device and kind."""
        return {name: dict(df.counts) for name, df in self._devices.items() if df.counts}

    def total(self, kind: str | None = None) -> int:
        """Number of injected faults (of ``kind``, or all)."""
        return sum(n for df in self._devices.values() for k, n in df.counts.items() if kind in (None, k))

    def __repr__(self) -> str:
        return f"FaultInjector(seed={self.seed}, faults={len(self.specs)}, counts={self.counts})"
