"""`boostsim report`: a reduced run (two angles of attack) writes the figures and the comparison
table; bad arguments are one-line errors (exit 2)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from boostsim import report
from boostsim.cli import main


@pytest.fixture(scope="module")
def system(build_dir: Path) -> Path:
    return build_dir / "BoostAscent.ssp"


def test_state_at_velocity_interpolates_the_crossing():
    t = np.array([0.0, 1.0, 2.0])
    signals = {"Vehicle.V_i": np.array([10.0, 20.0, 30.0]), "Vehicle.h": np.array([0.0, 100.0, 200.0]),
               "Vehicle.gamma_i": np.zeros(3), "Vehicle.m": np.array([10.0, 8.0, 6.0])}
    s = report.state_at_velocity(t, signals, 25.0)
    assert s["t_s"] == pytest.approx(1.5) and s["h_ft"] == pytest.approx(150.0 / 0.3048)
    assert s["payload_ratio"] == pytest.approx(0.7)
    assert report.state_at_velocity(t, signals, 99.0) == {}


def test_reduced_report(system: Path, tmp_path: Path):
    md = report.make_report(system, tmp_path / "rep", alphas=(0.0, 15.0), workers=2,
                            markdown_copy=tmp_path / "results.md", log=lambda m: None)
    text = md.read_text()
    assert "| payload ratio m_p/m0 flown | 0.08677 |" in text and "| status | orbit | orbit |" in text
    assert len(list((tmp_path / "rep").glob("fig[0-9]*.png"))) == 7
    assert len(list((tmp_path / "rep").glob("fig_optimum_*.png"))) == 3  # boostsim optimum's section
    assert "| optimal payload ratio m_p/m0 (CasADi/IPOPT) | - | 0.09977 |" in text
    assert "](rep/fig09_altitude_vs_velocity.png)" in (tmp_path / "results.md").read_text()


@pytest.mark.parametrize("argv, text", [(["--workers", "0"], "--workers 0"),
                                        (["nothere.ssp"], "nothere.ssp")])
def test_bad_report_arguments(system: Path, tmp_path: Path, capsys, argv, text):
    args = ["report", "--out", str(tmp_path)] + argv
    if "--workers" in argv:
        args.insert(1, str(system))
    assert main(args) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err
