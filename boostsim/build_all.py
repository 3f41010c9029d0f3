"""What ``boostsim build`` builds: a registry of targets, rebuilt only when their inputs change.

A :class:`Target` names its output file (inside the build folder), the files whose content
decides whether it is up to date (``inputs``), the targets it needs first (``needs``) and a
``make`` function. :func:`build` walks :data:`TARGETS` in dependency order; a target is skipped
when its output exists and the hash of its inputs, of the outputs of the targets it needs and of
its ``salt`` equals the one recorded in ``<build>/.boostsim-build.json`` by its last build (and the
output still has the recorded hash). ``force=True`` rebuilds everything. A :class:`Salt` (the tool
versions of the built-in targets) is computed only when a target that has it is checked; the package
versions in it are kept in the state file while nothing they were read from has changed (the C
compiler is asked once per process).

Adding a target (e.g. another guidance FMU and a second system)::

    from boostsim.build_all import TARGETS, Target, files_under, ssp_target
    TARGETS.append(Target("MyGuidance.fmu", inputs=lambda: files_under(ROOT / "fmus/my_guidance"),
                          make=lambda out, deps: my_build(out)))
    TARGETS.append(ssp_target("MyAscent.ssp", ROOT / "ssp/my/MyAscent.ssd",
                              {"MyGuidance.fmu": "MyGuidance.fmu", "Vehicle.fmu": "Vehicle.fmu"}))

The registry builds ``GuidanceC.fmu`` (the C guidance, ``fmus/guidance_c``, with the system C
compiler) and ``BoostAscent-CGuidance.ssp`` (``ssp/cguidance/BoostAscent-CGuidance.ssd``: the
nominal system with ``GuidanceC.fmu`` as the component ``Guidance``) that way.

``make(out_dir, deps)`` gets the build folder and ``{needed target name: its output path}`` and
returns the path it wrote (normally ``out_dir / target.name``).
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Mapping, Optional, Sequence, Union

PathLike = Union[str, os.PathLike]
ROOT = Path(__file__).resolve().parent.parent
STATE_FILE = ".boostsim-build.json"
SALTS_KEY = "(salts)"  # the state's record of cached salts, beside the targets' records
_SKIP_DIRS = {"__pycache__", ".pytest_cache", ".git"}
_SKIP_SUFFIXES = (".pyc", ".pyo")


@dataclass
class Target:
    """One build product ``<build>/<name>``."""

    name: str
    inputs: Callable[[], Iterable[Path]]  # files whose content decides whether to rebuild
    make: Callable[[Path, dict[str, Path]], Path]
    needs: Sequence[str] = ()
    salt: "SaltLike" = ""  # e.g. tool versions: part of the hash (a Salt: computed when checked)
    description: str = ""


@dataclass
class Outcome:
    """What :func:`build` did for one target."""

    name: str
    path: Path
    built: bool  # False: up to date, skipped
    seconds: float = 0.0


def files_under(*paths: PathLike) -> list[Path]:
    """Every file under the given files/folders (sorted; caches and bytecode left out)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            out.append(p)
            continue
        for dirpath, dirnames, filenames in os.walk(p):
            dirnames[:] = sorted(d for d in dirnames if d not in _SKIP_DIRS)
            out += [Path(dirpath) / f for f in sorted(filenames) if not f.endswith(_SKIP_SUFFIXES)]
    return sorted(set(out))


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class Salt:
    """A salt computed only when a target that has it is checked (not when the registry is defined).

    ``compute(versions)`` returns it; ``versions("numpy", ...)`` gives ``["numpy=2.4.6", ...]`` (or
    ``numpy=missing``), read with ``importlib.metadata`` (~30 ms with its import) or taken from the
    build state's record while nothing they were read from has changed (:func:`_fingerprint`).
    """

    name: str
    compute: Callable[[Callable[..., list[str]]], str]


SaltLike = Union[str, Salt]


def _stat_key(path: str) -> Optional[list[int]]:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_mtime_ns, st.st_ctime_ns, st.st_size, st.st_ino, st.st_dev]


#: a fingerprinted file changed this recently may still change within its timestamp's granularity
_RACY_NS = 2_000_000_000


def _fingerprint(files: Sequence[str]) -> Optional[list]:
    """What ``importlib.metadata``'s version look-ups depend on: the interpreter, ``sys.path`` and the
    state of each of its folders (installing, upgrading or removing a package adds or removes an entry
    there, which changes the folder's mtime), the metadata files the versions were read from. ``None``:
    not safely cacheable (a distribution finder besides the standard path finder, or a file changed in
    the last 2 s, whose next change could hide in its timestamp's granularity)."""
    import importlib.machinery
    import time

    finders = [f for f in sys.meta_path if hasattr(f, "find_distributions")]
    if finders != [importlib.machinery.PathFinder]:
        return None
    stats = [_stat_key(p or ".") for p in sys.path] + [_stat_key(f) for f in files]
    recent = time.time_ns() - _RACY_NS
    if any(st is not None and max(st[0], st[1]) >= recent for st in stats):
        return None
    return [sys.version, sys.executable, list(sys.path), list(files), stats]


@functools.lru_cache(maxsize=None)  # once per process
def _read_versions(packages: tuple[str, ...]) -> tuple[tuple[str, ...], Optional[tuple[str, ...]]]:
    """``("pkg=version", ...)`` and the metadata files read (``None``: some not from a folder)."""
    from importlib.metadata import PackageNotFoundError, distribution

    found: list[str] = []
    files: Optional[list[str]] = []
    for pkg in packages:
        try:
            dist = distribution(pkg)
        except PackageNotFoundError:
            found.append(f"{pkg}=missing")  # its later installation changes a sys.path folder
            continue
        found.append(f"{pkg}={dist.version}")
        where = getattr(dist, "_path", None)  # the .dist-info folder of a PathDistribution
        if files is not None and isinstance(where, Path):
            files += [str(where), str(where / "METADATA"), str(where / "PKG-INFO")]
        else:
            files = None  # metadata from elsewhere (a zip, another finder): not cached
    return tuple(found), (tuple(files) if files is not None else None)


def _salt_value(salt: SaltLike, cache: dict) -> tuple[str, bool]:
    """``(salt, whether cache changed)``; ``cache`` is the build state's record of package versions."""
    if isinstance(salt, str):
        return salt, False
    changed = False

    def versions(*packages: str) -> list[str]:
        nonlocal changed
        key = " ".join(packages)
        rec = cache.get(key)
        if (isinstance(rec, dict) and isinstance(rec.get("files"), list) and isinstance(rec.get("versions"), list)
                and all(isinstance(f, str) for f in rec["files"] + rec["versions"])  # a hand-edited state: look up
                and rec.get("fingerprint") is not None and _fingerprint(rec["files"]) == rec["fingerprint"]):
            return list(rec["versions"])
        found, files = _read_versions(packages)
        fp = _fingerprint(files) if files is not None else None
        if fp is None:
            changed |= cache.pop(key, None) is not None
        else:
            cache[key] = {"versions": list(found), "files": list(files), "fingerprint": fp}
            changed = True
        return list(found)

    return salt.compute(versions), changed


#: the Python FMUs': the interpreter and the packages baked into a Python FMU (their versions are recorded in it)
PYTHON_SALT = Salt("python", lambda versions: " ".join([sys.version.split()[0], sys.executable,
                                                         *versions("pythonfmu", "numpy", "scipy")]))


def python_fmu_target(name: str, script: PathLike, package: PathLike = ROOT / "fmus",
                      extra_inputs: Sequence[PathLike] = (), standalone: bool = False) -> Target:
    """A pythonfmu adapter built with :func:`boostsim.build.build_python_fmu` (embeds ``package``);
    ``standalone``: with its own CPython and numpy (``name`` may name a subfolder, ``standalone/X.fmu``)."""
    script, package = Path(script), Path(package)

    def make(out_dir: Path, deps: dict[str, Path]) -> Path:
        from .build import build_python_fmu

        path = build_python_fmu(script, (out_dir / name).parent, standalone=standalone)
        if path != out_dir / name:
            raise RuntimeError(f"{script} built {path.name}, expected {name}")
        return path

    if standalone:
        extra_inputs = (*extra_inputs, ROOT / "boostsim" / "standalone.py")
    return Target(name, inputs=lambda: files_under(script, package, ROOT / "boostsim" / "build.py",
                                                    ROOT / "boostsim" / "fmi_shim.c", *extra_inputs),
                  make=make, salt=PYTHON_SALT, description=f"FMU from {script.relative_to(ROOT) if script.is_relative_to(ROOT) else script}")


def bound_files(ssd: PathLike) -> list[Path]:
    """The parameter files an ``.ssd`` binds (``ssd:ParameterBinding/@source``, e.g. ``../vehicle.ssv``)."""
    from lxml import etree

    ssd = Path(ssd)
    try:
        root = etree.parse(str(ssd), etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    except (OSError, etree.XMLSyntaxError):
        return []  # the packager reports it
    tag = "{http://ssp-standard.org/SSP1/SystemStructureDescription}ParameterBinding"
    return [ssd.parent / b.get("source") for b in root.iter(tag) if b.get("source")]


def ssp_target(name: str, ssd: PathLike, fmus: Mapping[str, str]) -> Target:
    """An ``.ssp`` from one ``.ssd`` (its folder's .ssv files and the ones it binds elsewhere are
    inputs) and FMU targets by source name."""
    ssd = Path(ssd)

    def make(out_dir: Path, deps: dict[str, Path]) -> Path:
        from .ssp_package import package_ssp

        return package_ssp(ssd, {src: deps[target] for src, target in fmus.items()}, out_dir / name)

    def inputs() -> list[Path]:
        here = sorted(ssd.parent.glob("*.ssv"))
        resolved = {p.resolve() for p in here}
        elsewhere = [p for p in bound_files(ssd) if p.resolve() not in resolved]
        return [ssd, *here, *elsewhere, ROOT / "boostsim" / "ssp_package.py"]

    return Target(name, inputs=inputs,
                  make=make, needs=tuple(dict.fromkeys(fmus.values())),
                  description=f"SSP from {ssd.relative_to(ROOT) if ssd.is_relative_to(ROOT) else ssd}")


@functools.lru_cache(maxsize=None)  # once per process (it runs `cc --version`)
def _c_compiler() -> str:
    """The C compiler's path and ``--version``'s first line. Never cached across processes: ``cc`` may
    be a wrapper (ccache, an alternatives script) whose ``--version`` comes from another compiler that
    no fingerprint of ``cc`` would see change."""
    import shutil
    import subprocess

    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or "none"
    try:
        cc_version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
        cc_version = cc_version.splitlines()[0] if cc_version else ""
    except (OSError, subprocess.SubprocessError):
        cc_version = "unavailable"
    return f"cc={cc} ({cc_version})"


#: the C FMUs': the compiler and fmpy (its FMI 2.0 headers are compiled in)
C_SALT = Salt("c", lambda versions: f"{_c_compiler()} {versions('fmpy')[0]} "
                                     f"SOURCE_DATE_EPOCH={os.environ.get('SOURCE_DATE_EPOCH', '')}")


def c_guidance_target(name: str = "GuidanceC.fmu", fmi3: bool = False) -> Target:
    """``GuidanceC.fmu`` with :func:`boostsim.build_c.build_c_fmu` (system C compiler, default table);
    ``fmi3``: ``GuidanceC3.fmu`` (same law, FMI 3.0) with :func:`boostsim.build_c.build_c3_fmu`."""
    sources = ROOT / "fmus" / "guidance_c"
    table = ROOT / "ssp" / "guidance_c_table.ssv"  # the table start values compiled in

    def make(out_dir: Path, deps: dict[str, Path]) -> Path:
        from .build_c import CBuildError, build_c3_fmu, build_c_fmu

        from .build import BuildError

        try:
            path = (build_c3_fmu if fmi3 else build_c_fmu)(out_dir)
        except CBuildError as e:
            raise BuildError(str(e)) from None
        if path.name != name:
            raise RuntimeError(f"the C build made {path.name}, expected {name}")
        return path

    return Target(name, inputs=lambda: files_under(sources, table, ROOT / "fmus" / "common" / "units.py",
                                                  ROOT / "boostsim" / "build_c.py"),
                  make=make, salt=C_SALT,
                  description=f"FMU{' (FMI 3.0)' if fmi3 else ''} from fmus/guidance_c (C compiler)")


#: everything ``boostsim build`` makes, in any order (dependencies are resolved by ``needs``)
TARGETS: list[Target] = [
    python_fmu_target("Vehicle.fmu", ROOT / "fmus" / "vehicle" / "vehicle_fmu.py"),
    python_fmu_target("Guidance.fmu", ROOT / "fmus" / "guidance" / "guidance_fmu.py"),
    ssp_target("BoostAscent.ssp", ROOT / "ssp" / "BoostAscent.ssd",
               {"Guidance.fmu": "Guidance.fmu", "Vehicle.fmu": "Vehicle.fmu"}),
    c_guidance_target("GuidanceC.fmu"),
    ssp_target("BoostAscent-CGuidance.ssp", ROOT / "ssp" / "cguidance" / "BoostAscent-CGuidance.ssd",
               {"GuidanceC.fmu": "GuidanceC.fmu", "Vehicle.fmu": "Vehicle.fmu"}),
    c_guidance_target("GuidanceC3.fmu", fmi3=True),
    ssp_target("BoostAscent-CGuidance3.ssp", ROOT / "ssp" / "cguidance3" / "BoostAscent-CGuidance3.ssd",
               {"GuidanceC3.fmu": "GuidanceC3.fmu", "Vehicle.fmu": "Vehicle.fmu"}),
]
#: what ``boostsim build --standalone`` makes: FMUs that carry their CPython + numpy, and their system
STANDALONE_TARGETS: list[Target] = [
    python_fmu_target("standalone/Vehicle.fmu", ROOT / "fmus" / "vehicle" / "vehicle_fmu.py", standalone=True),
    python_fmu_target("standalone/Guidance.fmu", ROOT / "fmus" / "guidance" / "guidance_fmu.py", standalone=True),
    ssp_target("standalone/BoostAscent.ssp", ROOT / "ssp" / "BoostAscent.ssd",
               {"Guidance.fmu": "standalone/Guidance.fmu", "Vehicle.fmu": "standalone/Vehicle.fmu"}),
]
#: the system ``boostsim run`` flies when no SSP is given
DEFAULT_SYSTEM = "BoostAscent.ssp"


def _ordered(targets: Sequence[Target], wanted: Optional[Iterable[str]]) -> list[Target]:
    by_name = {t.name: t for t in targets}
    order: list[Target] = []
    seen: set[str] = set()

    def visit(name: str, chain: tuple[str, ...]) -> None:
        if name in seen:
            return
        if name in chain:
            raise ValueError(f"build targets form a cycle: {' -> '.join(chain + (name,))}")
        if name not in by_name:
            raise ValueError(f"unknown build target '{name}' (known: {', '.join(by_name)})")
        for dep in by_name[name].needs:
            visit(dep, chain + (name,))
        seen.add(name)
        order.append(by_name[name])

    for name in (wanted if wanted is not None else by_name):
        visit(name, ())
    return order


def _load_state(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def build(out_dir: PathLike = "build", targets: Optional[Iterable[str]] = None, force: bool = False,
          registry: Optional[Sequence[Target]] = None,
          report: Optional[Callable[[Outcome], None]] = None) -> list[Outcome]:
    """Build ``targets`` (default: all of ``registry``, default :data:`TARGETS`) into ``out_dir``."""
    import time

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    state_path = out_dir / STATE_FILE
    state = _load_state(state_path)
    outcomes: list[Outcome] = []
    outputs: dict[str, Path] = {}
    salts = state.get(SALTS_KEY)
    if not isinstance(salts, dict):
        salts = state[SALTS_KEY] = {}

    def save_state() -> None:
        tmp = state_path.with_name(state_path.name + ".tmp")
        tmp.write_text(json.dumps(state, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, state_path)

    for target in _ordered(list(registry if registry is not None else TARGETS), targets):
        deps = {d: outputs[d] for d in target.needs}
        salt, recorded = _salt_value(target.salt, salts)
        if recorded:
            try:
                save_state()
            except OSError:
                pass  # a read-only build folder: the salt is computed again next time
        h = hashlib.sha256(salt.encode())
        for f in target.inputs():
            f = Path(f)
            real = f.resolve()  # (once: ~40 us a file, a few hundred files per check)
            h.update(str(real.relative_to(ROOT) if real.is_relative_to(ROOT) else f).encode())
            h.update(_file_hash(f).encode() if f.is_file() else b"<missing>")
        for d in sorted(deps):
            h.update(d.encode() + _file_hash(deps[d]).encode())
        key = h.hexdigest()
        path = out_dir / target.name
        rec = state.get(target.name, {})
        if (not force and path.is_file() and rec.get("inputs") == key
                and rec.get("output") == _file_hash(path)):
            outcome = Outcome(target.name, path, False)
        else:
            t0 = time.perf_counter()
            path = Path(target.make(out_dir, deps))
            outcome = Outcome(target.name, path, True, time.perf_counter() - t0)
            state[target.name] = {"inputs": key, "output": _file_hash(path)}
            save_state()
        outputs[target.name] = outcome.path
        outcomes.append(outcome)
        if report is not None:
            report(outcome)
    return outcomes
