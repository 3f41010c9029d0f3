"""Python API: :func:`load`, :func:`validate` and :func:`run` (returns a :class:`RunResult`)."""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Optional, Union

import numpy as np

from .errors import OrchestratorError, SspError
from .execution import Execution, FmuCallError, StringRecorder
from .master import ALGORITHMS, master_order, nanosecond_step_times, step_count, step_times
from .model import Overrides, resolve
from .recording import FORMATS, Observer, ProgressBar, Recorder
from .ssp import DEFAULT_ALGORITHM, System, master_choice, open_system
from .validation import check_system, validate_path

PathLike = Union[str, Path]


class StopRequest:
    """Asks a running simulation to stop after the macro step in progress (safe from a signal handler).

    The run ends with status ``interrupted by <signal> at t=<last recorded time>``; everything
    recorded so far is kept and the FMUs are terminated and freed."""

    def __init__(self) -> None:
        self.signal: Optional[str] = None

    def request(self, signal_name: str) -> None:
        if self.signal is None:
            self.signal = signal_name



@contextlib.contextmanager
def _sigint_requests_stop(stop: StopRequest) -> Iterator[None]:
    """During a run in the main thread, the first Ctrl-C asks the run to stop after the current step (an
    exception raised inside an FMU's Python code would turn into an FMU error); a second one interrupts."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if stop.signal is not None:
            raise KeyboardInterrupt
        stop.request("SIGINT")

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def interrupted_status(signal_name: str, t: float) -> str:
    return f"interrupted by {signal_name} at t={t:.10g}"


@dataclass
class RunResult:
    """Outcome of :func:`run`; results up to a failure are kept."""

    status: str  # "ok", "failed: <component>.<call> at t=...: <message>" or "interrupted by SIGINT at t=..."
    time: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, Optional[str]]
    steps: int  # completed macro steps
    wall_s: float
    fmu_time_s: float  # time spent inside FMU calls (all of them, including instantiation)
    stop_reason: str  # "stop time", "stop condition C.v at t=...", "terminated by C at t=...", "error", "interrupted"
    log: list[str] = field(default_factory=list)
    output_path: Optional[Path] = None
    algorithm: str = DEFAULT_ALGORITHM
    step_size: float = 0.0
    loop_wall_s: float = 0.0  # wall time of the stepping loop only (after initialization)
    loop_fmu_s: float = 0.0  # time inside FMU calls during the stepping loop
    loop_fmu_by_component: dict[str, float] = field(default_factory=dict)  # the same, per component
    strings: dict[str, str] = field(default_factory=dict)  # last value of every String output

    @property
    def loop_overhead_fraction(self) -> float:
        """Fraction of the stepping loop's wall time spent outside FMU calls."""
        return 0.0 if self.loop_wall_s <= 0 else max(0.0, 1.0 - self.loop_fmu_s / self.loop_wall_s)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def overhead_fraction(self) -> float:
        """Fraction of the wall time spent outside FMU calls (orchestrator overhead)."""
        return 0.0 if self.wall_s <= 0 else max(0.0, 1.0 - self.fmu_time_s / self.wall_s)


def load(path: PathLike, system_file: Optional[str] = None) -> System:
    """Load and validate an ``.ssp``/``.ssd`` system; raises :class:`SspError` listing every problem.
    ``system_file``: which .ssd of an archive or folder (default SystemStructure.ssd)."""
    system = open_system(path, system_file)
    problems = check_system(system)
    if problems:
        system.close()
        raise SspError(problems, f"invalid system {Path(path).name}")
    return system


def validate(path: PathLike, system_file: Optional[str] = None) -> list[str]:
    """Problems of an ``.ssp``/``.ssd`` system or of a single ``.fmu`` (empty when valid)."""
    return validate_path(path, system_file=system_file)


def _stop_checks(execution: Execution) -> tuple[tuple[int, float, str], ...]:
    """``(slot, threshold, label)`` of every stop rule, in rule order."""
    return tuple((execution.slot(r.variable.component, r.variable.name), float(r.threshold), r.label)
                 for r in execution.model.stop_rules)


def first_stop(value_at: Any, rules: tuple[tuple[int, float, str], ...]) -> Optional[str]:
    """The label of the first rule whose output is above its threshold (``value_at(slot)``: a Python float
    of the value buffer), else None; a few Python comparisons cost a fifth of one numpy gather."""
    for slot, threshold, label in rules:
        if value_at(slot) > threshold:
            return label
    return None


def run(system_path: Union[PathLike, System], *, step: Optional[float] = None, stop_time: Optional[float] = None,
        algorithm: Optional[str] = None, overrides: Overrides = None, out_dir: Optional[PathLike] = None,
        progress: Optional[bool] = None, output_format: str = "csv", output_name: Optional[str] = None,
        observers: Optional[list[Observer]] = None, spool_path: Optional[PathLike] = None,
        trace: Optional[np.ndarray] = None, stop: Optional[StopRequest] = None, results_file: bool = True) -> RunResult:
    """Simulate a system with a fixed-step master.

    Parameters:
        system_path    ``.ssp``/``.ssd`` file (or a :class:`System` from :func:`load`)
        step           macro step size; default: the master annotation's ``stepSize``
        stop_time      default: ``DefaultExperiment/@stopTime``
        algorithm      ``"jacobi"`` or ``"gauss-seidel"``; default: annotation, else gauss-seidel
        overrides      ``{"Comp.var": value}`` or ``["Comp.var=value", ...]``, applied after parameter sets
        out_dir        folder for the recording ``<system name>.csv`` (or ``.npz``); None: keep in memory only
        progress       rich progress bar; None: only when stdout is a terminal
        output_format  ``"csv"`` or ``"npz"``
        observers      extra observers (``start``/``observe``/``finish``)
        spool_path     file for the raw recorded rows (default: an unnamed temporary file); rows are
                       written to it as each step finishes (see :mod:`orchestrator.recording`)
        trace          float64 array of 2 receiving what the engine is doing (see
                       :func:`orchestrator.execution.traced_call`); map it to a file to learn what a
                       process that died was doing
        stop           a :class:`StopRequest` the caller sets (e.g. from its own signal handlers); default:
                       a new one that Ctrl-C sets while the run lasts (main thread only)
        results_file   False: the recording goes to the spool only and the caller writes the results file
                       in ``out_dir`` from it (a supervisor, :class:`orchestrator.recording.SpoolFollower`);
                       String outputs still go to ``<out_dir>/<name>.strings.csv``

    Results stream to disk as the run goes: memory does not grow with the number of steps.

    User mistakes raise :class:`SspError`/:class:`OrchestratorError`; FMU failures and interrupts
    return a result with ``status`` starting with ``"failed:"`` (and the partial recording written).
    """
    own = not isinstance(system_path, System)
    system = load(system_path) if own else system_path
    try:
        if stop is not None:
            return _run(system, step, stop_time, algorithm, overrides, out_dir, progress, output_format, output_name,
                        observers or [], spool_path, trace, stop, results_file)
        stop = StopRequest()
        with _sigint_requests_stop(stop):
            return _run(system, step, stop_time, algorithm, overrides, out_dir, progress, output_format, output_name,
                        observers or [], spool_path, trace, stop, results_file)
    finally:
        if own:
            system.close()


def check_settings(system: System, step: Optional[float], stop_time: Optional[float], algorithm: Optional[str],
              output_format: str) -> tuple[float, float, str]:
    choice = master_choice(system, step, algorithm)  # argument > org.boostsim.master > OSP's > default
    problems = list(choice.problems)
    algorithm, h = choice.algorithm, choice.step_size
    if algorithm not in ALGORITHMS:
        problems.append(f"algorithm '{algorithm}' is not one of {', '.join(ALGORITHMS)}")
    if h is None:
        problems.append("no step size: pass step= or add <Master stepSize=...> (annotation org.boostsim.master) "
                        "or <osp:FixedStepAlgorithm baseStepSize=...> (annotation com.opensimulationplatform)")
    elif not (isinstance(h, (int, float)) and np.isfinite(h) and h > 0):
        problems.append(f"step size {h!r} must be a positive number")
    t_end = stop_time if stop_time is not None else system.stop_time
    if t_end is None:
        problems.append("no stop time: pass stop_time= or set DefaultExperiment/@stopTime")
    elif not (isinstance(t_end, (int, float)) and np.isfinite(t_end) and t_end > system.start_time):
        problems.append(f"stop time {t_end!r} must be a number greater than the start time {system.start_time:g}")
    elif h is not None and not problems and not np.isfinite((t_end - system.start_time) / h):
        problems.append(f"stop time {t_end!r} with step size {h!r}: the number of steps is not finite")
    if output_format not in FORMATS:
        problems.append(f"output format '{output_format}' is not one of {', '.join(FORMATS)}")
    if problems:
        raise OrchestratorError("invalid run settings:\n" + "\n".join(f"  - {p}" for p in problems))
    return float(h), float(t_end), algorithm


def _run(system: System, step: Optional[float], stop_time: Optional[float], algorithm: Optional[str],
         overrides: Overrides, out_dir: Optional[PathLike], progress: Optional[bool], output_format: str,
         output_name: Optional[str], observers: list[Observer], spool_path: Optional[PathLike],
         trace: Optional[np.ndarray], stop: StopRequest, results_file: bool = True) -> RunResult:
    h, t_end, algorithm = check_settings(system, step, stop_time, algorithm, output_format)
    model = resolve(system)
    values_to_set = model.start_values(model.overrides(overrides))  # validated before any FMU is loaded
    order = master_order(list(system.components), system.order)
    ns_grid = master_choice(system, step, algorithm).nanosecond_grid  # libcosim's time grid for OSP systems
    steps = (nanosecond_step_times if ns_grid else step_times)(system.start_time, t_end, h)
    n_steps = step_count(system.start_time, t_end, h) + 1
    master_step = ALGORITHMS[algorithm]
    output_path = None if out_dir is None else Path(out_dir) / f"{output_name or system.name}.{output_format}"
    recorder = Recorder(output_path if results_file else None, output_format,
                        None if spool_path is None else Path(spool_path))
    try:
        recorder.open()  # before any FMU is loaded: an unusable folder is a user mistake, found early
    except OSError as e:
        recorder.close()
        raise OrchestratorError(f"{output_path if output_path is not None else spool_path}: cannot write "
                                f"results: {e.strerror or e}") from None
    if progress is None:
        progress = sys.stdout.isatty()
    all_observers: list[Observer] = [recorder] + list(observers) + ([ProgressBar(system.name)] if progress else [])

    wall0 = time.perf_counter()
    loop0 = loop_fmu0 = None
    status, reason, done = "ok", "stop time", 0
    execution = Execution(model, order, trace)
    if execution.string_signals and output_path is not None:
        all_observers.append(StringRecorder(output_path.with_suffix(".strings.csv"), execution.strings,
                                            execution.string_signals))
    failed = False
    try:
        values = execution.values
        stop_rules = _stop_checks(execution)
        value_at = values.item
        for obs in all_observers:
            obs.start(execution.signals, n_steps, system.start_time, t_end)
        try:
            execution.instantiate(system.start_time, t_end, values_to_set)
            execution.initialize(system.start_time)
            for obs in all_observers:
                obs.observe(system.start_time, values)
            slaves = execution.slaves
            observe = [obs.observe for obs in all_observers]
            t_new = system.start_time
            loop0, loop_fmu0 = time.perf_counter(), execution.fmu_time
            fmu_by_component0 = {sl.name: sl.fmu_time for sl in slaves}
            terminations = execution.terminations
            for t, dt in steps:
                if stop.signal is not None:
                    break
                master_step(slaves, values, t, dt)
                done += 1
                t_new = t + dt if ns_grid else system.start_time + done * h if dt == h else t_end
                for fn in observe:
                    fn(t_new, values)
                if terminations:  # an FMU asked to end the simulation (FMI 2.0 section 4.2.3)
                    reason = str(terminations[0])
                    break
                if stop_rules:
                    label = first_stop(value_at, stop_rules)
                    if label is not None:
                        reason = f"stop condition {label} at t={t_new!r}"
                        break
            if stop.signal is not None and reason == "stop time":
                status, reason = interrupted_status(stop.signal, t_new), "interrupted"
        except FmuCallError as e:
            failed = True
            msgs = execution.messages_of(e.component)
            errors = [m.message for m in execution.log if m.instance == e.component and m.status >= 3]
            why = errors[-1] if errors else str(e.cause)  # the FMU's own reason first, on the first line
            status = f"failed: {e.component}.{e.call} at t={e.t!r}: {' '.join(why.split())}" + \
                ("".join(f"\n  {m}" for m in msgs) if msgs else "")
            reason = "error"
        except KeyboardInterrupt:
            failed = True
            status, reason = interrupted_status("SIGINT", recorder.last_time), "interrupted"
        finally:
            for obs in all_observers:
                try:
                    obs.finish(status)
                except Exception:
                    pass
    finally:
        end = time.perf_counter()
        loop_wall = 0.0 if loop0 is None else end - loop0
        loop_fmu = 0.0 if loop_fmu0 is None else execution.fmu_time - loop_fmu0
        loop_fmu_by_component = {} if loop_fmu0 is None else {
            sl.name: sl.fmu_time - fmu_by_component0.get(sl.name, 0.0) for sl in execution.slaves}
        execution.close(terminate=not failed)
        wall = time.perf_counter() - wall0
    return RunResult(status=status, time=recorder.time, signals=recorder.columns(),
                     units={s.name: s.unit for s in execution.signals}, steps=done, wall_s=wall,
                     fmu_time_s=execution.fmu_time, stop_reason=reason, log=[str(m) for m in execution.log],
                     output_path=output_path if results_file else None, algorithm=algorithm, step_size=h,
                     loop_wall_s=loop_wall,
                     loop_fmu_s=loop_fmu, loop_fmu_by_component=loop_fmu_by_component,
                     strings={s.name: execution.strings[s.index] for s in execution.string_signals})
