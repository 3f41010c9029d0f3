"""Running one system in the three engines the interop tests compare, each in its own process.

* :func:`boostsim_run`: ``boostsim run SYSTEM --out DIR`` exactly as a user types it; returns the exit
  code, the output, ``results.csv`` as columns and ``summary.json``.
* :func:`fmpy_simulate`: ``fmpy.simulate_fmu`` of one FMU with step = output interval = ``h``.
* :func:`libcosim_run`: libcosimpy's ``CosimExecution.from_ssp_file`` stepped ``steps`` times, every
  Real/Integer/Boolean output of every component read after each step (the last-value observer).

The worker code runs with ``python -m interop.engines JOB SPEC.json`` from ``tests/`` so that a crash
(libcosim ends the process on some errors) fails one test, not the session.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BOOSTSIM = Path(sys.executable).with_name("boostsim")


@dataclass
class CliRun:
    returncode: int
    stdout: str
    stderr: str
    columns: dict[str, np.ndarray]
    summary: Optional[dict]


def read_results(path: Path) -> dict[str, np.ndarray]:
    """``results.csv`` as ``{"time": ..., "Component.variable": ...}`` (units stripped from the header)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array([[float(x) for x in r] for r in rows[1:]]).reshape(len(rows) - 1, len(names))
    return {n: data[:, j] for j, n in enumerate(names)}


def boostsim_run(system: Path, out: Path, *args: str, timeout: float = 120) -> CliRun:
    """``boostsim run SYSTEM --out OUT --no-progress ARGS...`` in a subprocess."""
    proc = subprocess.run([str(BOOSTSIM), "run", str(system), "--out", str(out), "--no-progress", *args],
                          capture_output=True, text=True, timeout=timeout)
    csv_path, summary_path = out / "results.csv", out / "summary.json"
    return CliRun(proc.returncode, proc.stdout, proc.stderr,
                  read_results(csv_path) if csv_path.is_file() else {},
                  json.loads(summary_path.read_text()) if summary_path.is_file() else None)


def boostsim_validate(system: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BOOSTSIM), "validate", str(system), *args], capture_output=True, text=True,
                          timeout=120)


def _worker(job: str, timeout: float = 120, **kwargs: Any) -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory(prefix=f"interop-{job}-") as tmp:
        spec, out = Path(tmp) / "spec.json", Path(tmp) / "result.npz"
        spec.write_text(json.dumps({"out": str(out), **kwargs}))
        proc = subprocess.run([sys.executable, "-m", "interop.engines", job, str(spec)], capture_output=True,
                              text=True, timeout=timeout, cwd=HERE.parent)
        assert proc.returncode == 0, f"{job} worker: exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
        with np.load(out) as data:
            return {k: data[k] for k in data.files}


def fmpy_simulate(fmu: Path, step: float, stop: float, start: float = 0.0) -> dict[str, np.ndarray]:
    """``fmpy.simulate_fmu`` (co-simulation) with communication step = output interval = ``step``."""
    return _worker("fmpy", fmu=str(fmu), step=step, stop=stop, start=start)


def libcosim_run(source: Path, steps: int) -> dict[str, np.ndarray]:
    """libcosim stepping ``source`` (.ssp or folder): ``time_ns`` and ``Component.variable`` after each step."""
    return _worker("libcosim", source=str(source), steps=steps)


def _job_fmpy(spec: dict) -> dict[str, np.ndarray]:
    from fmpy import simulate_fmu

    result = simulate_fmu(spec["fmu"], fmi_type="CoSimulation", start_time=spec["start"], stop_time=spec["stop"],
                          step_size=spec["step"], output_interval=spec["step"])
    return {name: np.asarray(result[name]) for name in result.dtype.names}


def _job_libcosim(spec: dict) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp_path=spec["source"])
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)
    getters = {CosimVariableType.REAL.value: observer.last_real_values,
               CosimVariableType.INTEGER.value: observer.last_integer_values,
               CosimVariableType.BOOLEAN.value: observer.last_boolean_values}
    outputs = []  # (name, slave index, reference, getter)
    for s in execution.slave_infos():
        for v in execution.slave_variables(s.index):
            if v.causality == CosimVariableCausality.OUTPUT.value and v.type in getters:
                outputs.append((f"{s.name.decode()}.{v.name.decode()}", s.index, v.reference, getters[v.type]))
    times, rows = [], []
    for _ in range(spec["steps"]):
        assert execution.step(), "libcosim step failed"
        times.append(execution.status().current_time)
        rows.append([float(get(slave_index=i, variable_references=[ref])[0]) for _, i, ref, get in outputs])
    data = np.array(rows).reshape(len(rows), len(outputs))
    result = {"time_ns": np.array(times, dtype=np.int64)}
    result.update({name: data[:, j] for j, (name, *_) in enumerate(outputs)})
    return result


def _main(argv: list[str]) -> int:
    job, spec_path = argv
    spec = json.loads(Path(spec_path).read_text())
    result = {"fmpy": _job_fmpy, "libcosim": _job_libcosim}[job](spec)
    np.savez(spec["out"], **result)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
