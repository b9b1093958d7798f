"""Plot helpers shared by the scenario kinds, the design commands and the HIL outputs
(PNG files).  Imports matplotlib only.

The commands draw off screen with the Agg backend; in a process that imported
``matplotlib.pyplot`` before hfcosim (a notebook, a script that shows figures) the
backend it chose is kept, so inline figures keep working.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["plt", "save", "signals_by_component"]

if TYPE_CHECKING:
    from pathlib import Path

    from matplotlib.figure import Figure

    from .cosim.master import RunResult


def save(fig: Figure, path: str | Path) -> str | Path:
    """Save ``fig`` as PNG at 120 dpi, close it and return the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def signals_by_component(result: RunResult, outdir: Path) -> list[str | Path]:
    """One PNG per component: each recorded output against time."""
    groups = {}
    for i, name in enumerate(result.names):
        groups.setdefault(name.split(".")[0], []).append((name, i))
    written = []
    for comp, cols in groups.items():
        fig, axes = plt.subplots(len(cols), 1, sharex=True, figsize=(7, 1.6 * len(cols) + 0.6),
                                 squeeze=False)
        for ax, (name, i) in zip(axes[:, 0], cols):
            ax.plot(result.time, result.data[:, i], lw=1)
            ax.set_ylabel(name.split(".", 1)[1], fontsize=8)
            ax.grid(alpha=0.3)
        axes[-1, 0].set_xlabel("time (s)")
        axes[0, 0].set_title(comp)
        written.append(save(fig, outdir / f"signals_{comp}.png"))
    return written
