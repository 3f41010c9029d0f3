"""Monte Carlo throughput: runs per minute with 1 and 2 workers, the speed-up, what reusing FMU
instances saves, and the CPU time per run (meaningful on a loaded machine too).

    python benchmarks/bench_mc.py [--ssp build/BoostAscent.ssp] [--runs 16] [--reuse-runs 4]

1. One process, as a worker flies: median wall and CPU time of a run with ``orchestrator.run`` (load,
   extract, instantiate every time) vs :class:`orchestrator.session.Session` (``fmi2Reset`` between
   runs), and how much of a reused run is spent outside the FMUs (the engine's exchange and
   recording, start values: ``RunResult.wall_s - fmu_time_s``).
2. Campaigns (``boostsim.montecarlo.campaign.run``, default dispersions, a LocalCluster of 1 and of
   2 worker processes): runs per minute from submitting the runs to the last result (cluster start
   and the nominal flight excluded; printed apart), the speed-up 2 vs 1, the median CPU and wall
   time of a run on its worker (``timing.csv``), and the time outside the runs (Dask's scheduling and
   transfers, workers idle at the end): ``(flying_s * workers - sum of the runs' wall times) / runs``.
3. The 2,000-run estimate from the CPU time per run on 2 workers (``2000 * cpu / 2``): what an idle
   2-core machine would take if nothing else ran, next to the measured rate's estimate.

Prints ``uptime``'s load before and after: on a shared machine the wall-clock rates are only as good
as the load allows; the CPU times are not.
"""
from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET_RUNS = 2000  # issue: 2,000 adaptive runs in under 15 min on this 2-core machine


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(fn, *args):
    """``fn(*args)`` with its wall and CPU time (this process)."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - t0, time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", default=str(ROOT / "build" / "BoostAscent.ssp"))
    ap.add_argument("--runs", type=int, default=16, help="runs per campaign")
    ap.add_argument("--reuse-runs", type=int, default=4, help="runs per mode of the reuse measurement")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()

    import orchestrator
    from boostsim import mission
    from boostsim.montecarlo import campaign, dispersions
    from boostsim.montecarlo.cli import DEFAULT_DISPERSIONS
    from orchestrator.session import Session

    ssp = Path(a.ssp)
    print(f"system {ssp.name}; load average before: {load_average()} on {os.cpu_count()} cores")
    system = orchestrator.load(ssp)
    try:
        disp = dispersions.load(DEFAULT_DISPERSIONS, system, mission.used_parameters(system))
    finally:
        system.close()
    draws = [disp.draw(a.seed, i) for i in range(a.reuse_runs)]

    # -- 1. one process ---------------------------------------------------------------------------
    fresh = [timed(lambda d: orchestrator.run(ssp, overrides=d, progress=False), d)[1:] for d in draws]
    reused, outside = [], []
    with Session(ssp) as s:
        s.run(draws[0])  # instantiate once (what a worker does at its first run)
        for d in draws:
            result, wall, cpu = timed(s.run, d)
            reused.append((wall, cpu))
            outside.append(result.wall_s - result.fmu_time_s)
    fw, fc = (statistics.median(x[k] for x in fresh) for k in (0, 1))
    rw, rc = (statistics.median(x[k] for x in reused) for k in (0, 1))
    print(f"one process, median of {a.reuse_runs} runs:")
    print(f"  fresh instances  wall {fw:.3f} s, CPU {fc:.3f} s")
    print(f"  reused (fmi2Reset) wall {rw:.3f} s, CPU {rc:.3f} s; saving wall {100 * (fw - rw) / fw:.1f} %, "
          f"CPU {100 * (fc - rc) / fc:.1f} %")
    print(f"  a reused run outside the FMUs (engine exchange, recording, start values): "
          f"{statistics.median(outside) * 1e3:.0f} ms = {100 * statistics.median(outside) / rw:.1f} % of its wall time")

    # -- 2. campaigns -----------------------------------------------------------------------------
    measured = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory(prefix="bench-mc-") as tmp:
            c = campaign.Campaign(ssp=ssp, dispersions=disp, seed=a.seed, runs=a.runs, out=Path(tmp) / "mc",
                                  workers=workers)
            out = campaign.run(c, log=lambda m: None)
            with open(Path(tmp) / "mc" / campaign.TIMING, newline="") as f:
                rows = list(csv.DictReader(f))
        timing = [r for r in rows if r["fresh_instance"] == "false"] or rows  # steady state: FMUs reused
        cpu = statistics.median(float(r["cpu_s"]) for r in timing)
        wall = statistics.median(float(r["wall_s"]) for r in timing)
        rate = 60.0 * a.runs / out.flying_s
        dask_s = (out.flying_s * workers - sum(float(r["wall_s"]) for r in rows)) / a.runs
        measured[workers] = (rate, cpu)
        print(f"{workers} worker(s): {a.runs} runs in {out.flying_s:.1f} s = {rate:.1f} runs/min "
              f"(whole invocation {out.wall_s:.1f} s); per run on its worker: CPU {cpu:.3f} s, wall {wall:.3f} s; "
              f"outside the runs (Dask, workers idle at the end) {dask_s * 1e3:.0f} ms per run")
    speedup = measured[2][0] / measured[1][0]
    print(f"speed-up 2 vs 1 workers: {speedup:.2f}x (target >= 1.8x)")

    # -- 3. the 2,000-run estimate ------------------------------------------------------------------
    cpu2 = measured[2][1]
    print(f"{TARGET_RUNS} runs on 2 workers: {TARGET_RUNS / measured[2][0]:.1f} min at the measured rate; "
          f"{TARGET_RUNS * cpu2 / 2 / 60:.1f} min from the CPU time per run ({cpu2:.3f} s, an idle machine) "
          f"(target < 15 min)")
    print(f"load average after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
