"""The ``hfcosim design`` command: control-design reports from a scenario config.

``hfcosim design bode CONFIG [-o OUTDIR]`` writes Bode plots (PNG) and CSV tables of
the PRIC disturbance observer, its closed disturbance path and the desired admittance,
continuous and discretised, and prints margins and bandwidths
(:mod:`hfcosim.design.bode`).  CONFIG may also be a HIL config (``configs/hil/*.toml``):
the design is then that of its scenario with its ``[scenario_parameters]`` (the
measurement path of the rehearsal); the main CLI passes the HIL loader in, since this
layer does not import :mod:`hfcosim.hil`.

The main CLI adds the command with :func:`add_parser`; ``python -m hfcosim.design.cli``
runs it stand-alone.  Exit status as for ``hfcosim``: 0 success, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import HfcosimError
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["add_parser", "main"]


def _is_hil_config(path: str) -> bool:
    import tomllib
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return False                 # load_config reports the file's problem
    return "hil" in raw or "extends" in raw


def _cmd_bode(args):
    from ..cosim.builder import load_config
    from .bode import bode_report

    scenario_of_hil = getattr(args, "scenario_of_hil", None)
    if scenario_of_hil is not None and _is_hil_config(args.config):
        config = scenario_of_hil(args.config)
    else:
        config = load_config(args.config)
    outdir = args.output or f"runs/design-{config['scenario']['name']}"
    written = bode_report(config, outdir)
    print(f"wrote {len(written)} files to {outdir}")
    return 0


def _cmd_design(args):
    return args.design_func(args)


def add_parser(subparsers: argparse._SubParsersAction,
               scenario_of_hil: Callable[[str], dict[str, Any]] | None = None) -> argparse.ArgumentParser:
    """Add ``design`` (with the ``bode`` action) to the ``hfcosim`` sub-command parsers.

    ``scenario_of_hil(path)`` returns the resolved scenario of a HIL config (with its
    ``[scenario_parameters]``); without it CONFIG must be a scenario config.
    """
    design = subparsers.add_parser("design", help="control design: Bode plots, margins",
                                   description="Control-design reports computed with "
                                               "python-control from a scenario config.")
    dsub = design.add_subparsers(dest="design_command", metavar="ACTION", required=True)
    bode = dsub.add_parser("bode", help="Bode plots, margins and bandwidths of the PRIC observer",
                           description="Write PNG Bode plots (magnitude and phase) of Q(s), of "
                                       "the closed disturbance path 1/(T s^2 + b s + 1) and of "
                                       "the desired admittance 1/(Md s^2 + Dd s + Kd), "
                                       "continuous and discretised at the scenario step, and "
                                       "CSV tables; print margins and bandwidths.")
    bode.add_argument("config", help="scenario TOML with a 'pric' controller, e.g. "
                                     "configs/ch4/case4_pric_errors.toml, or a HIL config "
                                     "(its scenario with its scenario_parameters)")
    bode.add_argument("-o", "--output", metavar="OUTDIR",
                      help="output folder (default: runs/design-<scenario>)")
    bode.set_defaults(design_func=_cmd_bode, scenario_of_hil=scenario_of_hil)
    design.set_defaults(func=_cmd_design)
    return design


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point (``python -m hfcosim.design.cli bode CONFIG``)."""
    parser = argparse.ArgumentParser(prog="hfcosim")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_parser(sub)
    args = parser.parse_args(["design", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except HfcosimError as exc:
        print(f"hfcosim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
