"""SSP 1.0 (System Structure and Parameterization) archives in and out.

:func:`load_ssp` turns an ``.ssp`` archive (or a folder or ``.ssd`` file) into a resolved
scenario config: every ``<ssd:Component>`` of the system becomes an ``fmu`` component
(its FMU unpacked from the archive), parameter values come from ``.ssv`` files and
inline ``<ssd:ParameterValues>`` bindings, connections between components become the
wiring, and the ``<ssd:DefaultExperiment>`` gives the start and stop time.  Inputs that
no component drives (system inputs, unconnected inputs) keep the model's start value
(``use_start``), as SSP prescribes; the run records them in metrics.json.

:func:`export_ssp` writes the FMU part of a scenario as an ``.ssp`` archive:
``SystemStructure.ssd``, ``resources/<model>.fmu`` and one ``resources/<component>.ssv``
per FMU with its parameters and given input values.  Python components (controllers,
monitors, ...) cannot travel in an SSP: the FMU ports wired to them become system
connectors, and the returned notes say so.

The communication step travels in the OSP annotation of the default experiment
(``osp:FixedStepAlgorithm baseStepSize``, read by libcosim) and the master algorithm in
an ``org.hfcosim`` annotation.  Imports the core builder and the FMU package.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import xml.etree.ElementTree as ElementTree
import zipfile
from pathlib import Path
from typing import Any, Mapping

from ..cosim.builder import resolve_config
from ..errors import ConfigError
from .component import _read_model_description, port_variables, type_class

__all__ = ["load_ssp", "export_ssp", "SSD_NAMESPACES"]

#: The SSP 1.0 namespaces by their customary prefixes.
SSD_NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
_OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_HFCOSIM = "https://github.com/hfcosim/ssp"
_CONNECTOR_TYPES = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "enumeration": "Enumeration"}


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _children(element, name):
    return [child for child in element if _local(child.tag) == name]


def _child(element, name):
    found = _children(element, name)
    return found[0] if found else None


def _unpack(path: Path) -> Path:
    """The folder holding SystemStructure.ssd: the archive unpacked into the cache, once."""
    if path.is_dir():
        return path
    if path.suffix == ".ssd":
        return path.parent
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"{path}: not an SSP archive (not a zip file)")
    from .build import cache_dir
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    target = cache_dir() / "ssp" / f"{path.stem}-{digest}"
    if not (target / "SystemStructure.ssd").is_file():
        partial = target.with_name(target.name + ".part")
        shutil.rmtree(partial, ignore_errors=True)
        with zipfile.ZipFile(path) as archive:
            for member in archive.namelist():
                if member.startswith("/") or ".." in Path(member).parts:
                    raise ConfigError(f"{path}: unsafe member name {member!r}")
            archive.extractall(partial)
        shutil.rmtree(target, ignore_errors=True)
        partial.rename(target)
    return target


def _ssd_file(path: Path, folder: Path) -> Path:
    ssd = path if path.suffix == ".ssd" else folder / "SystemStructure.ssd"
    if not ssd.is_file():
        raise ConfigError(f"{path}: no SystemStructure.ssd")
    return ssd


def _parameter_values(parameter_set, where):
    """{name: value} of an ssv:ParameterSet element."""
    values = {}
    parameters = _child(parameter_set, "Parameters")
    for parameter in [] if parameters is None else _children(parameters, "Parameter"):
        name = parameter.get("name")
        typed = [child for child in parameter if _local(child.tag) in
                 ("Real", "Integer", "Boolean", "String", "Enumeration")]
        if not typed:
            raise ConfigError(f"{where}: parameter {name!r} has no Real, Integer, Boolean, String "
                              f"or Enumeration value")
        kind, text = _local(typed[0].tag), typed[0].get("value")
        if kind == "Real":
            values[name] = float(text)
        elif kind == "Integer":
            values[name] = int(text)
        elif kind == "Boolean":
            values[name] = text.strip().lower() in ("true", "1")
        else:
            values[name] = text
    return values


def _bindings(component, base: Path, where: str) -> dict[str, Any]:
    """Parameter values of a component from its ParameterBindings (.ssv files and inline)."""
    values: dict[str, Any] = {}
    bindings = _child(component, "ParameterBindings")
    for binding in [] if bindings is None else _children(bindings, "ParameterBinding"):
        if _child(binding, "ParameterMapping") is not None:
            raise ConfigError(f"{where}: ParameterMapping is not supported; give the values by "
                              f"parameter name")
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        if source is not None:
            ssv = base / source
            if not ssv.is_file():
                raise ConfigError(f"{where}: parameter file {source} not found in the archive")
            root = ElementTree.parse(ssv).getroot()
            parameter_set = root if _local(root.tag) == "ParameterSet" else _child(root, "ParameterSet")
        else:
            inline = _child(binding, "ParameterValues")
            parameter_set = None if inline is None else _child(inline, "ParameterSet")
        if parameter_set is None:
            continue
        for name, value in _parameter_values(parameter_set, where).items():
            values[name[len(prefix):] if prefix and name.startswith(prefix) else name] = value
    return values


def _default_experiment(ssd_root):
    """(start, stop, step, algorithm) from the DefaultExperiment and its annotations."""
    experiment = _child(ssd_root, "DefaultExperiment")
    if experiment is None:
        return 0.0, None, None, None
    start = float(experiment.get("startTime", 0.0))
    stop = None if experiment.get("stopTime") is None else float(experiment.get("stopTime"))
    step = algorithm = None
    annotations = _child(experiment, "Annotations")
    for annotation in [] if annotations is None else _children(annotations, "Annotation"):
        for element in annotation.iter():
            if _local(element.tag) == "FixedStepAlgorithm" and element.get("baseStepSize"):
                step = float(element.get("baseStepSize"))
            if _local(element.tag) == "Master":
                algorithm = element.get("algorithm") or algorithm
                step = float(element.get("step")) if element.get("step") else step
    return start, stop, step, algorithm


def _identifier(name: str) -> str:
    text = re.sub(r"\W", "_", name)
    return text if text.isidentifier() else f"c_{text}"


def load_ssp(path: str | Path, step: float | None = None, stop_time: float | None = None,
             algorithm: str | None = None) -> dict[str, Any]:
    """The resolved scenario config of an SSP system.

    Parameters
    ----------
    path : str or Path
        An ``.ssp`` archive, a folder holding ``SystemStructure.ssd``, or an ``.ssd`` file.
    step : float, optional
        Communication step, s; default: the archive's (OSP or hfcosim annotation).
    stop_time : float, optional
        Default: the DefaultExperiment's ``stopTime``.
    algorithm : {"gauss_seidel", "jacobi"}, optional
        Default: the archive's hfcosim annotation, else Gauss-Seidel.

    Returns
    -------
    dict
        As :func:`hfcosim.cosim.builder.resolve_config`; ``scenario.description`` says
        where it came from, ``_ssp_notes`` lists what was left out or defaulted.

    Raises
    ------
    ConfigError
        Naming the archive and the element, for anything the master cannot run (nested
        systems, parameter mappings, transformations on connections, a missing step).
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: SSP file not found")
    folder = _unpack(path)
    ssd = _ssd_file(path, folder)
    try:
        root = ElementTree.parse(ssd).getroot()
    except ElementTree.ParseError as exc:
        raise ConfigError(f"{path}: SystemStructure.ssd is not well-formed XML: {exc}") from None
    if _local(root.tag) != "SystemStructureDescription":
        raise ConfigError(f"{path}: SystemStructure.ssd has no SystemStructureDescription root")
    system = _child(root, "System")
    if system is None:
        raise ConfigError(f"{path}: the SystemStructureDescription has no System")
    start, stop, archive_step, archive_algorithm = _default_experiment(root)
    stop = stop_time if stop_time is not None else stop
    step = step if step is not None else archive_step
    where = f"{path.name}: System {system.get('name')!r}"
    if stop is None:
        raise ConfigError(f"{where}: no DefaultExperiment stopTime; give a stop time")
    if step is None:
        raise ConfigError(f"{where}: the archive gives no communication step (no osp:FixedStepAlgorithm "
                          f"baseStepSize); give one (hfcosim run FILE.ssp --step H)")
    notes: list[str] = []
    components: dict[str, dict[str, Any]] = {}
    names: dict[str, str] = {}
    elements = _child(system, "Elements")
    for element in [] if elements is None else list(elements):
        kind, name = _local(element.tag), element.get("name")
        at = f"{where}, element {name!r}"
        if kind == "System":
            raise ConfigError(f"{at}: nested systems are not supported")
        if kind == "SignalDictionaryReference":
            raise ConfigError(f"{at}: signal dictionaries are not supported")
        if kind != "Component":
            continue
        source = element.get("source", "")
        if element.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary" \
                or not source.endswith(".fmu"):
            raise ConfigError(f"{at}: only FMU components are supported (source {source!r})")
        fmu = folder / source
        if not fmu.is_file():
            raise ConfigError(f"{at}: {source} is not in the archive")
        key = _identifier(name)
        if key != name:
            notes.append(f"component {name!r} is named {key!r} (names must be identifiers)")
        names[name] = key
        md = _read_model_description(fmu)
        inputs = {v.name for v in port_variables(md)[0]}
        values = _bindings(element, ssd.parent, at)
        table: dict[str, Any] = {"type": "fmu", "path": str(fmu), "use_start": True,
                                 "parameters": {k: v for k, v in values.items() if k not in inputs}}
        given = {k: v for k, v in values.items() if k in inputs}
        if given:
            table["inputs"] = given
        components[key] = table
    if not components:
        raise ConfigError(f"{where}: no FMU components")
    connections = []
    listed = _child(system, "Connections")
    for connection in [] if listed is None else _children(listed, "Connection"):
        a, b = connection.get("startElement"), connection.get("endElement")
        text = f"{a or '(system)'}.{connection.get('startConnector')} -> {b or '(system)'}." \
               f"{connection.get('endConnector')}"
        if _child(connection, "LinearTransformation") is not None or \
                _child(connection, "BooleanMappingTransformation") is not None or \
                _child(connection, "IntegerMappingTransformation") is not None or \
                _child(connection, "EnumerationMappingTransformation") is not None:
            raise ConfigError(f"{where}: connection {text}: transformations on connections are not "
                              f"supported")
        if not a or not b:
            notes.append(f"connection {text} joins a system connector: the component's input keeps "
                         f"its start value, the output is recorded")
            continue
        if a not in names or b not in names:
            raise ConfigError(f"{where}: connection {text} names an unknown component")
        connections.append(f"{names[a]}.{connection.get('startConnector')} -> "
                           f"{names[b]}.{connection.get('endConnector')}")
    scenario = {"name": _identifier(system.get("name") or path.stem), "start_time": start,
                "stop_time": stop, "step": step,
                "description": f"SSP system {system.get('name')!r} from {path.name}"}
    chosen = algorithm or archive_algorithm
    if chosen:
        scenario["algorithm"] = chosen
    raw = {"scenario": scenario, "components": components, "wiring": {"connections": connections}}
    config = resolve_config(raw, file=str(path), base_dir=folder)
    config["_ssp_notes"] = notes
    return config


def _component_fmu(name: str, cfg: Mapping[str, Any], base_dir: Path) -> Path:
    if "model" in cfg:
        from . import build as fmubuild
        return fmubuild.fmu_path(cfg["model"], cfg.get("fmi_version") or 2)
    path = Path(cfg["path"])
    return path if path.is_absolute() else base_dir / path


def _ssv(name: str, values: Mapping[str, Any]) -> str:
    ns = SSD_NAMESPACES
    ElementTree.register_namespace("ssv", ns["ssv"])
    root = ElementTree.Element(f"{{{ns['ssv']}}}ParameterSet", {"version": "1.0", "name": name})
    parameters = ElementTree.SubElement(root, f"{{{ns['ssv']}}}Parameters")
    for key, value in values.items():
        parameter = ElementTree.SubElement(parameters, f"{{{ns['ssv']}}}Parameter", {"name": key})
        if isinstance(value, bool):
            kind, text = "Boolean", "true" if value else "false"
        elif isinstance(value, int):
            kind, text = "Integer", str(value)
        elif isinstance(value, float):
            kind, text = "Real", repr(value)
        else:
            kind, text = "String", str(value)
        ElementTree.SubElement(parameter, f"{{{ns['ssv']}}}{kind}", {"value": text})
    ElementTree.indent(root, "  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ElementTree.tostring(root, encoding="unicode") + "\n"


def export_ssp(config: Mapping[str, Any], output: str | Path) -> list[str]:
    """Write the FMU components of a resolved config as an SSP 1.0 archive.

    Parameters
    ----------
    config : mapping
        A resolved scenario config (:func:`hfcosim.cosim.builder.load_config`).
    output : str or Path
        The ``.ssp`` file to write (replaced atomically).

    Returns
    -------
    list of str
        Notes: the Python components left out and the system connectors their ports became,
        delays dropped (SSP connections have none).
    """
    output = Path(output)
    base_dir = Path(config.get("_dir", "."))
    ns = SSD_NAMESPACES
    for prefix, uri in (*ns.items(), ("osp", _OSP), ("hfcosim", _HFCOSIM)):
        ElementTree.register_namespace(prefix, uri)

    def d(tag):
        return f"{{{ns['ssd']}}}{tag}"

    def c(tag):
        return f"{{{ns['ssc']}}}{tag}"

    sc = config["scenario"]
    fmus = {name: cfg for name, cfg in config["components"].items() if cfg["type"] == "fmu"}
    if not fmus:
        raise ConfigError("the scenario has no FMU components to export", file=config.get("_file"))
    others = {name: cfg["type"] for name, cfg in config["components"].items() if name not in fmus}
    notes: list[str] = []
    root = ElementTree.Element(d("SystemStructureDescription"), {"version": "1.0", "name": sc["name"],
                                                                 "generationTool": "hfcosim"})
    system = ElementTree.SubElement(root, d("System"), {"name": sc["name"],
                                                        "description": sc.get("description", "")})
    system_connectors = ElementTree.SubElement(system, d("Connectors"))
    elements = ElementTree.SubElement(system, d("Elements"))
    connections = ElementTree.SubElement(system, d("Connections"))
    resources: dict[Path, str] = {}
    ssv_files: dict[str, str] = {}
    port_types: dict[tuple[str, str], str] = {}
    for name, cfg in fmus.items():
        fmu = _component_fmu(name, cfg, base_dir)
        md = _read_model_description(fmu)
        if fmu not in resources:
            stem = md.modelName if f"resources/{md.modelName}.fmu" not in resources.values() else name
            resources[fmu] = f"resources/{stem}.fmu"
        component = ElementTree.SubElement(elements, d("Component"), {
            "name": name, "type": "application/x-fmu-sharedlibrary", "source": resources[fmu]})
        connectors = ElementTree.SubElement(component, d("Connectors"))
        inputs, outputs = port_variables(md)
        for kind, variables in (("input", inputs), ("output", outputs)):
            for var in variables:
                cls = type_class(var.type)
                port_types[(name, var.name)] = cls
                connector = ElementTree.SubElement(connectors, d("Connector"), {"name": var.name, "kind": kind})
                ElementTree.SubElement(connector, c(_CONNECTOR_TYPES[cls]))
        values = {**cfg.get("parameters", {}), **cfg.get("inputs", {})}
        if values:
            ssv_files[f"resources/{name}.ssv"] = _ssv(f"{name} parameters", values)
            bindings = ElementTree.SubElement(component, d("ParameterBindings"))
            ElementTree.SubElement(bindings, d("ParameterBinding"), {"source": f"resources/{name}.ssv"})
    from ..cosim.builder import _connections
    exposed: dict[str, str] = {}

    def system_connector(comp, port, kind):
        label = f"{comp}.{port}"
        if label not in exposed:
            exposed[label] = kind
            connector = ElementTree.SubElement(system_connectors, d("Connector"), {"name": label, "kind": kind})
            ElementTree.SubElement(connector, c(_CONNECTOR_TYPES[port_types[(comp, port)]]))
        return label

    fed_by_python: dict[str, list[str]] = {}
    for conn in _connections(config):
        (a, p), (b, q) = conn.source, conn.target
        if conn.delay:
            notes.append(f"connection {conn}: SSP connections have no delay; exported without it")
        if a in fmus and b in fmus:
            ElementTree.SubElement(connections, d("Connection"), {
                "startElement": a, "startConnector": p, "endElement": b, "endConnector": q})
        elif a in fmus:
            label = system_connector(a, p, "output")
            ElementTree.SubElement(connections, d("Connection"), {
                "startElement": a, "startConnector": p, "endConnector": label})
            fed_by_python.setdefault(b, []).append(label)
        elif b in fmus:
            label = system_connector(b, q, "input")
            ElementTree.SubElement(connections, d("Connection"), {
                "startConnector": label, "endElement": b, "endConnector": q})
            fed_by_python.setdefault(a, []).append(label)
    for name, kind in others.items():
        ports = ", ".join(sorted(set(fed_by_python.get(name, [])))) or "none"
        notes.append(f"{name} ({kind}) is a Python component and is not in the archive; the FMU ports "
                     f"it was wired to are system connectors: {ports}")
    if not len(system_connectors):
        system.remove(system_connectors)
    if not len(connections):
        system.remove(connections)
    experiment = ElementTree.SubElement(root, d("DefaultExperiment"), {
        "startTime": repr(float(sc["start_time"])), "stopTime": repr(float(sc["stop_time"]))})
    annotations = ElementTree.SubElement(experiment, d("Annotations"))
    osp = ElementTree.SubElement(annotations, c("Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ElementTree.SubElement(osp, f"{{{_OSP}}}Algorithm")
    ElementTree.SubElement(algorithm, f"{{{_OSP}}}FixedStepAlgorithm", {"baseStepSize": repr(float(sc["step"]))})
    ours = ElementTree.SubElement(annotations, c("Annotation"), {"type": "org.hfcosim"})
    ElementTree.SubElement(ours, f"{{{_HFCOSIM}}}Master", {
        "algorithm": sc.get("algorithm") or "gauss_seidel", "step": repr(float(sc["step"]))})
    ElementTree.indent(root, "  ")
    ssd = '<?xml version="1.0" encoding="UTF-8"?>\n' + ElementTree.tostring(root, encoding="unicode") + "\n"
    output.parent.mkdir(parents=True, exist_ok=True)
    partial = output.with_name(output.name + ".part")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", ssd)
        for fmu, member in resources.items():
            archive.write(fmu, member)
        for member, text in ssv_files.items():
            archive.writestr(member, text)
    partial.replace(output)
    return notes
