"""HIL runs: rewire a direct scenario around the CAN bus and run it with the ordinary master.

:func:`run_hil` (``hfcosim hil``) keeps every component and recorded column of the direct
scenario, replaces its plant -> controller and controller -> plant connections by the
bridges ``hil_in`` / ``hil_out`` (:mod:`hfcosim.hil.bridges`), and hands the rewired
config to :func:`hfcosim.experiments.run.run_scenario`: the master loop, recording, results.csv,
metrics.json and the plots of the scenario kind are the direct run's own.  The session's
figures reach metrics.json as the metrics of ``hil_in``; the CAN log, events.csv,
hil_cycles.csv, hil_latency.png and scenario.toml are added to the run folder, and
config.toml is the resolved HIL config.

:func:`run_emulate` and :func:`run_control` split the same scenario into a plant process
(plant components and ``hil_plant``) and a controller process (controller components,
``hil_in``, ``hil_out``); components that need signals from both sides (an energy
monitor reading the plant and the controller) cannot run in either and are left out
(listed in metrics.json as ``hil_left_out``); both sides use the ``generic`` kind.

The rewiring (:mod:`hfcosim.hil.rewire`) is a pure step: a HIL config and the plan of
the direct system in, a plain scenario config out; here the session is registered under a
name for the bridges, the rewired config run and the folder finished.  Imports hfcosim
(config, cosim, experiments) and hfcosim.hil (config, errors, rewire, session).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from ..config import dump_toml
from ..cosim.builder import build_system
from ..cosim.recorder import write_metrics, write_text_atomic
from ..experiments.run import RunOutcome, default_run_dir, run_scenario
from .config import HILConfig, check_against_system, load_hil_config
from .canlog import write_run_database
from .effort import compare_with_direct, plot_effort, read_columns
from .errors import HILConfigError
from .rewire import BRIDGES, HILPlan, cycle_order, hil_system_config
from .session import ControlSession, EmulateSession, InProcessSession, registered

__all__ = ["run_hil", "run_emulate", "run_control", "prepare", "MODES", "HILPlan", "hil_system_config",
           "cycle_order", "BRIDGES"]

MODES = ("lockstep", "realtime")
Progress = Callable[[float, float], None]


def _load(cfg: str | Path | HILConfig, stop_time: float | None = None,
          overrides: dict[str, Any] | None = None) -> HILConfig:
    if isinstance(cfg, HILConfig):
        return cfg
    return load_hil_config(cfg, stop_time=stop_time, overrides=overrides)


def prepare(cfg: HILConfig) -> HILPlan:
    """Build the direct system once: check the mapping against its ports, learn its columns."""
    with build_system(cfg.scenario) as direct:
        check_against_system(cfg, direct)
        record = list(direct.record_names)
        ports = {c.name: (tuple(c.inputs), tuple(c.outputs)) for c in direct.components}
        order = [c.name for c in direct.components]
    return HILPlan(record, ports, order)


def _resolved_document(cfg: HILConfig, mode: str) -> dict[str, Any]:
    def clean(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items() if x is not None}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v if x is not None]
        return v
    doc = {"scenario": cfg.scenario_file, "hil": {**cfg.run, "mode": mode}, "hal": cfg.hal}
    for key in ("devices", "controller", "faults"):
        if key in cfg.raw:
            doc[key] = cfg.raw[key]
    return clean(doc)


def _finish_folder(cfg: HILConfig, mode: str, session: Any, outcome: RunOutcome, plots: bool,
                   left_out: list[str] | None = None) -> RunOutcome:
    outdir = outcome.outdir
    write_text_atomic(outdir / "config.toml", dump_toml(_resolved_document(cfg, mode)))
    direct = {k: v for k, v in cfg.scenario.items() if not k.startswith("_")}
    write_text_atomic(outdir / "scenario.toml", dump_toml(direct))
    extra = session.extra_files(outdir, plots=plots)
    extra = [*extra, write_run_database(cfg.system, outdir / "can.dbc")]
    outcome.plots = list(outcome.plots) + [p for p in extra if str(p).endswith(".png")]
    outcome.files = [outdir / cfg.run["log"], outdir / "config.toml", outdir / "scenario.toml"] + list(extra)
    if left_out:
        outcome.metrics["hil_left_out"] = left_out
        write_metrics(outdir / "metrics.json", outcome.metrics)
    return outcome


def _outdir(cfg: HILConfig, outdir: str | Path | None, suffix: str = "") -> Path:
    if outdir is not None:
        path = Path(outdir)
    else:
        path = default_run_dir({"scenario": {"name": cfg.name + suffix}})
    path.mkdir(parents=True, exist_ok=True)
    return path


def _run(session: Any, cfg: HILConfig, plan: HILPlan, role: str, outdir: Path, progress: Progress | None,
         plots: bool) -> tuple[RunOutcome, list[str]]:
    """Run the rewired scenario of ``role`` with ``session`` registered for its bridges; close it."""
    try:
        with registered(session) as name:
            derived, left_out = hil_system_config(cfg, plan, role, name)
            # real time: the rows stay in memory until the last cycle (a chunk written to disk
            # during the run stalled the paced loop by about 40 ms)
            outcome = run_scenario(derived, outdir, progress=progress, plots=plots,
                                   stream=session.mode != "realtime")
    finally:
        session.close()
    return outcome, left_out


def run_hil(config: str | Path | HILConfig, mode: str | None = None, outdir: str | Path | None = None,
            progress: Progress | None = None, plots: bool = True, stop_time: float | None = None,
            overrides: dict[str, Any] | None = None) -> RunOutcome:
    """Run a HIL config in one process: plant FMUs behind emulators, the controller on hal.

    Parameters
    ----------
    config : str, Path or HILConfig
    mode : {"lockstep", "realtime"}, optional
        Default: ``[hil] mode``.
    outdir : str or Path, optional
        Run folder (default ``runs/<name>-<timestamp>``).
    progress : callable, optional
        ``progress(fraction, t)``, as for :func:`hfcosim.experiments.run.run_scenario`.
    plots : bool
    stop_time : float, optional
        Replaces the stop time, s.
    overrides : dict, optional
        Tables merged over the file's.

    Returns
    -------
    hfcosim.experiments.run.RunOutcome
        With ``files``: the CAN log and the other HIL files.
    """
    cfg = _load(config, stop_time, overrides)
    mode = mode or cfg.run["mode"]
    if mode not in MODES:
        raise HILConfigError(f"mode {mode!r}; allowed: {', '.join(MODES)}", file=cfg.file, key="hil.mode")
    plan = prepare(cfg)
    outdir = _outdir(cfg, outdir)
    session = InProcessSession(cfg, mode, outdir)
    outcome, _ = _run(session, cfg, plan, "hil", outdir, progress, plots)
    outcome = _finish_folder(cfg, mode, session, outcome, plots)
    if cfg.run.get("compare_direct", True) and outcome.status == "complete":
        _compare_direct(cfg, outcome, plots)
    return outcome


def _compare_direct(cfg: HILConfig, outcome: RunOutcome, plots: bool = False) -> None:
    """Run the direct scenario into ``direct/``; add the effort figures and the HIL claims."""
    outdir = outcome.outdir
    direct = run_scenario(cfg.scenario, outdir / "direct", plots=False)
    if direct.status != "complete":
        outcome.metrics["hil_direct_status"] = direct.status
        write_metrics(outdir / "metrics.json", outcome.metrics)
        return
    h = float(cfg.scenario["scenario"]["step"])
    hil_cols = read_columns(outdir / "results.csv")
    cycles = read_columns(outdir / "hil_cycles.csv")
    applied = {w.device: cycles[f"{w.device}_applied"] for w in cfg.writes if f"{w.device}_applied" in cycles}
    passive = outcome.metrics.get("passive")
    outcome.metrics.update(compare_with_direct(cfg, hil_cols, read_columns(direct.outdir / "results.csv"), h,
                                               applied, None if passive is None else bool(passive)))
    outcome.metrics["hil_direct_run"] = "direct"
    write_metrics(outdir / "metrics.json", outcome.metrics)
    if plots:
        png = plot_effort(cfg, hil_cols, read_columns(direct.outdir / "results.csv"), outdir / "effort.png")
        if png is not None:
            outcome.plots = list(outcome.plots) + [png]


def _check_two_process_bus(cfg: HILConfig) -> None:
    interface = cfg.system.bus.get("interface") or "virtual"
    if interface == "virtual":
        raise HILConfigError("interface 'virtual' connects buses inside one process only; for two processes "
                             "use socketcan (channel vcan0 or can0) or remote (run `python -m hal.bridge`, which "
                             "listens on 127.0.0.1 only, and use channel ws://127.0.0.1:54701/), "
                             "e.g. with --interface remote", file=cfg.file, key="hal.bus.interface")


def run_emulate(config: str | Path | HILConfig, outdir: str | Path | None = None,
                progress: Progress | None = None, plots: bool = True, stop_time: float | None = None,
                overrides: dict[str, Any] | None = None) -> RunOutcome:
    """The plant process of a two-process run (``hfcosim emulate``): plant FMUs behind emulators.

    Start it before (or together with) :func:`run_control` on the same bus; it steps the
    plant once per SYNC of the host and stops after the scenario's last step.
    """
    cfg = _load(config, stop_time, overrides)
    _check_two_process_bus(cfg)
    plan = prepare(cfg)
    outdir = _outdir(cfg, outdir, "_emulate")
    session = EmulateSession(cfg, "lockstep", outdir)
    outcome, left_out = _run(session, cfg, plan, "plant", outdir, progress, plots)
    return _finish_folder(cfg, "emulate", session, outcome, plots, left_out)


def run_control(config: str | Path | HILConfig, mode: str | None = None, outdir: str | Path | None = None,
                progress: Progress | None = None, plots: bool = True, stop_time: float | None = None,
                overrides: dict[str, Any] | None = None) -> RunOutcome:
    """The controller process of a two-process run (``hfcosim control``): the controller on hal.

    Works against ``hfcosim emulate`` on a shared bus or against real devices.
    """
    cfg = _load(config, stop_time, overrides)
    mode = mode or cfg.run["mode"]
    if mode not in MODES:
        raise HILConfigError(f"mode {mode!r}; allowed: {', '.join(MODES)}", file=cfg.file, key="hil.mode")
    _check_two_process_bus(cfg)
    plan = prepare(cfg)
    outdir = _outdir(cfg, outdir, "_control")
    session = ControlSession(cfg, mode, outdir)
    outcome, left_out = _run(session, cfg, plan, "control", outdir, progress, plots)
    return _finish_folder(cfg, mode, session, outcome, plots, left_out)

