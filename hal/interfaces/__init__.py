"""python-can interfaces that hal ships: ``loopback`` (:class:`~hal.interfaces.loopback.LoopbackBus`).

Each is a python-can interface plugin, declared in the ``can.interface`` entry-point
group of the distribution (pyproject.toml).  :func:`register` also adds them to
python-can's ``BACKENDS`` table, so that they open by name where the entry points of
this source tree are not installed; :mod:`hal.bus` calls it on import.  Imports python-can
only (bottom layer of hal).
"""

from __future__ import annotations

import can
import can.interfaces
import can.util

from .loopback import LoopbackBus

__all__ = ["INTERFACES", "LoopbackBus", "register"]

#: Interface name -> (module, class), as in the ``can.interface`` entry points.
INTERFACES = {"loopback": ("hal.interfaces.loopback", "LoopbackBus")}


def register() -> None:
    """Add hal's interfaces to python-can's ``BACKENDS`` (idempotent; installed entries stay).

    python-can reads the entry points once, at import, into ``BACKENDS`` and the frozen
    ``VALID_INTERFACES`` (bound in ``can``, ``can.interfaces`` and ``can.util``); this does
    the same for hal's interfaces.
    """
    missing = {name: target for name, target in INTERFACES.items() if name not in can.interfaces.BACKENDS}
    if not missing and all(name in can.util.VALID_INTERFACES for name in INTERFACES):
        return
    can.interfaces.BACKENDS.update(missing)
    valid = frozenset(sorted(can.interfaces.BACKENDS))
    for module in (can, can.interfaces, can.util):
        module.VALID_INTERFACES = valid
