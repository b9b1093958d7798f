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
"""

from pathlib import Path

from ..config import dump_toml
from ..cosim.master import parse_connection
from ..cosim.recorder import write_text_atomic
from ..cosim.builder import build_system
from ..experiments.run import default_run_dir, run_scenario
from .config import HILConfig, check_against_system, load_hil_config
from .errors import HILConfigError
from .session import ControlSession, EmulateSession, InProcessSession

__all__ = ["run_hil", "run_emulate", "run_control", "hil_system_config", "HILPlan", "prepare"]

MODES = ("lockstep", "realtime")


class HILPlan:
    """What the runner learnt from the built direct system (ports and recorded columns)."""

    def __init__(self, record, ports, order):
        self.record = record
        self.ports = ports
        self.order = order


def _load(cfg, stop_time=None, overrides=None):
    if isinstance(cfg, HILConfig):
        return cfg
    return load_hil_config(cfg, stop_time=stop_time, overrides=overrides)


def prepare(cfg):
    """Build the direct system once: check the mapping against its ports, learn its columns."""
    with build_system(cfg.scenario) as direct:
        check_against_system(cfg, direct)
        record = list(direct.record_names)
        ports = {c.name: (tuple(c.inputs), tuple(c.outputs)) for c in direct.components}
        order = [c.name for c in direct.components]
    return HILPlan(record, ports, order)


def _conn_item(src, dst, template=None):
    if template is not None and template.delay:
        return {"from": src, "to": dst, "delay": template.delay, "initial": template.initial}
    return f"{src} -> {dst}"


def _partition(cfg, kept, order):
    """Side ("control" / "plant") of every component of a two-process run; None: left out."""
    side = {c: "control" for c in cfg.controller_components()}
    side.update({c: "plant" for c in cfg.plant_components()})
    sources = {n: set() for n in order}
    targets = {n: set() for n in order}
    for c in kept:
        if c.source[0] != c.target[0]:
            sources[c.target[0]].add(c.source[0])
            targets[c.source[0]].add(c.target[0])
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
    # a component fed by one that is left out is left out too
    changed = True
    while changed:
        changed = False
        for n in order:
            if n in side and any(m not in side for m in sources[n]):
                if n in cfg.controller_components() or n in cfg.plant_components():
                    missing = sorted(m for m in sources[n] if m not in side)
                    raise HILConfigError(f"component {n!r} reads {', '.join(missing)}, which needs signals "
                                         f"of both the plant and the controller process; it cannot run in "
                                         f"two processes", file=cfg.file, key="controller.connections")
                del side[n]
                changed = True
    return side


def hil_system_config(cfg, plan, role, session):
    """The rewired scenario config for ``role`` ("hil", "control" or "plant").

    ``"hil"``: every direct component plus ``hil_in`` and ``hil_out``; ``"control"``: the
    controller side plus ``hil_in`` and ``hil_out`` (no plant ports); ``"plant"``: the
    plant side plus ``hil_plant``.
    """
    direct = cfg.scenario
    conns = [parse_connection(c, f"wiring.connections[{i}]")
             for i, c in enumerate(direct["wiring"]["connections"])]
    read_targets = {r.target for r in cfg.reads}
    driven = {d.effort: d.name for d in cfg.drivers.values() if d.effort is not None}
    removed = set(cfg.run["replace"])
    replaced, kept = {}, []
    for c in conns:
        if c.source[0] in removed or c.target[0] in removed:
            if c.target in read_targets:
                replaced[c.target] = c
            continue
        if c.target in read_targets or c.target in driven:
            replaced[c.target] = c
        else:
            kept.append(c)
    samples = cfg.sampled_signals()
    names = {}
    for comp, port in samples:
        name = f"{comp}_{port}"
        if name in names:
            raise HILConfigError(f"sampled signals {names[name]} and {comp}.{port} map to the same bridge "
                                 f"port {name!r}; rename one", file=cfg.file, key="devices")
        names[name] = f"{comp}.{port}"
    reads = list(dict.fromkeys((r.device, r.quantity) for r in cfg.reads))
    commands = [w.device for w in cfg.writes]
    efforts = [d.name for d in cfg.drivers.values() if d.effort is not None]
    order = [n for n in plan.order if n not in removed]
    if role == "hil":
        keep = order
        left_out = []
    else:
        side = _partition(cfg, kept, order)
        want = "control" if role == "control" else "plant"
        keep = [n for n in order if side.get(n) == want]
        left_out = [n for n in order if n not in side]
        for c in kept:
            a, b = side.get(c.source[0]), side.get(c.target[0])
            if a is not None and b is not None and a != b:
                raise HILConfigError(f"connection {c} crosses between the plant process and the controller "
                                     f"process; only device quantities and commands cross the bus",
                                     file=cfg.file, key="controller.connections")
    keep_set = set(keep)
    items = [(_conn_item(".".join(c.source), ".".join(c.target), c))
             for c in kept if c.source[0] in keep_set and c.target[0] in keep_set]
    # the bridges go right after the last controller component: the master's order then
    # runs hil_out right after the controller (monitors come after the command frames)
    controllers = set(cfg.controller_components())
    last = max((i for i, n in enumerate(keep) if n in controllers), default=len(keep) - 1)
    components = {n: direct["components"][n] for n in keep[:last + 1]}
    rest = {n: direct["components"][n] for n in keep[last + 1:]}
    if role in ("hil", "control"):
        for r in cfg.reads:
            items.append(_conn_item(f"hil_in.{r.device}_{r.quantity}", ".".join(r.target),
                                    replaced.get(r.target)))
        items.append("hil_in.cycle -> hil_out.cycle")
        for w in cfg.writes:
            items.append(f"{'.'.join(w.source)} -> hil_out.{w.device}_command")
        components["hil_in"] = {"type": "hil_host_read", "_session": session,
                                "_ports": {"samples": samples if role == "hil" else [], "reads": reads}}
        components["hil_out"] = {"type": "hil_host_write", "_session": session,
                                 "_ports": {"commands": commands, "efforts": efforts if role == "hil" else []}}
    if role in ("hil", "plant"):
        bridge_in = "hil_in" if role == "hil" else "hil_plant"
        bridge_out = "hil_out" if role == "hil" else "hil_plant"
        for comp, port in samples:
            items.append(f"{comp}.{port} -> {bridge_in}.{comp}_{port}")
        for d in cfg.drivers.values():
            if d.effort is not None:
                items.append(_conn_item(f"{bridge_out}.{d.name}_effort", ".".join(d.effort),
                                        replaced.get(d.effort)))
        if role == "plant":
            components["hil_plant"] = {"type": "hil_plant", "_session": session,
                                       "_ports": {"samples": samples, "efforts": efforts}}
    components.update(rest)
    scenario = dict(direct["scenario"])
    scenario["record"] = [r for r in plan.record if r.split(".")[0] in keep_set]
    if role == "hil":
        scenario["name"] = cfg.name
    else:
        scenario["name"] = f"{cfg.name}_{'emulate' if role == 'plant' else 'control'}"
        scenario["kind"] = "generic"
        if not scenario["record"]:
            scenario["record"] = [f"{bridge}.*" for bridge in (("hil_in",) if role == "control"
                                                               else ("hil_plant",))]
    out = {"scenario": scenario, "components": components, "wiring": {"connections": items},
           "_file": direct.get("_file"), "_dir": direct.get("_dir")}
    return out, left_out


def _resolved_document(cfg, mode):
    def clean(v):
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


def _finish_folder(cfg, mode, session, outcome, plots, left_out=None):
    outdir = outcome.outdir
    write_text_atomic(outdir / "config.toml", dump_toml(_resolved_document(cfg, mode)))
    direct = {k: v for k, v in cfg.scenario.items() if not k.startswith("_")}
    write_text_atomic(outdir / "scenario.toml", dump_toml(direct))
    extra = session.extra_files(outdir, plots=plots)
    outcome.plots = list(outcome.plots) + [p for p in extra if str(p).endswith(".png")]
    outcome.files = [outdir / cfg.run["log"], outdir / "config.toml", outdir / "scenario.toml"] + list(extra)
    if left_out:
        from ..cosim.recorder import write_metrics
        outcome.metrics["hil_left_out"] = left_out
        write_metrics(outdir / "metrics.json", outcome.metrics)
    return outcome


def _outdir(cfg, outdir, suffix=""):
    if outdir is not None:
        path = Path(outdir)
    else:
        path = default_run_dir({"scenario": {"name": cfg.name + suffix}})
    path.mkdir(parents=True, exist_ok=True)
    return path


def run_hil(config, mode=None, outdir=None, progress=None, plots=True, stop_time=None, overrides=None):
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
    try:
        derived, _ = hil_system_config(cfg, plan, "hil", session)
        outcome = run_scenario(derived, outdir, progress=progress, plots=plots)
    finally:
        session.close()
    return _finish_folder(cfg, mode, session, outcome, plots)


def _check_two_process_bus(cfg):
    interface = cfg.system.bus.get("interface") or "virtual"
    if interface == "virtual":
        raise HILConfigError("interface 'virtual' connects buses inside one process only; for two processes "
                             "use socketcan (channel vcan0 or can0) or remote (run `python -m can_remote "
                             "--interface=virtual --channel=0` and use channel ws://localhost:54701/), "
                             "e.g. with --interface remote", file=cfg.file, key="hal.bus.interface")


def run_emulate(config, outdir=None, progress=None, plots=True, stop_time=None, overrides=None):
    """The plant process of a two-process run (``hfcosim emulate``): plant FMUs behind emulators.

    Start it before (or together with) :func:`run_control` on the same bus; it steps the
    plant once per SYNC of the host and stops after the scenario's last step.
    """
    cfg = _load(config, stop_time, overrides)
    _check_two_process_bus(cfg)
    plan = prepare(cfg)
    outdir = _outdir(cfg, outdir, "_emulate")
    session = EmulateSession(cfg, "lockstep", outdir)
    try:
        derived, left_out = hil_system_config(cfg, plan, "plant", session)
        outcome = run_scenario(derived, outdir, progress=progress, plots=plots)
    finally:
        session.close()
    return _finish_folder(cfg, "emulate", session, outcome, plots, left_out)


def run_control(config, mode=None, outdir=None, progress=None, plots=True, stop_time=None, overrides=None):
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
    try:
        derived, left_out = hil_system_config(cfg, plan, "control", session)
        outcome = run_scenario(derived, outdir, progress=progress, plots=plots)
    finally:
        session.close()
    return _finish_folder(cfg, mode, session, outcome, plots, left_out)

