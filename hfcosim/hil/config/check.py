"""The checks of a HIL config against the built direct system (its ports and wiring), before t = 0."""

from __future__ import annotations

from typing import Any

from ...cosim.master import Connection, System, parse_connection
from ..errors import HILConfigError
from .model import HILConfig

__all__ = ["check_against_system"]


def _direct_sources(config: dict[str, Any]) -> dict[tuple[str, str], Connection]:
    out = {}
    for i, c in enumerate(config["wiring"]["connections"]):
        conn = parse_connection(c, f"wiring.connections[{i}]")
        out[conn.target] = conn
    return out


def check_against_system(cfg: HILConfig, system: System) -> None:
    """Check the mapping against the ports of the built direct ``system``.

    Every sampled plant signal must be an output, every driven plant input an input, every
    controller target an input and every controller source an output; a controller input
    fed by a device quantity that samples a plant signal must read that same signal in the
    direct scenario, a driven plant input must be fed by the commanding controller output,
    and no controller input may still read a plant output directly.

    Raises
    ------
    HILConfigError
    """
    comps = {c.name: c for c in system.components}
    file = cfg.file
    sources = _direct_sources(cfg.scenario)
    replaced = set(cfg.run["replace"])
    direct_ok = {tuple(s.split(".")) for s in cfg.run["direct_signals"]}
    for i, text in enumerate(cfg.run["direct_signals"]):
        comp, port = text.split(".")
        if port not in comps[comp].outputs:
            raise HILConfigError(f"component {comp!r} has no output {port!r}; outputs: "
                                 f"{', '.join(comps[comp].outputs)}", file=file,
                                 key=f"hil.direct_signals[{i}]")

    def need(comp, port, kind, key):
        c = comps.get(comp)
        if c is None:
            raise HILConfigError(f"no component {comp!r} in the scenario", file=file, key=key)
        ports = c.outputs if kind == "output" else c.inputs
        if port not in ports:
            raise HILConfigError(f"component {comp!r} has no {kind} {port!r}; {kind}s: "
                                 f"{', '.join(ports) or '(none)'}", file=file, key=key)

    for d in cfg.devices.values():
        for signal, i, s in d.samples():
            if s.component:
                index = f"[{i}]" if len(dict(d.signals)[signal]) > 1 else ""
                need(s.component, s.port, "output", f"devices.{d.name}.{signal}{index}")
        if d.effort:
            need(*d.effort, "input", f"devices.{d.name}.effort")
    by_read = {}
    for r in cfg.reads:
        key = f"controller.connections ({r})"
        need(*r.target, "input", key)
        by_read[r.target] = r
        sample = cfg.devices[r.device].sample_of(r.quantity)
        direct = sources.get(r.target)
        if (sample is not None and direct is not None and direct.source[0] not in replaced
                and direct.source != (sample.component, sample.port)):
            raise HILConfigError(f"{r}: {r.device}.{r.quantity} samples {sample}, but "
                                 f"{'.'.join(r.target)} reads {'.'.join(direct.source)} in the direct "
                                 f"scenario; the HIL run would not be the same experiment", file=file,
                                 key=key)
    for w in cfg.writes:
        key = f"controller.connections ({w})"
        need(*w.source, "output", key)
        d = cfg.devices.get(w.device)
        if d is not None and d.effort is not None:
            direct = sources.get(d.effort)
            if direct is not None and direct.source != w.source:
                raise HILConfigError(f"{w}: {w.device} drives {'.'.join(d.effort)}, which "
                                     f"{'.'.join(direct.source)} feeds in the direct scenario, not "
                                     f"{'.'.join(w.source)}", file=file, key=key)
    for target, conn in sources.items():
        if conn.source[0] in replaced and target not in by_read and target[0] not in replaced:
            raise HILConfigError(f"{'.'.join(target)} reads {'.'.join(conn.source)}, but {conn.source[0]!r} "
                                 f"is replaced by a device: feed {'.'.join(target)} from a device quantity "
                                 f"('<device>.<quantity> -> {'.'.join(target)}')", file=file,
                                 key="controller.connections")
    plant = set(cfg.plant_components())
    for comp in cfg.controller_components():
        for port in comps[comp].inputs:
            if (comp, port) in by_read:
                continue
            direct = sources.get((comp, port))
            if direct is not None and direct.source[0] in plant and direct.source not in direct_ok:
                raise HILConfigError(f"controller input {comp}.{port} still reads the plant output "
                                     f"{'.'.join(direct.source)} directly; feed it from a device "
                                     f"quantity ('<device>.<quantity> -> {comp}.{port}')", file=file,
                                     key="controller.connections")
