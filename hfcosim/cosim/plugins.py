"""Open registries: a name -> object table that built-ins, installed packages and
configs join without editing the package.

A :class:`Registry` resolves a name in this order:

1. an entry of the table: the package's built-ins (``"module:attribute"`` strings,
   imported on first use) and what :meth:`Registry.register` added;
2. an entry point of the registry's group (``hfcosim.components``, ``hfcosim.kinds``),
   declared by an installed package in its ``pyproject.toml``::

       [project.entry-points."hfcosim.components"]
       admittance = "mylab.controllers:AdmittanceController"

3. an import path written in the config itself: ``"package.module:Attribute"``, or
   ``"package.module"`` for a module (a name with a ``:`` or a ``.`` is an import path;
   built-in names have neither).

Importing a module runs its code: a config that names an import path, or an installed
package that declares an entry point, runs that code in the process that loads the
config (docs/extending.md).  Every failure is a :class:`~hfcosim.errors.ConfigError`
naming the file, the key and what went wrong; the resolved object is checked by the
registry's ``check`` before it is used.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from typing import Any, Callable

from ..errors import ConfigError

__all__ = ["Registry", "Entry", "import_object", "is_import_path"]

_IMPORT_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*(:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*)?$")


@dataclass(frozen=True)
class Entry:
    """One registered name.

    Attributes
    ----------
    name : str
        The name a config uses.
    target : str or object
        ``"module:attribute"`` (imported on first use) or the object itself.
    source : str
        Where it comes from: ``"hfcosim"`` (built in), ``"entry point of <dist>"``,
        ``"register()"`` or ``"import path"``.
    """

    name: str
    target: Any
    source: str

    @property
    def path(self) -> str:
        """The target as ``module:attribute``."""
        if isinstance(self.target, str):
            return self.target
        if hasattr(self.target, "__file__") and not hasattr(self.target, "__qualname__"):
            return self.target.__name__     # a module
        return f"{getattr(self.target, '__module__', '?')}:{getattr(self.target, '__qualname__', '?')}"


def is_import_path(name: str) -> bool:
    """True if ``name`` is written as an import path (it has a ``:`` or a ``.``)."""
    return ":" in name or "." in name


def import_object(path: str, what: str = "object") -> Any:
    """Import ``"package.module:Attribute"`` or ``"package.module"``.

    Raises
    ------
    ValueError
        ``path`` is not written as an import path.
    ImportError
        The module or the attribute is missing (the message says which).
    """
    if not _IMPORT_PATH.match(path):
        raise ValueError(f"{path!r} is not an import path 'package.module:Attribute'")
    module_name, _, attr = path.partition(":")
    try:
        obj = importlib.import_module(module_name)
    except ImportError as exc:
        raise ImportError(f"cannot import module {module_name!r} for {what} {path!r}: {exc}") from exc
    for part in attr.split(".") if attr else ():
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ImportError(f"module {module_name!r} has no attribute {attr!r} ({what} {path!r})") from None
    return obj


class Registry:
    """A name -> object table of one open set (component types, scenario kinds).

    Parameters
    ----------
    what : str
        What an entry is, for messages (``"component type"``).
    builtins : dict of str to str
        The package's own entries, ``name -> "module:attribute"``.
    group : str
        Entry point group that installed packages add to.
    check : callable, optional
        ``check(obj, name)`` raises ``TypeError`` with a reason if ``obj`` cannot serve
        as an entry.
    command : str, optional
        The command that lists the entries, named in "unknown name" messages.
    """

    def __init__(self, what: str, builtins: dict[str, str], group: str,
                 check: Callable[[Any, str], None] | None = None, command: str | None = None) -> None:
        self.what = what
        self.command = command
        self.group = group
        self._check = check
        self._entries: dict[str, Entry] = {n: Entry(n, t, "hfcosim") for n, t in builtins.items()}
        self._loaded: dict[str, Any] = {}
        self._entry_points_read = False

    # -- the table ------------------------------------------------------------------

    def register(self, name: str, target: Any, *, source: str = "register()", replace: bool = False) -> None:
        """Add ``name`` (a ``"module:attribute"`` string or the object itself).

        Raises
        ------
        ValueError
            ``name`` is taken (unless ``replace``) or not an identifier-like name.
        """
        if not isinstance(name, str) or not re.match(r"^[A-Za-z_][\w.:-]*$", name):
            raise ValueError(f"{name!r} is not a valid {self.what} name")
        self._read_entry_points()
        if name in self._entries and not replace:
            raise ValueError(f"{self.what} {name!r} is already registered by {self._entries[name].source}")
        self._entries[name] = Entry(name, target, source)
        self._loaded.pop(name, None)

    def unregister(self, name: str) -> None:
        """Remove a name added by :meth:`register` (built-ins stay)."""
        entry = self._entries.get(name)
        if entry is not None and entry.source != "hfcosim":
            del self._entries[name]
            self._loaded.pop(name, None)

    def _read_entry_points(self) -> None:
        if self._entry_points_read:
            return
        self._entry_points_read = True
        import importlib.metadata   # only when a name is not a built-in or registered: a scan of every package
        for ep in importlib.metadata.entry_points(group=self.group):
            if ep.name in self._entries:
                continue    # a built-in or an explicit registration wins over a plugin
            dist = getattr(ep, "dist", None)
            origin = f"entry point of {dist.name}" if dist is not None else "entry point"
            self._entries[ep.name] = Entry(ep.name, ep.value, origin)

    def entries(self) -> list[Entry]:
        """Every entry of the table (built-ins, registrations, entry points), by name."""
        self._read_entry_points()
        return [self._entries[n] for n in sorted(self._entries)]

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return [e.name for e in self.entries()]

    def __contains__(self, name: object) -> bool:
        self._read_entry_points()
        return name in self._entries

    # -- resolving --------------------------------------------------------------------

    def resolve(self, name: Any, key: str | None = None, file: str | None = None) -> Any:
        """The object for ``name``: a table entry, an entry point, or an import path.

        Raises
        ------
        ConfigError
            Unknown name (the message lists the names), an import that fails, or an
            object that does not pass the registry's check.
        """
        if not isinstance(name, str):
            raise ConfigError(f"{name!r} is not a {self.what} name; {self._listing()}", file=file, key=key)
        if name in self._loaded:
            return self._loaded[name]
        entry = self._entries.get(name)   # a built-in or a registration wins over an entry point
        if entry is None:
            self._read_entry_points()
            entry = self._entries.get(name)
        if entry is None and is_import_path(name):
            entry = Entry(name, name, "import path")
        if entry is None:
            raise ConfigError(f"unknown {self.what} {name!r}; {self._listing()}", file=file, key=key)
        obj = entry.target
        if isinstance(obj, str):
            try:
                obj = import_object(obj, self.what)
            except (ImportError, ValueError) as exc:
                raise ConfigError(f"{exc} (from {entry.source})", file=file, key=key) from None
            except Exception as exc:  # the imported module's own code failed
                raise ConfigError(f"importing {self.what} {name!r} (from {entry.source}) failed: "
                                  f"{type(exc).__name__}: {exc}", file=file, key=key) from exc
        if self._check is not None:
            try:
                self._check(obj, name)
            except TypeError as exc:
                raise ConfigError(f"{self.what} {name!r} (from {entry.source}) {exc}", file=file, key=key) from None
        self._loaded[name] = obj
        return obj

    def source(self, name: str) -> str:
        """Where ``name`` comes from (see :class:`Entry`)."""
        self._read_entry_points()
        entry = self._entries.get(name)
        return entry.source if entry is not None else ("import path" if is_import_path(name) else "unknown")

    def _listing(self) -> str:
        text = f"{self.what}s: {', '.join(self.names())}, or an import path 'package.module:Name'"
        return f"{text} (see `{self.command}`)" if self.command else text
