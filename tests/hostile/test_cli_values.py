"""Hostile command-line values for ``boostsim run``: each is exit 2 with the reason on the first line,
no traceback, found before anything flies (nothing written, not even the out dir), for the real
BoostAscent system."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from conftest import assert_nothing_outside, cli, snapshot

#: case -> (extra arguments, start of the first stderr line)
CASES = {
    "alpha_in_degrees": (["--set", "Vehicle.alpha=15"], "error: override 'Vehicle.alpha': 15 is outside "
                                                        "[-1.5707963267948966, 1.5707963267948966] rad"),
    "alpha_nan": (["--set", "Vehicle.alpha=nan"], "error: override 'Vehicle.alpha': value 'nan' is not a valid Real"),
    "alpha_inf": (["--set", "Vehicle.alpha=inf"], "error: override 'Vehicle.alpha': value 'inf' is not a valid Real"),
    "alpha_minus_inf": (["--set", "Vehicle.alpha=-inf"], "error: override 'Vehicle.alpha': value '-inf' is not"),
    "alpha_text": (["--set", "Vehicle.alpha=two"], "error: override 'Vehicle.alpha': value 'two' is not a valid Real"),
    "alpha_empty": (["--set", "Vehicle.alpha="], "error: override 'Vehicle.alpha': value '' is not a valid Real"),
    "alpha_hex": (["--set", "Vehicle.alpha=0x10"], "error: override 'Vehicle.alpha': value '0x10' is not a valid"),
    "mass_negative": (["--set", "Vehicle.m0=-5"], "error: override 'Vehicle.m0': -5 is outside [0, inf] kg"),
    "isp_negative": (["--set", "Vehicle.isp=-300"], "error: override 'Vehicle.isp': -300 is outside [0, inf] s"),
    "burnout_ratio_above_one": (["--set", "Vehicle.burnout_mass_ratio=2"],
                                "error: override 'Vehicle.burnout_mass_ratio': 2 is outside [0, 1]"),
    "burnout_ratio_negative": (["--set", "Vehicle.isp=100", "--set", "Vehicle.burnout_mass_ratio=-0.1"],
                               "error: override 'Vehicle.burnout_mass_ratio': -0.10000000000000001 is outside [0, 1]"),
    "latitude_beyond_pole": (["--set", "Vehicle.latitude0=2"], "error: override 'Vehicle.latitude0': 2 is outside"),
    "beta_positive": (["--set", "Vehicle.beta=1e-4"], "error: override 'Vehicle.beta': 0.0001 is outside [-inf, 0]"),
    "huge_thrust": (["--set", "Vehicle.thrust=1e400"], "error: override 'Vehicle.thrust': value '1e400' is not a valid"),
    "throttle_input": (["--set", "Vehicle.throttle=2"], "error: override 'Vehicle.throttle': 2 is outside [0, 1]"),
    "output": (["--set", "Vehicle.h=5"], "error: override 'Vehicle.h': is a continuous output, only parameters"),
    "unknown_component": (["--set", "Nobody.x=1"], "error: override 'Nobody.x': unknown component (known: "),
    "unknown_variable": (["--set", "Vehicle.nope=1"], "error: override 'Vehicle.nope': variable 'nope' not found "
                                                      "in Vehicle.fmu"),
    "no_value": (["--set", "Vehicle.alpha"], "error: override 'Vehicle.alpha': expected COMPONENT.VARIABLE=VALUE"),
    "no_name": (["--set", "=5"], "error: override '=5': expected COMPONENT.VARIABLE=VALUE"),
    "grid_points_below_two": (["--set", "Guidance.grid_points=1"], "error: override 'Guidance.grid_points': 1 is "
                                                                   "outside [2, inf]"),
    "integer_fraction": (["--set", "Guidance.grid_points=2.5"], "error: override 'Guidance.grid_points': value "
                                                                "'2.5' is not a valid Integer"),
    "optimizer_unknown": (["--set", "Guidance.optimizer=7"], "error: override 'Guidance.optimizer': 7 is outside "
                                                             "[0, 1]"),
    "boolean_text": (["--set", "Guidance.centrifugal=maybe"], "error: override 'Guidance.centrifugal': value "
                                                              "'maybe' is not a valid Boolean"),
    "gimbal_limit": (["--set", "Guidance.theta_max=3"], "error: override 'Guidance.theta_max': 3 is outside"),
    "two_bad_values": (["--set", "Vehicle.alpha=15", "--set", "Vehicle.m0=-1"],
                       "error: override 'Vehicle.alpha': 15 is outside"),
    "step_zero": (["--step", "0"], "error: step size 0.0 must be a positive number"),
    "step_negative": (["--step", "-0.1"], "error: step size -0.1 must be a positive number"),
    "step_nan": (["--step", "nan"], "error: step size nan must be a positive number"),
    "step_inf": (["--step", "inf"], "error: step size inf must be a positive number"),
    "step_text": (["--step", "fast"], "boostsim run: error: argument --step: invalid float value: 'fast'"),
    "stop_negative": (["--stop-time", "-5"], "error: stop time -5.0 must be a number greater than the start time 0"),
    "stop_zero": (["--stop-time", "0"], "error: stop time 0.0 must be a number greater than the start time 0"),
    "stop_nan": (["--stop-time", "nan"], "error: stop time nan must be a number greater than the start time 0"),
    "steps_not_finite": (["--step", "1e-300", "--stop-time", "1e300"], "error: stop time 1e+300 with step size "
                                                                       "1e-300: the number of steps is not finite"),
    "algorithm": (["--algorithm", "newton"], "boostsim run: error: argument --algorithm: invalid choice: 'newton'"),
    "format": (["--format", "xml"], "boostsim run: error: argument --format: invalid choice: 'xml'"),
    "unknown_option": (["--stpe", "0.1"], "boostsim: error: unrecognized arguments: --stpe 0.1"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_value_is_exit_2_before_flying(case: str, build_dir: Path, tmp_path: Path, private_tmp: Path,
                                          capsys) -> None:
    args, first = CASES[case]
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    r = cli(["run", build_dir / "BoostAscent.ssp", "--out", out, "--no-progress", *args], capsys)
    r.assert_clean()
    assert r.code == 2, (r.code, r.out, r.err)
    assert r.first_error.startswith(first), r.err
    assert not out.exists()
    assert_nothing_outside(tmp_path, before, None, private_tmp)


# -- the output folder --------------------------------------------------------------------------------------
def _file(tmp: Path) -> Path:
    (tmp / "taken").write_text("precious")
    return tmp / "taken"


def _read_only(tmp: Path) -> Path:
    d = tmp / "ro"
    d.mkdir()
    os.chmod(d, 0o555)
    return d


def _under_a_file(tmp: Path) -> Path:
    (tmp / "plain").write_text("precious")
    return tmp / "plain" / "out"


OUT_CASES = {
    "existing_file": (_file, "error: --out {out}: exists and is not a folder"),
    "read_only_folder": (_read_only, "error: --out {out}: folder is read-only"),
    "under_a_file": (_under_a_file, "error: --out {out}: cannot create the folder: "),
}


@pytest.mark.parametrize("case", sorted(OUT_CASES))
def test_unusable_out_is_exit_2_before_flying(case: str, build_dir: Path, tmp_path: Path, private_tmp: Path,
                                             capsys) -> None:
    make, first = OUT_CASES[case]
    out = make(tmp_path)
    before = snapshot(tmp_path)
    try:
        r = cli(["run", build_dir / "BoostAscent.ssp", "--out", out, "--no-progress"], capsys)
    finally:
        for p in tmp_path.iterdir():
            if p.is_dir():
                os.chmod(p, 0o755)
    r.assert_clean()
    assert r.code == 2, (r.code, r.out, r.err)
    assert r.first_error.startswith(first.format(out=out)), r.err
    assert snapshot(tmp_path) - before <= set(), "nothing written"
    for f in tmp_path.glob("*"):
        if f.is_file() and f.name in ("taken", "plain"):
            assert f.read_text() == "precious"


def test_out_dir_in_use_by_another_run_is_refused(build_dir: Path, tmp_path: Path, private_tmp: Path,
                                                  capsys) -> None:
    from orchestrator.supervisor import lock_out_dir

    out = tmp_path / "out"
    with lock_out_dir(out):  # another run holds the folder
        r = cli(["run", build_dir / "BoostAscent.ssp", "--out", out, "--no-progress", "--stop-time", "0.2"], capsys)
    r.assert_clean()
    assert r.code == 2
    assert r.first_error == (f"error: --out {out}: another run (pid {os.getpid()}) is writing to this folder; "
                             f"wait for it or choose another --out"), r.err
    assert sorted(p.name for p in out.iterdir()) == []  # the holder's lock file is gone with it


@pytest.mark.parametrize("args, first", [
    (["run", "missing.ssp"], "error: missing.ssp: file not found"),
    (["run", "notes.txt"], "error: notes.txt: expected an .ssp, .ssd or .fmu file"),
    (["run", "Vehicle.fmu"], "error: Vehicle.fmu: needs an .ssp or .ssd system"),
    (["validate", "missing.ssd"], "error: missing.ssd: file not found"),
])
def test_bad_paths(args: list[str], first: str, build_dir: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    import shutil

    shutil.copy(build_dir / "Vehicle.fmu", tmp_path / "Vehicle.fmu")
    (tmp_path / "notes.txt").write_text("hello")
    monkeypatch.chdir(tmp_path)
    r = cli(args, capsys)
    r.assert_clean()
    assert r.code == 2 and r.first_error == first, r.err


@pytest.mark.parametrize("args, first", [
    (["--set", "Guidance.theta_rate_max=-1"], "error: override 'Guidance.theta_rate_max': -1 is outside [0, inf] rad/s"),
    (["--set", "Guidance.slope_from_model=maybe"],
     "error: override 'Guidance.slope_from_model': value 'maybe' is not a valid Boolean"),
])
def test_bad_c_guidance_setting_is_exit_2_before_flying(args, first: str, build_dir: Path, tmp_path: Path,
                                                        private_tmp: Path, capsys) -> None:
    """GuidanceC's command-smoothness parameters are checked like every other value."""
    out = tmp_path / "out"
    r = cli(["run", build_dir / "BoostAscent-CGuidance.ssp", "--out", out, "--no-progress", *args], capsys)
    r.assert_clean()
    assert r.code == 2 and r.first_error.startswith(first), r.err
    assert not out.exists()
