"""The CLI as a GNC engineer types it (subprocess): the swap workflow of docs/swap-guidance.md with a
plain pythonfmu guidance (its own names, no units), ``--set`` with units, ``boostsim params``,
statuses and exit codes, ``--version``."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest


HERE = Path(__file__).resolve().parent
BOOSTSIM = str(Path(sys.executable).with_name("boostsim"))


def boostsim(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([BOOSTSIM, *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "COLUMNS": "200"})


@pytest.fixture(scope="module")
def work(build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with build/ (the project's FMUs and systems, as ``boostsim build`` left them: the session's
    build, copied) and MyGuidance.fmu, built with plain pythonfmu."""
    work = tmp_path_factory.mktemp("user")
    shutil.copytree(build_dir, work / "build")
    subprocess.run([str(Path(sys.executable).with_name("pythonfmu")), "build", "-f",
                    str(HERE / "fixtures" / "MyGuidance.py")], cwd=work, check=True, capture_output=True)
    assert (work / "MyGuidance.fmu").is_file()
    return work


def test_version(work: Path):
    r = boostsim("--version", cwd=work)
    assert r.returncode == 0 and r.stdout.startswith("boostsim ")


def test_swap_workflow_with_a_plain_pythonfmu_guidance(work: Path):
    """docs/swap-guidance.md through the CLI: validate the FMU, new-system, validate, run."""
    r = boostsim("validate", "MyGuidance.fmu", cwd=work)
    # pythonfmu 0.7 writes no ModelStructure/InitialUnknowns: fmpy's check of the FMU alone names that
    # (and nothing else); the system built from it validates and flies (docs/swap-guidance.md, step 1)
    problems = [ln for ln in r.stdout.splitlines() if ln.startswith("MyGuidance.fmu: ") and "problem(s)" not in ln]
    assert r.returncode in (0, 1) and all("InitialUnknowns" in p for p in problems), r.stdout + r.stderr
    r = boostsim("new-system", "--guidance", "MyGuidance.fmu", "--map", "theta_T=pitch_cmd", "--map", "cutoff=done",
                 "--map", "h=altitude", "--map", "V_i=speed", "--out", "My.ssp", cwd=work)
    assert r.returncode == 0, r.stderr
    assert (work / "My.ssp").is_file() and "wrote My.ssp" in r.stdout
    r = boostsim("validate", "My.ssp", cwd=work)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "output 'pitch_cmd' (to Vehicle.theta_T) declares no unit: taken as 'rad'" in r.stdout
    assert "My.ssp: valid" in r.stdout
    r = boostsim("run", "My.ssp", "--out", "my_run", "--no-progress", cwd=work)
    assert r.returncode == 0, r.stderr  # a completed simulation, orbit or not
    assert "Traceback" not in r.stderr and "declares no unit" in r.stderr
    s = json.loads((work / "my_run" / "summary.json").read_text())
    assert s["criteria"]["stopped_on_cutoff"]["ok"]  # stopped on Guidance.done, read as the cutoff
    assert s["t_cutoff_s"] is not None and s["stop_reason"].startswith("stop condition Guidance.done")
    assert s["status"] == "orbit" or s["status"].startswith("missed: ")
    assert s["theta_rate_cmd_max_dps"] is not None  # the command is read from Guidance.pitch_cmd
    # the law is crude: the orbit is missed, and --require-orbit says so with exit 3
    r = boostsim("run", "My.ssp", "--out", "my_run2", "--no-progress", "--require-orbit", cwd=work)
    assert s["status"] != "orbit" and r.returncode == 3 and "no orbit: missed:" in r.stderr


def test_new_system_names_what_is_missing(work: Path):
    r = boostsim("new-system", "--guidance", "MyGuidance.fmu", "--out", "Bad.ssp", cwd=work)
    assert r.returncode == 2 and not (work / "Bad.ssp").exists()
    assert "no output 'theta_T' for the contract's theta_T (name yours with --map theta_T=YOUR_NAME)" in r.stderr
    r = boostsim("new-system", "--guidance", "MyGuidance.fmu", "--map", "theta_T=pitch_cmnd", cwd=work)
    assert r.returncode == 2 and "(did you mean pitch_cmd?)" in r.stderr and "Traceback" not in r.stderr


def _set(work: Path, *sets: str, out: str) -> subprocess.CompletedProcess:
    args = [a for s in sets for a in ("--set", s)]
    return boostsim("run", "build/BoostAscent.ssp", "--stop-time", "0.5", "--out", out, "--no-progress", *args,
                    cwd=work)


def test_set_with_units(work: Path):
    r = _set(work, "Vehicle.thrust=1.1e6 lbf", "Guidance.thrust=1.1e6 lbf", "Vehicle.alpha=3 deg",
             "Vehicle.m0=21000 slug", out="units")
    assert r.returncode == 0, r.stderr
    assert "set Vehicle.thrust = 1100000 lbf = 4893043.777 N" in r.stdout
    assert "set Vehicle.alpha = 3 deg = 0.05235987756 rad" in r.stdout
    assert "Vehicle.alpha is changed but Guidance.alpha is not" in r.stderr
    # changed in the truth model only: the guidance's model is now wrong, said once per quantity
    assert "Vehicle.m0 is changed but Guidance.m0 is not" in r.stderr
    assert "Vehicle.thrust is changed but" not in r.stderr
    s = json.loads((work / "units" / "summary.json").read_text())
    assert s["reference"]["m0_slug"] == pytest.approx(21000)
    r = _set(work, "Vehicle.alpha=3deg", "Guidance.alpha=3deg", out="nospace")  # as people type it
    assert r.returncode == 0 and "set Vehicle.alpha = 3 deg = 0.05235987756 rad" in r.stdout, r.stderr
    r = _set(work, "Vehicle.thrust=4448221.6152605", out="si")  # a bare number stays SI
    assert r.returncode == 0 and "set Vehicle.thrust = 4448221.615 N" in r.stdout


@pytest.mark.parametrize("value, message", [
    ("Vehicle.thrust=1e6 lbs", "unknown unit 'lbs' (did you mean lbf?)"),
    ("Vehicle.thrst=1e6", "variable 'thrst' not found in Vehicle.fmu (did you mean thrust"),
    ("Vehicel.thrust=1e6", "unknown component (known: Guidance, Vehicle) (did you mean Vehicle?)"),
    ("Vehicle.thrust=1e6 deg", "unknown unit 'deg'"),
])
def test_bad_set_is_named(work: Path, value: str, message: str):
    r = _set(work, value, out="bad")
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_params_lists_every_parameter(work: Path):
    r = boostsim("params", "build/BoostAscent.ssp", cwd=work)
    assert r.returncode == 0, r.stderr
    for text in ("Vehicle.thrust", "1000000 lbf", "4448221.615 N", "vehicle.ssv", "Guidance.q_max", "575 psf",
                 "mission.ssv"):
        assert text in r.stdout, text
    r = boostsim("params", "build/BoostAscent.ssp", "--filter", "q_mx", cwd=work)
    assert r.returncode == 2 and "did you mean" in r.stderr and "q_max" in r.stderr


def test_validate_verbose_summarises_the_system(work: Path):
    r = boostsim("validate", "--verbose", "build/BoostAscent.ssp", cwd=work)
    assert r.returncode == 0, r.stdout + r.stderr
    for text in ("components (2):", "Guidance: Guidance.fmu", "connections (11):",
                 "Guidance.theta_T [rad] -> Vehicle.theta_T [rad]", "parameter sets (", "resources/vehicle.ssv -> Vehicle",
                 "stop conditions (2):", "Guidance.cutoff", "Vehicle.impact"):
        assert text in r.stdout, text


def test_results_in_paper_units(work: Path):
    r = boostsim("run", "build/BoostAscent.ssp", "--stop-time", "1", "--out", "si", "--no-progress", cwd=work)
    p = boostsim("run", "build/BoostAscent.ssp", "--stop-time", "1", "--out", "paper", "--no-progress",
                 "--units", "paper", cwd=work)
    assert r.returncode == 0 and p.returncode == 0, p.stderr
    import numpy as np

    def read(folder: str) -> tuple[list[str], np.ndarray]:
        path = work / folder / "results.csv"
        header = path.read_text().splitlines()[0].split(",")
        return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)

    (h_si, si), (h_paper, paper) = read("si"), read("paper")
    j = h_si.index("Vehicle.V_i [m/s]")
    assert h_paper[j] == "Vehicle.V_i [ft/s]" and paper[-1, j] == pytest.approx(si[-1, j] / 0.3048, rel=1e-15)
    k = h_si.index("Guidance.theta_T [rad]")
    assert h_paper[k] == "Guidance.theta_T [deg]" and paper[-1, k] == pytest.approx(np.degrees(si[-1, k]), rel=1e-12)
    assert h_paper[0] == "time [s]" and (paper[:, 0] == si[:, 0]).all()


def test_summary_has_si_alongside(work: Path):
    r = boostsim("run", "build/BoostAscent.ssp", "--stop-time", "1", "--out", "sum", "--no-progress", cwd=work)
    assert r.returncode == 0, r.stderr
    s = json.loads((work / "sum" / "summary.json").read_text())
    assert s["si"]["h_cutoff_m"] == pytest.approx(s["h_cutoff_ft"] * 0.3048)
    assert s["si"]["V_cutoff_mps"] == pytest.approx(s["V_cutoff_fps"] * 0.3048)
    assert s["status"] == "missed: no cutoff (stop time)"


def test_no_warning_when_the_value_is_the_other_components(work: Path):
    r = _set(work, "Vehicle.m0=22000 slug", out="same")  # the nominal m0 of both components
    assert r.returncode == 0 and "is changed but" not in r.stderr, r.stderr


def test_new_system_with_the_c_guidance_reaches_orbit(work: Path):
    """An FMU with the contract's names needs no --map; GuidanceC's table keeps the FMU's start values."""
    r = boostsim("new-system", "--guidance", "build/GuidanceC.fmu", "--out", "C.ssp", cwd=work)
    assert r.returncode == 0, r.stderr
    r = boostsim("run", "C.ssp", "--out", "c_run", "--no-progress", "--require-orbit", cwd=work)
    assert r.returncode == 0, r.stderr
    assert json.loads((work / "c_run" / "summary.json").read_text())["status"] == "orbit"
