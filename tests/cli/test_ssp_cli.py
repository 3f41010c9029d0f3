"""BoostAscent SSP (schema, semantics, parameter sets), .ssp packaging, the boostsim CLI and the mission summary."""
from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from boostsim import build_all, mission
from boostsim.cli import main
from boostsim.ssp_package import PackageError, package_ssp
from orchestrator.overrides import start_values
from orchestrator.ssp import parse_xml, schema_problems

ROOT = Path(__file__).resolve().parents[2]
SSP_DIR = ROOT / "ssp"
SSD = SSP_DIR / "BoostAscent.ssd"
_spec = importlib.util.spec_from_file_location("boostsim_ssp_generate", SSP_DIR / "generate.py")
generate = importlib.util.module_from_spec(_spec)  # ssp/generate.py
_spec.loader.exec_module(generate)

FT, PSF = 0.3048, 4.4482216152605 / 0.3048**2
NAVIGATION = ("h", "V_i", "gamma_i", "V_e", "gamma_e", "m", "q", "h_dot", "V_i_dot")


def stage(directory: Path, build_dir: Path, edit=None) -> Path:
    """ssp/ sources and the FMUs in one folder (optionally with an edited .ssd)."""
    directory.mkdir(parents=True, exist_ok=True)
    for f in list(SSP_DIR.glob("*.ssv")) + [build_dir / "Vehicle.fmu", build_dir / "Guidance.fmu"]:
        shutil.copy(f, directory / f.name)
    text = SSD.read_text()
    if edit is not None:
        text = edit(text)
    (directory / SSD.name).write_text(text)
    return directory / SSD.name


# -- the system description -------------------------------------------------------------------------
def test_ssd_and_ssv_conform_to_the_ssp_schemas():
    tree = parse_xml(SSD)
    assert schema_problems(tree, "SystemStructureDescription.xsd", SSD.name) == []
    assert tree.getroot().get("generationTool").startswith("boostsim ")
    for ssv in (SSP_DIR / f for f in generate.SETS):
        assert schema_problems(parse_xml(ssv), "SystemStructureParameterValues.xsd", ssv.name) == [], ssv


def test_semantic_validation_has_no_problems(tmp_path: Path, build_dir: Path, ssp: Path):
    assert orchestrator.validate(stage(tmp_path, build_dir)) == []
    assert orchestrator.validate(ssp) == []


def test_structure_connections_units_and_experiment(ssp: Path):
    with orchestrator.load(ssp) as system:
        assert list(system.components) == ["Guidance", "Vehicle"]
        conns = {(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in system.connections}
        assert conns == {("Vehicle", n, "Guidance", n) for n in NAVIGATION} | \
            {("Guidance", "theta_T", "Vehicle", "theta_T"), ("Guidance", "throttle", "Vehicle", "throttle")}
        for comp in system.components.values():
            md_vars = {v.name: v for v in system.model_descriptions[comp.name].modelVariables}
            for c in comp.connectors.values():
                if c.type == "Real":
                    assert c.unit is not None and c.unit == md_vars[c.name].unit, (comp.name, c.name)
                    assert c.unit in system.units
        for unit in ("ft", "ft/s", "lbf", "slug", "psf", "deg", "ft2", "slug/ft3", "1/ft", "rad/ft"):
            assert unit in system.units
        assert system.units["psf"].factor == pytest.approx(PSF, rel=1e-15)
        assert (system.start_time, system.stop_time, system.step_size) == (0.0, 400.0, 0.1)
        assert system.algorithm == "gauss-seidel" and system.order == ["Guidance", "Vehicle"]
        assert [(s.component, s.variable) for s in system.stop_conditions] == [("Guidance", "cutoff"),
                                                                               ("Vehicle", "impact")]


def test_parameter_sets_match_the_python_defaults(ssp: Path):
    """Drift guard: the .ssv values (paper units, converted by the orchestrator) equal the calibration."""
    defaults = generate.python_defaults()
    with orchestrator.load(ssp) as system:
        applied = start_values(system)
        seen = set()
        for comp, name, value in applied:
            want = defaults[comp][name]
            if isinstance(want, float):
                assert value == pytest.approx(want, rel=generate.REL_TOL, abs=1e-300), f"{comp}.{name}"
            else:
                assert value == want, f"{comp}.{name}"
            seen.add((comp, name))
        for comp, md in system.model_descriptions.items():  # every parameter has a value in a set
            params = {v.name for v in md.modelVariables if v.causality == "parameter"}
            missing, extra = params - {n for c, n in seen if c == comp}, {n for c, n in seen if c == comp} - params
            assert not missing and not extra, f"{comp}: parameters without a set {sorted(missing)}, " \
                f"set values without a parameter {sorted(extra)}: run python ssp/generate.py"
    assert generate.drift() == [], "run python ssp/generate.py"


def test_ssv_values_are_si_with_the_paper_value_in_the_description(ssp: Path):
    """SI values (what engines that ignore SSP units read), the paper's value and unit in [brackets]."""
    text = (SSP_DIR / "mission.ssv").read_text()
    assert f'<ssv:Real value="{575 * PSF!r}" unit="Pa"/>' in text and 'value="121920" unit="m"' in text
    assert "[575 psf]" in text and "[400000 ft]" in text
    with orchestrator.load(ssp) as system:
        values = {(c, n): v for c, n, v in start_values(system)}
    assert values[("Guidance", "q_max")] == 575 * PSF
    assert values[("Guidance", "h_final")] == 400_000 * FT
    assert values[("Vehicle", "alpha")] == pytest.approx(math.radians(2.0), rel=1e-14)


# -- packaging ----------------------------------------------------------------------------------------
def test_ssp_packaging_is_deterministic_and_loadable(tmp_path: Path, build_dir: Path, ssp: Path):
    fmus = {"Vehicle.fmu": build_dir / "Vehicle.fmu", "Guidance.fmu": build_dir / "Guidance.fmu"}
    folder = tmp_path / "system"  # a folder with one .ssd (ssp/ may hold other systems' files too)
    folder.mkdir()
    for f in [SSD.name, *generate.SETS]:
        shutil.copy(SSP_DIR / f, folder / f)
    a = package_ssp(folder, fmus, tmp_path / "a.ssp")
    b = package_ssp(SSD, fmus, tmp_path / "sub" / "b.ssp")
    assert a.read_bytes() == b.read_bytes() == ssp.read_bytes()
    with zipfile.ZipFile(a) as zf:
        names = zf.namelist()
        assert names == sorted(names) and names[0] == "SystemStructure.ssd"
        assert {"resources/Vehicle.fmu", "resources/Guidance.fmu", "resources/mission.ssv"} <= set(names)
        assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in zf.infolist())
        text = zf.read("SystemStructure.ssd").decode()
        assert 'source="resources/Guidance.fmu"' in text and 'source="resources/vehicle.ssv"' in text
    with orchestrator.load(a) as system:
        assert system.components["Vehicle"].fmu_path.name == "Vehicle.fmu"


def test_packaging_reports_missing_and_extra_fmus(tmp_path: Path, build_dir: Path):
    with pytest.raises(PackageError, match="Guidance.fmu"):
        package_ssp(SSD, {"Vehicle.fmu": build_dir / "Vehicle.fmu"}, tmp_path / "x.ssp")
    with pytest.raises(PackageError, match="Other.fmu"):
        package_ssp(SSD, {"Vehicle.fmu": build_dir / "Vehicle.fmu", "Guidance.fmu": build_dir / "Guidance.fmu",
                              "Other.fmu": build_dir / "Vehicle.fmu"}, tmp_path / "x.ssp")
    assert not (tmp_path / "x.ssp").exists()


def test_build_skips_unchanged_targets(tmp_path: Path, build_dir: Path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "A.txt").write_text("one")
    calls: list[str] = []

    def copy(name):
        def make(out: Path, deps: dict) -> Path:
            calls.append(name)
            shutil.copy(build_dir / name, out / name)
            return out / name
        return make

    sys_dir = tmp_path / "ssp"
    shutil.copytree(SSP_DIR, sys_dir, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
    registry = [build_all.Target("Vehicle.fmu", inputs=lambda: [src / "A.txt"], make=copy("Vehicle.fmu")),
                build_all.Target("Guidance.fmu", inputs=lambda: [], make=copy("Guidance.fmu")),
                build_all.ssp_target("BoostAscent.ssp", sys_dir / "BoostAscent.ssd",
                                     {"Vehicle.fmu": "Vehicle.fmu", "Guidance.fmu": "Guidance.fmu"})]
    out = tmp_path / "build"
    built = lambda: {o.name for o in build_all.build(out, registry=registry) if o.built}  # noqa: E731
    assert built() == {"Vehicle.fmu", "Guidance.fmu", "BoostAscent.ssp"}
    assert built() == set()
    (src / "A.txt").write_text("two")  # a source changed: rebuild it; same output -> the SSP stays
    assert built() == {"Vehicle.fmu"}
    (sys_dir / "mission.ssv").write_text((sys_dir / "mission.ssv").read_text().replace('"27531.14891369311"', '"24000"'))
    assert built() == {"BoostAscent.ssp"}
    (out / "Guidance.fmu").write_bytes(b"tampered")
    assert "Guidance.fmu" in built()
    assert calls.count("Vehicle.fmu") == 2


# -- CLI ------------------------------------------------------------------------------------------
def broken_ssp(tmp_path: Path, build_dir: Path) -> Path:
    ssd = stage(tmp_path / "broken", build_dir, lambda t: t.replace('startConnector="q" endElement="Guidance"',
                                                                      'startConnector="qq" endElement="Guidance"'))
    return package_ssp(ssd, {"Vehicle.fmu": build_dir / "Vehicle.fmu", "Guidance.fmu": build_dir / "Guidance.fmu"},
                       tmp_path / "broken.ssp")


def test_validate_exit_codes(tmp_path: Path, build_dir: Path, ssp: Path, capsys):
    assert main(["validate", str(ssp)]) == 0
    assert main(["validate", str(build_dir / "Vehicle.fmu")]) == 0
    capsys.readouterr()
    assert main(["validate", str(broken_ssp(tmp_path, build_dir))]) == 1
    out = capsys.readouterr().out
    assert "qq" in out and "1 problem" in out
    assert main(["validate", str(tmp_path / "nothere.ssp")]) == 2
    assert "nothere.ssp" in capsys.readouterr().err


def test_cli_build_is_incremental_and_plain_run_uses_it(tmp_path: Path, build_dir: Path, capsys):
    assert main(["build", "--out", str(build_dir)]) == 0
    out = capsys.readouterr().out
    from boostsim.build_all import TARGETS

    assert out.count("up to date") == len(TARGETS) and "built" not in out
    assert main(["run", "--build-dir", str(build_dir), "--stop-time", "0.5", "--out", str(tmp_path),
                 "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "built" not in out and (tmp_path / "results.csv").is_file() and (tmp_path / "summary.json").is_file()


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        header = next(csv.reader(f))
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def test_short_run_writes_results_and_summary(tmp_path: Path, ssp: Path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(ssp), "--stop-time", "5", "--out", str(out), "--no-progress"]) == 0
    header, data = read_csv(out / "results.csv")
    assert header[0] == "time [s]"
    for col in ("Vehicle.h [m]", "Vehicle.q [Pa]", "Guidance.theta_T [rad]", "Guidance.cutoff", "Vehicle.impact"):
        assert col in header
    assert data.shape[0] == 51 and data[-1, 0] == pytest.approx(5.0)
    summary = json.loads((out / "summary.json").read_text())
    assert set(mission.KEYS) <= set(summary)
    assert summary["status"] == "missed: no cutoff (stop time)" and summary["t_cutoff_s"] is None
    assert summary["steps"] == 50 and summary["h_cutoff_ft"] > 0
    assert summary["reference"] == {"m0_slug": pytest.approx(generate.python_defaults()["Vehicle"]["m0"] / 14.59390293720636),
                                    "h_final_ft": pytest.approx(400_000), "q_max_limit_psf": pytest.approx(575),
                                    "targets_from": "Guidance parameters", "run_status": "ok"}
    assert set(summary["criteria"]) == {"stopped_on_cutoff", "altitude_error_ft", "gamma_i_deg", "perigee_ft", "q_max_psf"}
    assert "missed: no cutoff" in capsys.readouterr().out


def test_set_override_lands(tmp_path: Path, ssp: Path):
    runs = {}
    for label, extra in (("default", []), ("alpha", ["--set", "Vehicle.alpha=0.1"])):
        out = tmp_path / label
        assert main(["run", str(ssp), "--stop-time", "1", "--out", str(out), "--no-progress", "--format", "npz",
                     *extra]) == 0
        runs[label] = np.load(out / "results.npz")
    lift_default, lift_alpha = runs["default"]["Vehicle.L"][-1], runs["alpha"]["Vehicle.L"][-1]
    assert lift_alpha > 1.5 * lift_default > 0  # more angle of attack, more lift
    with orchestrator.load(ssp) as system:
        used = mission.used_parameters(system, ["Vehicle.alpha=0.1", "Guidance.q_max=30000"])
    assert used["Vehicle.alpha"] == 0.1 and used["Guidance.alpha"] == pytest.approx(math.radians(2))
    assert used["Guidance.q_max"] == 30000.0


@pytest.mark.parametrize("args, culprit", [
    (["--set", "Vehicle.alpha=abc"], "Vehicle.alpha"),
    (["--set", "Vehicle.nonexistent=1"], "nonexistent"),
    (["--set", "Rocket.alpha=1"], "Rocket.alpha"),
    (["--step", "-1"], "step size"),
    (["--step", "abc"], "--step"),
])
def test_bad_run_options_exit_2_with_one_line(tmp_path: Path, ssp: Path, capsys, args, culprit):
    code = call(["run", str(ssp), "--out", str(tmp_path / "o"), "--no-progress", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and culprit in err[0] and "Traceback" not in err[0], err
    assert not (tmp_path / "o" / "results.csv").exists()


def call(argv: list[str]) -> int:
    """main(), with argparse's SystemExit turned into its exit code."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


def test_missing_and_malformed_systems_exit_2(tmp_path: Path, build_dir: Path, capsys):
    assert main(["run", str(tmp_path / "missing.ssp")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.ssp" in err[0]
    ssd = stage(tmp_path / "bad", build_dir, lambda t: t.replace("</ssd:System>", "</ssd:Sys>"))
    assert main(["run", str(ssd)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "BoostAscent.ssd" in err[0] and "malformed XML" in err[0]


def test_console_script_no_traceback(tmp_path: Path, ssp: Path):
    exe = Path(sys.executable).with_name("boostsim")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "boostsim.cli"]
    p = subprocess.run(cmd + ["run", str(ssp), "--set", "Vehicle.alpha=x", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip() == "error: override 'Vehicle.alpha': value 'x' is not a valid Real"


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the guidance plans from a 1e299 m altitude first
def test_fmu_error_mid_run_exit_1_with_partial_results(tmp_path: Path, build_dir: Path, capsys):
    """Altitude scaled by 1e308 on its way to the guidance: finite on the pad, inf once airborne, and
    Guidance rejects the non-finite input (fmi2Error) a few steps into the flight."""
    ssd = stage(tmp_path / "sys", build_dir, lambda t: t.replace(
        '<ssd:Connection startElement="Vehicle" startConnector="h" endElement="Guidance" endConnector="h"/>',
        '<ssd:Connection startElement="Vehicle" startConnector="h" endElement="Guidance" endConnector="h">'
        '<ssc:LinearTransformation factor="1e308"/></ssd:Connection>'))
    out = tmp_path / "out"
    with np.errstate(over="ignore"):
        code = main(["run", str(ssd), "--stop-time", "20", "--out", str(out), "--no-progress"])
    assert code == 1
    assert "Guidance.fmi2SetReal" in capsys.readouterr().err
    header, data = read_csv(out / "results.csv")
    assert 1 < data.shape[0] < 201
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("failed: Guidance.fmi2SetReal at t=")
    assert summary["steps"] == data.shape[0] - 1


# -- summary logic (synthetic results, no FMUs) --------------------------------------------------------
def fake_result(h_ft=400_000.0, gamma_deg=0.2, perigee_ft=350_000.0, reason="stop condition Guidance.cutoff at t=3",
                status="ok"):
    t = np.array([0.0, 1.0, 2.0, 3.0])
    q_lim = 575 * PSF
    signals = {
        "Vehicle.h": np.array([0, 1000, 2000, h_ft * FT]), "Vehicle.V_i": np.array([0, 1, 2, 26_000 * FT]),
        "Vehicle.gamma_i": np.radians([0, 10, 5, gamma_deg]), "Vehicle.perigee": np.array([-1, -1, -1, perigee_ft * FT]),
        "Vehicle.apogee": np.array([0, 1, 2, 1e12]), "Vehicle.m": np.array([100.0, 90, 80, 10]),
        "Vehicle.q": np.array([0, q_lim * 1.01, q_lim * 0.97, 0]), "Guidance.phase": np.array([1, 2, 2, 4]),
        "Guidance.throttle": np.array([1, 0.6, 0.8, 0]), "Guidance.cutoff": np.array([False, False, False, True]),
        "Guidance.replans": np.array([0, 1, 2, 2]), "Guidance.h1": np.array([50_000 * FT] * 4),
        "Guidance.h1p": np.array([7.0] * 4), "Guidance.J_initial": np.array([0.1] * 4),
        "Guidance.J_terminal": np.array([0.0, 0, 0, 0]),
    }
    return orchestrator.RunResult(status=status, time=t, signals=signals, units={}, steps=3, wall_s=0.5,
                                  fmu_time_s=0.4, stop_reason=reason)


PARAMS = {"Vehicle.m0": 100.0, "Guidance.h_final": 400_000 * FT, "Guidance.q_max": 575 * PSF}


def test_summary_orbit_and_values():
    s = mission.summarize(fake_result(), params=PARAMS)
    assert s["status"] == "orbit" and set(mission.KEYS) <= set(s)
    assert s["t_cutoff_s"] == 3.0 and s["V_cutoff_fps"] == pytest.approx(26_000)
    assert s["altitude_error_ft"] == pytest.approx(0, abs=1e-6) and s["payload_ratio"] == pytest.approx(0.1)
    assert s["apogee_ft"] is None and s["perigee_ft"] == pytest.approx(350_000)
    assert s["q_max_psf"] == pytest.approx(575 * 1.01) and s["q_boundary_dev_pct"] == pytest.approx(3.0)
    assert s["throttle_min"] == 0.6 and s["replans"] == 2
    assert s["h1_initial_ft"] == pytest.approx(50_000) and s["h1p_initial_s"] == 7.0
    assert s["J_initial_predicted"] == 0.1 and s["J_terminal_predicted"] is None  # never in phase 3
    json.dumps(s)


@pytest.mark.parametrize("kwargs, why", [
    (dict(h_ft=392_000.0), "missed: |altitude error| 8,000 ft > 7,000 ft"),
    (dict(gamma_deg=-1.5), "missed: |gamma_i|"),
    (dict(perigee_ft=250_000.0), "missed: perigee 250,000 ft"),
    (dict(reason="stop condition Vehicle.impact at t=3"), "missed: no cutoff"),
    (dict(status="failed: Vehicle.fmi2DoStep at t=2.0: boom\n  [ERROR] Vehicle: boom"), "failed: Vehicle.fmi2DoStep"),
])
def test_summary_failures_name_the_criterion(kwargs, why):
    s = mission.summarize(fake_result(**kwargs), params=PARAMS)
    assert s["status"].startswith(why) and "\n" not in s["status"]


def test_summary_orbit_needs_the_q_limit():
    """max q 1.01 q_max holds the 1.05 q_max criterion; with a q_max 10 % lower it does not: missed."""
    s = mission.summarize(fake_result(), params=PARAMS)
    assert s["criteria"]["q_max_psf"]["ok"] and s["criteria"]["q_max_psf"]["limit"] == pytest.approx(1.05 * 575)
    lower = {**PARAMS, "Guidance.q_max": PARAMS["Guidance.q_max"] / 1.1}
    s = mission.summarize(fake_result(), params=lower)
    assert s["status"].startswith("missed: max q 580.8 psf > ") and not s["criteria"]["q_max_psf"]["ok"]
