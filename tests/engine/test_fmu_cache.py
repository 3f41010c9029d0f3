"""Extracted FMUs kept by content (orchestrator/fmu_cache.py, issue 18 start-up)."""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from orchestrator import fmu_cache
from orchestrator.errors import SspError


def _fmu(path: Path, text: str = "<fmiModelDescription/>") -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", text)
        zf.writestr("resources/model.py", "x = 1\n")
    return path


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv(fmu_cache.CACHE_ENV, str(root))
    return root


def test_same_bytes_reuse_one_folder_other_bytes_get_their_own(tmp_path: Path, cache: Path) -> None:
    a = _fmu(tmp_path / "a.fmu")
    first, cached = fmu_cache.extract(a, "a.fmu", "x-")
    assert cached and Path(first).parent == cache
    (Path(first) / "resources" / "__pycache__").mkdir()  # what a Python FMU leaves behind
    copy = tmp_path / "copy.fmu"
    copy.write_bytes(a.read_bytes())
    again, cached = fmu_cache.extract(copy, "copy.fmu", "x-")
    assert cached and again == first and (Path(again) / "resources" / "__pycache__").is_dir()
    other, _ = fmu_cache.extract(_fmu(tmp_path / "b.fmu", "<other/>"), "b.fmu", "x-")
    assert other != first
    assert sorted(p.name for p in cache.iterdir()) == sorted([Path(first).name, Path(other).name])


def test_a_modified_or_incomplete_copy_is_extracted_afresh(tmp_path: Path, cache: Path) -> None:
    a = _fmu(tmp_path / "a.fmu")
    folder, _ = fmu_cache.extract(a, "a.fmu", "x-")
    (Path(folder) / "resources" / "model.py").write_text("x = 2  # rewritten\n")
    again, cached = fmu_cache.extract(a, "a.fmu", "x-")
    assert cached and (Path(again) / "resources" / "model.py").read_text() == "x = 1\n"
    (Path(again) / fmu_cache.MARKER).unlink()  # an extraction that never finished
    third, _ = fmu_cache.extract(a, "a.fmu", "x-")
    assert (Path(third) / fmu_cache.MARKER).is_file()


def test_off_extracts_into_a_temporary_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(fmu_cache.CACHE_ENV, "off")
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    folder, cached = fmu_cache.extract(_fmu(tmp_path / "a.fmu"), "a.fmu", "orchestrator-a-")
    assert not cached and Path(folder).name.startswith("orchestrator-a-") and Path(folder).parent == tmp_path


def test_an_unsafe_archive_is_refused_and_leaves_nothing(tmp_path: Path, cache: Path) -> None:
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(bad, "w") as zf:
        zf.writestr("../escape.txt", "no")
    with pytest.raises(SspError, match="escape"):
        fmu_cache.extract(bad, "bad.fmu", "x-")
    assert not any(p for p in cache.iterdir() if not p.name.startswith(".")) if cache.exists() else True
    assert not (tmp_path / "escape.txt").exists()


def test_the_oldest_beyond_keep_are_removed(tmp_path: Path, cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    monkeypatch.setattr(fmu_cache, "KEEP", 2)
    folders = []
    for k in range(4):
        folders.append(fmu_cache.extract(_fmu(tmp_path / f"{k}.fmu", f"<m{k}/>"), f"{k}.fmu", "x-")[0])
        os.utime(folders[-1], (1000.0 + k, 1000.0 + k))  # distinct ages, oldest first
    kept = sorted(p.name for p in cache.iterdir() if not p.name.startswith("."))
    assert kept == sorted(Path(f).name for f in folders[-2:])
