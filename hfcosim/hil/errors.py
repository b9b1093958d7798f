"""Errors of the HIL runner and the one boundary where hal's errors become hfcosim's.

All derive from :class:`hfcosim.errors.HfcosimError`.  :func:`hal_errors` is the only
place that translates a :class:`hal.errors.HalError`: configuration errors of hal (and a
bus load that does not fit) become a :class:`HILConfigError` whose key is the hal key
below the HIL table that holds it (``hal.devices.ft.node_id``), every other hal error a
:class:`HILError`; the hal error is chained as the cause.  Imports hal's errors and
hfcosim's only.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hal.errors import BusLoadError, HalConfigError, HalError

from ..errors import ConfigError, HfcosimError

__all__ = ["HILError", "HILConfigError", "HostStoppedError", "hal_errors", "from_hal_error"]


class HILError(HfcosimError):
    """A HIL run could not start or go on (bus, devices, the other process)."""


class HILConfigError(ConfigError):
    """A HIL config is invalid (file and dotted key in the message)."""


class HostStoppedError(HILError):
    """The emulator side saw the host stop the devices before the end of the run."""


def from_hal_error(exc: HalError, file: str | None = None, where: str = "hal",
                   key_map: Callable[[str], str] | None = None, doing: str | None = None) -> HfcosimError:
    """The hfcosim error for ``exc`` (not raised, not chained: see :func:`hal_errors`).

    Parameters
    ----------
    exc : HalError
    file : str, optional
        The HIL config file.
    where : str
        The table of the HIL config that holds what hal was given (``"hal"``,
        ``"faults"``); a hal key ``devices.ft.node_id`` is reported as
        ``hal.devices.ft.node_id``.
    key_map : callable, optional
        ``key_map(hal_key) -> key`` instead of ``where + "." + hal_key``.
    doing : str, optional
        What failed (``"cannot activate the hardware interface"``), put before the message.
    """
    prefix = f"{doing}: " if doing else ""
    if isinstance(exc, (HalConfigError, BusLoadError)):
        if exc.key:
            key = key_map(exc.key) if key_map is not None else f"{where}.{exc.key}"
        else:
            key = where
        return HILConfigError(prefix + exc.describe(with_key=False), file=file, key=key)
    return HILError(prefix + exc.describe())


class hal_errors:  # noqa: N801 - used as a context manager, named like one
    """``with hal_errors(file, where):`` raises the hfcosim error of any hal error raised inside, chained.

    A class rather than a generator so that entering it costs next to nothing: the bridge
    components enter one once per cycle.  Parameters as for :func:`from_hal_error`.

    Examples
    --------
    >>> from hal.errors import HalConfigError
    >>> with hal_errors("x.toml"):
    ...     raise HalConfigError("7 is not allowed", key="devices.ft.node_id", device="ft")
    Traceback (most recent call last):
    ...
    hfcosim.hil.errors.HILConfigError: x.toml: hal.devices.ft.node_id: 7 is not allowed (device 'ft')
    """

    __slots__ = ("file", "where", "key_map", "doing")

    def __init__(self, file: str | None = None, where: str = "hal",
                 key_map: Callable[[str], str] | None = None, doing: str | None = None) -> None:
        self.file, self.where, self.key_map, self.doing = file, where, key_map, doing

    def __enter__(self) -> "hal_errors":
        return self

    def __exit__(self, kind: type | None, exc: BaseException | None, tb: Any) -> bool:
        if isinstance(exc, HalError):
            raise from_hal_error(exc, self.file, self.where, self.key_map, self.doing) from exc
        return False
