"""Build chain: fixture FMU validates, simulates in fmpy, runs in a plain C host (clean env)."""
from __future__ import annotations

import datetime as dt
import math
import os
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from boostsim.build import build_python_fmu, fmi_headers_dir, stable_guid, validate
from fmus.common import embedded

HERE = Path(__file__).parent
FIXTURE = HERE / "fixtures" / "fixture_fmu.py"
HOST_SRC = HERE / "chost" / "host.c"
# value references of the fixture (declaration order)
FORCE, MASS, STIFFNESS, X, V, X_FT, ENERGY = range(7)
STAMP = dt.datetime(2024, 1, 1, tzinfo=dt.timezone.utc)


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> Path:
    return build_python_fmu(FIXTURE, tmp_path_factory.mktemp("fmu"), timestamp=STAMP)


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("chost") / "host"
    subprocess.run([cc, "-O2", "-Wall", f"-I{fmi_headers_dir()}", "-o", str(exe), str(HOST_SRC), "-ldl"],
                   check=True)
    return exe


def extract(fmu: Path, dest: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    return dest


def run_host(host: Path, *args: str) -> subprocess.CompletedProcess:
    # a clean environment: no PATH, LD_PRELOAD, LD_LIBRARY_PATH, PYTHONPATH, PYTHONHOME
    return subprocess.run([str(host), *args], env={}, capture_output=True, text=True, timeout=60)


def table(stdout: str) -> list[list[float]]:
    rows = []
    for line in stdout.splitlines():
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:  # header, LOG, DONE lines
            continue
    return [r for r in rows if r]


def test_validates_with_zero_problems(fmu: Path) -> None:
    assert validate(fmu) == []


def test_model_description_units_and_descriptions(fmu: Path) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    assert {u.name for u in md.unitDefinitions} == {"N", "kg", "m", "m/s"}
    assert {d.name for u in md.unitDefinitions for d in u.displayUnits} >= {"lbf", "slug", "ft", "ft/s"}
    by_name = {v.name: v for v in md.modelVariables}
    assert (by_name["x"].unit, by_name["x"].displayUnit) == ("m", "ft")
    assert (by_name["force"].unit, by_name["force"].displayUnit) == ("N", "lbf")
    assert all(v.description for v in md.modelVariables)
    root = ElementTree.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    assert md.guid == stable_guid(root)  # GUID = hash of the content


def test_archive_content(fmu: Path) -> None:
    names = zipfile.ZipFile(fmu).namelist()
    assert "binaries/linux64/Fixture.so" in names and "binaries/linux64/pythonfmu-export.so" in names
    assert "resources/fmus/common/units.py" in names
    assert not any("__pycache__" in n or "guidance_c" in n or n.endswith(".pyc") for n in names)
    runtime = zipfile.ZipFile(fmu).read("resources/boostsim_runtime.txt").decode()
    assert "require=numpy" in runtime and "libpython=" in runtime


def test_deterministic_build(fmu: Path, tmp_path: Path) -> None:
    again = build_python_fmu(FIXTURE, tmp_path, timestamp=STAMP)
    assert again.read_bytes() == fmu.read_bytes()


def test_simulates_in_fmpy(fmu: Path) -> None:
    from fmpy import simulate_fmu

    result = simulate_fmu(str(fmu), stop_time=1.0, step_size=0.1, output_interval=0.1,
                          start_values={"force": 1.0}, output=["x", "v", "energy", "x_ft"])
    assert len(result) == 11
    last = result[-1]
    assert math.isclose(last["energy"], 0.5 * 8.0 * last["x"] ** 2 + 0.5 * 2.0 * last["v"] ** 2, rel_tol=1e-12)
    assert math.isclose(last["x_ft"], last["x"] / 0.3048, rel_tol=1e-12)


def test_nan_input_is_fmi2error_and_logged(fmu: Path, tmp_path: Path) -> None:
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy.fmi1 import calloc, free

    messages: list[tuple[int, str]] = []

    def logger(env, instance, status, category, message):
        messages.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(extract(fmu, tmp_path / "x")),
                      modelIdentifier="Fixture", instanceName="bad")
    slave.instantiate(callbacks=callbacks)  # loggingOn=False: errors must still be reported
    try:
        slave.setupExperiment(startTime=0.0)
        with pytest.raises(Exception) as info:
            slave.setReal([FORCE], [float("nan")])
        assert "fmi2SetReal" in str(info.value) and "error" in str(info.value)
        assert any(status == 3 and "force" in text and "nan" in text for status, text in messages), messages
        # the instance survives an fmi2Error: it can still be read and freed
        assert slave.getReal([X]) == [1.0]
    finally:
        slave.freeInstance()


def test_runs_in_c_host_with_clean_environment(fmu: Path, host: Path, tmp_path: Path) -> None:
    unzipped = extract(fmu, tmp_path / "fixture")
    proc = run_host(host, "--fmu", "A", str(unzipped), "Fixture", "-", "--set", f"A.{FORCE}=1.5",
                    "--get", f"A.{X}", "--get", f"A.{V}", "--get", f"A.{ENERGY}", "--get", f"A.{X_FT}",
                    "--step", "0.1", "--steps", "20")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = table(proc.stdout)
    assert len(rows) == 21 and rows[-1][0] == pytest.approx(2.0)
    for _, x, v, energy, x_ft in rows:  # energy is computed with numpy inside the FMU
        assert energy == pytest.approx(0.5 * 8.0 * x * x + 0.5 * 2.0 * v * v, rel=1e-12)
        assert x_ft == pytest.approx(x / 0.3048, rel=1e-12)
    # bit-identical with the same FMU stepped by fmpy in this Python process (same inputs and
    # step sizes -> same behaviour), and with a second run of the C host
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    slave = FMU2Slave(guid=read_model_description(str(fmu)).guid, modelIdentifier="Fixture",
                      unzipDirectory=str(extract(fmu, tmp_path / "ref")), instanceName="ref")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([FORCE], [1.5])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    ref = [slave.getReal([X])[0]]
    for k in range(20):
        slave.doStep(k * 0.1, 0.1)
        ref.append(slave.getReal([X])[0])
    slave.terminate()
    slave.freeInstance()
    assert [r[1] for r in rows] == ref
    assert run_host(host, *proc.args[1:]).stdout == proc.stdout


def test_c_host_couples_two_fmus(fmu: Path, host: Path, tmp_path: Path) -> None:
    a = extract(fmu, tmp_path / "a")
    b = extract(fmu, tmp_path / "b")
    connections = tmp_path / "connections.txt"
    connections.write_text(f"# src dst\nA.{X} B.{FORCE}\n")
    proc = run_host(host, "--fmu", "A", str(a), "-", "-", "--fmu", "B", str(b), "-", "-",
                    "--connections", str(connections), "--set", f"B.{STIFFNESS}=2",
                    "--get", f"A.{X}", "--get", f"B.{X}", "--get", f"B.{FORCE}", "--steps", "10")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = table(proc.stdout)
    assert len(rows) == 11
    for prev, row in zip(rows, rows[1:]):
        assert row[3] == prev[1]  # B.force is A.x of the previous communication point (Jacobi)


def test_c_host_reports_nan_as_fmi2error(fmu: Path, host: Path, tmp_path: Path) -> None:
    unzipped = extract(fmu, tmp_path / "nan")
    proc = run_host(host, "--fmu", "A", str(unzipped), "-", "-", "--set", f"A.{FORCE}=nan", "--get", f"A.{X}")
    assert proc.returncode == 2 + 3, proc.stdout + proc.stderr
    assert "LOG A Error logStatusError: force = nan is not a finite number" in proc.stdout
    assert "FAILED fmi2SetReal A Error" in proc.stdout


def test_missing_package_is_named(fmu: Path, host: Path, tmp_path: Path) -> None:
    unzipped = extract(fmu, tmp_path / "missing")
    runtime = unzipped / "resources" / "boostsim_runtime.txt"
    runtime.write_text(runtime.read_text() + "require=no_such_package_xyz 1.0\n")
    proc = run_host(host, "--fmu", "A", str(unzipped), "-", "-", "--get", f"A.{X}")
    assert proc.returncode == 1
    assert "LOG A Error" in proc.stdout, proc.stdout
    log = proc.stdout.split("LOG A Error", 1)[1]  # the message spans several lines
    assert "no_such_package_xyz not importable" in log and "needs Python 3." in log, proc.stdout
    assert "FAILED fmi2Instantiate A" in proc.stdout


def test_bootstrap_message_names_version(tmp_path: Path) -> None:
    (tmp_path / embedded.RUNTIME_FILE).write_text("model_identifier=X\npython_version=2.7\n")
    with pytest.raises(ImportError, match="built for Python 2.7"):
        embedded.bootstrap(str(tmp_path))
