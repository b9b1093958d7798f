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

__all__ = ["load_config", "resolve_config", "build_system", "WIRING_SCHEMA"]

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
        body = {k: v for k, v in table.items() if k != "type"}
        resolved = validate_table(body, cls.config_schema, where, file)
        if hasattr(cls, "check_config"):
            try:
                cls.check_config(name, resolved, file, base_dir)
            except (ArithmeticError, ValueError, TypeError) as exc:  # numpy's LinAlgError is a ValueError
                raise ConfigError(f"its values cannot be used ({type(exc).__name__}: {exc}); allowed: values "
                                  f"within the ranges its documentation gives", file=file, key=where) from None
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
            return System(components, _connections(config), sc["start_time"], sc["stop_time"], sc["step"],
                          sc.get("output_interval"), sc.get("record"))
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
