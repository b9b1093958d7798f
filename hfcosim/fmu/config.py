"""The ``fmu`` component type: an FMU from the package's models or from a file."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from ..config import Field
from ..errors import ConfigError, FMUError
from .component import (INTERFACES, SOLVERS, FMUComponent, _read_model_description, choose_interface,
                        read_model_description_once, type_class)
from .files import check_fmu_file

if TYPE_CHECKING:
    from ..cosim.registry import BuildContext

__all__ = ["ConfiguredFMU"]


def _read_source_md(path):
    try:
        return read_model_description_once(path)
    except Exception as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from None


class ConfiguredFMU(FMUComponent):
    """FMU component built from a config table.

    Config keys: ``model`` (a model of ``hfcosim fmus list``, built on demand) or
    ``path`` (an .fmu file of FMI 2.0 or 3.0, relative to the config file),
    ``parameters`` (of any type, checked against the model description), ``fmi_version``
    (with ``model``: 2, the default, or 3 for the FMI 3.0 build of the same sources), ``interface``
    (``"co_simulation"`` or ``"model_exchange"``; default: co-simulation where the FMU
    has it), and for model exchange ``solver`` (``"rk4"`` or ``"cvode"``),
    ``solver_step`` and ``tolerance``.

    Ports
    -----
    The FMU's own: every variable of causality ``input`` of type Real / Float64 /
    Float32, Integer / Int8 ... UInt64, Boolean or Enumeration is an input port and every
    such one of causality ``output`` an output port, by its name in modelDescription.xml
    (``hfcosim fmus list`` and each model's README.md list them with units).
    """

    config_schema = {
        "model": Field(str, None, doc="model name from `hfcosim fmus list`"),
        "path": Field(str, None, doc="path of an .fmu file, relative to the config file"),
        "parameters": Field("table", {}, doc="start values of FMU parameters by name"),
        "fmi_version": Field(int, None, choices=(2, 3),
                             doc="with 'model': build the FMI 2.0 (default) or the FMI 3.0 FMU"),
        "interface": Field(str, None, choices=INTERFACES,
                           doc="FMI interface; default co-simulation where the FMU has it"),
        "solver": Field(str, None, choices=SOLVERS, doc="model exchange: the master's integrator (default rk4)"),
        "solver_step": Field(float, None, gt=0.0,
                             doc="model exchange: largest integrator step, s (default: the step)"),
        "tolerance": Field(float, None, gt=0.0, le=0.1,
                           doc="model exchange with cvode: relative tolerance (default 1e-6)"),
        "trusted": Field(bool, False, doc="load a path FMU even from a world-writable place (its code runs)"),
    }

    @classmethod
    def check_config(cls, name: str, cfg: Mapping[str, Any], file: str | None, base_dir: str | Path) -> None:
        """Check parameter names, types and declared min/max against the model description."""
        where = f"components.{name}"
        if ("model" in cfg) == ("path" in cfg):
            raise ConfigError("give exactly one of 'model' and 'path'", file=file, key=where)
        if "fmi_version" in cfg and "model" not in cfg:
            raise ConfigError("fmi_version chooses the build of a 'model'; an FMU file has its own",
                              file=file, key=f"{where}.fmi_version")
        if "model" in cfg:
            from . import build as fmubuild
            models = fmubuild.list_models()
            if cfg["model"] not in models:
                raise ConfigError(f"unknown model {cfg['model']!r}; models: {', '.join(models)}",
                                  file=file, key=f"{where}.model")
            source = fmubuild.source_root() / cfg["model"] / "modelDescription.xml"
        else:
            source = Path(cfg["path"])
            source = source if source.is_absolute() else Path(base_dir) / source
            try:
                check_fmu_file(source, trusted=cfg["trusted"])
            except FMUError as exc:
                raise ConfigError(str(exc), file=file, key=f"{where}.path") from None
        md = _read_model_description(source) if source.suffix == ".fmu" else _read_source_md(source)
        try:
            choose_interface(md, cfg.get("interface"), source)
        except FMUError as exc:
            raise ConfigError(str(exc), file=file, key=f"{where}.interface") from None
        params = {v.name: v for v in md.modelVariables
                  if v.causality in ("parameter", "structuralParameter")}
        for key, value in cfg["parameters"].items():
            full = f"{where}.parameters.{key}"
            var = params.get(key)
            if var is None:
                raise ConfigError(f"FMU {md.modelName!r} has no parameter {key!r}; parameters: "
                                  f"{', '.join(sorted(params))}", file=file, key=full)
            _check_parameter(var, key, value, file, full)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any], context: BuildContext) -> ConfiguredFMU:
        """The component of a config table already checked by :meth:`check_config`."""
        if "model" in cfg:
            from . import build as fmubuild
            path = fmubuild.fmu_path(cfg["model"], cfg.get("fmi_version") or 2)
        else:
            path = Path(cfg["path"])
            path = path if path.is_absolute() else context.base_dir / path
        return cls(name, path, cfg["parameters"], interface=cfg.get("interface"),
                   solver=cfg.get("solver") or "rk4", solver_step=cfg.get("solver_step"),
                   tolerance=cfg.get("tolerance") or 1e-6)


_INT_RANGES = {"Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1),
               "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
               "Integer": (-2**31, 2**31 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}


def _check_parameter(var, key, value, file, full):
    """ConfigError unless ``value`` fits the type, range and items of parameter ``var``."""
    kind = type_class(var.type)
    if kind == "boolean":
        if not isinstance(value, bool):
            raise ConfigError(f"{value!r} is not true or false (Boolean parameter)", file=file, key=full)
        return
    if var.type == "String":
        if not isinstance(value, str):
            raise ConfigError(f"{value!r} is not a string (String parameter)", file=file, key=full)
        return
    if kind not in ("real", "integer", "enumeration"):
        raise ConfigError(f"parameters of type {var.type} cannot be set from a config", file=file, key=full)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{value!r} is not a number ({var.type} parameter)", file=file, key=full)
    if not math.isfinite(value):
        raise ConfigError(f"{value!r} is not finite", file=file, key=full)
    if kind != "real" and value != int(value):
        raise ConfigError(f"{value!r} is not an integer ({var.type} parameter)", file=file, key=full)
    if kind == "enumeration":
        items = getattr(getattr(var, "declaredType", None), "items", None) or []
        allowed = {int(item.value): item.name for item in items}
        if allowed and int(value) not in allowed:
            raise ConfigError(f"{value!r} is not an item of {var.declaredType.name}; allowed: "
                              + ", ".join(f"{v} ({n})" for v, n in sorted(allowed.items())),
                              file=file, key=full)
    lo = None if var.min is None else float(var.min)
    hi = None if var.max is None else float(var.max)
    if kind == "integer":
        type_lo, type_hi = _INT_RANGES.get(var.type, (None, None))
        lo = type_lo if lo is None else max(lo, type_lo)
        hi = type_hi if hi is None else min(hi, type_hi)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bounds = " and ".join(b for b in (lo is not None and f">= {lo:g}",
                                          hi is not None and f"<= {hi:g}") if b)
        unit = f" {var.unit}" if var.unit else ""
        raise ConfigError(f"{value!r} is out of range; allowed: {bounds}{unit} "
                          f"({var.description or key})", file=file, key=full)
