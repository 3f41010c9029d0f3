"""Wall time of the nominal mission and the share of it spent in the orchestrator itself.

    python benchmarks/bench_mission.py [SSP] [--repeat 5] [--step 0.1]

Runs the system ``--repeat`` times through ``orchestrator.run`` (no recording to disk, no
progress bar) and prints the median wall time of the stepping loop, of the whole run, the time
inside FMU calls, and the orchestrator's own share (loop wall - FMU time) / loop wall. Targets
(issue 4): the nominal mission at 0.1 s under 2 s on a 2-core machine; orchestrator overhead
under 10 %.
"""
from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import orchestrator


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ssp", nargs="?", default="build/BoostAscent.ssp")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--step", type=float, default=None)
    args = p.parse_args(argv)
    if not Path(args.ssp).exists():
        print(f"error: {args.ssp} not found (run `boostsim build` first)", file=sys.stderr)
        return 2
    rows = []
    for i in range(args.repeat):
        r = orchestrator.run(args.ssp, step=args.step, progress=False)
        rows.append((r.wall_s, r.loop_wall_s, r.loop_fmu_s, r.loop_overhead_fraction, r.steps))
        print(f"run {i + 1}: {r.status}, {r.steps} steps, wall {r.wall_s:.3f} s, loop {r.loop_wall_s:.3f} s, "
              f"inside FMUs {r.loop_fmu_s:.3f} s, orchestrator {100 * r.loop_overhead_fraction:.2f} %")
    wall, loop, fmu, frac, steps = (statistics.median(c) for c in zip(*rows))
    print(f"\nmedian of {args.repeat}: wall {wall:.3f} s, stepping loop {loop:.3f} s "
          f"({1e3 * loop / steps:.3f} ms per macro step), inside FMU calls {fmu:.3f} s, "
          f"orchestrator share {100 * frac:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
