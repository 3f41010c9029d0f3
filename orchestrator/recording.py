"""Observers: called after initialization and after each macro step with the value buffer.

:class:`Recorder` keeps every output of every component in a preallocated array and writes it as
CSV (default; header ``time [s],Component.variable [unit],...``, values with 17 significant digits so
the file round-trips bit-identically) or as a columnar ``.npz`` (one array per signal plus ``time``
and ``__units__``).  :class:`ProgressBar` shows a ``rich.progress`` bar.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Protocol

import numpy as np

from .execution import Signal

FORMATS = ("csv", "npz")


class Observer(Protocol):
    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None: ...
    def observe(self, t: float, values: np.ndarray) -> None: ...
    def finish(self, status: str) -> None: ...


def column_label(name: str, unit: Optional[str]) -> str:
    return f"{name} [{unit}]" if unit else name


class Recorder:
    """Record ``time`` and every signal; :meth:`write` saves what was recorded (also after a failure)."""

    def __init__(self) -> None:
        self.signals: list[Signal] = []
        self.data = np.zeros((0, 1))
        self.rows = 0

    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None:
        self.signals = signals
        self.data = np.empty((n_steps + 1, len(signals) + 1))
        self.rows = 0

    def observe(self, t: float, values: np.ndarray) -> None:
        if self.rows == self.data.shape[0]:  # more rows than announced: grow
            self.data = np.concatenate([self.data, np.empty_like(self.data)])
        row = self.data[self.rows]
        row[0] = t
        row[1:] = values
        self.rows += 1

    def finish(self, status: str) -> None:
        pass

    # -- results ---------------------------------------------------------------------------------
    @property
    def time(self) -> np.ndarray:
        return self.data[: self.rows, 0].copy()

    def columns(self) -> dict[str, np.ndarray]:
        """Signal name -> recorded values (Integer/Boolean as their numeric types)."""
        out = {}
        for j, s in enumerate(self.signals, start=1):
            col = self.data[: self.rows, j]
            out[s.name] = col.astype(np.int64) if s.type == "Integer" else col.astype(bool) if s.type == "Boolean" \
                else col.copy()
        return out

    def write(self, path: Path, fmt: str = "csv") -> Path:
        """Write the recorded rows to ``path`` as CSV or NPZ."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "npz":
            arrays: dict[str, Any] = {"time": self.time}
            arrays.update(self.columns())
            arrays["__units__"] = np.array([s.unit or "" for s in self.signals])
            with open(path, "wb") as f:
                np.savez(f, **arrays)
            return path
        header = ",".join([column_label("time", "s")] + [column_label(s.name, s.unit) for s in self.signals])
        fmts = ["%.17g"] + ["%d" if s.type in ("Integer", "Boolean") else "%.17g" for s in self.signals]
        with open(path, "w", newline="") as f:
            f.write(header + "\n")
            if self.rows:
                np.savetxt(f, self.data[: self.rows], fmt=fmts, delimiter=",")
        return path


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
        self._every = max(1, n_steps // 200)

    def observe(self, t: float, values: np.ndarray) -> None:
        self._count += 1
        if self._count % self._every == 0:
            self._progress.update(self._task, completed=t - self._t0)

    def finish(self, status: str) -> None:
        if self._progress is not None:
            self._progress.update(self._task, description=f"{self.description}: {status}")
            self._progress.stop()
