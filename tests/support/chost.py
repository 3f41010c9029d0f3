"""The plain C FMI hosts of ``tests/support/hosts/`` and the FMU folders they load.

A C host runs with a clean environment (:func:`host_env`): no LD_PRELOAD, LD_LIBRARY_PATH, PYTHONPATH,
PYTHONHOME; PATH holds only this venv's ``bin/`` (the shim's rule "python3 on PATH" finds a Python with
numpy there), as a third-party tool on a user's machine would run.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Optional

HOSTS = Path(__file__).resolve().parent / "hosts"  # the C sources
HOST_SRC = HOSTS / "host.c"
HOST3_SRC = HOSTS / "host3.c"


def compiler() -> Optional[str]:
    return shutil.which("cc") or shutil.which("gcc")


def compile_host(source: Path, exe: Path, include: Path) -> Path:
    """``source`` compiled to ``exe`` against the FMI headers in ``include``."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler")
    subprocess.run([cc, "-O2", "-Wall", f"-I{include}", "-o", str(exe), str(source), "-ldl"], check=True)
    return exe


def extract(fmu: Path, dest: Path) -> Path:
    """An FMU unzipped into ``dest`` (a C host loads the folder)."""
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    return dest


def host_env() -> dict[str, str]:
    return {"PATH": str(Path(sys.executable).parent)}


def run_host(host: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(host), *args], env=host_env(), capture_output=True, text=True, timeout=60)


def table(stdout: str) -> list[list[float]]:
    """The numeric rows of a host's output (header, LOG and DONE lines dropped)."""
    rows = []
    for line in stdout.splitlines():
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            continue
    return [r for r in rows if r]
