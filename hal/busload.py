"""Worst-case CAN bus load from the DBC and the configured rates.

Classical CAN (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN)
schedulability analysis: refuted, revisited and revised", Real-Time Systems
35(3), 2007, eq. (1)); worst-case bits of a data frame with ``n`` data bytes::

    bits = 8n + g + 13 + floor((g + 8n - 1) / 4)

with ``g = 34`` control bits subject to stuffing for 11-bit ids (SOF, id,
RTR, IDE, r0, DLC, CRC) and ``g = 54`` for 29-bit ids; ``13`` are the CRC
delimiter, ACK slot and delimiter, EOF and the 3-bit interframe space; the
last term is the worst-case number of stuff bits (one after 5 equal bits,
then one per 4 bits).

CAN FD (ISO 11898-1:2015 frame format; Bosch "CAN with Flexible Data-Rate"
specification 1.0, 2012).  For an 11-bit id the frame is

* arbitration phase, nominal bit rate: SOF, 11-bit id, RRS, IDE, FDF, res,
  BRS = ``A = 17`` bits (``A = 36`` with a 29-bit id: SOF, 11, SRR, IDE, 18,
  RRS, FDF, res, BRS);
* data phase, data bit rate: ESI + DLC (5 bits), ``8n`` data bits, the stuff
  count (4 bits), the CRC (17 bits if ``n <= 16``, else 21) and the fixed stuff
  bits of the CRC field (one before the stuff count and one after every 4 bits:
  6 for CRC-17, 7 for CRC-21);
* dynamic stuff bits from SOF to the end of the data field, worst case
  ``floor((A + 5 + 8n - 1) / 4)``; the ``floor((A - 1) / 4)`` of them that
  can fall in the arbitration phase are counted at the nominal rate (the one
  right after BRS is counted there too: conservative), the rest at the data rate;
* tail, nominal bit rate: CRC delimiter, ACK slot, ACK delimiter, EOF (7),
  interframe space (3) = 13 bits (the CRC delimiter is partly at the data
  rate; counting it at the nominal rate is conservative).

So ``nominal_bits = A + floor((A-1)/4) + 13`` and
``data_bits = 5 + 8n + floor((A + 4 + 8n)/4) - floor((A-1)/4) + 4 + crc + fsb``
and the frame takes ``nominal_bits / f_nominal + data_bits / f_data`` seconds.
Without bit-rate switch (BRS = 0) all bits go at the nominal rate.

The load of a frame sent at ``rate`` Hz is ``rate * time``; the bus load is
the sum over all frames.  :meth:`BusLoadReport.check` refuses more than 100 %
(:class:`~hal.errors.BusLoadError`) and warns above 70 %
(:class:`~hal.errors.BusLoadWarning`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

from .canfd import FD_LENGTHS, fd_length
from .errors import BusLoadError, BusLoadWarning, HalConfigError

__all__ = [
    "WARN_PERCENT",
    "FrameSpec",
    "FrameLoad",
    "BusLoadReport",
    "classic_frame_bits",
    "fd_frame_bits",
    "frame_time",
    "compute_bus_load",
    "frames_bus_time",
]

#: Load (percent) above which :meth:`BusLoadReport.check` warns.
WARN_PERCENT = 70.0


def classic_frame_bits(length: int, extended: bool = False) -> int:
    """Worst-case bits of a classical CAN data frame (stuffing and interframe space included).

    Parameters
    ----------
    length : int
        Data bytes, 0..8.
    extended : bool
        29-bit identifier.

    Examples
    --------
    >>> classic_frame_bits(8), classic_frame_bits(0)
    (135, 55)
    """
    if not 0 <= length <= 8:
        raise HalConfigError(f"classical CAN frame with {length} data bytes", allowed="0..8")
    g = 54 if extended else 34
    n8 = 8 * length
    return n8 + g + 13 + (g + n8 - 1) // 4


def fd_frame_bits(length: int, extended: bool = False) -> tuple[int, int]:
    """Worst-case bits of a CAN FD frame, split into (nominal-rate bits, data-rate bits).

    Examples
    --------
    >>> fd_frame_bits(8), fd_frame_bits(16), fd_frame_bits(32)
    ((34, 113), (34, 193), (34, 358))
    """
    if length not in FD_LENGTHS:
        raise HalConfigError(f"CAN FD frame with {length} data bytes",
                             allowed=", ".join(map(str, FD_LENGTHS)))
    arbitration = 36 if extended else 17
    stuff_arbitration = (arbitration - 1) // 4
    n8 = 8 * length
    stuff_total = (arbitration + 5 + n8 - 1) // 4
    crc, fsb = (17, 6) if length <= 16 else (21, 7)
    nominal = arbitration + stuff_arbitration + 13
    data = 5 + n8 + (stuff_total - stuff_arbitration) + 4 + crc + fsb
    return nominal, data


@dataclass(frozen=True)
class FrameSpec:
    """One periodic frame on the bus.

    Attributes
    ----------
    name : str
        Label for the report (e.g. ``"joint1.MD_Command"``).
    can_id : int
        Arbitration id.
    length : int
        Data bytes.
    rate_hz : float
        Transmissions per second.
    fd : bool
        CAN FD frame.
    brs : bool
        Bit-rate switch (FD only).
    extended : bool
        29-bit identifier.
    """

    name: str
    can_id: int
    length: int
    rate_hz: float
    fd: bool = False
    brs: bool = True
    extended: bool = False


@dataclass(frozen=True)
class FrameLoad:
    """Row of a :class:`BusLoadReport`.

    Attributes
    ----------
    frame : FrameSpec
        The frame.
    nominal_bits, data_bits : int
        Worst-case bits at the nominal and at the data bit rate.
    time_us : float
        Worst-case transmission time of one frame, µs.
    percent : float
        Share of the bus time, percent.
    """

    frame: FrameSpec
    nominal_bits: int
    data_bits: int
    time_us: float
    percent: float


@dataclass
class BusLoadReport:
    """Worst-case bus load of a set of periodic frames.

    Attributes
    ----------
    rows : list of FrameLoad
        Per-frame figures.
    bitrate : float
        Nominal (arbitration) bit rate, bit/s.
    data_bitrate : float or None
        Data-phase bit rate of CAN FD frames, bit/s.
    total_percent : float
        Sum of all rows, percent.
    warn_percent : float
        Threshold for :attr:`warning`.
    """

    rows: list[FrameLoad]
    bitrate: float
    data_bitrate: float | None
    total_percent: float
    warn_percent: float = WARN_PERCENT
    notes: list[str] = field(default_factory=list)

    @property
    def fits(self) -> bool:
        """Total load at most 100 %."""
        return self.total_percent <= 100.0

    @property
    def warning(self) -> bool:
        """Total load above :attr:`warn_percent` (but it may still fit)."""
        return self.total_percent > self.warn_percent

    @property
    def bits_per_second(self) -> float:
        """Equivalent nominal bit rate the traffic occupies (bit/s)."""
        return self.total_percent / 100.0 * self.bitrate

    def check(self, stacklevel: int = 2) -> "BusLoadReport":
        """Raise :class:`BusLoadError` above 100 %, warn (:class:`BusLoadWarning`) above the threshold.

        Returns
        -------
        BusLoadReport
            ``self``, for chaining.
        """
        if not self.fits:
            raise BusLoadError(
                f"worst-case bus load {self.total_percent:.1f} % does not fit the bus "
                f"({self._rates()}, {len(self.rows)} periodic frames)",
                allowed="at most 100 % (lower the rate, use the CAN FD layouts or a second bus)",
            )
        if self.warning:
            warnings.warn(
                f"worst-case bus load {self.total_percent:.1f} % is above {self.warn_percent:.0f} % "
                f"({self._rates()})",
                BusLoadWarning, stacklevel=stacklevel,
            )
        return self

    def _rates(self) -> str:
        text = f"nominal {self.bitrate / 1e6:g} Mbit/s"
        if self.data_bitrate:
            text += f", data {self.data_bitrate / 1e6:g} Mbit/s"
        return text

    def table(self) -> str:
        """Plain-text table of the rows and the total."""
        head = (f"{'frame':<28} {'id':>5} {'bytes':>5} {'type':>8} {'rate/Hz':>8} {'bits n+d':>10} "
                f"{'t/us':>8} {'load/%':>8}")
        lines = [f"bus load, {self._rates()}", head, "-" * len(head)]
        for r in self.rows:
            f = r.frame
            kind = ("FD+BRS" if f.brs else "FD") if f.fd else "classic"
            lines.append(
                f"{f.name:<28} {f.can_id:>#5x} {f.length:>5} {kind:>8} {f.rate_hz:>8g} "
                f"{f'{r.nominal_bits}+{r.data_bits}':>10} {r.time_us:>8.2f} {r.percent:>8.3f}"
            )
        lines.append("-" * len(head))
        verdict = ("DOES NOT FIT" if not self.fits else
                   ("fits, above warning threshold" if self.warning else "fits"))
        lines.append(f"{'total':<28} {'':>5} {'':>5} {'':>8} {'':>8} {'':>10} {'':>8} "
                     f"{self.total_percent:>8.3f}  {verdict}")
        lines += self.notes
        return "\n".join(lines)

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return {
            "bitrate": self.bitrate,
            "data_bitrate": self.data_bitrate,
            "total_percent": self.total_percent,
            "fits": self.fits,
            "warning": self.warning,
            "rows": [
                {"name": r.frame.name, "can_id": r.frame.can_id, "length": r.frame.length, "fd": r.frame.fd,
                 "brs": r.frame.brs, "rate_hz": r.frame.rate_hz, "nominal_bits": r.nominal_bits,
                 "data_bits": r.data_bits, "time_us": r.time_us, "percent": r.percent}
                for r in self.rows
            ],
        }


def frame_time(frame: FrameSpec, bitrate: float, data_bitrate: float | None = None) -> tuple[int, int, float]:
    """Worst-case (nominal bits, data bits, seconds) of one transmission of ``frame``."""
    if frame.fd:
        nominal, data = fd_frame_bits(frame.length, frame.extended)
        if frame.brs:
            if not data_bitrate:
                raise HalConfigError(f"CAN FD frame {frame.name} with bit-rate switch needs a data bit rate",
                                     can_id=frame.can_id, key="bus.data_bitrate")
            return nominal, data, nominal / bitrate + data / data_bitrate
        return nominal, data, (nominal + data) / bitrate
    bits = classic_frame_bits(frame.length, frame.extended)
    return bits, 0, bits / bitrate


def compute_bus_load(
    frames: Iterable[FrameSpec],
    *,
    bitrate: float = 1_000_000,
    data_bitrate: float | None = None,
    warn_percent: float = WARN_PERCENT,
) -> BusLoadReport:
    """Worst-case load of ``frames`` on a bus (never raises on overload: see :meth:`BusLoadReport.check`).

    Parameters
    ----------
    frames : iterable of FrameSpec
        Periodic frames with their rates.
    bitrate : float
        Nominal bit rate, bit/s.
    data_bitrate : float, optional
        CAN FD data-phase bit rate, bit/s.
    warn_percent : float
        Warning threshold, percent.
    """
    if not (isinstance(bitrate, (int, float)) and bitrate > 0):
        raise HalConfigError(f"bit rate {bitrate!r}", key="bus.bitrate", allowed="> 0 bit/s")
    if data_bitrate is not None and not (isinstance(data_bitrate, (int, float)) and data_bitrate >= bitrate):
        raise HalConfigError(f"data bit rate {data_bitrate!r}", key="bus.data_bitrate",
                             allowed=f">= nominal bit rate {bitrate}")
    rows = []
    for frame in frames:
        if not (frame.rate_hz >= 0 and math.isfinite(frame.rate_hz)):
            raise HalConfigError(f"rate {frame.rate_hz!r} of frame {frame.name}", can_id=frame.can_id,
                                 allowed=">= 0 Hz")
        nominal, data, seconds = frame_time(frame, bitrate, data_bitrate)
        rows.append(FrameLoad(frame, nominal, data, seconds * 1e6, 100.0 * seconds * frame.rate_hz))
    total = math.fsum(r.percent for r in rows)
    return BusLoadReport(rows, float(bitrate), None if data_bitrate is None else float(data_bitrate), total,
                         warn_percent)


def frames_bus_time(counts: Mapping[tuple[int, bool, bool, bool], int], bitrate: float,
                    data_bitrate: float) -> float:
    """Worst-case bus time (s) of frames counted by ``(length, FD, BRS, extended id)``.

    For the load a CAN log measured: an FD frame's payload is rounded up to the next
    CAN FD length, a classical frame's capped at 8 bytes; the data phase runs at
    ``data_bitrate`` when the bit rate switches (bit/s).

    Examples
    --------
    >>> frames_bus_time({(8, False, False, False): 1000}, 1e6, 5e6)   # 1000 x 135 bit at 1 Mbit/s
    0.135
    """
    total = 0.0
    for (length, fd, brs, ext), n in counts.items():
        if fd:
            nominal, data = fd_frame_bits(fd_length(length), ext)
            total += n * (nominal / bitrate + data / (data_bitrate if brs else bitrate))
        else:
            total += n * classic_frame_bits(min(length, 8), ext) / bitrate
    return total
