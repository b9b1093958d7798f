"""Parsing a HIL document: one small parser per table, then the checks across tables.

:func:`parse_hil_config` reads, in order, the direct scenario (``scenario``), the runner
settings (``[hil]``), the hal system (``[hal]``, by hal), the plant mapping of every device
(``[devices]``), the controller mapping (``[controller]``) and the fault injection
(``[faults]``, by hal).  What a device samples, reports and takes is declared by its
registered type (:mod:`hal.registry`): the emulator's ``source_signals``, the driver's
state and command interfaces.  Controller connections use the master's connection syntax
(:func:`hfcosim.cosim.master.parse_connection`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hal.devices import SystemConfig, parse_system_config
from hal.faults import FaultInjector
from hal.registry import device_type, device_type_names

from ...config import check_name, validate_table
from ...cosim.builder import load_config
from ...cosim.master import MAX_STEPS, parse_connection
from ...errors import ConfigError
from ..errors import HILConfigError, hal_errors
from .model import BRIDGE_NAMES, DeviceMap, HILConfig, Read, Sample, Write
from .schema import FAULTS_SCHEMA, HIL_SCHEMA, TOP_KEYS

__all__ = ["parse_hil_config", "parse_signal", "parse_sample"]


def parse_signal(text: Any, key: str, file: str | None, what: str = "plant output") -> tuple[str, str]:
    """``(component, port)`` of ``"component.port"``."""
    parts = text.strip().split(".") if isinstance(text, str) else []
    if len(parts) != 2 or not all(parts):
        raise HILConfigError(f"{text!r} is not a {what} written 'component.port'", file=file, key=key)
    return parts[0], parts[1]


def parse_sample(value: Any, key: str, file: str | None) -> Sample:
    """A plant output ``"component.port"`` or a finite number."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise HILConfigError(f"{value!r} is not finite", file=file, key=key)
        return Sample(value=float(value))
    if isinstance(value, str):
        comp, port = parse_signal(value, key, file)
        return Sample(comp, port)
    raise HILConfigError(f"{value!r} is neither a plant output 'component.port' nor a number",
                         file=file, key=key)


def _components_text(scenario: dict[str, Any]) -> str:
    return ", ".join(scenario["components"])


# -- top level, scenario, [hil] ---------------------------------------------------------------

def _check_top(raw: dict[str, Any], file: str | None) -> None:
    unknown = sorted(set(raw) - set(TOP_KEYS))
    if unknown:
        raise HILConfigError(f"unknown top-level key(s) {', '.join(unknown)}; allowed: "
                             f"{', '.join(TOP_KEYS)}", file=file, key=unknown[0])


def _parse_scenario(raw: dict[str, Any], file: str | None, base_dir: Path) -> tuple[Path, dict[str, Any]]:
    scen = raw.get("scenario")
    if not isinstance(scen, str):
        raise HILConfigError("needs scenario = \"path/to/direct_scenario.toml\" (relative to this "
                             "file)", file=file, key="scenario")
    try:
        scenario_file = (base_dir / scen).resolve()
        found = scenario_file.is_file()
    except (OSError, ValueError):  # a name too long, a NUL byte
        scenario_file, found = base_dir / "?", False
    if not found:
        shown = scen if len(scen) <= 200 else scen[:200] + "..."
        raise HILConfigError(f"scenario file {shown!r} not found (a regular file relative to this file)",
                             file=file, key="scenario")
    scenario = load_config(scenario_file)
    taken = [b for b in BRIDGE_NAMES if b in scenario["components"]]
    if taken:
        raise HILConfigError(f"the scenario uses the name(s) {', '.join(taken)} that the HIL runner "
                             f"gives its bridge components; rename them", file=str(scenario_file),
                             key=f"components.{taken[0]}")
    return scenario_file, scenario


def _parse_run(raw: dict[str, Any], file: str | None, scenario: dict[str, Any],
               stop_time: float | None) -> dict[str, Any]:
    run = validate_table(raw.get("hil", {}), HIL_SCHEMA, "hil", file)
    file_stop = run["stop_time"] if run.get("stop_time") is not None else scenario["scenario"]["stop_time"]
    if stop_time is not None:
        if isinstance(stop_time, bool) or not isinstance(stop_time, (int, float)) or not math.isfinite(stop_time):
            raise HILConfigError(f"--stop-time {stop_time!r} is not a finite number of seconds", file=file,
                                 key="hil.stop_time")
        run["stop_time"] = float(stop_time)
    if run.get("name") is not None:
        check_name(run["name"], file, "hil.name")
    sc = scenario["scenario"]
    if run.get("stop_time") is not None:
        steps = (run["stop_time"] - sc["start_time"]) / sc["step"]
        if not steps <= MAX_STEPS:
            raise HILConfigError(f"stop_time {run['stop_time']} makes {steps:g} steps; allowed: at most "
                                 f"{MAX_STEPS:g}", file=file, key="hil.stop_time")
        if not run["stop_time"] >= sc["start_time"] + sc["step"] * (1 - 1e-9):
            raise HILConfigError(f"stop_time {run['stop_time']} must be at least one step "
                                 f"({sc['step']} s) after the start time {sc['start_time']} s",
                                 file=file, key="hil.stop_time")
        sc["stop_time"] = run["stop_time"]
    sc["_file_stop_time"] = file_stop
    read_timeout = run.get("read_timeout_s")
    if read_timeout is not None and read_timeout >= run["command_timeout_s"]:
        raise HILConfigError(f"read_timeout_s = {read_timeout:g} s is not below command_timeout_s = "
                             f"{run['command_timeout_s']:g} s: a lost feedback frame would make the plant "
                             "step with the held commands while the host still waits", file=file,
                             key="hil.read_timeout_s")
    log = Path(run["log"])
    if log.suffix.lower() not in (".asc", ".blf") or log.name != run["log"]:
        raise HILConfigError(f"log {run['log']!r} must be a file name ending in .asc or .blf",
                             file=file, key="hil.log")
    return run


def _check_run_names(run: dict[str, Any], scenario: dict[str, Any], file: str | None) -> None:
    for i, name in enumerate(run["replace"]):
        if name not in scenario["components"]:
            raise HILConfigError(f"no component {name!r} in the scenario; components: "
                                 f"{_components_text(scenario)}", file=file, key=f"hil.replace[{i}]")
    for i, text in enumerate(run["direct_signals"]):
        comp, _ = parse_signal(text, f"hil.direct_signals[{i}]", file)
        if comp not in scenario["components"]:
            raise HILConfigError(f"no component {comp!r} in the scenario", file=file,
                                 key=f"hil.direct_signals[{i}]")


# -- [hal] ------------------------------------------------------------------------------------

def _parse_hal(raw: dict[str, Any], file: str | None, scenario: dict[str, Any],
               scenario_file: Path) -> tuple[dict[str, Any], SystemConfig]:
    table = raw.get("hal")
    if not isinstance(table, dict):
        raise HILConfigError("needs a [hal] table: the hal system (rate_hz, bus, devices)", file=file,
                             key="hal")
    with hal_errors(file, "hal"):
        system = parse_system_config(table)
    if not system.devices:
        raise HILConfigError("the hal system has no devices", file=file, key="hal.devices")
    step = scenario["scenario"]["step"]
    if abs(system.rate_hz * step - 1.0) > 1e-9:
        raise HILConfigError(f"rate_hz {system.rate_hz:g} Hz must be 1 / scenario.step = {1.0 / step:g} Hz "
                             f"(one control cycle per macro step of {scenario_file.name})", file=file,
                             key="hal.rate_hz")
    clash = sorted({d.name for d in system.devices} & (set(scenario["components"]) | set(BRIDGE_NAMES)))
    if clash:
        raise HILConfigError(f"device name {clash[0]!r} is also a component of the scenario; "
                             f"device and component names must differ", file=file, key="hal.devices")
    return table, system


# -- [devices] --------------------------------------------------------------------------------

def _axes(value: Any, names: tuple[str, ...], key: str, file: str | None) -> tuple[Sample, ...]:
    if len(names) == 1:
        return (parse_sample(value, key, file),)
    if not isinstance(value, list) or len(value) != len(names):
        raise HILConfigError(f"{value!r} is not {len(names)} entries ({', '.join(names)}: plant outputs "
                             f"'component.port' or numbers)", file=file, key=key)
    return tuple(parse_sample(v, f"{key}[{i}]", file) for i, v in enumerate(value))


def _device_map(name: str, dev_type: str, table: dict[str, Any], file: str | None) -> DeviceMap:
    key = f"devices.{name}"
    emulator = device_type(dev_type).emulator_class
    allowed = [s for s, _ in emulator.source_signals] + (["effort"] if emulator.drives_plant else [])
    bad = sorted(set(table) - set(allowed))
    if bad:
        raise HILConfigError(f"unknown key(s) {', '.join(bad)} for a {dev_type}; allowed: "
                             f"{', '.join(allowed)}", file=file, key=f"{key}.{bad[0]}")
    signals = tuple((s, _axes(table.get(s, 0.0 if len(n) == 1 else [0.0] * len(n)), n, f"{key}.{s}", file))
                    for s, n in emulator.source_signals)
    effort = table.get("effort")
    if effort is not None:
        effort = parse_signal(effort, f"{key}.effort", file, "plant input")
    return DeviceMap(name, dev_type, signals, tuple(emulator.source_signals), effort)


def _parse_devices(raw: dict[str, Any], file: str | None, system: SystemConfig) -> dict[str, DeviceMap]:
    tables = raw.get("devices", {})
    if not isinstance(tables, dict):
        raise HILConfigError("must be a table of [devices.NAME] tables", file=file, key="devices")
    names = [d.name for d in system.devices]
    for name, table in tables.items():
        if name not in names:
            raise HILConfigError(f"no hal device {name!r}; devices: {', '.join(names)}", file=file,
                                 key=f"devices.{name}")
        if not isinstance(table, dict):
            raise HILConfigError("must be a table", file=file, key=f"devices.{name}")
    devices = {d.name: _device_map(d.name, d.type, tables.get(d.name, {}), file) for d in system.devices}
    driven: dict[tuple[str, str], str] = {}
    for d in devices.values():
        if d.effort is None:
            continue
        if d.effort in driven:
            raise HILConfigError(f"plant input {'.'.join(d.effort)} is driven by {driven[d.effort]} "
                                 f"and {d.name}", file=file, key=f"devices.{d.name}.effort")
        driven[d.effort] = d.name
    return devices


# -- [controller] -----------------------------------------------------------------------------

def _connection_items(raw: dict[str, Any], file: str | None) -> list[Any]:
    ctrl = raw.get("controller", {})
    if not isinstance(ctrl, dict):
        raise HILConfigError("must be a table with connections = [...]", file=file, key="controller")
    bad = sorted(set(ctrl) - {"connections"})
    if bad:
        raise HILConfigError(f"unknown key(s) {', '.join(bad)}; allowed: connections", file=file,
                             key=f"controller.{bad[0]}")
    conns = ctrl.get("connections", [])
    if not isinstance(conns, list):
        raise HILConfigError("must be an array of strings", file=file, key="controller.connections")
    return conns


def _endpoints(item: Any, key: str, file: str | None) -> tuple[tuple[str, str], tuple[str, str]]:
    if not isinstance(item, str):
        raise HILConfigError(f"{item!r} must be written 'device.quantity -> component.port' or "
                             f"'component.port -> device.command'", file=file, key=key)
    try:
        conn = parse_connection(item, key)
    except ConfigError as exc:
        raise HILConfigError(exc.detail, file=file, key=key) from exc
    return conn.source, conn.target


def _need_component(name: str, scenario: dict[str, Any], key: str, file: str | None) -> None:
    if name not in scenario["components"]:
        raise HILConfigError(f"no component {name!r} in the scenario; components: "
                             f"{_components_text(scenario)}", file=file, key=key)


def _read(src: tuple[str, str], dst: tuple[str, str], dev_type: str, scenario: dict[str, Any],
          key: str, file: str | None) -> Read:
    quantities = device_type(dev_type).state_interfaces
    if src[1] not in quantities:
        raise HILConfigError(f"{dev_type} {src[0]!r} has no quantity {src[1]!r}; quantities: "
                             f"{', '.join(quantities)}", file=file, key=key)
    _need_component(dst[0], scenario, key, file)
    return Read(src[0], src[1], dst)


def _commands_text() -> str:
    entries = [device_type(n) for n in device_type_names()]
    parts = [f"{e.name.replace('_', ' ')}s take " + ", ".join(f"'<device>.{c}'" for c in e.command_interfaces)
             for e in entries if e.is_actuator]
    return "; ".join(parts) or "no registered device type takes commands"


def _write(src: tuple[str, str], dst: tuple[str, str], dev_type: str, scenario: dict[str, Any],
           key: str, file: str | None) -> Write:
    if dst[1] not in device_type(dev_type).command_interfaces:
        raise HILConfigError(f"{'.'.join(dst)} cannot be written; only actuators take commands: "
                             f"{_commands_text()}", file=file, key=key)
    _need_component(src[0], scenario, key, file)
    return Write(src, dst[0])


def _parse_controller(raw: dict[str, Any], file: str | None, system: SystemConfig,
                      scenario: dict[str, Any]) -> tuple[list[Read], list[Write]]:
    types = {d.name: d.type for d in system.devices}
    reads: list[Read] = []
    writes: list[Write] = []
    fed: dict[tuple[str, str], str] = {}
    commanded: dict[str, str] = {}
    for i, item in enumerate(_connection_items(raw, file)):
        key = f"controller.connections[{i}]"
        src, dst = _endpoints(item, key, file)
        if src[0] in types and dst[0] in types:
            raise HILConfigError(f"{item!r} connects two devices", file=file, key=key)
        if src[0] in types:
            if dst in fed:
                raise HILConfigError(f"input {'.'.join(dst)} is fed twice: by {fed[dst]} and {item!r}",
                                     file=file, key=key)
            reads.append(_read(src, dst, types[src[0]], scenario, key, file))
            fed[dst] = item
        elif dst[0] in types:
            if dst[0] in commanded:
                raise HILConfigError(f"driver {dst[0]!r} is commanded twice: by {commanded[dst[0]]} "
                                     f"and {item!r}", file=file, key=key)
            writes.append(_write(src, dst, types[dst[0]], scenario, key, file))
            commanded[dst[0]] = item
        else:
            raise HILConfigError(f"{item!r} names no hal device on either side; devices: "
                                 f"{', '.join(types)}", file=file, key=key)
    if not reads and not writes:
        raise HILConfigError("no controller connections: the controller would not talk to any "
                             "device", file=file, key="controller.connections")
    return reads, writes


def _check_commanded(devices: dict[str, DeviceMap], writes: list[Write], file: str | None) -> None:
    commanded = {w.device for w in writes}
    for d in devices.values():
        if d.effort is not None and d.name not in commanded:
            raise HILConfigError(f"driver {d.name!r} drives {'.'.join(d.effort)} but no controller "
                                 f"output commands it (add 'ctrl.<port> -> {d.name}.command')",
                                 file=file, key=f"devices.{d.name}.effort")


# -- [faults] ---------------------------------------------------------------------------------

def _fault_key(hal_key: str) -> str:
    # hal numbers the entries faults[i]; in a HIL config they are [[faults.inject]]
    return "faults." + ("inject" + hal_key[len("faults"):] if hal_key.startswith("faults[") else hal_key)


def _parse_faults(raw: dict[str, Any], file: str | None, system: SystemConfig,
                  scenario: dict[str, Any] | None = None) -> dict[str, Any] | None:
    table = raw.get("faults")
    if table is None:
        return None
    table = validate_table(table, FAULTS_SCHEMA, "faults", file)
    spec = {"seed": table["seed"], "faults": table["inject"]}
    with hal_errors(file, "faults", key_map=_fault_key):
        sc = (scenario or {}).get("scenario")
        # the run as the files define it (a shorter --stop-time may end a run before its later faults)
        stop = None if sc is None else max(sc["stop_time"], sc.get("_file_stop_time", sc["stop_time"]))
        cycles = None if sc is None else int(math.ceil((stop - sc["start_time"]) * system.rate_hz)) + 1
        FaultInjector(spec).check_devices([d.name for d in system.devices], {d.name: d.layout for d in system.devices},
                                          cycles)
    return spec if table["enabled"] and table["inject"] else None


# -- across tables ----------------------------------------------------------------------------

def _check_sides(cfg: HILConfig) -> None:
    file, scenario = cfg.file, cfg.scenario
    plant, control = set(cfg.plant_components()), set(cfg.controller_components())
    for i, name in enumerate(cfg.run["replace"]):
        if name in plant or name in control:
            raise HILConfigError(f"component {name!r} is replaced by a device, so no device can sample it "
                                 f"and no controller connection can name it", file=file,
                                 key=f"hil.replace[{i}]")
    both = sorted(plant & control)
    if both:
        raise HILConfigError(f"component {both[0]!r} is sampled/driven by a device and also reads or "
                             f"commands devices; the plant and the controller must be different "
                             f"components", file=file, key="controller.connections")
    for comp in sorted(plant):
        _need_component(comp, scenario, "devices", file)


def _apply_scenario_parameters(raw: dict[str, Any], file: str | None, scenario: dict[str, Any]) -> None:
    """``[scenario_parameters.<component>]``: keys merged over the scenario's component tables.

    The rehearsal of a design change (a measurement filter) without a copy of the direct
    scenario; both the HIL run and its direct comparison use the merged scenario.  Each
    key is recorded in the scenario's ``chosen`` list (a value the thesis does not give).
    """
    table = raw.get("scenario_parameters")
    if table is None:
        return
    if not isinstance(table, dict):
        raise HILConfigError("scenario_parameters must be a table of component tables", file=file,
                             key="scenario_parameters")
    chosen = scenario["scenario"].setdefault("chosen", [])
    for comp, values in table.items():
        if comp not in scenario["components"]:
            raise HILConfigError(f"no component {comp!r} in the scenario; components: "
                                 f"{_components_text(scenario)}", file=file, key=f"scenario_parameters.{comp}")
        if not isinstance(values, dict):
            raise HILConfigError("must be a table of the component's keys", file=file,
                                 key=f"scenario_parameters.{comp}")
        scenario["components"][comp].update(values)
        for key in values:
            if f"components.{comp}.{key}" not in chosen:
                chosen.append(f"components.{comp}.{key}")


def parse_hil_config(raw: dict[str, Any], file: str | None = None, base_dir: str | Path = ".",
                     stop_time: float | None = None) -> HILConfig:
    """Validate a parsed HIL document (see :func:`hfcosim.hil.config.load_hil_config`).

    Raises
    ------
    HILConfigError
        The first problem, naming the file and the key.
    """
    _check_top(raw, file)
    scenario_file, scenario = _parse_scenario(raw, file, Path(base_dir))
    _apply_scenario_parameters(raw, file, scenario)
    run = _parse_run(raw, file, scenario, stop_time)
    hal_table, system = _parse_hal(raw, file, scenario, scenario_file)
    devices = _parse_devices(raw, file, system)
    reads, writes = _parse_controller(raw, file, system, scenario)
    _check_commanded(devices, writes, file)
    faults = _parse_faults(raw, file, system, scenario)
    _check_run_names(run, scenario, file)
    cfg = HILConfig(file=file, scenario_file=str(scenario_file), scenario=scenario, run=run, hal=hal_table,
                    system=system, devices=devices, reads=reads, writes=writes, faults=faults, raw=raw)
    _check_sides(cfg)
    return cfg
