"""Writing a run folder: results.csv, metrics.json, the resolved config.

Every file is written to a temporary name in the same folder and renamed, so a reader
never sees a half-written file; an interrupted run's files say ``"status"`` partial.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Mapping, TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .master import RunResult

__all__ = ["write_text_atomic", "write_results_csv", "write_metrics", "undefined_metrics"]


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    os.replace(tmp, path)


def write_results_csv(path: str | Path, result: RunResult) -> None:
    """results.csv: first column ``time`` (s), then one column per recorded signal."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    table = np.column_stack([result.time, result.data]) if len(result.time) else np.empty((0, 1 + len(result.names)))
    np.savetxt(tmp, table, delimiter=",", header=",".join(["time"] + result.names),
               comments="", fmt="%.10g")
    os.replace(tmp, path)


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else str(value)
    return value


def write_metrics(path: str | Path, metrics: dict[str, Any]) -> None:
    """metrics.json, keys sorted; non-finite numbers are written as strings."""
    write_text_atomic(path, json.dumps(_jsonable(metrics), indent=2, sort_keys=True) + "\n")


def undefined_metrics(metrics: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys of the metrics that are not finite numbers (nested tables included).

    metrics.json writes them as strings (``"nan"``); this list names them, so a reader is
    told rather than left to find them.
    """
    found = []
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            found += undefined_metrics(value, f"{name}.")
        elif isinstance(value, (float, np.floating)) and not math.isfinite(value):
            found.append(name)
    return sorted(found)
