"""Open a python-can bus from a configuration table.

Supported interfaces
--------------------
``virtual`` (default)
    python-can's in-process virtual bus; ``channel`` names the bus (all buses
    opened with the same channel in one process see each other's frames).
``loopback``
    hal's in-process bus (:class:`hal.interfaces.LoopbackBus`), the same delivery
    rules as ``virtual`` at about half the cost per frame; ``copy = false`` hands
    the sender's message object to the receivers.
``socketcan``
    Linux SocketCAN (``vcan0`` for a virtual kernel bus, ``can0`` for real
    hardware); ``fd = true`` opens a CAN FD socket (the interface needs MTU 72).
    ``scripts/setup-vcan.sh`` creates ``vcan0``.
``remote``
    a CAN-over-WebSocket bridge, for two processes on a machine whose kernel has
    no vcan: run ``python -m hal.bridge`` (127.0.0.1 only; see :mod:`hal.bridge`
    for tokens, TLS and origins) and use ``channel = "ws://127.0.0.1:54701/"``;
    ``token``, ``token_file`` (or ``$HAL_BRIDGE_TOKEN``) and ``ca_file`` (for
    ``wss://``) authenticate the client.  Needs ``pip install python-can-remote``.
any other python-can interface
    By name (``pcan``, ``kvaser``, ``vector``, ``slcan``, ...); extra keys are
    passed to :class:`can.Bus` unchanged.

The returned object is the python-can bus itself: it is a context manager and
its ``shutdown()`` may be called more than once.

Example
-------
>>> with open_bus({"interface": "virtual", "channel": "doc"}) as bus:
...     bus.channel_info
'Virtual bus channel doc'
"""

from __future__ import annotations

import os
from typing import Any, Mapping

import can

from . import interfaces
from .errors import HalBusError, HalConfigError
from .schema import Field

__all__ = ["DEFAULT_CHANNELS", "BUS_SCHEMA", "bus_options", "open_bus", "vcan_available", "open_log"]

#: Channel used when the configuration gives none.
DEFAULT_CHANNELS = {"virtual": "hal", "loopback": "hal", "socketcan": "vcan0", "remote": "ws://127.0.0.1:54701/"}

interfaces.register()

_HAL_KEYS = {"interface", "channel", "fd", "bitrate", "data_bitrate", "receive_own_messages", "secoc"}

#: Bus keys hal checks (``interface`` and ``channel`` by name; other keys go to the interface).
BUS_SCHEMA = {
    "fd": Field(bool, False, doc="CAN FD"),
    "bitrate": Field(float, None, gt=0.0, doc="nominal bit rate, bit/s"),
    "data_bitrate": Field(float, None, gt=0.0, doc="data phase bit rate, bit/s"),
    "receive_own_messages": Field(bool, False, doc="deliver the bus's own frames to itself"),
}


def _known_interfaces() -> list[str]:
    return sorted(set(can.interfaces.BACKENDS) | {"remote"})


def bus_options(config: Mapping[str, Any] | None = None, **overrides: Any) -> dict[str, Any]:
    """Validated bus options (interface, channel, fd, bitrate, data_bitrate, extras).

    Raises
    ------
    HalConfigError
        Unknown interface or a value of the wrong type.
    """
    if config is not None and not isinstance(config, Mapping):
        raise HalConfigError(f"bus configuration {config!r} is not a table", key="bus",
                             allowed="a table with interface, channel, fd, bitrate, ...")
    options = {**(config or {}), **overrides}
    interface = options.get("interface", "virtual")
    if interface is None:
        interface = "virtual"
    if not isinstance(interface, str) or interface not in _known_interfaces():
        raise HalConfigError(f"unknown CAN interface {interface!r}", key="bus.interface",
                             allowed=", ".join(_known_interfaces()))
    channel = options.get("channel", DEFAULT_CHANNELS.get(interface))
    checked = {k: BUS_SCHEMA[k].check(options[k], f"bus.{k}") for k in BUS_SCHEMA
               if options.get(k) is not None}
    fd = checked.get("fd", False)
    own = checked.get("receive_own_messages", False)
    extras = {k: v for k, v in options.items() if k not in _HAL_KEYS}
    return {"interface": interface, "channel": channel, "fd": fd, "bitrate": options.get("bitrate"),
            "data_bitrate": options.get("data_bitrate"), "receive_own_messages": own, "extras": extras}


def vcan_available(channel: str = "vcan0", fd: bool = False) -> tuple[bool, str]:
    """Whether a SocketCAN interface exists (and is FD capable if ``fd``).

    Returns
    -------
    (bool, str)
        Availability and, if unavailable, the reason.
    """
    path = f"/sys/class/net/{channel}"
    if not os.path.isdir(path):
        return False, f"no network interface {channel} (the kernel has no vcan, or run scripts/setup-vcan.sh)"
    if fd:
        try:
            with open(os.path.join(path, "mtu"), encoding="ascii") as fh:
                mtu = int(fh.read().strip())
        except (OSError, ValueError):
            return False, f"cannot read the MTU of {channel}"
        if mtu < 72:
            return False, f"{channel} has MTU {mtu}; CAN FD needs 72 (ip link set {channel} mtu 72)"
    return True, ""


def open_bus(config: Mapping[str, Any] | None = None, **overrides: Any) -> can.BusABC:
    """Open a python-can bus from a configuration table.

    Parameters
    ----------
    config : mapping, optional
        ``interface`` (default ``"virtual"``), ``channel``, ``fd`` (bool),
        ``bitrate`` and ``data_bitrate`` (bit/s; ignored by ``virtual`` and
        ``socketcan``, whose bit rates are set outside the process),
        ``receive_own_messages`` and any extra keyword for the python-can interface.
    **overrides
        Keys that replace those of ``config``.

    Returns
    -------
    can.BusABC
        The bus (a context manager; ``shutdown()`` is idempotent).

    Raises
    ------
    HalConfigError
        Unknown interface, missing optional package, missing SocketCAN interface.
    HalBusError
        The interface exists but the bus could not be opened.
    """
    opts = bus_options(config, **overrides)
    secoc = {**(config or {}), **overrides}.get("secoc")
    if secoc is not None:  # authenticated CAN FD frames (hal.secoc)
        from .secoc import AuthenticatedBus, authenticator_from_config  # noqa: PLC0415

        if not opts["fd"]:
            raise HalConfigError("secoc authenticates CAN FD frames; this bus is classical CAN", key="bus.secoc",
                                 allowed="fd = true with [bus.secoc]")
        auth = authenticator_from_config(secoc)
        plain = {k: v for k, v in {**(config or {}), **overrides}.items() if k != "secoc"}
        return AuthenticatedBus(open_bus(plain), auth)
    interface, channel, fd = opts["interface"], opts["channel"], opts["fd"]
    kwargs: dict[str, Any] = dict(opts["extras"])
    kwargs["receive_own_messages"] = opts["receive_own_messages"]
    where = f"{interface} channel {channel!r}"
    if interface == "virtual":
        kwargs["protocol"] = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20
        try:
            return can.Bus(interface="virtual", channel=channel, **kwargs)
        except Exception as exc:  # pragma: no cover - the virtual bus does not fail
            raise HalBusError(f"cannot open {where}: {exc}") from exc
    if interface == "remote":
        from .bridge import open_remote_bus, read_token  # noqa: PLC0415 - optional, lazy

        token = read_token(kwargs.pop("token", None), kwargs.pop("token_file", None))
        ca_file = kwargs.pop("ca_file", None)
        if opts["bitrate"] is not None:
            kwargs["bitrate"] = opts["bitrate"]
        return open_remote_bus(str(channel), token=token, ca_file=ca_file, **kwargs)
    if interface == "socketcan":
        ok, reason = vcan_available(str(channel), fd)
        if not ok:
            raise HalConfigError(f"cannot open socketcan: {reason}", key="bus.channel",
                                 allowed="an existing SocketCAN interface such as vcan0 or can0")
        kwargs["fd"] = fd
    else:
        if fd:
            kwargs["fd"] = True
        for key in ("bitrate", "data_bitrate"):
            if opts[key] is not None:
                kwargs[key] = opts[key]
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except can.CanInterfaceNotImplementedError as exc:
        raise HalConfigError(f"CAN interface {interface!r} is not usable here: {exc}", key="bus.interface",
                             allowed=", ".join(_known_interfaces())) from exc
    except (can.CanError, OSError, ValueError, TypeError) as exc:
        raise HalBusError(f"cannot open {where}: {exc}") from exc


def open_log(path: str | os.PathLike[str], **kwargs: Any) -> can.Listener:
    """A python-can writer for ``path`` chosen by suffix (``.asc``, ``.blf``, ``.log``, ``.csv``, ...).

    Attach it with :meth:`hal.devices.HardwareInterface.add_listener` to log
    every frame the host sends and receives; call ``stop()`` (or use it as a
    context manager) to close the file.
    """
    try:
        return can.Logger(os.fspath(path), **kwargs)
    except ValueError as exc:
        raise HalConfigError(f"cannot log to {path}: {exc}",
                             allowed=".asc, .blf, .log, .csv, .db, .txt") from exc
