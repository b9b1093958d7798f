"""Authenticated CAN FD frames in the manner of AUTOSAR SecOC: a truncated MAC and a freshness counter.

Opt-in per bus: a ``[bus.secoc]`` table (``key_file``, ``mac_bytes``, ``freshness_bytes``)
makes :func:`hal.bus.open_bus` return an :class:`AuthenticatedBus`.  Every CAN FD frame
it sends carries, after its payload and zero padding to the next CAN FD length::

    payload | padding | payload length (1 byte) | freshness (low freshness_bytes bytes) | MAC (mac_bytes)

The MAC is HMAC-SHA256 over the arbitration id, the full 64-bit freshness value of that
id and every byte before the MAC, truncated to ``mac_bytes``.  The receiver rebuilds the full freshness
from its low bytes as the next value above the last one it accepted, so a replayed or
reordered frame fails, and a frame whose MAC does not match is dropped and counted
(:attr:`AuthenticatedBus.rejected`).  Classical CAN frames (SYNC, NMT, heartbeats, EMCY)
have no room for a MAC and pass unauthenticated: the host's foreign-frame checks cover them.
The bus-load budget counts the added bytes (:func:`overhead`).

Every node on the bus needs the same key (a shared-key scheme, as SecOC with symmetric
keys): a node that has the key can forge frames; one that has not, cannot.
"""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path
from typing import Any, Mapping

import can

from .canfd import fd_length
from .errors import HalConfigError
from .schema import Field, validate_table

__all__ = ["SECOC_SCHEMA", "Authenticator", "AuthenticatedBus", "overhead", "authenticator_from_config"]

#: Keys of a ``[bus.secoc]`` table.
SECOC_SCHEMA = {
    "key_file": Field(str, doc="file holding the shared key (at least 16 bytes; hex or raw)"),
    "mac_bytes": Field(int, 4, ge=2, le=16, doc="bytes of the truncated MAC (SecOC profiles use 3-4)"),
    "freshness_bytes": Field(int, 2, ge=1, le=4, doc="low bytes of the freshness counter sent in each frame"),
}


def overhead(mac_bytes: int = 4, freshness_bytes: int = 2) -> int:
    """Bytes an authenticated frame adds to its payload (before padding): length, freshness, MAC."""
    return 1 + freshness_bytes + mac_bytes


class Authenticator:
    """Protects and verifies payloads for one shared key (per arbitration id freshness)."""

    def __init__(self, key: bytes, mac_bytes: int = 4, freshness_bytes: int = 2) -> None:
        if len(key) < 16:
            raise HalConfigError("the SecOC key is shorter than 16 bytes", key="bus.secoc.key_file",
                                 allowed="a key of 16 or more bytes")
        self._key = bytes(key)
        self.mac_bytes = mac_bytes
        self.freshness_bytes = freshness_bytes
        self._modulus = 1 << (8 * freshness_bytes)
        self._tx: dict[int, int] = {}
        self._rx: dict[int, int] = {}

    def _mac(self, can_id: int, freshness: int, body: bytes) -> bytes:
        msg = can_id.to_bytes(4, "little") + freshness.to_bytes(8, "little") + body
        return hmac.new(self._key, msg, hashlib.sha256).digest()[: self.mac_bytes]

    def protect(self, can_id: int, payload: bytes) -> bytes:
        """``payload`` with padding, length, freshness and MAC appended (a valid CAN FD length)."""
        freshness = max(self._tx.get(can_id, 0), self._rx.get(can_id, 0)) + 1
        self._tx[can_id] = freshness
        self._rx[can_id] = freshness  # a replay of this node's own frame is stale here too
        n = overhead(self.mac_bytes, self.freshness_bytes)
        total = fd_length(len(payload) + n)
        body = (payload + bytes(total - len(payload) - n) + bytes([len(payload)])
                + (freshness % self._modulus).to_bytes(self.freshness_bytes, "little"))
        return body + self._mac(can_id, freshness, body)

    def verify(self, can_id: int, data: bytes) -> bytes | None:
        """The payload of an authentic, fresh frame; None for a forged, replayed or malformed one."""
        n = overhead(self.mac_bytes, self.freshness_bytes)
        if len(data) < n:
            return None
        mac = data[-self.mac_bytes:]
        low = int.from_bytes(data[-self.mac_bytes - self.freshness_bytes:-self.mac_bytes], "little")
        length = data[-n]
        if length > len(data) - n:
            return None
        payload = bytes(data[:length])
        last = self._rx.get(can_id, 0)
        freshness = last - (last % self._modulus) + low
        if freshness <= last:
            freshness += self._modulus
        if not hmac.compare_digest(mac, self._mac(can_id, freshness, bytes(data[:-self.mac_bytes]))):
            return None
        self._rx[can_id] = freshness
        return payload


def authenticator_from_config(table: Mapping[str, Any]) -> Authenticator:
    """An :class:`Authenticator` from a ``[bus.secoc]`` table (the key read from ``key_file``)."""
    values = validate_table(table, SECOC_SCHEMA, "bus.secoc")
    try:
        raw = Path(values["key_file"]).read_bytes().strip()
    except OSError as exc:
        raise HalConfigError(f"cannot read the SecOC key file: {exc.strerror}", key="bus.secoc.key_file",
                             allowed="a readable file holding the key") from None
    try:
        key = bytes.fromhex(raw.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        key = raw
    return Authenticator(key, values["mac_bytes"], values["freshness_bytes"])


class AuthenticatedBus(can.BusABC):
    """A python-can bus whose CAN FD frames are authenticated (see the module docstring).

    Parameters
    ----------
    bus : can.BusABC
        The bus underneath (owned: :meth:`shutdown` closes it).
    authenticator : Authenticator

    Attributes
    ----------
    rejected : int
        CAN FD frames dropped because their MAC or freshness was wrong.
    """

    def __init__(self, bus: can.BusABC, authenticator: Authenticator) -> None:
        self.inner = bus
        self.auth = authenticator
        self.rejected = 0
        self.channel_info = f"SecOC over {bus.channel_info}"
        super().__init__(channel=getattr(bus, "channel", None))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd and not msg.is_error_frame and not msg.is_remote_frame:
            data = self.auth.protect(msg.arbitration_id, bytes(msg.data))
            msg = can.Message(arbitration_id=msg.arbitration_id, data=data, is_extended_id=msg.is_extended_id,
                              is_fd=True, bitrate_switch=msg.bitrate_switch, check=False)
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        wait = timeout
        while True:
            msg = self.inner.recv(wait)
            if msg is None:
                return None, False
            if not msg.is_fd or msg.is_error_frame or msg.is_remote_frame:
                return msg, False
            payload = self.auth.verify(msg.arbitration_id, bytes(msg.data))
            if payload is not None:
                return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=payload,
                                   is_extended_id=msg.is_extended_id, is_fd=True,
                                   bitrate_switch=msg.bitrate_switch, channel=msg.channel, check=False), False
            self.rejected += 1
            wait = 0.0  # a forged frame is dropped: take the next one waiting, if any

    def shutdown(self) -> None:
        if not self._is_shutdown:
            self.inner.shutdown()
        super().shutdown()
