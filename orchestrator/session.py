"""Fly one system many times with the same FMU instances (``fmi2Reset`` between runs).

:func:`orchestrator.run` loads, extracts and instantiates every FMU for each run. A campaign of
thousands of runs of one system (Monte Carlo, sweeps) can instead keep a :class:`Session`: the
FMUs are extracted and instantiated once; each :meth:`Session.run` resets them (``fmi2Reset``),
applies the start values (parameter sets, then the run's overrides) and flies the same fixed-step
loop as :func:`orchestrator.run`. Results equal a fresh run's bit for bit when the FMUs reset
completely (tested for this project's FMUs). When an FMU refuses the reset, or after a failed run
(an FMU in error may only be freed), the next run instantiates afresh.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Optional, Union

from .api import RunResult, _stop_checks, check_settings, first_stop, load
from .execution import Execution, FmuCallError
from .master import ALGORITHMS, master_order, step_count, step_times
from .model import Assignment, Overrides, SystemModel, resolve
from .recording import MemoryRecorder
from .ssp import System

PathLike = Union[str, Path]


def _apply_start_values(execution: Execution, t0: float, values: list[Assignment]) -> None:
    """Set start values on instantiated slaves (as :meth:`Execution.instantiate` does)."""
    by_name = {s.name: s for s in execution.slaves}
    for a in values:
        var = a.variable
        s = by_name[var.component]
        setter = {"Real": s.fmu.setReal, "Integer": s.fmu.setInteger, "Enumeration": s.fmu.setInteger,
                  "Boolean": s.fmu.setBoolean, "String": s.fmu.setString}[var.type]
        s.call(f"fmi2Set{var.type}({var.name})", t0, setter, [var.value_reference], [a.value])


class Session:
    """A loaded system with instantiated FMUs kept between runs (use as a context manager)."""

    def __init__(self, system: Union[PathLike, System], *, step: Optional[float] = None,
                 stop_time: Optional[float] = None, algorithm: Optional[str] = None, reuse: bool = True) -> None:
        self._own = not isinstance(system, System)
        self.system = load(system) if self._own else system
        self.step, self.stop_time, self.algorithm = check_settings(self.system, step, stop_time, algorithm, "csv")
        self.model: SystemModel = resolve(self.system)
        self.reuse = reuse
        self.order = master_order(list(self.system.components), self.system.order)
        self._execution: Optional[Execution] = None
        self.instantiations = 0  # how many times the FMUs were instantiated (1 when every reset worked)
        self.resets = 0

    # -- one run -----------------------------------------------------------------------------------
    def _prepare(self, values_to_set: list[Assignment]) -> Execution:
        """An execution ready for initialization: reset and re-parametrised, or instantiated afresh."""
        t0, t_end = self.system.start_time, self.stop_time
        ex = self._execution
        if ex is not None and self.reuse:
            try:
                for s in ex.slaves:
                    s.call("fmi2Reset", t0, s.fmu.reset)
                for s in ex.slaves:
                    s.call("fmi2SetupExperiment", t0, s.fmu.setupExperiment, None, t0, t_end)
                _apply_start_values(ex, t0, values_to_set)
                ex.log.clear()
                ex.terminations.clear()
                ex.values[:] = 0.0
                for s in ex.slaves:
                    s.fmu_time = 0.0
                self.resets += 1
                return ex
            except FmuCallError:  # this FMU does not reset: start over
                ex.close(terminate=False)
                self._execution = None
        elif ex is not None:
            ex.close()
            self._execution = None
        ex = Execution(self.model, self.order)
        self._execution = ex
        try:
            ex.instantiate(t0, t_end, values_to_set)
        except FmuCallError:
            self._execution = None
            ex.close(terminate=False)
            raise
        self.instantiations += 1
        return ex

    def run(self, overrides: Overrides = None) -> RunResult:
        """Fly the system once with ``overrides`` (as :func:`orchestrator.run`; results kept in memory)."""
        system, h, t_end = self.system, self.step, self.stop_time
        values_to_set = self.model.start_values(self.model.overrides(overrides))  # raises for bad overrides
        steps = step_times(system.start_time, t_end, h)
        n_steps = step_count(system.start_time, t_end, h) + 1
        master_step = ALGORITHMS[self.algorithm]
        recorder = MemoryRecorder()  # a campaign keeps only its summary: no spool file per step
        wall0 = time.perf_counter()
        loop0 = loop_fmu0 = None
        status, reason, done = "ok", "stop time", 0
        failed = False
        execution: Optional[Execution] = None
        started = False
        try:
            execution = self._prepare(values_to_set)
            values = execution.values
            stop_rules = _stop_checks(execution)
            value_at = values.item
            recorder.start(execution.signals, n_steps, system.start_time, t_end)
            started = True
            execution.initialize(system.start_time)
            recorder.observe(system.start_time, values)
            slaves = execution.slaves
            terminations = execution.terminations
            loop0, loop_fmu0 = time.perf_counter(), execution.fmu_time
            for t, dt in steps:
                master_step(slaves, values, t, dt)
                done += 1
                t_new = system.start_time + done * h if dt == h else t_end
                recorder.observe(t_new, values)
                if terminations:  # an FMU asked to end the simulation
                    reason = str(terminations[0])
                    break
                if stop_rules:
                    label = first_stop(value_at, stop_rules)
                    if label is not None:
                        reason = f"stop condition {label} at t={t_new!r}"
                        break
        except FmuCallError as e:
            failed = True
            log = [] if execution is None else execution.log
            msgs = [] if execution is None else execution.messages_of(e.component)
            errors = [m.message for m in log if m.instance == e.component and m.status >= 3]
            why = errors[-1] if errors else str(e.cause)  # the FMU's own reason first (as orchestrator.run)
            status = f"failed: {e.component}.{e.call} at t={e.t!r}: {' '.join(why.split())}" + \
                ("".join(f"\n  {m}" for m in msgs) if msgs else "")
            reason = "error"
        end = time.perf_counter()
        if not started:  # failed before the first row: an empty recording
            recorder.start([] if execution is None else execution.signals, 0, system.start_time, t_end)
        recorder.finish(status)
        fmu_time = 0.0 if execution is None else execution.fmu_time
        log_lines = [] if execution is None else [str(m) for m in execution.log]
        signals = [] if execution is None else execution.signals
        if execution is not None:
            if failed or not self.reuse:  # an FMU in error is only freed
                execution.close(terminate=not failed)
                self._execution = None
            else:
                for s in execution.slaves:  # fmi2Terminate now, fmi2Reset at the next run
                    try:
                        s.fmu.terminate()
                    except Exception:
                        pass
        return RunResult(status=status, time=recorder.time, signals=recorder.columns(),
                         units={s.name: s.unit for s in signals}, steps=done,
                         wall_s=time.perf_counter() - wall0, fmu_time_s=fmu_time, stop_reason=reason,
                         log=log_lines, algorithm=self.algorithm, step_size=h,
                         loop_wall_s=0.0 if loop0 is None else end - loop0,
                         loop_fmu_s=0.0 if loop_fmu0 is None else fmu_time - loop_fmu0)

    # -- teardown ----------------------------------------------------------------------------------
    def close(self) -> None:
        if self._execution is not None:
            self._execution.close(terminate=False)  # already terminated after each run
            self._execution = None
        if self._own:
            self.system.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
