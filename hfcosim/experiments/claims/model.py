"""Verdict kinds and the claim record: :class:`Claim`, :class:`Measurement`, :class:`Variant`, :func:`verdict`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Mapping

if TYPE_CHECKING:
    from pathlib import Path

__all__ = ["CHOSEN", "Claim", "GAP", "IMPRECISE", "Measurement", "NOT_REPRODUCED", "REPRODUCED", "VERDICTS",
           "Variant", "verdict"]


REPRODUCED = "reproduced"
CHOSEN = "reproduced under chosen conditions"
IMPRECISE = "thesis imprecise"
GAP = "method gap"
NOT_REPRODUCED = "not reproduced"

#: Every verdict and what it means (README, report legend).
VERDICTS = {
    REPRODUCED: "the statement holds as the thesis states it",
    CHOSEN: "it holds with values the thesis does not give; the conditions are listed",
    IMPRECISE: "the statement as written does not hold; the derived bound or corrected "
               "statement given beside it does",
    GAP: "the method does not guarantee what is claimed; a counterexample state is given",
    NOT_REPRODUCED: "neither the statement nor a correction holds",
}


@dataclass(frozen=True)
class Variant:
    """A derived run: a shipped config with keys overridden.

    Attributes
    ----------
    base : str
        Config name (relative to configs/, no suffix).
    overrides : tuple of (str, object)
        Dotted config keys and their values (``components.ctrl.duration``).
    drop : tuple of str
        Components left out, with every connection to or from them.
    plots : bool
        Whether the run writes its PNG plots.
    """

    base: str
    overrides: tuple[tuple[str, Any], ...] = ()
    drop: tuple[str, ...] = ()
    plots: bool = False


@dataclass
class Measurement:
    """What a claim measured.

    Attributes
    ----------
    value : float
        The measured value in the claim's unit.
    holds : bool
        The statement as the thesis states it (with the claim's bound).
    corrected : bool or None
        The corrected statement or derived bound holds (None: there is none).
    counterexample : dict or None
        A state that violates the claimed guarantee (method gaps).
    details : str
        One or two sentences with the other figures (raw, full run, study results).
    numbers : dict
        The other figures as numbers, for claims.json (``{name: {"value", "unit"}}``).
    """

    value: float
    holds: bool
    corrected: bool | None = None
    counterexample: dict[str, Any] | None = None
    details: str = ""
    numbers: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One claim of the thesis (see module doc).

    Attributes
    ----------
    id : str
        Stable identifier, e.g. ``"4.5.1-pic-exact-force"``.
    chapter, section : str
    statement : str
        What the thesis states.
    scenarios : tuple of str
        Runs it reads.
    measure : callable
        ``measure(metrics) -> Measurement`` with ``metrics[scenario] -> dict``.
    unit : str
        Unit of the measured value and the bound.
    bound : str
        The bound or expected value as stated (``"<= 0.2"``, ``"= 1 (within 2 %)"``).
    expected : str
        Expected verdict (one of :data:`VERDICTS`).
    reason : str
        One line: why that verdict.
    docs : str
        ``docs/page.md#anchor`` of the derivation.
    figure : str
        ``scenario/file.png`` (a run's plot) or ``claims/file.png`` (drawn by ``draw``).
    caption : str
        What to look at in the figure.
    conditions : tuple of str
        The chosen values the claim depends on (for ``reproduced under chosen conditions``).
    corrected_statement : str
        The derived bound or corrected statement (thesis imprecise).
    draw : callable or None
        ``draw(runs_dir, metrics, path)`` for a ``claims/`` figure.
    """

    id: str
    chapter: str
    section: str
    statement: str
    scenarios: tuple[str, ...]
    measure: Callable[[Mapping[str, Mapping[str, Any]]], Measurement]
    unit: str
    bound: str
    expected: str
    reason: str
    docs: str
    figure: str
    caption: str
    conditions: tuple[str, ...] = ()
    corrected_statement: str = ""
    draw: Callable[[Path, Mapping[str, Mapping[str, Any]], Path], Any] | None = None


def verdict(claim: Claim, m: Measurement) -> str:
    """The verdict of ``claim`` for measurement ``m`` (see module doc)."""
    if m.holds:
        return CHOSEN if claim.conditions else REPRODUCED
    if m.counterexample is not None:
        return GAP
    if m.corrected:
        return IMPRECISE
    return NOT_REPRODUCED


def _num(metrics, scenario, key):
    value = metrics[scenario].get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise KeyError(f"{scenario}: metric {key!r} missing or not a finite number")
    return float(value)


# -- chosen conditions and study settings ------------------------------------------
