"""The guidance contract (docs/guidance-icd.md) enforced by `boostsim validate` / `boostsim run`.

Removing a required signal from the FMU is caught by the orchestrator (the connection names a
variable that does not exist, tests/cli/test_swap_guidance.py); removing it *and* its connection
leaves a valid SSP that would fly at the vehicle's default throttle: the contract check names it.
"""
from __future__ import annotations

import re
import zipfile
from pathlib import Path

import pytest

from boostsim.cli import main


@pytest.fixture(scope="module")
def system_dir(build_dir: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("contract_system")
    with zipfile.ZipFile(build_dir / "BoostAscent.ssp") as z:
        z.extractall(out)
    return out


def _without(system_dir: Path, tmp_path: Path, pattern: str) -> Path:
    target = tmp_path / "sys"
    import shutil

    shutil.copytree(system_dir, target)
    ssd = target / "SystemStructure.ssd"
    text = re.sub(pattern, "", ssd.read_text(), flags=re.S)
    ssd.write_text(text)
    return ssd


def test_nominal_keeps_the_contract(system_dir: Path, capsys):
    assert main(["validate", str(system_dir / "SystemStructure.ssd")]) == 0


def test_missing_command_connection_is_named(system_dir: Path, tmp_path: Path, capsys):
    ssd = _without(system_dir, tmp_path, r'<ssd:Connection startElement="Guidance" startConnector="throttle".*?</ssd:Connection>'
                                         r'|<ssd:Connection startElement="Guidance" startConnector="throttle"[^>]*/>')
    assert main(["validate", str(ssd)]) == 1
    assert "Vehicle.throttle must be connected from an output of Guidance" in capsys.readouterr().out
    assert main(["run", str(ssd), "--stop-time", "0.2", "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "Vehicle.throttle must be connected from an output of Guidance" in err and "Traceback" not in err


def test_missing_stop_on_cutoff_is_named(system_dir: Path, tmp_path: Path, capsys):
    ssd = _without(system_dir, tmp_path, r'<StopCondition component="Guidance" variable="cutoff"\s*/>')
    assert main(["validate", str(ssd)]) == 1
    assert "no stop condition on a Boolean output of Guidance" in capsys.readouterr().out
