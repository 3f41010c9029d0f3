"""``boostsim mc``: check the inputs, run the campaign with a progress bar, write the report.

Exit codes: 0 campaign complete (whatever the success rate), 2 bad input (dispersion file, options,
an incompatible --resume), 130 interrupted (every finished run is in runs.csv: continue with
--resume).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
DEFAULT_DISPERSIONS = Path(__file__).resolve().parents[2] / "ssp" / "dispersions.toml"


def _error(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return EXIT_USAGE


class _Bar:
    """rich progress: runs done, failures, ETA."""

    def __init__(self, enabled: bool) -> None:
        self.progress = None
        if enabled:
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.progress = Progress(TextColumn("Monte Carlo"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("runs, {task.fields[failures]} not in orbit"),
                                     TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
            self.task = None

    def __call__(self, done: int, total: int, failures: int) -> None:
        if self.progress is None:
            return
        if self.task is None:
            self.progress.start()
            self.task = self.progress.add_task("mc", total=total, completed=done, failures=failures)
        self.progress.update(self.task, completed=done, failures=failures)

    def stop(self) -> None:
        if self.progress is not None and self.task is not None:
            self.progress.stop()


def main(args: argparse.Namespace, ssp: Path) -> int:
    import orchestrator
    from orchestrator import OrchestratorError

    from boostsim import mission

    from . import campaign, dispersions, report

    if args.runs < 1:
        return _error(f"--runs {args.runs}: must be >= 1")
    if args.workers is not None and args.workers < 1:
        return _error(f"--workers {args.workers}: must be >= 1")
    if args.scheduler is not None and not args.scheduler.strip():
        return _error("--scheduler: give an address, e.g. tcp://127.0.0.1:8786")
    try:
        system = orchestrator.load(ssp)
    except OrchestratorError as e:
        return _error(str(e).splitlines()[0])
    try:
        nominal = mission.used_parameters(system)
        disp = dispersions.load(Path(args.dispersions) if args.dispersions else DEFAULT_DISPERSIONS, system, nominal)
    except dispersions.DispersionError as e:
        return _error(str(e))
    finally:
        system.close()
    cmd = "boostsim mc " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["mc"] else "boostsim mc"
    c = campaign.Campaign(ssp=ssp, dispersions=disp, seed=args.seed, runs=args.runs, out=Path(args.out),
                          workers=args.workers, scheduler=args.scheduler, resume=args.resume, reuse=args.reuse,
                          command=cmd)
    bar = _Bar(sys.stderr.isatty() if args.progress is None else args.progress)
    try:
        result = campaign.run(c, progress=bar)
    except campaign.CampaignError as e:
        return _error(str(e))
    except OSError as e:
        bar.stop()
        return _error(f"cannot connect to the scheduler {args.scheduler}: {e}" if args.scheduler else str(e))
    finally:
        bar.stop()
    md = report.make(c.out)
    counts = ", ".join(f"{k} {v}" for k, v in result.counts.items() if v)
    print(f"{sum(result.counts.values())} runs in {result.table} ({counts}); {result.flown} flown now in "
          f"{result.wall_s:.1f} s on {result.workers} worker{'s' if result.workers != 1 else ''}")
    print(f"report: {md}")
    if result.interrupted:
        print(f"interrupted: continue with --resume --out {c.out}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return EXIT_OK


