"""Plot helpers shared by the scenario kinds, the design commands and the HIL outputs
(PNG files).  Imports matplotlib only, and only when the first figure is made: ``plt``
stands for ``matplotlib.pyplot`` and loads it on first use, so a command that writes no
plot (``hfcosim run --no-plots``) never imports matplotlib.

The commands draw off screen with the Agg backend; in a process that imported
``matplotlib.pyplot`` before hfcosim's first figure (a notebook, a script that shows
figures) the backend it chose is kept, so inline figures keep working.

Layout: :func:`save` places the axes with fixed margins in inches (:data:`MARGINS_IN`)
instead of ``tight_layout`` (which draws every figure one more time to measure its text).
Long runs: :func:`plot_rows` gives the rows a line plot needs (:data:`PLOT_BUCKETS` M4
buckets, see :func:`hfcosim.cosim.recorder.decimate`) once a run has more than
:data:`DECIMATE_ABOVE` rows, so the lines drawn cover the same envelope.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

__all__ = ["plt", "pyplot", "save", "signals_by_component", "plot_rows", "MARGINS_IN", "PLOT_BUCKETS",
           "DECIMATE_ABOVE"]

if TYPE_CHECKING:
    from pathlib import Path
    from types import ModuleType

    from matplotlib.figure import Figure

    from .cosim.master import RunResult

#: Fixed margins of every saved figure, inches: left, right, bottom, top, the gap between
#: stacked axes and between axes side by side.  Chosen to hold the widest labels the
#: plots draw (a y label and tick labels of up to seven characters at 10 pt on the left
#: of every column of axes, a title on top, the time label at the bottom).
MARGINS_IN: dict[str, float] = {"left": 0.95, "right": 0.2, "bottom": 0.55, "top": 0.4, "hgap": 0.3,
                                "wgap": 0.95}
#: Buckets of the decimation of a long run's lines.  Chosen: over twice the 840 pixel
#: columns of the widest time plot (7 in at 120 dpi), so each pixel column holds whole buckets.
PLOT_BUCKETS: int = 2048
#: Runs with more rows than this are plotted from their decimated rows.  Chosen: twice the
#: longest shipped scenario (pic_exact_slow, 50,001 rows), so every shipped scenario is
#: plotted from every row.
DECIMATE_ABOVE: int = 100_000


def pyplot() -> ModuleType:
    """``matplotlib.pyplot``, imported with the Agg backend unless pyplot is already loaded."""
    if "matplotlib.pyplot" not in sys.modules:
        import matplotlib
        matplotlib.use("Agg")
    import matplotlib.pyplot
    return matplotlib.pyplot


class _LazyPyplot:
    """``matplotlib.pyplot``, imported on first attribute access (:func:`pyplot`)."""

    def __getattr__(self, name: str) -> Any:
        return getattr(pyplot(), name)

    def __repr__(self) -> str:
        return "<matplotlib.pyplot, imported on first use>"


#: ``matplotlib.pyplot``, imported on first use.
plt: Any = _LazyPyplot()


def _fixed_layout(fig):
    """Subplot parameters from :data:`MARGINS_IN` for the figure's size and grid."""
    width, height = fig.get_size_inches()
    m = MARGINS_IN
    grids = [ax.get_subplotspec().get_gridspec() for ax in fig.axes if ax.get_subplotspec() is not None]
    rows = max((g.nrows for g in grids), default=1)
    cols = max((g.ncols for g in grids), default=1)
    inner_h = height - m["bottom"] - m["top"]
    inner_w = width - m["left"] - m["right"]
    axes_h = max(inner_h - (rows - 1) * m["hgap"], 0.1 * inner_h) / rows
    axes_w = max(inner_w - (cols - 1) * m["wgap"], 0.1 * inner_w) / cols
    fig.subplots_adjust(left=m["left"] / width, right=1 - m["right"] / width, bottom=m["bottom"] / height,
                        top=1 - m["top"] / height, hspace=m["hgap"] / axes_h, wspace=m["wgap"] / axes_w)


def save(fig: Figure, path: str | Path) -> str | Path:
    """Save ``fig`` as PNG at 120 dpi with the fixed layout, close it and return the path."""
    _fixed_layout(fig)
    fig.savefig(path, dpi=120)
    pyplot().close(fig)
    return path


def plot_rows(result: RunResult) -> RunResult:
    """``result`` itself, or for a run of more than :data:`DECIMATE_ABOVE` rows its
    decimated rows (``result.decimated(PLOT_BUCKETS)``), for plots over the whole run."""
    if result.rows <= DECIMATE_ABOVE or getattr(result, "decimated_rows", False):
        return result
    return result.decimated(PLOT_BUCKETS)


def signals_by_component(result: RunResult, outdir: Path) -> list[str | Path]:
    """One PNG per component: each recorded output against time."""
    result = plot_rows(result)
    groups = {}
    for name in result.names:
        groups.setdefault(name.split(".")[0], []).append(name)
    time = result.time
    written = []
    for comp, cols in groups.items():
        fig, axes = plt.subplots(len(cols), 1, sharex=True, figsize=(7, 1.6 * len(cols) + 0.6),
                                 squeeze=False)
        for ax, name in zip(axes[:, 0], cols):
            ax.plot(time, result.column(name), lw=1)
            ax.set_ylabel(name.split(".", 1)[1], fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("time (s)")
        axes[0, 0].set_title(comp)
        written.append(save(fig, outdir / f"signals_{comp}.png"))
    return written
