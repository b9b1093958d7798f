"""From a config file to a checked :class:`~hfcosim.cosim.master.System`, in one pass.

:func:`load_config` reads the TOML and resolves it: the ``[scenario]`` table, every
component table by its type's schema and its ``check_config`` (FMU parameters against
the model description, ...), and every connection, parsed once and kept with the
config.  :func:`build_system` turns the resolved config into components and a
:class:`System`, whose constructor checks the wiring.  Everything a config can get wrong
is found here, before t = 0; a scenario kind adds its role checks on top
(:func:`hfcosim.experiments.run.prepare`).

Imports the config schemas, the component registry and the master; nothing above them.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Mapping

from ..config import SCENARIO_SCHEMA, Field, check_name, read_toml, validate_table
from ..errors import ConfigError, HfcosimError
from .master import MAX_STEPS, System, parse_connection
from .registry import BuildContext, component_class

__all__ = ["load_config", "resolve_config", "build_system", "WIRING_SCHEMA", "COMMON_COMPONENT_SCHEMA",
           "port_type_class", "check_port_types", "unconnected_input_values"]

#: Keys every component table may have besides its type's own: what an unconnected input gets.
COMMON_COMPONENT_SCHEMA: dict[str, Field] = {
    "use_start": Field(bool, False, doc="unconnected inputs take the model's start value"),
    "inputs": Field("table", {}, doc="values of unconnected inputs by port name"),
}

_TYPE_CLASSES = {"Real": "real", "Float64": "real", "Float32": "real", "Boolean": "boolean",
                 "Enumeration": "enumeration", "Integer": "integer",
                 **{f"{u}Int{n}": "integer" for u in ("", "U") for n in (8, 16, 32, 64)}}


def port_type_class(type_name: str) -> str:
    """The class of a port type that a connection must keep.

    ``"real"`` (Real, Float64, Float32), ``"integer"`` (Integer, Int8 ... UInt64),
    ``"boolean"``, ``"enumeration"``; any other name, lower-cased.

    >>> port_type_class("Float32"), port_type_class("UInt16"), port_type_class("Boolean")
    ('real', 'integer', 'boolean')
    """
    return _TYPE_CLASSES.get(type_name, type_name.lower())


def _port_type(component, kind, port):
    return getattr(component, f"{kind}_types", {}).get(port, "Real")

WIRING_SCHEMA: dict[str, Field] = {
    "connections": Field("list", [], doc="'a.port -> b.port' strings or tables "
                                         "{from, to, delay, initial}"),
}


def load_config(path: str | Path) -> dict[str, Any]:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        The resolved config: ``scenario``, ``components`` (each resolved by its type's
        schema), ``wiring``; plus ``_file`` and ``_dir`` (absolute paths) and
        ``_connections`` (the raw connection list as resolved and its parsed form).
    """
    path = Path(path)
    return resolve_config(read_toml(path), file=str(path), base_dir=path.resolve().parent)


def resolve_config(raw: Mapping[str, Any], file: str | None = None, base_dir: str | Path = ".") -> dict[str, Any]:
    """Validate an already parsed config dict (see :func:`load_config`)."""
    unknown = sorted(set(raw) - {"scenario", "components", "wiring"})
    if unknown:
        raise ConfigError(f"unknown top-level key(s) {', '.join(unknown)}; allowed: scenario, "
                          f"components, wiring", file=file, key=unknown[0])
    if "scenario" not in raw:
        raise ConfigError("missing [scenario] table", file=file, key="scenario")
    scenario = validate_table(raw["scenario"], SCENARIO_SCHEMA, "scenario", file)
    check_name(scenario["name"], file, "scenario.name")
    if not scenario["stop_time"] > scenario["start_time"]:
        raise ConfigError(f"stop_time {scenario['stop_time']} must be after start_time "
                          f"{scenario['start_time']}", file=file, key="scenario.stop_time")
    steps = (scenario["stop_time"] - scenario["start_time"]) / scenario["step"]
    if not steps <= MAX_STEPS:
        raise ConfigError(f"(stop_time - start_time) / step = {steps:g} steps; allowed: at most {MAX_STEPS:g} "
                          f"steps (a longer step or a shorter run)", file=file, key="scenario.step")
    interval = scenario.get("output_interval", scenario["step"])
    ratio = interval / scenario["step"]
    if not ratio <= MAX_STEPS or abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
        raise ConfigError(f"{interval} is not a positive multiple of step {scenario['step']}",
                          file=file, key="scenario.output_interval")
    comps = raw.get("components")
    if not isinstance(comps, dict) or not comps:
        raise ConfigError("needs at least one [components.NAME] table", file=file, key="components")
    resolved_components = {}
    for name, table in comps.items():
        where = f"components.{name}"
        if not name.isidentifier() or len(name) > 100:
            raise ConfigError("component names must be identifiers (letters, digits, _) of at most 100 "
                              "characters", file=file, key=where[:120])
        if not isinstance(table, dict) or "type" not in table:
            raise ConfigError("a component table needs a 'type' key", file=file, key=where)
        cls = component_class(table["type"], where, file)
        common = {k: table[k] for k in COMMON_COMPONENT_SCHEMA if k in table and k not in cls.config_schema}
        body = {k: v for k, v in table.items() if k != "type" and k not in common}
        resolved = validate_table(body, cls.config_schema, where, file)
        if hasattr(cls, "check_config"):
            try:
                cls.check_config(name, resolved, file, base_dir)
            except (ArithmeticError, ValueError, TypeError) as exc:  # numpy's LinAlgError is a ValueError
                raise ConfigError(f"its values cannot be used ({type(exc).__name__}: {exc}); allowed: values "
                                  f"within the ranges its documentation gives", file=file, key=where) from None
        if common:
            checked = validate_table(common, COMMON_COMPONENT_SCHEMA, where, file)
            for port, value in checked["inputs"].items():
                if not isinstance(value, (bool, int, float)):
                    raise ConfigError(f"{value!r} is not a number or true/false", file=file,
                                      key=f"{where}.inputs.{port}")
            resolved.update({k: checked[k] for k in common})
        resolved_components[name] = {"type": table["type"], **resolved}
    wiring = validate_table(raw.get("wiring", {}), WIRING_SCHEMA, "wiring", file)
    config = {"scenario": scenario, "components": resolved_components, "wiring": wiring,
              "_file": None if file is None else str(Path(file).resolve()),
              "_dir": str(base_dir)}
    config["_connections"] = (copy.deepcopy(wiring["connections"]),
                              _connections({**config, "_file": file}))
    return config




def _connections(config):
    """The parsed connections; parsed again only if the wiring changed since resolving."""
    raw = config["wiring"]["connections"]
    cached = config.get("_connections")
    if cached is not None and cached[0] == raw:
        return cached[1]
    file = config.get("_file")
    out = []
    for i, item in enumerate(raw):
        try:
            out.append(parse_connection(item, f"wiring.connections[{i}]"))
        except ConfigError as exc:
            raise ConfigError(exc.detail, file=file, key=exc.key) from None
    return out


def check_port_types(components: Mapping[str, Any], connections: list, file: str | None = None) -> None:
    """ConfigError naming both ports unless every connection joins ports of one type class.

    A component's port types are its ``input_types`` / ``output_types`` mappings (an
    FMU's variable types); ports not listed there, and every Python component's, are Real.
    Unknown components and ports are left to the :class:`System`'s wiring check.
    """
    for i, conn in enumerate(connections):
        src, dst = components.get(conn.source[0]), components.get(conn.target[0])
        if src is None or dst is None or conn.source[1] not in src.outputs or conn.target[1] not in dst.inputs:
            continue
        a, b = _port_type(src, "output", conn.source[1]), _port_type(dst, "input", conn.target[1])
        if port_type_class(a) != port_type_class(b):
            raise ConfigError(f"connection {conn}: output {'.'.join(conn.source)} is {a}, input "
                              f"{'.'.join(conn.target)} is {b}; connect ports of one type (real: Real, "
                              f"Float64, Float32; integer: Integer, Int8 ... UInt64; Boolean; "
                              f"Enumeration)", file=file, key=f"wiring.connections[{i}]")


def unconnected_input_values(config: Mapping[str, Any], components: Mapping[str, Any],
                             connections: list) -> dict[tuple[str, str], float]:
    """Values of the unconnected inputs that a component table provides.

    ``inputs = {port = value}`` gives a value; ``use_start = true`` gives every other
    unconnected input of that component the model's start value (``start_value(port)``
    of an FMU).  Inputs without either are left to the :class:`System`, which refuses them.
    ConfigError (file, key) for a value given to a port that is not an input or is
    connected, and for ``use_start`` on a port without a start value.
    """
    file = config.get("_file")
    wired = {conn.target for conn in connections}
    values = {}
    for name, cfg in config["components"].items():
        comp = components[name]
        where = f"components.{name}"
        for port, value in (cfg.get("inputs") or {}).items():
            if port not in comp.inputs:
                raise ConfigError(f"{name} has no input {port!r}; inputs: {', '.join(comp.inputs) or '(none)'}",
                                  file=file, key=f"{where}.inputs.{port}")
            if (name, port) in wired:
                raise ConfigError(f"input {name}.{port} is connected and also given a value; keep one",
                                  file=file, key=f"{where}.inputs.{port}")
            values[(name, port)] = float(value)
        if cfg.get("use_start"):
            for port in comp.inputs:
                if (name, port) in wired or (name, port) in values:
                    continue
                start = getattr(comp, "start_value", lambda _p: None)(port)
                if start is None:
                    raise ConfigError(f"input {name}.{port} is not connected and has no start value; "
                                      f"connect it or give it a value (inputs = {{{port} = ...}})",
                                      file=file, key=f"{where}.use_start")
                values[(name, port)] = float(start)
    return values


def build_system(config: Mapping[str, Any]) -> System:
    """Components and connections of a resolved config as a checked :class:`System`.

    A :class:`~hfcosim.errors.ConfigError` raised while a component builds itself is
    given the config file and the component's key here, so components need not.
    """
    context = BuildContext(config.get("_dir", "."), config.get("_file"))
    components = []
    try:
        for name, cfg in config["components"].items():
            where = f"components.{name}"
            cls = component_class(cfg["type"], where, context.file)
            try:
                components.append(cls.from_config(name, cfg, context))
            except ConfigError as exc:
                if exc.file is not None:
                    raise
                raise ConfigError(exc.detail, file=context.file, key=exc.key or where) from None
            except (ArithmeticError, ValueError, TypeError) as exc:  # numpy's LinAlgError is a ValueError
                raise ConfigError(f"its values cannot be used ({type(exc).__name__}: {exc}); allowed: values "
                                  f"within the ranges its documentation gives", file=context.file,
                                  key=where) from None
        sc = config["scenario"]
        try:
            connections = _connections(config)
            by_name = {c.name: c for c in components}
            check_port_types(by_name, connections, context.file)
            values = unconnected_input_values(config, by_name, connections)
            return System(components, connections, sc["start_time"], sc["stop_time"], sc["step"],
                          sc.get("output_interval"), sc.get("record"), sc.get("algorithm"), values)
        except HfcosimError as exc:  # the wiring checks know ports, not the file
            if getattr(exc, "file", None) is not None or context.file is None:
                raise
            detail = getattr(exc, "detail", str(exc))
            key = getattr(exc, "key", None) or ("scenario" if isinstance(exc, ConfigError) else "wiring")
            raise type(exc)(f"{context.file}: {key}: {detail}") if not isinstance(exc, ConfigError) \
                else ConfigError(detail, file=context.file, key=key) from None
    except BaseException:
        for c in components:
            c.close()
        raise
