"""Crashes, hangs, kills and signals during ``boostsim run`` (a separate process, as typed): the run
ends with results.csv holding every finished step, summary.json whose status says in one line what
happened, the documented exit code (1 failed run, 130 SIGINT, 143 SIGTERM), no traceback, no
temporary folder and nothing outside the out dir."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import Outcome, assert_nothing_outside, cli_process, faulty_system, read_csv_rows, snapshot

FAULTS = {
    # case: (fault code, fault_at, exit code, summary status)
    "segfault": (1, 5.0, 1, "Vehicle crashed (SIGSEGV) during fmi2DoStep at t=5"),
    "abort": (5, 5.0, 1, "Vehicle crashed (SIGABRT) during fmi2DoStep at t=5"),
    "exit": (4, 5.0, 1, "failed: simulation process exited with code 3"),
    "raise": (3, 5.0, 1, "failed: Vehicle.fmi2DoStep at t=5.0"),
    "segfault_first_step": (1, 0.0, 1, "Vehicle crashed (SIGSEGV) during fmi2DoStep at t=0"),
}


def _check_kept(out: Path, t_last: float, status: str, fmt: str = "csv") -> dict:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith(status), summary["status"]
    assert "\n" not in summary["status"]
    if fmt == "csv":
        rows = np.array(read_csv_rows(out / "results.csv"))
    else:
        with np.load(out / "results.npz") as z:
            rows = np.column_stack([z["time"], z["Vehicle.y"]])
    # every finished step: t = 0, 0.1, ..., t_last (Vehicle.y = t at the end of each step)
    n = int(round(t_last / 0.1)) + 1
    assert rows.shape[0] == n, (rows.shape, n)
    np.testing.assert_allclose(rows[:, 0], np.arange(n) * 0.1, rtol=0, atol=1e-9)
    assert summary["steps"] == n - 1
    return summary


@pytest.mark.parametrize("case", sorted(FAULTS))
def test_fmu_fault_keeps_the_data(case: str, faulty_fmu: Path, tmp_path: Path) -> None:
    fault, at, code, status = FAULTS[case]
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    r = cli_process(["run", ssd, "--out", out, "--no-progress", "--set", f"Vehicle.fault={fault}",
                     "--set", f"Vehicle.fault_at={at}"], tmp_path, tmp)
    r.assert_clean()
    assert r.code == code, (r.code, r.err)
    assert r.first_error.startswith(f"error: run {status}"), r.err
    _check_kept(out, at, status)
    assert_nothing_outside(tmp_path, before, out, tmp)


def _start(args: list, cwd: Path, tmp: Path) -> subprocess.Popen:
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONWARNINGS="ignore")
    return subprocess.Popen([sys.executable, "-m", "boostsim.cli", *map(str, args)], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(out: Path, n: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until results.csv has ``n`` data rows (the CSV is flushed at least every second while running)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        f = out / "results.csv"
        if f.is_file() and len(f.read_text().splitlines()) > n:
            return
        time.sleep(0.1)
    raise AssertionError("no rows appeared")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
@pytest.mark.parametrize("fmt", ["csv", "npz"])
def test_signal_to_boostsim_stops_cleanly(sig: signal.Signals, code: int, fmt: str, faulty_fmu: Path,
                                         tmp_path: Path) -> None:
    """A long run (stop time 1e9 s at a 1 ms step: memory must not grow with it) interrupted by a signal."""
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    proc = _start(["run", ssd, "--out", out, "--no-progress", "--stop-time", "1e9", "--format", fmt], tmp_path, tmp)
    if fmt == "csv":
        _wait_for_rows(out, 20, proc)
    else:
        time.sleep(3.0)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    r = Outcome(proc.returncode, stdout, stderr)
    r.assert_clean()
    assert r.code == code, (r.code, r.err)
    assert r.first_error.startswith(f"error: interrupted by {sig.name} at t="), r.err
    summary = json.loads((out / "summary.json").read_text())
    t_last = float(summary["status"].rsplit("t=", 1)[1])
    _check_kept(out, t_last, f"interrupted by {sig.name} at t=", fmt)
    assert_nothing_outside(tmp_path, before, out, tmp)


def test_hanging_fmu_is_killed_after_the_grace_period(faulty_fmu: Path, tmp_path: Path) -> None:
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    proc = _start(["run", ssd, "--out", out, "--no-progress", "--set", "Vehicle.fault=2", "--set",
                   "Vehicle.fault_at=2"], tmp_path, tmp)
    _wait_for_rows(out, 21, proc)  # t = 0 .. 2: the FMU hangs in the step from t = 2
    time.sleep(0.5)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    from orchestrator.supervisor import GRACE_SECONDS

    assert GRACE_SECONDS - 0.5 < time.monotonic() - t0 < GRACE_SECONDS + 10
    r = Outcome(proc.returncode, stdout, stderr)
    r.assert_clean()
    assert r.code == 143 and r.first_error == "error: interrupted by SIGTERM at t=2", r.err
    _check_kept(out, 2.0, "interrupted by SIGTERM at t=2")
    assert_nothing_outside(tmp_path, before, out, tmp)


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


def test_sigkill_of_the_simulation_process(faulty_fmu: Path, tmp_path: Path) -> None:
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    before = snapshot(tmp_path)
    proc = _start(["run", ssd, "--out", out, "--no-progress", "--set", "Vehicle.fault=2", "--set",
                   "Vehicle.fault_at=3"], tmp_path, tmp)
    _wait_for_rows(out, 31, proc)
    (child,) = _children(proc.pid)
    os.kill(child, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=60)
    r = Outcome(proc.returncode, stdout, stderr)
    r.assert_clean()
    assert r.code == 1, r.err
    assert r.first_error == "error: run simulation process killed (SIGKILL) during Vehicle.fmi2DoStep at t=3", r.err
    _check_kept(out, 3.0, "simulation process killed (SIGKILL) during Vehicle.fmi2DoStep at t=3")
    assert_nothing_outside(tmp_path, before, out, tmp)


def test_second_run_into_the_same_out_dir_is_refused(faulty_fmu: Path, tmp_path: Path) -> None:
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    first = _start(["run", ssd, "--out", out, "--no-progress", "--stop-time", "1e9"], tmp_path, tmp)
    _wait_for_rows(out, 5, first)
    second = cli_process(["run", ssd, "--out", out, "--no-progress", "--stop-time", "1"], tmp_path, tmp)
    assert second.code == 2, second.err
    assert second.first_error == (f"error: --out {out}: another run (pid {first.pid}) is writing to this folder; "
                                  f"wait for it or choose another --out"), second.err
    first.send_signal(signal.SIGTERM)
    stdout, stderr = first.communicate(timeout=60)
    assert first.returncode == 143, stderr
    summary = json.loads((out / "summary.json").read_text())  # the first run's, untouched by the second
    _check_kept(out, float(summary["status"].rsplit("t=", 1)[1]), "interrupted by SIGTERM")


def test_ctrl_c_with_the_python_guidance_is_an_interrupt_not_an_fmu_error(build_dir: Path, tmp_path: Path) -> None:
    """Ctrl-C reaches the whole foreground process group; the mission keeps its data and says why it ended.
    (0.01 s steps: the nominal at 0.1 s flies in under a second, too short to be sure the signal lands in
    flight.)"""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "out"
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONWARNINGS="ignore")
    proc = subprocess.Popen([sys.executable, "-m", "boostsim.cli", "run", str(build_dir / "BoostAscent.ssp"),
                             "--out", str(out), "--no-progress", "--step", "0.01"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for_rows(out, 50, proc, timeout=120)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends
    stdout, stderr = proc.communicate(timeout=60)
    r = Outcome(proc.returncode, stdout, stderr)
    r.assert_clean()
    assert r.code == 130 and r.first_error.startswith("error: interrupted by SIGINT at t="), r.err
    assert "fatal" not in r.err and "fmi2DoStep" not in r.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"].startswith("interrupted by SIGINT at t=") and summary["stop_reason"] == "interrupted"
    rows = read_csv_rows(out / "results.csv")
    assert len(rows) == summary["steps"] + 1 >= 50
    assert not any(tmp.iterdir()) and sorted(p.name for p in out.iterdir()) == ["results.csv", "summary.json"]
