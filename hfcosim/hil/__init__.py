"""Hardware-in-the-loop runs: plant FMUs behind hal device emulators, controllers on hal.

* :func:`run_hil` -- ``hfcosim hil CONFIG --mode lockstep|realtime``: one process, the
  direct scenario rewired through the CAN bus (same components, same results.csv columns);
* :func:`run_emulate` / :func:`run_control` -- ``hfcosim emulate`` / ``hfcosim control``:
  the plant side and the controller side as two processes on socketcan or remote;
* :func:`load_hil_config` -- HIL configs (``configs/hil/*.toml``): the direct scenario, the
  hal system table, which plant signals each device samples or drives, which controller
  ports read device states or command devices, and optional fault injection.

Owns: :mod:`.config` (HIL configs), :mod:`.rewire` (the pure rewiring), :mod:`.runner` (the runs),
:mod:`.bridges` (the components where the master meets the bus), :mod:`.session` (the
host and device sides at run time), :mod:`.canlog`, :mod:`.timing`, :mod:`.errors` (the
one hal -> hfcosim error boundary) and :mod:`.cli` (the ``hil``, ``emulate`` and
``control`` subcommands of ``hfcosim``).  May import hal and the hfcosim packages below it
(config, cosim, experiments, progress); nothing imports it but the CLI and the component
registry.  The in-process bus is hal's ``loopback`` interface (:mod:`hal.interfaces`).

See docs/hil.md.

The names below are loaded on first use, so the ``hfcosim`` command line (which adds the
HIL subcommands from :mod:`.cli`) does not import hal and python-can for other commands.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["run_hil", "run_emulate", "run_control", "load_hil_config", "check_against_system", "HILConfig",
           "HILError", "HILConfigError", "HostStoppedError", "hal_errors"]

_HOME = {"run_hil": "runner", "run_emulate": "runner", "run_control": "runner", "load_hil_config": "config",
         "check_against_system": "config", "HILConfig": "config", "HILError": "errors",
         "HILConfigError": "errors", "HostStoppedError": "errors", "hal_errors": "errors"}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
