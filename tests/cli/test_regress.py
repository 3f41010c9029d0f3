"""``boostsim regress``: tube comparison against references, seeded deviations, --update, exit codes.

The cases here fly BoostAscent for 20 s only (a couple of seconds a run) with the committed
``regression/tolerances.toml``; the full cases of ``regression/cases.toml`` run in CI (.ci/run).
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from boostsim import regress
from boostsim.cli import main

ROOT = Path(__file__).resolve().parents[2]
REGRESSION = ROOT / "regression"
SHORT = 20.0


def write_cases(folder: Path, ssp: Path, extra: str = "", isp_scale: float | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    scale = f'scale = {{ "Vehicle.isp" = {isp_scale!r} }}\n' if isp_scale is not None else ""
    text = (f'references = "references"\ntolerances = "{(REGRESSION / "tolerances.toml").as_posix()}"\n\n'
            f'[[case]]\nname = "short"\ndescription = "first {SHORT:g} s of the nominal ascent"\n'
            f'system = "{ssp.as_posix()}"\nstep = 0.1\nstop_time = {SHORT}\n{scale}{extra}')
    path = folder / "cases.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory, ssp: Path) -> Path:
    """A cases folder whose references were just made with --update."""
    folder = tmp_path_factory.mktemp("made")
    cases = write_cases(folder, ssp)
    assert main(["regress", "--cases", str(cases), "--out", str(folder / "out"), "--update"]) == 0
    return folder


def copy_of(made: Path, tmp_path: Path) -> Path:
    shutil.copytree(made / "references", tmp_path / "references")
    return tmp_path


def report_of(out: Path) -> str:
    return (out / "regression" / "report.md").read_text()


def test_passes_against_fresh_references(made: Path, tmp_path: Path, ssp: Path, capsys):
    ref = regress.read_reference(made / "references" / "short.npz")
    assert ref.time[0] == 0.0 and ref.time[-1] == pytest.approx(SHORT) and len(ref.time) == 201
    assert {"Vehicle.h", "Vehicle.m", "Guidance.theta_T", "Guidance.cutoff"} <= set(ref.signals)
    assert ref.meta["definition"]["stop_time"] == SHORT and ref.meta["environment"]["numpy"]
    folder = copy_of(made, tmp_path)
    cases = write_cases(folder, ssp)
    capsys.readouterr()
    assert main(["regress", "--cases", str(cases), "--out", str(tmp_path / "out")]) == 0
    assert "short: PASSED" in capsys.readouterr().out
    report = report_of(tmp_path / "out")
    assert "## Result: PASSED" in report
    for name in ref.signals:  # every recorded signal is listed, and passes
        assert f"| {name} | " in report
    assert "**FAIL**" not in report
    summary = json.loads((tmp_path / "out" / "regression" / "summary.json").read_text())
    assert summary["result"] == "passed" and summary["cases"][0]["signals"] == len(ref.signals)


def test_fails_on_a_seeded_parameter_deviation(made: Path, tmp_path: Path, ssp: Path, capsys):
    folder = copy_of(made, tmp_path)
    cases = write_cases(folder, ssp, isp_scale=1.01)  # Vehicle.isp +1 %
    out = tmp_path / "out"
    assert main(["regress", "--cases", str(cases), "--out", str(out)]) == 1
    assert "regression FAILED: short" in capsys.readouterr().out
    report = report_of(out)
    assert "## Result: FAILED" in report
    assert "| Vehicle.m | kg | **FAIL** |" in report  # less propellant burnt: mass above the tube
    assert "Vehicle.isp=409.05" in report
    png = out / "regression" / "plots" / "short__Vehicle.m.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(plots/short__Vehicle.m.png)" in report
    summary = json.loads((out / "regression" / "summary.json").read_text())
    failed = {s["name"]: s for s in summary["cases"][0]["failed_signals"]}
    assert failed["Vehicle.m"]["n_outside"] > 0 and failed["Vehicle.m"]["max_abs"] > 0
    for s in failed.values():  # a PNG for each failing signal, and only for them
        assert Path(s["plot"]).is_file()
    assert len(list((out / "regression" / "plots").glob("*.png"))) == len(failed)


def test_fails_on_an_edited_reference_value(made: Path, tmp_path: Path, ssp: Path):
    """A single reference sample moved by 10 m (the tube: 1e-3 of the 1 km climbed): only Vehicle.h fails."""
    folder = copy_of(made, tmp_path)
    path = folder / "references" / "short.npz"
    ref = regress.read_reference(path)
    ref.signals["Vehicle.h"][150] += 10.0
    case = regress.load_cases(write_cases(folder, ssp))[0][0]
    regress.write_reference(path, case, ref, ref.meta["run"], "test: edited")
    out = tmp_path / "out"
    assert main(["regress", "--cases", str(folder / "cases.toml"), "--out", str(out)]) == 1
    summary = json.loads((out / "regression" / "summary.json").read_text())
    failed = summary["cases"][0]["failed_signals"]
    assert [s["name"] for s in failed] == ["Vehicle.h"]
    assert failed[0]["t_max"] == pytest.approx(15.0) and failed[0]["max_abs"] == pytest.approx(10.0)
    assert (out / "regression" / "plots" / "short__Vehicle.h.png").is_file()
    assert "| Vehicle.h | m | **FAIL** |" in report_of(out)


def test_update_rewrites_the_reference(made: Path, tmp_path: Path, ssp: Path, capsys):
    folder = copy_of(made, tmp_path)
    path = folder / "references" / "short.npz"
    before = path.read_bytes()
    cases = write_cases(folder, ssp, isp_scale=1.01)
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["regress", "--cases", str(cases), "--out", str(out), "--update"]) == 0
    printed = capsys.readouterr().out
    assert "reference REWRITTEN" in printed and "references rewritten on purpose: short" in printed
    assert "REWRITTEN on purpose" in report_of(out)
    assert path.read_bytes() != before
    ref = regress.read_reference(path)
    assert ref.meta["definition"]["scale"] == {"Vehicle.isp": 1.01}
    assert ref.meta["run"]["overrides"] == ["Vehicle.isp=409.05"]
    assert main(["regress", "--cases", str(cases), "--out", str(out)]) == 0  # the new reference holds
    # bit-identical data: --update leaves the file alone (no churn in git)
    stamp = path.read_bytes()
    assert main(["regress", "--cases", str(cases), "--out", str(out), "--update"]) == 0
    assert "bit-identical" in capsys.readouterr().out and path.read_bytes() == stamp


def test_missing_reference_exit_2_names_it(tmp_path: Path, ssp: Path, capsys):
    cases = write_cases(tmp_path, ssp)
    assert main(["regress", "--cases", str(cases), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "missing reference" in err and str(tmp_path / "references" / "short.npz") in err and "'short'" in err
    assert "--update --case short" in err
    assert not (tmp_path / "out" / "regression" / "report.md").exists()  # nothing was run


def test_failed_run_is_reported_as_failed_and_missing_optional_system_skipped(made: Path, tmp_path: Path,
                                                                             ssp: Path, capsys):
    folder = copy_of(made, tmp_path)
    for name in ("broken", "gone"):
        shutil.copy(folder / "references" / "short.npz", folder / "references" / f"{name}.npz")
    extra = (f'\n[[case]]\nname = "broken"\nsystem = "{ssp.as_posix()}"\nstop_time = {SHORT}\n'
             f'overrides = ["Vehicle.no_such_parameter=1"]\n'
             f'\n[[case]]\nname = "gone"\nsystem = "{(tmp_path / "nowhere.ssp").as_posix()}"\n'
             f'\n[[case]]\nname = "later"\nsystem = "{(tmp_path / "Later.ssp").as_posix()}"\n'
             f'skip_if_missing = "not wired in yet"\n')
    cases = write_cases(folder, ssp, extra=extra)
    out = tmp_path / "out"
    assert main(["regress", "--cases", str(cases), "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "short: PASSED" in printed and "broken: FAILED" in printed and "gone: FAILED" in printed
    assert "later: skipped: system" in printed and "not wired in yet" in printed
    report = report_of(out)
    assert "no_such_parameter" in report and "nowhere.ssp not found" in report
    assert "| [later](#later) | **SKIPPED** |" in report
    # --case picks cases; an unknown one is bad input
    assert main(["regress", "--cases", str(cases), "--out", str(out), "--case", "short", "--case", "later"]) == 0
    assert main(["regress", "--cases", str(cases), "--out", str(out), "--case", "nope"]) == 2
    assert "unknown case(s) nope" in capsys.readouterr().err


def test_bad_cases_and_tolerances_files_exit_2(tmp_path: Path, capsys):
    bad = tmp_path / "cases.toml"
    bad.write_text('[[case]]\nname = "x"\nsystem = "a.ssp"\nstep = -1\nbogus = 1\n')
    assert main(["regress", "--cases", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "'step' must be a positive number" in err and "unknown key 'bogus'" in err
    assert main(["regress", "--cases", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    with pytest.raises(regress.RegressError, match="unknown tolerance 'rtolx'"):
        regress.Tolerances({"default": {"rtolx": 1}})


def test_tolerance_lookup_order():
    tol = regress.Tolerances({"default": {"rtoly": 1e-6, "atolx": 1e-6},
                              "signals": {"Guidance.*": {"rtoly": 1e-3}, "Guidance.theta_T": {"atoly": 0.1}},
                              "cases": {"alpha15": {"default": {"atolx": 0.5},
                                                    "signals": {"Guidance.theta_T": {"rtoly": 0.2}}}}})
    assert tol.for_signal("nominal", "Vehicle.h") == regress.Tolerance(atolx=1e-6, rtoly=1e-6)
    assert tol.for_signal("nominal", "Guidance.h1").rtoly == 1e-3
    assert tol.for_signal("nominal", "Guidance.theta_T") == regress.Tolerance(atolx=1e-6, rtoly=1e-3, atoly=0.1)
    assert tol.for_signal("alpha15", "Guidance.theta_T") == regress.Tolerance(atolx=0.5, rtoly=0.2, atoly=0.1)


def test_committed_cases_references_and_tolerances_agree():
    """regression/: every case has a reference made from its current definition (or is an optional
    system not built yet), and the tolerances file loads."""
    cases, tolerances = regress.load_cases(REGRESSION / "cases.toml")
    names = [c.name for c in cases]
    assert {"nominal", "alpha15", "dense_atmosphere", "c_guidance"} <= set(names)
    regress.Tolerances.load(tolerances)
    total = 0
    for case in cases:
        if not case.reference.is_file():
            assert case.skip_if_missing, f"{case.name}: no reference {case.reference}"
            continue
        total += case.reference.stat().st_size
        ref = regress.read_reference(case.reference)
        assert ref.meta["definition"] == case.definition(), f"{case.name}: cases.toml changed since its reference"
        assert ref.meta["run"]["status"] == "ok" and len(ref.time) > 100
    assert total < 5e6
