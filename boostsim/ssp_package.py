"""Package an SSP 1.0 system folder and its FMUs into one ``.ssp`` archive.

Layout of the archive (SSP 1.0 requires ``SystemStructure.ssd`` at the root)::

    SystemStructure.ssd      the system's .ssd, with every source= rewritten to resources/<file>
    resources/<name>.fmu     the FMUs, under the file name the .ssd references
    resources/<name>.ssv     the parameter sets the .ssd references

Only the ``source`` attributes of ``ssd:Component`` and ``ssd:ParameterBinding`` change in the
packaged copy (rewritten to ``resources/<file name>``); everything else is kept as written. The
archive is deterministic: sorted entries, fixed timestamps (1980-01-01), fixed permissions, so
equal inputs give byte-identical ``.ssp`` files.

Which FMU file goes into the archive is given per ``source`` name: ``{"Guidance.fmu": path}``. This
allows packaging the same ``.ssd`` with a different implementation of a component (e.g. a C
guidance FMU shipped as ``resources/Guidance.fmu``).
"""
from __future__ import annotations

import os
import zipfile
from pathlib import Path, PurePosixPath
from typing import Mapping, Union

from lxml import etree

PathLike = Union[str, os.PathLike]
SSD_NAME = "SystemStructure.ssd"
RESOURCES = "resources"
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}


class PackageError(ValueError):
    """The system folder or the FMU mapping cannot be packaged (message names the culprit)."""


def find_ssd(ssd_dir: PathLike) -> Path:
    """The .ssd of ``ssd_dir`` (a folder with exactly one .ssd, or the .ssd file itself)."""
    path = Path(ssd_dir)
    if path.is_file():
        if path.suffix.lower() != ".ssd":
            raise PackageError(f"{path}: not an .ssd file")
        return path
    if not path.is_dir():
        raise PackageError(f"{path}: no such file or folder")
    found = sorted(path.glob("*.ssd"))
    if len(found) != 1:
        raise PackageError(f"{path}: expected exactly one .ssd file, found {len(found)} "
                           f"({', '.join(p.name for p in found) or 'none'}); pass the .ssd file instead")
    return found[0]


def _relative_source(source: str, where: str) -> PurePosixPath:
    if source is None or ":" in source or source.startswith(("/", "\\")):
        raise PackageError(f"{where}: source {source!r} must be a relative path")
    return PurePosixPath(source.replace("\\", "/"))


def packaged_ssd(ssd: Path, fmus: Mapping[str, PathLike]) -> tuple[bytes, dict[str, Path]]:
    """The rewritten ``SystemStructure.ssd`` and the archive entries ``resources/...`` -> file."""
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    try:
        tree = etree.parse(str(ssd), parser)
    except (OSError, etree.XMLSyntaxError) as e:
        raise PackageError(f"{ssd}: cannot read: {e}") from None
    root = tree.getroot()
    entries: dict[str, Path] = {}
    used: set[str] = set()

    def add(name: str, path: Path, where: str) -> str:
        entry = f"{RESOURCES}/{name}"
        if entry in entries and entries[entry].resolve() != path.resolve():
            raise PackageError(f"{where}: two different files would be packaged as {entry}")
        entries[entry] = path
        return entry

    for comp in root.iter(f"{{{_NS['ssd']}}}Component"):
        where = f"{ssd.name}: Component {comp.get('name')}"
        source = comp.get("source")
        rel = _relative_source(source, where)
        if source not in fmus:
            raise PackageError(f"{where}: no FMU given for source '{source}' (given: {', '.join(sorted(fmus)) or 'none'})")
        fmu = Path(fmus[source])
        if not fmu.is_file():
            raise PackageError(f"{where}: FMU file {fmu} not found")
        used.add(source)
        comp.set("source", add(rel.name, fmu, where))
    unused = sorted(set(fmus) - used)
    if unused:
        raise PackageError(f"{ssd.name}: FMUs given for sources the .ssd does not reference: {', '.join(unused)}")
    for b in root.iter(f"{{{_NS['ssd']}}}ParameterBinding"):
        source = b.get("source")
        if source is None:  # inline parameter values
            continue
        where = f"{ssd.name}: ParameterBinding {source}"
        rel = _relative_source(source, where)
        path = ssd.parent / rel
        if not path.is_file():
            raise PackageError(f"{where}: parameter file {path} not found")
        b.set("source", add(rel.name, path, where))
    data = etree.tostring(tree, xml_declaration=True, encoding="UTF-8")
    return (data if data.endswith(b"\n") else data + b"\n"), entries


def package_ssp(ssd_dir: PathLike, fmus: Mapping[str, PathLike], out: PathLike) -> Path:
    """Write the ``.ssp`` archive ``out`` from the system in ``ssd_dir`` and the given FMUs.

    Args:
        ssd_dir: folder with exactly one ``.ssd`` (or the ``.ssd`` file); its ``.ssv`` files are
            found through the ``ParameterBinding`` sources.
        fmus: ``source`` name used in the ``.ssd`` (``"Vehicle.fmu"``) -> FMU file to package; every
            component source needs one, and every entry must be used.
        out: the ``.ssp`` file to write (its folder is created; written atomically).

    Raises:
        PackageError: missing/extra FMUs, missing parameter files, absolute sources, bad XML.
    """
    ssd = find_ssd(ssd_dir)
    data, entries = packaged_ssd(ssd, fmus)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    files: dict[str, Union[bytes, Path]] = {SSD_NAME: data, **entries}
    with zipfile.ZipFile(tmp, "w") as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.create_system = 3
            info.external_attr = 0o644 << 16
            content = files[name]
            payload = content if isinstance(content, bytes) else Path(content).read_bytes()
            # FMUs are zip archives already: store them; compress the XML
            info.compress_type = zipfile.ZIP_STORED if name.endswith(".fmu") else zipfile.ZIP_DEFLATED
            zf.writestr(info, payload)
    os.replace(tmp, out)
    return out
