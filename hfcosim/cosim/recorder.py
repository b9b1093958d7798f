"""Recording a run and writing its run folder: results.csv (and results.parquet), metrics.json.

The master hands every recorded row to a *recorder* (:class:`Recorder`): it asks the
recorder for a buffer of rows, fills it and calls :meth:`Recorder.flush` each time the
buffer is full.  Two recorders:

* :class:`Recorder` keeps the whole record in memory (one preallocated array, returned
  without a copy when the run completes): what ``System.run()`` uses by default;
* :class:`StreamRecorder` holds about :data:`CHUNK_VALUES` values at a time.  Each full chunk is
  appended to ``results.csv`` (formatted as ``numpy.savetxt(fmt="%.10g")`` formats it, so
  the file is byte for byte the one the in-memory path writes), optionally to
  ``results.parquet`` (one row group a chunk), and to a *spill file*: the rows in full
  float64 precision, one column after the other, in a hidden file of the run folder.
  The scenario kinds read their columns back from the spill file (their metrics need
  every digit, the CSV has ten), so a run's memory does not grow with simulated time;
  the run folder deletes the spill file once the metrics and plots are written.

Both recorders keep only the rows before the first non-finite value a component does not
declare as possibly undefined (the error names the signal and time), and count the
non-finite samples of the declared ones.

Every file is written to a temporary name in the same folder and renamed, so a reader
never sees a half-written file; an interrupted run's files say ``"status"`` partial.
"""

from __future__ import annotations

import json
import math
import os
import time as _clock
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterator, Mapping, Sequence

import numpy as np

from ..errors import SimulationError
from .interrupts import deferred_interrupts

if TYPE_CHECKING:
    from .master import RunResult

__all__ = ["write_text_atomic", "write_results_csv", "write_metrics", "undefined_metrics", "Record",
           "MemoryRecord", "SpillRecord", "Recorder", "StreamRecorder", "CHUNK_VALUES", "CSV_FORMAT",
           "csv_rows", "decimate"]

#: Values (rows x columns, time included) a :class:`StreamRecorder` holds before it writes
#: them out.  Chosen: 2^17 values are 1 MB of float64; formatting them for results.csv
#: takes about 7 MB more for a moment (a Python float per value and the text), small
#: beside the interpreter and the FMUs, and a chunk is still thousands of rows (6,241 for
#: the 20 signals of impedance_wall), so the per-chunk costs (one write per column of the
#: spill file) do not count.
CHUNK_VALUES: int = 1 << 17
#: The number format of results.csv (ten significant digits).
CSV_FORMAT: str = "%.10g"
_F8 = np.dtype(np.float64).itemsize


def _block_rows(signals):
    """Rows of a chunk of :data:`CHUNK_VALUES` values with ``signals`` columns and time."""
    return max(1, CHUNK_VALUES // (1 + signals))


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
    os.replace(tmp, path)


def csv_rows(time: np.ndarray, data: np.ndarray) -> str:
    """Rows of results.csv for ``time`` (n,) and ``data`` (n, signals), as ``numpy.savetxt``
    formats them with :data:`CSV_FORMAT`, without the header."""
    table = np.column_stack([time, data])
    if not len(table):
        return ""
    line = ",".join([CSV_FORMAT] * table.shape[1]) + "\n"
    return (line * len(table)) % tuple(table.ravel().tolist())


def _csv_header(names):
    return ",".join(["time", *names]) + "\n"


def write_results_csv(path: str | Path, result: RunResult) -> None:
    """results.csv: first column ``time`` (s), then one column per recorded signal."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(_csv_header(result.names))
        for t, d in result.record.chunks(_block_rows(len(result.names))):
            f.write(csv_rows(t, d))
    os.replace(tmp, path)


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else str(value)
    return value


def write_metrics(path: str | Path, metrics: dict[str, Any]) -> None:
    """metrics.json, keys sorted; non-finite numbers are written as strings."""
    write_text_atomic(path, json.dumps(_jsonable(metrics), indent=2, sort_keys=True) + "\n")


def undefined_metrics(metrics: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys of the metrics that are not finite numbers (nested tables included).

    metrics.json writes them as strings (``"nan"``); this list names them, so a reader is
    told rather than left to find them.
    """
    found = []
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            found += undefined_metrics(value, f"{name}.")
        elif isinstance(value, (float, np.floating)) and not math.isfinite(value):
            found.append(name)
    return sorted(found)


# -- records: what a run recorded ------------------------------------------------------

class Record:
    """The recorded rows of a run: ``time`` and one column per signal (``names``).

    A column is read on demand (:meth:`column`); :attr:`data` assembles every column
    (the whole record in memory), :meth:`chunks` walks the rows a block at a time.
    """

    names: list[str]
    rows: int

    @property
    def time(self) -> np.ndarray:
        """Recorded times, s."""
        raise NotImplementedError

    def column(self, index: int) -> np.ndarray:
        """The values of signal ``names[index]``."""
        raise NotImplementedError

    @property
    def data(self) -> np.ndarray:
        """Every column: shape ``(rows, len(names))``."""
        out = np.empty((self.rows, len(self.names)))
        for i in range(len(self.names)):
            out[:, i] = self.column(i)
        return out

    def chunks(self, rows: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(time, data)`` blocks of at most ``rows`` rows, in order."""
        raise NotImplementedError

    def take(self, rows: np.ndarray) -> MemoryRecord:
        """The given rows (sorted indices) as an in-memory record."""
        rows = np.asarray(rows, dtype=np.intp)
        time, data = np.empty(len(rows)), np.empty((len(rows), len(self.names)))
        start = 0
        for t, d in self.chunks(_block_rows(len(self.names))):
            stop = start + len(t)
            lo, hi = np.searchsorted(rows, [start, stop])
            time[lo:hi], data[lo:hi] = t[rows[lo:hi] - start], d[rows[lo:hi] - start]
            start = stop
        return MemoryRecord(self.names, time, data)

    def close(self) -> None:
        """Release what the record holds on disk (nothing for an in-memory record)."""


class MemoryRecord(Record):
    """A record held in memory: ``time`` (rows,) and ``data`` (rows, signals)."""

    def __init__(self, names: Sequence[str], time: np.ndarray, data: np.ndarray) -> None:
        self.names = list(names)
        self._time, self._data = time, data
        self.rows = len(time)

    @property
    def time(self) -> np.ndarray:
        """Recorded times, s."""
        return self._time

    @property
    def data(self) -> np.ndarray:
        """Every column: shape ``(rows, len(names))``."""
        return self._data

    def column(self, index: int) -> np.ndarray:
        """The values of signal ``names[index]`` (a view)."""
        return self._data[:, index]

    def take(self, rows: np.ndarray) -> MemoryRecord:
        """The given rows as a new in-memory record."""
        rows = np.asarray(rows, dtype=np.intp)
        return MemoryRecord(self.names, self._time[rows], self._data[rows])

    def chunks(self, rows: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(time, data)`` views of at most ``rows`` rows."""
        for start in range(0, self.rows, rows):
            yield self._time[start:start + rows], self._data[start:start + rows]


class SpillRecord(Record):
    """A record in a spill file: float64 columns of ``capacity`` rows each, time first.

    Reading a column reads its ``rows`` values from the file into a new array (no memory
    map, so the pages read are not kept resident after the array is dropped).
    """

    def __init__(self, names: Sequence[str], path: str | Path, rows: int, capacity: int,
                 delete: bool = True) -> None:
        self.names = list(names)
        self.path, self.rows, self.capacity, self._delete = Path(path), int(rows), int(capacity), delete

    def _read(self, col, start, count):
        try:
            with open(self.path, "rb") as f:
                out = np.fromfile(f, dtype=np.float64, count=count, offset=(col * self.capacity + start) * _F8)
        except OSError as exc:
            raise SimulationError(f"cannot read the recorded rows from {self.path}: {exc.strerror}") from None
        if len(out) != count:
            raise SimulationError(f"{self.path} holds fewer recorded rows than the run wrote (truncated?)")
        return out

    @property
    def time(self) -> np.ndarray:
        """Recorded times, s (read from the spill file)."""
        return self._read(0, 0, self.rows)

    def column(self, index: int) -> np.ndarray:
        """The values of signal ``names[index]`` (read from the spill file)."""
        if not -len(self.names) <= index < len(self.names):
            raise IndexError(f"column {index} of {len(self.names)}")
        return self._read(1 + index % len(self.names), 0, self.rows)

    def chunks(self, rows: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(time, data)`` blocks of at most ``rows`` rows, read from the spill file."""
        for start in range(0, self.rows, rows):
            count = min(rows, self.rows - start)
            data = np.empty((count, len(self.names)))
            for i in range(len(self.names)):
                data[:, i] = self._read(1 + i, start, count)
            yield self._read(0, start, count), data

    def close(self) -> None:
        """Delete the spill file (if this record owns it)."""
        if self._delete:
            self.path.unlink(missing_ok=True)


def decimate(record: Record, buckets: int) -> Record:
    """The rows of ``record`` a line plot of any of its columns needs at ``buckets`` points.

    The rows are cut into ``buckets`` runs of equal length; of each run the first and the
    last row are kept and, for every column, the rows of its minimum and its maximum (the
    M4 aggregation: a line drawn through the kept rows covers, in each run, the same range
    as the line through every row).  A kept row keeps every column, so x-y plots of two
    columns draw real samples, and the first non-finite row of a column in a run is kept
    too, so a gap in a line stays a gap.  A record of at most ``4 * buckets`` rows is
    returned as it is.
    """
    if buckets < 1:
        raise ValueError(f"buckets must be at least 1, got {buckets}")
    n = record.rows
    if n <= 4 * buckets:
        return record
    size = -(-n // buckets)
    block = size * max(1, _block_rows(len(record.names)) // size)
    kept, start = [], 0
    for t, d in record.chunks(block):
        m = len(t)
        full = m // size
        for lo, parts in ((0, d[:full * size].reshape(full, size, d.shape[1])), (full * size, d[full * size:][None])):
            if not parts.size:
                continue
            bad = ~np.isfinite(parts)
            picks = np.concatenate([np.zeros((len(parts), 1), np.intp), np.full((len(parts), 1), parts.shape[1] - 1),
                                    np.argmax(bad, 1), np.argmin(np.where(bad, np.inf, parts), 1),
                                    np.argmax(np.where(bad, -np.inf, parts), 1)], axis=1)
            picks += (start + lo + parts.shape[1] * np.arange(len(parts)))[:, None]
            kept.append(np.unique(picks))
        start += m
    return record.take(np.concatenate(kept))


# -- recorders: how the master hands its rows over --------------------------------------

class Recorder:
    """The master's recording interface; this one keeps the whole record in memory.

    The master calls :meth:`start`, writes row ``j`` (counted from 0 over the whole run)
    at index ``j - base`` of the buffers it got, calls ``base = flush(j + 1)`` when it has
    filled the buffers' last row, and ends with :meth:`finish`.  :attr:`busy_s` is the
    wall time the recorder spent writing to disk during the run (the master leaves it out
    of the run's ``wall_time_s``, which stays the time of the stepping itself).
    """

    def __init__(self) -> None:
        self.undefined_samples: dict[str, int] = {}
        self.busy_s = 0.0
        self._first_bad: tuple[int, int, float, float] | None = None

    def start(self, names: Sequence[str], capacity: int,
              allowed: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Begin a run of at most ``capacity`` rows of ``names``.

        ``allowed`` marks the signals whose non-finite values are counted rather than a
        failure (``undefined_outputs`` of their component).  Returns the buffers
        ``(data (rows, signals), time (rows,))`` the master fills.
        """
        self.names, self.capacity = list(names), int(capacity)
        self._allowed = np.zeros(len(self.names), bool) if allowed is None else np.asarray(allowed, bool)
        self._undefined = np.zeros(len(self.names), np.int64)
        self.written = 0       # rows handed over (flushed), counted from the start of the run
        self.kept = 0          # rows kept: those before the first non-finite value
        self._first_bad = None
        self.undefined_samples = {}
        self.busy_s = 0.0
        return self._buffers()

    def _buffers(self):
        self._data, self._time = np.empty((self.capacity, len(self.names))), np.empty(self.capacity)
        return self._data, self._time

    def _check(self, time, data):
        """Rows of ``data`` to keep (a leading run); counts undefined samples of every row."""
        finite = np.isfinite(data)
        if finite.all():
            return 0 if self._first_bad else len(data)
        if self._allowed.any():
            self._undefined[self._allowed] += (~finite[:, self._allowed]).sum(axis=0)
        ok = (finite | self._allowed).all(axis=1)
        if self._first_bad or ok.all():
            return 0 if self._first_bad else len(data)
        first = int(np.argmin(ok))
        col = int(np.argmin(finite[first] | self._allowed))   # the first one that may not be non-finite
        self._first_bad = (self.written + first, col, data[first, col], time[first])
        return first

    def flush(self, rows: int) -> int:
        """The master filled the buffers up to row ``rows`` of the run; returns the new base."""
        self.written = rows
        return rows

    def finish(self, rows: int, status: str = "complete", error: str = "") -> tuple[Record, str, str]:
        """The run ended after ``rows`` rows: the record and the final ``(status, error)``."""
        self.kept = self._check(self._time[:rows], self._data[:rows])
        self.written = rows
        record = self._record()
        return record, *self._verdict(status, error)

    def _record(self):
        j = self.kept
        if j == self.capacity:   # complete: the buffers are the record, no copy
            return MemoryRecord(self.names, self._time, self._data)
        return MemoryRecord(self.names, self._time[:j].copy(), self._data[:j].copy())

    def _verdict(self, status, error):
        self.undefined_samples = {n: int(c) for n, c, a in zip(self.names, self._undefined, self._allowed)
                                  if a and c}
        if self._first_bad is None:
            return status, error
        _, col, value, t = self._first_bad
        what = (f"non-finite value {value!r} of {self.names[col]} at t = {t:g} s; "
                f"the rows from there on are not written")
        return "failed", f"{error}; {what}" if error else what


class StreamRecorder(Recorder):
    """Streams the rows to ``results.csv`` (and ``results.parquet``) in chunks.

    Parameters
    ----------
    csv_path : str or Path
        Where results.csv goes; it is written to a hidden temporary name beside it and
        renamed by :meth:`commit`.
    parquet_path : str or Path, optional
        Also write the rows as Parquet (float64 columns ``time`` and the signal names, one
        row group a chunk), renamed by :meth:`commit` too.
    chunk_rows : int, optional
        Rows held in memory (default: :data:`CHUNK_VALUES` divided by the columns).

    The record :meth:`finish` returns is a :class:`SpillRecord` on the hidden file
    ``.<csv name>.f64`` beside results.csv; its ``close()`` deletes the file.
    """

    def __init__(self, csv_path: str | Path, parquet_path: str | Path | None = None,
                 chunk_rows: int | None = None) -> None:
        super().__init__()
        if chunk_rows is not None and chunk_rows < 1:
            raise ValueError(f"chunk_rows must be at least 1, got {chunk_rows}")
        self.csv_path = Path(csv_path)
        self.parquet_path = Path(parquet_path) if parquet_path is not None else None
        self.chunk_rows = chunk_rows
        self._csv_tmp = self.csv_path.with_name(f".{self.csv_path.name}.tmp")
        self.spill_path = self.csv_path.with_name(f".{self.csv_path.stem}.f64")
        self._pq_tmp = (self.parquet_path.with_name(f".{self.parquet_path.name}.tmp")
                        if self.parquet_path is not None else None)
        self._csv = self._fd = self._pq = None
        self._created: list[Path] = []

    def _buffers(self):
        rows = self.chunk_rows or _block_rows(len(self.names))
        size = max(1, min(rows, self.capacity))
        self._data, self._time = np.empty((size, len(self.names))), np.empty(size)
        try:
            self._csv = open(self._csv_tmp, "w", encoding="utf-8", newline="\n")
            self._created.append(self._csv_tmp)
            self._csv.write(_csv_header(self.names))
            self._fd = os.open(self.spill_path, os.O_RDWR | os.O_CREAT | os.O_TRUNC, 0o600)
            self._created.append(self.spill_path)
            if self._pq_tmp is not None:
                import pyarrow as pa
                import pyarrow.parquet as pq
                schema = pa.schema([(n, pa.float64()) for n in ["time", *self.names]])
                self._created.append(self._pq_tmp)
                self._pq = pq.ParquetWriter(self._pq_tmp, schema)
        except OSError as exc:
            self.discard()
            raise SimulationError(f"cannot write the run's results beside {self.csv_path}: "
                                  f"{exc.strerror or exc}") from None
        return self._data, self._time

    def _write(self, rows):
        """Write the first ``rows`` buffered rows (those kept) to every output."""
        if self._fd is None:
            raise SimulationError(f"{self.csv_path}: the recorder is closed")
        started = _clock.perf_counter()
        try:
            self._write_rows(rows)
        finally:
            self.busy_s += _clock.perf_counter() - started

    def _write_rows(self, rows):
        count = rows - self.written
        keep = self._check(self._time[:count], self._data[:count])
        if keep:
            time, data = self._time[:keep], self._data[:keep]
            text = csv_rows(time, data)
            columns = np.ascontiguousarray(np.column_stack([time, data]).T)
            try:
                with deferred_interrupts():  # a chunk is written whole or not at all
                    self._csv.write(text)
                    for c, values in enumerate(columns):
                        os.pwrite(self._fd, values.data, (c * self.capacity + self.kept) * _F8)
                    if self._pq is not None:
                        import pyarrow as pa
                        self._pq.write_table(pa.Table.from_arrays(list(columns), names=["time", *self.names]))
                    self.kept += keep
                    self.written = rows
            except OSError as exc:
                self._close_files()
                raise SimulationError(f"cannot write the run's results to {self.csv_path}: "
                                      f"{exc.strerror or exc}") from None
        else:
            self.written = rows

    def flush(self, rows: int) -> int:
        """Write the full chunk (rows ``written`` to ``rows`` of the run); returns the new base."""
        self._write(rows)
        return rows

    def finish(self, rows: int, status: str = "complete", error: str = "") -> tuple[Record, str, str]:
        """Write the last rows and close the files; the record reads the spill file."""
        try:
            if self._fd is not None and rows > self.written:
                self._write(rows)
        except SimulationError as exc:
            status, error = "failed", f"{error}; {exc}" if error else str(exc)
        except KeyboardInterrupt as exc:   # held back until the last chunk was written whole
            if status == "complete":
                status, error = "interrupted", str(exc)
        finally:
            self._close_files()
        record = SpillRecord(self.names, self.spill_path, self.kept, self.capacity)
        return record, *self._verdict(status, error)

    def _close_files(self):
        for f in (self._csv, self._pq):
            if f is not None:
                f.close()
        if self._fd is not None:
            os.close(self._fd)
        self._csv = self._fd = self._pq = None

    def commit(self) -> None:
        """Rename results.csv (and results.parquet) from their temporary names into place."""
        os.replace(self._csv_tmp, self.csv_path)
        self._created.remove(self._csv_tmp)
        if self._pq_tmp is not None:
            os.replace(self._pq_tmp, self.parquet_path)
            self._created.remove(self._pq_tmp)

    def discard(self) -> None:
        """Remove the files this recorder created and still holds: the spill file, and the
        temporary results of a run that did not reach :meth:`commit`."""
        self._close_files()
        for path in self._created:
            try:
                path.unlink(missing_ok=True)
            except OSError:   # cleaning up never hides the error that brought us here
                pass
        self._created = []
