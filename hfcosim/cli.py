"""The ``hfcosim`` command line.

Exit status: 0 success; 1 a run failed or a check did not pass; 2 bad input (config,
FMU, arguments: one line on stderr, no traceback); 130 interrupted by Ctrl-C.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from typing import Any, Sequence

from . import __version__
from .errors import HfcosimError
from .progress import Progress

__all__ = ["main"]


def _cmd_run(args):
    from .cosim.builder import load_config
    from .experiments.run import run_scenario

    if args.config.endswith((".ssp", ".ssd")):
        from .fmu.ssp import load_ssp
        config = load_ssp(args.config, step=args.step, stop_time=args.stop_time, algorithm=args.algorithm)
        for note in config.get("_ssp_notes", []):
            print(f"note: {note}", file=sys.stderr)
    else:
        if args.step is not None or args.stop_time is not None or args.algorithm is not None:
            raise HfcosimError("--step, --stop-time and --algorithm are for SSP systems; a config "
                               "sets them in [scenario]")
        config = load_config(args.config)
    progress = None if args.quiet else Progress(config["scenario"]["name"])
    outcome = run_scenario(config, args.output, progress=progress, plots=not args.no_plots, parquet=args.parquet)
    if progress:
        progress.done()
    m = outcome.metrics
    print(f"run folder: {outcome.outdir}")
    print(f"status: {outcome.status}  steps: {m.get('steps')}  "
          f"realtime factor: {m.get('realtime_factor', float('nan')):.1f}x  "
          f"({m.get('us_per_step', float('nan')):.1f} us/step)")
    for key in sorted(m):
        if key.endswith(("_N", "_m", "_J")) or key in ("passive",):
            print(f"  {key} = {m[key]}")
    if outcome.status == "interrupted":
        print("interrupted: results so far are in the run folder, marked partial", file=sys.stderr)
        return 130
    if outcome.status == "failed":
        print(f"hfcosim: run failed: {outcome.error}", file=sys.stderr)
        return 1
    return 0


def _cmd_fmus(args):
    from .fmu import build as fmubuild

    if args.fmus_command == "list":
        for name in fmubuild.list_models():
            print(name)
        return 0
    if args.fmus_command == "build":
        paths = fmubuild.build(args.name, force=args.force,
                               progress=lambda msg: print(msg, file=sys.stderr), fmi_version=args.fmi)
        for name, path in paths.items():
            print(f"{name}: {path}")
        return 0
    problems = fmubuild.validate(args.name, rebuild=not args.no_rebuild, fmi_version=args.fmi)
    bad = 0
    for name, found in problems.items():
        if found:
            bad += 1
            print(f"{name}: {len(found)} problem(s)")
            for p in found:
                print(f"  - {p}")
        else:
            print(f"{name}: valid")
    return 1 if bad else 0


def _cmd_export(args):
    from .cosim.builder import load_config
    from .fmu.ssp import export_ssp

    notes = export_ssp(load_config(args.config), args.output)
    for note in notes:
        print(f"note: {note}")
    print(f"wrote {args.output}")
    return 0


def _cmd_sweep(args):
    from .experiments.sweep import run_sweep

    tls = {"ca_file": args.tls_ca_file, "cert": args.tls_cert, "key": args.tls_key}
    summary = run_sweep(args.sweep, args.output, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, tls={k: v for k, v in tls.items() if v})
    print(f"sweep folder: {summary['outdir']}")
    print(f"points: {summary['points']}  run: {summary['run']}  resumed: {summary['skipped']}  "
          f"failed: {summary['failed']}  wall time: {summary['wall_time_s']:.1f} s")
    for row in summary["rows"]:
        if row["status"] != "complete":
            print(f"  point {row['id']}: {row['status']}: {row['error']}", file=sys.stderr)
    return 1 if summary["failed"] else 0


def _cmd_reproduce(args):
    from .experiments.reproduce import exit_status, reproduce

    summary = reproduce(args.output, jobs=args.jobs, configs=args.configs)
    for r in summary["claims"]:
        if not r["as_expected"]:
            print(f"differs: {r['id']}: verdict {r['verdict']!r}, expected {r['expected']!r}: "
                  f"{r['details']}", file=sys.stderr)
        elif args.strict and r["verdict"] not in ("reproduced",
                                                  "reproduced under chosen conditions"):
            print(f"strict: {r['id']}: {r['verdict']}", file=sys.stderr)
    print(f"report: {summary['report'][1]}")
    return exit_status(summary, strict=args.strict)


def _ports_section(doc):
    """The lines of a numpydoc ``Ports`` section (or ``Inputs``/``Outputs``)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out, inside = [], False
    for i, line in enumerate(lines):
        underline = i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}
        if underline and line.strip():
            inside = line.strip() in ("Ports", "Inputs", "Outputs")
            continue
        if inside and not (line.strip() and set(line.strip()) == {"-"}):
            out.append(line)
    return [line for line in out if line.strip()]


def _cmd_components(args):
    from .cosim.registry import COMPONENTS

    for entry in COMPONENTS.entries():
        cls = COMPONENTS.resolve(entry.name)
        print(f"{entry.name}  ({entry.path}; {entry.source})")
        for line in _ports_section(cls.__doc__) or ["(ports: see its documentation)"]:
            print(f"    {line.rstrip()}")
    return 0


def _cmd_kinds(args):
    from .experiments.run import KIND_REGISTRY

    for entry in KIND_REGISTRY.entries():
        kind = KIND_REGISTRY.resolve(entry.name)
        summary = (inspect.getdoc(kind) or "").split("\n\n")[0].replace("\n", " ")
        print(f"{entry.name}  ({entry.path}; {entry.source})")
        if summary:
            print(f"    {summary}")
    return 0


def _parser():
    parser = argparse.ArgumentParser(
        prog="hfcosim",
        description="Co-simulation and hardware-in-the-loop rehearsal for human-friendly robots.")
    parser.add_argument("--version", action="version", version=f"hfcosim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    run = sub.add_parser("run", help="run a scenario config and write its run folder",
                         description="Run a scenario TOML file. Writes results.csv (streamed to disk "
                                     "while the run goes), metrics.json, PNG plots and the resolved "
                                     "config.toml into OUTDIR.")
    run.add_argument("config", help="scenario TOML file, e.g. configs/impedance_wall.toml, or an SSP "
                                    "system (.ssp archive or .ssd file)")
    run.add_argument("-o", "--output", metavar="OUTDIR",
                     help="run folder (default: runs/<scenario>-<timestamp>/)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    run.add_argument("--parquet", action="store_true",
                     help="also write results.parquet (the same rows in full float64 precision)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    run.add_argument("--step", type=float, metavar="H",
                     help="SSP: communication step, s (default: the archive's)")
    run.add_argument("--stop-time", type=float, metavar="T",
                     help="SSP: stop time, s (default: the DefaultExperiment's)")
    run.add_argument("--algorithm", choices=("gauss_seidel", "jacobi"),
                     help="SSP: master algorithm (default: the archive's, else gauss_seidel)")
    run.set_defaults(func=_cmd_run)

    export = sub.add_parser("export", help="write a scenario in another format",
                            description="Export a scenario for other tools.")
    esub = export.add_subparsers(dest="export_command", metavar="FORMAT", required=True)
    ssp = esub.add_parser("ssp", help="the FMU part of a scenario as an SSP 1.0 archive",
                          description="Write the FMUs of CONFIG, their parameters and connections as "
                                      "an SSP archive; the ports wired to Python components become "
                                      "system connectors (listed as notes).")
    ssp.add_argument("config", help="scenario TOML file")
    ssp.add_argument("-o", "--output", required=True, metavar="FILE.ssp", help="archive to write")
    export.set_defaults(func=_cmd_export)

    rep = sub.add_parser("reproduce", help="run every thesis scenario and write the report",
                         description="Run every scenario the thesis' claims need and write "
                                     "report.md, a self-contained report.html and claims.json "
                                     "(per claim: measured value, bound, verdict, expected "
                                     "verdict, figure). Exits 0 when every verdict equals its "
                                     "expectation, 1 when one differs; the report is written "
                                     "in any case.")
    rep.add_argument("-o", "--output", metavar="OUTDIR", default="runs/reproduce",
                     help="report folder (default: runs/reproduce/)")
    rep.add_argument("--jobs", type=int, metavar="N", help="parallel runs (default: CPUs)")
    rep.add_argument("--configs", metavar="DIR",
                     help="scenario config folder (default: the configs shipped with hfcosim)")
    rep.add_argument("--strict", action="store_true",
                     help="exit 1 unless every claim is reproduced (plainly or under chosen "
                          "conditions)")
    rep.set_defaults(func=_cmd_reproduce)

    sweep = sub.add_parser("sweep", help="run a parameter sweep on Dask",
                           description="Run every point of a sweep file as an ordinary run on "
                                       "Dask; gather results.csv and results.parquet with "
                                       "summary plots. Rerunning resumes finished points.")
    sweep.add_argument("sweep", help="sweep TOML file, e.g. configs/sweeps/wall_stiffness.toml")
    sweep.add_argument("-o", "--output", metavar="OUTDIR",
                       help="sweep folder (default: runs/sweeps/<name>/)")
    sweep.add_argument("--workers", type=int, metavar="N",
                       help="workers of the local Dask cluster (default: number of CPUs)")
    sweep.add_argument("--scheduler", metavar="tls://HOST:PORT",
                       help="use an existing Dask scheduler instead of a local cluster (tls:// with the "
                            "--tls-* files; tcp:// is unencrypted and unauthenticated)")
    sweep.add_argument("--tls-ca-file", metavar="PEM", help="CA of the scheduler's and workers' certificates")
    sweep.add_argument("--tls-cert", metavar="PEM", help="this client's certificate")
    sweep.add_argument("--tls-key", metavar="PEM", help="this client's private key")
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=_cmd_sweep)

    from .design.cli import add_parser as add_design_parser
    add_design_parser(sub, scenario_of_hil=_scenario_of_hil)
    from .hil.cli import add_parsers as add_hil_parsers
    add_hil_parsers(sub)

    fmus = sub.add_parser("fmus", help="list, build and validate the FMUs",
                          description="Manage the FMUs built from the fmus/ sources.")
    fsub = fmus.add_subparsers(dest="fmus_command", metavar="ACTION", required=True)
    fsub.add_parser("list", help="names of the models", description="Print the model names.")
    b = fsub.add_parser("build", help="compile models into .fmu files (cached by source hash)",
                        description="Compile one model (or all) into .fmu files in the cache.")
    b.add_argument("name", nargs="?", help="model name (default: all)")
    b.add_argument("--force", action="store_true", help="rebuild even if the cache is current")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the build (default 2)")
    v = fsub.add_parser("validate", help="check the built FMUs with fmpy's validator",
                        description="Build if needed, validate with fmpy.validation and check "
                                    "that fmpy.build (CMake) rebuilds each FMU from the sources "
                                    "it ships with the same results.")
    v.add_argument("name", nargs="?", help="model name (default: all)")
    v.add_argument("--no-rebuild", action="store_true",
                   help="skip the rebuild from the shipped sources")
    v.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the builds (default 2)")
    fmus.set_defaults(func=_cmd_fmus)

    comps = sub.add_parser("components", help="list the component types a config can name",
                           description="List every component type (built in, from an installed "
                                       "package's entry point, or registered) with where it "
                                       "comes from and its ports.")
    csub = comps.add_subparsers(dest="components_command", metavar="ACTION", required=True)
    csub.add_parser("list", help="every component type with its source and ports",
                    description="Print each component type, its class, where it comes from and "
                                "the Ports section of its documentation.")
    comps.set_defaults(func=_cmd_components)
    kinds = sub.add_parser("kinds", help="list the scenario kinds a config can name",
                           description="List every scenario kind with where it comes from.")
    ksub = kinds.add_subparsers(dest="kinds_command", metavar="ACTION", required=True)
    ksub.add_parser("list", help="every scenario kind with its source",
                    description="Print each scenario kind, its module and where it comes from.")
    kinds.set_defaults(func=_cmd_kinds)
    return parser


def _scenario_of_hil(path: str) -> dict[str, Any]:
    """The resolved scenario of a HIL config, with its ``[scenario_parameters]``."""
    from .hil.config import load_hil_config
    return load_hil_config(path).scenario


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hfcosim`` command; returns the exit status."""
    try:
        from .cosim.interrupts import termination_as_interrupt

        with termination_as_interrupt():  # SIGTERM and SIGHUP stop a run like Ctrl-C
            args = _parser().parse_args(argv)  # inside: Ctrl-C while importing is no traceback
            return args.func(args)
    except HfcosimError as exc:
        print(f"hfcosim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hfcosim: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and closed early
        sys.stderr.close()
        return 1


if __name__ == "__main__":
    sys.exit(main())
