"""Supervised runs: the simulation runs in a child process; whatever ends it, the data are kept.

:func:`run_supervised` takes the same settings as :func:`orchestrator.run` and returns a
:class:`~orchestrator.api.RunResult` built from what the child left on disk:

* the child (:func:`orchestrator.child.start`: a fork of this process on Linux, else a fresh
  interpreter) runs :func:`orchestrator.run` with its rows
  spooled to ``<out>/.run-<pid>/rows.f64`` (one write per finished step), the FMI call in progress
  mapped to ``trace.f64`` and its temporary folders (extracted .ssp and FMUs) under
  ``<out>/.run-<pid>/tmp``; at its end it writes ``outcome.json``;
* SIGINT/SIGTERM to the supervisor are forwarded: the child stops after the step in progress
  (status ``interrupted by SIGTERM at t=...``); a child still busy after :data:`GRACE_SECONDS`
  (an FMU that hangs) is killed;
* a child that dies (an FMU segfault, SIGKILL) gives ``Vehicle crashed (SIGSEGV) during fmi2DoStep
  at t=50.1`` from the trace; the results file is rewritten from the spool, so it holds every
  finished step;
* with the system ``loaded`` and CSV results, this process writes the CSV from the spool as the rows
  arrive (:class:`~orchestrator.recording.SpoolFollower`, every :data:`FOLLOW_SECONDS`) while the
  child only simulates: the formatting, a third of the loop's cost, runs on another core;
* the work folder is removed in every case.

:func:`lock_out_dir` makes the output folder exclusive to one run (checked before anything runs).
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import numpy as np

from .child import inherited as inherited_system
from .child import start as start_child
from .errors import OrchestratorError

#: seconds a child may take to stop after a forwarded signal before it is killed
GRACE_SECONDS = 5.0
#: the supervisor appends the child's new rows to the CSV at least this often
FOLLOW_SECONDS = 0.05
LOCK_FILE = ".boostsim.lock"
#: signals that mean the child crashed (rather than was killed)
CRASH_SIGNALS = {signal.SIGSEGV, signal.SIGBUS, signal.SIGFPE, signal.SIGILL, signal.SIGABRT}


@contextlib.contextmanager
def lock_out_dir(out_dir: Path) -> Iterator[Path]:
    """Create ``out_dir`` and hold an exclusive lock on it for the duration (OrchestratorError when the
    folder is unusable or another run holds it)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OrchestratorError(f"--out {out_dir}: exists and is not a folder")
    if out_dir.is_dir() and (not os.access(out_dir, os.W_OK) or not out_dir.stat().st_mode & 0o200):
        # (the owner's write bit too: a superuser may write anywhere, but the folder says "read-only")
        raise OrchestratorError(f"--out {out_dir}: folder is read-only")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OrchestratorError(f"--out {out_dir}: cannot create the folder: {e.strerror or e}") from None
    path = out_dir / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as e:
        raise OrchestratorError(f"--out {out_dir}: folder is not writable: {e.strerror or e}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                raise OrchestratorError(f"--out {out_dir}: another run (pid {owner}) is writing to this folder; "
                                        f"wait for it or choose another --out") from None
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield out_dir
        finally:
            with contextlib.suppress(OSError):
                os.unlink(path)
    finally:
        os.close(fd)


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def run_supervised(system_path: Path, *, out_dir: Path, output_name: str, output_format: str = "csv",
                   step: Optional[float] = None, stop_time: Optional[float] = None,
                   algorithm: Optional[str] = None, overrides: Optional[list[str]] = None,
                   progress: Optional[bool] = None, system_file: Optional[str] = None,
                   loaded: Any = None, meanwhile: Optional[Callable[[], None]] = None) -> tuple[Any, Optional[str]]:
    """Run in a child process (see the module docstring); the caller holds :func:`lock_out_dir`.

    ``loaded``: the same system already loaded (and still open) by the caller: its recorded columns are
    then known even if the child dies before it reports them, and a forked child flies it without
    loading it again (a fresh interpreter loads it). ``meanwhile``: called once while the child runs (this
    process would wait otherwise; e.g. to import what the caller needs afterwards).  Returns ``(result, signal_name)``: the
    :class:`RunResult` and the name of the signal that interrupted the supervisor (None if none).  User mistakes found by the child raise OrchestratorError."""
    from .api import RunResult
    from .execution import traced_call
    from .recording import SpoolFollower, read_signals_file, read_spool, write_results

    out_dir = Path(out_dir)
    work = out_dir / f".run-{os.getpid()}"
    shutil.rmtree(work, ignore_errors=True)
    (work / "tmp").mkdir(parents=True)
    trace_path, spool, signals_file, outcome_file = (work / "trace.f64", work / "rows.f64", work / "signals.json",
                                                      work / "outcome.json")
    trace_path.write_bytes(bytes(16))
    output_path = out_dir / f"{output_name}.{output_format}"
    layout = None if loaded is None else _write_layout(loaded, signals_file)
    follows = layout is not None and output_format == "csv"  # this process writes the CSV from the spool
    follower: Optional[SpoolFollower] = None

    def follow() -> None:
        """Append the rows the child finished (from when it has opened its spool, where it would have
        created the results file itself)."""
        nonlocal follower
        if follower is None and spool.is_file():
            follower = SpoolFollower(spool, output_path, layout)
        if follower is not None:
            follower.update()

    job = {"system": str(Path(system_path).resolve()), "system_file": system_file, "out_dir": str(out_dir.resolve()), "output_name": output_name,
           "output_format": output_format, "step": step, "stop_time": stop_time, "algorithm": algorithm,
           "overrides": list(overrides or []), "progress": sys.stdout.isatty() if progress is None else progress,
           "spool": str(spool.resolve()), "trace": str(trace_path.resolve()), "signals": str(signals_file.resolve()),
           "outcome": str(outcome_file.resolve()), "results_file": not follows}
    env = {"TMPDIR": str((work / "tmp").resolve())}
    received: list[str] = []
    child: Any = None

    def forward(signum: int, frame: Any) -> None:
        received.append(_signal_name(signum))
        if child is not None and child.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                child.send_signal(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)}
    wall0 = time.perf_counter()
    reusable = loaded if loaded is not None and (loaded._tmpdir is not None or
                                                 Path(system_path).suffix.lower() != ".ssp") else None
    try:
        # own session: a terminal's Ctrl-C reaches the supervisor only, which forwards it once
        child = start_child("orchestrator.supervisor:_child", job, stderr_path=work / "stderr.txt", env=env,
                            new_session=True, inherit=reusable)
        for name in received[:1]:  # arrived while the child was being started (not forwarded yet)
            with contextlib.suppress(ProcessLookupError):
                child.send_signal(getattr(signal, name))
        if meanwhile is not None:
            meanwhile()
        deadline = None
        while True:
            try:
                rc = child.wait(timeout=FOLLOW_SECONDS if follows else 0.2)
                break
            except subprocess.TimeoutExpired:
                pass
            if follows:
                follow()
            if received and deadline is None:
                deadline = time.monotonic() + GRACE_SECONDS
            if deadline is not None and time.monotonic() > deadline:
                with contextlib.suppress(ProcessLookupError):
                    child.kill()
        wall = time.perf_counter() - wall0
        outcome = json.loads(outcome_file.read_text()) if outcome_file.is_file() else None
        if outcome is not None and "error" in outcome:
            raise OrchestratorError(outcome["error"])
        signals = read_signals_file(signals_file) if signals_file.is_file() else []
        rows = read_spool(spool, len(signals) + 1) if signals else np.zeros((0, 1))
        trace = np.fromfile(trace_path, dtype=np.float64, count=2)
        if outcome is None:
            component, call, t = traced_call(trace, _order(job))
            t_last = float(rows[-1, 0]) if rows.shape[0] else t
            if received:
                status = f"interrupted by {received[0]} at t={t_last:.10g}"
            elif rc < 0:
                sig = _signal_name(-rc)
                if -rc in CRASH_SIGNALS:
                    who = component or "the simulation process"
                    status = f"{who} crashed ({sig})" + (f" during {call}" if call else "") + f" at t={t:.10g}"
                else:
                    status = f"simulation process killed ({sig})" + \
                        (f" during {component}.{call}" if component else "") + f" at t={t:.10g}"
            else:
                last = (work / "stderr.txt").read_text(errors="replace").strip().splitlines()[-1:] or [""]
                status = f"failed: simulation process exited with code {rc}: {last[0][:300]}".rstrip(": ")
            outcome = {"status": status, "stop_reason": "interrupted" if received else "error",
                       "steps": max(rows.shape[0] - 1, 0), "wall_s": wall, "fmu_time_s": 0.0, "log": [],
                       "algorithm": algorithm or "", "step_size": step or 0.0}
        if follows:
            follow()  # every row the child finished
        if follower is not None:
            follower.close()
        elif (rc != 0 or not output_path.is_file()) and signals:  # the child could not complete the file
            write_results(output_path, rows, signals, output_format)
        cols = {s.name: (rows[:, j].astype(np.int64) if s.type == "Integer" else rows[:, j].astype(bool)
                         if s.type == "Boolean" else rows[:, j]) for j, s in enumerate(signals, start=1)}
        result = RunResult(status=outcome["status"], time=rows[:, 0] if signals else np.zeros(0), signals=cols,
                           units={s.name: s.unit for s in signals}, steps=int(outcome["steps"]),
                           wall_s=float(outcome.get("wall_s", wall)), fmu_time_s=float(outcome.get("fmu_time_s", 0.0)),
                           stop_reason=outcome["stop_reason"], log=list(outcome.get("log", [])),
                           output_path=output_path if signals else None, algorithm=outcome.get("algorithm", ""),
                           step_size=float(outcome.get("step_size", 0.0)),
                           loop_wall_s=float(outcome.get("loop_wall_s", 0.0)),
                           loop_fmu_s=float(outcome.get("loop_fmu_s", 0.0)),
                           strings=dict(outcome.get("strings", {})))
        return result, (received[0] if received else None)
    finally:
        if child is not None and child.poll() is None:
            child.kill()
            child.wait()
        if follower is not None:
            follower.close()
        for s, h in previous.items():
            signal.signal(s, h)
        shutil.rmtree(work, ignore_errors=True)


def _write_layout(system: Any, signals_file: Path) -> list:
    """The master order and the recorded columns of ``system`` (what the spool's rows will hold); returns
    the columns (:class:`~orchestrator.recording.Signal`)."""
    from .execution import Execution
    from .master import master_order
    from .model import resolve
    from .recording import write_signals_file

    order = master_order(list(system.components), system.order)
    signals_file.with_name("order.json").write_text(json.dumps(order))
    signals = Execution(resolve(system), order).signals
    write_signals_file(signals_file, signals)
    return signals


def _order(job: dict) -> list[str]:
    """Master order of the job's system (for a child that died before reporting it)."""
    order_file = Path(job["signals"]).with_name("order.json")
    return json.loads(order_file.read_text()) if order_file.is_file() else []


# -- the child (orchestrator.child: a fork of the supervisor, else a fresh interpreter) --------------

def _child(job: dict, early: Optional[list[int]] = None) -> int:
    from . import api

    stop = api.StopRequest()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: stop.request(_signal_name(signum)))
    for signum in early or []:
        stop.request(_signal_name(signum))
    trace = np.memmap(job["trace"], dtype=np.float64, mode="r+", shape=(2,))
    outcome_path = Path(job["outcome"])
    try:
        reused = inherited_system()  # (its extracted files belong to the supervisor, which removes them)
        system = reused if reused is not None else api.load(job["system"], job.get("system_file"))
        _write_layout(system, Path(job["signals"]))  # known before anything runs
        order = json.loads(Path(job["signals"]).with_name("order.json").read_text())
        try:
            result = api.run(system, step=job["step"], stop_time=job["stop_time"], algorithm=job["algorithm"],
                             overrides=job["overrides"], out_dir=job["out_dir"], progress=job["progress"],
                             output_format=job["output_format"], output_name=job["output_name"],
                             spool_path=job["spool"], trace=trace, stop=stop,
                             results_file=job.get("results_file", True))
        finally:
            if reused is None:
                system.close()
    except api.OrchestratorError as e:
        outcome_path.write_text(json.dumps({"error": str(e)}))
        return 2
    except Exception as e:  # noqa: BLE001 - reported as a failed run, never as a traceback
        outcome_path.write_text(json.dumps({"status": f"failed: {type(e).__name__}: {e}", "stop_reason": "error",
                                            "steps": 0}))
        return 1
    outcome_path.write_text(json.dumps({
        "status": result.status, "stop_reason": result.stop_reason, "steps": result.steps, "wall_s": result.wall_s,
        "fmu_time_s": result.fmu_time_s, "log": result.log, "algorithm": result.algorithm,
        "step_size": result.step_size, "loop_wall_s": result.loop_wall_s, "loop_fmu_s": result.loop_fmu_s,
        "order": order, "strings": result.strings}))
    return 0
