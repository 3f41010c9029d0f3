"""``boostsim`` command line: build the FMUs and the SSP, validate, fly the ascent.

::

    boostsim build [--out build] [--force] [--standalone]
    boostsim validate PATH                      # .ssp, .ssd or .fmu
    boostsim optimum [SSP] [--meshes 40,80,160] [--replay] [--sweep] [--compare] [--timeout S]
    boostsim run [SSP] [--step S] [--stop-time T] [--algorithm jacobi|gauss-seidel]
                 [--set COMPONENT.VARIABLE=VALUE ...] [--out out] [--format csv|npz] [--no-progress]
                 [--build-dir build] [--require-orbit]

``boostsim run`` without SSP first builds what is missing or out of date (``boostsim build``) and
then flies ``<build-dir>/BoostAscent.ssp``. It writes ``<out>/results.csv`` (or ``.npz``) and
``<out>/summary.json`` (see :mod:`boostsim.mission`), also after a failed run (partial results).
``--set`` values carry a unit (``"1e6 lbf"``) or are in the FMU's (SI) unit (:mod:`boostsim.params`).

Exit codes (README "Exit codes", one rule for every command): 0 the command did its job (``run``: the
co-simulation completed, orbit reached or missed), 1 failure after it started (``validate``: problems
found; ``run``: an FMU error, crash or killed simulation process, build failure), 2 bad input (unknown
option, missing or unusable file, malformed system, bad ``--set``, unusable or busy ``--out``, start
values the FMUs reject), 3 ``run --require-orbit``: completed but the orbit missed, 130 SIGINT, 143
SIGTERM. User mistakes give a one-line ``error: ...`` message per problem, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, Optional, Sequence

# numpy's OpenBLAS starts a thread per core at import (~50 ms CPU per process, docs/performance.md); the
# CLI's array work is element-wise or on small matrices and its parallel work runs in processes, so one
# BLAS thread (unless the user says otherwise); set before anything imports numpy
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143
EXIT_NO_ORBIT = 3  # ``run --require-orbit``: the simulation completed, the orbit was missed
#: exit code after a signal stopped ``boostsim run`` (128 + signal number, as a shell reports it)
EXIT_SIGNALS = {"SIGINT": EXIT_INTERRUPTED, "SIGTERM": EXIT_TERMINATED}
SYSTEM_SUFFIXES = (".ssp", ".ssd", ".fmu")


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata costs ~30 ms)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show program's version number and exit", **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, *args: Any) -> None:
        print(f"boostsim {_version()}")  # on stdout, as argparse's own version action
        parser.exit()


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + message
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="boostsim", description="Co-simulation of an aero-assisted boost vehicle's ascent to orbit "
                                             "(FMI 2.0 / SSP 1.0)")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    b = sub.add_parser("build", help="build the FMUs and the .ssp (skips what is up to date)")
    b.add_argument("--out", default="build", help="build folder (default: build)")
    b.add_argument("--force", action="store_true", help="rebuild everything")
    b.add_argument("--standalone", action="store_true",
                   help="build <out>/standalone/{Vehicle,Guidance}.fmu with their own CPython + numpy (run without "
                        "any installed Python) and <out>/standalone/BoostAscent.ssp")
    v = sub.add_parser("validate", help="validate an .ssp/.ssd system or an .fmu")
    v.add_argument("path")
    v.add_argument("--system", metavar="NAME.ssd", help="the .ssd inside an .ssp or folder (default: SystemStructure.ssd)")
    v.add_argument("--verbose", "-v", action="store_true",
                   help="also summarise the components, connections, parameter sets and stop conditions")
    r = sub.add_parser("run", help="simulate a system (default: build and fly build/BoostAscent.ssp)")
    r.add_argument("ssp", nargs="?", help="the .ssp/.ssd to run (default: <build-dir>/BoostAscent.ssp, built first)")
    r.add_argument("--step", type=float, help="macro step size [s] (default: the system's, 0.1)")
    r.add_argument("--stop-time", type=float, help="stop time [s] (default: the system's, 400)")
    r.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], help="master algorithm (default: the system's)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter start value: a bare number is in the FMU's SI unit, or give a unit, "
                        "e.g. 'Vehicle.thrust=1e6 lbf', 'Vehicle.alpha=2 deg' (repeatable; boostsim params lists them)")
    r.add_argument("--out", default="out", help="folder for results and summary.json (default: out)")
    r.add_argument("--format", dest="output_format", choices=["csv", "npz"], default="csv",
                   help="results format (default: csv)")
    r.add_argument("--units", choices=["si", "paper"], default="si",
                   help="units of the results file: si (the FMUs' units, default) or paper (each output's display "
                        "unit: ft, ft/s, deg, slug, lbf, psf)")
    r.add_argument("--no-progress", dest="progress", action="store_false", default=None,
                   help="no progress bar (default: shown on a terminal)")
    r.add_argument("--build-dir", default="build", help="where the default system is built (default: build)")
    r.add_argument("--require-orbit", action="store_true", help="exit 3 unless the summary status is 'orbit'")
    r.add_argument("--system", metavar="NAME.ssd", help="the .ssd inside an .ssp or folder (default: SystemStructure.ssd)")
    rep = sub.add_parser("report", help="fly the comparison cases, draw the paper's figures, write report.md")
    rep.add_argument("ssp", nargs="?", help="system (default: <build-dir>/BoostAscent.ssp, built first)")
    rep.add_argument("--out", default="out/report", help="folder for figures and report.md (default: out/report)")
    rep.add_argument("--build-dir", default="build", help="where the default system is built (default: build)")
    rep.add_argument("--workers", type=int, default=2, help="parallel runs (dask processes, default: 2)")
    rep.add_argument("--markdown", help="also write the table here (e.g. docs/results.md), figure links relative")
    rep.add_argument("--no-optimum", dest="optimum", action="store_false",
                     help="skip the optimal-control reference ascent (boostsim optimum, ~10 s)")
    opt = sub.add_parser("optimum", help="maximum-payload reference ascent (direct collocation, CasADi + IPOPT); "
                                         "optionally replayed open-loop through Vehicle.fmu")
    from .optimum.command import add_arguments as _optimum_arguments

    _optimum_arguments(opt)
    mc = sub.add_parser("mc", help="Monte Carlo dispersion campaign on Dask (docs/montecarlo.md)")
    mc.add_argument("ssp", nargs="?", help="system (default: <build-dir>/BoostAscent.ssp, built first)")
    mc.add_argument("--runs", type=int, default=100, help="number of runs (default: 100)")
    mc.add_argument("--dispersions", default=None, help="dispersion file (default: ssp/dispersions.toml)")
    mc.add_argument("--seed", type=int, default=0, help="campaign seed; run i's draws depend on (seed, i) only")
    where = mc.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", help="an existing Dask cluster, tcp://host:port")
    mc.add_argument("--out", default="out/mc", help="campaign folder: runs.csv, mc_report.md, figures (default: out/mc)")
    mc.add_argument("--resume", action="store_true", help="continue the campaign in --out (skips the runs done)")
    mc.add_argument("--no-reuse", dest="reuse", action="store_false", help="instantiate the FMUs afresh for each run")
    mc.add_argument("--no-progress", dest="progress", action="store_false", default=None, help="no progress bar")
    mc.add_argument("--build-dir", default="build", help="where the default system is built (default: build)")
    prm = sub.add_parser("params", help="list every parameter: value (display and SI units), range, description, "
                                        "the parameter set that sets it")
    prm.add_argument("ssp", nargs="?", help="system (default: <build-dir>/BoostAscent.ssp, built first)")
    prm.add_argument("--filter", dest="pattern", help="only names containing this (case-insensitive)")
    prm.add_argument("--build-dir", default="build", help="where the default system is built (default: build)")
    prm.add_argument("--system", metavar="NAME.ssd", help="the .ssd inside an .ssp or folder")
    ns = sub.add_parser("new-system", help="write a ready system (.ssp) flying your guidance FMU with the nominal "
                                           "vehicle, parameter sets and stop conditions (docs/swap-guidance.md)")
    ns.add_argument("--guidance", required=True, metavar="FMU", help="your flight-software FMU (FMI 2.0 co-simulation)")
    ns.add_argument("--map", dest="mapping", action="append", default=[], metavar="CONTRACT=YOURS",
                    help="a contract signal and your FMU's name for it, e.g. theta_T=pitch_cmd, h=altitude (repeatable)")
    ns.add_argument("--out", help="the .ssp to write (default: <FMU stem>.ssp)")
    ns.add_argument("--name", help="system name (default: the --out file's stem)")
    ns.add_argument("--build-dir", default="build", help="where Vehicle.fmu is built (default: build)")
    # (not from boostsim.regress: importing it costs ~20-30 ms of every command here)
    g = sub.add_parser("regress", help="re-run the regression cases, compare every signal with its reference in a "
                                       "tube (pyfunnel)")
    g.add_argument("--cases", help="cases file (default: regression/cases.toml)")
    g.add_argument("--tolerances", help="tolerances file (default: the cases file's, regression/tolerances.toml)")
    g.add_argument("--out", default="out", help="report folder: <out>/regression/report.md (default: out)")
    g.add_argument("--case", dest="only", action="append", metavar="NAME", help="only this case (repeatable)")
    g.add_argument("--update", action="store_true", help="rewrite the references from fresh runs (on purpose)")
    g.add_argument("--no-build", dest="build", action="store_false",
                   help="do not build systems that are boostsim build targets")
    return p


def _problems(exc: BaseException) -> list[str]:
    """The individual problems of an orchestrator error, one line each."""
    problems = getattr(exc, "problems", None)
    if problems:
        return [str(p) for p in problems]
    lines = str(exc).splitlines()
    items = [ln.strip()[2:] for ln in lines if ln.strip().startswith("- ")]
    return items or [" ".join(ln.strip() for ln in lines)]


def _error(exc: BaseException) -> None:
    for p in _problems(exc):
        print(f"error: {p}", file=sys.stderr)


def _report_build(outcome: Any) -> None:
    if outcome.built:
        print(f"built {outcome.path} ({outcome.seconds:.1f} s)")
    else:
        print(f"up to date: {outcome.path}")


def cmd_build(args: argparse.Namespace) -> int:
    from .build import BuildError
    from .build_all import build
    from .ssp_package import PackageError

    try:
        if getattr(args, "standalone", False):  # FMUs with their own CPython + numpy: <out>/standalone/
            from .build_all import STANDALONE_TARGETS

            build(args.out, force=args.force, registry=STANDALONE_TARGETS, report=_report_build)
        else:
            build(args.out, force=args.force, report=_report_build)
    except (BuildError, PackageError, OSError, ValueError) as e:
        print(f"error: build failed: {e}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _check_path(path: Path) -> Optional[str]:
    if not path.exists():
        return f"{path}: file not found"
    if path.is_file() and path.suffix.lower() not in SYSTEM_SUFFIXES:
        return f"{path}: expected an .ssp, .ssd or .fmu file"
    return None


def cmd_validate(args: argparse.Namespace) -> int:
    """Exit 0 valid, 1 problems (listed on stdout, one a line), 2 unusable input (on stderr)."""
    from orchestrator.validation import examine_open

    path = Path(args.path)
    bad = _check_path(path)
    if bad:
        print(f"error: {bad}", file=sys.stderr)
        return EXIT_USAGE
    problems, readable, system = examine_open(path, system_file=args.system)  # loaded once (as orchestrator.load)
    if not readable:
        for problem in problems:
            print(f"error: {problem}", file=sys.stderr)
        return EXIT_USAGE
    if system is not None:
        from orchestrator.ssp import master_choice

        from . import contract

        try:
            problems, warnings = contract.findings(system)
            for w in warnings:
                print(f"warning: {w}")
            print(f"{system.name}: {master_choice(system)}")  # what `boostsim run` without flags uses
            if args.verbose:
                _describe(system)
        finally:
            system.close()
    for problem in problems:
        print(problem)
    print(f"{path}: {'valid' if not problems else f'{len(problems)} problem(s)'}")
    return EXIT_FAILED if problems else EXIT_OK


def _describe(system: Any) -> None:
    """``validate --verbose``: what the system is made of, as the orchestrator resolved it."""
    from collections import Counter

    from orchestrator.model import resolve

    model = resolve(system)
    print(f"components ({len(model.components)}):")
    for name, cm in model.components.items():
        kinds = Counter(v.causality for v in cm.variables.values())
        print(f"  {name}: {cm.fmu_name} ({', '.join(f'{n} {k}s' for k, n in sorted(kinds.items()))})")
    print(f"connections ({len(model.links)}):")
    for link in model.links:
        conv = "" if (link.factor, link.offset) == (1.0, 0.0) else f" (x {link.factor:.10g}" + \
            (f" + {link.offset:.10g})" if link.offset else ")")
        su, eu = link.start.unit_name or "-", link.end.unit_name or "-"
        print(f"  {link.start.qualified} [{su}] -> {link.end.qualified} [{eu}]{conv}")
    sets = Counter((a.origin.split(": Parameter")[0], a.variable.component) for a in model.assignments)
    print(f"parameter sets ({len({f for f, _c in sets})} files, {len(model.assignments)} values):")
    for (file, comp), n in sets.items():
        print(f"  {file} -> {comp}: {n} values")
    print(f"stop conditions ({len(model.stop_rules)}):")
    for rule in model.stop_rules:
        print(f"  {rule.label}")


def _system_path(args: argparse.Namespace) -> "Path | int":
    """The system to fly: ``args.ssp``, or the default one built first; an exit code on failure."""
    if args.ssp is None:
        from .build import BuildError
        from .build_all import DEFAULT_SYSTEM, build
        from .ssp_package import PackageError

        try:
            # what the default system needs (not the C FMUs: ~30 ms of checks and `cc --version`)
            build(args.build_dir, targets=[DEFAULT_SYSTEM], report=lambda o: o.built and _report_build(o))
        except (BuildError, PackageError, OSError, ValueError) as e:
            print(f"error: build failed: {e}", file=sys.stderr)
            return EXIT_FAILED
        return Path(args.build_dir) / DEFAULT_SYSTEM
    path = Path(args.ssp)
    bad = _check_path(path)
    if bad or path.suffix.lower() == ".fmu":
        print(f"error: {bad or f'{path}: needs an .ssp or .ssd system'}", file=sys.stderr)
        return EXIT_USAGE
    return path


class _Signalled(Exception):
    """SIGTERM while ``boostsim run`` checks its input (before the simulation process runs)."""


def _raise_signalled(signum: int, frame: Any) -> None:
    raise _Signalled("SIGTERM")


class _Refused(Exception):
    def __init__(self, problems: list[str]) -> None:
        super().__init__("; ".join(problems))
        self.problems = problems


def cmd_run(args: argparse.Namespace) -> int:
    """:func:`_run`; a signal before the simulation starts ends it with nothing written (130/143)."""
    import signal

    previous = signal.signal(signal.SIGTERM, _raise_signalled)
    try:
        return _run(args)
    except (_Signalled, KeyboardInterrupt) as e:
        name = str(e) if isinstance(e, _Signalled) else "SIGINT"
        print(f"error: interrupted by {name} before the simulation started (nothing was flown)", file=sys.stderr)
        return EXIT_SIGNALS[name]
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    """Check everything that can be checked, lock ``--out``, fly in a supervised child process (see
    :mod:`orchestrator.supervisor`), summarise what was recorded, whatever ended the run."""
    from orchestrator import OrchestratorError

    from . import contract, flight, mission

    path = _system_path(args)
    if isinstance(path, int):
        return path
    out = Path(args.out)
    case = flight.FlightCase(system=path, system_file=args.system, overrides=args.overrides, step=args.step,
                             stop_time=args.stop_time, algorithm=args.algorithm, out_dir=out,
                             output_name="results", output_format=args.output_format, progress=args.progress)

    from .params import ParameterError, convert_overrides, convert_results, paper_units, unshared_changes

    def checks(system: Any, overrides: list[str]) -> list[str]:
        """The guidance contract, then the --set values converted to SI (echoed); refuses with _Refused."""
        broken, warnings = contract.findings(system)
        if broken:
            raise _Refused(broken)
        for w in warnings:
            print(f"warning: {w}", file=sys.stderr)
        try:
            converted, echo = convert_overrides(system, overrides)
        except ParameterError as e:
            raise _Refused([str(e)]) from e
        for line in echo:
            print(f"set {line}")
        return converted

    def warn_unshared(prepared: Any) -> None:
        for w in unshared_changes(prepared.system, prepared.overrides):
            print(f"warning: {w}", file=sys.stderr)

    try:  # load, the contract, --set values (units, types, ranges), the run settings
        prepared = flight.prepare(case, check=checks, after=warn_unshared)
    except _Refused as e:
        for problem in e.problems:
            print(f"error: {problem}", file=sys.stderr)
        return EXIT_USAGE
    except OrchestratorError as e:
        _error(e)
        return EXIT_USAGE
    system, name = prepared.system, prepared.system.name
    to_paper = (lambda results: convert_results(results, paper_units(system))) if args.units == "paper" else None
    try:
        flown, signal_name, summary_path = flight.fly_supervised(case, prepared, convert_results=to_paper,
                                                                 meanwhile=mission.summary_modules)
        result, summary = flown.result, flown.summary
    except OrchestratorError as e:
        _error(e)
        return EXIT_USAGE
    except OSError as e:
        print(f"error: {out}: cannot write the results: {e.strerror or e}", file=sys.stderr)
        return EXIT_FAILED

    from rich.console import Console

    Console().print(mission.table(summary, name) if mission.is_mission(system)
                    else mission.run_table(summary, name))
    if result.output_path is not None:
        print(f"results: {result.output_path}")
    print(f"summary: {summary_path}")
    if signal_name is not None:
        print(f"error: {summary['status']}", file=sys.stderr)
        return EXIT_SIGNALS.get(signal_name, EXIT_FAILED)
    if not result.ok and result.steps == 0 and result.status.startswith("failed:"):
        # the FMUs rejected the start values at t = 0: bad input, nothing was flown
        print(f"error: {summary['status'][len('failed: '):]}", file=sys.stderr)
        return EXIT_USAGE
    if not result.ok:
        print(f"error: run {summary['status']}", file=sys.stderr)
        return EXIT_FAILED
    if args.require_orbit and summary["status"] != "orbit":  # a system without the contract never reaches orbit
        print(f"error: no orbit: {summary['status']}", file=sys.stderr)
        return EXIT_NO_ORBIT
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    from orchestrator import OrchestratorError

    from . import report

    path = _system_path(args)
    if isinstance(path, int):
        return path
    if args.workers < 1:
        print(f"error: --workers {args.workers}: must be >= 1", file=sys.stderr)
        return EXIT_USAGE
    try:
        md = report.make_report(path, Path(args.out), workers=args.workers, optimum=args.optimum,
                                markdown_copy=Path(args.markdown) if args.markdown else None,
                                command="boostsim report " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["report"]
                                else "boostsim report")
    except OrchestratorError as e:
        _error(e)
        return EXIT_USAGE
    print(f"report: {md}")
    return EXIT_OK


def cmd_optimum(args: argparse.Namespace) -> int:
    from .optimum import command

    path = _system_path(args)
    if isinstance(path, int):
        return path
    return command.main(args, path)


def cmd_mc(args: argparse.Namespace) -> int:
    from .montecarlo import cli as mc_cli

    path = _system_path(args)
    if isinstance(path, int):
        return path
    return mc_cli.main(args, path)


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("boostsim")
    except Exception:  # not installed
        return "unknown (not installed)"


def cmd_params(args: argparse.Namespace) -> int:
    """``boostsim params [SSP] [--filter TEXT]``: exit 0, 2 for an unusable system or a filter matching nothing."""
    import orchestrator
    from orchestrator import OrchestratorError

    from .params import near, parameter_rows

    path = _system_path(args)
    if isinstance(path, int):
        return path
    try:
        system = orchestrator.load(path, args.system)
    except OrchestratorError as e:
        _error(e)
        return EXIT_USAGE
    try:
        rows = parameter_rows(system, args.pattern)
        if not rows:
            every = [r.name for r in parameter_rows(system)]
            hint = near(args.pattern or "", every + sorted({n.partition(".")[2] for n in every}))
            print(f"error: no parameter matches '{args.pattern}'{hint}", file=sys.stderr)
            return EXIT_USAGE
    finally:
        system.close()
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{system.name}: {len(rows)} parameters", title_justify="left")
    for col in ("parameter", "value", "SI", "range (SI)", "set by", "description"):
        t.add_column(col, justify="right" if col in ("value", "SI") else "left")
    for r in rows:
        t.add_row(r.name, r.display or "", f"{r.value_si} {r.unit}".strip(), r.range, r.source, r.description)
    Console(width=max(160, Console().width)).print(t)
    return EXIT_OK


def cmd_new_system(args: argparse.Namespace) -> int:
    from .newsystem import NewSystemError, new_system

    try:
        out, warnings = new_system(Path(args.guidance), args.mapping, Path(args.out) if args.out else None,
                                   args.name, Path(args.build_dir))
    except NewSystemError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(f"wrote {out} (next: boostsim validate {out}; boostsim run {out})")
    return EXIT_OK


def cmd_regress(args: argparse.Namespace) -> int:
    from . import regress

    return regress.main(args)


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"build": cmd_build, "validate": cmd_validate, "run": cmd_run, "report": cmd_report,
                "optimum": cmd_optimum, "regress": cmd_regress, "mc": cmd_mc,
                "params": cmd_params, "new-system": cmd_new_system}[args.command](args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def console() -> None:
    """The ``boostsim`` command: :func:`main`, then the process ends without tearing the interpreter down.

    Freeing every module and object at exit costs ~35-50 ms on this project's machine (numpy, fmpy,
    lxml, rich, the engine), ~10 % of a C-guidance run. What a normal exit does that matters is done
    first: the exit handlers run (temporary folders, multiprocessing) and stdout/stderr are flushed.
    With other threads still running (a normal exit would wait for them) or a stream that cannot be
    flushed (a closed pipe: Python's own message and exit code), the exit is the normal one."""
    code = main()
    import atexit
    import threading

    if threading.active_count() == 1:
        atexit._run_exitfuncs()
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (OSError, ValueError):
            sys.exit(code)
        if threading.active_count() == 1:
            os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    console()
