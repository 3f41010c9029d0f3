"""Generic command line: ``python -m orchestrator run|validate PATH ...``.

The same conventions as the ``boostsim`` command line (README "Exit codes"): ``--out DIR`` for the
results folder (``--out-dir`` still accepted), problems of ``validate`` on stdout one a line, exit codes
0 success (valid; the run completed), 1 problems (``validate``) or a failed run (FMU error, interrupt),
2 unusable input (a missing or malformed file, a bad option or ``--set`` value), ``error: ...`` on stderr.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from .errors import OrchestratorError


SYSTEM_HELP = "the .ssd inside an .ssp or folder (default: SystemStructure.ssd)"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m orchestrator", description="FMI 2.0 / SSP 1.0 co-simulation")
    sub = p.add_subparsers(dest="command", required=True)
    v = sub.add_parser("validate", help="validate an .ssp/.ssd system or an .fmu")
    v.add_argument("path")
    v.add_argument("--system", metavar="NAME.ssd", help=SYSTEM_HELP)
    r = sub.add_parser("run", help="simulate an .ssp/.ssd system")
    r.add_argument("path")
    r.add_argument("--system", metavar="NAME.ssd", help=SYSTEM_HELP)
    r.add_argument("--step", type=float, help="macro step size [s] (default: master annotation)")
    r.add_argument("--stop-time", type=float, help="stop time [s] (default: DefaultExperiment/@stopTime)")
    r.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], help="master algorithm")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter or input start value (repeatable)")
    r.add_argument("--out", "--out-dir", dest="out", default="out", help="folder for the recording (default: out)")
    r.add_argument("--format", dest="output_format", choices=["csv", "npz"], default="csv")
    r.add_argument("--no-progress", dest="progress", action="store_false", default=None,
                   help="no progress bar (default: shown when stdout is a terminal)")
    return p


SYSTEM_SUFFIXES = (".ssp", ".ssd", ".fmu")


def unusable(path: Path) -> Optional[str]:
    """Why ``path`` cannot be read as a system at all (exit 2), or None."""
    if not path.exists():
        return f"{path}: file not found"
    if path.is_file() and path.suffix.lower() not in SYSTEM_SUFFIXES:
        return f"{path}: expected an .ssp, .ssd or .fmu file"
    return None


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    from . import api

    bad = unusable(Path(args.path))
    if bad:
        print(f"error: {bad}", file=sys.stderr)
        return 2
    try:
        if args.command == "validate":
            problems = api.validate(args.path, system_file=args.system)
            for problem in problems:
                print(problem)
            print(f"{args.path}: {'valid' if not problems else f'{len(problems)} problem(s)'}")
            return 1 if problems else 0
        system = api.load(args.path, args.system)
        try:
            result = api.run(system, step=args.step, stop_time=args.stop_time, algorithm=args.algorithm,
                             overrides=args.overrides, out_dir=args.out, progress=args.progress,
                             output_format=args.output_format)
        finally:
            system.close()
    except OrchestratorError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"status: {result.status}")
    print(f"stop reason: {result.stop_reason}; steps: {result.steps}; wall {result.wall_s:.3f} s, "
          f"inside FMUs {result.fmu_time_s:.3f} s (overhead {100 * result.overhead_fraction:.1f} %, "
          f"stepping loop {100 * result.loop_overhead_fraction:.1f} %)")
    if result.output_path is not None:
        print(f"results: {result.output_path}")
    return 0 if result.ok else 1
