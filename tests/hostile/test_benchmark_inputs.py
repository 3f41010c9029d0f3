"""The benchmark scripts refuse a bad input with one line naming it and exit 2, before measuring anything
(a --tree that is not a checkout would otherwise time the installed package without a word)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / "benchmarks"
MISSING = "/nonexistent-boostsim-tree"

CASES = {
    "bench_guidance --tree": ([sys.executable, str(BENCH / "bench_guidance.py"), "--tree", MISSING],
                              f"--tree {MISSING}: not a checkout of this project"),
    "bench_evaluate --tree": ([sys.executable, str(BENCH / "bench_evaluate.py"), "--tree", MISSING],
                              f"--tree {MISSING}: not a checkout of this project"),
    "bench_evaluate --compare": ([sys.executable, str(BENCH / "bench_evaluate.py"), "--compare", f"{MISSING}.json"],
                                 f"--compare {MISSING}.json: no such file"),
    "bench_mission --baseline": ([sys.executable, str(BENCH / "bench_mission.py"), str(ROOT / "pyproject.toml"),
                                  "--baseline", MISSING], f"--baseline {MISSING}: {MISSING}/.venv/bin/boostsim not found"),
    "bench_fmu_step --set": ([sys.executable, str(BENCH / "bench_fmu_step.py"), "x.fmu", "--set", "theta_T=abc"],
                             "--set theta_T=abc: expected NAME=VALUE with a number"),
    "measure_speed.sh tree": (["bash", str(BENCH / "measure_speed.sh"), MISSING],
                              f"baseline tree {MISSING}: {MISSING}/.venv/bin/python not found"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_refused_with_exit_2(case: str) -> None:
    cmd, message = CASES[case]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert message in p.stderr and "Traceback" not in p.stderr
    assert p.stdout == ""  # refused before anything was measured
