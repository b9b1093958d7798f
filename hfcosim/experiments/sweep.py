"""Parameter sweeps: many ordinary runs of one scenario, executed on Dask.

A sweep file names a base scenario and the config keys to vary::

    [sweep]
    name = "wall_stiffness"
    base = "../impedance_wall.toml"    # relative to the sweep file
    mode = "grid"                      # or "random"
    samples = 16                       # random mode: number of points
    seed = 1                           # random sampling and per-point seeds
    seed_keys = []                     # config keys that receive a per-point seed
    metrics = ["steady_contact_force_N"]   # columns for the summary plots
    point_plots = true                 # write each run's own PNG plots

    [sweep.parameters]
    "components.wall.parameters.ke" = [100.0, 375.0, 1000.0]          # grid values
    "components.ctrl.mass_scale" = {low = 0.5, high = 2.0, log = false} # random range
    "components.centre.end" = {choices = [[1.3, 1.0], [1.25, 1.0]]}     # random choice

Each point is an ordinary run (``run_scenario``) in ``OUTDIR/points/<index>-<id>/``
with its own resolved config.  A point whose ``point.json`` matches and whose
metrics.json says complete is not run again (resume).  A point that fails is recorded
with its error and the sweep goes on.  Results are gathered into ``results.csv`` and
``results.parquet`` with summary plots.
"""

from __future__ import annotations

import copy
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..config import Field, check_name, read_toml, set_key, validate_table
from ..cosim.builder import resolve_config
from ..errors import ConfigError, HfcosimError

__all__ = ["load_sweep", "plan_points", "run_sweep", "SweepPoint", "connect_scheduler", "MAX_POINTS"]

#: Most points of one sweep: each point is a run folder; 10^5 folders is already a large file system load.
MAX_POINTS = 100_000

SWEEP_SCHEMA = {
    "name": Field(str, doc="sweep name, used for the output folder"),
    "base": Field(str, doc="base scenario TOML, relative to the sweep file"),
    "mode": Field(str, "grid", choices=("grid", "random")),
    "samples": Field(int, 10, ge=1, le=MAX_POINTS, doc="number of points in random mode"),
    "seed": Field(int, 0, ge=0, doc="seed of the random sampling and of per-point seeds"),
    "seed_keys": Field("strings", [], doc="config keys set to a per-point seed"),
    "metrics": Field("strings", [], doc="metrics plotted against each parameter"),
    "point_plots": Field(bool, True, doc="write each run's own PNG plots"),
    "parameters": Field("table", doc="config key -> values (grid) or {low, high, log} / "
                                     "{choices} (random)"),
}


class SweepPoint:
    """One point of a sweep: its index, parameter values, seed and folder name."""

    def __init__(self, index: int, values: dict[str, Any], seed: int) -> None:
        self.index = index
        self.values = values
        self.seed = seed
        digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()
        self.id = f"{index:04d}-{digest[:8]}"

    def as_dict(self) -> dict[str, Any]:
        return {"index": self.index, "id": self.id, "values": self.values, "seed": self.seed}


def load_sweep(path: str | Path) -> tuple[dict[str, Any], dict[str, Any], Path]:
    """Read and check a sweep file; returns (sweep table, raw base config, base path)."""
    path = Path(path)
    file = str(path)
    raw = read_toml(path)
    if set(raw) != {"sweep"}:
        raise ConfigError("a sweep file has exactly one table, [sweep]", file=file,
                          key=next(iter(set(raw) - {"sweep"}), "sweep"))
    sweep = validate_table(raw["sweep"], SWEEP_SCHEMA, "sweep", file)
    if not sweep["parameters"]:
        raise ConfigError("name at least one config key to vary", file=file, key="sweep.parameters")
    check_name(sweep["name"], file, "sweep.name")
    if sweep["mode"] == "grid":
        count = math.prod(len(v) if isinstance(v, list) else 1 for v in sweep["parameters"].values())
        if count > MAX_POINTS:
            raise ConfigError(f"the grid has {count} points; allowed: at most {MAX_POINTS}", file=file,
                              key="sweep.parameters")
    for key, spec in sweep["parameters"].items():
        where = f"sweep.parameters.{key}"
        if sweep["mode"] == "grid":
            if not isinstance(spec, list) or not spec:
                raise ConfigError("grid mode needs a non-empty array of values", file=file, key=where)
        elif isinstance(spec, dict):
            if "choices" in spec:
                if set(spec) != {"choices"} or not isinstance(spec["choices"], list) \
                        or not spec["choices"]:
                    raise ConfigError("write {choices = [v1, v2, ...]}", file=file, key=where)
            else:
                checked = validate_table(spec, {"low": Field(float), "high": Field(float),
                                                "log": Field(bool, False)}, where, file)
                if not checked["high"] > checked["low"] or (checked["log"] and checked["low"] <= 0):
                    raise ConfigError("need high > low (and low > 0 for log)", file=file, key=where)
        else:
            raise ConfigError("random mode needs {low, high, log} or {choices}", file=file, key=where)
    base = Path(sweep["base"])
    base = base if base.is_absolute() else path.resolve().parent / base
    try:
        base_raw = read_toml(base)
    except ConfigError as exc:
        raise ConfigError(f"base scenario: {exc}", file=file, key="sweep.base") from None
    for key in list(sweep["parameters"]) + sweep["seed_keys"]:
        _check_key_path(base_raw, key, file)
    return sweep, base_raw, base


def _check_key_path(raw, dotted, file):
    """A swept key must name a value of the base config, not replace one of its tables."""
    where = f"sweep.parameters.{dotted}"
    node = raw
    parts = dotted.split(".")
    if not all(parts) or len(parts) > 16:
        raise ConfigError(f"{dotted!r} is not a dotted config key", file=file, key=where)
    for part in parts[:-1]:
        node = node.get(part, {}) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            raise ConfigError(f"{part!r} of {dotted!r} is a value of the base scenario, not a table; "
                              f"allowed: keys that name a value", file=file, key=where)
    if isinstance(node.get(parts[-1]), dict):
        raise ConfigError(f"{dotted!r} is a table of the base scenario; allowed: keys that name a value",
                          file=file, key=where)


def plan_points(sweep: Mapping[str, Any]) -> list[SweepPoint]:
    """The sweep's points, deterministic for a given sweep table."""
    params = sweep["parameters"]
    keys = list(params)
    if sweep["mode"] == "grid":
        combos = [dict(zip(keys, combo)) for combo in itertools.product(*(params[k] for k in keys))]
    else:
        rng = np.random.default_rng(sweep["seed"])
        combos = []
        for _ in range(sweep["samples"]):
            values = {}
            for k in keys:
                spec = params[k]
                if "choices" in spec:
                    values[k] = spec["choices"][int(rng.integers(len(spec["choices"])))]
                elif spec.get("log"):
                    values[k] = float(math.exp(rng.uniform(math.log(spec["low"]),
                                                           math.log(spec["high"]))))
                else:
                    values[k] = float(rng.uniform(spec["low"], spec["high"]))
            combos.append(values)
    points = []
    for i, values in enumerate(combos):
        # the seed depends on the point's values and the sweep seed, not on its position
        digest = hashlib.sha256(json.dumps([sweep["seed"], values], sort_keys=True).encode())
        points.append(SweepPoint(i, values, int.from_bytes(digest.digest()[:4], "little")))
    return points


def _point_config(base_raw, sweep, point):
    raw = copy.deepcopy(base_raw)
    for key, value in point.values.items():
        set_key(raw, key, value)
    for key in sweep["seed_keys"]:
        set_key(raw, key, point.seed)
    raw.setdefault("scenario", {})["name"] = f"{raw.get('scenario', {}).get('name', 'run')}-{point.id}"
    return raw


def _flat(value):
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    return value


def _row(point, status, error, metrics, wall):
    row = {"point": point.index, "id": point.id, "status": status, "error": error,
           "seed": point.seed, "wall_time_s": wall}
    row.update({k: _flat(v) for k, v in point.values.items()})
    for k, v in metrics.items():
        if isinstance(v, (bool, int, float)) and k not in row:
            row[k] = v
    return row


def run_point(raw: Mapping[str, Any], base_file: str, base_dir: str | Path, point_dir: str | Path,
              point_info: Mapping[str, Any], plots: bool) -> dict[str, Any]:
    """Run one point (on a Dask worker); returns its result row.  Never raises."""
    from .run import run_scenario

    point = SweepPoint(point_info["index"], point_info["values"], point_info["seed"])
    start = time.perf_counter()
    point_dir = Path(point_dir)
    point_dir.mkdir(parents=True, exist_ok=True)
    (point_dir / "point.json").write_text(json.dumps(point.as_dict(), indent=2) + "\n")
    try:
        config = resolve_config(raw, file=base_file, base_dir=base_dir)
        outcome = run_scenario(config, point_dir, plots=plots)
        status, error, metrics = outcome.status, outcome.error, outcome.metrics
    except HfcosimError as exc:
        status, error, metrics = "failed", str(exc), {}
    except Exception as exc:  # a bug in one point must not stop the sweep
        status, error, metrics = "failed", f"{type(exc).__name__}: {exc}", {}
    return _row(point, status, error, metrics, time.perf_counter() - start)


def _resumable(point_dir, point):
    try:
        info = json.loads((point_dir / "point.json").read_text())
        metrics = json.loads((point_dir / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if info.get("values") != point.values or info.get("seed") != point.seed:
        return None
    if metrics.get("status") != "complete" or not _results_complete(point_dir / "results.csv", metrics):
        return None
    return metrics


def _results_complete(path, metrics):
    """results.csv is readable, ends with a full line and has the rows metrics.json counts."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return False
    if not data.startswith(b"time") or not data.endswith(b"\n"):
        return False
    rows = data.count(b"\n") - 1
    return rows == metrics.get("recorded_rows", rows) and rows > 0


class _Bar:
    def __init__(self, total, stream=sys.stderr):
        self.total, self.done, self.failed, self.stream = total, 0, 0, stream
        self.start = time.perf_counter()
        self.tty = stream.isatty()

    def update(self, row):
        self.done += 1
        self.failed += row["status"] != "complete"
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        text = (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} points, "
                f"{self.failed} failed, {time.perf_counter() - self.start:.1f} s")
        self.stream.write(("\r" + text) if self.tty else (text + "\n"))
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


def connect_scheduler(address: str, tls: Mapping[str, str] | None = None, timeout: float = 5.0,
                      warn: Any = None) -> Any:
    """A Dask ``Client`` of the scheduler at ``address`` (``tcp://HOST:PORT`` or ``tls://HOST:PORT``).

    ``tls`` holds ``ca_file``, ``cert`` and ``key`` (PEM files) for Dask's TLS security; a
    ``tls://`` address needs them.  A plain ``tcp://`` address is said once on ``warn``
    (default stderr): Dask sends pickled code over it, unencrypted and unauthenticated.

    Raises
    ------
    ConfigError
        A malformed address, missing certificates, or a scheduler that cannot be reached.
    """
    from dask.distributed import Client
    from distributed.security import Security

    if not isinstance(address, str) or "://" not in address or address.split("://", 1)[0] not in ("tcp", "tls"):
        raise ConfigError(f"{address!r} is not a scheduler address; allowed: tcp://HOST:PORT or tls://HOST:PORT",
                          key="--scheduler")
    tls = dict(tls or {})
    security = None
    if address.startswith("tls://"):
        missing = [k for k in ("ca_file", "cert", "key") if not tls.get(k)]
        if missing:
            raise ConfigError(f"a tls:// scheduler needs --tls-{missing[0].replace('_', '-')}; allowed: PEM files "
                              f"for the CA, the client certificate and its key", key="--scheduler")
        for k in ("ca_file", "cert", "key"):
            if not Path(tls[k]).is_file():
                raise ConfigError(f"{tls[k]} not found", key=f"--tls-{k.replace('_', '-')}")
        security = Security(tls_ca_file=tls["ca_file"], tls_client_cert=tls["cert"], tls_client_key=tls["key"],
                            require_encryption=True)
    else:
        print(f"hfcosim: scheduler {address} is plain TCP: unencrypted and unauthenticated, and Dask sends "
              f"pickled code over it; use tls:// with --tls-ca-file/--tls-cert/--tls-key on a shared network",
              file=warn or sys.stderr)
    try:
        return Client(address, timeout=timeout, security=security)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s "
                          f"({type(exc).__name__}); allowed: the address of a running scheduler",
                          key="--scheduler") from None


def run_sweep(path: str | Path, outdir: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              tls: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Run a sweep file on Dask and gather its table.

    Parameters
    ----------
    path : str or Path
        Sweep TOML file.
    outdir : str or Path, optional
        Output folder (default ``runs/sweeps/<name>``).
    workers : int, optional
        Workers of the LocalCluster (default: the number of CPUs).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://HOST:PORT``); no local cluster.

    Returns
    -------
    dict
        ``outdir``, ``rows`` (one dict per point), ``skipped`` (resumed points),
        ``failed``, ``wall_time_s``, ``workers``.
    """
    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler:  # a bad address fails before any work
        client = connect_scheduler(scheduler, tls)
        client.close()

    sweep, base_raw, base = load_sweep(path)
    outdir = Path(outdir) if outdir is not None else Path("runs") / "sweeps" / sweep["name"]
    points = plan_points(sweep)
    raws = {}
    errors = {}
    for p in points:
        raws[p.id] = _point_config(base_raw, sweep, p)
        try:
            resolve_config(raws[p.id], file=str(base), base_dir=base.parent)
        except ConfigError as exc:
            errors[p.id] = str(exc)
    if len(errors) == len(points):
        raise ConfigError(f"no point of the sweep is a valid config; first point: "
                          f"{errors[points[0].id]}", file=str(path), key="sweep.parameters")
    models = {c["model"] for c in base_raw.get("components", {}).values()
              if isinstance(c, dict) and isinstance(c.get("model"), str)}
    if models:
        from ..fmu import build as fmubuild
        for model in sorted(models):  # once, before the workers start: they only read the cache
            fmubuild.fmu_path(model)
    outdir.mkdir(parents=True, exist_ok=True)
    rows, todo, skipped = [], [], 0
    for p in points:
        point_dir = outdir / "points" / p.id
        done = _resumable(point_dir, p)
        if done is not None:
            rows.append(_row(p, "complete", "", done, 0.0))
            skipped += 1
        elif p.id in errors:
            rows.append(_row(p, "failed", errors[p.id], {}, 0.0))
        else:
            todo.append(p)
    bar = _Bar(len(points)) if progress else None
    if bar:
        for row in rows:
            bar.update(row)
    n_workers = workers or os.cpu_count() or 1
    start = time.perf_counter()
    if todo:
        if scheduler:
            client, cluster = connect_scheduler(scheduler, tls, warn=io.StringIO()), None
        else:
            cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        try:
            client.wait_for_workers(1 if scheduler else n_workers)
            start = time.perf_counter()  # cluster start-up is not part of the sweep time
            futures = [client.submit(run_point, raws[p.id], str(base), str(base.parent),
                                     str((outdir / "points" / p.id).resolve()), p.as_dict(),
                                     sweep["point_plots"], key=f"point-{sweep['name']}-{p.id}",
                                     pure=False) for p in todo]
            for fut in as_completed(futures):
                row = fut.result()
                rows.append(row)
                if bar:
                    bar.update(row)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - start
    rows.sort(key=lambda r: r["point"])
    _write_table(outdir, rows)
    _summary_plots(outdir, sweep, rows)
    failed = sum(r["status"] != "complete" for r in rows)
    summary = {"sweep": sweep["name"], "points": len(points), "run": len(todo),
               "skipped": skipped, "failed": failed, "wall_time_s": wall,
               "workers": n_workers if not scheduler else scheduler}
    (outdir / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    return {"outdir": outdir, "rows": rows, **summary}


def _write_table(outdir, rows):
    import pandas as pd

    table = pd.DataFrame(rows)
    table.to_csv(outdir / "results.csv", index=False)
    table.to_parquet(outdir / "results.parquet", index=False)


def _summary_plots(outdir, sweep, rows):
    """One PNG per (metric, numeric parameter): a line per value of the other parameters."""
    from ..plotting import plt, save

    ok = [r for r in rows if r["status"] == "complete"]
    keys = list(sweep["parameters"])
    numeric = [k for k in keys if ok and all(isinstance(r.get(k), (int, float)) for r in ok)]
    written = []
    for metric in sweep["metrics"]:
        have = [r for r in ok if isinstance(r.get(metric), (int, float))]
        for param in numeric:
            others = [k for k in keys if k != param]
            groups = {}
            for r in have:
                label = ", ".join(f"{k.split('.')[-1]}={r[k]}" for k in others)
                groups.setdefault(label, []).append((r[param], float(r[metric])))
            fig, ax = plt.subplots(figsize=(6, 4))
            for label, pairs in sorted(groups.items()):
                pairs.sort()
                ax.plot([p[0] for p in pairs], [p[1] for p in pairs], "o-", label=label or None)
            if others:
                ax.legend(fontsize=7)
            ax.set_xlabel(param)
            ax.set_ylabel(metric)
            ax.grid(alpha=0.3)
            ax.set_title(f"{sweep['name']}: {metric}")
            name = f"{metric}_vs_{param.split('.')[-1]}.png".replace("/", "_")
            written.append(save(fig, outdir / name))
    return written
