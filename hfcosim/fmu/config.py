"""The ``fmu`` component type: an FMU from the package's models or from a file."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from ..config import Field
from ..errors import ConfigError, FMUError
from .files import check_fmu_file
from .component import FMUComponent, _read_model_description, read_model_description_once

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
    ``path`` (an .fmu file, relative to the config file), and ``parameters``.

    Ports
    -----
    The FMU's own: every Real variable of causality ``input`` is an input port and every
    one of causality ``output`` an output port, by its name in modelDescription.xml
    (``hfcosim fmus list`` and each model's README.md list them with units).
    """

    config_schema = {
        "model": Field(str, None, doc="model name from `hfcosim fmus list`"),
        "path": Field(str, None, doc="path of an .fmu file, relative to the config file"),
        "parameters": Field("table", {}, doc="start values of FMU parameters by name"),
        "trusted": Field(bool, False, doc="load a path FMU even from a world-writable place (its code runs)"),
    }

    @classmethod
    def check_config(cls, name: str, cfg: Mapping[str, Any], file: str | None, base_dir: str | Path) -> None:
        """Check parameter names, types and declared min/max against the model description."""
        where = f"components.{name}"
        if ("model" in cfg) == ("path" in cfg):
            raise ConfigError("give exactly one of 'model' and 'path'", file=file, key=where)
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
        params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
        for key, value in cfg["parameters"].items():
            full = f"{where}.parameters.{key}"
            var = params.get(key)
            if var is None:
                raise ConfigError(f"FMU {md.modelName!r} has no parameter {key!r}; parameters: "
                                  f"{', '.join(sorted(params))}", file=file, key=full)
            if var.type in ("Real", "Integer"):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ConfigError(f"{value!r} is not a number", file=file, key=full)
                if not math.isfinite(value):
                    raise ConfigError(f"{value!r} is not finite", file=file, key=full)
                lo = None if var.min is None else float(var.min)
                hi = None if var.max is None else float(var.max)
                if (lo is not None and value < lo) or (hi is not None and value > hi):
                    bounds = " and ".join(b for b in (lo is not None and f">= {lo:g}",
                                                      hi is not None and f"<= {hi:g}") if b)
                    unit = f" {var.unit}" if var.unit else ""
                    raise ConfigError(f"{value!r} is out of range; allowed: {bounds}{unit} "
                                      f"({var.description or key})", file=file, key=full)

    @classmethod
    def from_config(cls, name: str, cfg: Mapping[str, Any], context: BuildContext) -> ConfiguredFMU:
        """The component of a config table already checked by :meth:`check_config`."""
        if "model" in cfg:
            from . import build as fmubuild
            path = fmubuild.fmu_path(cfg["model"])
        else:
            path = Path(cfg["path"])
            path = path if path.is_absolute() else context.base_dir / path
        return cls(name, path, cfg["parameters"])
