"""The child processes of ``boostsim run`` and ``boostsim validate`` (orchestrator/child.py), both ways:
a fork of the command's process (Linux, no other Python threads) and a fresh interpreter (elsewhere).
A crash in either is the same listed problem / run status and exit code."""
from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

import orchestrator.child
from conftest import cli, faulty_system, read_csv_rows


@pytest.fixture(params=["fork", "interpreter"])
def way(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setattr(orchestrator.child, "forks", lambda: request.param == "fork")
    return request.param


def test_the_child_is_a_fork_on_linux_without_threads() -> None:
    import sys
    import threading

    assert orchestrator.child.forks() == (sys.platform.startswith("linux") and threading.active_count() == 1)


def test_start_gives_the_exit_code_of_the_entry(way: str, tmp_path: Path) -> None:
    """A probe of a system that is not there: the entry fails (exit 1, its traceback on its stderr)."""
    err = tmp_path / "stderr.txt"
    child = orchestrator.child.start("orchestrator.validation:_probe_child",
                                     {"ssd": str(tmp_path / "none.ssd"), "trace": str(tmp_path / "t"),
                                      "result": str(tmp_path / "r.json")}, stderr_path=err)
    assert isinstance(child, orchestrator.child.ForkedChild if way == "fork" else subprocess.Popen)
    assert child.wait(timeout=60) == 1
    assert "none.ssd" in err.read_text() and not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("fault, sig", [(1, "SIGSEGV"), (5, "SIGABRT")])
def test_a_crash_while_initialising_is_the_same_either_way(way: str, fault: int, sig: str, tmp_path: Path,
                                                          faulty_fmu: Path, private_tmp: Path, capsys) -> None:
    ssd = faulty_system(tmp_path / "sys", faulty_fmu, replace={
        '<ssv:Parameter name="fault"><ssv:Integer value="0"/></ssv:Parameter>':
        f'<ssv:Parameter name="fault"><ssv:Integer value="{fault}"/></ssv:Parameter>'
        '<ssv:Parameter name="fault_at"><ssv:Real value="-1"/></ssv:Parameter>'})
    v = cli(["validate", ssd], capsys)
    v.assert_clean()
    assert v.code == 1
    assert v.out.splitlines()[0] == f"faulty.ssd: Component Vehicle: crashed ({sig}) during fmi2ExitInitializationMode"
    r = cli(["run", ssd, "--out", tmp_path / "out", "--no-progress"], capsys)
    r.assert_clean()
    assert r.code == 1 and r.first_error == f"error: run Vehicle crashed ({sig}) during fmi2ExitInitializationMode " \
                                            f"at t=0", r.err


def test_a_run_and_a_crash_in_flight_are_the_same_either_way(way: str, tmp_path: Path, faulty_fmu: Path,
                                                             private_tmp: Path, capsys) -> None:
    ssd = faulty_system(tmp_path / "sys", faulty_fmu)
    ok = cli(["run", ssd, "--out", tmp_path / "ok", "--no-progress", "--stop-time", "1"], capsys)
    ok.assert_clean()
    assert ok.code == 0, ok.err
    assert len(read_csv_rows(tmp_path / "ok" / "results.csv")) == 11
    out = tmp_path / "crash"
    r = cli(["run", ssd, "--out", out, "--no-progress", "--set", "Vehicle.fault=1", "--set", "Vehicle.fault_at=0.5"],
            capsys)
    r.assert_clean()
    assert r.code == 1 and r.first_error == "error: run Vehicle crashed (SIGSEGV) during fmi2DoStep at t=0.5", r.err
    assert len(read_csv_rows(out / "results.csv")) == 6  # t = 0 .. 0.5
    assert json.loads((out / "summary.json").read_text())["steps"] == 5


def _write_inherited(job: dict, early: list[int]) -> int:
    Path(job["out"]).write_text(repr(orchestrator.child.inherited()))
    return 0


def test_a_forked_child_gets_what_the_parent_hands_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``start(..., inherit=obj)``: a forked child's ``inherited()`` is ``obj`` (the supervisor and the
    validation probe hand over the system they opened); the parent's own ``inherited()`` stays ``None``."""
    monkeypatch.setattr(orchestrator.child, "forks", lambda: True)
    out = tmp_path / "inherited.txt"
    child = orchestrator.child.start(f"{__name__}:_write_inherited", {"out": str(out)}, inherit=("system", 42))
    assert child.wait(timeout=60) == 0
    assert out.read_text() == repr(("system", 42))
    assert orchestrator.child.inherited() is None
