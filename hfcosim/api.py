"""The Python API of hfcosim: scenarios from TOML or built in code, runs, results.

This module is the interface that user code, notebooks and other tools program
against; its names are kept under the policy in ``docs/api.md`` (a name is removed only
after one minor release in which it warns with a ``DeprecationWarning``).

>>> import hfcosim
>>> scenario = hfcosim.Scenario.from_toml("configs/impedance_wall.toml")  # doctest: +SKIP
>>> result = scenario.run(stop_time=1.0)                                   # doctest: +SKIP
>>> df = result.to_pandas()          # index: time (s); columns: "component.port"  # doctest: +SKIP

A scenario built in code names its components by type (a built-in name, an import
path, or a :class:`~hfcosim.cosim.Component` subclass passed directly) and connects
ports as Modelica's ``connect()`` does::

    s = hfcosim.Scenario("wall", stop_time=2.0, step=1e-3)
    s.add("arm", "fmu", model="TwoLinkArm", parameters={"q2_0": 1.5708})
    s.add("ctrl", MyController, gain=10.0)
    s.connect("arm.q1", "ctrl.q1")

Imports the whole package (it sits at the top, beside the CLI); ``import hfcosim``
itself stays light and loads this module on first use of one of its names.
"""

from __future__ import annotations

import copy
import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from .config import dump_toml, read_toml, set_key
from .cosim.builder import load_config, resolve_config
from .cosim.component import Component
from .cosim.recorder import undefined_metrics
from .cosim.registry import COMPONENTS
from .errors import ConfigError, SimulationError

__all__ = ["Scenario", "Result", "load", "run", "read_run", "rehearse", "sweep", "sweep_scenarios"]


def _type_name(kind: str | type) -> str:
    """The config's ``type`` for ``kind``; a class passed directly is registered by its path."""
    if isinstance(kind, str):
        return kind
    if not (isinstance(kind, type) and issubclass(kind, Component)):
        raise ConfigError(f"{kind!r} is neither a component type name nor a Component subclass")
    name = f"{kind.__module__}:{kind.__qualname__}"
    if name not in COMPONENTS or COMPONENTS.resolve(name) is not kind:
        COMPONENTS.register(name, kind, source="Scenario.add", replace=True)
    return name


class Scenario:
    """A scenario: its ``[scenario]`` settings, components and connections.

    Parameters
    ----------
    name : str
        Scenario name (run folders are named after it).
    stop_time : float
        End of the run, s.
    step : float
        Communication step h, s.
    start_time : float, optional
        s (default 0).
    kind : str, optional
        Scenario kind: a built-in (``hfcosim kinds list``), an import path, or
        ``"generic"`` (default: no extra metrics).
    **settings
        Further ``[scenario]`` keys: ``output_interval`` (s), ``record``,
        ``description``, ``chosen``.
    """

    def __init__(self, name: str, *, stop_time: float, step: float, start_time: float = 0.0,
                 kind: str = "generic", **settings: Any) -> None:
        self._raw: dict[str, Any] = {
            "scenario": {"name": name, "kind": kind, "start_time": start_time, "stop_time": stop_time,
                         "step": step, **settings},
            "components": {},
            "wiring": {"connections": []},
        }
        self._file: str | None = None
        self._dir: Path = Path.cwd()
        self._classes: dict[str, type] = {}

    # -- building ------------------------------------------------------------------

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """The scenario of a TOML file (checked as ``hfcosim run`` checks it)."""
        path = Path(path)
        raw = read_toml(path)
        load_config(path)           # every check now, with the file's name in the messages
        scenario = cls.__new__(cls)
        scenario._raw = raw
        scenario._raw.setdefault("wiring", {}).setdefault("connections", [])
        scenario._file = str(path)
        scenario._dir = path.resolve().parent
        scenario._classes = {}
        return scenario

    def add(self, name: str, type: str | type, **parameters: Any) -> Scenario:
        """Add component ``name`` of ``type`` with its config keys; returns the scenario.

        ``type`` is a registered type name, an import path ``"package.module:Class"``, or
        a :class:`~hfcosim.cosim.Component` subclass (for example one defined in a
        notebook), which is registered under its import path.
        """
        if name in self._raw["components"]:
            raise ConfigError(f"component {name!r} is already in the scenario", key=f"components.{name}")
        type_name = _type_name(type)
        if not isinstance(type, str):
            self._classes[type_name] = type
        self._raw["components"][name] = {"type": type_name, **copy.deepcopy(parameters)}
        return self

    def connect(self, source: str, target: str, *, delay: int = 0, initial: float | None = None) -> Scenario:
        """Connect output ``"a.out"`` to input ``"b.in"`` (``delay = 1`` breaks a loop)."""
        if delay or initial is not None:
            item: Any = {"from": source, "to": target, "delay": delay}
            if initial is not None:
                item["initial"] = initial
        else:
            item = f"{source} -> {target}"
        self._raw["wiring"]["connections"].append(item)
        return self

    def set(self, key: str, value: Any) -> Scenario:
        """Set a dotted config key, e.g. ``set("components.ctrl.Kd", [200.0, 200.0])``."""
        set_key(self._raw, key, copy.deepcopy(value))
        return self

    def get(self, key: str) -> Any:
        """The value of a dotted key as written (before defaults are filled in)."""
        node: Any = self._raw
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                raise KeyError(key)
            node = node[part]
        return copy.deepcopy(node)

    @property
    def name(self) -> str:
        """The scenario name."""
        return self._raw["scenario"]["name"]

    def config(self) -> dict[str, Any]:
        """The resolved config (defaults filled in, every check done), as ``hfcosim run`` sees it."""
        for type_name, cls in self._classes.items():   # after unpickling in another process
            if type_name not in COMPONENTS:
                COMPONENTS.register(type_name, cls, source="Scenario.add")
        return resolve_config(copy.deepcopy(self._raw), file=self._file, base_dir=self._dir)

    def to_toml(self) -> str:
        """The scenario as TOML text (a class passed to :meth:`add` appears as its import path)."""
        return dump_toml(self._raw)

    # -- running ---------------------------------------------------------------------

    def run(self, outdir: str | Path | None = None, *, progress: bool | Callable[[float, float], Any] = False,
            plots: bool = False, stop_time: float | None = None, parquet: bool = False) -> Result:
        """Run the scenario.

        Parameters
        ----------
        outdir : str or Path, optional
            Write the run folder there (``results.csv``, ``metrics.json``, the resolved
            ``config.toml``, plots if ``plots``), as ``hfcosim run -o`` does.  Without it
            the run stays in memory.
        progress : bool or callable, optional
            ``True`` for the CLI's progress line on stderr, or ``progress(fraction, t)``.
        plots : bool, optional
            Write the kind's PNG plots (only with ``outdir``).
        stop_time : float, optional
            Replaces the stop time for this run, s.
        parquet : bool, optional
            Also write ``results.parquet`` (only with ``outdir``).

        Returns
        -------
        Result
            With ``outdir``, the run folder's results are streamed to disk while the run
            goes and read back from results.csv; without it the record stays in memory.
        """
        config = self.config()
        if stop_time is not None:
            config["scenario"]["stop_time"] = float(stop_time)
            config = resolve_config({k: v for k, v in config.items() if not k.startswith("_")},
                                    file=self._file, base_dir=self._dir)
        callback = _progress(progress, self.name)
        if outdir is not None:
            from .experiments.run import run_scenario
            outcome = run_scenario(config, outdir, progress=callback, plots=plots, parquet=parquet)
            return read_run(outcome.outdir)
        from .experiments.run import prepare
        kind, system = prepare(config)
        with system:
            raw = system.run(progress=callback)
            metrics = {"scenario": self.name, "status": raw.status, "partial": raw.partial, "steps": raw.steps,
                       "simulated_time_s": raw.simulated_time_s, "wall_time_s": raw.wall_time_s,
                       "realtime_factor": raw.realtime_factor, **raw.metrics}
            if raw.error:
                metrics["error"] = raw.error
            if len(raw.time):
                metrics.update(kind.metrics(config, system, raw))
        metrics["undefined_metrics"] = undefined_metrics(metrics)   # as run_scenario names them
        return Result(list(raw.names), np.asarray(raw.time), np.asarray(raw.data), metrics)


def _progress(progress: bool | Callable[[float, float], Any], label: str) -> Callable[[float, float], Any] | None:
    if progress is True:
        from .progress import Progress
        return Progress(label)
    return progress or None


@dataclass
class Result:
    """The recorded signals and metrics of one run.

    Attributes
    ----------
    names : list of str
        Signal names ``component.port`` (the columns of results.csv after ``time``).
    time : ndarray
        Recorded times, s.
    data : ndarray
        Recorded values, shape ``(len(time), len(names))``, in each port's unit.
    metrics : dict
        The run's metrics.json (``status``, ``steps``, the components' and the kind's
        figures).
    outdir : Path or None
        The run folder, if the run wrote one.
    """

    names: list[str]
    time: np.ndarray
    data: np.ndarray
    metrics: dict[str, Any] = field(default_factory=dict)
    outdir: Path | None = None

    @property
    def status(self) -> str:
        """``"complete"``, ``"interrupted"`` or ``"failed"``."""
        return str(self.metrics.get("status", "unknown"))

    def __getitem__(self, name: str) -> np.ndarray:
        """The values of signal ``name`` (``component.port``)."""
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise SimulationError(f"signal {name!r} was not recorded; recorded: {', '.join(self.names)}") from None

    def to_pandas(self) -> Any:
        """The signals as a pandas DataFrame: index ``time`` (s), columns ``component.port``."""
        import pandas as pd
        return pd.DataFrame(self.data, index=pd.Index(self.time, name="time"), columns=list(self.names))

    def plot(self, *signals: str, ax: Any = None, **kwargs: Any) -> Any:
        """Plot signals against time on ``ax`` (a new figure if None); returns the Axes.

        Without ``signals``, every recorded signal of the first component.
        """
        import matplotlib.pyplot as plt
        if not signals:
            first = self.names[0].split(".")[0] if self.names else ""
            signals = tuple(n for n in self.names if n.split(".")[0] == first)
        if ax is None:
            _, ax = plt.subplots(figsize=(7, 3.5))
        for name in signals:
            ax.plot(self.time, self[name], label=name, **kwargs)
        ax.set_xlabel("time (s)")
        ax.legend()
        ax.grid(alpha=0.3)
        return ax


def read_run(outdir: str | Path) -> Result:
    """The :class:`Result` of a run folder (``results.csv`` and ``metrics.json``)."""
    outdir = Path(outdir)
    try:
        metrics = json.loads((outdir / "metrics.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SimulationError(f"{outdir}: cannot read metrics.json: {exc}") from None
    path = outdir / "results.csv"
    if not path.is_file():
        return Result([], np.empty(0), np.empty((0, 0)), metrics, outdir)
    with open(path, newline="", encoding="utf-8") as f:
        header = next(csv.reader(f))
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    if table.size == 0:
        table = np.empty((0, len(header)))
    return Result(header[1:], table[:, 0], table[:, 1:], metrics, outdir)


def load(path: str | Path) -> Scenario:
    """The scenario of a TOML file (:meth:`Scenario.from_toml`)."""
    return Scenario.from_toml(path)


def run(path: str | Path, outdir: str | Path | None = None, **options: Any) -> Result:
    """Load a scenario file and run it (see :meth:`Scenario.run` for the options)."""
    return Scenario.from_toml(path).run(outdir, **options)


def rehearse(path: str | Path, mode: str = "lockstep", outdir: str | Path | None = None, *,
             progress: bool | Callable[[float, float], Any] = False, plots: bool = False,
             stop_time: float | None = None) -> Result:
    """Run a HIL config (``hfcosim hil``): the controller over CAN against emulated devices.

    Parameters
    ----------
    path : str or Path
        HIL config file (``configs/hil/``).
    mode : {"lockstep", "realtime"}
    outdir : str or Path, optional
        Run folder (default ``runs/<name>-<timestamp>``); it holds the CAN log too.

    Returns
    -------
    Result
        With ``outdir`` set; ``metrics`` carry the HIL figures (latency, bus load, faults).
    """
    from .hil import run_hil
    outcome = run_hil(path, mode=mode, outdir=outdir, progress=_progress(progress, "hil"), plots=plots,
                      stop_time=stop_time)
    return read_run(outcome.outdir)


def sweep(path: str | Path, outdir: str | Path | None = None, *, workers: int | None = None,
          scheduler: str | None = None, progress: bool = False) -> Any:
    """Run a sweep file on Dask (``hfcosim sweep``); the table as a pandas DataFrame.

    One row per point: its parameters, ``status``, ``error`` and metrics, as in the
    sweep folder's ``results.csv``.
    """
    import pandas as pd

    from .experiments.sweep import run_sweep
    summary = run_sweep(path, outdir, workers=workers, scheduler=scheduler, progress=progress)
    return pd.DataFrame(summary["rows"])


def _run_point(scenario: Scenario, key: str, value: Any) -> dict[str, Any]:
    result = scenario.set(key, value).run()
    row = {key: value, "status": result.status}
    row.update({k: v for k, v in result.metrics.items()
                if isinstance(v, (int, float, bool)) and not (isinstance(v, float) and math.isnan(v))})
    return row


def sweep_scenarios(scenario: Scenario, key: str, values: Iterable[Any], *, workers: int = 2,
                    client: Any = None) -> Any:
    """Run ``scenario`` once per value of one dotted key, on Dask; a DataFrame, a row a value.

    Unlike :func:`sweep`, the scenario may hold components defined in the calling code
    (a notebook, a test): Dask sends them to its workers by value.

    Parameters
    ----------
    scenario : Scenario
    key : str
        Dotted config key, e.g. ``"components.ctrl.Kd"``.
    values : iterable
        The values of ``key``, one run each.
    workers : int, optional
        Processes of the local Dask cluster (when no ``client`` is given).
    client : dask.distributed.Client, optional
        An existing client.

    Returns
    -------
    pandas.DataFrame
        Columns: ``key``, ``status`` and every numeric metric.
    """
    import pandas as pd
    from dask.distributed import Client, LocalCluster

    values = list(values)
    own = client is None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None) if own else None
    client = Client(cluster) if own else client
    try:
        futures = [client.submit(_run_point, copy.deepcopy(scenario), key, v, pure=False) for v in values]
        rows = client.gather(futures)
    finally:
        if own:
            client.close()
            cluster.close()
    return pd.DataFrame(rows)
