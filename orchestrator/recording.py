"""Observers: called after initialization and after each macro step with the value buffer.

:class:`Recorder` streams every row (``time`` and every output of every component) to disk as it
is produced, so memory does not grow with the length of a run:

* a *spool*: the raw float64 rows, one ``os.write`` per row (a row is in the operating system's
  hands as soon as its step is finished, so it survives the death of the process that wrote it);
  :func:`read_spool` maps it back (``numpy.memmap``) for the in-memory result;
* the CSV (default; header ``time [s],Component.variable [unit],...``, values with 17 significant
  digits so the file round-trips bit-identically), written in chunks and flushed at least every
  :data:`FLUSH_SECONDS` of wall time (by a helper thread, also while an FMU call hangs); or a columnar ``.npz`` (one array per signal plus ``time``
  and ``__units__``) assembled column by column from the spool when the run ends.

:func:`write_results` turns a spool into the CSV/NPZ file (used again by a supervisor whose
simulation process died, see ``boostsim run``); :class:`SpoolFollower` writes the CSV of a spool that
another process is filling, as its rows arrive (a supervisor formats the CSV on its own core while the
simulation runs).  :class:`ProgressBar` shows a ``rich.progress`` bar.
"""
from __future__ import annotations

import json
import os
import tempfile
import threading
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Protocol

import numpy as np

FORMATS = ("csv", "npz")
#: the CSV is flushed to the operating system at least this often (wall time)
FLUSH_SECONDS = 1.0
#: rows formatted per CSV write (also the rows per chunk when an NPZ is assembled)
CHUNK_ROWS = 4096


@dataclass
class Signal:
    """A recorded output: ``Component.variable`` with its unit and slot in the value buffer."""

    name: str
    unit: Optional[str]
    type: str
    index: int


class Observer(Protocol):
    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None: ...
    def observe(self, t: float, values: np.ndarray) -> None: ...
    def finish(self, status: str) -> None: ...


def column_label(name: str, unit: Optional[str]) -> str:
    return f"{name} [{unit}]" if unit else name


def csv_header(signals: list[Signal]) -> str:
    return ",".join([column_label("time", "s")] + [column_label(s.name, s.unit) for s in signals])


def _csv_formats(signals: list[Signal]) -> list[str]:
    return ["%.17g"] + ["%d" if s.type in ("Integer", "Boolean") else "%.17g" for s in signals]


def _write_csv_rows(f: Any, rows: np.ndarray, fmts: list[str]) -> None:
    """``rows`` as CSV lines, as ``numpy.savetxt(f, rows, fmt=fmts, delimiter=",")`` writes them (the same
    bytes), formatted from Python floats (``tolist``: no numpy scalar per value)."""
    line = ",".join(fmts) + "\n"
    f.write("".join([line % tuple(row) for row in rows.tolist()]))


def _column(rows: np.ndarray, j: int, type_: str) -> np.ndarray:
    col = rows[:, j]
    return col.astype(np.int64) if type_ == "Integer" else col.astype(bool) if type_ == "Boolean" else col


def write_signals_file(path: Path, signals: list[Signal]) -> None:
    """The spool's column description (JSON), for a process that reads a spool it did not write."""
    path.write_text(json.dumps([[s.name, s.unit, s.type, s.index] for s in signals]))


def read_signals_file(path: Path) -> list[Signal]:
    return [Signal(*item) for item in json.loads(Path(path).read_text())]


def read_spool(spool: Any, width: int) -> np.ndarray:
    """The complete rows of a spool (path or open file) as a read-only ``(rows, width)`` array."""
    size = os.fstat(spool.fileno()).st_size if hasattr(spool, "fileno") else os.path.getsize(spool)
    rows = size // (8 * width)
    if rows == 0:
        return np.zeros((0, width))
    return np.memmap(spool, dtype=np.float64, mode="r", shape=(rows, width))


def write_npz(path: Path, rows: np.ndarray, signals: list[Signal]) -> None:
    """An ``.npz`` like ``numpy.savez`` (uncompressed), written column by column in chunks."""
    arrays: list[tuple[str, int, Any]] = [("time", 0, np.dtype(np.float64))]
    arrays += [(s.name, j, np.dtype(np.int64 if s.type == "Integer" else bool if s.type == "Boolean" else np.float64))
               for j, s in enumerate(signals, start=1)]
    n = rows.shape[0]
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, j, dtype in arrays:
            with zf.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array_header_1_0(f, {"descr": np.lib.format.dtype_to_descr(dtype),
                                                         "fortran_order": False, "shape": (n,)})
                for i in range(0, n, CHUNK_ROWS * 16):
                    f.write(np.ascontiguousarray(rows[i:i + CHUNK_ROWS * 16, j]).astype(dtype).tobytes())
        with zf.open("__units__.npy", "w") as f:
            np.lib.format.write_array(f, np.array([s.unit or "" for s in signals]))


def write_results(path: Path, rows: np.ndarray, signals: list[Signal], fmt: str = "csv") -> Path:
    """Write recorded ``rows`` (``time`` + signals) to ``path`` as CSV or NPZ (overwrites)."""
    path = Path(path)
    if fmt == "npz":
        write_npz(path, rows, signals)
        return path
    fmts = _csv_formats(signals)
    with open(path, "w", newline="") as f:
        f.write(csv_header(signals) + "\n")
        for i in range(0, rows.shape[0], CHUNK_ROWS):
            _write_csv_rows(f, rows[i:i + CHUNK_ROWS], fmts)
    return path


class SpoolFollower:
    """The CSV of a spool that another process writes (:class:`Recorder` with ``path=None``), written as its
    rows arrive: :meth:`update` appends the rows completed since the last call (and flushes). The same bytes as :func:`write_results` of the whole spool. The header is written at once;
    raises OSError when the file cannot be written."""

    def __init__(self, spool: Path, path: Path, signals: list[Signal]) -> None:
        self._row_bytes = 8 * (len(signals) + 1)
        self._fmts = _csv_formats(signals)
        self._done = 0  # rows written
        self._csv: Any = open(path, "w", newline="")
        try:
            self._csv.write(csv_header(signals) + "\n")
            self._csv.flush()
            self._spool = os.open(spool, os.O_RDONLY)
        except BaseException:
            self._csv.close()
            raise

    def update(self) -> None:
        rows = os.fstat(self._spool).st_size // self._row_bytes
        while self._done < rows:
            n = min(rows - self._done, CHUNK_ROWS)
            data = os.pread(self._spool, n * self._row_bytes, self._done * self._row_bytes)
            n = len(data) // self._row_bytes
            if n == 0:
                break
            chunk = np.frombuffer(data, dtype=np.float64, count=n * (self._row_bytes // 8)).reshape(n, -1)
            _write_csv_rows(self._csv, chunk, self._fmts)
            self._done += n
        self._csv.flush()

    def close(self) -> None:
        if self._csv is not None:
            self._csv.close()
            os.close(self._spool)
            self._csv = None


class Recorder:
    """Record ``time`` and every signal, streamed to disk (see the module docstring).

    ``path``: the results file (CSV written as the run goes, NPZ at :meth:`finish`); None keeps the
    results in an unnamed spool file only.  ``spool_path``: where the spool lives (default: an
    unnamed temporary file; a named one is what a supervising process reads after a crash).
    Files are opened in :meth:`open` (before the first FMU is loaded: an unusable folder fails early).
    """

    def __init__(self, path: Optional[Path] = None, fmt: str = "csv", spool_path: Optional[Path] = None) -> None:
        self.path = None if path is None else Path(path)
        self.fmt = fmt
        self.spool_path = spool_path
        self.signals: list[Signal] = []
        self.rows = 0
        self._spool: Any = None
        self._csv: Any = None
        self._chunk = np.zeros((0, 1))
        self._pending = 0
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._flusher: Optional[threading.Thread] = None
        self._data: Optional[np.ndarray] = None

    def open(self) -> None:
        """Create the results file and the spool (raises OSError when they cannot be written)."""
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.fmt == "csv":
                self._csv = open(self.path, "w", newline="")
            else:
                with open(self.path, "wb"):  # the folder is writable; the NPZ comes at the end
                    pass
        if self.spool_path is not None:
            self._spool = open(self.spool_path, "w+b", buffering=0)
        else:
            self._spool = tempfile.TemporaryFile(buffering=0)

    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None:
        if self._spool is None:
            self.open()
        self.signals = signals
        self._row = np.zeros(len(signals) + 1)
        self._chunk = np.zeros((CHUNK_ROWS, len(signals) + 1))
        self._fmts = _csv_formats(signals)
        self.rows = 0
        if self._csv is not None:
            self._csv.write(csv_header(signals) + "\n")
            self._csv.flush()
            self._flusher = threading.Thread(target=self._flush_every_second, name="csv-flush", daemon=True)
            self._flusher.start()

    def observe(self, t: float, values: np.ndarray) -> None:
        row = self._row
        row[0] = t
        row[1:] = values
        os.write(self._spool.fileno(), row)  # unbuffered: the row survives a crash of this process
        self.rows += 1
        if self._csv is not None:
            with self._lock:
                self._chunk[self._pending] = row
                self._pending += 1
                if self._pending == CHUNK_ROWS:
                    self._flush_csv()

    def _flush_csv(self) -> None:
        if self._pending:
            _write_csv_rows(self._csv, self._chunk[: self._pending], self._fmts)
            self._pending = 0
        self._csv.flush()

    def _flush_every_second(self) -> None:
        """Helper thread: rows never wait longer than FLUSH_SECONDS in memory."""
        while not self._done.wait(FLUSH_SECONDS):
            with self._lock:
                if self._csv is not None and self._pending:
                    self._flush_csv()

    def finish(self, status: str) -> None:
        """Complete the results file (CSV tail or the NPZ) and map the spool for :meth:`columns`."""
        if self._spool is None:
            return
        self._stop_flusher()
        if self._csv is not None:
            try:
                self._flush_csv()
            finally:
                self._csv.close()
                self._csv = None
        self._data = read_spool(self._spool, len(self.signals) + 1)
        if self.path is not None and self.fmt == "npz":
            write_npz(self.path, self._data, self.signals)
        self._spool.close()
        self._spool = None

    def _stop_flusher(self) -> None:
        self._done.set()
        if self._flusher is not None:
            self._flusher.join()
            self._flusher = None

    def close(self) -> None:
        """Release the files without completing them (after an error before the first step)."""
        self._stop_flusher()
        for f in (self._csv, self._spool):
            if f is not None:
                f.close()
        self._csv = self._spool = None

    @property
    def last_time(self) -> float:
        """Time of the last recorded row (NaN before the first)."""
        return float(self._row[0]) if self.rows else float("nan")

    # -- results ---------------------------------------------------------------------------------
    def _rows(self) -> np.ndarray:
        return self._data if self._data is not None else np.zeros((0, len(self.signals) + 1))

    @property
    def time(self) -> np.ndarray:
        return self._rows()[:, 0]

    def columns(self) -> dict[str, np.ndarray]:
        """Signal name -> recorded values (Integer/Boolean as their numeric types)."""
        rows = self._rows()
        return {s.name: _column(rows, j, s.type) for j, s in enumerate(self.signals, start=1)}


class MemoryRecorder:
    """Record ``time`` and every signal in memory only (no spool, no file): for runs whose caller keeps
    only what it computes from the result (a campaign's summary row), where a crash loses nothing
    that :class:`Recorder`'s spool would save. The same :meth:`columns` and :attr:`time` as
    :class:`Recorder`, bit for bit."""

    def __init__(self) -> None:
        self.signals: list[Signal] = []
        self.rows = 0
        self._data = np.zeros((0, 1))

    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None:
        self.signals = signals
        self.rows = 0
        # n_steps rows (the initial one and the whole steps) + a shortened last step, as Session.run counts
        self._data = np.empty((n_steps + 1, len(signals) + 1))

    def observe(self, t: float, values: np.ndarray) -> None:
        row = self._data[self.rows]
        row[0] = t
        row[1:] = values
        self.rows += 1

    def finish(self, status: str) -> None:
        pass

    @property
    def time(self) -> np.ndarray:
        return self._data[:self.rows, 0]

    def columns(self) -> dict[str, np.ndarray]:
        """Signal name -> recorded values (Integer/Boolean as their numeric types)."""
        rows = self._data[:self.rows]
        return {s.name: _column(rows, j, s.type) for j, s in enumerate(self.signals, start=1)}


class ProgressBar:
    """A ``rich.progress`` bar over simulated time."""

    def __init__(self, description: str = "simulating") -> None:
        self.description = description
        self._progress: Any = None
        self._every = 1
        self._count = 0

    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                  TextColumn("t = {task.completed:.3f} / {task.total:.3f} s"), TimeElapsedColumn(),
                                  transient=False)
        self._progress.start()
        self._task = self._progress.add_task(self.description, total=t_end - t0)
        self._t0 = t0
        self._every = max(1, min(n_steps // 200, 1000))

    def observe(self, t: float, values: np.ndarray) -> None:
        self._count += 1
        if self._count % self._every == 0:
            self._progress.update(self._task, completed=t - self._t0)

    def finish(self, status: str) -> None:
        if self._progress is not None:
            self._progress.update(self._task, description=f"{self.description}: {status}")
            self._progress.stop()
