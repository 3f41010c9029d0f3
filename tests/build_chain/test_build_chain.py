"""Build chain: fixture FMU validates, simulates in fmpy, runs in a plain C host (clean env)."""
from __future__ import annotations

import datetime as dt
import math
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from boostsim.build import build_python_fmu, stable_guid, validate
from fmus.common import embedded
from support.chost import extract, run_host, table

HERE = Path(__file__).parent
FIXTURE = HERE / "fixtures" / "fixture_fmu.py"
# value references of the fixture (declaration order)
FORCE, MASS, STIFFNESS, X, V, X_FT, ENERGY = range(7)
STAMP = dt.datetime(2024, 1, 1, tzinfo=dt.timezone.utc)


@pytest.fixture(scope="module")
def fmu(tmp_path_factory) -> Path:
    return build_python_fmu(FIXTURE, tmp_path_factory.mktemp("fmu"), timestamp=STAMP)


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


def private_package(fmu: Path) -> str:
    return zipfile.ZipFile(fmu).read("resources/slavemodule.txt").decode().removesuffix("_entry")


def test_archive_content(fmu: Path) -> None:
    names = zipfile.ZipFile(fmu).namelist()
    assert "binaries/linux64/Fixture.so" in names and "binaries/linux64/pythonfmu-export.so" in names
    private = private_package(fmu)
    assert private.startswith("boostsim_Fixture_")
    # the embedded code lives under the private name only: no top-level fmus/ or pythonfmu/ packages
    assert f"resources/{private}/fmus/common/units.py" in names and f"resources/{private}/pythonfmu/fmi2slave.py" in names
    assert not any(n.startswith(("resources/fmus/", "resources/pythonfmu/")) for n in names)
    assert not any("__pycache__" in n or "guidance_c" in n or n.endswith(".pyc") for n in names)
    adapter = zipfile.ZipFile(fmu).read(f"resources/{private}/fmus/common/adapter.py").decode()
    assert f"from {private}.pythonfmu import" in adapter and "\nfrom pythonfmu" not in adapter


def test_no_build_machine_path_inside(fmu: Path) -> None:
    """Nothing in the FMU names this checkout, its venv or the interpreter that built it."""
    import sys

    markers = {str(HERE.parents[1]), sys.prefix, sys.base_prefix, str(Path(sys.executable).parent)}
    with zipfile.ZipFile(fmu) as zf:
        for name in zf.namelist():
            data = zf.read(name)
            for marker in markers:
                assert marker.encode() not in data, (name, marker)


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
    entry = unzipped / "resources" / (private_package(fmu) + "_entry.py")
    entry.write_text(entry.read_text().replace("('numpy',)", "('numpy', 'no_such_package_xyz')"))
    proc = run_host(host, "--fmu", "A", str(unzipped), "-", "-", "--get", f"A.{X}")
    assert proc.returncode == 1
    assert "LOG A Error" in proc.stdout, proc.stdout
    log = proc.stdout.split("LOG A Error", 1)[1]  # the message spans several lines
    assert "no_such_package_xyz not importable" in log and "needs CPython 3.10-3.13" in log, proc.stdout
    assert "found as: python3 on PATH" in log, proc.stdout
    assert "FAILED fmi2Instantiate A" in proc.stdout


def test_bootstrap_names_a_missing_package(tmp_path: Path) -> None:
    with pytest.raises(ImportError, match="no_such_package_xyz not importable .* needs CPython 3.10-3.13"):
        embedded.bootstrap(str(tmp_path), "X", ("no_such_package_xyz",), {})


# -- isolation: an FMU runs the code it carries ----------------------------------------------------
def with_edited_file(fmu: Path, dest: Path, member: str, old: str, new: str) -> Path:
    """A copy of ``fmu`` with ``old`` replaced by ``new`` in the archive member ``member``."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest, "w") as out:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == member:
                assert old.encode() in data, (member, old)
                data = data.replace(old.encode(), new.encode())
            out.writestr(item, data)
    return dest


def simulate_x_ft(fmu: Path, tmp_path: Path) -> list[float]:
    """``x`` and ``x_ft`` after 0.5 s, from the ``fmpy simulate`` command (a process of its own)."""
    import sys

    fmpy_cli = Path(sys.executable).with_name("fmpy")
    out = tmp_path / f"{fmu.stem}-{abs(hash(str(fmu)))}.csv"
    proc = subprocess.run([str(fmpy_cli), "simulate", str(fmu), "--stop-time", "0.5", "--step-size", "0.1",
                           "--output-variables", "x", "x_ft", "--output-file", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    last = out.read_text().strip().splitlines()[-1].split(",")
    return [float(last[1]), float(last[2])]


def test_fmu_runs_its_embedded_code_not_the_checkout(fmu: Path, tmp_path: Path) -> None:
    """Editing the *embedded* fmus/common/units.py (FT = 1 m) changes what the FMU computes, although this
    checkout's fmus package (with FT = 0.3048 m) is importable in the simulating process."""
    from fmus.common.units import FT

    member = f"resources/{private_package(fmu)}/fmus/common/units.py"
    edited = with_edited_file(fmu, tmp_path / "Fixture.fmu", member, "FT = 0.3048", "FT = 1.0")
    x, x_ft = simulate_x_ft(fmu, tmp_path)
    assert x_ft == pytest.approx(x / FT, rel=1e-12)
    x2, x2_ft = simulate_x_ft(edited, tmp_path)
    assert x2 == x and x2_ft == x2  # the edited FMU's own constant


def test_two_builds_of_one_model_run_their_own_code_in_one_process(fmu: Path, tmp_path: Path) -> None:
    """Two different builds of Fixture.fmu (one from a copy of fmus/ with FT = 1 m) in one process."""
    from fmpy import simulate_fmu

    import fmus

    package = tmp_path / "src" / "fmus"
    shutil.copytree(Path(fmus.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    units = package / "common" / "units.py"
    units.write_text(units.read_text().replace("FT = 0.3048", "FT = 1.0"))
    other = build_python_fmu(FIXTURE, tmp_path / "other", package_root=package, timestamp=STAMP)
    assert private_package(other) != private_package(fmu)
    results = [simulate_fmu(str(f), stop_time=0.5, step_size=0.1, output=["x", "x_ft"])[-1] for f in (fmu, other, fmu)]
    assert results[0]["x_ft"] == pytest.approx(results[0]["x"] / 0.3048, rel=1e-12)
    assert results[1]["x_ft"] == results[1]["x"]
    assert results[2]["x_ft"] == results[0]["x_ft"]  # the first build still runs its own code


def test_wrong_guid_is_refused_naming_both(fmu: Path, host: Path, tmp_path: Path) -> None:
    from fmpy import read_model_description
    from fmpy.fmi1 import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    wrong = "{00000000-0000-0000-0000-000000000000}"
    guid = read_model_description(str(fmu)).guid
    messages: list[tuple[int, str]] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append((status, msg.decode())))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    slave = FMU2Slave(guid=wrong, unzipDirectory=str(extract(fmu, tmp_path / "g")), modelIdentifier="Fixture",
                      instanceName="wrong")
    with pytest.raises(Exception, match="instantiate"):
        slave.instantiate(callbacks=callbacks)
    assert any(status == 3 and wrong in text and guid in text and "GUID mismatch" in text
               for status, text in messages), messages
    # the same in the C host (GUID given on its command line)
    proc = run_host(host, "--fmu", "A", str(tmp_path / "g"), "Fixture", wrong, "--get", f"A.{X}")
    assert proc.returncode == 1 and "FAILED fmi2Instantiate A" in proc.stdout
    assert f"GUID mismatch: the host passed {wrong} but this FMU's binary was built for {guid}" in proc.stdout


def test_nothing_under_fmus_imports_the_build_chain() -> None:
    """The build chain (boostsim.build, boostsim.build_c, boostsim.ssp_package) lives in boostsim/; the
    sources the FMUs are made of import none of it (nor anything else of boostsim)."""
    import ast

    import fmus

    offenders = []
    for path in Path(fmus.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in ("boostsim", "setuptools")
                          or n.startswith("pythonfmu.builder")]
    assert not offenders, offenders
