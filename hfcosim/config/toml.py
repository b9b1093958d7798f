"""Reading and writing config files: TOML in with one-line errors, resolved configs out.

Imports nothing of hfcosim but its errors.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..errors import ConfigError

__all__ = ["read_toml", "parse_toml", "dump_toml", "set_key", "MAX_CONFIG_BYTES", "MAX_NESTING"]

#: Largest config file read, bytes: the shipped configs are below 20 kB.
MAX_CONFIG_BYTES: int = 4 * 1024 * 1024
#: Deepest nesting of arrays and tables: the shipped configs nest at most 5 deep.
MAX_NESTING: int = 32


def parse_toml(text: str, file: str | None = None) -> dict[str, Any]:
    """Parse TOML text; invalid TOML and nesting deeper than :data:`MAX_NESTING` are ConfigErrors."""
    too_deep = ConfigError(f"arrays and tables nest too deep; allowed: at most {MAX_NESTING} levels", file=file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", file=file) from None
    except RecursionError:
        raise too_deep from None
    if _value_depth(data) > MAX_NESTING:
        raise too_deep
    return data


def _value_depth(node: Any, depth: int = 0) -> int:
    if depth > MAX_NESTING or not isinstance(node, (dict, list)):
        return depth
    items = node.values() if isinstance(node, dict) else node
    return max((_value_depth(v, depth + 1) for v in items), default=depth + 1)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; every failure is a ConfigError naming the file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
    """
    file = str(path)
    if len(file) > 4096:
        raise ConfigError("config file name is longer than 4096 characters", file=file[:80] + "...")
    try:
        p = Path(path)
        if not p.is_file():
            if not p.exists():
                raise ConfigError("config file not found", file=file)
            raise ConfigError("not a regular file; allowed: a TOML file", file=file)
        if p.stat().st_size > MAX_CONFIG_BYTES:
            raise ConfigError(f"larger than {MAX_CONFIG_BYTES} bytes; allowed: a TOML config up to that size",
                              file=file)
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"cannot read config file: {exc}", file=file) from None
    return parse_toml(text, file)


def set_key(config: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``config[a][b][c] = value`` for ``dotted = "a.b.c"``, creating tables as needed."""
    keys = dotted.split(".")
    node = config
    for k in keys[:-1]:
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{k!r} is not a table; allowed: a key below tables", key=dotted)
    if isinstance(node.get(keys[-1]), dict) and not isinstance(value, dict):
        raise ConfigError(f"{dotted!r} is a table; allowed: a key that names a value", key=dotted)
    node[keys[-1]] = value


# -- writing ----------------------------------------------------------------------

def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_key(k):
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def dump_toml(data: Mapping[str, Any]) -> str:
    """Serialise a config dict (tables of scalars, arrays and tables) as TOML text."""
    lines = []

    def table(d, prefix):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and not k.startswith("_")}
        subs = {k: v for k, v in d.items() if isinstance(v, dict) and not k.startswith("_")}
        if prefix and (scalars or not subs):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            if isinstance(v, list) and len(v) > 3 and any(isinstance(x, (dict, str)) for x in v):
                lines.append(f"{_toml_key(k)} = [")
                lines.extend(f"    {_toml_value(x)}," for x in v)
                lines.append("]")
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs.items():
            table(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k))

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
