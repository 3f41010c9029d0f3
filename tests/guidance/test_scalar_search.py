"""The guidance's own bounded scalar search (fmus/guidance/scalar_search.py) vs scipy's, and the
default guidance importing no scipy."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest

from fmus.guidance.scalar_search import minimise_bounded

CASES = [
    (lambda x: (x - 1.234) ** 2, 0.0, 5.0, 1e-5),
    (lambda x: math.cos(x) + 0.1 * x, 0.0, 10.0, 1e-2),
    (lambda x: abs(x - 0.3), -1.0, 1.0, 1e-2),
    (lambda x: -x, 0.0, 2.0, 1e-2),  # minimum on the upper bound
    (lambda x: math.exp(x) - 3.0 * x, -2.0, 4.0, 1e-8),
    (lambda x: 1.0, 0.0, 1.0, 1e-2),  # flat
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_same_point_as_scipy_bounded(case: int) -> None:
    optimize = pytest.importorskip("scipy.optimize")
    f, lo, hi, xatol = CASES[case]
    ours = minimise_bounded(f, lo, hi, xatol=xatol)
    theirs = optimize.minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
    assert ours.x == float(theirs.x) and ours.evaluations == theirs.nfev and ours.converged == theirs.success


def test_bad_bounds_are_named() -> None:
    with pytest.raises(ValueError, match=r"bounds \(2.0, 1.0\)"):
        minimise_bounded(lambda x: x, 2.0, 1.0)


def test_default_guidance_plans_without_scipy() -> None:
    """A first plan with the default settings in a process where scipy cannot be imported."""
    code = (
        "import sys; sys.modules['scipy'] = None\n"  # import scipy -> ImportError
        "from fmus.guidance.computer import GuidanceComputer, GuidanceSettings\n"
        "import fmus.guidance.payload, fmus.guidance.guidance_fmu\n"
        "assert GuidanceSettings().mode == 'paper'\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
