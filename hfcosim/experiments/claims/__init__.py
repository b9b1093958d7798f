"""The thesis' claims: one declared table that the report, the tests and the kinds share.

A :class:`Claim` is one statement of the thesis with: the scenario runs it reads, how
its measured value is computed from their metrics (``measure``), the claim's unit and
bound, the verdict this project expects with a one-line reason and the docs section
that derives it, and the figure that plots the claimed quantity with the bound drawn.

Verdicts (:data:`VERDICTS`), decided by :func:`verdict` from a :class:`Measurement`:

``reproduced``
    the statement holds as the thesis states it;
``reproduced under chosen conditions``
    it holds, but only with values the thesis does not give (listed in ``conditions``);
``thesis imprecise``
    the statement as written does not hold, a corrected statement or derived bound does;
``method gap``
    the method does not guarantee what is claimed: a counterexample state is reported;
``not reproduced``
    neither the statement nor a correction holds.

Scenario names are config paths relative to ``configs/`` without ``.toml``; the names
in :data:`VARIANTS` are derived runs (a shipped config with keys overridden), used by
the studies (path dependence of case (2), sensor-noise sweep of chapter 3, link-mass
sensitivity of chapter 5).

The package: :mod:`.model` (verdicts and the claim record), :mod:`.studies` (derived
runs), :mod:`.measures` (measured values and derived bounds), :mod:`.figures` (figures
from several runs), :mod:`.table` (the claims and their evaluation).  Imports numpy and,
for figures only, :mod:`hfcosim.plotting`.
"""

from .model import (
    CHOSEN,
    Claim,
    GAP,
    IMPRECISE,
    Measurement,
    NOT_REPRODUCED,
    REPRODUCED,
    VERDICTS,
    Variant,
    verdict,
)
from .studies import (
    IMPACT_WINDOW_S,
    LINK_MASSES_KG,
    NOISE_FACTORS,
    PATH_DIRECTIONS_DEG,
    PATH_LENGTH_M,
    VARIANTS,
)
from .measures import force_passivity_bound, noise_crossing
from .table import CLAIMS, evaluate, scenarios

__all__ = ["VERDICTS", "REPRODUCED", "CHOSEN", "IMPRECISE", "GAP", "NOT_REPRODUCED",
           "Claim", "Measurement", "Variant", "CLAIMS", "VARIANTS", "verdict", "scenarios",
           "force_passivity_bound", "PATH_DIRECTIONS_DEG", "PATH_LENGTH_M", "NOISE_FACTORS",
           "LINK_MASSES_KG", "IMPACT_WINDOW_S", "evaluate", "noise_crossing"]
