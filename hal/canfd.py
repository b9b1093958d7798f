"""The CAN FD data length table: the one place that knows which payload lengths exist.

A CAN FD frame carries 0..8, 12, 16, 20, 24, 32, 48 or 64 data bytes (ISO 11898-1:2015);
the 4-bit DLC codes them as 0..15.  Imports nothing (bottom layer of hal).

Examples
--------
>>> fd_length(9), fd_length(33), length_to_dlc(64), dlc_to_length(13)
(12, 48, 15, 32)
"""

from __future__ import annotations

__all__ = ["FD_LENGTHS", "fd_length", "length_to_dlc", "dlc_to_length"]

#: Payload lengths a CAN FD frame can have, bytes (index = DLC).
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def fd_length(length: int) -> int:
    """The shortest CAN FD payload that holds ``length`` bytes (0..64), bytes.

    Raises
    ------
    ValueError
        ``length`` is above 64 or negative.
    """
    for n in FD_LENGTHS:
        if n >= length >= 0:
            return n
    raise ValueError(f"{length} data bytes do not fit a CAN FD frame (0..64)")


def length_to_dlc(length: int) -> int:
    """DLC (0..15) of a CAN FD payload of exactly ``length`` bytes (one of :data:`FD_LENGTHS`)."""
    return FD_LENGTHS.index(length)


def dlc_to_length(dlc: int) -> int:
    """Payload bytes of a CAN FD frame with DLC ``dlc`` (0..15)."""
    return FD_LENGTHS[dlc]
