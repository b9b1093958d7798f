"""Builders that turn a resolved config into a running system and a run folder.

:func:`build_system` creates the components named in ``[components]`` (by their
``type``, see :mod:`hfcosim.scenarios.registry`) and the connections of ``[wiring]``.
:func:`run_scenario` runs it and writes the run folder.  A scenario ``kind`` (module
``hfcosim.scenarios.<kind>``) adds checks, metrics and plots with three functions::

    check(config, system) -> None          # optional: roles and settings, raises ConfigError
    metrics(config, system, result) -> dict
    plots(config, system, result, outdir) -> list of written PNG paths

``check`` runs after the system is built and before t = 0, so a config that the kind
cannot evaluate fails before any simulated time is spent.
"""

import importlib
import time
from dataclasses import dataclass
from pathlib import Path

from ..config import dump_toml
from ..cosim.master import System, parse_connection
from ..cosim.recorder import write_metrics, write_results_csv, write_text_atomic
from ..errors import ConfigError
from .registry import BuildContext, component_class

__all__ = ["build_system", "run_scenario", "RunOutcome", "default_run_dir"]

KINDS = ("generic", "impedance_wall", "ch4", "ch5", "ch3")


@dataclass
class RunOutcome:
    """A finished (or interrupted) run: its folder, metrics and status."""

    outdir: Path
    metrics: dict
    status: str
    error: str
    plots: list


def _kind_module(config):
    kind = config["scenario"]["kind"]
    if kind not in KINDS:
        raise ConfigError(f"unknown scenario kind {kind!r}; kinds: {', '.join(KINDS)}",
                          file=config.get("_file"), key="scenario.kind")
    return importlib.import_module(f"{__name__}.{kind}")


def build_system(config):
    """Components and connections of a resolved config as a checked :class:`System`."""
    context = BuildContext(config.get("_dir", "."), config.get("_file"))
    components = []
    try:
        for name, cfg in config["components"].items():
            cls = component_class(cfg["type"], f"components.{name}", context.file)
            components.append(cls.from_config(name, cfg, context))
        connections = [parse_connection(c, f"wiring.connections[{i}]")
                       for i, c in enumerate(config["wiring"]["connections"])]
        sc = config["scenario"]
        return System(components, connections, sc["start_time"], sc["stop_time"], sc["step"],
                      sc.get("output_interval"), sc.get("record"))
    except BaseException:
        for c in components:
            c.close()
        raise


def default_run_dir(config, root="runs"):
    """``runs/<scenario>-<YYYYmmdd-HHMMSS>``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{config['scenario']['name']}-{stamp}"


def _record_failure(outdir, config, stage, exc):
    """metrics.json of a run that never started: why, and at which stage."""
    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
    write_metrics(outdir / "metrics.json", {
        "scenario": config["scenario"]["name"], "status": status, "partial": True,
        "steps": 0, "failed_stage": stage, "error": str(exc) or type(exc).__name__})


def run_scenario(config, outdir=None, progress=None, plots=True):
    """Run a resolved config and write its run folder.

    Writes ``config.toml`` (the resolved config), ``results.csv``, ``metrics.json``
    and PNG plots into ``outdir``.  metrics.json is first written with
    ``"status": "running"`` so a killed process leaves a marked-partial folder.

    Returns
    -------
    RunOutcome
    """
    kind = _kind_module(config)
    outdir = Path(outdir) if outdir is not None else default_run_dir(config)
    outdir.mkdir(parents=True, exist_ok=True)
    saved = {k: v for k, v in config.items() if not k.startswith("_")}
    write_text_atomic(outdir / "config.toml", dump_toml(saved))
    write_metrics(outdir / "metrics.json", {"scenario": config["scenario"]["name"],
                                            "status": "running", "partial": True})
    try:
        system = build_system(config)
    except BaseException as exc:
        _record_failure(outdir, config, "build", exc)
        raise
    with system:
        try:
            check = getattr(kind, "check", None)
            if check is not None:
                check(config, system)
        except BaseException as exc:
            _record_failure(outdir, config, "check", exc)
            raise
        result = system.run(progress=progress)
        write_results_csv(outdir / "results.csv", result)
        metrics = {
            "scenario": config["scenario"]["name"],
            "status": result.status,
            "partial": result.partial,
            "steps": result.steps,
            "simulated_time_s": result.simulated_time_s,
            "wall_time_s": result.wall_time_s,
            "realtime_factor": result.realtime_factor,
            "us_per_step": 1e6 * result.wall_time_s / max(result.steps, 1),
            **result.metrics,
        }
        if result.error:
            metrics["error"] = result.error
        if len(result.time):
            metrics.update(kind.metrics(config, system, result))
        write_metrics(outdir / "metrics.json", metrics)
        written = kind.plots(config, system, result, outdir) if plots and len(result.time) else []
    return RunOutcome(outdir, metrics, result.status, result.error, written)
