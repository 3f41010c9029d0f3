"""Fly one case: load -> used parameters -> run -> close -> summarise, written once.

Every command that flies a system goes through here:

* :func:`fly` flies in this process (``boostsim report``, ``boostsim regress``, the Monte Carlo
  reference run): the system is loaded, its parameters resolved (the ``--set`` overrides checked),
  flown with :func:`orchestrator.run` and closed;
* ``boostsim run`` checks first and then flies in a supervised child process: :func:`prepare`
  (load, the caller's checks, used parameters, the run settings) and :func:`fly_supervised`
  (``--out`` locked, :func:`orchestrator.supervisor.run_supervised`, ``summary.json`` written, the
  system closed).

A :class:`Flight` carries what came out: the run, the parameters it used and both summaries
(:attr:`Flight.summary`, what ``boostsim run`` writes; :attr:`Flight.mission_summary`, the mission's
numbers alone).
"""
from __future__ import annotations

import contextlib
import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Optional, Sequence

from . import mission


class FlightError(ValueError):
    """A case that cannot be flown as written (e.g. a scale factor on a parameter that is not Real)."""


@dataclass(frozen=True, kw_only=True)
class FlightCase:
    """One flight of a system: the system, its settings and the changes to its parameters (SI)."""

    system: Path
    system_file: Optional[str] = None  # the .ssd inside an archive with several systems
    overrides: Sequence[str] = ()  # COMPONENT.VARIABLE=VALUE, as --set
    scale: Mapping[str, float] = field(default_factory=dict)  # factors on the values the parameter sets give
    step: Optional[float] = None
    stop_time: Optional[float] = None
    algorithm: Optional[str] = None
    out_dir: Optional[Path] = None  # where the results file goes (None: in memory only)
    output_name: Optional[str] = None
    output_format: str = "csv"
    progress: Optional[bool] = False


@dataclass
class Prepared:
    """A loaded (and by now closed) system with the overrides and parameter values of the case."""

    system: Any
    overrides: list[str]
    params: dict[str, Any]


@dataclass
class Flight:
    """A flown case."""

    case: FlightCase
    system: Any  # the orchestrator.ssp.System (closed): its name and components
    overrides: list[str]  # as applied (scale factors resolved into values)
    params: dict[str, Any]
    result: Any  # orchestrator.RunResult

    @functools.cached_property
    def summary(self) -> dict:
        """What ``boostsim run`` writes to summary.json (:func:`boostsim.mission.summary_of`)."""
        return mission.summary_of(self.system, self.result, self.params)

    @functools.cached_property
    def mission_summary(self) -> dict:
        """The mission's numbers in the paper's units (:func:`boostsim.mission.summarize`)."""
        return mission.summarize(self.result, self.params.get("Vehicle.m0"), self.params)


def scaled_overrides(system: Any, case: FlightCase, overrides: Sequence[str]) -> list[str]:
    """``overrides``, then each scale factor of the case as an override of the value the parameter sets give."""
    overrides = list(overrides)
    if case.scale:
        used = mission.used_parameters(system, overrides)
        for name, factor in case.scale.items():
            if name not in used or not isinstance(used[name], float):
                raise FlightError(f"scale: '{name}' is not a Real parameter of {case.system.name}")
            overrides.append(f"{name}={float(used[name]) * factor!r}")
    return overrides


#: check(system, overrides) -> the overrides to apply; raises to refuse the case
Check = Callable[[Any, list[str]], list[str]]


def _prepared(system: Any, case: FlightCase, check: Optional[Check]) -> Prepared:
    overrides = list(case.overrides)
    if check is not None:
        overrides = check(system, overrides)
    overrides = scaled_overrides(system, case, overrides)
    return Prepared(system, overrides, mission.used_parameters(system, overrides))


@contextlib.contextmanager
def _loaded(case: FlightCase, check: Optional[Check] = None) -> Iterator[Prepared]:
    import orchestrator

    system = orchestrator.load(case.system, case.system_file)
    try:
        yield _prepared(system, case, check)
    finally:
        system.close()


def fly(case: FlightCase) -> Flight:
    """Fly ``case`` in this process; raises :class:`orchestrator.OrchestratorError` or :class:`FlightError`
    for a case that cannot start (a failing run is a result, see ``Flight.result.ok``)."""
    import orchestrator

    with _loaded(case) as p:
        result = orchestrator.run(p.system, step=case.step, stop_time=case.stop_time, algorithm=case.algorithm,
                                  overrides=p.overrides, progress=case.progress, out_dir=case.out_dir,
                                  output_format=case.output_format, output_name=case.output_name)
    return Flight(case, p.system, p.overrides, p.params, result)


def prepare(case: FlightCase, check: Optional[Check] = None,
            after: Optional[Callable[[Prepared], None]] = None) -> Prepared:
    """Everything that can be checked before a supervised flight: the system loads,
    ``check(system, overrides)`` (raises to refuse; returns the overrides to apply, e.g. converted to SI),
    the overrides apply (types, ranges), the run settings are valid, then ``after(prepared)``. The system
    stays open for :func:`fly_supervised` (a forked simulation process flies it as loaded here), which
    closes it; it is closed here when a check refuses the case."""
    import orchestrator
    from orchestrator.api import check_settings

    system = orchestrator.load(case.system, case.system_file)
    try:
        p = _prepared(system, case, check)
        check_settings(p.system, case.step, case.stop_time, case.algorithm, case.output_format)
        if after is not None:
            after(p)
    except BaseException:
        system.close()
        raise
    return p


def fly_supervised(case: FlightCase, prepared: Prepared, convert_results: Optional[Callable[[Path], None]] = None,
                   meanwhile: Optional[Callable[[], None]] = None) -> tuple[Flight, Optional[str], Path]:
    """Fly a prepared case in a supervised child process into ``case.out_dir`` (locked meanwhile) and
    write ``summary.json`` there (after ``convert_results(results file)``, e.g. into paper units);
    returns the flight, the signal that ended it (or None) and the summary path. ``meanwhile``: called once
    while the simulation process runs.
    Raises :class:`orchestrator.OrchestratorError` for an unusable ``--out``, OSError when it cannot be written.
    Closes ``prepared.system``."""
    from orchestrator.supervisor import lock_out_dir, run_supervised

    out = Path(case.out_dir if case.out_dir is not None else "out")
    with contextlib.closing(prepared.system), lock_out_dir(out):
        result, signal_name = run_supervised(case.system, out_dir=out, output_name=case.output_name or "results",
                                             output_format=case.output_format, step=case.step,
                                             stop_time=case.stop_time, algorithm=case.algorithm,
                                             overrides=prepared.overrides, progress=case.progress,
                                             system_file=case.system_file, loaded=prepared.system,
                                             meanwhile=meanwhile)
        flight = Flight(case, prepared.system, prepared.overrides, prepared.params, result)
        summary = flight.summary  # from the run's SI values, before any conversion of the file
        if convert_results is not None and result.output_path is not None and result.output_path.is_file():
            convert_results(result.output_path)
        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    return flight, signal_name, summary_path
