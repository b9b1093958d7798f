"""Exception hierarchy of hal.

Every error hal raises on bad input, bad use or a failed bus derives from
:class:`HalError`.  Messages say *what* was wrong, *where* (device, CAN id,
signal, config key) and *what is allowed*; the same facts are kept as
attributes so that a runner can report them in a structured way.

Examples
--------
>>> try:
...     raise HalRangeError("setpoint 25.0 N m out of range", device="joint1",
...                         can_id=0x201, signal="Setpoint", allowed="[-20.0, 20.0] N m")
... except HalError as exc:
...     print(exc)
setpoint 25.0 N m out of range (device 'joint1', CAN id 0x201, signal 'Setpoint'); allowed: [-20.0, 20.0] N m
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "HalError",
    "HalConfigError",
    "HalRangeError",
    "HalDecodeError",
    "HalTimeoutError",
    "HalStateError",
    "HalBusError",
    "BusLoadError",
    "BusLoadWarning",
]


class HalError(Exception):
    """Root of all errors raised by hal.

    Parameters
    ----------
    message : str
        What was wrong.
    device : str, optional
        Name of the device concerned (e.g. ``"joint1"``).
    can_id : int, optional
        CAN arbitration id concerned (printed in hex).
    signal : str, optional
        DBC signal concerned (e.g. ``"Setpoint"``).
    key : str, optional
        Configuration key concerned (dotted path, e.g. ``devices.joint1.node_id``).
    allowed : str, optional
        What would have been accepted.
    """

    def __init__(
        self,
        message: str,
        *,
        device: str | None = None,
        can_id: int | None = None,
        signal: str | None = None,
        key: str | None = None,
        allowed: Any = None,
    ) -> None:
        self.message = message
        self.device = device
        self.can_id = can_id
        self.signal = signal
        self.key = key
        self.allowed = allowed
        super().__init__(self._format())

    def describe(self, *, with_key: bool = True) -> str:
        """The message with where and what is allowed; ``with_key=False`` leaves the config key out
        (for a caller that reports the key itself)."""
        return self._format(with_key)

    def _format(self, with_key: bool = True) -> str:
        where = []
        if self.key is not None and with_key:
            where.append(f"config key '{self.key}'")
        if self.device is not None:
            where.append(f"device '{self.device}'")
        if self.can_id is not None:
            where.append(f"CAN id 0x{self.can_id:03X}")
        if self.signal is not None:
            where.append(f"signal '{self.signal}'")
        text = self.message
        if where:
            text += " (" + ", ".join(where) + ")"
        if self.allowed is not None:
            text += f"; allowed: {self.allowed}"
        return text


class HalConfigError(HalError):
    """A configuration value (bus, device, fault, DBC) is invalid or unsupported."""


class HalRangeError(HalError):
    """A value is outside the range allowed by the device limits or the DBC.

    Raised *before* anything is sent: an out-of-range command never reaches the bus.
    """


class HalDecodeError(HalError):
    """A received frame cannot be decoded (wrong length, bad CRC, bad value).

    Attributes
    ----------
    reason : str
        ``"length"``, ``"crc"`` or ``"value"``.
    """

    def __init__(self, message: str, *, reason: str = "value", **kwargs: Any) -> None:
        self.reason = reason
        super().__init__(message, **kwargs)


class HalTimeoutError(HalError):
    """A device did not answer within the allowed time."""


class HalStateError(HalError):
    """An operation was called in a lifecycle state that does not allow it."""


class HalBusError(HalError):
    """The CAN bus could not be opened or failed while sending or receiving."""


class BusLoadError(HalError):
    """The configured traffic does not fit the bus (worst-case load above 100 %)."""


class BusLoadWarning(UserWarning):
    """The configured traffic fits the bus but leaves little margin (load above 70 %)."""
