"""Signals and run folders: SIGTERM and SIGHUP as Ctrl-C, writes an interrupt cannot cut, folder locks.

:func:`termination_as_interrupt` makes SIGTERM and SIGHUP raise :class:`Terminated` (a
``KeyboardInterrupt``), so a killed run takes the same path as Ctrl-C: the loop stops,
the data so far is written marked partial, FMU instances are freed and their unzipped
copies removed.  :func:`deferred_interrupts` holds SIGINT, SIGTERM and SIGHUP back while
a results file is written and raises afterwards, so an interrupt never leaves half a run
folder.  :class:`RunLock` keeps a second process out of a run folder in use.  Signal
handlers can only be set in the main thread; elsewhere (a Dask worker thread) these are
no-ops.  Imports nothing of hfcosim but its errors.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from pathlib import Path
from typing import Any, Iterator

from ..errors import ConfigError

__all__ = ["Terminated", "termination_as_interrupt", "deferred_interrupts", "interrupt_for", "RunLock", "LOCK_NAME"]

#: File that marks a run folder in use; it holds the owner's process id.
LOCK_NAME = ".hfcosim.lock"

_TERMINATING = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


class Terminated(KeyboardInterrupt):
    """The process received SIGTERM or SIGHUP; handled like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"terminated by {signal.Signals(signum).name}")


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def termination_as_interrupt() -> Iterator[None]:
    """Inside the block, SIGTERM and SIGHUP raise :class:`Terminated`; the old handlers return after."""
    if not _main_thread():
        yield
        return
    old = {s: signal.signal(s, _raise_terminated) for s in _TERMINATING}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred_interrupts(reraise: bool = True) -> Iterator[list[int]]:
    """Hold SIGINT, SIGTERM and SIGHUP back during the block.

    Yields the list of the signal numbers caught; after the block the first one is raised
    (``KeyboardInterrupt`` or :class:`Terminated`) unless ``reraise`` is false, in which
    case the caller reads the list and raises :func:`interrupt_for` itself.
    """
    caught: list[int] = []
    if not _main_thread():
        yield caught
        return

    def hold(signum: int, frame: Any) -> None:
        caught.append(signum)

    signals = (signal.SIGINT, *_TERMINATING)
    old = {s: signal.signal(s, hold) for s in signals}
    try:
        yield caught
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if caught and reraise:
        raise interrupt_for(caught[0])


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """The exception a caught signal stands for: KeyboardInterrupt (SIGINT) or :class:`Terminated`."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _alive(pid: int) -> bool:
    """True if process ``pid`` exists and has not ended (a zombie, not yet reaped, has ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # Linux: a killed process stays a zombie until its parent reaps it
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


class RunLock:
    """An exclusive lock on a run folder (a file created with ``O_EXCL`` holding the process id).

    A lock left by a process that no longer exists is taken over; one held by a live
    process is a :class:`~hfcosim.errors.ConfigError` naming the folder and the process.
    Use as a context manager; :meth:`release` is idempotent.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._held = False

    def acquire(self) -> RunLock:
        """Take the lock or raise ConfigError."""
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    pid = int(self.path.read_text().strip() or 0)
                except (OSError, ValueError):
                    pid = 0
                if pid and pid != os.getpid() and _alive(pid):
                    raise ConfigError(f"run folder {self.folder} is in use by process {pid}; allowed: a folder "
                                      f"no other run is writing (another -o)", key="--output") from None
                with contextlib.suppress(FileNotFoundError):
                    self.path.unlink()  # stale: its process has ended
                continue
            with os.fdopen(fd, "w") as f:
                f.write(f"{os.getpid()}\n")
            self._held = True
            return self
        raise ConfigError(f"cannot lock run folder {self.folder}", key="--output")

    def release(self) -> None:
        """Remove the lock file if this object holds it."""
        if self._held:
            self._held = False
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
