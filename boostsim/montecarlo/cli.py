"""``boostsim mc``: check the inputs, run the campaign with a progress bar, write the report.

Exit codes (README "Exit codes"): 0 campaign complete (whatever the success rate: failed, missed and
crashed runs are rows of the table), 2 bad input refused before anything flies (the system, the
dispersion file, an option, an unusable --out, an incompatible --resume, a scheduler address that
is not one), 130/143 interrupted by SIGINT/SIGTERM (every finished run is in runs.csv and the report
is written: continue with --resume).
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from ..cli import EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, EXIT_USAGE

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
    """``boostsim mc``; SIGTERM stops the campaign as Ctrl-C does (the runs in flight are dropped, the
    finished ones kept, the report written), with exit 143."""
    received: list[int] = []

    def on_sigterm(signum: int, frame: object) -> None:
        received.append(signum)
        on_sigint = signal.getsignal(signal.SIGINT)  # one way to stop: what Ctrl-C does now (a flight in
        if callable(on_sigint):  # progress stops cleanly, the campaign loop ends), even where SIGINT is ignored
            on_sigint(signal.SIGINT, frame)
        else:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        return _main(args, ssp, received)
    except KeyboardInterrupt:  # before the first run was submitted: nothing flown
        name = "SIGTERM" if received else "SIGINT"
        resume = f": continue with --resume --out {args.out}" if (Path(args.out) / "runs.csv").exists() else ""
        print(f"error: interrupted by {name} before any run was flown{resume}", file=sys.stderr)
        return EXIT_TERMINATED if received else EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)


def _main(args: argparse.Namespace, ssp: Path, received: list[int]) -> int:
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
    if args.seed < 0:
        return _error(f"--seed {args.seed}: must be an integer >= 0")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        return _error(f"--out {args.out}: exists and is not a folder")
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
        name = "SIGTERM" if received else "SIGINT"
        print(f"interrupted by {name}: continue with --resume --out {c.out}", file=sys.stderr)
        return EXIT_TERMINATED if received else EXIT_INTERRUPTED
    return EXIT_OK


