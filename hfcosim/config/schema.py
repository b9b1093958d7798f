"""Config schemas: :class:`Field` (one key: type, default, bounds, meaning) and
:func:`validate_table`, the one place where a config table is checked key by key.

Every error is one :class:`~hfcosim.errors.ConfigError` naming the file, the dotted key
and what is allowed.  Imports nothing of hfcosim but its errors.
"""


import math
from dataclasses import dataclass

from ..errors import ConfigError

__all__ = ["Field", "REQUIRED", "validate_table", "SCENARIO_SCHEMA"]


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()

_TYPE_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false",
               "vector": "an array of numbers", "strings": "an array of strings",
               "table": "a table", "list": "an array"}


@dataclass(frozen=True)
class Field:
    """One key of a config table.

    Parameters
    ----------
    kind : type or str
        ``float``, ``int``, ``str``, ``bool``, ``"vector"`` (array of numbers),
        ``"strings"``, ``"table"`` (free-form, checked by the component) or ``"list"``.
    default : object
        Value when the key is absent; :data:`REQUIRED` makes the key mandatory.
    doc : str
        Meaning and unit, shown in error messages.
    gt, ge, le : float, optional
        Bounds (``> gt``, ``>= ge``, ``<= le``) for numbers and every vector element.
    choices : tuple, optional
        Allowed values.
    length : int, optional
        Required vector length.
    """

    kind: object
    default: object = REQUIRED
    doc: str = ""
    gt: float = None
    ge: float = None
    le: float = None
    choices: tuple = None
    length: int = None

    def allowed(self):
        parts = [_TYPE_NAMES.get(self.kind, str(self.kind))]
        if self.length is not None:
            parts.append(f"of length {self.length}")
        if self.gt is not None:
            parts.append(f"> {self.gt}")
        if self.ge is not None:
            parts.append(f">= {self.ge}")
        if self.le is not None:
            parts.append(f"<= {self.le}")
        if self.choices is not None:
            parts.append("one of " + ", ".join(map(repr, self.choices)))
        text = " ".join(parts)
        return f"{text} ({self.doc})" if self.doc else text

    def check(self, value, key, file):
        def fail(what):
            raise ConfigError(f"{what}; allowed: {self.allowed()}", file=file, key=key)

        def number(v):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                fail(f"{v!r} is not a number")
            if not math.isfinite(v):
                fail(f"{v!r} is not finite")
            if self.gt is not None and not v > self.gt:
                fail(f"{v!r} is out of range")
            if self.ge is not None and not v >= self.ge:
                fail(f"{v!r} is out of range")
            if self.le is not None and not v <= self.le:
                fail(f"{v!r} is out of range")
            return float(v)

        kind = self.kind
        if kind is float:
            value = number(value)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                fail(f"{value!r} is not an integer")
            number(value)
        elif kind is bool:
            if not isinstance(value, bool):
                fail(f"{value!r} is not true or false")
        elif kind is str:
            if not isinstance(value, str):
                fail(f"{value!r} is not a string")
        elif kind == "vector":
            if not isinstance(value, list):
                fail(f"{value!r} is not an array")
            value = [number(v) for v in value]
            if self.length is not None and len(value) != self.length:
                fail(f"has {len(value)} elements")
        elif kind == "strings":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                fail(f"{value!r} is not an array of strings")
        elif kind == "table":
            if not isinstance(value, dict):
                fail(f"{value!r} is not a table")
        elif kind == "list":
            if not isinstance(value, list):
                fail(f"{value!r} is not an array")
        if self.choices is not None and value not in self.choices:
            fail(f"{value!r} is not allowed")
        return value


def validate_table(table, schema, path, file=None):
    """Check ``table`` against ``schema`` ({key: Field}) and return it with defaults filled.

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
    if not isinstance(table, dict):
        raise ConfigError("must be a table", file=file, key=path)
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise ConfigError(f"unknown key(s) {', '.join(unknown)}; allowed: "
                          f"{', '.join(sorted(schema))}", file=file,
                          key=f"{path}.{unknown[0]}" if path else unknown[0])
    resolved = {}
    for key, spec in schema.items():
        full = f"{path}.{key}" if path else key
        if key in table:
            resolved[key] = spec.check(table[key], full, file)
        elif spec.default is REQUIRED:
            raise ConfigError(f"missing required key; expected {spec.allowed()}", file=file, key=full)
        elif spec.default is not None:
            resolved[key] = spec.default
    return resolved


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


