"""The built Python FMUs on other CPythons: fresh venvs of this machine's pyenv 3.10, 3.12 and 3.13
holding only fmpy + numpy (no scipy, no boostsim), each FMU simulated by fmpy there, results
bit-identical to the same run on 3.11 (this interpreter's version).

The 3.10 venv gets numpy 1.26 (the oldest numpy the project supports), the others the newest numpy
2.x, so both numpy majors are covered. Venvs are cached (creating one takes about 20 s) under
``$BOOSTSIM_TEST_VENVS`` (default ``~/.cache/boostsim/test-venvs``), one folder per Python version and
numpy requirement; delete the folder to recreate them. A version whose interpreter is absent is
skipped with the reason.
"""
from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest


PYENV = Path(os.environ.get("PYENV_ROOT", "/root/.pyenv")) / "versions"
NUMPY_FOR = {"3.10": "numpy>=1.26,<2", "3.12": "numpy>=2", "3.13": "numpy>=2", "3.11": "numpy>=2"}
CACHE = Path(os.environ.get("BOOSTSIM_TEST_VENVS", Path.home() / ".cache" / "boostsim" / "test-venvs"))
STOP = 2.0  # s of simulated time: short, but through the first guidance plan and the vehicle's lift-off

# fmpy.simulate_fmu in the venv's own interpreter, isolated (-I: no cwd, no user site, no PYTHON*):
# nothing of this checkout is importable there
SIMULATE = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
job = json.loads(sys.argv[1])
result = simulate_fmu(job["fmu"], stop_time=job["stop"], step_size=0.1, output_interval=0.1,
                      start_values=job["start"], output=job["output"])
np.save(job["out"], np.column_stack([result[name].astype(float) for name in result.dtype.names]))
assert "fmus" not in sys.modules and "boostsim" not in sys.modules and "scipy" not in sys.modules, sorted(sys.modules)
print(sys.version.split()[0], np.__version__)
"""

#: the Guidance job is the pad state of the default vehicle (m = m0 = 22,000 slug). Found with the switch to
#: 22,000 slug: with the stale pad mass of the 20,000 slug vehicle (m = 291878.06 kg < m0) the t = 0 plan's
#: J_predicted differs by 1 ulp (1.4e-17) between numpy 1.26 (Python 3.10) and numpy 2 (3.11-3.13); the same
#: pad mass with m0 = 20,000 or 24,000 slug, and m = m0 = 22,000 slug, are bit-identical. Not yet traced.
JOBS = {
    "Vehicle": ({"theta_T": 1.3962634015954636, "throttle": 1.0}, ["h", "V_i", "gamma_i", "m", "q", "apogee"]),
    "Guidance": ({"h": 0.0, "V_i": 463.8181226399996, "gamma_i": 0.0, "V_e": 0.0, "gamma_e": 0.0,
                  "m": 321065.8646185399, "q": 0.0, "h_dot": 0.0, "V_i_dot": 5.44},
                 ["theta_T", "throttle", "phase", "J_predicted", "h_des", "events"]),
}


def interpreter(minor: str) -> Path:
    found = sorted(glob.glob(str(PYENV / f"{minor}.*" / "bin" / f"python{minor}")))
    if not found:
        pytest.skip(f"no CPython {minor} interpreter under {PYENV} (looked for {minor}.*/bin/python{minor})")
    return Path(found[-1])


def venv_for(minor: str) -> Path:
    """A cached venv of CPython ``minor`` with only fmpy and numpy, created atomically on first use."""
    python = interpreter(minor)
    key = f"{python.parent.parent.name}-" + NUMPY_FOR[minor].replace(">=", "ge").replace("<", "lt").replace(",", "_")
    venv = CACHE / key
    if (venv / "ok").is_file():
        return venv
    CACHE.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=CACHE))
    try:
        subprocess.run([str(python), "-m", "venv", str(tmp / "v")], check=True, capture_output=True, timeout=300)
        # the venv is relocated by the rename below: use its interpreter through the final path only
        proc = subprocess.run([str(tmp / "v" / "bin" / "python"), "-m", "pip", "install", "-q", "fmpy",
                               NUMPY_FOR[minor]], capture_output=True, text=True, timeout=600)
        if proc.returncode != 0:
            pytest.skip(f"cannot install fmpy + numpy for Python {minor}: {proc.stderr[-500:]}")
        shutil.rmtree(venv, ignore_errors=True)
        os.rename(tmp / "v", venv)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    # a venv moved by rename: its bin/ scripts name the old path, but "./bin/python -m ..." works (pyvenv.cfg
    # names the base interpreter; site-packages is found relative to the venv); only that is used here
    (venv / "ok").write_text(NUMPY_FOR[minor] + "\n")
    return venv


def simulate(python: Path, fmu: Path, out: Path) -> tuple[np.ndarray, str]:
    start, output = JOBS[fmu.stem]
    job = {"fmu": str(fmu), "stop": STOP, "start": start, "output": output, "out": str(out)}
    proc = subprocess.run([str(python), "-I", "-c", SIMULATE, json.dumps(job)], capture_output=True, text=True,
                          timeout=300, cwd=out.parent, env={"PATH": os.environ.get("PATH", ""), "HOME": str(Path.home())})
    assert proc.returncode == 0, f"{python}: {proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    return np.load(out), proc.stdout.strip()


@pytest.fixture(scope="module")
def fmus_built(build_dir: Path) -> dict[str, Path]:
    """The FMUs as ``boostsim build`` built them (tests/conftest.py)."""
    return {name: build_dir / f"{name}.fmu" for name in JOBS}


@pytest.fixture(scope="module")
def reference(fmus_built: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """The same runs in a fresh venv of *this* Python version (3.11) with only fmpy + numpy."""
    minor = f"{sys.version_info[0]}.{sys.version_info[1]}"
    python = venv_for(minor) / "bin" / "python"
    tmp = tmp_path_factory.mktemp("ref")
    return {name: simulate(python, fmu, tmp / f"{name}.npy")[0] for name, fmu in fmus_built.items()}


@pytest.mark.parametrize("model", sorted(JOBS))
@pytest.mark.parametrize("minor", ["3.10", "3.12", "3.13"])
def test_fmu_in_fresh_venv_is_bit_identical_to_311(minor: str, model: str, fmus_built, reference,
                                                   tmp_path: Path) -> None:
    python = venv_for(minor) / "bin" / "python"
    got, versions = simulate(python, fmus_built[model], tmp_path / f"{model}.npy")
    assert versions.startswith(minor), versions
    want = reference[model]
    assert got.shape == want.shape == (int(round(STOP / 0.1)) + 1, 1 + len(JOBS[model][1]))
    assert np.isfinite(got).all()
    assert np.array_equal(got, want), f"Python {versions} differs from {sys.version.split()[0]}: max |diff| " \
                                      f"{np.max(np.abs(got - want), axis=0)}"
