"""Exception hierarchy of hfcosim.

Every error the package raises on bad input derives from :class:`HfcosimError`;
the CLI prints such errors as one line and exits with status 2.
"""

from __future__ import annotations

import os

__all__ = [
    "HfcosimError",
    "ConfigError",
    "WiringError",
    "FMUError",
    "FMUBuildError",
    "CompilerNotFoundError",
    "SimulationError",
]


class HfcosimError(Exception):
    """Root of all errors raised by hfcosim on bad input or failed runs."""


class ConfigError(HfcosimError):
    """A configuration file or value is invalid.

    Parameters
    ----------
    message : str
        What is wrong and what is allowed.
    file : str, os.PathLike or None
        Path of the configuration file.
    key : str or None
        Dotted key path inside the file, e.g. ``components.arm.parameters.m1``.
    """

    def __init__(self, message: str, file: str | os.PathLike[str] | None = None, key: str | None = None) -> None:
        self.file = None if file is None else str(file)
        self.key = key
        self.detail = message
        where = ": ".join(p for p in (self.file, key) if p)
        super().__init__(f"{where}: {message}" if where else message)


class WiringError(HfcosimError):
    """The component graph of a scenario is inconsistent (named component and port)."""


class FMUError(HfcosimError):
    """An FMU file is unusable (missing, not a zip, bad model description, failed call)."""


class FMUBuildError(HfcosimError):
    """Compiling an FMU from its sources failed."""


class CompilerNotFoundError(FMUBuildError):
    """No C compiler is available to build the FMUs."""


class SimulationError(HfcosimError):
    """A co-simulation failed while running."""
