"""Build salts: the tool versions a target's up-to-date check hashes. The package versions are kept in
the build state between processes; anything that could change them (an installed, removed or edited
distribution on sys.path) must still trigger a rebuild, and so must a changed C compiler."""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from boostsim import build_all

OLD = time.time() - 1000  # an mtime outside the racy window


def registry(src: Path, salt: build_all.SaltLike) -> list[build_all.Target]:
    def make(out: Path, deps: dict) -> Path:
        (out / "A.out").write_text(src.read_text())
        return out / "A.out"

    return [build_all.Target("A.out", inputs=lambda: [src], make=make, salt=salt)]


def built(out: Path, targets: list[build_all.Target]) -> bool:
    (outcome,) = build_all.build(out, registry=targets)
    return outcome.built


def fake_dist(site: Path, version: str) -> Path:
    info = site / "numpy-0.dist-info"  # one folder name for every version: an edit in place
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: numpy\nVersion: {version}\n")
    for p in (info / "METADATA", info, site):
        os.utime(p, (OLD, OLD))
    return info


def test_python_salt_is_cached_and_equals_a_fresh_look_up(tmp_path: Path, monkeypatch):
    from importlib.metadata import version

    # a fresh venv's site-packages changed a moment ago (its first __pycache__): the racy window would
    # rightly keep the record out (the next test); here only the caching itself is checked
    monkeypatch.setattr(build_all, "_RACY_NS", 0)
    src = tmp_path / "src.txt"
    src.write_text("x")
    targets = registry(src, build_all.PYTHON_SALT)
    assert built(tmp_path / "build", targets)
    state = json.loads((tmp_path / "build" / build_all.STATE_FILE).read_text())
    record = state[build_all.SALTS_KEY]["pythonfmu numpy scipy"]
    assert record["versions"] == [f"{p}={version(p)}" for p in ("pythonfmu", "numpy", "scipy")]

    def no_look_up(packages):
        raise AssertionError("the versions were looked up again")

    monkeypatch.setattr(build_all, "_read_versions", no_look_up)
    assert not built(tmp_path / "build", targets)  # from the record, nothing looked up


@pytest.mark.parametrize("record", [["not", "a", "dict"], {"versions": "numpy=1", "files": [], "fingerprint": 1},
                                    {"versions": [1], "files": [3], "fingerprint": []},
                                    {"versions": [], "files": [["nested"]], "fingerprint": []}])
def test_a_damaged_salt_record_is_looked_up_again(tmp_path: Path, monkeypatch, record):
    """A state file whose salt record was damaged or edited by hand: the versions are looked up again and
    recorded afresh, no traceback, and nothing rebuilds that was up to date."""
    monkeypatch.setattr(build_all, "_RACY_NS", 0)
    src = tmp_path / "src.txt"
    src.write_text("x")
    targets = registry(src, build_all.PYTHON_SALT)
    assert built(tmp_path / "build", targets)
    state_file = tmp_path / "build" / build_all.STATE_FILE
    state = json.loads(state_file.read_text())
    good = state[build_all.SALTS_KEY]["pythonfmu numpy scipy"]
    state[build_all.SALTS_KEY]["pythonfmu numpy scipy"] = record
    state_file.write_text(json.dumps(state))
    assert not built(tmp_path / "build", targets)  # the same salt from a fresh look-up: up to date
    assert json.loads(state_file.read_text())[build_all.SALTS_KEY]["pythonfmu numpy scipy"] == good


def test_nothing_recorded_while_a_sys_path_folder_just_changed(tmp_path: Path, monkeypatch):
    """A folder on sys.path changed within the last 2 s (a fresh install, say) may change again within its
    timestamp's granularity: the versions are looked up but not recorded, so the next process looks
    them up again."""
    site = tmp_path / "site"
    site.mkdir()  # its mtime is now
    monkeypatch.syspath_prepend(str(site))
    src = tmp_path / "src.txt"
    src.write_text("x")
    assert built(tmp_path / "build", registry(src, build_all.PYTHON_SALT))
    state = json.loads((tmp_path / "build" / build_all.STATE_FILE).read_text())
    assert "pythonfmu numpy scipy" not in state.get(build_all.SALTS_KEY, {})


@pytest.mark.parametrize("change", ["install", "edit in place", "remove"])
def test_a_changed_package_version_rebuilds(tmp_path: Path, monkeypatch, change: str):
    site = tmp_path / "site"
    site.mkdir()
    if change != "install":
        fake_dist(site, "99.0")
    os.utime(site, (OLD, OLD))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(build_all, "_RACY_NS", 0)  # (utime sets ctime to now) only the stats decide
    build_all._read_versions.cache_clear()
    src = tmp_path / "src.txt"
    src.write_text("x")
    targets = registry(src, build_all.PYTHON_SALT)
    assert built(tmp_path / "build", targets)
    build_all._read_versions.cache_clear()
    assert not built(tmp_path / "build", targets)
    assert build_all._read_versions.cache_info().currsize == 0  # the record was used: nothing looked up

    if change == "install":
        fake_dist(site, "99.0")
        os.utime(site, (OLD + 1, OLD + 1))  # (a real installation gives site a new mtime)
    elif change == "edit in place":  # only the file changes (its folder and site keep their stat)
        (site / "numpy-0.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: numpy\nVersion: 99.1\n")
    else:
        for f in (site / "numpy-0.dist-info").iterdir():
            f.unlink()
        (site / "numpy-0.dist-info").rmdir()
    importlib.invalidate_caches()
    build_all._read_versions.cache_clear()  # as in a new process
    assert built(tmp_path / "build", targets)
    record = json.loads((tmp_path / "build" / build_all.STATE_FILE).read_text())[build_all.SALTS_KEY]
    numpy = record["pythonfmu numpy scipy"]["versions"][1]
    assert numpy == {"install": "numpy=99.0", "edit in place": "numpy=99.1"}.get(change, f"numpy={np_version()}")
    build_all._read_versions.cache_clear()


def np_version() -> str:
    import numpy

    return numpy.__version__


CHECK = """
import sys
from pathlib import Path
from boostsim import build_all

src, out = Path(sys.argv[1]), Path(sys.argv[2])
def make(o, deps):
    (o / "A.out").write_text(src.read_text())
    return o / "A.out"
(outcome,) = build_all.build(out, registry=[build_all.Target("A.out", inputs=lambda: [src], make=make,
                                                             salt=build_all.C_SALT)])
print("built" if outcome.built else "up to date")
"""


def test_a_changed_c_compiler_rebuilds_in_a_new_process(tmp_path: Path):
    cc = tmp_path / "cc"
    src = tmp_path / "src.txt"
    src.write_text("x")

    def check(compiler_version: str) -> str:
        cc.write_text(f"#!/bin/sh\necho 'fakecc {compiler_version}'\n")
        cc.chmod(0o755)
        os.utime(cc, (OLD, OLD))  # the same stat before and after: only its --version tells
        env = {**os.environ, "CC": str(cc)}
        done = subprocess.run([sys.executable, "-c", CHECK, str(src), str(tmp_path / "build")], env=env,
                              capture_output=True, text=True, check=True)
        return done.stdout.strip()

    assert check("1.0") == "built"
    assert check("1.0") == "up to date"
    assert check("2.0") == "built"
