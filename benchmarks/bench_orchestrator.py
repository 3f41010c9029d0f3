"""Orchestrator overhead benchmark: two 20-in/20-out pythonfmu FMUs in a loop, 5000 steps.

    .venv/bin/python benchmarks/bench_orchestrator.py [--steps 5000] [--algorithm jacobi]

Prints wall time, time inside FMU calls and the fraction spent in the orchestrator.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

FIXTURES = Path(__file__).resolve().parents[1] / "tests" / "engine" / "fixtures"
N = 20


def build(directory: Path) -> Path:
    from pythonfmu import FmuBuilder

    FmuBuilder.build_FMU(FIXTURES / "Wide.py", dest=directory)
    comps = ""
    for name in ("A", "B"):
        comps += f'<ssd:Component name="{name}" source="Wide.fmu"/>'
    conns = "".join(
        f'<ssd:Connection startElement="{a}" startConnector="y{i}" endElement="{b}" endConnector="u{i}"/>'
        for a, b in (("A", "B"), ("B", "A")) for i in range(N))
    ssd = directory / "wide.ssd"
    ssd.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="Wide"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="Wide"><ssd:Elements>{comps}</ssd:Elements><ssd:Connections>{conns}</ssd:Connections></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
""")
    return ssd


def main() -> None:
    import orchestrator

    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=5000)
    p.add_argument("--algorithm", default="gauss-seidel")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        ssd = build(Path(d))
        r = orchestrator.run(ssd, step=1.0 / args.steps, stop_time=1.0, algorithm=args.algorithm,
                             out_dir=Path(d) / "out", progress=False)
        size = r.output_path.stat().st_size
    assert r.ok, r.status
    print(f"{r.steps} steps, {len(r.signals)} signals, {args.algorithm}: wall {r.wall_s:.3f} s, "
          f"inside FMUs {r.fmu_time_s:.3f} s, overhead {100 * r.overhead_fraction:.1f} %")
    print(f"stepping loop: wall {r.loop_wall_s:.3f} s, inside FMUs {r.loop_fmu_s:.3f} s, "
          f"overhead {100 * r.loop_overhead_fraction:.1f} % "
          f"({1e6 * (r.loop_wall_s - r.loop_fmu_s) / r.steps:.1f} us/step outside FMUs); CSV {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
