"""Median wall time per communication step of a co-simulation FMU, via fmpy's FMU2Slave.

Usage::

    python benchmarks/bench_fmu_step.py PATH.fmu --steps 1000 --step 0.1 --repeat 5 \
        [--set NAME=VALUE ...] [--get NAME ...]

Each repeat instantiates the FMU, initialises it (start values + ``--set``), then times
``steps`` calls of ``fmi2DoStep`` (plus ``fmi2GetReal`` of the ``--get`` variables, default: all
outputs, as a master would). Prints the per-repeat wall and CPU (process) time per step and the
medians; on a shared machine the CPU time is the one other processes disturb least.

``--raw``: also the two calls apart, as :mod:`orchestrator.execution` makes them (the functions fmpy
loaded from the binary, called through ctypes with prebuilt arrays, without fmpy's Python wrappers):
the CPU time per ``fmi2DoStep`` and per ``fmi2GetReal`` of the outputs read.
"""
from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import statistics
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def _prepared(path: str, sets: dict[str, float], gets: list[str]):
    """The model description, its variables by name, the value references read each step and the
    extracted folder (names checked)."""
    md = read_model_description(path)
    variables = {v.name: v for v in md.modelVariables}
    unknown = [n for n in list(sets) + gets if n not in variables]
    if unknown:
        raise SystemExit(f"unknown variables: {unknown}")
    get_vrs = [variables[n].valueReference for n in gets] or [
        v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    return md, variables, get_vrs, extract(path)


def _initialised(md, variables, unzipped: str, name: str, sets: dict[str, float]) -> FMU2Slave:
    """A fresh instance, initialised with its start values and ``sets``."""
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, instanceName=name,
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    for var, value in sets.items():
        slave.setReal([variables[var].valueReference], [value])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


def bench(path: str, steps: int, step: float, repeat: int, sets: dict[str, float],
          gets: list[str]) -> list[tuple[float, float]]:
    """(wall, CPU) seconds per communication step for each repeat."""
    md, variables, get_vrs, unzipped = _prepared(path, sets, gets)
    timings = []
    try:
        for r in range(repeat):
            slave = _initialised(md, variables, unzipped, f"bench{r}", sets)
            t = 0.0
            start, cpu = time.perf_counter(), time.process_time()
            for k in range(steps):
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                slave.getReal(get_vrs)
                t = (k + 1) * step
            timings.append(((time.perf_counter() - start) / steps, (time.process_time() - cpu) / steps))
            slave.terminate()
            slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return timings


def bench_raw(path: str, steps: int, step: float, repeat: int, sets: dict[str, float],
              gets: list[str]) -> tuple[float, float]:
    """Median CPU seconds of one raw ``fmi2DoStep`` and of one raw ``fmi2GetReal`` (see ``--raw``)."""
    md, variables, vrs, unzipped = _prepared(path, sets, gets)
    do_steps, gets_ = [], []
    try:
        for r in range(repeat):
            slave = _initialised(md, variables, unzipped, f"raw{r}", sets)
            do_step, get_real, c = slave._functions["fmi2DoStep"], slave._functions["fmi2GetReal"], slave.component
            vr, values = (ctypes.c_uint * len(vrs))(*vrs), (ctypes.c_double * len(vrs))()
            t, t_step, t_get = 0.0, 0.0, 0.0
            for k in range(steps):
                c0 = time.process_time()
                do_step(c, t, step, 1)
                c1 = time.process_time()
                get_real(c, vr, len(vrs), values)
                t_step, t_get = t_step + c1 - c0, t_get + time.process_time() - c1
                t = (k + 1) * step
            do_steps.append(t_step / steps)
            gets_.append(t_get / steps)
            slave.terminate()
            slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return statistics.median(do_steps), statistics.median(gets_)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("fmu")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--step", type=float, default=0.1)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--get", action="append", default=[], metavar="NAME")
    parser.add_argument("--raw", action="store_true", help="also time raw fmi2DoStep and fmi2GetReal apart")
    args = parser.parse_args(argv)
    sets = {}
    for item in args.set:
        name, _, value = item.partition("=")
        try:
            sets[name] = float(value)
        except ValueError:
            parser.error(f"--set {item}: expected NAME=VALUE with a number")
    timings = bench(args.fmu, args.steps, args.step, args.repeat, sets, args.get)
    for r, (wall, cpu) in enumerate(timings):
        print(f"repeat {r}: {wall * 1e6:.1f} us/step wall, {cpu * 1e6:.1f} us/step CPU")
    print(f"median: {statistics.median(t[0] for t in timings) * 1e6:.1f} us/step wall, "
          f"{statistics.median(t[1] for t in timings) * 1e6:.1f} us/step CPU "
          f"({args.steps} steps of {args.step} s, {args.repeat} repeats, {args.fmu}; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    if args.raw:
        step_cpu, get_cpu = bench_raw(args.fmu, args.steps, args.step, args.repeat, sets, args.get)
        print(f"raw (ctypes, as the orchestrator calls them), CPU median: fmi2DoStep {step_cpu * 1e6:.1f} us, "
              f"fmi2GetReal of the outputs {get_cpu * 1e6:.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
