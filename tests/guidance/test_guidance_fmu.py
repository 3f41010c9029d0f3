"""Guidance.fmu (pythonfmu adapter over fmus/guidance/computer.py): validation, descriptions,
fmi2Error on NaN input, the plain C host with an empty environment, and the published interface
contract docs/guidance-icd.md (its variable table against the modelDescription, both ways).

The FMU is built once per session (about a second).
"""
from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import pytest

from boostsim.build import validate
from support.chost import extract

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "fmus" / "guidance" / "guidance_fmu.py"
ICD = REPO / "docs" / "guidance-icd.md"
ICD_COLUMNS = ("name", "causality", "type", "unit", "display unit", "default", "range", "required", "description")


@pytest.fixture(scope="session")
def guidance_fmu(build_dir: Path) -> Path:
    return build_dir / "Guidance.fmu"


@pytest.fixture(scope="session")
def md(guidance_fmu: Path):
    from fmpy import read_model_description

    return read_model_description(str(guidance_fmu))


@pytest.fixture(scope="session")
def variables(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def pad_inputs() -> dict[str, float]:
    """Navigation of the vehicle at rest on the equatorial pad (SI), from the vehicle model."""
    from fmus.vehicle.dynamics import Vehicle

    o = Vehicle().observe()
    return {"h": o.altitude, "V_i": o.v_inertial, "gamma_i": o.gamma_inertial, "V_e": o.v_earth,
            "gamma_e": o.gamma_earth, "m": o.mass, "q": o.dynamic_pressure, "h_dot": o.h_dot,
            "V_i_dot": o.v_inertial_dot}


# ---------------------------------------------------------------------------------------------
# modelDescription
# ---------------------------------------------------------------------------------------------
def test_validates_with_zero_problems(guidance_fmu: Path) -> None:
    assert validate(guidance_fmu) == []


def test_every_variable_has_a_description(md) -> None:
    missing = [v.name for v in md.modelVariables if not (v.description or "").strip()]
    assert missing == []
    assert md.description and md.coSimulation is not None


def test_contract_outputs_and_units(variables) -> None:
    """The MUST outputs of the contract, in SI units with the paper's display units."""
    assert (variables["theta_T"].type, variables["theta_T"].unit, variables["theta_T"].displayUnit) == ("Real", "rad", "deg")
    assert (variables["throttle"].type, variables["throttle"].unit) == ("Real", "1")
    assert variables["cutoff"].type == "Boolean"
    for name in ("theta_T", "throttle", "cutoff"):
        assert variables[name].causality == "output"
    for name in ("h", "V_i", "gamma_i", "m", "q", "h_dot", "V_i_dot"):
        assert variables[name].causality == "input"


# ---------------------------------------------------------------------------------------------
# FMI behaviour through fmpy
# ---------------------------------------------------------------------------------------------
class Slave:
    """An instantiated Guidance.fmu with a logger that records (status, message)."""

    def __init__(self, fmu: Path, md, tmp: Path, name: str) -> None:
        from fmpy import calloc, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self.messages: list[tuple[int, str]] = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}

        def logger(env, instance, status, category, message):
            self.messages.append((status, message.decode()))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=str(extract(fmu, tmp / name)),
                               modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks)  # loggingOn=False: errors still reach the logger
        self.slave.setupExperiment(startTime=0.0)

    def set(self, **values: float) -> None:
        self.slave.setReal([self.vr[k] for k in values], list(values.values()))

    def real(self, *names: str) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in names])

    def close(self) -> None:
        self.slave.freeInstance()


def test_nan_input_is_fmi2error_naming_the_input(guidance_fmu: Path, md, tmp_path: Path) -> None:
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2Error

    g = Slave(guidance_fmu, md, tmp_path, "nan")
    try:
        g.set(**pad_inputs())
        g.slave.enterInitializationMode()
        g.slave.exitInitializationMode()
        theta_before = g.real("theta_T")[0]
        for name in ("V_i", "m"):
            with pytest.raises(FMICallException) as info:
                g.set(**{name: math.nan})
            assert info.value.status == fmi2Error
            assert any(status == fmi2Error and name in text and "nan" in text for status, text in g.messages), g.messages
        # the instance survives: the rejected value was not taken, stepping continues
        g.slave.doStep(0.0, 0.1)
        theta, throttle = g.real("theta_T", "throttle")
        assert theta == pytest.approx(theta_before) and throttle == 1.0
    finally:
        g.close()


def test_commands_after_exit_initialization_and_after_a_step(guidance_fmu: Path, md, tmp_path: Path) -> None:
    """Timing of the contract: commands for t = 0 exist after exitInitializationMode; the outputs
    after doStep(t, h) are computed from the inputs set before it (sampled at t)."""
    g = Slave(guidance_fmu, md, tmp_path, "timing")
    try:
        pad = pad_inputs()
        g.set(**pad)
        g.slave.enterInitializationMode()
        g.slave.exitInitializationMode()
        theta0, throttle0, h1 = g.real("theta_T", "throttle", "h1")
        assert -0.21 < theta0 < 1.31 and throttle0 == 1.0 and h1 > 0.0  # a plan exists at t = 0
        phase, events = g.slave.getInteger([g.vr["phase"], g.vr["events"]])
        assert phase == 1 and events >= 0
        # inputs changed before doStep(0, h) are what the outputs after it are computed from
        g.set(V_i=pad["V_i"] + 40.0, h=100.0, h_dot=20.0, V_i_dot=8.0, q=900.0)
        g.slave.doStep(0.0, 0.1)
        h_des = g.real("h_des")[0]
        v0, h0, hp0, v1 = g.real("profile_v0", "profile_h0", "profile_hp0", "profile_v1")
        assert v0 == pytest.approx(pad["V_i"]) and v1 > v0
        assert 0.0 < h_des < 2_000.0  # 40 m/s into the climb, not the pad's 0
        assert not g.slave.getBoolean([g.vr["cutoff"]])[0]
        g.slave.terminate()
    finally:
        g.close()


def test_cutoff_latches_throttle_zero(guidance_fmu: Path, md, tmp_path: Path) -> None:
    g = Slave(guidance_fmu, md, tmp_path, "cutoff")
    try:
        pad = pad_inputs()
        g.set(**pad)
        g.slave.enterInitializationMode()
        g.slave.exitInitializationMode()
        vf = g.real("v_final")[0]
        g.set(V_i=vf + 1.0, h=121_000.0, m=0.1 * pad["m"])
        g.slave.doStep(0.0, 0.1)
        assert g.slave.getBoolean([g.vr["cutoff"]])[0]
        assert g.real("throttle")[0] == 0.0 and g.slave.getInteger([g.vr["phase"]])[0] == 4
        frozen = g.real("theta_T", "h_des", "J_predicted")
        g.set(V_i=pad["V_i"])  # whatever comes next: outputs frozen, cutoff stays true
        g.slave.doStep(0.1, 0.1)
        assert g.slave.getBoolean([g.vr["cutoff"]])[0] and g.real("theta_T", "h_des", "J_predicted") == frozen
    finally:
        g.close()


# ---------------------------------------------------------------------------------------------
# plain C host, empty environment
# ---------------------------------------------------------------------------------------------
def test_runs_in_c_host_with_clean_environment(guidance_fmu: Path, md, host: Path, tmp_path: Path) -> None:
    unzipped = extract(guidance_fmu, tmp_path / "chost")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [str(host), "--fmu", "G", str(unzipped), "-", "-"]
    for name, value in pad_inputs().items():
        args += ["--set", f"G.{vr[name]}={value!r}"]
    outputs = [f"G.{vr['theta_T']}", f"G.{vr['throttle']}", f"G.{vr['h_des']}", f"G.{vr['J_initial']}",
               f"G.i{vr['phase']}", f"G.i{vr['events']}", f"G.b{vr['cutoff']}"]
    for ref in outputs:
        args += ["--get", ref]
    args += ["--step", "0.1", "--steps", "5"]
    # empty environment but PATH = this venv's bin/: the shim takes "python3 on PATH" (docs/third-party.md)
    import sys

    proc = subprocess.run(args, env={"PATH": str(Path(sys.executable).parent)}, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = []
    for line in proc.stdout.splitlines():
        try:
            rows.append([float(x) for x in line.split()])
        except ValueError:
            continue
    rows = [r for r in rows if r]
    assert len(rows) == 6 and rows[-1][0] == pytest.approx(0.5)
    lo, hi = md_start(md, "theta_min"), md_start(md, "theta_max")
    for _, theta, throttle, h_des, j0, phase, events, cutoff in rows:
        assert all(math.isfinite(x) for x in (theta, throttle, h_des, j0))
        assert lo <= theta <= hi and throttle == 1.0
        assert 0.05 < j0 < 0.2 and phase == 1 and cutoff == 0 and events >= 0


def md_start(md, name: str) -> float:
    return float(next(v for v in md.modelVariables if v.name == name).start)


# ---------------------------------------------------------------------------------------------
# docs/guidance-icd.md <-> modelDescription
# ---------------------------------------------------------------------------------------------
def icd_table() -> dict[str, dict[str, str]]:
    """The ICD's variable table: the Markdown table whose header starts with the ICD columns."""
    lines = ICD.read_text(encoding="utf-8").splitlines()
    cells = lambda line: [c.strip().strip("`") for c in line.strip().strip("|").split("|")]  # noqa: E731
    for i, line in enumerate(lines):
        if line.lstrip().startswith("|") and tuple(c.lower() for c in cells(line)) == ICD_COLUMNS:
            break
    else:
        raise AssertionError(f"{ICD}: no table with columns {' | '.join(ICD_COLUMNS)}")
    assert re.fullmatch(r"\|?\s*:?-+:?\s*(\|\s*:?-+:?\s*)+\|?", lines[i + 1].strip()), "header separator"
    rows: dict[str, dict[str, str]] = {}
    for line in lines[i + 2:]:
        if not line.lstrip().startswith("|"):
            break
        row = dict(zip(ICD_COLUMNS, cells(line)))
        assert len(cells(line)) == len(ICD_COLUMNS), line
        assert row["name"] not in rows, f"{row['name']} listed twice"
        rows[row["name"]] = row
    return rows


def _norm(value) -> str:
    return "-" if value in (None, "", "-") else str(value)


def test_icd_table_matches_model_description_both_ways(md) -> None:
    icd = icd_table()
    fmu = {v.name: v for v in md.modelVariables}
    assert sorted(set(fmu) - set(icd)) == [], "in Guidance.fmu but not in docs/guidance-icd.md"
    assert sorted(set(icd) - set(fmu)) == [], "in docs/guidance-icd.md but not in Guidance.fmu"
    for name, v in fmu.items():
        row = icd[name]
        got = (row["causality"], row["type"], _norm(row["unit"]), _norm(row["display unit"]))
        assert got == (v.causality, v.type, _norm(v.unit), _norm(v.displayUnit)), name
        assert row["required"] in ("yes", "no"), name
        assert row["description"], name


def test_icd_required_entries(md) -> None:
    icd = icd_table()
    for name in ("theta_T", "throttle", "cutoff"):  # MUST outputs of a replacement FMU
        assert icd[name]["required"] == "yes"
    for name, row in icd.items():
        if row["causality"] == "parameter":
            assert row["required"] == "no", f"{name}: parameters have defaults"
    # the defaults in the ICD are those of the FMU (SI, as written in the table)
    fmu = {v.name: v for v in md.modelVariables}
    for name, row in icd.items():
        if row["causality"] != "parameter" or row["default"] in ("", "-"):
            continue
        default = fmu[name].start
        if fmu[name].type == "Boolean":
            assert row["default"].lower() == str(default).lower(), name
        else:
            assert float(row["default"].split()[0]) == pytest.approx(float(default), rel=1e-3), name


def test_invalid_parameters_fail_exit_initialization(guidance_fmu: Path, md, tmp_path: Path) -> None:
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2Error

    g = Slave(guidance_fmu, md, tmp_path, "badparam")
    try:
        g.set(**pad_inputs())
        g.set(theta_max=-0.3)  # below theta_min = -11.5 deg
        g.slave.enterInitializationMode()
        with pytest.raises(FMICallException) as info:
            g.slave.exitInitializationMode()
        assert info.value.status == fmi2Error
        assert any(status == fmi2Error and "theta_max" in text for status, text in g.messages), g.messages
    finally:
        g.close()


def test_steps_before_any_input_hold_the_initial_command_then_plan(guidance_fmu: Path, md, tmp_path: Path) -> None:
    """A host that exchanges only after each step (fmpy's simulate_ssp): exitInitializationMode and
    doStep(0, h) see the inputs' start values (m = 0). No plan, the initial command held, one event 5;
    the first step with a vehicle state plans from it, with the command a fresh instance gives."""
    g, fresh = Slave(guidance_fmu, md, tmp_path, "late"), Slave(guidance_fmu, md, tmp_path, "fresh")
    try:
        g.slave.enterInitializationMode()
        g.slave.exitInitializationMode()
        g.slave.doStep(0.0, 0.1)
        theta, throttle, h1 = g.real("theta_T", "throttle", "h1")
        assert theta == pytest.approx(md_start(md, "theta_max"), rel=1e-15) and (throttle, h1) == (1.0, 0.0)
        assert g.slave.getInteger([g.vr["events"], g.vr["last_event"], g.vr["phase"]]) == [1, 5, 1]
        assert any("not a vehicle state" in m for _, m in g.messages)
        g.set(**pad_inputs())
        g.slave.doStep(0.1, 0.1)
        fresh.set(**pad_inputs())
        fresh.slave.enterInitializationMode()
        fresh.slave.exitInitializationMode()
        names = ("theta_T", "throttle", "h1", "h1p", "J_predicted", "J_initial", "h_des")
        assert g.real(*names) == fresh.real(*names) and g.real("h1")[0] > 0.0
        assert g.slave.getInteger([g.vr["events"]]) == [1]  # one event for the episode, none for the plan
    finally:
        g.close()
        fresh.close()
