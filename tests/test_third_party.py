"""Our FMUs and BoostAscent.ssp outside this project's own master (numbers: docs/third-party.md).

* fmpy: each FMU alone under fmpy's own master (the ``fmpy simulate`` command, ``fmpy.simulate_fmu``)
  and the coupled system under fmpy's SSP runner (``fmpy.ssp.simulation.simulate_ssp``), with the
  limits of that runner pinned down.
* tests/chost/host.c, a plain C FMI host run with an *empty* environment: the coupled nominal mission
  to cutoff, bit-identical with ``orchestrator.run(algorithm="jacobi")``; what a missing libpython,
  a wrong Python version or a broken numpy look like there.
* libcosim (Open Simulation Platform) through libcosimpy, and ecos (ecospy), on the *unchanged*
  BoostAscent.ssp (SI .ssv values, the OSP FixedStepAlgorithm annotation): what their SSP loaders
  apply, and the nominal mission to cutoff -- libcosim bit-identical with a Jacobi master on its
  nanosecond time grid, ecos bit-identical with orchestrator jacobi, both within MISSION_TOLERANCE
  of orchestrator.run.

Third-party engines run in fresh processes (``run_worker``), the orchestrator in this one.
As a script, for a build folder (value references change when the FMUs gain variables, so the C-host
inputs are derived from the .ssd and the modelDescriptions, not committed)::

    python tests/test_third_party.py connections BUILD > mission_connections.txt  # host.c --connections
    python tests/test_third_party.py chost-command BUILD   # the full host command line of the mission
    python tests/test_third_party.py sensitivity BUILD     # cutoff state of jacobi runs with m0 +-k ulp
    python tests/test_third_party.py floors BUILD          # glibc/libstdc++ versions every binary needs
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

from support.chost import extract  # build_dir, ssp and host are tests/conftest.py's fixtures

HERE = Path(__file__).parent
ROOT = HERE.parent
STEP = 0.1
#: steps of the C host flights (no stop conditions): 310 s, past the nominal cutoff near 298 s
HOST_STEPS = 3100
STATE = ("h", "V_i", "gamma_i", "m")  # the cutoff state compared between engines (Vehicle outputs)
TYPE_CODE = {"Real": "r", "Integer": "i", "Boolean": "b"}  # host.c reference prefixes
# Cutoff-state agreement expected between masters that are not bit-identical. Two effects set it:
# (1) the mission's own sensitivity: perturbing Vehicle.m0 by 1-3 ulp in orchestrator jacobi runs
#     (``python tests/test_third_party.py sensitivity BUILD``) moved the cutoff state by up to 214 m,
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
                     f"mission's own sensitivity: python tests/test_third_party.py sensitivity BUILD")


@pytest.fixture(scope="module")
def info(ssp: Path) -> SystemInfo:
    return system_info(ssp)


@pytest.fixture(scope="module")
def reference(ssp: Path):
    """``reference("jacobi" | "gauss-seidel")``: the orchestrator's nominal mission, run once each."""
    cache: dict[str, Mission] = {}

    def get(algorithm: str) -> Mission:
        if algorithm not in cache:
            cache[algorithm] = orchestrator_mission(ssp, algorithm)
        return cache[algorithm]

    return get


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
    code = (f"import sys; sys.path[:0] = {[str(HERE), str(ROOT)]!r}; import test_third_party as t; "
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


def test_vehicle_fmu_in_fmpy_simulate_command(build_dir: Path, tmp_path: Path) -> None:
    """``fmpy simulate`` (its own CLI process and master), constant inputs: full throttle, 80 deg gimbal."""
    from fmpy import read_model_description

    fmpy_cli = Path(sys.executable).with_name("fmpy")
    command = [str(fmpy_cli) if fmpy_cli.exists() else "fmpy", "simulate", str(build_dir / "Vehicle.fmu"),
               "--start-values", "theta_T", "1.3962634015954636", "throttle", "1",
               "--stop-time", "20", "--step-size", "0.1", "--output-interval", "0.1",
               "--output-variables", "h", "V_i", "gamma_i", "m", "T", "q", "apogee",
               "--output-file", str(tmp_path / "vehicle.csv")]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = read_fmpy_csv(tmp_path / "vehicle.csv")
    assert len(out["time"]) == 201 and out["time"][-1] == pytest.approx(20.0)
    for name in ("h", "V_i", "gamma_i", "m", "T", "q", "apogee"):
        assert np.isfinite(out[name]).all(), name
    # fmpy knows nothing of the .ssp: the FMU flies its own defaults (the modelDescription start values;
    # those are written with 16 significant digits: thrust 4448221.6152605 for 4448221.6152604995)
    md = {v.name: v for v in read_model_description(str(build_dir / "Vehicle.fmu")).modelVariables}
    m0, thrust, isp, g0 = (float(md[n].start) for n in ("m0", "thrust", "isp", "g0"))
    assert out["m"][0] == pytest.approx(m0, rel=1e-15) and out["T"][1:] == pytest.approx(thrust, rel=1e-15)
    # constant mass flow T/(Isp g0) at full throttle: the rocket-equation mass after 20 s
    assert out["m"][-1] == pytest.approx(m0 - thrust / (isp * g0) * 20.0, rel=1e-12)
    # lifted off and climbing; by hand, at 80 deg: T/W sin 80 = 1.2950 x 0.98481 = 1.2753 at lift-off, 1.3624 after
    # 20 s (22,400 kg burnt): a = 2.70 m/s^2 rising by 0.0427 m/s^3, h = a t^2 / 2 + a' t^3 / 6 + the centrifugal
    # relief 0.0339 t^2 / 2 = 540 + 57 + 7 = 604 m
    assert out["h"][-1] > 500.0 and np.all(np.diff(out["h"][1:]) > 0)
    assert out["V_i"][-1] > out["V_i"][0]


def test_guidance_fmu_in_fmpy_simulate_fmu(build_dir: Path, info: SystemInfo, tmp_path: Path) -> None:
    """``fmpy.simulate_fmu`` (fmpy's master), constant inputs: the pad state at t = 0."""
    si = {(c, v): x for c, v, x in info.values}
    pad = {"h": 0.0, "V_i": 463.8181226399996, "gamma_i": 0.0, "V_e": 0.0, "gamma_e": 0.0,
           "m": si[("Vehicle", "m0")], "q": 0.0, "h_dot": 0.0, "V_i_dot": 5.44}
    result = run_worker("fmpy_fmu", tmp_path, fmu=str(build_dir / "Guidance.fmu"), stop_time=3.0, start_values=pad,
                        output=["theta_T", "throttle", "phase", "cutoff", "J_predicted", "h_des", "events"])
    assert len(result["time"]) == 31
    for name in ("theta_T", "throttle", "J_predicted", "h_des"):
        assert np.isfinite(result[name]).all(), name
    assert (result["phase"] == 1).all() and not result["cutoff"].any()
    theta_min, theta_max = si[("Guidance", "theta_min")], si[("Guidance", "theta_max")]
    assert ((theta_min <= result["theta_T"]) & (result["theta_T"] <= theta_max)).all()
    assert ((si[("Guidance", "throttle_min")] <= result["throttle"]) & (result["throttle"] <= 1.0)).all()
    assert 0.0 < result["J_predicted"][-1] < 0.5  # a payload ratio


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


def test_fmpy_ssp_runner_ignores_bindings_units_and_the_first_exchange(ssp: Path, info: SystemInfo,
                                                                      tmp_path: Path) -> None:
    si = {(c, v): x for c, v, x in info.values}
    default_m0 = float(info.variables["Vehicle"]["m0"].start)
    # 1. the .ssd's ParameterBindings are read but never applied: vehicle.ssv says m0 = 10000 kg
    #    (which the orchestrator would use); fmpy flies the FMU's start value
    light = with_ssv_value(ssp, tmp_path / "light.ssp", "vehicle.ssv", "m0", "10000")
    first = run_worker("fmpy_ssp", tmp_path, ssp=str(light), stop_time=STEP)
    assert len(first["time"]) == 1 and first["time"][0] == 0.0
    # 2. no exchange before the first step: every connector starts at 0.0, so the Vehicle's first step
    #    runs with throttle 0 (no propellant used, still on the pad) and the Guidance's with h = V_i = m = 0;
    #    the row labelled t = 0 holds the outputs *after* that first step
    assert first["Vehicle.m"][0] == pytest.approx(default_m0, rel=1e-15) and abs(first["Vehicle.h"][0]) < 1e-6
    assert first["Guidance.m"][0] == first["Vehicle.m"][0]  # connections are applied after the step
    # 3. parameter_set= values are applied as float(value): the unit is ignored (24000 slug -> 24000 kg)
    slug = run_worker("fmpy_ssp", tmp_path, ssp=str(ssp), stop_time=STEP,
                      parameters=fmpy_parameters(info, [("Vehicle.m0", "24000", "slug")]))
    assert slug["Vehicle.m"][0] == 24000.0
    assert si[("Vehicle", "m0")] == pytest.approx(24000 * 14.59390293720636, rel=1e-14)  # what it should be


def test_fmpy_ssp_runner_flies_the_mission(ssp: Path, build_dir: Path, info: SystemInfo, reference,
                                           tmp_path: Path) -> None:
    """simulate_ssp on the unchanged .ssp (no parameter_set: it applies no bindings, and the FMUs' own
    defaults equal the .ssv values) flies the orchestrator's mission: cutoff state within the mission
    tolerance of orchestrator jacobi. Its first step has no inputs (the Guidance sees m = 0 and holds
    its initial command without planning, the Vehicle gets throttle 0 and waits on the pad with its
    actuator not yet driven), so it flies the mission one step late under Jacobi coupling; it is
    reproduced exactly by the reference Jacobi master with that start (no first exchange, t += h)."""
    ref = reference("jacobi").at_cutoff()
    result = run_worker("fmpy_ssp", tmp_path, ssp=str(ssp), stop_time=ref["t"] + 15.0)
    # row k holds the values after step k+1 and is labelled with the accumulated (time += step) start time
    time = np.arange(1, len(result["time"]) + 1) * STEP
    assert np.allclose(result["time"], time - STEP, atol=1e-9) and not np.array_equal(result["time"], time - STEP)
    mission = Mission("fmpy simulate_ssp", time, {k: result[f"Vehicle.{k}"] for k in STATE},
                      result["Guidance.cutoff"])
    got = mission.at_cutoff()
    si = {(c, v): x for c, v, x in info.values}
    assert got["V_i"] >= si[("Guidance", "v_final")]
    print(f"\nfmpy simulate_ssp cutoff {got}\n  - orchestrator jacobi {ref}\n  = {differences(got, ref)}")
    assert_same_mission(got, ref, "fmpy simulate_ssp vs orchestrator jacobi")
    assert result["Guidance.events"][0] == 1 and result["Guidance.last_event"][0] == 5  # no valid input yet
    n = got["step"] + 1
    same = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                      step_ns=STEP_NS, steps=n, grid="accumulated", first_exchange=False)["values"]
    for j, k in enumerate(STATE):
        assert np.array_equal(same[:, j], mission.state[k][:n]), k


# -- the plain C host ------------------------------------------------------------------------------
def connections_text(info: SystemInfo) -> str:
    lines = ["# BoostAscent's connections (ssp/BoostAscent.ssd) for tests/chost/host.c: SRC DST as",
             "# NAME.<r|i|b><valueReference>, instances named --fmu Vehicle ... --fmu Guidance ...",
             "# (python tests/test_third_party.py connections BUILD_DIR)"]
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


@pytest.fixture(scope="module")
def unzipped(build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("unzipped")
    return {name: extract(build_dir / f"{name}.fmu", base / name) for name in ("Vehicle", "Guidance")}


def test_c_host_flies_the_mission_bit_identical_to_orchestrator_jacobi(host, info: SystemInfo, unzipped, reference,
                                                                      tmp_path: Path) -> None:
    """Both FMUs coupled by host.c (Jacobi: all connections copied, then all FMUs stepped), a fixed
    :data:`HOST_STEPS` steps (it has no stop conditions), cutoff found in its output."""
    connections = tmp_path / "mission_connections.txt"
    connections.write_text(connections_text(info))
    gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
    proc = run_clean([str(host)] + chost_arguments(info, unzipped["Vehicle"], unzipped["Guidance"],
                                                   connections, HOST_STEPS, gets))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert "LOG Guidance Error" not in proc.stdout and "LOG Vehicle Error" not in proc.stdout
    rows = host_rows(proc.stdout)
    assert rows.shape == (HOST_STEPS + 1, 1 + len(gets))
    chost = Mission("C host", rows[:, 0], {k: rows[:, 1 + j] for j, k in enumerate(STATE)}, rows[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = chost.at_cutoff(), ref.at_cutoff()
    assert got == want  # same step, same doubles (host prints %.17g)
    n = want["step"] + 1  # and the whole trajectory up to cutoff
    for k in STATE:
        assert np.array_equal(chost.state[k][:n], ref.state[k][:n]), k
    assert np.array_equal(chost.time[:n], ref.time[:n])


def _runtime_case(kind: str, directory: Path) -> tuple[dict[str, str], list[str]]:
    """Edit an unzipped Vehicle.fmu's runtime file for one case of the shim's search rules
    (docs/third-party.md); returns the host's environment and what its log must contain."""
    runtime = directory / "resources" / "boostsim_runtime.txt"
    venv_python = str(Path(sys.executable).parent / "python3")
    if kind == "python=":  # rule 2: an interpreter named in the runtime file, empty environment
        runtime.write_text(runtime.read_text() + f"python={venv_python}\n")
        return {}, []
    if kind == "numpy":  # a numpy that does not import (stub first on the site= dirs)
        stub = directory / "broken-site"
        (stub / "numpy").mkdir(parents=True)
        (stub / "numpy" / "__init__.py").write_text("raise ImportError('stub numpy: C extensions missing')\n")
        runtime.write_text(runtime.read_text() + f"site={stub}\n")
        return host_env(), ["numpy not importable (ImportError: stub numpy: C extensions missing)",
                            "this FMU needs CPython 3.10-3.13 with numpy", "found as: python3 on PATH"]
    # nothing named and no python3 on PATH: the last rule (sonames 3.13 .. 3.10) finds this machine's
    # Debian libpython3.11, whose Python has no numpy -- the message names how that Python was found
    runtime.write_text(runtime.read_text() + "libpython=/nonexistent/libpython3.99.so.1.0\npython=/nonexistent/python3\n")
    return {"PATH": "/nonexistent"}, [
        "numpy not importable", "found as: libpython3.", "found by the dynamic loader"]


def host_env() -> dict[str, str]:
    """Only PATH, holding this venv's bin/: the shim's rule "python3 on PATH" finds it."""
    return {"PATH": str(Path(sys.executable).parent)}


@pytest.mark.parametrize("kind", ["python=", "numpy", "fallback"])
def test_c_host_search_rules_for_python(kind: str, host, build_dir: Path, tmp_path: Path) -> None:
    directory = extract(build_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    env, expected = _runtime_case(kind, directory)
    proc = subprocess.run([str(host), "--fmu", "Vehicle", str(directory), "-", "-", "--get", "Vehicle.0"],
                          env=env, capture_output=True, text=True, timeout=60)
    if not expected:
        assert proc.returncode == 0 and "LOG Vehicle Error" not in proc.stdout, proc.stdout + proc.stderr
        return
    if kind == "fallback" and not Path("/usr/lib/x86_64-linux-gnu").glob("libpython3.1*.so.1.0"):
        pytest.skip("no system libpython3.1x for the soname rule on this machine")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "LOG Vehicle Error" in proc.stdout and "FAILED fmi2Instantiate Vehicle" in proc.stdout, proc.stdout
    log = proc.stdout.split("LOG Vehicle Error", 1)[1]
    for text in expected:
        assert text in log, (text, proc.stdout)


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


def test_c_host_without_any_python_names_what_it_tried(host, build_dir: Path, tmp_path: Path) -> None:
    """No Python visible at all: fmi2Instantiate fails with one message listing every rule it tried."""
    directory = extract(build_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    command = hidden_python_command([str(host), "--fmu", "Vehicle", str(directory), "-", "-", "--get", "Vehicle.0"],
                                    tmp_path)
    proc = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "no Python 3.10+ shared library found for this FMU" in proc.stdout, proc.stdout
    assert "[python3: not found or did not run]" in proc.stdout and "[libpython3.10.so.1.0:" in proc.stdout


# -- standalone FMUs (boostsim build --standalone): no Python on the machine ------------------------
STANDALONE_MAX_BYTES = 40_000_000


@pytest.fixture(scope="module")
def standalone_dir(build_dir: Path) -> Path:
    """``boostsim build --standalone --out <build>`` as a user types it (writes ``<build>/standalone``)."""
    cli = Path(sys.executable).with_name("boostsim")
    proc = subprocess.run([str(cli), "build", "--standalone", "--out", str(build_dir)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("Vehicle.fmu", "Guidance.fmu", "BoostAscent.ssp"):
        assert f"built {build_dir / 'standalone' / name}" in proc.stdout, proc.stdout
    return build_dir / "standalone"


def test_standalone_fmus_carry_their_python(standalone_dir: Path) -> None:
    from fmpy import read_model_description

    for name in ("Vehicle", "Guidance"):
        fmu = standalone_dir / f"{name}.fmu"
        size = fmu.stat().st_size
        print(f"\n{fmu.name}: {size / 1e6:.1f} MB")
        assert size < STANDALONE_MAX_BYTES, (fmu, size)
        assert read_model_description(str(fmu)).coSimulation.needsExecutionTool is False
        with zipfile.ZipFile(fmu) as zf:
            names = zf.namelist()
            runtime = zf.read("resources/boostsim_runtime.txt").decode()
            assert "\nlibpython=python/lib/libpython3." in runtime and "\nhome=python\n" in runtime
            assert any(n.startswith("resources/python/lib/python3.") and "/site-packages/numpy/" in n for n in names)
            # this machine's paths: only libpython's compiled-in default prefix (unused: home= is set; see
            # boostsim/standalone.py); RUNPATHs are $ORIGIN, the build configuration _sysconfigdata_* left out
            import io

            markers = [m.encode() for m in (str(ROOT), sys.prefix, sys.base_prefix)]
            found = []
            for n in names:
                data = zf.read(n)
                if n.endswith(".zip"):
                    with zipfile.ZipFile(io.BytesIO(data)) as inner:
                        found += [f"{n}:{m}" for m in inner.namelist() if any(k in inner.read(m) for k in markers)]
                elif any(k in data for k in markers):
                    found.append(n)
            assert found == [f"resources/python/lib/libpython{sys.version_info[0]}.{sys.version_info[1]}.so.1.0"], found
    assert (standalone_dir / "BoostAscent.ssp").is_file()


def test_standalone_fmus_fly_the_mission_with_no_python_on_the_machine(host, info: SystemInfo, standalone_dir: Path,
                                                                      reference, tmp_path: Path) -> None:
    """Both standalone FMUs in host.c under ``env -i``, every interpreter and venv of the machine hidden
    (private mount namespace): the mission to cutoff, bit-identical with orchestrator jacobi (same
    CPython and numpy as the build's, now from the FMUs' resources/)."""
    dirs = {name: extract(standalone_dir / f"{name}.fmu", tmp_path / name) for name in ("Vehicle", "Guidance")}
    connections = tmp_path / "mission_connections.txt"
    connections.write_text(connections_text(info))
    gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
    command = hidden_python_command([str(host)] + chost_arguments(info, dirs["Vehicle"], dirs["Guidance"], connections,
                                                                  HOST_STEPS, gets), tmp_path)
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert "LOG Guidance Error" not in proc.stdout and "LOG Vehicle Error" not in proc.stdout
    rows = host_rows(proc.stdout)
    chost = Mission("standalone", rows[:, 0], {k: rows[:, 1 + j] for j, k in enumerate(STATE)}, rows[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = chost.at_cutoff(), ref.at_cutoff()
    assert got == want
    n = want["step"] + 1
    for k in STATE:
        assert np.array_equal(chost.state[k][:n], ref.state[k][:n]), k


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


@pytest.fixture(scope="module")
def libcosim_run(ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The nominal mission in libcosim from the unchanged BoostAscent.ssp (its OSP FixedStepAlgorithm
    annotation gives the step), stepped until Guidance.cutoff."""
    require_libcosim()
    tmp = tmp_path_factory.mktemp("libcosim")
    return run_worker("libcosim", tmp, source=str(ssp), steps=4000, record=RECORD, stop_at="Guidance.cutoff")


def test_libcosim_applies_only_the_first_parameter_binding(ssp: Path, info: SystemInfo, tmp_path: Path) -> None:
    """Each component's first ParameterBinding is applied (vehicle.ssv), the later ones are not
    (environment.ssv): harmless for the unchanged .ssp, whose sets equal the FMUs' own defaults."""
    require_libcosim()
    si = {f"{c}.{v}": x for c, v, x in info.values}
    thrust, r_earth = si["Vehicle.thrust"], si["Vehicle.r_earth"]
    edited = with_text_edits(ssp, tmp_path / "edited.ssp", [
        ("resources/vehicle.ssv", f'value="{ssv_text_of(thrust)}"', 'value="4000000"'),
        ("resources/environment.ssv", f'value="{ssv_text_of(r_earth)}"', 'value="6000000"')])
    names = ["Vehicle.thrust", "Vehicle.r_earth", "Guidance.thrust"]
    result = run_worker("libcosim", tmp_path, source=str(edited), steps=1, record=["Vehicle.h"], parameters=names)
    got = dict(zip(names, result["parameters"]))
    assert got["Vehicle.thrust"] == got["Guidance.thrust"] == 4_000_000.0  # first binding: applied, SI as written
    assert got["Vehicle.r_earth"] == r_earth  # second binding: not applied (the FMU's default)


def test_libcosim_mission_is_bit_identical_to_jacobi_on_its_time_grid(libcosim_run: dict, build_dir: Path,
                                                                      info: SystemInfo, tmp_path: Path) -> None:
    """libcosim's fixed-step algorithm = Jacobi (all FMUs step with the inputs of the previous point),
    on nanosecond time: reproduced exactly, step by step, by the reference master ``_job_jacobi``."""
    lib = libcosim_mission(libcosim_run)
    n = lib.at_cutoff()["step"] + 1
    assert len(lib.time) == n  # stepped until the first sample with cutoff
    assert np.array_equal(libcosim_run["time_ns"], np.arange(1, n + 1) * STEP_NS)
    ref = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values,
                     connections=info.connections, step_ns=STEP_NS, steps=n)["values"]
    assert ref.shape == libcosim_run["values"].shape
    assert np.array_equal(ref, libcosim_run["values"])


def test_reference_jacobi_master_on_the_orchestrator_grid_is_orchestrator_jacobi(build_dir: Path, info: SystemInfo,
                                                                                  reference, tmp_path: Path) -> None:
    """The same reference master with t_k = k*0.1 and step 0.1 reproduces orchestrator jacobi exactly: the
    time grid is the only difference between libcosim and the orchestrator."""
    ref = reference("jacobi")
    n = ref.at_cutoff()["step"]  # steps after t0
    got = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                     step_ns=STEP_NS, steps=n + 10, grid="orchestrator")["values"]
    assert len(got) == n  # stopped at the same first cutoff sample
    want = np.column_stack([ref.state[k][1:n + 1] for k in STATE] + [ref.cutoff[1:n + 1].astype(float)])
    assert np.array_equal(got, want)


def test_libcosim_cutoff_state_vs_orchestrator(libcosim_run: dict, reference) -> None:
    lib = libcosim_mission(libcosim_run).at_cutoff()
    jacobi, gauss_seidel = reference("jacobi").at_cutoff(), reference("gauss-seidel").at_cutoff()
    d_j, d_gs = differences(lib, jacobi), differences(lib, gauss_seidel)
    print(f"\nlibcosim cutoff {lib}\n  - orchestrator jacobi {jacobi}\n  = {d_j}"
          f"\n  - orchestrator gauss-seidel {gauss_seidel}\n  = {d_gs}")
    # vs jacobi: the same algorithm; the only difference is libcosim's step size t_{k+1} - t_k, which differs
    # from 0.1 by up to 2.8e-14 s (ulp of t near 250 s; test above): an ulp-level perturbation, so the
    # difference is of the size of the mission's ulp sensitivity (MISSION_TOLERANCE).
    assert_same_mission(lib, jacobi, "libcosim vs orchestrator jacobi")
    # vs gauss-seidel: plus one step of latency in the guidance loop (Jacobi) vs none.
    assert_same_mission(lib, gauss_seidel, "libcosim vs orchestrator gauss-seidel")


# -- ecos (ecospy) ----------------------------------------------------------------------------------
def require_ecos() -> None:
    import importlib.util

    if importlib.util.find_spec("ecospy") is None:  # not imported here: it loads libecosc.so at import
        pytest.skip("ecospy not installed: pip install -e '.[test]'")
    proc = subprocess.run([sys.executable, "-c", "import test_third_party as t; t._load_ecos()"], cwd=HERE,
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


@pytest.fixture(scope="module")
def ecos_run(ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The nominal mission in ecos from the unchanged BoostAscent.ssp, until Guidance.cutoff."""
    require_ecos()
    return run_worker("ecos", tmp_path_factory.mktemp("ecos"), ssp=str(ssp), steps=4000, record=RECORD,
                      stop_at="Guidance.cutoff")


def test_ecos_flies_the_unchanged_ssp(ecos_run: dict, build_dir: Path, info: SystemInfo, reference,
                                     tmp_path: Path) -> None:
    """ecos's fixed-step master is Jacobi on accumulated time (t += h): reproduced exactly, step by step,
    by the reference master on that grid; within the mission tolerance of orchestrator jacobi."""
    values = ecos_run["values"]
    mission = Mission("ecos", ecos_run["time"], {k: values[:, j] for j, k in enumerate(STATE)}, values[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = mission.at_cutoff(), ref.at_cutoff()
    print(f"\necos cutoff {got}\n  - orchestrator jacobi {want}\n  = {differences(got, want)}")
    assert_same_mission(got, want, "ecos vs orchestrator jacobi")
    n = got["step"] + 1
    assert len(values) == n  # stepped until the first sample with cutoff
    same = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                      step_ns=STEP_NS, steps=n, grid="accumulated")["values"]
    assert np.array_equal(same, values)


def test_ecos_applies_one_named_parameter_set_per_init(ssp: Path, info: SystemInfo, tmp_path: Path) -> None:
    """ecos names each .ssv by its ParameterSet name and applies only the one given to init (none by
    default): the unchanged .ssp flies the FMUs' own defaults, equal to the .ssv values by construction."""
    require_ecos()
    si = {f"{c}.{v}": x for c, v, x in info.values}
    edited = with_text_edits(ssp, tmp_path / "edited.ssp", [
        ("resources/vehicle.ssv", f'value="{ssv_text_of(si["Vehicle.m0"])}"', 'value="280000"'),
        ("resources/environment.ssv", f'value="{ssv_text_of(si["Vehicle.r_earth"])}"', 'value="6000000"')])
    names = ["Vehicle.m0", "Guidance.m0", "Vehicle.r_earth"]
    got = {}
    for chosen in (None, "vehicle", "environment"):
        result = run_worker("ecos", tmp_path, ssp=str(edited), steps=1, record=["Vehicle.h"], parameter_set=chosen,
                            parameters=names)
        got[chosen] = dict(zip(names, result["parameters"]))
    assert got[None] == {n: si[n] for n in names}  # no set applied: the FMUs' defaults
    assert got["vehicle"] == {"Vehicle.m0": 280000.0, "Guidance.m0": 280000.0, "Vehicle.r_earth": si["Vehicle.r_earth"]}
    assert got["environment"] == {"Vehicle.m0": si["Vehicle.m0"], "Guidance.m0": si["Guidance.m0"],
                                  "Vehicle.r_earth": 6000000.0}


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


def test_ecos_does_not_report_a_failed_fmi2instantiate(ssp: Path, tmp_path: Path) -> None:
    """A limit of ecos 0.7.2, pinned down: Vehicle.fmu refuses a wrong GUID (fmi2Instantiate returns NULL,
    fmi2Error logged), yet ecos's init reports success and the Vehicle's outputs read 0."""
    import io
    import re

    require_ecos()
    bad = tmp_path / "bad-guid.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(bad, "w") as out:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/Vehicle.fmu":
                buffer = io.BytesIO()
                with zipfile.ZipFile(io.BytesIO(data)) as fi, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as fo:
                    for entry in fi.infolist():
                        content = fi.read(entry)
                        if entry.filename == "modelDescription.xml":
                            content = re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"', content)
                        fo.writestr(entry, content)
                data = buffer.getvalue()
            out.writestr(item, data)
    result = run_worker("ecos", tmp_path, ssp=str(bad), steps=3, record=["Vehicle.m", "Vehicle.h"])  # init() asserted true
    assert (result["values"] == 0.0).all()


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
    sys.path.insert(0, str(ROOT))
    sys.exit(_main(sys.argv[1:]))
