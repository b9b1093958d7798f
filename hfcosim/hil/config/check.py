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


class _Ports:
    """The ports of the built direct system, and the one error format of these checks."""

    def __init__(self, cfg: HILConfig, system: System) -> None:
        self.comps = {c.name: c for c in system.components}
        self.file = cfg.file

    def error(self, message: str, key: str) -> HILConfigError:
        return HILConfigError(message, file=self.file, key=key)

    def need(self, comp: str, port: str, kind: str, key: str) -> None:
        """``comp.port`` exists as an ``"output"`` / ``"input"``."""
        c = self.comps.get(comp)
        if c is None:
            raise self.error(f"no component {comp!r} in the scenario", key)
        ports = c.outputs if kind == "output" else c.inputs
        if port not in ports:
            raise self.error(f"component {comp!r} has no {kind} {port!r}; {kind}s: "
                             f"{', '.join(ports) or '(none)'}", key)


def _check_direct_signals(cfg: HILConfig, ports: _Ports) -> None:
    for i, text in enumerate(cfg.run["direct_signals"]):
        comp, port = text.split(".")
        outputs = ports.comps[comp].outputs
        if port not in outputs:
            raise ports.error(f"component {comp!r} has no output {port!r}; outputs: {', '.join(outputs)}",
                              f"hil.direct_signals[{i}]")


def _check_device_ports(cfg: HILConfig, ports: _Ports) -> None:
    for d in cfg.devices.values():
        for signal, i, s in d.samples():
            if s.component:
                index = f"[{i}]" if len(dict(d.signals)[signal]) > 1 else ""
                ports.need(s.component, s.port, "output", f"devices.{d.name}.{signal}{index}")
        if d.effort:
            ports.need(*d.effort, "input", f"devices.{d.name}.effort")


def _check_reads(cfg: HILConfig, ports: _Ports, sources: dict[tuple[str, str], Connection]) -> None:
    replaced = set(cfg.run["replace"])
    for r in cfg.reads:
        key = f"controller.connections ({r})"
        ports.need(*r.target, "input", key)
        sample = cfg.devices[r.device].sample_of(r.quantity)
        direct = sources.get(r.target)
        if (sample is not None and direct is not None and direct.source[0] not in replaced
                and direct.source != (sample.component, sample.port)):
            raise ports.error(f"{r}: {r.device}.{r.quantity} samples {sample}, but "
                              f"{'.'.join(r.target)} reads {'.'.join(direct.source)} in the direct "
                              f"scenario; the HIL run would not be the same experiment", key)


def _check_writes(cfg: HILConfig, ports: _Ports, sources: dict[tuple[str, str], Connection]) -> None:
    for w in cfg.writes:
        key = f"controller.connections ({w})"
        ports.need(*w.source, "output", key)
        d = cfg.devices.get(w.device)
        direct = sources.get(d.effort) if d is not None and d.effort is not None else None
        if direct is not None and direct.source != w.source:
            raise ports.error(f"{w}: {w.device} drives {'.'.join(d.effort)}, which "
                              f"{'.'.join(direct.source)} feeds in the direct scenario, not "
                              f"{'.'.join(w.source)}", key)


def _check_replaced(cfg: HILConfig, ports: _Ports, sources: dict[tuple[str, str], Connection]) -> None:
    replaced = set(cfg.run["replace"])
    read_targets = {r.target for r in cfg.reads}
    for target, conn in sources.items():
        if conn.source[0] in replaced and target not in read_targets and target[0] not in replaced:
            raise ports.error(f"{'.'.join(target)} reads {'.'.join(conn.source)}, but {conn.source[0]!r} "
                              f"is replaced by a device: feed {'.'.join(target)} from a device quantity "
                              f"('<device>.<quantity> -> {'.'.join(target)}')", "controller.connections")


def _check_no_direct_plant_reads(cfg: HILConfig, ports: _Ports,
                                 sources: dict[tuple[str, str], Connection]) -> None:
    plant = set(cfg.plant_components())
    read_targets = {r.target for r in cfg.reads}
    direct_ok = {tuple(s.split(".")) for s in cfg.run["direct_signals"]}
    for comp in cfg.controller_components():
        for port in ports.comps[comp].inputs:
            direct = sources.get((comp, port))
            if ((comp, port) not in read_targets and direct is not None and direct.source[0] in plant
                    and direct.source not in direct_ok):
                raise ports.error(f"controller input {comp}.{port} still reads the plant output "
                                  f"{'.'.join(direct.source)} directly; feed it from a device "
                                  f"quantity ('<device>.<quantity> -> {comp}.{port}')",
                                  "controller.connections")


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
    ports = _Ports(cfg, system)
    sources = _direct_sources(cfg.scenario)
    _check_direct_signals(cfg, ports)
    _check_device_ports(cfg, ports)
    _check_reads(cfg, ports, sources)
    _check_writes(cfg, ports, sources)
    _check_replaced(cfg, ports, sources)
    _check_no_direct_plant_reads(cfg, ports, sources)
