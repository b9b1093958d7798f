"""The ``generic`` scenario kind: no extra metrics, one signal plot per component."""

from ...plotting import signals_by_component

__all__ = ["check", "metrics", "plots"]


def check(config, system):
    """Any components: this kind needs no roles."""


def metrics(config, system, result):
    """No scenario-specific metrics."""
    return {}


def plots(config, system, result, outdir):
    """Time plots of every recorded output, grouped by component."""
    return signals_by_component(result, outdir)
