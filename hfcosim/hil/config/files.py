"""Reading HIL config files: TOML, ``extends`` (a base config merged below), overrides."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from ...config import read_toml
from ...errors import ConfigError
from ..errors import HILConfigError
from .model import HILConfig
from .parse import parse_hil_config

__all__ = ["read_toml_file", "merge_tables", "resolve_extends", "load_hil_config"]


def read_toml_file(path: str | Path, key: str | None = None,
                   referrer: str | Path | None = None) -> dict[str, Any]:
    """The TOML document of ``path``; a missing file is reported for ``key`` of ``referrer``."""
    try:
        found = Path(path).is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte
        found = False
    if referrer is not None and not found:
        shown = str(path) if len(str(path)) <= 200 else str(path)[:200] + "..."
        raise HILConfigError(f"file {shown} not found", file=referrer, key=key)
    try:
        return read_toml(path)
    except ConfigError as exc:
        raise HILConfigError(exc.detail, file=exc.file, key=exc.key) from exc


def merge_tables(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` merged in, table by table (copies)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_tables(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def resolve_extends(raw: dict[str, Any], path: str | Path, seen: tuple = ()) -> dict[str, Any]:
    """``raw`` merged over the chain of configs it ``extends`` (a cycle is an error)."""
    ext = raw.get("extends")
    if ext is None:
        return raw
    if not isinstance(ext, str):
        raise HILConfigError(f"{ext!r} is not a file name", file=path, key="extends")
    base_path = (Path(path).parent / ext).resolve()
    if base_path in seen:
        raise HILConfigError(f"extends {ext!r} makes a cycle", file=path, key="extends")
    base = resolve_extends(read_toml_file(base_path, "extends", path), base_path, seen + (base_path,))
    # the base's scenario path is relative to the base file
    if isinstance(base.get("scenario"), str) and "scenario" not in raw:
        base["scenario"] = str((base_path.parent / base["scenario"]).resolve())
    return merge_tables(base, {k: v for k, v in raw.items() if k != "extends"})


def load_hil_config(path: str | Path, stop_time: float | None = None,
                    overrides: dict[str, Any] | None = None) -> HILConfig:
    """Load and validate a HIL config file.

    Parameters
    ----------
    path : str or Path
    stop_time : float, optional
        Replaces the scenario's stop time (and ``[hil] stop_time``), s.
    overrides : dict, optional
        Tables merged over the file's (e.g. ``{"hal": {"bus": {"interface": "remote"}}}``).

    Returns
    -------
    HILConfig
    """
    path = Path(path).resolve()
    raw = resolve_extends(read_toml_file(path), path, (path,))
    if overrides:
        raw = merge_tables(raw, overrides)
    return parse_hil_config(raw, file=str(path), base_dir=path.parent, stop_time=stop_time)
