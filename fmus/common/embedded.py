"""Runtime support for the project's Python FMUs when they run inside an FMI host.

This module is imported by the generated entry module (``resources/boostsim_entry_<Model>.py``,
see :mod:`boostsim.build`) *before* the model adapter and before numpy. It must therefore only
use the standard library, and ``fmus/__init__.py`` / ``fmus/common/__init__.py`` must stay free
of numpy imports.

It does two things:

* :func:`bootstrap` reads ``resources/boostsim_runtime.txt`` (written at build time), checks the
  interpreter version, appends the recorded site-packages directories to ``sys.path`` and imports
  the required packages, raising an :class:`ImportError` with a message naming what is missing.
* :func:`status_channel` returns the ``boostsim_report_status`` function of the FMU's FMI shim
  library (``binaries/linux64/<model>.so``) so that :class:`fmus.common.adapter.FmuAdapter` can
  turn a Python exception into an ``fmi2Error`` return value instead of pythonfmu's ``fmi2Fatal``.
  Outside such an FMU (plain Python, unit tests, build time) it returns ``None``.
"""
from __future__ import annotations

import ctypes
import importlib
import os
import sys
from typing import Callable, Optional

RUNTIME_FILE = "boostsim_runtime.txt"

_bootstrapped: set[str] = set()
_channels: dict[str, Optional[Callable[[int], None]]] = {}


_retained: list[object] = []


def retain(namespace: object) -> None:
    """Hold one more reference to the entry module's globals.

    pythonfmu 0.7.0's ``findClass`` (PySlaveInstance.cpp) executes the slave module's source in
    the module dict and then releases (``Py_DECREF``) that *borrowed* dict once per ``fmi2Instantiate``; the
    generated entry module calls this on every execution, which balances the extra release
    (without it the second instantiation in one process crashes).
    """
    _retained.append(namespace)


def read_runtime(resources: str) -> dict[str, list[str]]:
    """Parse ``key=value`` lines of the runtime file; repeated keys accumulate in order."""
    config: dict[str, list[str]] = {}
    with open(os.path.join(resources, RUNTIME_FILE), encoding="utf-8") as handle:
        for line in handle:
            line = line.strip()
            if not line or line.startswith("#") or "=" not in line:
                continue
            key, value = line.split("=", 1)
            config.setdefault(key.strip(), []).append(value.strip())
    return config


def bootstrap(resources: str) -> None:
    """Make the FMU's Python dependencies importable; idempotent per resources directory.

    Raises ImportError with a self-explanatory message if the interpreter version differs from
    the one the FMU was built with or a required package cannot be imported.
    """
    resources = os.path.abspath(resources)
    if resources in _bootstrapped:
        return
    try:
        config = read_runtime(resources)
    except OSError:  # not built by boostsim.build: nothing to do
        _bootstrapped.add(resources)
        return
    wanted = config.get("python_version", [""])[0]
    have = f"{sys.version_info[0]}.{sys.version_info[1]}"
    if wanted and wanted != have:
        raise ImportError(
            f"this FMU was built for Python {wanted} but runs in Python {have} "
            f"({sys.executable or 'embedded interpreter'}); rebuild it or use a Python {wanted} host"
        )
    # Recorded dirs go before the interpreter's own site-packages (which may hold another numpy)
    # but after the FMU resources and the stdlib; no .pth processing: keep the FMU hermetic.
    sites = [i for i, p in enumerate(sys.path) if os.path.basename(p.rstrip("/")) in ("site-packages", "dist-packages")]
    position = sites[0] if sites else len(sys.path)
    for directory in config.get("site", []):
        if directory not in sys.path and os.path.isdir(directory):
            sys.path.insert(position, directory)
            position += 1
    for requirement in config.get("require", []):
        name, _, built_with = requirement.partition(" ")
        try:
            importlib.import_module(name)
        except Exception as exc:  # ImportError, or e.g. an undefined-symbol OSError
            raise ImportError(
                f"{name} not importable ({type(exc).__name__}: {exc}); this FMU needs Python {wanted} "
                f"with {name} (built with {name} {built_with or '?'}); searched sys.path={sys.path!r}"
            ) from exc
    _bootstrapped.add(resources)


def status_channel(resources: Optional[str]) -> Optional[Callable[[int], None]]:
    """The shim's ``boostsim_report_status(int)`` for the FMU unpacked at ``resources``, or None."""
    if not resources:
        return None
    resources = os.path.abspath(resources)
    if resources in _channels:
        return _channels[resources]
    channel = None
    try:
        config = read_runtime(resources)
        model = config["model_identifier"][0]
        library = os.path.join(os.path.dirname(resources), "binaries", "linux64", model + ".so")
        if sys.platform.startswith("linux") and os.path.isfile(library):
            # dlopen of an already loaded file returns the host's handle: same thread-local state
            function = ctypes.CDLL(library).boostsim_report_status
            function.argtypes = [ctypes.c_int]
            function.restype = None
            channel = function
    except (OSError, KeyError, AttributeError, IndexError):
        channel = None
    _channels[resources] = channel
    return channel
