"""What an ordinary Guidance.fmu step costs, and where (docs/performance.md "Guidance FMU step").

    python benchmarks/bench_guidance_step.py [SSP ...] [--repeat 5] [--tree CHECKOUT]

* **adapter**: a ``Guidance`` instance of the checkout's ``fmus`` package (``--tree``: another
  checkout's, default this one), one call each of ``set_real`` (the 9 navigation inputs),
  ``get_real`` / ``get_integer`` / ``get_boolean`` (all outputs of the type): CPU us per call;
* **law**: one ``control.profile_command`` at a mid-ascent state: CPU us per call;
* **loop**: for each SSP (default build/BoostAscent.ssp), ``orchestrator.run`` in this process,
  ``--repeat`` times (the SSPs alternating): the run's CPU time and the time inside Guidance's FMU calls less the re-plans
  (steps whose ``replans`` count or phase changed, less the median step, as bench_mission.py
  counts them), per step. The SSP carries its own FMUs, so another tree's ``build/`` compares
  before and after with this checkout's orchestrator.

Medians; the machine's ``uptime`` load is printed before and after.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def per_call_us(function, calls: int, repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        c0 = time.process_time()
        for _ in range(calls):
            function()
        samples.append((time.process_time() - c0) / calls * 1e6)
    return statistics.median(samples)


def adapter_and_law(repeat: int) -> None:
    from pythonfmu import Boolean, Integer, Real

    from fmus.guidance import control
    from fmus.guidance.flight_model import OnboardModel
    from fmus.guidance.guidance_fmu import Guidance
    from fmus.vehicle.dynamics import VehicleParams

    g = Guidance(instance_name="bench", resources=None)
    by = lambda causality, kind: [vr for vr, v in g.vars.items() if v.causality.name == causality and isinstance(v, kind)]
    inputs = by("input", Real)
    values = [10_000.0, 1_500.0, 0.5, 1_200.0, 0.6, 300_000.0, 20_000.0, 700.0, 15.0]
    print("adapter (Guidance instance, CPU us per call, median):")
    print(f"  set_real, {len(inputs)} inputs".ljust(30) + f"{per_call_us(lambda: g.set_real(inputs, values), 20_000, repeat):7.2f}")
    for name, kind in (("get_real", Real), ("get_integer", Integer), ("get_boolean", Boolean)):
        outs = by("output", kind)
        call = getattr(g, name)
        print(f"  {name}, {len(outs)} outputs".ljust(30) + f"{per_call_us(lambda: call(outs), 20_000, repeat):7.2f}")
    model = OnboardModel.from_vehicle(VehicleParams())
    state = (model, 1_000.0, 10_000.0, 10.0, 1e-3, 0.8 * model.m0, model.thrust)
    print(f"law: control.profile_command, CPU us per call {per_call_us(lambda: control.profile_command(*state), 5_000, repeat):7.2f}")


def loop(ssps: list[Path], repeat: int) -> None:
    """The SSPs' runs alternate (repeat by repeat), so that the machine's load changes hit them alike."""
    import orchestrator

    sys.path.insert(0, str(HERE))
    from bench_mission import StepClock

    rows: dict[Path, list[tuple[float, float, int]]] = {ssp: [] for ssp in ssps}
    for _ in range(repeat):
        for ssp in ssps:
            system = orchestrator.load(ssp)
            out = Path(tempfile.mkdtemp(prefix="bench_guidance_step_"))
            try:
                clock = StepClock()
                c0 = time.process_time()
                r = orchestrator.run(system, out_dir=out, progress=False, observers=[clock])
                cpu = time.process_time() - c0
            finally:
                system.close()
                shutil.rmtree(out, ignore_errors=True)
            if not r.ok:
                raise SystemExit(f"{ssp}: {r.status}")
            _, t_replans, _ = clock.replans()
            guidance = r.loop_fmu_by_component["Guidance"]
            rows[ssp].append((cpu, (guidance - t_replans) / r.steps * 1e6, r.steps))
    for ssp, got in rows.items():
        print(f"{ssp}: run CPU median {statistics.median(x[0] for x in got):.3f} s; Guidance FMU calls outside the "
              f"re-plans {statistics.median(x[1] for x in got):.1f} us per step (wall, median); {got[0][2]} steps")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("ssp", nargs="*", type=Path, default=[Path("build/BoostAscent.ssp")])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--tree", type=Path, help="time the fmus package of this checkout (adapter, law)")
    args = parser.parse_args(argv)
    print("load average before:", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    if args.tree is not None:
        sys.path.insert(0, str(args.tree.resolve()))
        for name in [m for m in sys.modules if m == "fmus" or m.startswith("fmus.")]:
            del sys.modules[name]
    import fmus

    print(f"fmus package: {Path(fmus.__file__).parent}")
    adapter_and_law(args.repeat)
    loop(args.ssp, args.repeat)
    print("load average after:", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
