"""hfcosim: co-simulation and hardware-in-the-loop rehearsal for human-friendly robots.

The Python API (:mod:`hfcosim.api`) is available from the top level and loaded on first
use, so ``import hfcosim`` stays light::

    import hfcosim
    result = hfcosim.run("configs/impedance_wall.toml")
    result.to_pandas()

Package map and layers: docs/architecture.md.
"""

from .errors import HfcosimError

__version__ = "0.1.0"

_API = ("Scenario", "Result", "load", "run", "read_run", "rehearse", "sweep", "sweep_scenarios")
__all__ = ["HfcosimError", "__version__", *_API]


def __getattr__(name):
    if name in _API:
        from . import api
        return getattr(api, name)
    raise AttributeError(f"module 'hfcosim' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
