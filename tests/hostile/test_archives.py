"""Hostile .ssp archives through ``boostsim run`` (issue 9, point 3: bounded archives).

Every case is generated from the small Ramp system (tests/engine/fixtures: Source.fmu and Gain.fmu
built with pythonfmu, ramp.ssd, source.ssv) and run as a user types it, in its own folder with its own
TMPDIR. Each asserts the exit code, the first line of the message, that there is no traceback and that
nothing is written outside the out dir (TMPDIR is empty afterwards, the folder holds only the input and
``out/``). The limits are those of docs/limits.md ("Archive limits"), read from orchestrator.ssp.
"""
from __future__ import annotations

import io
import os
import shutil
import struct
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import pytest

from orchestrator import ssp as limits

FIXTURES = Path(__file__).resolve().parents[1] / "engine" / "fixtures"
BOOSTSIM = Path(sys.executable).with_name("boostsim")
SSD = (FIXTURES / "ramp.ssd").read_text()
ARCHIVE_SSD = (SSD.replace('source="Source.fmu"', 'source="resources/Source.fmu"')
               .replace('source="Gain.fmu"', 'source="resources/Gain.fmu"')
               .replace('source="source.ssv"', 'source="resources/source.ssv"')
               .replace("<!--TRANSFORM-->", "").replace("<!--STOP-->", ""))


@pytest.fixture(scope="module")
def fmus(ramp_fmus: Path) -> dict[str, bytes]:
    """The contents of Source.fmu and Gain.fmu (tests/conftest.py builds them)."""
    return {name: (ramp_fmus / f"{name}.fmu").read_bytes() for name in ("Source", "Gain")}


def entries(fmus: dict[str, bytes], ssd: str = ARCHIVE_SSD) -> dict[str, bytes]:
    """The entries of the valid archive."""
    return {"SystemStructure.ssd": ssd.encode(), "resources/Source.fmu": fmus["Source"],
            "resources/Gain.fmu": fmus["Gain"], "resources/source.ssv": (FIXTURES / "source.ssv").read_bytes()}


def write_zip(path: Path, items: dict[str, bytes], compress: int = zipfile.ZIP_DEFLATED) -> Path:
    with zipfile.ZipFile(path, "w", compress) as zf:
        for name, data in items.items():
            zf.writestr(zipfile.ZipInfo(name) if name.endswith("/") else name, data)
    return path


def fmu_with(fmu: bytes, extra: dict[str, bytes]) -> bytes:
    """A copy of an FMU with ``extra`` entries added (or replaced)."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(fmu)) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename not in extra:
                dst.writestr(info, src.read(info))
        for name, data in extra.items():
            dst.writestr(name, data)
    return out.getvalue()


def patch(path: Path, name: str, *, file_size: Optional[int] = None, compress_size: Optional[int] = None,
          flags: Optional[int] = None, method: Optional[int] = None) -> None:
    """Rewrite header fields of entry ``name`` in both its local and central directory headers."""
    data = bytearray(path.read_bytes())
    target = name.encode()
    # (signature, offset of flags, method, compressed size, uncompressed size, name length; header size)
    for sig, off_flags, off_method, off_csize, off_usize, off_nlen, head in (
            (b"PK\x03\x04", 6, 8, 18, 22, 26, 30), (b"PK\x01\x02", 8, 10, 20, 24, 28, 46)):
        i = data.find(sig)
        while i >= 0:
            n = struct.unpack_from("<H", data, i + off_nlen)[0]
            if bytes(data[i + head:i + head + n]) == target:
                if flags is not None:
                    struct.pack_into("<H", data, i + off_flags, flags)
                if method is not None:
                    struct.pack_into("<H", data, i + off_method, method)
                if compress_size is not None:
                    struct.pack_into("<I", data, i + off_csize, compress_size)
                if file_size is not None:
                    struct.pack_into("<I", data, i + off_usize, file_size)
            i = data.find(sig, i + 4)
    path.write_bytes(bytes(data))


def corrupt(path: Path, name: str) -> None:
    """Overwrite the middle of entry ``name``'s compressed data."""
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(name)
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    mid, n = start + info.compress_size // 3, min(64, info.compress_size // 3)
    data[mid:mid + n] = b"\xff" * n
    path.write_bytes(bytes(data))


@dataclass
class Case:
    name: str
    make: Callable[[Path, dict], Path]  # (case folder, fmus) -> the .ssp
    exit_code: int
    first_line: str  # a fragment of the first line of stderr (exit 2) or "" for a successful run
    args: tuple[str, ...] = ()
    leftovers: tuple[str, ...] = field(default_factory=tuple)  # extra names allowed next to the input


def _valid(d: Path, f: dict) -> Path:
    return write_zip(d / "ramp.ssp", entries(f))


def _unused_bomb(d: Path, f: dict) -> Path:
    # 64 MiB of zeros (about 64 KiB compressed, ratio 1000) that the system does not use: never extracted
    return write_zip(d / "ramp.ssp", {**entries(f), "extra/bomb.bin": bytes(64 << 20)})


def _used_bomb_in_fmu(d: Path, f: dict) -> Path:
    e = entries(f)
    e["resources/Gain.fmu"] = fmu_with(f["Gain"], {"resources/zeros.bin": bytes(8 << 20)})
    return write_zip(d / "ramp.ssp", e)


def _used_bomb_ssv(d: Path, f: dict) -> Path:
    # the .ssv the system binds, padded with 8 MiB of blanks: ratio about 1000
    ssv = (FIXTURES / "source.ssv").read_bytes().replace(b"<ssv:Parameters>", b"<ssv:Parameters>" + b" " * (8 << 20))
    return write_zip(d / "ramp.ssp", {**entries(f), "resources/source.ssv": ssv})


def _huge_ssd(d: Path, f: dict) -> Path:
    padding = "<!--" + " " * (limits.MAX_XML_BYTES + 1) + "-->"
    return write_zip(d / "ramp.ssp", entries(f, ARCHIVE_SSD.replace("<ssd:System ", padding + "<ssd:System ", 1)),
                     compress=zipfile.ZIP_DEFLATED)


def _declared_huge_fmu(d: Path, f: dict) -> Path:
    # headers claim 1.5 GiB stored (ratio 1): over the total limit, refused before reading a byte
    p = write_zip(d / "ramp.ssp", entries(f), compress=zipfile.ZIP_STORED)
    patch(p, "resources/Source.fmu", file_size=3 << 29, compress_size=3 << 29)
    return p


def _declared_ratio(d: Path, f: dict) -> Path:
    # headers claim the Gain FMU inflates to 1 GiB from its real compressed size
    p = write_zip(d / "ramp.ssp", entries(f))
    patch(p, "resources/Gain.fmu", file_size=1 << 30)
    return p


def _lying_small_size(d: Path, f: dict) -> Path:
    # headers claim 1000 bytes for the FMU: zipfile stops there and the CRC check fails
    p = write_zip(d / "ramp.ssp", entries(f))
    patch(p, "resources/Gain.fmu", file_size=1000)
    return p


def _corrupted_used(d: Path, f: dict) -> Path:
    p = write_zip(d / "ramp.ssp", {**entries(f), "resources/source.ssv": (FIXTURES / "source.ssv").read_bytes() * 40})
    corrupt(p, "resources/source.ssv")
    return p


def _corrupted_fmu(d: Path, f: dict) -> Path:
    p = write_zip(d / "ramp.ssp", entries(f))
    corrupt(p, "resources/Source.fmu")
    return p


def _corrupted_unused(d: Path, f: dict) -> Path:
    import random

    p = write_zip(d / "ramp.ssp", {**entries(f), "docs/readme.txt": random.Random(0).randbytes(20000)})
    corrupt(p, "docs/readme.txt")
    return p


def _not_a_zip(d: Path, f: dict) -> Path:
    (d / "ramp.ssp").write_text("this is not a zip archive\n")
    return d / "ramp.ssp"


def _empty_file(d: Path, f: dict) -> Path:
    (d / "ramp.ssp").write_bytes(b"")
    return d / "ramp.ssp"


def _truncated(d: Path, f: dict) -> Path:
    p = write_zip(d / "ramp.ssp", entries(f))
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return p


def _zip_slip(d: Path, f: dict) -> Path:
    return write_zip(d / "ramp.ssp", {**entries(f), "../evil.txt": b"escaped"})


def _absolute(d: Path, f: dict) -> Path:
    return write_zip(d / "ramp.ssp", {**entries(f), "/tmp/evil-absolute.txt": b"escaped"})


def _symlink(d: Path, f: dict) -> Path:
    p = d / "ramp.ssp"
    with zipfile.ZipFile(p, "w") as zf:
        for name, data in entries(f).items():
            zf.writestr(name, data)
        link = zipfile.ZipInfo("resources/link")
        link.external_attr = (0o120777 << 16)
        zf.writestr(link, "/etc/passwd")
    return p


def _source_outside(d: Path, f: dict) -> Path:
    return write_zip(d / "ramp.ssp", entries(f, ARCHIVE_SSD.replace('source="resources/Gain.fmu"',
                                                                    'source="../Gain.fmu"')))


def _no_ssd(d: Path, f: dict) -> Path:
    e = entries(f)
    del e["SystemStructure.ssd"]
    return write_zip(d / "ramp.ssp", e)


def _missing_fmu(d: Path, f: dict) -> Path:
    e = entries(f)
    del e["resources/Gain.fmu"]
    return write_zip(d / "ramp.ssp", e)


def _missing_ssv(d: Path, f: dict) -> Path:
    e = entries(f)
    del e["resources/source.ssv"]
    return write_zip(d / "ramp.ssp", e)


def _two_ssds(d: Path, f: dict) -> Path:
    e = entries(f)
    e["Variant.ssd"] = e.pop("SystemStructure.ssd")
    e["Other.ssd"] = e["Variant.ssd"]
    return write_zip(d / "ramp.ssp", e)


def _too_many_entries(d: Path, f: dict) -> Path:
    e = entries(f)
    e.update({f"junk/{i}": b"" for i in range(limits.MAX_ENTRIES)})
    return write_zip(d / "ramp.ssp", e, compress=zipfile.ZIP_STORED)


def _encrypted(d: Path, f: dict) -> Path:
    p = write_zip(d / "ramp.ssp", entries(f))
    patch(p, "resources/source.ssv", flags=0x1)
    return p


def _unknown_method(d: Path, f: dict) -> Path:
    p = write_zip(d / "ramp.ssp", entries(f))
    patch(p, "resources/source.ssv", method=99)
    return p


def _fmu_not_a_zip(d: Path, f: dict) -> Path:
    return write_zip(d / "ramp.ssp", {**entries(f), "resources/Gain.fmu": b"\x7fELF not an fmu"})


def _fmu_zip_slip(d: Path, f: dict) -> Path:
    e = entries(f)
    e["resources/Gain.fmu"] = fmu_with(f["Gain"], {"../../evil.txt": b"escaped"})
    return write_zip(d / "ramp.ssp", e)


def _fmu_huge_model_description(d: Path, f: dict) -> Path:
    e = entries(f)
    with zipfile.ZipFile(io.BytesIO(f["Gain"])) as zf:
        md = zf.read("modelDescription.xml")
    md = md.replace(b"<fmiModelDescription", b"<!--" + b" " * (limits.MAX_XML_BYTES + 1) + b"-->\n<fmiModelDescription", 1)
    e["resources/Gain.fmu"] = fmu_with(f["Gain"], {"modelDescription.xml": md})
    return write_zip(d / "ramp.ssp", e)


CASES = [
    Case("valid", _valid, 0, ""),
    Case("unused zip bomb is not extracted", _unused_bomb, 0, ""),
    Case("corrupted unused entry is not read", _corrupted_unused, 0, ""),
    Case("zip bomb inside a used FMU", _used_bomb_in_fmu, 2, "entry 'resources/zeros.bin': compression ratio"),
    Case("zip bomb in the bound .ssv", _used_bomb_ssv, 2, "entry 'resources/source.ssv': compression ratio"),
    Case("huge SystemStructure.ssd", _huge_ssd, 2, "entry 'SystemStructure.ssd': XML file of 33,556,813 bytes exceeds the limit of 33,554,432 bytes"),
    Case("declared size over the total limit", _declared_huge_fmu, 2,
         "entry 'resources/Source.fmu': brings the uncompressed size to 1.5 GiB, over the limit of 1 GiB"),
    Case("declared compression ratio", _declared_ratio, 2, "entry 'resources/Gain.fmu': compression ratio"),
    Case("declared size smaller than the data", _lying_small_size, 2,
         "entry 'resources/Gain.fmu': corrupted or unreadable data"),
    Case("corrupted deflate data in the .ssv", _corrupted_used, 2,
         "entry 'resources/source.ssv': corrupted or unreadable data"),
    Case("corrupted deflate data in an FMU", _corrupted_fmu, 2,
         "entry 'resources/Source.fmu': corrupted or unreadable data"),
    Case("not a zip", _not_a_zip, 2, "ramp.ssp: not a valid zip archive"),
    Case("empty file", _empty_file, 2, "ramp.ssp: not a valid zip archive"),
    Case("truncated archive", _truncated, 2, "ramp.ssp: not a valid zip archive"),
    Case("zip slip", _zip_slip, 2, "entry '../evil.txt': path escapes the extraction folder"),
    Case("absolute entry", _absolute, 2, "entry '/tmp/evil-absolute.txt': absolute path not allowed"),
    Case("symbolic link entry", _symlink, 2, "entry 'resources/link': symbolic links are not allowed"),
    Case("component source outside the archive", _source_outside, 2, "source '../Gain.fmu' points outside the archive"),
    Case("no SystemStructure.ssd", _no_ssd, 2, "ramp.ssp: SystemStructure.ssd missing from the archive"),
    Case("missing FMU entry", _missing_fmu, 2, "FMU file 'resources/Gain.fmu' not found"),
    Case("missing .ssv entry", _missing_ssv, 2, "parameter file 'resources/source.ssv' not found"),
    Case("two .ssd, none chosen", _two_ssds, 2,
         "SystemStructure.ssd missing from the archive (it has: Other.ssd, Variant.ssd; choose one with --system"),
    Case("two .ssd, --system chooses", _two_ssds, 0, "", ("--system", "Variant.ssd")),
    Case("--system names a missing .ssd", _two_ssds, 2, "system 'Missing.ssd' not found (the archive has: Other.ssd",
         ("--system", "Missing.ssd")),
    Case("too many entries", _too_many_entries, 2, f"entries exceed the limit of {limits.MAX_ENTRIES} entries"),
    Case("encrypted entry", _encrypted, 2, "entry 'resources/source.ssv': corrupted or unreadable data"),
    Case("unknown compression method", _unknown_method, 2, "entry 'resources/source.ssv': corrupted or unreadable"),
    Case("FMU that is not a zip", _fmu_not_a_zip, 2, "resources/Gain.fmu: not a valid zip archive"),
    Case("zip slip inside an FMU", _fmu_zip_slip, 2, "entry '../../evil.txt': path escapes the extraction folder"),
    Case("huge modelDescription.xml", _fmu_huge_model_description, 2,
         "entry 'modelDescription.xml': XML file of 33,5"),
]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_archive(case: Case, fmus: dict, tmp_path: Path) -> None:
    work, tmp = tmp_path / "case", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    archive = case.make(work, fmus)
    before = sorted(p.name for p in work.iterdir())
    env = {**os.environ, "TMPDIR": str(tmp)}
    proc = subprocess.run([str(BOOSTSIM), "run", archive.name, "--out", "out", "--no-progress", *case.args],
                          cwd=work, env=env, capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == case.exit_code, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    if case.exit_code:
        first = proc.stderr.splitlines()[0] if proc.stderr else ""
        assert first.startswith("error: ") and case.first_line in first, first
    else:
        assert (work / "out" / "results.csv").is_file()
    assert list(tmp.iterdir()) == [], "temporary files left behind"
    after = sorted(p.name for p in work.iterdir())
    assert set(after) <= set(before) | {"out"}, after
    assert not (tmp_path / "evil.txt").exists() and not Path("/tmp/evil-absolute.txt").exists()


def test_only_used_entries_are_extracted(fmus: dict, tmp_path: Path) -> None:
    """In-process: what open_system extracts is the .ssd and what it references, nothing else."""
    import orchestrator

    archive = _unused_bomb(tmp_path, fmus)
    with orchestrator.load(archive) as system:
        extracted = sorted(p.relative_to(system._tmpdir).as_posix() for p in Path(system._tmpdir).rglob("*")
                           if p.is_file())
    assert extracted == ["SystemStructure.ssd", "resources/Gain.fmu", "resources/Source.fmu", "resources/source.ssv"]


def test_huge_ssd_file_is_refused_before_parsing(tmp_path: Path) -> None:
    """A plain .ssd over the XML limit is refused by size, not parsed."""
    path = tmp_path / "huge.ssd"
    with open(path, "wb") as f:
        f.truncate(limits.MAX_XML_BYTES + 1)  # sparse: no memory, no parsing
    proc = subprocess.run([str(BOOSTSIM), "run", str(path), "--no-progress"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines()[0] == "error: huge.ssd: XML file of 33,554,433 bytes exceeds the limit of " \
                                          "33,554,432 bytes (32 MiB; docs/limits.md)", proc.stderr
