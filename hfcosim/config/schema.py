"""Config schemas: :class:`Field` (one key: type, default, bounds, meaning) and
:func:`validate_table`, the one place where a config table is checked key by key.

The key specs are :mod:`hal.schema`'s (one schema for hal's device tables and hfcosim's
config tables); here they raise :class:`~hfcosim.errors.ConfigError` naming the file, the
dotted key and what is allowed.  Imports nothing of hfcosim but its errors (and hal.schema,
which is below every hfcosim package).
"""


from typing import Any, Callable, Mapping

from hal.schema import REQUIRED, Field
from hal.schema import validate_table as _validate_table

from ..errors import ConfigError

import re

__all__ = ["Field", "REQUIRED", "validate_table", "config_error_factory", "SCENARIO_SCHEMA", "check_name",
           "MAX_NAME_LENGTH"]

#: Longest scenario, sweep, HIL run or component name: it becomes a folder or file name, and a
#: run folder name adds a 16-character time stamp within the 255 bytes a file name may have.
MAX_NAME_LENGTH = 100
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*\Z")


def check_name(name: Any, file: str | None = None, key: str | None = None) -> str:
    """``name`` if it is a safe folder name (letters, digits, ``_ . -``, not starting with a dot,
    at most :data:`MAX_NAME_LENGTH` characters), else a ConfigError naming ``file`` and ``key``.

    Such a name cannot leave the output folder (no ``/``, no ``..``).
    """
    if not isinstance(name, str) or not _NAME.match(name) or len(name) > MAX_NAME_LENGTH:
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise ConfigError(f"{shown} is not a usable name; allowed: 1 to {MAX_NAME_LENGTH} letters, digits, "
                          f"'_', '.' or '-', not starting with '.'", file=file, key=key)
    return name


def config_error_factory(file: str | None = None) -> Callable[..., ConfigError]:
    """An error factory for :mod:`hal.schema` raising :class:`~hfcosim.errors.ConfigError`.

    The message is ``"<what>; allowed: <allowed>"``, the key the dotted key of the value.
    """
    def error(message, *, key=None, allowed=None):
        text = f"{message}; allowed: {allowed}" if allowed is not None else message
        return ConfigError(text, file=file, key=key)
    return error


def validate_table(table: Mapping[str, Any], schema: Mapping[str, Field], path: str,
                   file: str | None = None) -> dict[str, Any]:
    """Check ``table`` against ``schema`` ({key: Field}) and return it with defaults filled.

    :func:`hal.schema.validate_table` with errors as :class:`~hfcosim.errors.ConfigError`.

    Parameters
    ----------
    table : dict
        The parsed TOML table.
    schema : dict of str to Field
    path : str
        Dotted key path of the table, for messages.
    file : str, optional
        Config file, for messages.
    """
    return _validate_table(table, schema, path, config_error_factory(file))


SCENARIO_SCHEMA = {
    "name": Field(str, doc="scenario name, used for the run folder"),
    "kind": Field(str, "generic", doc="scenario module that adds metrics and plots"),
    "description": Field(str, ""),
    "start_time": Field(float, 0.0, doc="s"),
    "stop_time": Field(float, doc="s, > start_time"),
    "step": Field(float, gt=0.0, doc="communication step h, s"),
    "output_interval": Field(float, None, gt=0.0, doc="recording interval, s, a multiple of step"),
    "record": Field("strings", None, doc="signals to record: 'component.port' or 'component.*'"),
    "chosen": Field("strings", [], doc="config keys (or key prefixes) whose values the thesis "
                                       "text does not give and this project chose"),
    "algorithm": Field(str, None, choices=("gauss_seidel", "jacobi"),
                       doc="master algorithm (default gauss_seidel)"),
}


