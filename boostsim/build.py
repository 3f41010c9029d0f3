r"""Build chain for the project's Python FMUs (pythonfmu + post-processing).

The build chain lives in ``boostsim/``: this module (Python FMUs), :mod:`boostsim.build_c` (the C
guidance FMU), :mod:`boostsim.standalone` (the CPython a standalone FMU carries),
:mod:`boostsim.ssp_package` (the .ssp) and :mod:`boostsim.build_all` (what ``boostsim build``
makes); the FMI shim is the C file ``boostsim/fmi_shim.c``. Nothing under ``fmus/`` imports any of it.

Library API (the ``boostsim build`` CLI sits on top of it):

* :func:`build_python_fmu` -- build ``<ModelName>.fmu`` from a pythonfmu adapter script, embedding
  the ``fmus`` package under a private name, and post-process it (valid modelDescription, C-host
  loadable binary with the GUID check, deterministic archive); ``standalone=True`` adds a CPython.
* :func:`validate` -- fmpy's validation (schema, variable names, ModelStructure, units) as a list
  of problems; empty means valid.
* :func:`compile_shim`, :func:`private_package_name`, :func:`stable_guid` -- the pieces.

Isolation: each FMU runs the code it carries
--------------------------------------------
The ``fmus`` package and pythonfmu's Python package are embedded as
``resources/boostsim_<model>_<hash>/{fmus,pythonfmu}`` (hash: of the embedded files), with their
absolute imports (``from fmus.x import``, ``from pythonfmu import``) rewritten to that private name;
relative imports stay. ``resources/slavemodule.txt`` names the generated entry module
``resources/boostsim_<model>_<hash>_entry.py``. So an FMU never imports a ``fmus`` or pythonfmu of
the host (an editable install, another build), two different builds of one model in one process run
their own code, and an edited embedded file takes effect. Only the numeric libraries (numpy) come
from the host's Python.

Notes: why the FMU runs in a non-Python FMI host
------------------------------------------------
pythonfmu's ``libpythonfmu-export.so`` is linked against ``Python3::Module``, i.e. it has no
``DT_NEEDED`` entry for libpython: the ~45 ``Py*`` symbols stay undefined and are expected to be
provided by the host process (pythonfmu issues #202/#206; upstream's answer is
``LD_PRELOAD=libpython...``). A ``DT_NEEDED``/RPATH added with patchelf fixes the dlopen, but the
host's ``dlopen(RTLD_LOCAL)`` then puts libpython in a *local* scope, and numpy's C extensions
(which are not linked against libpython either) fail with the same undefined symbols.

The fix is a small C shim (``fmi_shim.c``, compiled per FMU with its GUID) that becomes
``binaries/linux64/<id>.so``; pythonfmu's library is shipped next to it as
``binaries/linux64/pythonfmu-export.so``. On ``fmi2Instantiate`` the shim

1. checks the GUID the host passes against its own (fmi2Error naming both, NULL returned);
2. on the first call, reuses the process's Python if ``Py_IsInitialized`` is globally visible
   (Python hosts), else finds one by the rules documented in ``fmi_shim.c`` and
   docs/third-party.md -- ``resources/boostsim_runtime.txt`` (optional, user-editable:
   ``libpython=``/``home=``, ``python=``), ``python3`` on PATH, the sonames 3.13 .. 3.10 -- never
   a path recorded at build time; ``dlopen``\ s it ``RTLD_NOW|RTLD_GLOBAL`` (so numpy's extensions
   resolve too), sets the program name to the interpreter it asked (so its prefix, venv and
   site-packages are used), initialises it with ``Py_InitializeEx(0)`` (no signal handlers) and
   releases the GIL -- pythonfmu then never calls ``Py_Finalize``;
3. ``dlopen``\ s ``pythonfmu-export.so`` (RTLD_LOCAL) next to itself and forwards every FMI call;
4. registers an ``atexit`` handler calling pythonfmu's ``finalizePythonInterpreter`` -- without
   it pythonfmu 0.7.0 writes into its already destroyed static ``shared_ptr<PyState>`` at process
   exit (heap corruption, ``free(): corrupted unsorted chunks`` in libgfortran, exit code 134).

pythonfmu-export.so uses only the limited API, so one build runs on CPython 3.10 .. 3.13 (tested:
tests/build_chain/test_python_versions.py). Another pythonfmu 0.7.0 defect worked around: ``findClass``
releases a *borrowed* reference to the slave module's dict on every ``fmi2Instantiate``; the
generated entry module re-retains it (:func:`fmus.common.embedded.retain`), otherwise the 2nd
instantiation in a process segfaults.

No LD_PRELOAD, PYTHONPATH, PYTHONHOME or LD_LIBRARY_PATH is needed. The entry module calls
:func:`fmus.common.embedded.bootstrap` (stdlib only), which imports numpy and otherwise raises
``ImportError("numpy not importable (...); this FMU needs CPython 3.10-3.13 with numpy (built and
tested with numpy 2.x); running Python ... found as: <rule>; searched sys.path=[...]")``.

Errors: how Python exceptions map to FMI status
-----------------------------------------------
In pythonfmu 0.7.0 (``src/pythonfmu/PySlaveInstance.cpp``, ``fmi2.cpp``) every Python call goes
through ``handle_py_exception``: an exception raised in the constructor, a setter/getter,
``setup_experiment``/``enter_``/``exit_initialization_mode``, ``do_step`` or ``terminate`` is
turned into ``pythonfmu::fatal_error("Fatal py exception encountered: [<where>] <repr(exc)>")``,
the instance's Python objects are released (``cleanPyObject``), and the FMI function logs that
text with ``fmi2Fatal`` and returns ``fmi2Fatal`` (``fmi2Instantiate`` returns NULL). The
instance is unusable afterwards (further calls touch released objects). ``do_step`` returning
False gives ``fmi2Discard``. Messages queued with ``Fmi2Slave.log`` are passed to the host logger
after each successful call -- but only when ``loggingOn``/``fmi2SetDebugLogging`` is true.

With this build chain: :class:`fmus.common.adapter.FmuAdapter` catches exceptions in setters,
getters and the FMI hooks, logs ``"<hook>: <Type>: <message>"`` (or the message of
``check_finite``, which names the variable) with status fmi2Error, and calls the shim's
``boostsim_report_status(fmi2Error)``; the shim returns ``max(inner status, reported)`` so the FMI
call returns ``fmi2Error`` and the instance stays valid for ``fmi2FreeInstance``. The shim always
enables pythonfmu's logging and itself forwards messages with status >= fmi2Warning regardless of
``loggingOn`` (fmi2OK messages only when logging is on). Constructor/import failures still make
``fmi2Instantiate`` return NULL; their message is logged as fmi2Error. If an ``fmi2Fatal`` still
happens (an exception outside FmuAdapter), the shim marks the instance dead, returns fmi2Error for
later calls and skips pythonfmu's (crashing) cleanup in ``fmi2FreeInstance``.

Determinism
-----------
The archive is written with sorted entries and fixed timestamps; the GUID is a hash of the
modelDescription content (excluding guid and date), so equal sources give equal GUIDs; the date is
``SOURCE_DATE_EPOCH`` if set (or the ``timestamp`` argument), else the build time. With either set
two builds are byte-identical.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import importlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Iterable, Optional, Sequence, Union
from xml.etree import ElementTree as ET

__all__ = [
    "BuildError",
    "build_python_fmu",
    "validate",
    "compile_shim",
    "private_package_name",
    "stable_guid",
    "fmi_headers_dir",
    "write_zip",
    "DEFAULT_REQUIRES",
    "SHIM_SOURCE_FILE",
]

PathLike = Union[str, os.PathLike]

#: Packages the FMU imports at start-up from the host's Python (missing ones are reported by name).
#: scipy is not among them: only non-default guidance settings need it (imported then).
DEFAULT_REQUIRES: tuple[str, ...] = ("numpy",)
#: The FMI shim's C source (compiled per FMU: its GUID is compiled in).
SHIM_SOURCE_FILE = Path(__file__).resolve().with_name("fmi_shim.c")
#: Name of pythonfmu's library inside ``binaries/linux64``.
INNER_LIBRARY = "pythonfmu-export.so"
RUNTIME_FILE = "boostsim_runtime.txt"
#: Folders/files of the ``fmus`` package that are not embedded.
EXCLUDED_DIRS = frozenset({"__pycache__", "guidance_c"})
EXCLUDED_SUFFIXES = (".pyc", ".pyo")
#: Top-level packages the embedded code imports by absolute name; renamed to the private package.
EMBEDDED_PACKAGES = ("fmus", "pythonfmu")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class BuildError(RuntimeError):
    """The FMU could not be built or does not pass validation."""


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------
def validate(path: PathLike) -> list[str]:
    """Problems found by ``fmpy.validation.validate_fmu`` (schema, names, structure, units)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


# ---------------------------------------------------------------------------------------------
# the runtime file (optional, user-editable; read by the shim in hosts without Python)
# ---------------------------------------------------------------------------------------------
RUNTIME_TEMPLATE = """\
# How this FMU finds a Python when its host process has none (C/C++ hosts); read by the boostsim
# shim (binaries/linux64/<model>.so) on the first fmi2Instantiate. Python hosts use their own
# interpreter and ignore this file. Rules, first match wins (docs/third-party.md):
#   libpython=FILE  a CPython 3.10+ shared library (relative paths: relative to this folder), with
#                   home=DIR its prefix (the folder holding lib/python3.X) when it is not installed
#   python=PROGRAM  an interpreter with numpy: its libpython, prefix, venv and site-packages are used
#   then python3 on PATH, then libpython3.13.so.1.0 ... libpython3.10.so.1.0 (dynamic loader search).
# Lines starting with # are comments; uncomment and edit, e.g.
#python=/usr/bin/python3
#libpython=/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0
"""


_shim_cache: dict[str, bytes] = {}


def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers shipped with fmpy (``fmpy/c-code``)."""
    import fmpy

    return Path(os.path.dirname(fmpy.__file__)) / "c-code"


def compile_shim(dest: PathLike, guid: str, cc: Optional[str] = None) -> Path:
    """Compile :data:`SHIM_SOURCE_FILE` for an FMU with ``guid`` into ``dest``; cached per process."""
    dest = Path(dest)
    compiler = cc or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not compiler:
        raise BuildError("a C compiler (cc) is needed to build the FMI shim; set CC or install gcc")
    if not all(c.isalnum() or c in "{}-" for c in guid):
        raise BuildError(f"GUID {guid!r} has characters that cannot be compiled into the shim")
    source = SHIM_SOURCE_FILE.read_text()
    key = hashlib.sha256((compiler + guid + source).encode()).hexdigest()
    if key not in _shim_cache:
        with tempfile.TemporaryDirectory(prefix="boostsim_shim_") as tmp:
            cmd = [compiler, "-shared", "-fPIC", "-O2", "-s", "-fvisibility=hidden", "-Wall",
                   f"-DBOOSTSIM_GUID=\"{guid}\"", f"-I{fmi_headers_dir()}", "-o", "shim.so", str(SHIM_SOURCE_FILE),
                   "-ldl", "-lpthread"]
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
            if proc.returncode != 0:
                raise BuildError(f"compiling the FMI shim failed ({' '.join(cmd)}):\n{proc.stderr}")
            _shim_cache[key] = (Path(tmp) / "shim.so").read_bytes()
    dest.write_bytes(_shim_cache[key])
    return dest


# ---------------------------------------------------------------------------------------------
# modelDescription post-processing
# ---------------------------------------------------------------------------------------------
def stable_guid(model_description: ET.Element) -> str:
    """A GUID that is a hash of the modelDescription content, ignoring guid and date."""
    root = ET.fromstring(ET.tostring(model_description))
    root.set("guid", "")
    root.attrib.pop("generationDateAndTime", None)
    for element in root.iter():  # formatting does not matter
        if element.text is not None and not element.text.strip():
            element.text = None
        if element.tail is not None and not element.tail.strip():
            element.tail = None
    digest = hashlib.sha256(ET.tostring(root, encoding="utf-8")).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def _build_date(timestamp: Optional[_dt.datetime]) -> str:
    if timestamp is None and os.environ.get("SOURCE_DATE_EPOCH"):
        timestamp = _dt.datetime.fromtimestamp(int(os.environ["SOURCE_DATE_EPOCH"]), _dt.timezone.utc)
    if timestamp is None:
        timestamp = _dt.datetime.now(_dt.timezone.utc)
    if timestamp.tzinfo is None:
        timestamp = timestamp.replace(tzinfo=_dt.timezone.utc)
    return timestamp.astimezone(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _postprocess_model_description(data: bytes, timestamp: Optional[_dt.datetime],
                                   standalone: bool = False) -> tuple[bytes, str, str]:
    root = ET.fromstring(data)
    cs = root.find("CoSimulation")
    if cs is None:
        raise BuildError("modelDescription.xml has no CoSimulation element")
    # a standalone FMU carries its Python: no execution tool (installed interpreter) is needed
    cs.set("needsExecutionTool", "false" if standalone else "true")
    identifier = cs.get("modelIdentifier") or ""
    root.set("generationTool", f"{root.get('generationTool', 'PythonFMU')} + boostsim.build")
    root.set("generationDateAndTime", _build_date(timestamp))
    guid = stable_guid(root)
    root.set("guid", guid)
    ET.indent(root, space="  ")
    out = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    return out, identifier, guid


# ---------------------------------------------------------------------------------------------
# the embedded, privately named package
# ---------------------------------------------------------------------------------------------
_IMPORT = re.compile(r"^(?P<indent>[ \t]*)(?P<kw>from|import)[ \t]+(?P<pkg>" + "|".join(EMBEDDED_PACKAGES)
                     + r")(?P<rest>[. \t].*)?$", re.MULTILINE)


def _rename_imports(source: str, private: str, where: str) -> str:
    """``from fmus.x import y`` -> ``from <private>.fmus.x import y`` (same for pythonfmu)."""

    def repl(m: re.Match) -> str:
        rest = m.group("rest") or ""
        if m.group("kw") == "import" and " as " not in rest:
            raise BuildError(f"{where}: 'import {m.group('pkg')}{rest.strip()}' binds a top-level name; use "
                             f"'from {m.group('pkg')}... import ...' (the package is renamed inside the FMU)")
        return f"{m.group('indent')}{m.group('kw')} {private}.{m.group('pkg')}{rest}"

    return _IMPORT.sub(repl, source)


def _tree_files(root: Path) -> dict[str, bytes]:
    """Files under ``root`` (relative POSIX names), without caches, hidden files, bytecode, C sources."""
    files: dict[str, bytes] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if d not in EXCLUDED_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if name.endswith(EXCLUDED_SUFFIXES) or name.startswith("."):
                continue
            path = Path(dirpath) / name
            files[path.relative_to(root).as_posix()] = path.read_bytes()
    return files


def private_package_name(identifier: str, files: dict[str, bytes]) -> str:
    """``boostsim_<identifier>_<hash of the embedded files>``: two different builds of one model get
    different module names in one process; equal builds share theirs."""
    digest = hashlib.sha256()
    for name in sorted(files):
        digest.update(name.encode() + b"\0" + hashlib.sha256(files[name]).digest())
    safe = re.sub(r"\W", "_", identifier)
    return f"boostsim_{safe}_{digest.hexdigest()[:12]}"


def _embedded_files(identifier: str, script: Path, package_root: Path,
                    pythonfmu_files: dict[str, bytes]) -> tuple[str, str, dict[str, bytes]]:
    """(private package name, dotted module of the adapter in it, ``resources/...`` entries)."""
    sources: dict[str, bytes] = {f"{package_root.name}/{n}": b for n, b in _tree_files(package_root).items()}
    sources.update({f"pythonfmu/{n}": b for n, b in pythonfmu_files.items()})
    try:
        inside = script.relative_to(package_root)
        module = ".".join((package_root.name, *inside.with_suffix("").parts))
    except ValueError:  # an adapter outside the package (e.g. a test fixture): shipped next to it
        module = script.stem
        sources[f"{script.stem}.py"] = script.read_bytes()
    private = private_package_name(identifier, sources)
    files: dict[str, bytes] = {}
    for name, data in sources.items():
        if name.endswith(".py"):
            data = _rename_imports(data.decode("utf-8"), private, name).encode("utf-8")
        files[f"resources/{private}/{name}"] = data
    files[f"resources/{private}/__init__.py"] = (
        f'"""The code of {identifier}.fmu under a private name (generated by boostsim.build)."""\n').encode()
    return private, f"{private}.{module}", files


def _entry_module(private: str, model_module: str, model_class: str, identifier: str,
                  requires: Sequence[str], versions: dict[str, str]) -> str:
    return (
        '"""Generated by boostsim.build: check the numeric libraries, then load the adapter."""\n'
        "import os as _os\n"
        f"from {private}.fmus.common import embedded as _embedded\n"
        "_embedded.retain(globals())  # pythonfmu's findClass DECREFs this (borrowed) dict per instance\n"
        f"_embedded.bootstrap(_os.path.dirname(_os.path.abspath(__file__)), {identifier!r}, {tuple(requires)!r}, "
        f"{versions!r})\n"
        f"from {model_module} import {model_class}\n"
    )


def write_zip(path: Path, files: dict[str, bytes]) -> None:
    """Deterministic archive (sorted entries, fixed dates and modes), written atomically."""
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            info.create_system = 3
            zf.writestr(info, files[name])
    os.replace(tmp, path)


def build_python_fmu(
    script: PathLike,
    out_dir: PathLike,
    *,
    requires: Sequence[str] = DEFAULT_REQUIRES,
    package_root: Optional[PathLike] = None,
    project_files: Iterable[PathLike] = (),
    timestamp: Optional[_dt.datetime] = None,
    cc: Optional[str] = None,
    strict: bool = True,
    standalone: bool = False,
) -> Path:
    """Build ``out_dir/<ModelName>.fmu`` from a pythonfmu adapter script.

    Args:
        script: Python file defining one ``FmuAdapter``/``Fmi2Slave`` subclass (e.g.
            ``fmus/vehicle/vehicle_fmu.py``).
        out_dir: destination folder (created).
        requires: packages the FMU imports from the host's Python at start-up (checked by name
            when the FMU starts; their build-time versions appear in the error message).
        package_root: package embedded under the FMU's private name (default: the ``fmus``
            package), without ``__pycache__``, ``guidance_c``, hidden files and ``*.pyc``.
        project_files: further files/folders passed to pythonfmu (copied into ``resources/``).
        timestamp: ``generationDateAndTime`` (default ``SOURCE_DATE_EPOCH`` or now).
        cc: C compiler for the shim (default ``$CC`` or ``cc``).
        strict: raise :class:`BuildError` if :func:`validate` reports problems.
        standalone: bundle this interpreter's runtime and numpy (:mod:`boostsim.standalone`), so
            that the FMU runs in C hosts on machines without Python (``needsExecutionTool="false"``).

    Returns:
        Path of the written FMU.
    """
    from pythonfmu import FmuBuilder

    script = Path(script).resolve()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if package_root is None:
        import fmus

        package_root = Path(fmus.__file__).resolve().parent
    package_root = Path(package_root).resolve()
    versions: dict[str, str] = {}
    for name in requires:
        try:
            versions[name] = str(getattr(importlib.import_module(name), "__version__", ""))
        except ImportError as exc:
            raise BuildError(f"required package {name!r} is not importable at build time: {exc}") from exc

    with tempfile.TemporaryDirectory(prefix="boostsim_build_") as tmp:
        raw = Path(
            FmuBuilder.build_FMU(script, dest=Path(tmp) / "raw", project_files=[Path(p) for p in project_files])
        )
        with zipfile.ZipFile(raw) as zf:
            raw_files = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
        md, identifier, guid = _postprocess_model_description(raw_files.pop("modelDescription.xml"), timestamp,
                                                              standalone)
        from pythonfmu.builder import get_model_class

        model_class = get_model_class(script).__name__  # modelName may differ from the class name
        inner = raw_files.get(f"binaries/linux64/{identifier}.so")
        if inner is None:
            raise BuildError("pythonfmu produced no binaries/linux64/ library (unsupported platform?)")
        pythonfmu_files = {n[len("resources/pythonfmu/"):]: b for n, b in raw_files.items()
                           if n.startswith("resources/pythonfmu/") and n.endswith(".py")}
        # pythonfmu's own copies (script, pythonfmu/, the package) are replaced by the private package
        files: dict[str, bytes] = {
            n: b
            for n, b in raw_files.items()
            if not n.startswith(("binaries/", "resources/pythonfmu/", f"resources/{package_root.name}/"))
            and n != f"resources/{script.name}" and "/__pycache__/" not in n and not n.endswith(EXCLUDED_SUFFIXES)
        }
        private, module, embedded_files = _embedded_files(identifier, script, package_root, pythonfmu_files)
        files.update(embedded_files)
        entry = f"{private}_entry"
        files["resources/slavemodule.txt"] = entry.encode()
        files[f"resources/{entry}.py"] = _entry_module(private, module, model_class, identifier, requires,
                                                       versions).encode()
        files[f"resources/{RUNTIME_FILE}"] = RUNTIME_TEMPLATE.encode()
        if standalone:
            from .standalone import runtime_file_text, runtime_files

            bundled = runtime_files()
            files.update(bundled)
            files[f"resources/{RUNTIME_FILE}"] = runtime_file_text(bundled).encode()
        files["modelDescription.xml"] = md
        files[f"binaries/linux64/{INNER_LIBRARY}"] = inner
        files[f"binaries/linux64/{identifier}.so"] = compile_shim(Path(tmp) / "shim.so", guid, cc).read_bytes()
        target = out_dir / f"{identifier}.fmu"
        write_zip(target, files)

    if strict:
        problems = validate(target)
        if problems:
            raise BuildError(f"{target} does not validate:\n  " + "\n  ".join(problems))
    return target
