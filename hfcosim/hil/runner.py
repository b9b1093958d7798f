"""HIL runs: rewire a direct scenario around the CAN bus and run it with the ordinary master.

:func:`run_hil` (``hfcosim hil``) keeps every component and recorded column of the direct
scenario, replaces its plant -> controller and controller -> plant connections by the
bridges ``hil_in`` / ``hil_out`` (:mod:`hfcosim.hil.bridges`), and hands the rewired
config to :func:`hfcosim.scenarios.run_scenario`: the master loop, recording, results.csv,
metrics.json and the plots of the scenario kind are the direct run's own.  The session's
figures reach metrics.json as the metrics of ``hil_in``; the CAN log, events.csv,
hil_cycles.csv, hil_latency.png and scenario.toml are added to the run folder, and
config.toml is the resolved HIL config.

:func:`run_emulate` and :func:`run_control` split the same scenario into a plant process
(plant components and ``hil_plant``) and a controller process (controller components,
``hil_in``, ``hil_out``); components that need signals from both sides (an energy
monitor reading the plant and the controller) cannot run in either and are left out
(listed in metrics.json as ``hil_left_out``); both sides use the ``generic`` kind.

The rewiring (:func:`hil_system_config`) is a pure step: a HIL config and the plan of the
direct system in, a plain scenario config out.  The bridges reach the run's session by
the name it is registered under (:mod:`hfcosim.hil.session.registry`), and the order of
a cycle is declared by :func:`cycle_order`.  Imports hfcosim (config, cosim, experiments)
and hfcosim.hil (config, errors, session).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..config import dump_toml
from ..cosim.builder import build_system
from ..cosim.master import Connection, parse_connection
from ..cosim.recorder import write_metrics, write_text_atomic
from ..experiments.run import RunOutcome, default_run_dir, run_scenario
from .config import HILConfig, check_against_system, load_hil_config
from .errors import HILConfigError
from .session import ControlSession, EmulateSession, InProcessSession, registered

__all__ = ["run_hil", "run_emulate", "run_control", "hil_system_config", "cycle_order", "HILPlan", "prepare",
           "MODES"]

MODES = ("lockstep", "realtime")
Progress = Callable[[float, float], None]


@dataclass(frozen=True)
class HILPlan:
    """What the runner learnt from the built direct system.

    Attributes
    ----------
    record : list of str
        Recorded columns of the direct run.
    ports : dict of str to (inputs, outputs)
        Ports of every direct component.
    order : list of str
        The direct components in the order of the scenario file.
    """

    record: list[str]
    ports: dict[str, tuple[tuple[str, ...], tuple[str, ...]]]
    order: list[str]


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


def _conn_item(src: str, dst: str, template: Connection | None = None) -> str | dict[str, Any]:
    if template is not None and template.delay:
        return {"from": src, "to": dst, "delay": template.delay, "initial": template.initial}
    return f"{src} -> {dst}"


def _spread_sides(side: dict[str, str], sources: dict[str, set[str]], targets: dict[str, set[str]],
                  order: list[str]) -> None:
    # a component joins the side of all its neighbours (its sources, else its targets)
    changed = True
    while changed:
        changed = False
        for n in order:
            if n in side:
                continue
            near = sources[n] or targets[n]
            sides = {side.get(m, "?") for m in near}
            if near and "?" not in sides and len(sides) == 1:
                side[n] = sides.pop()
                changed = True


def _drop_orphans(cfg: HILConfig, side: dict[str, str], sources: dict[str, set[str]],
                  order: list[str]) -> None:
    # a component fed by one that is left out is left out too
    mapped = set(cfg.controller_components()) | set(cfg.plant_components())
    changed = True
    while changed:
        changed = False
        for n in order:
            if n in side and any(m not in side for m in sources[n]):
                if n in mapped:
                    missing = sorted(m for m in sources[n] if m not in side)
                    raise HILConfigError(f"component {n!r} reads {', '.join(missing)}, which needs signals "
                                         f"of both the plant and the controller process; it cannot run in "
                                         f"two processes", file=cfg.file, key="controller.connections")
                del side[n]
                changed = True


def _partition(cfg: HILConfig, kept: list[Connection], order: list[str]) -> dict[str, str]:
    """Side ("control" / "plant") of every component of a two-process run; absent: left out."""
    side = {c: "control" for c in cfg.controller_components()}
    side.update({c: "plant" for c in cfg.plant_components()})
    sources: dict[str, set[str]] = {n: set() for n in order}
    targets: dict[str, set[str]] = {n: set() for n in order}
    for c in kept:
        if c.source[0] != c.target[0]:
            sources[c.target[0]].add(c.source[0])
            targets[c.source[0]].add(c.target[0])
    _spread_sides(side, sources, targets, order)
    _drop_orphans(cfg, side, sources, order)
    return side


def _split_direct(cfg: HILConfig) -> tuple[list[Connection], dict[tuple[str, str], Connection]]:
    """The direct connections that stay, and those the bridges replace (by target)."""
    conns = [parse_connection(c, f"wiring.connections[{i}]")
             for i, c in enumerate(cfg.scenario["wiring"]["connections"])]
    read_targets = {r.target for r in cfg.reads}
    driven = {d.effort for d in cfg.driven}
    removed = set(cfg.run["replace"])
    replaced: dict[tuple[str, str], Connection] = {}
    kept: list[Connection] = []
    for c in conns:
        if c.source[0] in removed or c.target[0] in removed:
            if c.target in read_targets:
                replaced[c.target] = c
        elif c.target in read_targets or c.target in driven:
            replaced[c.target] = c
        else:
            kept.append(c)
    return kept, replaced


def _sampled(cfg: HILConfig) -> list[tuple[str, str]]:
    """The sampled plant outputs, checked to map to distinct bridge ports ``<component>_<port>``."""
    samples = cfg.sampled_signals()
    names: dict[str, str] = {}
    for comp, port in samples:
        name = f"{comp}_{port}"
        if name in names:
            raise HILConfigError(f"sampled signals {names[name]} and {comp}.{port} map to the same bridge "
                                 f"port {name!r}; rename one", file=cfg.file, key="devices")
        names[name] = f"{comp}.{port}"
    return samples


def _kept_components(cfg: HILConfig, plan: HILPlan, role: str,
                     kept: list[Connection]) -> tuple[list[str], list[str]]:
    """The direct components of ``role``'s process, and those no process can run."""
    order = [n for n in plan.order if n not in set(cfg.run["replace"])]
    if role == "hil":
        return order, []
    side = _partition(cfg, kept, order)
    want = "control" if role == "control" else "plant"
    for c in kept:
        a, b = side.get(c.source[0]), side.get(c.target[0])
        if a is not None and b is not None and a != b:
            raise HILConfigError(f"connection {c} crosses between the plant process and the controller "
                                 f"process; only device quantities and commands cross the bus",
                                 file=cfg.file, key="controller.connections")
    return [n for n in order if side.get(n) == want], [n for n in order if n not in side]


#: The bridge components of each role, in cycle order.
BRIDGES = {"hil": ("hil_in", "hil_out"), "control": ("hil_in", "hil_out"), "plant": ("hil_plant",)}


def cycle_order(cfg: HILConfig, keep: list[str], role: str) -> list[str]:
    """The order of the components of one cycle (the order of the rewired config).

    The direct components up to the last controller component, then the bridges, then the
    rest (monitors): ``hil_in`` (SYNC, the devices answer, read) runs before the
    controller because the controller reads it, and ``hil_out`` (command frames, the
    emulators advance) right after the controller, before anything that only watches.
    The master keeps this order wherever the data flow allows (it orders by dependency,
    ties in config order).
    """
    controllers = set(cfg.controller_components())
    last = max((i for i, n in enumerate(keep) if n in controllers), default=len(keep) - 1)
    return keep[:last + 1] + list(BRIDGES[role]) + keep[last + 1:]


def _bridge_tables(cfg: HILConfig, role: str, session: str,
                   samples: list[tuple[str, str]]) -> dict[str, dict[str, Any]]:
    reads = [list(r) for r in dict.fromkeys((r.device, r.quantity) for r in cfg.reads)]
    efforts = [d.name for d in cfg.driven]
    sampled = [list(s) for s in samples]
    if role == "plant":
        return {"hil_plant": {"type": "hil_plant", "session": session, "samples": sampled,
                              "efforts": efforts}}
    return {"hil_in": {"type": "hil_host_read", "session": session,
                       "samples": sampled if role == "hil" else [], "reads": reads},
            "hil_out": {"type": "hil_host_write", "session": session,
                        "commands": [w.device for w in cfg.writes],
                        "efforts": efforts if role == "hil" else []}}


def _bridge_connections(cfg: HILConfig, role: str, samples: list[tuple[str, str]],
                        replaced: dict[tuple[str, str], Connection]) -> list[str | dict[str, Any]]:
    items: list[str | dict[str, Any]] = []
    if role in ("hil", "control"):
        for r in cfg.reads:
            items.append(_conn_item(f"hil_in.{r.device}_{r.quantity}", ".".join(r.target),
                                    replaced.get(r.target)))
        items.append("hil_in.cycle -> hil_out.cycle")
        items += [f"{'.'.join(w.source)} -> hil_out.{w.device}_command" for w in cfg.writes]
    if role in ("hil", "plant"):
        bridge_in, bridge_out = ("hil_in", "hil_out") if role == "hil" else ("hil_plant", "hil_plant")
        items += [f"{comp}.{port} -> {bridge_in}.{comp}_{port}" for comp, port in samples]
        for d in cfg.driven:
            items.append(_conn_item(f"{bridge_out}.{d.name}_effort", ".".join(d.effort),
                                    replaced.get(d.effort)))
    return items


def _scenario_table(cfg: HILConfig, plan: HILPlan, role: str, keep: set[str]) -> dict[str, Any]:
    scenario = dict(cfg.scenario["scenario"])
    scenario["record"] = [r for r in plan.record if r.split(".")[0] in keep]
    if role == "hil":
        scenario["name"] = cfg.name
        return scenario
    scenario["name"] = f"{cfg.name}_{'emulate' if role == 'plant' else 'control'}"
    scenario["kind"] = "generic"
    if not scenario["record"]:
        scenario["record"] = ["hil_in.*" if role == "control" else "hil_plant.*"]
    return scenario


def hil_system_config(cfg: HILConfig, plan: HILPlan, role: str,
                      session: str) -> tuple[dict[str, Any], list[str]]:
    """The rewired scenario config for ``role`` ("hil", "control" or "plant"), and what is left out.

    ``"hil"``: every direct component plus ``hil_in`` and ``hil_out``; ``"control"``: the
    controller side plus ``hil_in`` and ``hil_out`` (no plant ports); ``"plant"``: the
    plant side plus ``hil_plant``.  Pure: ``session`` is the name the run's session is
    registered under; the result is plain data, its components in :func:`cycle_order`.
    """
    kept, replaced = _split_direct(cfg)
    samples = _sampled(cfg)
    keep, left_out = _kept_components(cfg, plan, role, kept)
    keep_set = set(keep)
    tables = {**cfg.scenario["components"], **_bridge_tables(cfg, role, session, samples)}
    components = {n: tables[n] for n in cycle_order(cfg, keep, role)}
    items = [_conn_item(".".join(c.source), ".".join(c.target), c)
             for c in kept if c.source[0] in keep_set and c.target[0] in keep_set]
    items += _bridge_connections(cfg, role, samples, replaced)
    out = {"scenario": _scenario_table(cfg, plan, role, keep_set), "components": components,
           "wiring": {"connections": items}, "_file": cfg.scenario.get("_file"),
           "_dir": cfg.scenario.get("_dir")}
    return out, left_out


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
            outcome = run_scenario(derived, outdir, progress=progress, plots=plots)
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
        ``progress(fraction, t)``, as for :func:`hfcosim.scenarios.run_scenario`.
    plots : bool
    stop_time : float, optional
        Replaces the stop time, s.
    overrides : dict, optional
        Tables merged over the file's.

    Returns
    -------
    hfcosim.scenarios.RunOutcome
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
    return _finish_folder(cfg, mode, session, outcome, plots)


def _check_two_process_bus(cfg: HILConfig) -> None:
    interface = cfg.system.bus.get("interface") or "virtual"
    if interface == "virtual":
        raise HILConfigError("interface 'virtual' connects buses inside one process only; for two processes "
                             "use socketcan (channel vcan0 or can0) or remote (run `python -m can_remote "
                             "--interface=virtual --channel=0` and use channel ws://localhost:54701/), "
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

