"""The nominal mission's time as a user sees it (a whole ``boostsim run`` process) and where it goes.

    python benchmarks/bench_mission.py [SSP ...] [--repeat 5] [--boostsim PATH] [--ecos]

For each system (default: build/BoostAscent.ssp and build/BoostAscent-CGuidance.ssp):

* **whole process**: ``boostsim validate SSP`` and ``boostsim run SSP --no-progress --out TMP`` as
  subprocesses, ``--repeat`` times: the median wall time and CPU time (user + system of the
  process and its children, from ``getrusage``). CPU time is what the machine's other load
  disturbs least. Of the run: the co-simulation's own wall (``wall_s`` of summary.json) and the
  rest of the process (start-up, checks, loading, starting the simulation process, summary); and a
  one-step run (``--stop-time 0.1``) as a whole process: start-up to the first step as a user sees it;
* **breakdown**, in this process, ``--repeat`` times (medians): start-up (a subprocess importing
  what ``boostsim run`` imports before it flies, minus a bare interpreter), load (extract, parse,
  validate the .ssp), instantiate + initialise (includes the first guidance plan), the stepping
  loop with the time inside each component's FMU calls and the orchestrator's own share, the
  re-plans (steps whose guidance ``replans`` count or phase changed, less the median step, so
  the re-plans' share of the loop), and writing (results file and summary).

With ``--baseline TREE`` (another checkout with its own ``.venv/bin/boostsim`` and ``build/``) the
whole-process runs (then the one-step runs, then the validations) alternate, repeat by repeat, between
this ``--boostsim`` flying SSP and the baseline's boostsim flying ``TREE/build/<the same file name>``,
so that both see the same machine load;
the medians of both and their ratio are printed (before/after measured in one run, paired).

With ``--ecos`` the same .ssp is also run by libcosim's ``cosim`` runner from ecospy if it is
installed (``pip install ecospy tbb``) and the ratio ours/ecos of the whole-process wall is
printed; otherwise it says it is not installed. The machine's ``uptime`` load is printed before
and after.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: what ``boostsim run`` imports before it loads a system
STARTUP_IMPORTS = "import boostsim.cli, orchestrator, boostsim.mission, boostsim.contract"


def load_average() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed_process(cmd: list[str], **kwargs) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall s, CPU s of the child and its children, result) of one subprocess."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, **kwargs)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done


def whole_process(boostsim: str, ssp: Path, repeat: int) -> tuple[list[float], list[float], list[float]]:
    """Walls, CPU times and the co-simulation's own wall (summary.json ``wall_s``: instantiate,
    initialise, loop, results file) of ``repeat`` ``boostsim run`` processes."""
    walls, cpus, cosims = [], [], []
    for _ in range(repeat):
        out = Path(tempfile.mkdtemp(prefix="bench_mission_"))
        try:
            wall, cpu, done = timed_process([boostsim, "run", str(ssp), "--no-progress", "--out", str(out)])
            if done.returncode != 0:
                raise SystemExit(f"boostsim run {ssp} failed ({done.returncode}):\n{done.stderr}")
            walls.append(wall)
            cpus.append(cpu)
            cosims.append(float(json.loads((out / "summary.json").read_text())["wall_s"]))
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return walls, cpus, cosims


def paired(boostsim: str, ssp: Path, baseline: Path, repeat: int, what: str = "run") -> None:
    """Whole-process walls and CPU times of ``what`` (``run``: ``boostsim run SSP --no-progress``; ``one-step``:
    the same with ``--stop-time 0.1``; ``validate``: ``boostsim validate SSP``), alternating this tree and the
    baseline's."""
    other = (str(baseline / ".venv" / "bin" / "boostsim"), baseline / "build" / ssp.name)
    times: dict[str, list[tuple[float, float, float]]] = {"this": [], "baseline": []}  # wall, CPU, wall - wall_s
    for _ in range(repeat):
        for label, (exe, system) in (("baseline", other), ("this", (boostsim, ssp))):
            out = Path(tempfile.mkdtemp(prefix="bench_mission_"))
            cmd = [exe, "validate", str(system)] if what == "validate" else \
                [exe, "run", str(system), "--no-progress", "--out", str(out)] + \
                (["--stop-time", "0.1"] if what == "one-step" else [])
            try:
                wall, cpu, done = timed_process(cmd)
                if done.returncode != 0:
                    raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
                cosim = 0.0 if what == "validate" else float(json.loads((out / "summary.json").read_text())["wall_s"])
                times[label].append((wall, cpu, wall - cosim))
            finally:
                shutil.rmtree(out, ignore_errors=True)
    med = {k: [statistics.median(t[i] for t in v) for i in range(3)] for k, v in times.items()}
    rest = "" if what == "validate" else \
        (f"; the rest (wall less the co-simulation's wall_s): baseline {med['baseline'][2]:.3f} s, "
         f"this {med['this'][2]:.3f} s")
    print(f"  {what}, paired with {baseline} (alternating, {repeat} each): baseline wall {med['baseline'][0]:.3f} s, "
          f"CPU {med['baseline'][1]:.3f} s; this wall {med['this'][0]:.3f} s, CPU {med['this'][1]:.3f} s; "
          f"this/baseline wall {med['this'][0] / med['baseline'][0]:.2f}, CPU {med['this'][1] / med['baseline'][1]:.2f}"
          + rest)


def one_step(boostsim: str, ssp: Path, repeat: int) -> list[tuple[float, float]]:
    """(wall, CPU) of ``repeat`` one-step ``boostsim run`` processes (``--stop-time 0.1``)."""
    timings = []
    for _ in range(repeat):
        out = Path(tempfile.mkdtemp(prefix="bench_mission_"))
        try:
            wall, cpu, done = timed_process([boostsim, "run", str(ssp), "--no-progress", "--stop-time", "0.1",
                                             "--out", str(out)])
            if done.returncode != 0:
                raise SystemExit(f"boostsim run {ssp} --stop-time 0.1 failed ({done.returncode}):\n{done.stderr}")
            timings.append((wall, cpu))
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return timings


def startup(repeat: int) -> tuple[float, float]:
    """Median wall and CPU of importing what ``boostsim run`` needs, less a bare interpreter."""
    bare = [timed_process([sys.executable, "-c", "pass"])[:2] for _ in range(repeat)]
    full = [timed_process([sys.executable, "-c", STARTUP_IMPORTS], cwd=tempfile.gettempdir())[:2]
            for _ in range(repeat)]
    return (statistics.median(f[0] for f in full) - statistics.median(b[0] for b in bare),
            statistics.median(f[1] for f in full) - statistics.median(b[1] for b in bare))


class StepClock:
    """Observer: wall time of every macro step and the guidance's re-plan counters after it."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self.marks: list[tuple[float, float]] = []
        self.finished = 0.0
        self.index: dict[str, int] = {}

    def start(self, signals, n_steps, t0, t_end) -> None:
        self.index = {s.name: s.index for s in signals}
        self.stamps = [time.perf_counter()]

    def observe(self, t: float, values: np.ndarray) -> None:
        self.stamps.append(time.perf_counter())
        self.marks.append(tuple(float(values[self.index[n]]) if n in self.index else 0.0
                                for n in ("Guidance.replans", "Guidance.phase")))

    def finish(self, status: str) -> None:
        self.finished = time.perf_counter()

    def replans(self) -> tuple[int, float, float]:
        """(re-plan steps, their wall time above the median step, median step) of the loop."""
        steps = np.diff(self.stamps[1:])  # stamps[1] is the initial state, then one per step
        marks = self.marks  # marks[k]: after step k (marks[0]: the initial state)
        changed = [k for k in range(len(steps)) if marks[k + 1] != marks[k]]
        median = float(np.median(steps)) if steps.size else 0.0
        return len(changed), float(sum(steps[k] - median for k in changed)), median


def breakdown(ssp: Path, repeat: int) -> dict[str, float]:
    import orchestrator

    rows = []
    for _ in range(repeat):
        out = Path(tempfile.mkdtemp(prefix="bench_mission_"))
        try:
            t0 = time.perf_counter()
            system = orchestrator.load(ssp)
            t_load = time.perf_counter() - t0
            clock = StepClock()
            t1 = time.perf_counter()
            r = orchestrator.run(system, out_dir=out, progress=False, observers=[clock])
            t_run = time.perf_counter() - t1
            system.close()
            t2 = time.perf_counter()
            from boostsim import mission
            (out / "summary.json").write_text(json.dumps(mission.summarize(r, None, {}), indent=2))
            t_summary = time.perf_counter() - t2
            if not r.ok:
                raise SystemExit(f"{ssp}: {r.status}")
            n_replans, t_replans, median_step = clock.replans()
            by_component = getattr(r, "loop_fmu_by_component", None) or {}
            writing = (clock.finished - clock.stamps[-1]) + t_summary  # results file at the end + summary
            rows.append({"load": t_load, "init": r.wall_s - r.loop_wall_s, "loop": r.loop_wall_s,
                         "loop FMU calls": r.loop_fmu_s, "orchestrator": r.loop_wall_s - r.loop_fmu_s,
                         **{f"  {k}": v for k, v in by_component.items()},
                         "re-plans": t_replans, "replan count": n_replans, "median step": median_step,
                         "writing": writing, "steps": r.steps, "run total": t_run})
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return {k: statistics.median(row[k] for row in rows) for k in rows[0]}


def ecos_process(ssp: Path, repeat: int) -> Optional[list[float]]:
    """Whole-process walls of ecospy's cosim runner on the same .ssp, or None if not installed."""
    import importlib.util

    if importlib.util.find_spec("ecospy") is None:  # not imported here: it loads libecosc.so at import
        return None
    # as tests/interop/test_third_party.py drives it: libtbb preloaded, 0.1 s steps until Guidance.cutoff
    script = ("import ctypes, sys\nfrom pathlib import Path\n"
              "tbb = Path(sys.prefix) / 'lib' / 'libtbb.so.12'\n"
              "tbb.is_file() and ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)\n"
              "import ecospy\necospy.EcosLib.set_log_level('warn')\n"
              "sim = ecospy.EcosSimulation(step_size=0.1, ssp_path=sys.argv[1])\n"
              "assert sim.init()\n"
              "for _ in range(4000):\n"
              "    sim.step()\n"
              "    if sim.get_bool('Guidance::cutoff'):\n"
              "        break\n"
              "sim.terminate()\n")
    walls = []
    for _ in range(repeat):
        wall, _, done = timed_process([sys.executable, "-c", script, str(ssp)])
        if done.returncode != 0:
            print(f"ecos failed on {ssp}: {done.stderr.strip().splitlines()[-1:]}")
            return None
        walls.append(wall)
    return walls


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ssp", nargs="*", type=Path)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--boostsim", default=str(Path(sys.executable).with_name("boostsim")),
                   help="the boostsim executable to time (default: next to this python)")
    p.add_argument("--ecos", action="store_true", help="also time ecospy's runner on the same .ssp")
    p.add_argument("--baseline", type=Path, metavar="TREE",
                   help="another checkout (.venv/bin/boostsim, build/): whole-process runs, one-step runs and "
                        "validations alternating with it")
    args = p.parse_args(argv)
    systems = args.ssp or [ROOT / "build" / "BoostAscent.ssp", ROOT / "build" / "BoostAscent-CGuidance.ssp"]
    for ssp in systems:
        if not ssp.exists():
            print(f"error: {ssp} not found (run `boostsim build` first)", file=sys.stderr)
            return 2
        if args.baseline is not None:
            for needed in (args.baseline / ".venv" / "bin" / "boostsim", args.baseline / "build" / ssp.name):
                if not needed.exists():
                    print(f"error: --baseline {args.baseline}: {needed} not found (a checkout with its own .venv "
                          "and `boostsim build` done)", file=sys.stderr)
                    return 2
    print(f"load average before: {load_average()} ({os.cpu_count()} CPUs); python {sys.version.split()[0]}; "
          f"{args.repeat} repeats, medians; PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', 'unset')}")
    su_wall, su_cpu = startup(args.repeat)
    print(f"start-up (import of what `boostsim run` needs, less a bare interpreter): wall {su_wall:.3f} s, "
          f"CPU {su_cpu:.3f} s")
    for ssp in systems:
        checks = [timed_process([args.boostsim, "validate", str(ssp)]) for _ in range(args.repeat)]
        if any(c[2].returncode != 0 for c in checks):
            raise SystemExit(f"boostsim validate {ssp} failed:\n{checks[0][2].stdout}{checks[0][2].stderr}")
        print(f"\n{ssp.name}: whole process `boostsim validate {ssp.name}`: wall median "
              f"{statistics.median(c[0] for c in checks):.3f} s, CPU median {statistics.median(c[1] for c in checks):.3f} s")
        walls, cpus, cosims = whole_process(args.boostsim, ssp, args.repeat)
        print(f"{ssp.name}: whole process `boostsim run {ssp.name} --no-progress`: wall median "
              f"{statistics.median(walls):.3f} s (min {min(walls):.3f}, max {max(walls):.3f}), "
              f"CPU median {statistics.median(cpus):.3f} s")
        if args.baseline is not None:
            for what in ("run", "one-step", "validate"):
                paired(args.boostsim, ssp, args.baseline, args.repeat, what)
        first = one_step(args.boostsim, ssp, args.repeat)
        print(f"{ssp.name}: whole process of a one-step run (`--stop-time 0.1`: start-up to the first step, "
              f"the step, summary): wall median {statistics.median(f[0] for f in first):.3f} s, CPU median "
              f"{statistics.median(f[1] for f in first):.3f} s")
        rest = statistics.median(w - c for w, c in zip(walls, cosims))
        print(f"  of it: the co-simulation (summary wall_s: instantiate, initialise, loop, results file) "
              f"{statistics.median(cosims):.3f} s; the rest (start-up, checks, loading, the child process, "
              f"summary, table) {rest:.3f} s")
        parts = breakdown(ssp, args.repeat)
        print(f"  in-process breakdown (wall, medians of {args.repeat}); start-up to the first step "
              f"{su_wall + parts['load'] + parts['init']:.3f} s (start-up + load + init):")
        for key, value in parts.items():
            if key in ("replan count", "steps"):
                print(f"    {key:24s} {value:.0f}")
            elif key == "median step":
                print(f"    {key:24s} {1e3 * value:.3f} ms")
            else:
                print(f"    {key:24s} {value:.3f} s")
        if args.ecos:
            ecos = ecos_process(ssp, args.repeat)
            if ecos is None:
                print("  ecos: ecospy is not installed (pip install ecospy tbb) or failed: not measured")
            else:
                print(f"  ecos (ecospy) whole process: wall median {statistics.median(ecos):.3f} s; "
                      f"ours/ecos = {statistics.median(walls) / statistics.median(ecos):.2f}")
    print(f"\nload average after: {load_average()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
