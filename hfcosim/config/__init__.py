"""Scenario configuration files: schemas and TOML.

A scenario file has three parts::

    [scenario]                  # name, kind, times, recording
    name = "impedance_wall"
    stop_time = 5.0
    step = 1e-3

    [components.arm]            # one table per component; `type` picks the class
    type = "fmu"
    model = "TwoLinkArm"

    [wiring]
    connections = ["arm.x -> wall.x", {from = "a.y", to = "b.u", delay = 1}]

This package owns the *form* of a config: :class:`Field` schemas and
:func:`validate_table` (:mod:`.schema`), reading and writing TOML (:mod:`.toml`).  It
imports nothing of hfcosim but :mod:`hfcosim.errors`; what a component type accepts is
declared by the component, and a whole scenario is resolved by
:func:`hfcosim.cosim.builder.load_config`.
"""

from .schema import MAX_NAME_LENGTH, REQUIRED, SCENARIO_SCHEMA, Field, check_name, validate_table
from .toml import dump_toml, parse_toml, read_toml, set_key

__all__ = ["Field", "REQUIRED", "validate_table", "SCENARIO_SCHEMA", "read_toml", "parse_toml", "dump_toml",
           "set_key", "check_name", "MAX_NAME_LENGTH"]
