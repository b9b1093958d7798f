"""The ``generic`` scenario kind: no extra metrics, one signal plot per component."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping

from ...plotting import signals_by_component

if TYPE_CHECKING:
    from pathlib import Path

    from ...cosim.master import RunResult, System

__all__ = ["check", "metrics", "plots"]


def check(config: Mapping[str, Any], system: System) -> None:
    """Any components: this kind needs no roles."""


def metrics(config: Mapping[str, Any], system: System, result: RunResult) -> dict[str, Any]:
    """No scenario-specific metrics."""
    return {}


def plots(config: Mapping[str, Any], system: System, result: RunResult, outdir: Path) -> list[str | Path]:
    """Time plots of every recorded output, grouped by component."""
    return signals_by_component(result, outdir)
