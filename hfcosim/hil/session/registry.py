"""Sessions by name: how the bridge components reach the session of their run.

The runner registers a session under a fresh name and writes only that name into the
rewired scenario config (``session = "<name>"`` of ``hil_in``, ``hil_out``,
``hil_plant``); the bridges look it up when the system is built.  A config stays plain
data (it can be written as TOML), and a bridge built outside a run gets a clear error.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ..errors import HILError

__all__ = ["register_session", "unregister_session", "lookup_session", "registered"]

_SESSIONS: dict[str, Any] = {}
_LOCK = threading.Lock()
_COUNTER = itertools.count(1)


def register_session(session: Any) -> str:
    """Register ``session``; its name (``"<role>-<n>"``, unique in the process)."""
    with _LOCK:
        name = f"{session.role}-{next(_COUNTER)}"
        _SESSIONS[name] = session
    return name


def unregister_session(name: str) -> None:
    """Forget the session ``name`` (idempotent)."""
    with _LOCK:
        _SESSIONS.pop(name, None)


def lookup_session(name: str) -> Any:
    """The session registered as ``name``.

    Raises
    ------
    HILError
        No session of that name is running.
    """
    with _LOCK:
        session = _SESSIONS.get(name)
    if session is None:
        raise HILError(f"no HIL session {name!r} is running (bridge components are created by the HIL "
                       f"runner: hfcosim hil / emulate / control)")
    return session


@contextmanager
def registered(session: Any) -> Iterator[str]:
    """``with registered(session) as name:`` the session is reachable by ``name`` inside."""
    name = register_session(session)
    try:
        yield name
    finally:
        unregister_session(name)
