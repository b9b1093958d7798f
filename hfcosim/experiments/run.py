"""One scenario run and its run folder; the scenario-kind interface.

:func:`run_scenario` builds the system (:func:`hfcosim.cosim.builder.build_system`),
lets the scenario's kind check it, runs it and writes the run folder.  A scenario
``kind`` is a module ``hfcosim.experiments.kinds.<kind>`` (listed in :data:`KINDS`)
with three functions::

    check(config, system) -> None          # roles and settings, raises ConfigError
    metrics(config, system, result) -> dict
    plots(config, system, result, outdir) -> list of written PNG paths

:func:`prepare` runs ``check`` after the system is built and before t = 0, so a config
that the kind cannot evaluate fails before any simulated time is spent; a kind never
stores results on the system.  Imports the core (:mod:`hfcosim.cosim`) and the kinds.
"""

from __future__ import annotations

import sys

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping

from ..config import dump_toml
from ..cosim.builder import build_system
from ..cosim.interrupts import RunLock, deferred_interrupts, interrupt_for
from ..cosim.recorder import StreamRecorder, undefined_metrics, write_metrics, write_text_atomic
from ..cosim.plugins import Registry
from ..errors import ConfigError

if TYPE_CHECKING:
    from types import ModuleType

    from ..cosim.master import System

__all__ = ["run_scenario", "prepare", "kind_module", "register_kind", "RunOutcome", "default_run_dir", "KINDS",
           "KIND_REGISTRY"]

#: The built-in scenario kinds: modules of :mod:`hfcosim.experiments.kinds`.
KINDS: tuple[str, ...] = ("generic", "impedance_wall", "ch4", "ch5", "ch3")


def _check_kind(obj: Any, name: str) -> None:
    missing = [f for f in ("check", "metrics", "plots") if not callable(getattr(obj, f, None))]
    if missing:
        raise TypeError(f"has no {', '.join(missing)}: a scenario kind provides check(config, system), "
                        f"metrics(config, system, result) and plots(config, system, result, outdir)")


#: The scenario-kind registry: built-ins, entry points (``hfcosim.kinds``),
#: :func:`register_kind`, import paths (a module or an object with the three functions).
KIND_REGISTRY = Registry("scenario kind", {k: f"{__package__}.kinds.{k}" for k in KINDS}, "hfcosim.kinds",
                         _check_kind, command="hfcosim kinds list")


def register_kind(name: str, kind: Any, *, replace: bool = False) -> None:
    """Make ``kind`` (a module or object with check/metrics/plots, or its import path) a kind."""
    KIND_REGISTRY.register(name, kind, replace=replace)


@dataclass
class RunOutcome:
    """A finished (or interrupted) run: its folder, metrics and status."""

    outdir: Path
    metrics: dict[str, Any]
    status: str
    error: str
    plots: list[str | Path]


def kind_module(config: Mapping[str, Any]) -> ModuleType:
    """The config's scenario kind (a module or an object with check/metrics/plots).

    Raises
    ------
    ConfigError
        An unknown kind (the message lists the kinds) or one that cannot be imported.
    """
    return KIND_REGISTRY.resolve(config["scenario"]["kind"], key="scenario.kind", file=config.get("_file"))


def prepare(config: Mapping[str, Any]) -> tuple[ModuleType, System]:
    """Build the system of a resolved config and run its kind's checks (before t = 0).

    Returns
    -------
    (module, System)
        The kind module and the built system (a context manager; the caller closes it).
    """
    kind = kind_module(config)
    system = build_system(config)
    try:
        kind.check(config, system)
    except BaseException:
        system.close()
        raise
    return kind, system


def default_run_dir(config: Mapping[str, Any], root: str | Path = "runs") -> Path:
    """``runs/<scenario>-<YYYYmmdd-HHMMSS>``."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{config['scenario']['name']}-{stamp}"


def _record_failure(outdir, config, exc):
    """metrics.json of a run that never started: why."""
    status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
    write_metrics(outdir / "metrics.json", {
        "scenario": config["scenario"]["name"], "status": status, "partial": True,
        "steps": 0, "failed_before_start": True, "error": str(exc) or type(exc).__name__})


def run_scenario(config: Mapping[str, Any], outdir: str | Path | None = None,
                 progress: Callable[[float, float], Any] | None = None, plots: bool = True,
                 parquet: bool = False, stream: bool = True) -> RunOutcome:
    """Run a resolved config and write its run folder.

    Writes ``config.toml`` (the resolved config), ``results.csv`` (and ``results.parquet``
    if ``parquet``), ``metrics.json`` and PNG plots into ``outdir``.  The rows are streamed
    to disk in chunks while the run goes (:class:`~hfcosim.cosim.recorder.StreamRecorder`),
    so memory does not grow with simulated time; the kind's metrics and plots read the
    columns they use back from a spill file that is deleted afterwards.  ``stream=False``
    holds every row in memory and writes them after the last step (a real-time HIL run: a
    chunk's write would stall the paced loop for tens of milliseconds).

    metrics.json says ``"status": "building"`` while the system is built and checked and
    ``"running"`` once the simulation starts, so a killed process leaves a marked-partial
    folder; a run that fails to build, in its kind's checks or in its kind's metrics
    records ``"failed"`` and the reason before the error propagates.

    Returns
    -------
    RunOutcome
    """
    outdir = Path(outdir) if outdir is not None else default_run_dir(config)
    if outdir.exists() and not outdir.is_dir():
        raise ConfigError(f"{outdir} exists and is not a folder; allowed: a new or existing folder",
                          key="--output")
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create run folder {outdir}: {exc.strerror}", key="--output") from None
    with RunLock(outdir):
        return _run_in(config, outdir, progress, plots, parquet, stream)


def _run_in(config, outdir, progress, plots, parquet=False, stream=True):
    saved = {k: v for k, v in config.items() if not k.startswith("_")}
    write_text_atomic(outdir / "config.toml", dump_toml(saved))
    name = config["scenario"]["name"]
    write_metrics(outdir / "metrics.json", {"scenario": name, "status": "building", "partial": True})
    try:
        kind, system = prepare(config)
    except BaseException as exc:
        _record_failure(outdir, config, exc)
        raise
    with system:
        write_metrics(outdir / "metrics.json", {"scenario": name, "status": "running", "partial": True})
        recorder = StreamRecorder(outdir / "results.csv", outdir / "results.parquet" if parquet else None,
                                  chunk_rows=None if stream else sys.maxsize)
        try:
            try:
                result = system.run(progress=progress, log_path=outdir / "fmu.log", recorder=recorder)
            except BaseException as exc:  # the results could not be opened (the run keeps its errors)
                _record_failure(outdir, config, exc)
                raise
            with deferred_interrupts(reraise=False) as caught:  # an interrupt waits for a complete file
                recorder.commit()
            result.metrics["results_write_s"] = recorder.busy_s
            return _evaluate(config, outdir, plots, kind, system, result, caught)
        finally:
            recorder.discard()   # the spill file (and temporary files of a run that did not finish)


def _evaluate(config, outdir, plots, kind, system, result, caught):
    """metrics.json and the plots of a finished run (``caught``: interrupts held back)."""
    metrics = {
        "scenario": config["scenario"]["name"],
        "status": result.status,
        "partial": result.partial,
        "steps": result.steps,
        "recorded_rows": result.rows,
        "simulated_time_s": result.simulated_time_s,
        "wall_time_s": result.wall_time_s,
        "realtime_factor": result.realtime_factor,
        "us_per_step": 1e6 * result.wall_time_s / max(result.steps, 1),
        **result.metrics,
    }
    if result.error:
        metrics["error"] = result.error
    if caught:
        stop = interrupt_for(caught[0])
        write_metrics(outdir / "metrics.json", {**metrics, "status": "interrupted", "partial": True,
                                                "error": str(stop) or "interrupted after the results"})
        raise stop
    if result.rows:
        try:
            metrics.update(kind.metrics(config, system, result))
        except BaseException as exc:
            write_metrics(outdir / "metrics.json", {
                **metrics, "status": "failed", "partial": True,
                "error": f"metrics of scenario kind {config['scenario']['kind']!r} failed: "
                         f"{exc or type(exc).__name__}"})
            raise
    # a metric that is not a finite number is named, never written silently
    metrics["undefined_metrics"] = undefined_metrics(metrics)
    write_metrics(outdir / "metrics.json", metrics)
    written = kind.plots(config, system, result, outdir) if plots and result.rows else []
    return RunOutcome(outdir, metrics, result.status, result.error, written)
