"""The rewiring of a direct scenario for HIL: a pure step, a HIL config and a plan in, a plain config out.

:func:`hil_system_config` keeps every component and recorded column of the direct
scenario (or one process's share of them), replaces its plant -> controller and
controller -> plant connections by the bridges ``hil_in`` / ``hil_out`` (or
``hil_plant``), and lists the components in :func:`cycle_order`.  Nothing live goes
into the result: the bridges name their session by the name it is registered under
(:mod:`hfcosim.hil.session.registry`).  Imports hfcosim.cosim.master (connections) and
hfcosim.hil (config, errors) only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..cosim.master import Connection, parse_connection
from .config import HILConfig
from .errors import HILConfigError

__all__ = ["HILPlan", "hil_system_config", "cycle_order", "BRIDGES"]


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
