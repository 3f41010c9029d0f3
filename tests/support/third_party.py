"""The machinery behind tests/interop/test_third_party.py: our FMUs and BoostAscent.ssp driven by other
engines (fmpy, libcosim, ecos, the plain C host), with no tests in it.

* :class:`SystemInfo` / :func:`system_info`: the SI start values, connections and value references every
  engine needs, read from the .ssp as the orchestrator resolves it; :class:`Mission`: a trajectory and
  its cutoff state, compared within :data:`MISSION_TOLERANCE`.
* The worker library: :func:`run_worker` runs one of :data:`JOBS` (fmpy's FMU and SSP runners, libcosim,
  ecos, a reference Jacobi master) in a fresh Python process, as a third-party tool would.
* The C host's command line (:func:`chost_arguments`, :func:`connections_text`) and the hidden-Python
  sandbox (:func:`hidden_python_command`).

As a script, for a build folder (value references change when the FMUs gain variables, so the C-host
inputs are derived from the .ssd and the modelDescriptions, not committed)::

    python tests/support/third_party.py connections BUILD > mission_connections.txt  # host.c --connections
    python tests/support/third_party.py chost-command BUILD   # the full host command line of the mission
    python tests/support/third_party.py sensitivity BUILD     # cutoff state of jacobi runs with m0 +-k ulp
    python tests/support/third_party.py floors BUILD          # glibc/libstdc++ versions every binary needs
"""
from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence
from xml.etree import ElementTree as ET

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parents[1]
ROOT = TESTS.parent
STEP = 0.1
#: steps of the C host flights (no stop conditions): 290 s, past the nominal cutoff near 273 s
HOST_STEPS = 2900
STATE = ("h", "V_i", "gamma_i", "m")  # the cutoff state compared between engines (Vehicle outputs)
TYPE_CODE = {"Real": "r", "Integer": "i", "Boolean": "b"}  # host.c reference prefixes
# Cutoff-state agreement expected between masters that are not bit-identical. Two effects set it:
# (1) the mission's own sensitivity: perturbing Vehicle.m0 by 1-3 ulp in orchestrator jacobi runs
#     (``python tests/support/third_party.py sensitivity BUILD``) moved the cutoff state by up to 214 m,
#     11 m/s and 0.86 mrad with the earlier default optimiser (L-BFGS-B) and by < 1e-9 with the
#     current one (SIGNUM + step halvings);
# (2) the one-step latency of a Jacobi-like master (libcosim) against Gauss-Seidel: the cutoff comes
#     up to one step later, i.e. at up to one more step of the cutoff acceleration (~175 m/s^2,
#     17.5 m/s per 0.1 s step) above V_f; measured jacobi - gauss-seidel at the first cutoff sample:
#     dt = +0.1 s, dh = +2.2 m, dV_i = +28.8 m/s, dgamma_i = -5.7e-4 rad, dm = -247 kg.
# Bounds: V_i two steps of the cutoff acceleration (35 m/s) plus margin, the others about twice the
# spread of (1) plus (2); numbers in docs/third-party.md.
MISSION_TOLERANCE = {"t": 0.5, "h": 500.0, "V_i": 40.0, "gamma_i": 2e-3, "m": 800.0}


# -- the system as the orchestrator sees it -----------------------------------------------------
@dataclass
class SystemInfo:
    """What every engine needs: SI start values, connections and value references."""

    values: list[tuple[str, str, Any]]  # (component, variable, SI value) in the orchestrator's order
    connections: list[tuple[str, str, str, str]]  # (start component, connector, end component, connector)
    variables: dict[str, dict[str, Any]]  # component -> variable name -> fmpy ModelVariable

    def ref(self, component: str, name: str) -> str:
        """host.c reference ``Component.<r|i|b><valueReference>``."""
        v = self.variables[component][name]
        return f"{component}.{TYPE_CODE[v.type]}{v.valueReference}"


def system_info(ssp: Path) -> SystemInfo:
    import orchestrator
    from orchestrator.overrides import start_values

    system = orchestrator.load(ssp)
    try:
        return SystemInfo(values=start_values(system),
                          connections=[(c.start_element, c.start_connector, c.end_element, c.end_connector)
                                       for c in system.connections],
                          variables={name: dict(index) for name, index in system.var_index.items()})
    finally:
        system.close()


@dataclass
class Mission:
    """A trajectory: communication points and the Vehicle state + Guidance.cutoff at each of them."""

    engine: str
    time: np.ndarray
    state: dict[str, np.ndarray]  # STATE names -> values
    cutoff: np.ndarray  # bool

    def at_cutoff(self) -> dict[str, float]:
        """``t`` and the state at the first sample with Guidance.cutoff true."""
        assert self.cutoff.any(), f"{self.engine}: no cutoff within {self.time[-1]:.1f} s"
        i = int(np.argmax(self.cutoff))
        return {"step": i, "t": float(self.time[i]), **{k: float(self.state[k][i]) for k in STATE}}


def orchestrator_mission(ssp: Path, algorithm: str) -> Mission:
    import orchestrator

    result = orchestrator.run(ssp, step=STEP, algorithm=algorithm)
    assert result.ok and result.stop_reason.startswith("stop condition Guidance.cutoff"), \
        (result.status, result.stop_reason)
    return Mission(f"orchestrator {algorithm}", result.time,
                   {k: result.signals[f"Vehicle.{k}"] for k in STATE}, result.signals["Guidance.cutoff"] > 0.5)


def differences(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: a[k] - b[k] for k in ("t",) + STATE}


def assert_same_mission(got: dict[str, float], want: dict[str, float], what: str) -> None:
    d = differences(got, want)
    bad = {k: v for k, v in d.items() if not abs(v) <= MISSION_TOLERANCE[k]}
    assert not bad, (f"{what}: cutoff state differs by {bad} (tolerance {MISSION_TOLERANCE}); first check the "
                     f"mission's own sensitivity: python tests/support/third_party.py sensitivity BUILD")


# -- third-party engines run in fresh processes -----------------------------------------------------
# fmpy's logging proxy (fmpy/logging: ONE process-global logger slot) is re-pointed by every
# orchestrator.run() at that run's ctypes callback, which is freed after the run: an FMU that later
# logs through fmpy's default callbacks (simulate_fmu, simulate_ssp, FMU2Slave.instantiate()) in the
# same process then jumps into freed memory (segfault). So each third-party engine runs in a process
# of its own here -- as a third-party tool would -- through ``worker`` below.
def _no_core_dump() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def run_worker(job: str, tmp: Path, timeout: float = 300, check: bool = True, **kwargs: Any):
    """Run ``JOBS[job](**kwargs)`` in a fresh Python process; its arrays (or the process if not check)."""
    work = Path(tempfile.mkdtemp(prefix=f"{job}-", dir=tmp))
    spec, out = work / "job.json", work / "result.npz"
    spec.write_text(json.dumps({"job": job, "out": str(out), "kwargs": kwargs}))
    code = (f"import sys; sys.path[:0] = {[str(TESTS), str(ROOT)]!r}; import support.third_party as t; "
            "t.worker(sys.argv[1])")
    proc = subprocess.run([sys.executable, "-c", code, str(spec)], capture_output=True, text=True, timeout=timeout,
                          cwd=work, preexec_fn=_no_core_dump)  # libcosim crashes on purpose in two tests
    if not check:
        return proc
    assert proc.returncode == 0, f"{job}: exit {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    with np.load(out) as data:
        return {k: data[k] for k in data.files}


def worker(spec_path: str) -> None:
    # the FMUs must run their embedded copy of the fmus package, not this checkout's
    assert "fmus" not in sys.modules and "orchestrator" not in sys.modules, "worker imported project code"
    spec = json.loads(Path(spec_path).read_text())
    result = JOBS[spec["job"]](**spec["kwargs"])
    np.savez(spec["out"], **{k: np.asarray(v) for k, v in result.items()})


def _columns(structured: np.ndarray) -> dict[str, np.ndarray]:
    return {name: structured[name] for name in structured.dtype.names}


def _job_fmpy_fmu(fmu: str, stop_time: float, start_values: dict, output: list) -> dict:
    from fmpy import simulate_fmu

    return _columns(simulate_fmu(fmu, stop_time=stop_time, step_size=STEP, output_interval=STEP,
                                 start_values=start_values, output=output))


def _job_fmpy_ssp(ssp: str, stop_time: float, parameters: Optional[list] = None) -> dict:
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    parameter_set = None if parameters is None else ParameterSet(
        name="boostsim-si", parameters=[Parameter(name=n, value=v, unit=u) for n, v, u in parameters])
    return _columns(simulate_ssp(ssp, stop_time=stop_time, step_size=STEP, parameter_set=parameter_set))


# -- fmpy: each FMU under fmpy's own master ------------------------------------------------------
def read_fmpy_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(header):
        column = [r[j] for r in data]
        out[name] = np.array([v == "True" for v in column]) if column[0] in ("True", "False") else \
            np.array([float(v) for v in column])
    return out


# -- fmpy: the system under fmpy's SSP runner ----------------------------------------------------
def fmpy_parameters(info: SystemInfo, extra: Sequence[tuple[str, str, Optional[str]]] = ()) -> list:
    """Our SI start values for simulate_ssp's one ``parameter_set=`` ("Component.variable" names)."""
    return [[f"{c}.{v}", host_value(x), None] for c, v, x in info.values] + [list(e) for e in extra]


def with_ssv_value(ssp: Path, dest: Path, ssv: str, parameter: str, value: str) -> Path:
    """A copy of the .ssp in which one parameter of one .ssv has another value."""
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w") as out:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == ssv:
                root = ET.fromstring(data)
                for p in root.iterfind("ssv:Parameters/ssv:Parameter", ns):
                    if p.get("name") == parameter:
                        p.find("ssv:Real", ns).set("value", value)
                data = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
            out.writestr(item, data)
    return dest


# -- the plain C host ------------------------------------------------------------------------------
def connections_text(info: SystemInfo) -> str:
    lines = ["# BoostAscent's connections (ssp/BoostAscent.ssd) for tests/support/hosts/host.c: SRC DST as",
             "# NAME.<r|i|b><valueReference>, instances named --fmu Vehicle ... --fmu Guidance ...",
             "# (python tests/support/third_party.py connections BUILD_DIR)"]
    for a, ac, b, bc in info.connections:
        lines.append(f"{info.ref(a, ac)} {info.ref(b, bc)}  # {a}.{ac} -> {b}.{bc}")
    return "\n".join(lines) + "\n"


def host_value(value: Any) -> str:
    """A start value as host.c parses it (strtod): repr round-trips doubles exactly."""
    return str(int(value)) if isinstance(value, (bool, int, np.integer)) else repr(float(value))


def chost_arguments(info: SystemInfo, vehicle_dir: Path, guidance_dir: Path, connections: Path,
                    steps: int, gets: Sequence[str]) -> list[str]:
    args = ["--fmu", "Guidance", str(guidance_dir), "-", "-", "--fmu", "Vehicle", str(vehicle_dir), "-", "-",
            "--connections", str(connections), "--step", repr(STEP), "--steps", str(steps)]
    for component, variable, value in info.values:  # the .ssv values in SI, as the orchestrator sets them
        args += ["--set", f"{info.ref(component, variable)}={host_value(value)}"]
    for name in gets:
        args += ["--get", info.ref(*name.split("."))]
    return args


def host_rows(stdout: str) -> np.ndarray:
    rows = []
    for line in stdout.splitlines():
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:  # header, LOG and DONE lines
            continue
    return np.array([r for r in rows if r])


def run_clean(command: Sequence[str], timeout: float = 300) -> subprocess.CompletedProcess:
    # no LD_PRELOAD, LD_LIBRARY_PATH, PYTHONPATH, PYTHONHOME; PATH only this venv's bin/ (the shim's rule
    # "python3 on PATH" finds the Python with numpy there); everything else comes from the FMU
    return subprocess.run(list(command), env=host_env(), capture_output=True, text=True, timeout=timeout)


def host_env() -> dict[str, str]:
    """Only PATH, holding this venv's bin/: the shim's rule "python3 on PATH" finds it."""
    return {"PATH": str(Path(sys.executable).parent)}


def hidden_python_command(command: Sequence[str], tmp: Path) -> list[str]:
    """``command`` under ``env -i`` in a private mount namespace (``unshare -m``) in which every Python
    of this machine is hidden: pyenv, this venv, /usr/lib/python3*, /usr/bin/python* and the system's
    libpython3*.so* are covered by empty bind mounts. Skips when unshare/mount are missing or not permitted."""
    import glob
    import shlex
    import shutil

    unshare, mount = shutil.which("unshare"), shutil.which("mount")
    if unshare is None or mount is None:
        pytest.skip("unshare/mount not available")
    probe = subprocess.run([unshare, "-m", mount, "--bind", "/", "/"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"unshare -m with bind mounts not permitted here: {probe.stderr.strip()}")
    empty_dir, empty_file = tmp / "empty-dir", tmp / "empty-file"
    empty_dir.mkdir(exist_ok=True)
    empty_file.write_bytes(b"")
    dirs = [os.environ.get("PYENV_ROOT", "/root/.pyenv"), sys.prefix, *glob.glob("/usr/lib/python3*"),
            *glob.glob("/usr/local/lib/python3*")]
    files = [*glob.glob("/usr/bin/python*"), *glob.glob("/usr/local/bin/python*"),
             *glob.glob("/usr/lib/x86_64-linux-gnu/libpython3*"), *glob.glob("/lib/x86_64-linux-gnu/libpython3*")]
    steps = [f"{mount} --bind {empty_dir} {shlex.quote(d)}" for d in dict.fromkeys(dirs) if os.path.isdir(d)]
    steps += [f"{mount} --bind {empty_file} {shlex.quote(f)}" for f in dict.fromkeys(files)
              if os.path.isfile(f) and not os.path.islink(f)]
    script = " && ".join(steps + ["exec env -i " + " ".join(shlex.quote(c) for c in command)])
    return [unshare, "-m", "sh", "-c", script]


# -- libcosim (OSP) through libcosimpy ------------------------------------------------------------
SSP_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations"}
STEP_NS = 100_000_000  # libcosim's time is int64 nanoseconds


def with_text_edits(ssp: Path, dest: Path, edits: Sequence[tuple[str, str, str]]) -> Path:
    """A copy of the .ssp with ``(member, old, new)`` text replacements (prefixes kept as written:
    libcosim and ecos match ``ssd:``/``ssv:`` element names literally)."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w") as out:
        for item in src.infolist():
            data = src.read(item)
            for member, old, new in edits:
                if item.filename == member:
                    assert old.encode() in data, (member, old)
                    data = data.replace(old.encode(), new.encode())
            out.writestr(item, data)
    return dest


def ssv_text_of(value: float) -> str:
    """A value as ssp/generate.py writes it (repr, without a trailing .0)."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _job_libcosim(source: str, steps: int, record: list, step_ns: Optional[int] = None,
                  parameters: Sequence[str] = (), stop_at: Optional[str] = None) -> dict:
    """Step a libcosim execution of ``source`` (.ssp or SSP folder); ``record`` every step."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = (CosimExecution.from_ssp_file(ssp_path=source) if step_ns is None
                 else CosimExecution.from_ssp_file(ssp_path=source, step_size=step_ns))
    slaves = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {n: {v.name.decode(): (v.reference, v.type) for v in execution.slave_variables(i)}
            for n, i in slaves.items()}
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)

    def read(qualified: str) -> float:
        component, variable = qualified.split(".")
        ref, kind = refs[component][variable]
        getter = {CosimVariableType.REAL.value: observer.last_real_values,
                  CosimVariableType.INTEGER.value: observer.last_integer_values,
                  CosimVariableType.BOOLEAN.value: observer.last_boolean_values}[kind]
        return float(getter(slave_index=slaves[component], variable_references=[ref])[0])

    times, rows, params = [], [], []
    for k in range(steps):
        assert execution.step(), f"libcosim step {k + 1} failed: {get_last_error_message()}"
        times.append(execution.status().current_time)
        rows.append([read(name) for name in record])
        if k == 0:
            params = [read(name) for name in parameters]
        if stop_at is not None and read(stop_at):
            break
    return {"time_ns": np.array(times, dtype=np.int64), "values": np.array(rows), "parameters": np.array(params)}


def _job_jacobi(build_dir: str, values: list, connections: list, step_ns: int, steps: int,
                grid: str = "libcosim", first_exchange: bool = True) -> dict:
    """A Jacobi master (fmpy's FMU2Slave, own logger without fmpy's proxy), inputs from the previous
    communication point; initialisation as the orchestrator's: start values, enterInitializationMode,
    one exchange, exitInitializationMode.

    ``grid="libcosim"``: communication points t_k = k*step_ns/1e9 as libcosim converts its nanoseconds
    (std::chrono duration<double>) and step sizes t_{k+1} - t_k, not exactly 0.1 (libcosim's
    to_double_duration). ``grid="orchestrator"``: t_k = k*h and step size h (h = step_ns/1e9), as
    orchestrator.run and host.c. ``grid="accumulated"``: t_{k+1} = t_k + h, step size h, as ecos and
    fmpy's SSP runner. ``first_exchange=False``: as fmpy's SSP runner, every connected input is 0.0
    until after the first step (no exchange in initialisation mode nor before the first step).
    """
    from fmpy import extract as fmpy_extract
    from fmpy import read_model_description
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slaves, variables = {}, {}
    for name in ("Guidance", "Vehicle"):
        fmu = str(Path(build_dir) / f"{name}.fmu")
        md = read_model_description(fmu)
        variables[name] = {v.name: v for v in md.modelVariables}
        slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy_extract(fmu), modelIdentifier=name, instanceName=name)
        slave.instantiate(callbacks=callbacks)
        slave.setupExperiment(startTime=0.0)
        slaves[name] = slave

    def vr(component: str, variable: str) -> list[int]:
        return [variables[component][variable].valueReference]

    for component, variable, value in values:
        kind = variables[component][variable].type
        setter = {"Real": slaves[component].setReal, "Integer": slaves[component].setInteger,
                  "Boolean": slaves[component].setBoolean}[kind]
        setter(vr(component, variable), [value])

    def exchange() -> None:
        got = [slaves[a].getReal(vr(a, ac))[0] for a, ac, _, _ in connections]
        for (_, _, b, bc), value in zip(connections, got):
            slaves[b].setReal(vr(b, bc), [value])

    if not first_exchange:
        for _, _, b, bc in connections:
            slaves[b].setReal(vr(b, bc), [0.0])
    for slave in slaves.values():
        slave.enterInitializationMode()
    if first_exchange:
        exchange()
    for slave in slaves.values():
        slave.exitInitializationMode()
    rows = []
    t_accumulated = 0.0
    for k in range(steps):
        if grid == "libcosim":
            t, dt = (k * step_ns) / 1e9, ((k + 1) * step_ns) / 1e9 - (k * step_ns) / 1e9
        elif grid == "accumulated":
            t, dt = t_accumulated, step_ns / 1e9
            t_accumulated += dt
        else:
            t, dt = k * (step_ns / 1e9), step_ns / 1e9
        if first_exchange or k > 0:
            exchange()
        for slave in slaves.values():
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        cutoff = slaves["Guidance"].getBoolean(vr("Guidance", "cutoff"))[0]
        rows.append([slaves["Vehicle"].getReal(vr("Vehicle", k_))[0] for k_ in STATE] + [float(cutoff)])
        if cutoff:
            break
    for slave in slaves.values():
        slave.terminate()
        slave.freeInstance()
    return {"values": np.array(rows)}


JOBS = {"fmpy_fmu": _job_fmpy_fmu, "fmpy_ssp": _job_fmpy_ssp, "libcosim": _job_libcosim, "jacobi": _job_jacobi}


def require_libcosim() -> None:
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed: pip install -e '.[cosim]'")
    try:
        from libcosimpy._internal import libcosimc

        libcosimc()
    except OSError as exc:  # e.g. a shared library it needs is missing on this machine
        pytest.skip(f"libcosimpy's libcosimc.so does not load: {exc} (see docs/third-party.md)")


RECORD = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]


def libcosim_mission(result: dict) -> Mission:
    values = result["values"]
    return Mission("libcosim", result["time_ns"] / 1e9, {k: values[:, j] for j, k in enumerate(STATE)},
                   values[:, -1] > 0.5)


# -- ecos (ecospy) ----------------------------------------------------------------------------------
def require_ecos() -> None:
    import importlib.util

    if importlib.util.find_spec("ecospy") is None:  # not imported here: it loads libecosc.so at import
        pytest.skip("ecospy not installed: pip install -e '.[test]'")
    proc = subprocess.run([sys.executable, "-c", "import support.third_party as t; t._load_ecos()"], cwd=TESTS,
                          capture_output=True, text=True, timeout=60)
    if proc.returncode != 0:
        pytest.skip(f"ecospy's libecosc.so does not load: {proc.stderr.strip().splitlines()[-1:]}")


def _load_ecos():
    """ecospy, with the libtbb.so.12 its library needs (pip package tbb puts it in <venv>/lib, which
    is not on the loader's path: preloaded globally here)."""
    import ctypes

    tbb = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if tbb.is_file():
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
    import ecospy

    return ecospy


def _job_ecos(ssp: str, steps: int, record: list, parameter_set: Optional[str] = None,
              parameters: Sequence[str] = (), stop_at: Optional[str] = None) -> dict:
    """Step an ecos simulation of the .ssp (step from the caller: ecos reads none from the file)."""
    ecospy = _load_ecos()
    ecospy.EcosLib.set_log_level("warn")
    sim = ecospy.EcosSimulation(step_size=STEP, ssp_path=ssp)

    def read(qualified: str) -> float:
        identifier = qualified.replace(".", "::")
        try:
            return float(sim.get_real(identifier))
        except Exception:  # not a Real: Boolean/Integer
            try:
                return float(sim.get_bool(identifier))
            except Exception:
                return float(sim.get_integer(identifier))

    assert sim.init(parameter_set=parameter_set)
    params = [read(name) for name in parameters]
    times, rows = [], []
    for _ in range(steps):
        times.append(sim.step())
        rows.append([read(name) for name in record])
        if stop_at is not None and read(stop_at):
            break
    sim.terminate()
    return {"time": np.array(times), "values": np.array(rows), "parameters": np.array(params)}


JOBS["ecos"] = _job_ecos


def binary_floors(build: Path) -> list[str]:
    """For every shared library shipped in the build's FMUs: the newest GLIBC_/GLIBCXX_/CXXABI_ symbol
    version it needs (``objdump -T``), i.e. the oldest glibc/libstdc++ it loads with."""
    import re
    import shutil

    objdump = shutil.which("objdump")
    if objdump is None:
        return ["objdump not found (binutils)"]
    out = []
    for fmu in sorted(build.glob("*.fmu")) + sorted(build.glob("standalone/*.fmu")):
        with zipfile.ZipFile(fmu) as zf, tempfile.TemporaryDirectory() as tmp:
            bundled: dict[str, tuple[tuple[int, ...], str]] = {}  # resources/python: the newest need and where
            for name in sorted(n for n in zf.namelist() if n.endswith(".so") or ".so." in n):
                path = Path(tmp) / "lib.so"
                path.write_bytes(zf.read(name))
                text = subprocess.run([objdump, "-T", str(path)], capture_output=True, text=True).stdout
                need = {}
                for family, version in re.findall(r"\b(GLIBC|GLIBCXX|CXXABI)_([0-9.]+)\b", text):
                    key = tuple(int(x) for x in version.split("."))
                    need[family] = max(need.get(family, key), key)
                if name.startswith("binaries/"):
                    floors = ", ".join(f"{f}_{'.'.join(map(str, v))}" for f, v in sorted(need.items()))
                    out.append(f"{fmu.relative_to(build)}:{name}: {floors}")
                for family, version in need.items():
                    if not name.startswith("binaries/") and version > bundled.get(family, ((), ""))[0]:
                        bundled[family] = (version, name)
            for family, (version, name) in sorted(bundled.items()):
                out.append(f"{fmu.relative_to(build)}:resources/python (newest need): "
                           f"{family}_{'.'.join(map(str, version))} ({name})")
    return out


# -- script entry: regenerate the connection list / print the C-host command ------------------------
def _main(argv: Sequence[str]) -> int:
    if len(argv) == 2 and argv[0] == "floors":
        for line in binary_floors(Path(argv[1])):
            print(line)
        return 0
    if len(argv) != 2 or argv[0] not in ("connections", "chost-command", "sensitivity"):
        print(__doc__)
        return 2
    build = Path(argv[1])
    info = system_info(build / "BoostAscent.ssp")
    if argv[0] == "connections":
        sys.stdout.write(connections_text(info))
    elif argv[0] == "sensitivity":  # the cutoff state of orchestrator jacobi with m0 moved by k ulp
        m0 = {(c, v): x for c, v, x in info.values}[("Vehicle", "m0")]
        base = orchestrator_mission(build / "BoostAscent.ssp", "jacobi").at_cutoff()
        print(f"k=0: {base}")
        for k in (-2, -1, 1, 2, 3):
            m = m0
            for _ in range(abs(k)):
                m = float(np.nextafter(m, math.inf if k > 0 else -math.inf))
            import orchestrator

            result = orchestrator.run(build / "BoostAscent.ssp", step=STEP, algorithm="jacobi",
                                      overrides={"Vehicle.m0": m})
            mission = Mission(f"m0 {k:+d} ulp", result.time, {n: result.signals[f"Vehicle.{n}"] for n in STATE},
                              result.signals["Guidance.cutoff"] > 0.5)
            print(f"k={k:+d}: {differences(mission.at_cutoff(), base)}")
    else:
        gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
        args = chost_arguments(info, Path("Vehicle"), Path("Guidance"), Path("mission_connections.txt"), HOST_STEPS, gets)
        print("host " + " ".join(args))
    return 0


if __name__ == "__main__":
    sys.path[:0] = [str(TESTS), str(ROOT)]
    sys.exit(_main(sys.argv[1:]))
