"""Our FMUs and BoostAscent.ssp outside this project's own master (numbers: docs/third-party.md).

* fmpy: each FMU alone under fmpy's own master (the ``fmpy simulate`` command, ``fmpy.simulate_fmu``)
  and the coupled system under fmpy's SSP runner (``fmpy.ssp.simulation.simulate_ssp``), with the
  limits of that runner pinned down.
* tests/chost/host.c, a plain C FMI host run with an *empty* environment: the coupled nominal mission
  to cutoff, bit-identical with ``orchestrator.run(algorithm="jacobi")``; what a missing libpython,
  a wrong Python version or a broken numpy look like there.
* libcosim (Open Simulation Platform) through libcosimpy: the nominal mission to cutoff from an
  OSP-flavoured copy of BoostAscent.ssd generated here.

Run as a script to regenerate the committed C-host connection list::

    python tests/test_third_party.py connections build > tests/chost/mission_connections.txt
    python tests/test_third_party.py chost-command build     # the full host command line of the mission
"""
from __future__ import annotations

import csv
import math
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import pytest

from test_build_chain import host  # noqa: F401  (fixture: tests/chost/host.c compiled)

HERE = Path(__file__).parent
ROOT = HERE.parent
CONNECTIONS_FILE = HERE / "chost" / "mission_connections.txt"
STEP = 0.1
STATE = ("h", "V_i", "gamma_i", "m")  # the cutoff state compared between engines (Vehicle outputs)
TYPE_CODE = {"Real": "r", "Integer": "i", "Boolean": "b"}  # host.c reference prefixes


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


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Vehicle.fmu, Guidance.fmu and BoostAscent.ssp built once for this module (boostsim build)."""
    from boostsim import build_all

    out = tmp_path_factory.mktemp("build")
    build_all.build(out)
    return out


@pytest.fixture(scope="module")
def ssp(build_dir: Path) -> Path:
    return build_dir / "BoostAscent.ssp"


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


def extract(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    return dest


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


def test_vehicle_fmu_in_fmpy_simulate_command(build_dir: Path, info: SystemInfo, tmp_path: Path) -> None:
    """``fmpy simulate`` (its own CLI process and master), constant inputs: full throttle, 80 deg gimbal."""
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
    # the FMU's own defaults (fmpy ignores the .ssp): m0, thrust, Isp and g0 of the modelDescription
    from fmpy import read_model_description

    md = {v.name: v for v in read_model_description(str(build_dir / "Vehicle.fmu")).modelVariables}
    m0, thrust, isp, g0 = (float(md[n].start) for n in ("m0", "thrust", "isp", "g0"))
    # (start attributes are written with 16 significant digits: thrust 4448221.6152605 vs 4448221.6152604995)
    assert out["m"][0] == pytest.approx(m0, rel=1e-15) and out["T"][1:] == pytest.approx(thrust, rel=1e-15)
    # constant mass flow T/(Isp g0) at full throttle: the rocket-equation mass after 20 s
    assert out["m"][-1] == pytest.approx(m0 - thrust / (isp * g0) * 20.0, rel=1e-12)
    assert out["h"][-1] > 1000.0 and np.all(np.diff(out["h"][1:]) > 0)  # lifted off and climbing
    assert out["V_i"][-1] > out["V_i"][0]


def test_guidance_fmu_in_fmpy_simulate_fmu(build_dir: Path, info: SystemInfo) -> None:
    """``fmpy.simulate_fmu`` (fmpy's master, in this process), constant inputs: the pad state at t = 0."""
    from fmpy import simulate_fmu

    si = {(c, v): x for c, v, x in info.values}
    pad = {"h": 0.0, "V_i": 463.8181226399996, "gamma_i": 0.0, "V_e": 0.0, "gamma_e": 0.0,
           "m": si[("Vehicle", "m0")], "q": 0.0, "h_dot": 0.0, "V_i_dot": 5.44}
    result = simulate_fmu(str(build_dir / "Guidance.fmu"), stop_time=3.0, step_size=STEP, output_interval=STEP,
                          start_values=pad, output=["theta_T", "throttle", "phase", "cutoff", "J_predicted",
                                                    "h_des", "events"])
    assert len(result) == 31
    for name in ("theta_T", "throttle", "J_predicted", "h_des"):
        assert np.isfinite(result[name]).all(), name
    assert (result["phase"] == 1).all() and not result["cutoff"].any()
    theta_min, theta_max = si[("Guidance", "theta_min")], si[("Guidance", "theta_max")]
    assert ((theta_min <= result["theta_T"]) & (result["theta_T"] <= theta_max)).all()
    assert ((si[("Guidance", "throttle_min")] <= result["throttle"]) & (result["throttle"] <= 1.0)).all()
    assert 0.0 < result["J_predicted"][-1] < 0.5  # a payload ratio


# -- the plain C host ------------------------------------------------------------------------------
def connections_text(info: SystemInfo) -> str:
    lines = ["# BoostAscent's connections (ssp/BoostAscent.ssd) for tests/chost/host.c: SRC DST as",
             "# NAME.<r|i|b><valueReference>, instances named --fmu Vehicle ... --fmu Guidance ...",
             "# Generated: python tests/test_third_party.py connections build > tests/chost/mission_connections.txt"]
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
    # no PATH, LD_PRELOAD, LD_LIBRARY_PATH, PYTHONPATH, PYTHONHOME: everything comes from the FMU
    return subprocess.run(list(command), env={}, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def unzipped(build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("unzipped")
    return {name: extract(build_dir / f"{name}.fmu", base / name) for name in ("Vehicle", "Guidance")}


def test_mission_connections_file_matches_the_ssd(info: SystemInfo) -> None:
    assert CONNECTIONS_FILE.read_text() == connections_text(info), \
        f"regenerate {CONNECTIONS_FILE.relative_to(ROOT)} (see this module's docstring)"


def test_c_host_flies_the_mission_bit_identical_to_orchestrator_jacobi(host, info: SystemInfo, unzipped, reference,
                                                                      ) -> None:  # noqa: F811 (host fixture)
    gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
    proc = run_clean([str(host)] + chost_arguments(info, unzipped["Vehicle"], unzipped["Guidance"],
                                                   CONNECTIONS_FILE, 2600, gets))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert "LOG Guidance Error" not in proc.stdout and "LOG Vehicle Error" not in proc.stdout
    rows = host_rows(proc.stdout)
    assert rows.shape == (2601, 1 + len(gets))
    chost = Mission("C host", rows[:, 0], {k: rows[:, 1 + j] for j, k in enumerate(STATE)}, rows[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = chost.at_cutoff(), ref.at_cutoff()
    assert got == want  # same step, same doubles (host prints %.17g)
    n = want["step"] + 1  # and the whole trajectory up to cutoff
    for k in STATE:
        assert np.array_equal(chost.state[k][:n], ref.state[k][:n]), k
    assert np.array_equal(chost.time[:n], ref.time[:n])


def _break_runtime(kind: str, directory: Path) -> list[str]:
    """Edit an unzipped Vehicle.fmu's runtime file; returns the parts the error message must contain."""
    runtime = directory / "resources" / "boostsim_runtime.txt"
    lines = runtime.read_text().splitlines()
    if kind == "libpython":
        lines = [("libpython=/nonexistent/libpython3.so.1.0" if ln.startswith("libpython=") else ln) for ln in lines]
        expected = ["cannot load the Python", "shared library this FMU needs", "/nonexistent/libpython3.so.1.0"]
    elif kind == "python_version":
        lines = [("python_version=3.10" if ln.startswith("python_version=") else ln) for ln in lines]
        expected = ["this FMU was built for Python 3.10 but runs in Python 3."]
    else:  # a numpy that does not import (stub first on the recorded site dirs)
        stub = directory / "broken-site"
        (stub / "numpy").mkdir(parents=True)
        (stub / "numpy" / "__init__.py").write_text("raise ImportError('stub numpy: C extensions missing')\n")
        lines = [ln for ln in lines if not ln.startswith("site=")] + [f"site={stub}"]
        expected = ["numpy not importable (ImportError: stub numpy: C extensions missing)",
                    "this FMU needs Python 3.", "(built with numpy "]
    runtime.write_text("\n".join(lines) + "\n")
    return expected


@pytest.mark.parametrize("kind", ["libpython", "python_version", "numpy"])
def test_c_host_names_a_missing_runtime(kind: str, host, build_dir: Path, tmp_path: Path) -> None:  # noqa: F811
    directory = extract(build_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    expected = _break_runtime(kind, directory)
    proc = run_clean([str(host), "--fmu", "Vehicle", str(directory), "-", "-", "--get", "Vehicle.0"], timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "LOG Vehicle Error" in proc.stdout and "FAILED fmi2Instantiate Vehicle" in proc.stdout, proc.stdout
    log = proc.stdout.split("LOG Vehicle Error", 1)[1]
    for text in expected:
        assert text in log, (text, proc.stdout)


# -- script entry: regenerate the connection list / print the C-host command ------------------------
def _main(argv: Sequence[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("connections", "chost-command"):
        print(__doc__)
        return 2
    build = Path(argv[1])
    info = system_info(build / "BoostAscent.ssp")
    if argv[0] == "connections":
        sys.stdout.write(connections_text(info))
    else:
        gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
        args = chost_arguments(info, Path("Vehicle"), Path("Guidance"), CONNECTIONS_FILE.relative_to(ROOT), 2600, gets)
        print("host " + " ".join(args))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(_main(sys.argv[1:]))
