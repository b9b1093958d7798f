"""Config key specs: :class:`Field` (kind, default, bounds, choices, doc) and :func:`validate_table`.

The one way a config table is checked key by key, in hal and in hfcosim
(:mod:`hfcosim.config.schema` is a thin layer over this module).  The caller passes
an *error factory* ``error(message, key=..., allowed=...) -> Exception`` so that each
side raises its own exception type (:class:`hal.errors.HalConfigError` here,
``hfcosim.errors.ConfigError`` there) with the same facts: what was wrong, the dotted
key and what is allowed.  Imports nothing of hal but its errors (bottom layer).

Examples
--------
>>> schema = {"rate_hz": Field(float, 1000.0, gt=0.0, doc="SYNC rate, Hz")}
>>> validate_table({}, schema, "system")
{'rate_hz': 1000.0}
>>> validate_table({"rate_hz": -1}, schema, "system")
Traceback (most recent call last):
...
hal.errors.HalConfigError: -1 is out of range (config key 'system.rate_hz'); allowed: a number > 0.0 (...)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from .errors import HalConfigError

__all__ = ["Field", "REQUIRED", "ErrorFactory", "hal_error_factory", "validate_table"]

#: ``error(message, key=dotted_key, allowed=text) -> Exception``
ErrorFactory = Callable[..., Exception]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Default of a key that must be given.
REQUIRED: Any = _Required()

_TYPE_NAMES: dict[Any, str] = {float: "a number", int: "an integer", str: "a string", bool: "true or false",
                               "vector": "an array of numbers", "strings": "an array of strings",
                               "table": "a table", "list": "an array", "pair": "[lower, upper]"}


def hal_error_factory(device: str | None = None) -> ErrorFactory:
    """An error factory raising :class:`HalConfigError` (with ``device`` if given)."""
    def error(message: str, *, key: str | None = None, allowed: Any = None) -> Exception:
        return HalConfigError(message, key=key, device=device, allowed=allowed)
    return error


@dataclass(frozen=True)
class Field:
    """One key of a config table.

    Parameters
    ----------
    kind : type or str
        ``float``, ``int``, ``str``, ``bool``, ``"vector"`` (array of numbers),
        ``"pair"`` (``[lower, upper]`` numbers with lower < upper), ``"strings"``,
        ``"table"`` (free-form, checked by its owner) or ``"list"``.
    default : object
        Value when the key is absent; :data:`REQUIRED` makes the key mandatory; None
        leaves it out of the result.
    doc : str
        Meaning and unit, shown in error messages.
    gt, ge, le : float, optional
        Bounds (``> gt``, ``>= ge``, ``<= le``) for numbers and every vector element.
    choices : tuple, optional
        Allowed values.
    length : int, optional
        Required vector length.
    """

    kind: Any
    default: Any = REQUIRED
    doc: str = ""
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    choices: tuple | None = None
    length: int | None = None

    def allowed(self) -> str:
        """What the key accepts, in words (with :attr:`doc`)."""
        parts = [_TYPE_NAMES.get(self.kind, str(self.kind))]
        if self.length is not None:
            parts.append(f"of length {self.length}")
        if self.gt is not None:
            parts.append(f"> {self.gt}")
        if self.ge is not None and self.le is not None:
            parts.append(f"{self.ge}..{self.le}")
        elif self.ge is not None:
            parts.append(f">= {self.ge}")
        elif self.le is not None:
            parts.append(f"<= {self.le}")
        if self.choices is not None:
            parts.append("one of " + ", ".join(map(repr, self.choices)))
        text = " ".join(parts)
        return f"{text} ({self.doc})" if self.doc else text

    def _number(self, v: Any, fail: Callable[[str], None]) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(f"{v!r} is not a number")
        if not math.isfinite(v):
            fail(f"{v!r} is not finite")
        if ((self.gt is not None and not v > self.gt) or (self.ge is not None and not v >= self.ge)
                or (self.le is not None and not v <= self.le)):
            fail(f"{v!r} is out of range")
        return float(v)

    def check(self, value: Any, key: str, error: ErrorFactory | None = None) -> Any:
        """``value`` checked (numbers as float, vectors as lists, pairs as tuples).

        Raises
        ------
        Exception
            ``error(message, key=key, allowed=self.allowed())`` (default :class:`HalConfigError`).
        """
        make = error or hal_error_factory()

        def fail(what: str) -> None:
            raise make(what, key=key, allowed=self.allowed())

        kind = self.kind
        if kind is float:
            value = self._number(value, fail)
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                fail(f"{value!r} is not an integer")
            self._number(value, fail)
        elif kind is bool and not isinstance(value, bool):
            fail(f"{value!r} is not true or false")
        elif kind is str and not isinstance(value, str):
            fail(f"{value!r} is not a string")
        elif kind == "vector":
            if not isinstance(value, (list, tuple)):
                fail(f"{value!r} is not an array")
            value = [self._number(v, fail) for v in value]
            if self.length is not None and len(value) != self.length:
                fail(f"has {len(value)} elements")
        elif kind == "pair":
            value = self._pair(value, fail)
        elif kind == "strings" and (not isinstance(value, list)
                                    or not all(isinstance(v, str) for v in value)):
            fail(f"{value!r} is not an array of strings")
        elif kind == "table" and not isinstance(value, dict):
            fail(f"{value!r} is not a table")
        elif kind == "list" and not isinstance(value, list):
            fail(f"{value!r} is not an array")
        if self.choices is not None and value not in self.choices:
            fail(f"{value!r} is not allowed")
        return value

    def _pair(self, value: Any, fail: Callable[[str], None]) -> tuple[float, float]:
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            fail(f"{value!r} is not a pair")
        lo, hi = (self._number(v, fail) for v in value)
        if not lo < hi:
            fail(f"lower limit {lo} is not below upper limit {hi}")
        return lo, hi


def validate_table(table: Any, schema: Mapping[str, Field], path: str = "",
                   error: ErrorFactory | None = None, *, what: str | None = None) -> dict[str, Any]:
    """Check ``table`` against ``schema`` ({key: Field}) and return it with defaults filled.

    Parameters
    ----------
    table : mapping
        The table as written (e.g. parsed TOML).
    schema : mapping of str to Field
    path : str
        Dotted key of the table, for messages.
    error : callable, optional
        Error factory (default: :func:`hal_error_factory`).
    what : str, optional
        What the table configures (``"a motor_driver"``), for the unknown-key message.

    Raises
    ------
    Exception
        From ``error``: not a table, an unknown key, a missing required key, a bad value.
    """
    make = error or hal_error_factory()
    if not isinstance(table, Mapping):
        raise make("must be a table", key=path or None, allowed="a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise make(f"unknown keys {unknown}" + (f" for {what}" if what else ""),
                   key=f"{path}.{unknown[0]}" if path else unknown[0], allowed=", ".join(sorted(schema)))
    resolved: dict[str, Any] = {}
    for key, spec in schema.items():
        full = f"{path}.{key}" if path else key
        if key in table:
            resolved[key] = spec.check(table[key], full, make)
        elif spec.default is REQUIRED:
            raise make("missing required key", key=full, allowed=spec.allowed())
        elif spec.default is not None:
            resolved[key] = spec.default
    return resolved
