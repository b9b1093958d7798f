"""Fixed-step co-simulation master.

The master owns one float64 signal array.  Each component's inputs and outputs are
contiguous slices of it; a connection ``a.p -> b.q`` is an index pair, and all
connections of a component are copied with one fancy-indexing assignment.  A
connection declared with ``delay = 1`` reads the source's value of the previous step
from a delay slot; it is the only way to break an algebraic loop.

One macro step from ``t_k = t0 + k*h`` (time is never accumulated):

1. output phase, components in Gauss-Seidel order (topological order of the direct
   feedthrough graph): copy the component's inputs, call ``output(t_k)``;
2. record (every ``output_interval / h`` steps);
3. copy every input again, store the delayed sources, call ``advance(t_k, h)`` on
   every stateful component.

That is the Gauss-Seidel algorithm (the default): a component whose outputs depend
directly on its inputs sees the outputs of its sources at the same instant ``t_k``.
With ``algorithm = "jacobi"`` (what libcosim and most FMI masters do) step 1 copies
nothing after ``t0``: every component computes its outputs at ``t_k`` from the inputs
it was given at ``t_{k-1}``, i.e. from the outputs of the previous communication point,
so every direct-feedthrough path in a feedback loop gains one step of delay.  At ``t0``
both algorithms run the ordered output phase once, as an initialisation.

An input that is not connected is an error unless the system is given its value
(``input_values``), which is then held for the whole run.

Batches
-------
At the start of a run (after ``setup``) the master asks every component for
:meth:`~hfcosim.cosim.component.Component.step_batch`.  Each maximal run of neighbours in
a phase's order whose handles share one ``fuse`` becomes one call: ``fuse("output",
items, signals)`` for the output phase, with items ``(handle, dst, src)`` (the input copies
that the master would make before each component's ``output``, as index arrays, or None),
and ``fuse("advance", items, signals)`` for the stateful components of the advance phase
(when the phase starts with a batch, the copies of every input and of the delay slots go
first in its items, ``(None, dst, src)``, and the master makes none of its own).  The input
copy of a component after an output batch whose sources all come from the batch or
before it (or from delay slots) is made by the batch, as a last ``(None, dst, src)`` item:
no component writes those outputs in between, so the values are the same.  The
order of the components, and so every value, is the same as without batches; a component
without a handle (every Python component) is called as always, between the batches.  The
co-simulation FMUs use this for the compiled stepper (:mod:`hfcosim.fmu.stepper`);
:attr:`System.batches` lists the batches of the last run as ``(phase, [names])``.

When after ``t0`` the output phase is one batch and the advance phase one batch that makes
every input copy (no Python component in the loop) and their handles have a ``steps``
attribute, the master asks it for one call that runs whole steps,
``steps(output, advance, rec, times, record_idx, record_every, t0, h)`` (None: no such call):
``call(k, stop, row)`` makes steps ``k .. stop - 1`` exactly as the loop below makes them
(``t = t0 + k*h``, output batch, the recorded row, advance batch) and returns
``(k, row, error)``, the step and the buffer row reached and None, or the failed step and
the exception to raise.  The master still makes every step at which it has more to do
itself: the first, each one after which it checks the signals and reports progress (every
256 steps), the one that fills the recorder's buffers and the last one; the others go to
the call, in runs of up to 255 steps.  :attr:`System.loop_steps` counts them.
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, HfcosimError, SimulationError, WiringError
from .component import Component
from .recorder import MemoryRecord, Record, Recorder, decimate

__all__ = ["Connection", "System", "RunResult", "parse_connection", "ALGORITHMS", "MAX_STEPS",
           "MAX_RECORDED_VALUES"]

#: Master algorithms: ``gauss_seidel`` (default) and ``jacobi``.
ALGORITHMS = ("gauss_seidel", "jacobi")
#: Most communication steps of one run: 10^9 steps take hours at the master's few us per step.
MAX_STEPS: int = 10**9
#: Most recorded values (rows x signals) of one run: 2.5 * 10^8 float64 values are 2 GB in memory.
MAX_RECORDED_VALUES: int = 250_000_000


@dataclass(frozen=True)
class Connection:
    """A directed connection ``source -> target`` between two ports.

    Attributes
    ----------
    source, target : tuple of str
        ``(component, port)`` pairs.
    delay : int
        0 (same step) or 1 (the target sees the source's value of the previous step).
    initial : float
        Value the target sees at ``t0`` through a delayed connection.
    """

    source: tuple[str, str]
    target: tuple[str, str]
    delay: int = 0
    initial: float = 0.0

    def __str__(self) -> str:
        arrow = " -[z^-1]-> " if self.delay else " -> "
        return f"{'.'.join(self.source)}{arrow}{'.'.join(self.target)}"


def _split_port(text, where):
    parts = str(text).strip().split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"port {text!r} must be written 'component.port'", key=where)
    return tuple(parts)


def parse_connection(item: str | dict[str, Any], where: str = "connections") -> Connection:
    """Build a :class:`Connection` from ``"a.x -> b.y"`` or ``{from, to, delay, initial}``."""
    if isinstance(item, str):
        if item.count("->") != 1:
            raise ConfigError(f"connection {item!r} must be written 'a.port -> b.port'", key=where)
        src, dst = item.split("->")
        return Connection(_split_port(src, where), _split_port(dst, where))
    if isinstance(item, dict):
        unknown = set(item) - {"from", "to", "delay", "initial"}
        if unknown:
            raise ConfigError(f"unknown keys {sorted(unknown)}; allowed: from, to, delay, initial",
                              key=where)
        if "from" not in item or "to" not in item:
            raise ConfigError("a connection table needs 'from' and 'to'", key=where)
        delay = item.get("delay", 0)
        if delay not in (0, 1) or isinstance(delay, bool):
            raise ConfigError(f"delay must be 0 or 1 (steps), got {delay!r}", key=f"{where}.delay")
        initial = item.get("initial", 0.0)
        if isinstance(initial, bool) or not isinstance(initial, (int, float)) or not math.isfinite(initial):
            raise ConfigError(f"initial must be a finite number, got {initial!r}", key=f"{where}.initial")
        return Connection(_split_port(item["from"], where), _split_port(item["to"], where),
                          int(delay), float(initial))
    raise ConfigError(f"a connection is a string 'a.x -> b.y' or a table, got {item!r}", key=where)


class RunResult:
    """What a run produced.

    Attributes
    ----------
    names : list of str
        Recorded signal names (``component.port``), without time.
    record : Record
        The recorded rows (:mod:`hfcosim.cosim.recorder`): in memory, or in a run
        folder's spill file when the run streamed its results to disk.
    time : ndarray
        Recorded times, s.
    data : ndarray
        Recorded values, shape ``(len(time), len(names))`` (every column: for a streamed
        record, :meth:`column` reads one signal without loading the rest).
    steps : int
        Macro steps completed.
    wall_time_s : float
        Wall-clock time of the stepping loop, s.
    simulated_time_s : float
        Simulated time of the completed steps, s.
    status : str
        ``"complete"``, ``"interrupted"`` (Ctrl-C) or ``"failed"``.
    error : str
        The error message when ``status == "failed"``.
    metrics : dict
        Merged ``metrics()`` of all components.
    cpu_time_s : float
        CPU time of this process over the stepping loop, s (on a loaded machine a steadier
        measure of the loop's cost than the wall-clock time).
    """

    def __init__(self, names: Sequence[str], time: np.ndarray | None = None, data: np.ndarray | None = None,
                 steps: int = 0, wall_time_s: float = 0.0, simulated_time_s: float = 0.0,
                 status: str = "complete", error: str = "", metrics: dict[str, Any] | None = None,
                 cpu_time_s: float = 0.0, *, record: Record | None = None) -> None:
        self.names = list(names)
        if record is None:
            time = np.empty(0) if time is None else np.asarray(time, dtype=float)
            data = np.empty((len(time), len(self.names))) if data is None else np.asarray(data, dtype=float)
            record = MemoryRecord(self.names, time, data)
        self.record = record
        self.steps, self.wall_time_s, self.simulated_time_s = steps, wall_time_s, simulated_time_s
        self.status, self.error = status, error
        self.metrics = {} if metrics is None else metrics
        self.cpu_time_s = cpu_time_s
        #: True for the rows :meth:`decimated` kept (for plots), not every recorded row.
        self.decimated_rows = False

    def __repr__(self) -> str:
        return (f"RunResult({len(self.names)} signals, {self.record.rows} rows, steps={self.steps}, "
                f"status={self.status!r})")

    @property
    def time(self) -> np.ndarray:
        """Recorded times, s."""
        return self.record.time

    @property
    def data(self) -> np.ndarray:
        """Recorded values, shape ``(len(time), len(names))``."""
        return self.record.data

    @property
    def rows(self) -> int:
        """Number of recorded rows."""
        return self.record.rows

    @property
    def partial(self) -> bool:
        """True when the run stopped before its stop time."""
        return self.status != "complete"

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def column(self, name: str) -> np.ndarray:
        """Recorded values of signal ``name`` (``component.port``)."""
        try:
            index = self.names.index(name)
        except ValueError:
            raise SimulationError(f"signal {name!r} was not recorded") from None
        return self.record.column(index)

    def decimated(self, buckets: int) -> RunResult:
        """The same run with the rows a line plot at ``buckets`` points needs
        (:func:`hfcosim.cosim.recorder.decimate`); itself when it has at most ``4 * buckets`` rows."""
        record = decimate(self.record, buckets)
        if record is self.record:
            return self
        out = RunResult(self.names, steps=self.steps, wall_time_s=self.wall_time_s,
                        simulated_time_s=self.simulated_time_s, status=self.status, error=self.error,
                        metrics=self.metrics, record=record)
        out.decimated_rows = True
        return out


class System:
    """Components and connections, checked and stepped on a fixed grid.

    Parameters
    ----------
    components : sequence of Component
    connections : sequence of Connection
    start_time, stop_time, step : float
        ``t0``, ``t_end`` and the communication step ``h`` (s); the run has
        ``round((t_end - t0) / h)`` steps.
    output_interval : float, optional
        Recording interval (s), a multiple of ``h``; default ``h``.
    record : sequence of str, optional
        Signals to record (``component.port`` or ``component.*``); default every output.
    algorithm : {"gauss_seidel", "jacobi"}, optional
        See the module docstring; default ``"gauss_seidel"``.
    input_values : mapping, optional
        ``{(component, port): value}`` for inputs that are not connected: held at that
        value for the whole run (recorded in the run's metrics as ``unconnected_inputs``).

    Attributes
    ----------
    batches : list of (str, list of str)
        The batches of the last :meth:`run` (module docstring, "Batches"): the phase and
        the names of the components driven in one call.
    loop_steps : int
        The steps of the last :meth:`run` made by the batches' call for whole steps
        (module docstring, "Batches"); 0 when there was none.

    Raises
    ------
    WiringError
        Unknown component or port, an input wired twice, an unwired input, an
        algebraic loop (named by its ports).
    """

    def __init__(self, components: Sequence[Component], connections: Sequence[Connection],
                 start_time: float, stop_time: float, step: float,
                 output_interval: float | None = None, record: Sequence[str] | None = None,
                 algorithm: str | None = None,
                 input_values: Mapping[tuple[str, str], float] | None = None) -> None:
        self.components = list(components)
        self.algorithm = algorithm or "gauss_seidel"
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(f"unknown algorithm {algorithm!r}; allowed: {', '.join(ALGORITHMS)}",
                              key="scenario.algorithm")
        self.input_values = {tuple(k): float(v) for k, v in (input_values or {}).items()}
        self.connections = list(connections)
        self.start_time = float(start_time)
        self.step = float(step)
        if not self.step > 0 or not math.isfinite(self.step):
            raise ConfigError(f"step must be a finite number > 0, got {step}")
        steps = (float(stop_time) - self.start_time) / self.step
        if not steps <= MAX_STEPS:
            raise ConfigError(f"(stop_time - start_time) / step = {steps:g} steps; allowed: at most "
                              f"{MAX_STEPS:g} steps (a longer step or a shorter run)")
        self.n_steps = int(round(steps))
        if self.n_steps < 1:
            raise ConfigError(f"stop_time {stop_time} must be at least one step after "
                              f"start_time {start_time}")
        interval = self.step if output_interval is None else float(output_interval)
        self.record_every = int(round(interval / self.step))
        if self.record_every < 1 or abs(self.record_every * self.step - interval) > 1e-9 * interval:
            raise ConfigError(f"output_interval {interval} must be a positive multiple of the "
                              f"step {self.step}")
        self.batches: list[tuple[str, list[str]]] = []
        self.loop_steps = 0
        self._by_name = {}
        for c in self.components:
            if not isinstance(c, Component):
                raise WiringError(f"{c!r} is not a Component")
            if c.name in self._by_name:
                raise WiringError(f"two components are named {c.name!r}")
            self._by_name[c.name] = c
        self._layout()
        self._check_and_order()
        self._record_plan(record)
        values = (self.n_steps // self.record_every + 1) * max(len(self._record_idx), 1)
        if values > MAX_RECORDED_VALUES:
            raise ConfigError(f"the run would record {values:g} values; allowed: at most "
                              f"{MAX_RECORDED_VALUES:g} (a longer output_interval, fewer signals in record "
                              f"or a shorter run)")

    def __getitem__(self, name: str) -> Component:
        return self._by_name[name]

    # -- wiring checks --------------------------------------------------------

    def _component(self, name, conn):
        try:
            return self._by_name[name]
        except KeyError:
            raise WiringError(f"connection {conn}: no component {name!r}; components: "
                              f"{', '.join(self._by_name)}") from None

    def _layout(self):
        offset = 0
        self._in_slot, self._out_slot = {}, {}
        for c in self.components:
            self._in_slot[c.name] = offset
            offset += len(c.inputs)
            self._out_slot[c.name] = offset
            offset += len(c.outputs)
        self._source_of = {}
        delayed = []
        for conn in self.connections:
            src, dst = self._component(conn.source[0], conn), self._component(conn.target[0], conn)
            src_idx = self._out_slot[src.name] + src.output_index(conn.source[1])
            dst_idx = self._in_slot[dst.name] + dst.input_index(conn.target[1])
            if conn.target in self._source_of:
                raise WiringError(f"input {'.'.join(conn.target)} is wired twice: from "
                                  f"{self._source_of[conn.target][0]} and {conn}")
            if conn.delay:
                delayed.append((offset, src_idx, conn.initial))
                src_idx = offset
                offset += 1
            self._source_of[conn.target] = (conn, src_idx, dst_idx)
        fixed = {}
        for (name, port), value in self.input_values.items():
            comp = self._by_name.get(name)
            if comp is None:
                raise WiringError(f"input value for {name}.{port}: no component {name!r}")
            idx = self._in_slot[name] + comp.input_index(port)
            if (name, port) in self._source_of:
                raise WiringError(f"input {name}.{port} is connected ({self._source_of[(name, port)][0]}) "
                                  f"and also given a value; keep one")
            fixed[idx] = value
        unwired = [f"{c.name}.{p}" for c in self.components for p in c.inputs
                   if (c.name, p) not in self._source_of and (c.name, p) not in self.input_values]
        if unwired:
            raise WiringError(f"unwired input(s): {', '.join(unwired)}; connect each input "
                              f"to an output, or give it a value (inputs = {{port = value}}) or "
                              f"use_start = true in its component's table")
        self.signals = np.zeros(offset)
        for slot, _, initial in delayed:
            self.signals[slot] = initial
        for idx, value in fixed.items():
            self.signals[idx] = value
        self._delay_dst = np.array([d[0] for d in delayed], dtype=np.intp)
        self._delay_src = np.array([d[1] for d in delayed], dtype=np.intp)
        for c in self.components:
            i0, o0 = self._in_slot[c.name], self._out_slot[c.name]
            c.bind(self.signals[i0:i0 + len(c.inputs)], self.signals[o0:o0 + len(c.outputs)])

    def _check_and_order(self):
        # Port graph: output (A, p) -> output (B, o) when A.p feeds B.i without delay
        # and B.o depends directly on B.i.  A cycle is an algebraic loop.
        edges = {}
        comp_deps = {c.name: set() for c in self.components}
        for (dst_name, dst_port), (conn, _, _) in self._source_of.items():
            if conn.delay:
                continue
            dst = self._by_name[dst_name]
            for out, deps in dst.feedthrough.items():
                if dst_port in deps:
                    edges.setdefault(conn.source, set()).add((dst_name, out))
                    comp_deps[dst_name].add(conn.source[0])
        loop = _find_cycle(edges)
        if loop:
            path = " -> ".join(".".join(p) for p in loop)
            raise WiringError(f"algebraic loop: {path}; break it with a one-step delay "
                              f"(a connection table with delay = 1)")
        order, done, visiting = [], set(), set()

        def visit(name, trail):
            if name in done:
                return
            if name in visiting:
                raise WiringError("components " + " -> ".join(trail + [name]) + " depend on each "
                                  "other directly through different ports; declare a delay")
            visiting.add(name)
            for dep in sorted(comp_deps[name]):
                if dep != name:
                    visit(dep, trail + [name])
            visiting.discard(name)
            done.add(name)
            order.append(self._by_name[name])

        for c in self.components:
            visit(c.name, [])
        self.order = order
        plan = []
        for c in order:
            idx = [(s, d) for (n, _), (_, s, d) in self._source_of.items() if n == c.name]
            idx.sort(key=lambda x: x[1])
            src = np.array([s for s, _ in idx], dtype=np.intp)
            i0 = self._in_slot[c.name]
            # every input connected: one slice; some held at a given value: their indices
            dst = (slice(i0, i0 + len(c.inputs)) if len(idx) == len(c.inputs)
                   else np.array([d for _, d in idx], dtype=np.intp))
            plan.append((c, dst, src if c.has_feedthrough and len(src) else None))
        self._output_plan = plan
        all_idx = sorted(((s, d) for _, s, d in self._source_of.values()), key=lambda x: x[1])
        self._all_src = np.array([s for s, _ in all_idx], dtype=np.intp)
        self._all_dst = np.array([d for _, d in all_idx], dtype=np.intp)
        self._stateful = [c for c in order if c.stateful]

    def _record_plan(self, record):
        names, idx = [], []
        available = [(c.name, p, self._out_slot[c.name] + k)
                     for c in self.components for k, p in enumerate(c.outputs)]
        patterns = list(record) if record else ["*"]
        for pattern in patterns:
            matched = [a for a in available
                       if pattern == "*" or pattern == f"{a[0]}.{a[1]}" or pattern == f"{a[0]}.*"]
            if not matched:
                raise ConfigError(f"record pattern {pattern!r} matches no output; write "
                                  f"'component.port' or 'component.*'", key="scenario.record")
            for comp, port, i in matched:
                if f"{comp}.{port}" not in names:
                    names.append(f"{comp}.{port}")
                    idx.append(i)
        self.record_names = names
        self._record_idx = np.array(idx, dtype=np.intp)

    # -- running ----------------------------------------------------------------

    def run(self, progress: Callable[[float, float], Any] | None = None, progress_every: float = 0.5,
            log_path: str | Path | None = None, recorder: Recorder | None = None) -> RunResult:
        """Run from ``start_time`` to the stop time.

        Parameters
        ----------
        progress : callable, optional
            ``progress(fraction_done, t)`` called about every ``progress_every``
            wall-clock seconds.
        log_path : str or Path, optional
            Where to write the components' own log messages (an FMU's logger callback,
            one line per message: ``component [status] category: message``), if any.
        recorder : Recorder, optional
            Where the recorded rows go (:mod:`hfcosim.cosim.recorder`): default in memory;
            a :class:`~hfcosim.cosim.recorder.StreamRecorder` writes them to disk in chunks.

        Returns
        -------
        RunResult
            Recorded data so far, also when the run was interrupted (Ctrl-C) or a
            component failed; ``status`` says which.
        """
        t0, h, n = self.start_time, self.step, self.n_steps
        n_rec = n // self.record_every + 1
        recorder = Recorder() if recorder is None else recorder
        rec, times = recorder.start(self.record_names, n_rec, self._undefined_allowed())
        last = len(times) - 1     # the buffers hold rows base .. base + last of the run
        status, error, k, j, base = "complete", "", 0, 0, 0
        signals, rec_idx, every = self.signals, self._record_idx, self.record_every
        plan, stateful = self._output_plan, self._stateful
        # Jacobi: after t0 every component computes its outputs from the inputs copied
        # at the previous step; Gauss-Seidel keeps the ordered copies every step.
        step_plan = [(c, None, None) for c, _, _ in plan] if self.algorithm == "jacobi" else plan
        all_src, all_dst = self._all_src, self._all_dst
        delay_src, delay_dst = self._delay_src, self._delay_dst
        has_delay = len(delay_src) > 0
        wall0, cpu0 = time.perf_counter(), time.process_time()
        next_report = wall0 + progress_every
        self.batches, self.loop_steps = [], 0
        froze = False
        try:
            for c in self.order:
                c.setup(t0, h)
            plan, step_plan, stateful, copy_inputs = self._fuse_batches(plan, step_plan, stateful)
            steps = self._steps_call(step_plan, stateful, copy_inputs, rec, times, t0, h)
            # The objects made so far (modules, components, their set-up) leave the garbage
            # collector's scans while the loop runs: a full collection then looks at what the run
            # makes, not at the whole interpreter (measured in docs/architecture.md, "Hot path").
            # Not when someone froze already (the real-time cycle timer, which also unfreezes).
            if gc.get_freeze_count() == 0:
                gc.freeze()
                froze = True
            wall0, cpu0 = time.perf_counter(), time.process_time()
            while True:
                t = t0 + k * h
                for c, dst, src in plan:
                    if src is not None:
                        signals[dst] = signals[src]
                    c.output(t)
                plan = step_plan
                if k % every == 0:
                    r = j - base
                    rec[r] = signals[rec_idx]
                    times[r] = t
                    j += 1
                    if r == last:
                        base = recorder.flush(j)
                if k == n:
                    break
                if copy_inputs:  # else the first batch of the advance phase copies them
                    signals[all_dst] = signals[all_src]
                    if has_delay:
                        signals[delay_dst] = signals[delay_src]
                for c in stateful:
                    c.advance(t, h)
                k += 1
                if (k & 255) == 0:
                    self._check_finite(t + h)
                    if progress is not None:
                        now = time.perf_counter()
                        if now >= next_report:
                            progress(k / n, t + h)
                            next_report = now + progress_every
                if steps is not None:
                    # whole steps in one call, up to (not including) the next step at which
                    # the loop has more to do: the check above, a flush, the last step
                    stop = min(k | 255, n, -(-k // every) * every + (last - (j - base)) * every)
                    if stop > k:
                        k0 = k
                        k, r, failure = steps(k, stop, j - base)
                        j = base + r
                        self.loop_steps += k - k0
                        if failure is not None:
                            raise failure
            self._check_finite(t)
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP as hfcosim.cosim.interrupts.Terminated
            status, error = "interrupted", str(exc)
        except HfcosimError as exc:
            status, error = "failed", str(exc)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            status, error = "failed", f"numerical failure{_culprit(exc)} at t = {t0 + k * h:g} s: {exc}"
        except Exception as exc:  # any component error keeps the data recorded so far
            status, error = "failed", (f"{type(exc).__name__}{_culprit(exc)} at t = {t0 + k * h:g} s: "
                                       f"{exc}")
        finally:
            if froze:
                gc.unfreeze()
        wall = time.perf_counter() - wall0 - recorder.busy_s   # stepping, not the recorder's writes
        cpu = time.process_time() - cpu0
        record, status, error = recorder.finish(j, status, error)
        self.undefined_samples = dict(recorder.undefined_samples)
        metrics = {}
        for c in self.components:
            try:
                for key, value in c.metrics().items():
                    metrics[f"{c.name}.{key}" if key in metrics else key] = value
            except Exception as exc:  # a metric must never lose the recorded data
                metrics[f"{c.name}.metrics_error"] = str(exc)
        if log_path is not None:
            self.write_log(log_path)
        if self.input_values:
            metrics["unconnected_inputs"] = {f"{n}.{p}": v for (n, p), v in self.input_values.items()}
        if self.undefined_samples:
            metrics["undefined_samples"] = dict(self.undefined_samples)
        steps = k
        return RunResult(self.record_names, steps=steps, wall_time_s=wall, simulated_time_s=steps * h,
                         status=status, error=error, metrics=metrics, cpu_time_s=cpu, record=record)

    def _fuse_batches(self, plan, step_plan, stateful):
        """The plans with each maximal run of batched components as one call ("Batches").

        Returns (plan, step_plan, stateful, copy_inputs); ``copy_inputs`` is False when the
        first entry of the advance phase is a batch, which then makes the input copies.
        """
        handles = {}
        for c in self.order:
            handle = c.step_batch()
            if handle is not None:
                handles[id(c)] = handle
        if not handles:
            return plan, step_plan, stateful, True
        signals = self.signals

        def runs(entries):
            """(handles, entries) of maximal runs of batched neighbours, or (None, [entry])."""
            i = 0
            while i < len(entries):
                first = handles.get(id(entries[i][0]))
                j = i + 1
                if first is not None:
                    while j < len(entries):
                        other = handles.get(id(entries[j][0]))
                        if other is None or other.fuse != first.fuse:
                            break
                        j += 1
                yield (None if first is None else [handles[id(e[0])] for e in entries[i:j]]), entries[i:j]
                i = j

        delayed = set(self._delay_dst.tolist())  # written in the advance phase only
        every = np.arange(signals.size)

        def fuse_outputs(entries):
            # A Python component after a batch whose sources all come from the batch or before
            # it (or from delay slots) has its input copy made by the batch: the values are the
            # same, as no one else writes those outputs in between.
            written, out, last = set(), [], None
            for group, members in runs(entries):
                for c, _, _ in members:
                    o0 = self._out_slot[c.name]
                    written.update(range(o0, o0 + len(c.outputs)))
                if group is not None:
                    last = [group, members, [], set(written)]  # a list: a batch to fuse below
                    out.append(last)
                    continue
                (c, dst, src), = members
                if last is not None and src is not None and all(
                        i in last[3] or i in delayed for i in src.tolist()):
                    last[2].append((None, every[dst], src))
                    members = [(c, None, None)]
                out += members
            plan_out = []
            for entry in out:
                if not isinstance(entry, list):  # a component's own (c, dst, src)
                    plan_out.append(entry)
                    continue
                group, members, hoisted, _ = entry
                items = [(b, None if src is None else every[dst], src)
                         for b, (_, dst, src) in zip(group, members)] + hoisted
                names = [c.name for c, _, _ in members]
                self.batches.append(("output", names))
                plan_out.append((_Batch(names, getattr(group[0], "steps", None),
                                        output=group[0].fuse("output", items, signals)), None, None))
            return plan_out

        new_plan = fuse_outputs(plan)
        new_step_plan = new_plan if step_plan is plan else fuse_outputs(step_plan)
        new_stateful, copy_inputs = [], True
        for group, members in runs([(c, None, None) for c in stateful]):
            if group is None:
                new_stateful += [c for c, _, _ in members]
                continue
            items = [(b, None, None) for b in group]
            if not new_stateful:  # the first entry of the phase: the input copies go first
                copies = [(None, self._all_dst, self._all_src)]
                if len(self._delay_src):
                    copies.append((None, self._delay_dst, self._delay_src))
                items = copies + items
                copy_inputs = False
            names = [c.name for c, _, _ in members]
            self.batches.append(("advance", names))
            new_stateful.append(_Batch(names, getattr(group[0], "steps", None),
                                       advance=group[0].fuse("advance", items, signals)))
        return new_plan, new_step_plan, new_stateful, copy_inputs

    def _steps_call(self, step_plan, stateful, copy_inputs, rec, times, t0, h):
        """The handles' call for whole steps ("Batches"), or None.

        Only when the output phase after ``t0`` is one batch, the advance phase one batch
        that makes every input copy, and both come with the same ``steps``: then no Python
        component is in the loop.
        """
        if copy_inputs or len(step_plan) != 1 or len(stateful) != 1:
            return None
        out, adv = step_plan[0][0], stateful[0]
        if not (isinstance(out, _Batch) and isinstance(adv, _Batch) and out.steps is not None
                and out.steps is adv.steps and "output" in out.__dict__ and "advance" in adv.__dict__):
            return None
        return out.steps(out.output, adv.advance, rec, times, self._record_idx, self.record_every, t0, h)

    def log_lines(self) -> list[str]:
        """The log messages the components kept (an FMU's ``log``), one line each."""
        lines = []
        for c in self.components:
            dropped = getattr(c, "log_dropped", 0)
            if dropped:
                lines.append(f"{c.name}: {dropped} earlier messages not kept")
            for status, category, message in getattr(c, "log", ()):
                lines.append(f"{c.name} [{status}] {category}: {message}")
        return lines

    def write_log(self, path: str | Path) -> bool:
        """Write :meth:`log_lines` to ``path`` if there are any; True if written."""
        lines = self.log_lines()
        if lines:
            Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
        return bool(lines)

    def _undefined_allowed(self):
        """Per recorded signal: may it be non-finite (its component's ``undefined_outputs``)?"""
        allowed = np.zeros(len(self.record_names), dtype=bool)
        for i, name in enumerate(self.record_names):
            comp, port = name.split(".", 1)
            marks = getattr(self._by_name[comp], "undefined_outputs", ())
            allowed[i] = marks == "*" or port in marks
        return allowed

    def _check_finite(self, t):
        signals = self.signals
        if not np.isfinite(signals).all():
            bad = [f"{c.name}.{p}" for c in self.components
                   for p, v in zip(c.outputs, c.y) if not math.isfinite(v)]
            raise SimulationError(f"non-finite value in {', '.join(bad) or 'a delayed input'} "
                                  f"by t = {t:g} s (unstable or bad parameters?)")

    def close(self) -> None:
        """Close every component (idempotent)."""
        for c in self.components:
            c.close()

    def __enter__(self) -> System:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Batch:
    """Stands in a plan for a run of batched components: one ``output(t)`` or ``advance(t, h)`` call."""

    def __init__(self, names, steps=None, output=None, advance=None):
        self.name = "+".join(names)
        self.steps = steps  # the handles' call for whole steps (System._steps_call), or None
        if output is not None:
            self.output = output
        if advance is not None:
            self.advance = advance


def _culprit(exc):
    """`` in component 'NAME'`` for the innermost component method in ``exc``'s traceback."""
    tb, name = exc.__traceback__, None
    while tb is not None:
        owner = tb.tb_frame.f_locals.get("self")
        if isinstance(owner, Component):
            name = owner.name
        tb = tb.tb_next
    return f" in component {name!r}" if name else ""


def _find_cycle(edges):
    """Return one cycle of the directed graph ``edges`` as a node list, or None."""
    state, stack = {}, []

    def dfs(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if state.get(nxt) is None:
                found = dfs(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if state.get(node) is None:
            found = dfs(node)
            if found:
                return found
    return None
