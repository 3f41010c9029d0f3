"""Regression co-simulation: re-run reference cases and compare every recorded signal in a tube.

Modules by role: :mod:`.cases` (cases and tolerances files), :mod:`.references` (the reference
recordings), :mod:`.runs` (flying a case through :func:`boostsim.flight.fly`), :mod:`.comparison` (the
tubes, plots of failing signals), :mod:`.report` (report.md, summary.json); this module runs them.

::

    boostsim regress [--cases regression/cases.toml] [--tolerances FILE] [--out out] [--case NAME ...]
                     [--update] [--no-build]

A *case* (``regression/cases.toml``, or a ``.json`` with the same structure) is a system path plus
run settings; every ``[[case]]`` table has::

    name        = "alpha15"                     # also the reference file name <references>/<name>.npz
    system      = "../build/BoostAscent.ssp"    # relative paths: relative to the cases file's folder
    overrides   = ["Vehicle.alpha=0.26"]        # like ``boostsim run --set`` (the FMU's SI unit)
    scale       = {"Vehicle.rho0" = 1.1}        # optional: value the system uses (parameter sets) times factor
    step        = 0.1                           # optional: macro step (default: the system's)
    stop_time   = 400.0                         # optional (default: the system's)
    algorithm   = "gauss-seidel"                # optional (default: the system's)
    skip_if_missing = "why"                     # optional: a missing system skips the case with this reason
    description = "..."                         # optional, shown in the report

and the top level may set ``references = "references"`` (folder of the reference files) and
``tolerances = "tolerances.toml"`` (both relative to the cases file). When the system's file name is
a ``boostsim build`` target (:data:`boostsim.build_all.TARGETS`), it is built (or found up to date) in
the system's folder first, unless ``--no-build``.

Each case is run with :func:`orchestrator.run` and every recorded signal is compared with its
reference by :func:`pyfunnel.compareAndReport`: a tube around the reference with the half-widths
``max(atoly, ltoly*|y|, rtoly*range(y))`` in y and ``atolx`` in time (``tolerances.toml``: a
``[default]`` table, ``[signals."PATTERN"]`` tables matched with :mod:`fnmatch` in file order,
later ones win, and per-case ``[cases.NAME.default]`` / ``[cases.NAME.signals."PATTERN"]`` on top;
``[run] end_time`` (and ``[cases.NAME.run]``) is how far the first/last recorded time may be from the
reference's). A signal passes when the test lies inside the tube everywhere on the common time range;
a case passes when its run completed (``status ok``), covers the reference's time range (within
``end_time``), recorded the same signal set with the same units and every signal passes.

Outputs in ``<out>/regression/``: ``report.md`` (every case and signal with pass/fail and the
largest deviation, a PNG of each failing signal in ``plots/``), ``summary.json`` and, for failing
signals, the funnel CSVs in ``funnel/<case>/<signal>/``.

``--update`` rewrites the references from fresh runs on purpose (the report says which ones and
what changed; a reference whose data are bit-identical is left untouched; a failed run never becomes
a reference).

Exit codes: 0 every case passed (skipped cases are listed, not failures), 1 a deviation or a failed
run, 2 bad input: missing reference (named), unreadable cases/tolerances file, unknown ``--case``.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

from .cases import (DEFAULT_CASES, TOLERANCE_KEYS, Case, RegressError, Tolerance, Tolerances,  # noqa: F401
                    load_cases)
from .comparison import CaseResult, SignalResult, compare_case, compare_signal, plot_signal  # noqa: F401
from .references import (META_KEY, REFERENCE_FORMAT, Recording, bit_identical, read_reference,  # noqa: F401
                         write_reference)
from .report import write_report  # noqa: F401
from .runs import RunOutcome, _build_if_target, run_case  # noqa: F401

__all__ = ["DEFAULT_CASES", "EXIT_FAILED", "EXIT_OK", "EXIT_USAGE", "META_KEY", "REFERENCE_FORMAT", "TOLERANCE_KEYS",
           "Case", "CaseResult", "Recording", "RegressError", "RunOutcome", "SignalResult", "Tolerance", "Tolerances",
           "bit_identical", "compare_case", "compare_signal", "load_cases", "main", "plot_signal",
           "read_reference", "regress", "run_case", "write_reference", "write_report"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def regress(cases_path: Path = DEFAULT_CASES, out_dir: Path = Path("out"), update: bool = False,
            only: Optional[Sequence[str]] = None, tolerances_path: Optional[Path] = None, build: bool = True,
            command: str = "boostsim regress", log: Callable[[str], None] = print) -> int:
    """Run the regression; the exit code (see the module docstring). Raises :class:`RegressError` (exit 2)."""
    t0 = time.perf_counter()
    cases, tol_default = load_cases(Path(cases_path))
    tolerances = Tolerances.load(Path(tolerances_path) if tolerances_path else tol_default)
    if only:
        unknown = [n for n in only if n not in {c.name for c in cases}]
        if unknown:
            raise RegressError(f"unknown case(s) {', '.join(unknown)} (in {cases_path}: "
                               f"{', '.join(c.name for c in cases)})")
        cases = [c for c in cases if c.name in only]
    skipped = {c.name: f"skipped: system {c.system_text} not found ({c.skip_if_missing})" for c in cases
               if c.skip_if_missing and not c.system.exists() and not _is_target(c.system)}
    if not update:
        missing = [c for c in cases if c.name not in skipped and not c.reference.is_file()]
        if missing:
            raise RegressError("missing reference(s): " + ", ".join(f"{c.reference} (case '{c.name}')" for c in missing)
                               + f"; make them with: boostsim regress --cases {cases_path} --update "
                               + " ".join(f"--case {c.name}" for c in missing))
    out = Path(out_dir) / "regression"
    shutil.rmtree(out / "plots", ignore_errors=True)
    shutil.rmtree(out / "funnel", ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    results: list[CaseResult] = []
    for case in cases:
        if case.name in skipped:
            log(f"{case.name}: {skipped[case.name]}")
            results.append(CaseResult(case, "skipped", [skipped[case.name]]))
            continue
        old = read_reference(case.reference) if case.reference.is_file() else None
        log(f"{case.name}: running {case.system_text}" + (f" {' '.join(case.overrides)}" if case.overrides else "")
            + (" scale " + ", ".join(f"{k} x {v:g}" for k, v in case.scale.items()) if case.scale else "") + " ...")
        run = run_case(case, build=build)
        if old is not None:
            cr = compare_case(case, run, old, tolerances, out, plots=True)
        else:
            cr = CaseResult(case, "failed" if not run.ok else "passed", run=run,
                            messages=[] if run.ok else [f"run {run.status.splitlines()[0]}"])
        if update:
            if run.ok and run.recording is not None:
                if old is not None and bit_identical(old, run.recording) and \
                        old.meta.get("definition") == case.definition():
                    cr.state = "unchanged"
                    cr.messages.insert(0, "--update: bit-identical to the reference, file left untouched")
                else:
                    write_reference(case.reference, case, run.recording, run.info(), command)
                    cr.state = "updated"
                    cr.messages.insert(0, f"--update: reference REWRITTEN: {case.reference}"
                                       + ("" if old is not None else " (new)"))
                    cr.reference_meta = read_reference(case.reference).meta
            else:
                cr.state = "failed"
                cr.messages.insert(0, "--update: run failed, reference NOT rewritten")
        nf = sum(not s.passed for s in cr.signals)
        detail = f" ({nf} of {len(cr.signals)} signals outside the tube)" if nf else ""
        log(f"{case.name}: {cr.state.upper()}{detail}" + (f" [{run.wall_s:.1f} s]" if run.wall_s else ""))
        for m in cr.messages:
            log(f"  {m}")
        results.append(cr)
    report = write_report(out, results, command, update, time.perf_counter() - t0)
    failed = [r.case.name for r in results if r.failed]
    log(f"report: {report}")
    if update:
        log("references rewritten on purpose: " + (", ".join(r.case.name for r in results if r.state == "updated")
                                                 or "none (all bit-identical)"))
    if failed:
        log(f"regression FAILED: {', '.join(failed)}")
        if not update:
            log("if the change is intended: boostsim regress --update " + " ".join(f"--case {n}" for n in failed)
                + ", review the report, commit the references with the change (regression/README.md)")
        return EXIT_FAILED
    log(f"regression passed ({sum(r.state != 'skipped' for r in results)} case(s)"
        + (f", {len(skipped)} skipped" if skipped else "") + ")")
    return EXIT_OK


def _is_target(system: Path) -> bool:
    from ..build_all import TARGETS

    return system.name in {t.name for t in TARGETS}


def main(args: argparse.Namespace) -> int:
    """``boostsim regress``: exit 0 passed, 1 deviation or failed run, 2 bad input / missing reference."""
    argv = ["boostsim", "regress"] + sys.argv[2:] if len(sys.argv) > 1 and sys.argv[1] == "regress" else []
    command = " ".join(argv) if argv else "boostsim regress" + (" --update" if args.update else "")
    try:
        return regress(Path(args.cases) if args.cases else DEFAULT_CASES, Path(args.out), update=args.update, only=args.only,
                       tolerances_path=Path(args.tolerances) if args.tolerances else None, build=args.build,
                       command=command)
    except RegressError as e:
        for line in str(e).splitlines():
            print(f"error: {line.strip()}" if not line.startswith("  ") else f"error:   {line.strip()}",
                  file=sys.stderr)
        return EXIT_USAGE
