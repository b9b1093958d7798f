"""HIL configs: a direct scenario, the hal system and the mapping between them.

A HIL config references a direct co-simulation config and says how the plant meets the
CAN devices and how the controller meets the host::

    scenario = "../ch4/case4_pric_errors.toml"   # the direct scenario, relative to this file
    # extends = "other_hil.toml"                  # optional: start from another HIL config

    [hil]                        # runner settings (HIL_SCHEMA)
    mode = "lockstep"            # default of `hfcosim hil`; --mode overrides
    log = "can.asc"              # CAN log in the run folder (.asc or .blf)

    [hal]                        # the hal system table (docs/hal.md), for host and emulators
    rate_hz = 1000.0             # must be 1 / scenario.step: one control cycle per macro step
    [hal.bus]
    interface = "virtual"
    [hal.devices.joint1]
    type = "motor_driver"
    node_id = 1
    effort_limits = [-50.0, 50.0]

    [devices.joint1]             # what each emulated device samples from the plant / drives
    position = "arm.q1"          # plant output, or a number
    velocity = "arm.qd1"
    effort = "arm.tau1"          # plant input driven by the driver's applied effort
    [devices.ft]
    force = ["wall.fx", "wall.fy", 0.0]
    moment = [0.0, 0.0, 0.0]

    [controller]                 # controller ports <- device states, -> device commands
    connections = ["joint1.position -> ctrl.q1", "ft.force_x -> ctrl.fx",
                   "ctrl.tau1 -> joint1.command"]

    [faults]                     # optional fault injection (hal.faults), for rehearsal
    enabled = true
    seed = 7
    [[faults.inject]]
    kind = "drop"
    device = "ft"
    rate = 0.5
    start_cycle = 100
    duration = 20

Device quantities a controller can read: motor drivers ``position`` (rad), ``velocity``
(rad/s), ``effort`` (measured, N m or N), ``valid`` and ``fault`` (0/1); F/T sensors
``force_x`` ... ``force_z`` (N), ``moment_x`` ... ``moment_z`` (N m) and ``valid``, all in
the sensor frame; both ``sample_cycle`` (host cycle of the latest sample: it changes with
every new sample and jumps over lost ones).  A driver takes ``command`` (N m for a joint,
N for a winch).

``[hil] replace`` names components of the direct scenario that *model* a device (a
simulated F/T sensor): the HIL run leaves them out and their consumers must read the
device instead.  ``[hil] direct_signals`` lists plant outputs the controller side may read
without a device (a known, constant configuration); anything else the controller reads
from the plant must come over the bus.

:func:`load_hil_config` checks the file (keys, the hal table, the fault table, names);
:func:`check_against_system` checks the mapping against the ports of the built direct
system, before t = 0.  Every error is a :class:`~hfcosim.hil.errors.HILConfigError`
naming the file and the key.
"""

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from ..config import Field, validate_table
from ..cosim.builder import load_config
from .errors import HILConfigError, from_hal_error

__all__ = ["HIL_SCHEMA", "MOTOR_QUANTITIES", "FT_QUANTITIES", "HILConfig", "load_hil_config",
           "parse_hil_config", "check_against_system", "BRIDGE_NAMES"]

TOP_KEYS = ("scenario", "extends", "hil", "hal", "devices", "controller", "faults")

HIL_SCHEMA = {
    "name": Field(str, None, doc="run name (run folder, metrics); default 'hil_<scenario name>'"),
    "mode": Field(str, "lockstep", choices=("lockstep", "realtime"),
                  doc="default mode of `hfcosim hil` and `hfcosim control`"),
    "log": Field(str, "can.asc", doc="CAN log file in the run folder, .asc or .blf"),
    "stop_time": Field(float, None, doc="replaces the scenario's stop time, s"),
    "deadline_us": Field(float, None, gt=0.0, doc="cycle deadline from the cycle's release to "
                         "the command frames, us; default the control period"),
    "virtual_bus": Field(str, "loopback", choices=("loopback", "python-can"),
                         doc="bus used for interface 'virtual' in one process"),
    "on_command_out_of_range": Field(str, "clamp", choices=("clamp", "safe_state"),
                                     doc="a controller command outside effort_limits is clamped "
                                         "(and counted) or puts the actuators in the safe state"),
    "recover_after_cycles": Field(int, 0, ge=0, doc="leave the safe state after this many "
                                  "cycles with every device valid (fault reset sent); 0: stay"),
    "spin_us": Field(float, None, ge=0.0, doc="realtime: sleep until this long before each release, "
                     "then busy-wait, us; default: busy-wait the whole time between cycles (no sleep)"),
    "realtime_priority": Field(int, 0, ge=0, le=99, doc="realtime: SCHED_FIFO priority of the "
                               "run (Linux, needs CAP_SYS_NICE); 0: normal scheduling"),
    "cpus": Field("vector", None, doc="realtime: CPU affinity of the run, e.g. [1]"),
    "freeze_gc": Field(bool, True, doc="realtime: freeze and disable Python's cyclic garbage "
                       "collector during the run"),
    "read_timeout_s": Field(float, None, gt=0.0, doc="separate processes: how long the host "
                            "waits for a cycle's frames; default half the period in realtime, "
                            "0.05 s in lockstep"),
    "startup_timeout_s": Field(float, 10.0, gt=0.0, doc="separate processes: how long the host "
                               "waits for every device to answer, s"),
    "sync_timeout_s": Field(float, 10.0, gt=0.0, doc="emulate: the run stops when no SYNC "
                            "arrives for this long, s"),
    "command_timeout_s": Field(float, 0.5, gt=0.0, doc="emulate: how long the plant waits for "
                               "a cycle's command frames before stepping with the held ones, s"),
    "seed": Field(int, None, ge=0, doc="noise seed of emulated devices without their own seed"),
    "replace": Field("strings", [], doc="components of the direct scenario that model a device (a "
                     "simulated sensor); they are left out and their consumers read the device"),
    "direct_signals": Field("strings", [], doc="plant outputs 'component.port' the controller side "
                            "may read without a device (known configuration not carried on the bus); "
                            "one-process runs only"),
}

FAULTS_SCHEMA = {
    "enabled": Field(bool, True, doc="inject the faults listed in [[faults.inject]]"),
    "seed": Field(int, 0, ge=0, doc="seed of the fault injector"),
    "inject": Field("list", [], doc="fault tables (hal.faults: kind, device, start_cycle, ...)"),
}

MOTOR_QUANTITIES = ("position", "velocity", "effort", "valid", "fault", "sample_cycle")
FT_QUANTITIES = ("force_x", "force_y", "force_z", "moment_x", "moment_y", "moment_z", "valid", "sample_cycle")
#: The bridge components the runner adds (their names must be free in the scenario).
BRIDGE_NAMES = ("hil_in", "hil_out", "hil_plant")

_DRIVER_KEYS = ("position", "velocity", "effort")
_SENSOR_KEYS = ("force", "moment")


@dataclass(frozen=True)
class Sample:
    """What an emulated device measures on one axis: a plant output or a constant."""

    component: str = None
    port: str = None
    value: float = 0.0

    @property
    def signal(self):
        """``"component.port"``, or None for a constant."""
        return None if self.component is None else f"{self.component}.{self.port}"

    def __str__(self):
        return self.signal or repr(self.value)


@dataclass(frozen=True)
class DriverMap:
    """Plant side of a motor driver: sampled position and velocity, driven plant input."""

    name: str
    position: Sample
    velocity: Sample
    effort: tuple = None      # (component, input port) or None


@dataclass(frozen=True)
class SensorMap:
    """Plant side of an F/T sensor: six sampled axes (force N, moment N m, sensor frame)."""

    name: str
    force: tuple
    moment: tuple


@dataclass(frozen=True)
class Read:
    """Controller input fed by a device quantity: ``device.quantity -> component.port``."""

    device: str
    quantity: str
    target: tuple

    def __str__(self):
        return f"{self.device}.{self.quantity} -> {'.'.join(self.target)}"


@dataclass(frozen=True)
class Write:
    """Device command from a controller output: ``component.port -> device.command``."""

    source: tuple
    device: str

    def __str__(self):
        return f"{'.'.join(self.source)} -> {self.device}.command"


@dataclass
class HILConfig:
    """A validated HIL config (see the module documentation).

    Attributes
    ----------
    file : str
        The HIL config file (None for a dict).
    scenario_file : str
        The direct scenario file.
    scenario : dict
        The resolved direct scenario config (:func:`hfcosim.config.load_config`).
    run : dict
        The resolved ``[hil]`` table.
    hal : dict
        The hal system table as written.
    system : hal.devices.SystemConfig
        The parsed hal system.
    drivers, sensors : dict of str to DriverMap / SensorMap
        Plant mapping of every hal device (devices without a ``[devices]`` table sample
        zero / a plant at rest).
    reads : list of Read
    writes : list of Write
    faults : dict or None
        ``{"seed", "faults"}`` for :class:`hal.FaultInjector`, None when disabled or absent.
    raw : dict
        The merged TOML document (after ``extends``).
    """

    file: str
    scenario_file: str
    scenario: dict
    run: dict
    hal: dict
    system: object
    drivers: dict
    sensors: dict
    reads: list
    writes: list
    faults: dict
    raw: dict = field(repr=False, default_factory=dict)

    @property
    def name(self):
        """Run name."""
        return self.run.get("name") or f"hil_{self.scenario['scenario']['name']}"

    @property
    def step(self):
        """Control period = scenario step, s."""
        return float(self.scenario["scenario"]["step"])

    def error(self, message, key):
        """A HILConfigError for ``key`` of this file."""
        return HILConfigError(message, file=self.file, key=key)

    def plant_components(self):
        """Components the devices sample or drive (the plant side)."""
        names = []
        for d in self.drivers.values():
            for s in (d.position, d.velocity):
                if s.component:
                    names.append(s.component)
            if d.effort:
                names.append(d.effort[0])
        for s in self.sensors.values():
            names.extend(a.component for a in s.force + s.moment if a.component)
        return list(dict.fromkeys(names))

    def controller_components(self):
        """Components that read device states or command devices (the controller side)."""
        names = [r.target[0] for r in self.reads] + [w.source[0] for w in self.writes]
        return list(dict.fromkeys(names))

    def sampled_signals(self):
        """Distinct plant outputs sampled by the emulators, as ``(component, port)``."""
        out = []
        for d in self.drivers.values():
            out += [(s.component, s.port) for s in (d.position, d.velocity) if s.component]
        for s in self.sensors.values():
            out += [(a.component, a.port) for a in s.force + s.moment if a.component]
        return list(dict.fromkeys(out))


# -- loading ---------------------------------------------------------------------------

def _read_toml(path, key=None, referrer=None):
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise HILConfigError("file not found", file=referrer or path, key=key) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise HILConfigError(f"cannot read {path}: {exc}", file=referrer or path, key=key) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise HILConfigError(f"not valid TOML: {exc}", file=path) from None


def _merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _resolve_extends(raw, path, seen=()):
    ext = raw.get("extends")
    if ext is None:
        return raw
    if not isinstance(ext, str):
        raise HILConfigError(f"{ext!r} is not a file name", file=path, key="extends")
    base_path = (Path(path).parent / ext).resolve()
    if base_path in seen:
        raise HILConfigError(f"extends {ext!r} makes a cycle", file=path, key="extends")
    base = _resolve_extends(_read_toml(base_path, "extends", path), base_path, seen + (base_path,))
    # the base's scenario path is relative to the base file
    if isinstance(base.get("scenario"), str) and "scenario" not in raw:
        base["scenario"] = str((base_path.parent / base["scenario"]).resolve())
    merged = _merge(base, {k: v for k, v in raw.items() if k != "extends"})
    return merged


def load_hil_config(path, stop_time=None, overrides=None):
    """Load and validate a HIL config file.

    Parameters
    ----------
    path : str or Path
    stop_time : float, optional
        Replaces the scenario's stop time (and ``[hil] stop_time``), s.
    overrides : dict, optional
        Tables merged over the file's (e.g. ``{"hal": {"bus": {"interface": "remote"}}}``).

    Returns
    -------
    HILConfig
    """
    path = Path(path).resolve()
    raw = _resolve_extends(_read_toml(path), path, (path,))
    if overrides:
        raw = _merge(raw, overrides)
    return parse_hil_config(raw, file=str(path), base_dir=path.parent, stop_time=stop_time)


def _signal(text, key, file, what="plant output"):
    parts = text.strip().split(".") if isinstance(text, str) else []
    if len(parts) != 2 or not all(parts):
        raise HILConfigError(f"{text!r} is not a {what} written 'component.port'", file=file, key=key)
    return tuple(parts)


def _sample(value, key, file):
    if isinstance(value, bool):
        raise HILConfigError(f"{value!r} is neither a plant output 'component.port' nor a number",
                             file=file, key=key)
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise HILConfigError(f"{value!r} is not finite", file=file, key=key)
        return Sample(value=float(value))
    if isinstance(value, str):
        comp, port = _signal(value, key, file)
        return Sample(comp, port)
    raise HILConfigError(f"{value!r} is neither a plant output 'component.port' nor a number",
                         file=file, key=key)


def _parse_connection(item, key, file):
    if not isinstance(item, str) or item.count("->") != 1:
        raise HILConfigError(f"{item!r} must be written 'device.quantity -> component.port' or "
                             f"'component.port -> device.command'", file=file, key=key)
    src, dst = (s.strip() for s in item.split("->"))
    return _signal(src, key, file, "port"), _signal(dst, key, file, "port")


def parse_hil_config(raw, file=None, base_dir=".", stop_time=None):
    """Validate a parsed HIL document (see :func:`load_hil_config`)."""
    from hal.devices import FTSensorConfig, parse_system_config
    from hal.errors import HalError
    from hal.faults import FaultInjector

    base_dir = Path(base_dir)
    unknown = sorted(set(raw) - set(TOP_KEYS))
    if unknown:
        raise HILConfigError(f"unknown top-level key(s) {', '.join(unknown)}; allowed: "
                             f"{', '.join(TOP_KEYS)}", file=file, key=unknown[0])
    # -- the direct scenario
    scen = raw.get("scenario")
    if not isinstance(scen, str):
        raise HILConfigError("needs scenario = \"path/to/direct_scenario.toml\" (relative to this "
                             "file)", file=file, key="scenario")
    scenario_file = (base_dir / scen).resolve()
    if not scenario_file.is_file():
        raise HILConfigError(f"scenario file {scen!r} not found (looked at {scenario_file})",
                             file=file, key="scenario")
    scenario = load_config(scenario_file)
    run = validate_table(raw.get("hil", {}), HIL_SCHEMA, "hil", file)
    if stop_time is not None:
        run["stop_time"] = float(stop_time)
    sc = scenario["scenario"]
    if run.get("stop_time") is not None:
        if not run["stop_time"] >= sc["start_time"] + sc["step"] * (1 - 1e-9):
            raise HILConfigError(f"stop_time {run['stop_time']} must be at least one step "
                                 f"({sc['step']} s) after the start time {sc['start_time']} s",
                                 file=file, key="hil.stop_time")
        sc["stop_time"] = run["stop_time"]
    if Path(run["log"]).suffix.lower() not in (".asc", ".blf") or Path(run["log"]).name != run["log"]:
        raise HILConfigError(f"log {run['log']!r} must be a file name ending in .asc or .blf",
                             file=file, key="hil.log")
    taken = [b for b in BRIDGE_NAMES if b in scenario["components"]]
    if taken:
        raise HILConfigError(f"the scenario uses the name(s) {', '.join(taken)} that the HIL runner "
                             f"gives its bridge components; rename them", file=str(scenario_file),
                             key=f"components.{taken[0]}")
    # -- the hal system
    hal_table = raw.get("hal")
    if not isinstance(hal_table, dict):
        raise HILConfigError("needs a [hal] table: the hal system (rate_hz, bus, devices)", file=file,
                             key="hal")
    try:
        system = parse_system_config(hal_table)
    except HalError as exc:
        raise from_hal_error(exc, file, "hal") from None
    if not system.devices:
        raise HILConfigError("the hal system has no devices", file=file, key="hal.devices")
    rate = system.rate_hz
    if abs(rate * sc["step"] - 1.0) > 1e-9:
        raise HILConfigError(f"rate_hz {rate:g} Hz must be 1 / scenario.step = {1.0 / sc['step']:g} Hz "
                             f"(one control cycle per macro step of {scenario_file.name})", file=file,
                             key="hal.rate_hz")
    by_name = {d.name: d for d in system.devices}
    clash = sorted(set(by_name) & (set(scenario["components"]) | set(BRIDGE_NAMES)))
    if clash:
        raise HILConfigError(f"device name {clash[0]!r} is also a component of the scenario; "
                             f"device and component names must differ", file=file, key="hal.devices")
    # -- plant mapping
    devices = raw.get("devices", {})
    if not isinstance(devices, dict):
        raise HILConfigError("must be a table of [devices.NAME] tables", file=file, key="devices")
    drivers, sensors = {}, {}
    for name, table in devices.items():
        key = f"devices.{name}"
        if name not in by_name:
            raise HILConfigError(f"no hal device {name!r}; devices: {', '.join(by_name)}", file=file,
                                 key=key)
        if not isinstance(table, dict):
            raise HILConfigError("must be a table", file=file, key=key)
    for name, dev in by_name.items():
        key = f"devices.{name}"
        table = devices.get(name, {})
        is_ft = isinstance(dev, FTSensorConfig)
        allowed = _SENSOR_KEYS if is_ft else _DRIVER_KEYS
        bad = sorted(set(table) - set(allowed))
        if bad:
            raise HILConfigError(f"unknown key(s) {', '.join(bad)} for a {dev.type}; allowed: "
                                 f"{', '.join(allowed)}", file=file, key=f"{key}.{bad[0]}")
        if is_ft:
            axes = {}
            for part in _SENSOR_KEYS:
                vec = table.get(part, [0.0, 0.0, 0.0])
                if not isinstance(vec, list) or len(vec) != 3:
                    raise HILConfigError(f"{vec!r} is not 3 entries (x, y, z: plant outputs "
                                         f"'component.port' or numbers)", file=file, key=f"{key}.{part}")
                axes[part] = tuple(_sample(v, f"{key}.{part}[{i}]", file) for i, v in enumerate(vec))
            sensors[name] = SensorMap(name, axes["force"], axes["moment"])
        else:
            effort = table.get("effort")
            if effort is not None:
                effort = _signal(effort, f"{key}.effort", file, "plant input")
            drivers[name] = DriverMap(name, _sample(table.get("position", 0.0), f"{key}.position", file),
                                      _sample(table.get("velocity", 0.0), f"{key}.velocity", file), effort)
    driven = {}
    for d in drivers.values():
        if d.effort is not None:
            if d.effort in driven:
                raise HILConfigError(f"plant input {'.'.join(d.effort)} is driven by {driven[d.effort]} "
                                     f"and {d.name}", file=file, key=f"devices.{d.name}.effort")
            driven[d.effort] = d.name
    # -- controller mapping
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
    reads, writes, read_targets, commanded = [], [], {}, {}
    for i, item in enumerate(conns):
        key = f"controller.connections[{i}]"
        src, dst = _parse_connection(item, key, file)
        if src[0] in by_name and dst[0] in by_name:
            raise HILConfigError(f"{item!r} connects two devices", file=file, key=key)
        if src[0] in by_name:
            dev = by_name[src[0]]
            allowed = FT_QUANTITIES if isinstance(dev, FTSensorConfig) else MOTOR_QUANTITIES
            if src[1] not in allowed:
                raise HILConfigError(f"{dev.type} {dev.name!r} has no quantity {src[1]!r}; quantities: "
                                     f"{', '.join(allowed)}", file=file, key=key)
            if dst[0] not in scenario["components"]:
                raise HILConfigError(f"no component {dst[0]!r} in the scenario; components: "
                                     f"{', '.join(scenario['components'])}", file=file, key=key)
            if dst in read_targets:
                raise HILConfigError(f"input {'.'.join(dst)} is fed twice: by {read_targets[dst]} and "
                                     f"{item!r}", file=file, key=key)
            read_targets[dst] = item
            reads.append(Read(src[0], src[1], dst))
        elif dst[0] in by_name:
            dev = by_name[dst[0]]
            if isinstance(dev, FTSensorConfig) or dst[1] != "command":
                raise HILConfigError(f"{'.'.join(dst)} cannot be written; only motor drivers take "
                                     f"'<driver>.command'", file=file, key=key)
            if src[0] not in scenario["components"]:
                raise HILConfigError(f"no component {src[0]!r} in the scenario; components: "
                                     f"{', '.join(scenario['components'])}", file=file, key=key)
            if dst[0] in commanded:
                raise HILConfigError(f"driver {dst[0]!r} is commanded twice: by {commanded[dst[0]]} "
                                     f"and {item!r}", file=file, key=key)
            commanded[dst[0]] = item
            writes.append(Write(src, dst[0]))
        else:
            raise HILConfigError(f"{item!r} names no hal device on either side; devices: "
                                 f"{', '.join(by_name)}", file=file, key=key)
    if not reads and not writes:
        raise HILConfigError("no controller connections: the controller would not talk to any "
                             "device", file=file, key="controller.connections")
    for d in drivers.values():
        if d.effort is not None and d.name not in commanded:
            raise HILConfigError(f"driver {d.name!r} drives {'.'.join(d.effort)} but no controller "
                                 f"output commands it (add 'ctrl.<port> -> {d.name}.command')",
                                 file=file, key=f"devices.{d.name}.effort")
    # -- faults
    faults = None
    ftable = raw.get("faults")
    if ftable is not None:
        ftable = validate_table(ftable, FAULTS_SCHEMA, "faults", file)
        try:
            injector = FaultInjector({"seed": ftable["seed"], "faults": ftable["inject"]})
            injector.check_devices(by_name)
        except HalError as exc:
            err = from_hal_error(exc, file, "faults")
            if err.key:
                err = HILConfigError(err.detail, file=file,
                                     key=err.key.replace("faults.faults[", "faults.inject["))
            raise err from None
        if ftable["enabled"] and ftable["inject"]:
            faults = {"seed": ftable["seed"], "faults": ftable["inject"]}
    for i, name in enumerate(run["replace"]):
        if name not in scenario["components"]:
            raise HILConfigError(f"no component {name!r} in the scenario; components: "
                                 f"{', '.join(scenario['components'])}", file=file, key=f"hil.replace[{i}]")
    for i, text in enumerate(run["direct_signals"]):
        comp, _ = _signal(text, f"hil.direct_signals[{i}]", file)
        if comp not in scenario["components"]:
            raise HILConfigError(f"no component {comp!r} in the scenario", file=file,
                                 key=f"hil.direct_signals[{i}]")
    cfg = HILConfig(file=file, scenario_file=str(scenario_file), scenario=scenario, run=run,
                    hal=hal_table, system=system, drivers=drivers, sensors=sensors, reads=reads,
                    writes=writes, faults=faults, raw=raw)
    plant, control = set(cfg.plant_components()), set(cfg.controller_components())
    for i, name in enumerate(run["replace"]):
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
        if comp not in scenario["components"]:
            raise HILConfigError(f"no component {comp!r} in the scenario; components: "
                                 f"{', '.join(scenario['components'])}", file=file, key="devices")
    return cfg


# -- checks against the built direct system ------------------------------------------------

def _direct_sources(config):
    from ..cosim.master import parse_connection
    out = {}
    for i, c in enumerate(config["wiring"]["connections"]):
        conn = parse_connection(c, f"wiring.connections[{i}]")
        out[conn.target] = conn
    return out


def check_against_system(cfg, system):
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
                                 f"{', '.join(comps[comp].outputs)}", file=file, key=f"hil.direct_signals[{i}]")

    def need(comp, port, kind, key):
        c = comps.get(comp)
        if c is None:
            raise HILConfigError(f"no component {comp!r} in the scenario", file=file, key=key)
        ports = c.outputs if kind == "output" else c.inputs
        if port not in ports:
            raise HILConfigError(f"component {comp!r} has no {kind} {port!r}; {kind}s: "
                                 f"{', '.join(ports) or '(none)'}", file=file, key=key)

    for d in cfg.drivers.values():
        for q in ("position", "velocity"):
            s = getattr(d, q)
            if s.component:
                need(s.component, s.port, "output", f"devices.{d.name}.{q}")
        if d.effort:
            need(*d.effort, "input", f"devices.{d.name}.effort")
    for s in cfg.sensors.values():
        for part in ("force", "moment"):
            for i, a in enumerate(getattr(s, part)):
                if a.component:
                    need(a.component, a.port, "output", f"devices.{s.name}.{part}[{i}]")
    by_read = {}
    for i, r in enumerate(cfg.reads):
        key = f"controller.connections ({r})"
        need(*r.target, "input", key)
        by_read[r.target] = r
        sample = _sample_of(cfg, r)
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
        d = cfg.drivers.get(w.device)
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


def _sample_of(cfg, read):
    """The plant sample behind a device quantity (None for measured effort, valid, fault)."""
    if read.device in cfg.drivers and read.quantity in ("position", "velocity"):
        return getattr(cfg.drivers[read.device], read.quantity)
    if read.device in cfg.sensors and read.quantity.startswith(("force_", "moment_")):
        part, axis = read.quantity.split("_")
        return getattr(cfg.sensors[read.device], part)["xyz".index(axis)]
    return None

