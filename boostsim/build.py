"""Build chain for the project's Python FMUs (pythonfmu + post-processing).

Library API (the ``boostsim build`` CLI sits on top of it):

* :func:`build_python_fmu` -- build ``<ModelName>.fmu`` from a pythonfmu adapter script, embedding
  the ``fmus`` package, and post-process it (valid modelDescription, C-host loadable binary,
  deterministic archive).
* :func:`validate` -- fmpy's validation (schema, variable names, ModelStructure, units) as a list
  of problems; empty means valid.
* :func:`compile_shim`, :func:`runtime_info`, :func:`stable_guid` -- the pieces, for reuse/tests.

Notes: why the FMU runs in a non-Python FMI host
------------------------------------------------
pythonfmu's ``libpythonfmu-export.so`` is linked against ``Python3::Module``, i.e. it has no
``DT_NEEDED`` entry for libpython: the ~45 ``Py*`` symbols stay undefined and are expected to be
provided by the host process. A Python host (fmpy) has them; a C host gets
``undefined symbol: _Py_NoneStruct`` at dlopen (pythonfmu issues #202/#206; upstream's answer is
``LD_PRELOAD=libpython...``). Adding ``DT_NEEDED``/RPATH with patchelf fixes the dlopen, but the
host's ``dlopen(RTLD_LOCAL)`` then puts libpython in a *local* scope, and numpy's C extensions
(which are not linked against libpython either) fail with the same undefined symbols.

The fix used here is a small C shim compiled at build time (source: ``SHIM_SOURCE``) that becomes
``binaries/linux64/<id>.so``; pythonfmu's library is shipped next to it as
``binaries/linux64/pythonfmu-export.so``. On the first ``fmi2Instantiate`` the shim

1. reuses the process's Python if ``Py_IsInitialized`` is globally visible (Python hosts), else
   ``dlopen``\\ s the libpython recorded in ``resources/boostsim_runtime.txt`` with
   ``RTLD_NOW|RTLD_GLOBAL`` (so numpy's extensions resolve too) and, if the interpreter is not
   initialised yet, sets its program name to the building base interpreter so that the right
   standard library is found (a C host has no ``python`` executable; Python would otherwise guess
   from ``PATH`` and could pick e.g. Debian's /usr/bin/python3.11), initialises it with
   ``Py_InitializeEx(0)`` (no signal handlers) and releases the GIL -- pythonfmu then never
   calls ``Py_Finalize``;
2. ``dlopen``\\ s ``pythonfmu-export.so`` (RTLD_LOCAL) next to itself and forwards every FMI call;
3. registers an ``atexit`` handler calling pythonfmu's ``finalizePythonInterpreter`` -- without
   it pythonfmu 0.7.0 writes into its already destroyed static ``shared_ptr<PyState>`` at process
   exit (heap corruption, ``free(): corrupted unsorted chunks`` in libgfortran, exit code 134).

Another pythonfmu 0.7.0 defect worked around: ``findClass`` releases a *borrowed* reference to
the slave module's dict on every ``fmi2Instantiate``; the generated entry module re-retains it
(:func:`fmus.common.embedded.retain`), otherwise the 2nd instantiation in a process segfaults.

No LD_PRELOAD, PYTHONPATH, PYTHONHOME or LD_LIBRARY_PATH is needed.

Python side: ``resources/slavemodule.txt`` names a generated entry module
``boostsim_entry_<id>.py`` that first calls :func:`fmus.common.embedded.bootstrap` (stdlib only),
which checks the Python version, appends the recorded site-packages directories to ``sys.path``
(no ``.pth`` processing) and imports the required packages (default numpy, scipy), raising
``ImportError("numpy not importable (...); this FMU needs Python 3.11 with numpy (built with numpy
2.4.6); searched sys.path=[...]")`` otherwise; only then does it import the adapter class.
The embedded ``fmus`` package in ``resources/fmus`` comes first on ``sys.path``.

What a third-party host needs
-----------------------------
* Linux x86-64 and the CPython *shared library* of the building interpreter (same major.minor,
  path recorded in ``boostsim_runtime.txt``; by default
  ``<sysconfig LIBDIR>/libpython3.X.so.1.0``, then the soname via the normal library search);
* the packages listed as ``require=`` (numpy, scipy) in the recorded ``site=`` directories (the
  building venv's site-packages) or in the base interpreter's own site-packages;
* the stdlib of the recorded ``program=`` interpreter prefix.
So the FMU is portable only to machines with the same Python installation/venv paths: it is a
"tool-coupled" FMU (``needsExecutionTool`` is true). A Python host already running another
Python version is refused with a clear message.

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
import io
import os
import shutil
import site
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Optional, Sequence, Union
from xml.etree import ElementTree as ET

__all__ = [
    "BuildError",
    "RuntimeInfo",
    "build_python_fmu",
    "validate",
    "compile_shim",
    "runtime_info",
    "stable_guid",
    "fmi_headers_dir",
    "write_zip",
    "DEFAULT_REQUIRES",
]

PathLike = Union[str, os.PathLike]

#: Packages the FMU imports at start-up (missing ones are reported by name).
DEFAULT_REQUIRES: tuple[str, ...] = ("numpy", "scipy")
#: Name of pythonfmu's library inside ``binaries/linux64``.
INNER_LIBRARY = "pythonfmu-export.so"
RUNTIME_FILE = "boostsim_runtime.txt"
#: Folders/files of the ``fmus`` package that are not embedded.
EXCLUDED_DIRS = frozenset({"__pycache__", "guidance_c"})
EXCLUDED_SUFFIXES = (".pyc", ".pyo")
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
# runtime requirements
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RuntimeInfo:
    """What the FMU needs at run time, recorded in ``resources/boostsim_runtime.txt``."""

    python_version: str
    libpython: tuple[str, ...]
    program: str
    site: tuple[str, ...]
    requires: tuple[tuple[str, str], ...] = field(default=())  # (module, version at build)

    def to_text(self, model_identifier: str) -> str:
        lines = [
            "# boostsim FMU runtime requirements, written by boostsim.build (key=value; repeatable)",
            f"model_identifier={model_identifier}",
            f"python_version={self.python_version}",
            f"program={self.program}",
        ]
        lines += [f"libpython={p}" for p in self.libpython]
        lines += [f"site={p}" for p in self.site]
        lines += [f"require={name} {version}".rstrip() for name, version in self.requires]
        return "\n".join(lines) + "\n"


def runtime_info(requires: Sequence[str] = DEFAULT_REQUIRES) -> RuntimeInfo:
    """Describe the building interpreter: libpython, base executable, site dirs of ``requires``."""
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    candidates: list[str] = []
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
            if name and libdir and (Path(libdir) / name).exists():
                candidates.append(str(Path(libdir) / name))
        soname = sysconfig.get_config_var("INSTSONAME")
        if soname:
            candidates.append(soname)  # fall back to the dynamic loader's search path
    candidates = list(dict.fromkeys(candidates))
    site_dirs: list[str] = []
    found: list[tuple[str, str]] = []
    for name in requires:
        try:
            module = importlib.import_module(name)
        except ImportError as exc:
            raise BuildError(f"required package {name!r} is not importable at build time: {exc}") from exc
        origin = Path(module.__file__).resolve().parent  # .../site-packages/numpy
        site_dirs.append(str(origin.parent))
        found.append((name, str(getattr(module, "__version__", ""))))
    site_dirs += [p for p in site.getsitepackages() if Path(p).is_dir()]
    program = getattr(sys, "_base_executable", None) or sys.executable
    return RuntimeInfo(
        python_version=f"{sys.version_info[0]}.{sys.version_info[1]}",
        libpython=tuple(candidates),
        program=str(program),
        site=tuple(dict.fromkeys(site_dirs)),
        requires=tuple(found),
    )


# ---------------------------------------------------------------------------------------------
# the C shim
# ---------------------------------------------------------------------------------------------
SHIM_SOURCE = r"""
/* boostsim FMI 2.0 co-simulation shim around pythonfmu's libpythonfmu-export.so.
 * Generated by boostsim.build; see its module docstring. */
#define _GNU_SOURCE
#include <ctype.h>
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <wchar.h>
#include "fmi2Functions.h"

#define RUNTIME_FILE "boostsim_runtime.txt"
#define INNER_LIBRARY "pythonfmu-export.so"
#define EXPORT __attribute__((visibility("default")))

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;
    fmi2CallbackFunctions mine;
    char name[256];
    int logging_on;
    int instantiating;
    int dead;
} Shim;

static __thread int pending_status = fmi2OK;

/* Called from Python (fmus.common.embedded) to raise the status of the current FMI call. */
EXPORT void boostsim_report_status(int status)
{
    if (status > pending_status) pending_status = status;
}

#define INNER_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define DECLARE_POINTER(f) static f##TYPE* p_##f = NULL;
INNER_FUNCTIONS(DECLARE_POINTER)

static pthread_mutex_t init_lock = PTHREAD_MUTEX_INITIALIZER;
static int initialised = 0;
static void (*finalize_inner)(void) = NULL;

/* pythonfmu 0.7.0 frees its static std::shared_ptr<PyState> in the exit handlers and then its
 * __attribute__((destructor)) assigns to the destroyed shared_ptr: a use-after-free write that
 * corrupts the heap (seen as "free(): corrupted unsorted chunks" in libgfortran at exit).
 * Registered after pythonfmu's static initialisers, this handler runs first (LIFO) and resets
 * the pointer through pythonfmu's own finalizePythonInterpreter(), so both later steps are no-ops. */
static void at_exit_finalize(void)
{
    if (finalize_inner) finalize_inner();
}

static const char* category_of(fmi2Status status)
{
    switch (status) {
        case fmi2OK: return "logAll";
        case fmi2Warning: return "logStatusWarning";
        case fmi2Discard: return "logStatusDiscard";
        case fmi2Error: return "logStatusError";
        case fmi2Fatal: return "logStatusFatal";
        default: return "logAll";
    }
}

static void host_log(Shim* s, fmi2Status status, const char* category, const char* message)
{
    if (s == NULL || s->host.logger == NULL) return;
    if (status == fmi2OK && !s->logging_on) return;
    /* The message is the format string: escape '%' so that formatting hosts print it verbatim
     * and hosts that do not format (e.g. a ctypes callback) still get the plain text. */
    {
        const char* m = message ? message : "";
        size_t i, j = 0, n = strlen(m);
        char* escaped = (char*)malloc(2 * n + 1);
        if (escaped == NULL) return;
        for (i = 0; i < n; i++) {
            if (m[i] == '%') escaped[j++] = '%';
            escaped[j++] = m[i];
        }
        escaped[j] = 0;
        s->host.logger(s->host.componentEnvironment, s->name, status,
                       category ? category : category_of(status), escaped);
        free(escaped);
    }
}

/* Logger handed to pythonfmu: filters by our own loggingOn, never re-interprets '%'. */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Shim* s = (Shim*)env;
    (void)instanceName;
    if (s->instantiating && status == fmi2Fatal) status = fmi2Error;
    host_log(s, status, category, message);
}

static int uri_to_path(const char* uri, char* out, size_t n)
{
    const char* p = uri;
    size_t j = 0;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    for (; *p && j + 1 < n; p++) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[j++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[j++] = *p;
        }
    }
    out[j] = 0;
    while (j > 1 && out[j - 1] == '/') out[--j] = 0;
    return j > 0;
}

/* Load libpython globally (unless the process already has one) and then pythonfmu's library. */
static int initialise(const char* resources, char* err, size_t n)
{
    typedef int (*IsInitialized_t)(void);
    typedef wchar_t* (*DecodeLocale_t)(const char*, size_t*);
    typedef void (*SetProgramName_t)(const wchar_t*);
    typedef void (*InitializeEx_t)(int);
    typedef void* (*SaveThread_t)(void);
    char line[PATH_MAX + 64], file[PATH_MAX + 64], tried[2048] = "", program[PATH_MAX] = "";
    char version[32] = "?";
    IsInitialized_t is_initialized = (IsInitialized_t)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void* python = NULL;
    Dl_info info;
    FILE* f;

    snprintf(file, sizeof file, "%s/%s", resources, RUNTIME_FILE);
    f = fopen(file, "r");
    if (f == NULL) {
        snprintf(err, n, "boostsim shim: cannot read %s", file);
        return 0;
    }
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = 0;
        if (strncmp(line, "python_version=", 15) == 0) snprintf(version, sizeof version, "%s", line + 15);
        if (strncmp(line, "program=", 8) == 0) snprintf(program, sizeof program, "%s", line + 8);
        if (is_initialized == NULL && python == NULL && strncmp(line, "libpython=", 10) == 0) {
            python = dlopen(line + 10, RTLD_NOW | RTLD_GLOBAL);
            if (python == NULL) {
                size_t used = strlen(tried);
                snprintf(tried + used, sizeof tried - used, " [%s: %s]", line + 10, dlerror());
            }
        }
    }
    fclose(f);
    if (is_initialized == NULL) {
        if (python == NULL) {
            snprintf(err, n, "boostsim shim: cannot load the Python %s shared library this FMU needs "
                     "(listed as libpython= in %s); tried:%s", version, file, tried);
            return 0;
        }
        is_initialized = (IsInitialized_t)dlsym(python, "Py_IsInitialized");
        if (is_initialized != NULL && !is_initialized() && program[0]) {
            DecodeLocale_t decode = (DecodeLocale_t)dlsym(python, "Py_DecodeLocale");
            SetProgramName_t set_program = (SetProgramName_t)dlsym(python, "Py_SetProgramName");
            InitializeEx_t initialize = (InitializeEx_t)dlsym(python, "Py_InitializeEx");
            SaveThread_t save_thread = (SaveThread_t)dlsym(python, "PyEval_SaveThread");
            if (decode && set_program) {
                wchar_t* wide = decode(program, NULL); /* kept alive: Python keeps the pointer */
                if (wide) set_program(wide);
            }
            /* Initialise here (no signal handlers) and release the GIL, so pythonfmu finds an
             * initialised interpreter and never calls Py_Finalize at exit (finalising numpy's
             * runtime corrupts the heap seen by libgfortran's exit handlers). */
            if (initialize && save_thread) {
                initialize(0);
                (void)save_thread();
            }
        }
    }
    if (!dladdr((void*)&boostsim_report_status, &info) || info.dli_fname == NULL) {
        snprintf(err, n, "boostsim shim: cannot locate its own library file");
        return 0;
    }
    snprintf(file, sizeof file, "%s", info.dli_fname);
    {
        char* slash = strrchr(file, '/');
        size_t dir = slash ? (size_t)(slash - file) : 0;
        snprintf(file + dir, sizeof file - dir, "%s%s", slash ? "/" : "", INNER_LIBRARY);
    }
    {
        void* inner = dlopen(file, RTLD_NOW | RTLD_LOCAL);
        if (inner == NULL) {
            snprintf(err, n, "boostsim shim: cannot load %s: %s", file, dlerror());
            return 0;
        }
#define RESOLVE(fn) p_##fn = (fn##TYPE*)dlsym(inner, #fn); \
        if (p_##fn == NULL) { snprintf(err, n, "boostsim shim: %s lacks %s", file, #fn); return 0; }
        INNER_FUNCTIONS(RESOLVE)
#undef RESOLVE
        finalize_inner = (void (*)(void))dlsym(inner, "finalizePythonInterpreter");
        if (finalize_inner) atexit(at_exit_finalize);
    }
    return 1;
}

/* Forward a call; the result is the worse of pythonfmu's status and what Python reported. */
#define SHIM(c) ((Shim*)(c))
#define FORWARD(c, call)                                                                    \
    do {                                                                                    \
        Shim* s_ = SHIM(c);                                                                 \
        fmi2Status st_;                                                                     \
        int reported_;                                                                      \
        if (s_ == NULL) return fmi2Error;                                                   \
        if (s_->dead) {                                                                     \
            host_log(s_, fmi2Error, NULL, "instance unusable after an earlier fatal error"); \
            return fmi2Error;                                                               \
        }                                                                                   \
        pending_status = fmi2OK;                                                            \
        st_ = (call);                                                                       \
        reported_ = pending_status;                                                         \
        pending_status = fmi2OK;                                                            \
        if (reported_ > (int)st_) st_ = (fmi2Status)reported_;                              \
        if (st_ == fmi2Fatal) s_->dead = 1;                                                 \
        return st_;                                                                         \
    } while (0)
#define IN(c) (SHIM(c)->inner)

EXPORT const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char* fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions* functions, fmi2Boolean visible,
                                     fmi2Boolean loggingOn)
{
    char path[PATH_MAX], uri[PATH_MAX + 16], err[4096] = "";
    int ok;
    Shim* s = (Shim*)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    if (functions) memcpy(&s->host, functions, sizeof(fmi2CallbackFunctions));
    memcpy(&s->mine, &s->host, sizeof(fmi2CallbackFunctions));
    s->mine.logger = shim_logger;
    s->mine.componentEnvironment = s;
    s->logging_on = loggingOn ? 1 : 0;
    snprintf(s->name, sizeof s->name, "%s", instanceName ? instanceName : "");
    if (fmuResourceLocation == NULL || !uri_to_path(fmuResourceLocation, path, sizeof path)) {
        host_log(s, fmi2Error, NULL, "fmi2Instantiate: missing or invalid fmuResourceLocation");
        free(s);
        return NULL;
    }
    pthread_mutex_lock(&init_lock);
    ok = initialised ? 1 : initialise(path, err, sizeof err);
    if (ok) initialised = 1;
    pthread_mutex_unlock(&init_lock);
    if (!ok) {
        host_log(s, fmi2Error, NULL, err);
        free(s);
        return NULL;
    }
    snprintf(uri, sizeof uri, "file://%s", path);
    s->instantiating = 1;
    s->inner = p_fmi2Instantiate(instanceName, fmuType, fmuGUID, uri, &s->mine, visible, fmi2True);
    s->instantiating = 0;
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Shim* s = SHIM(c);
    if (s == NULL) return;
    if (!s->dead) p_fmi2FreeInstance(s->inner); /* after a fatal error pythonfmu's cleanup crashes */
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    (void)nCategories; (void)categories;
    if (c == NULL) return fmi2Error;
    SHIM(c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{ FORWARD(c, p_fmi2SetupExperiment(IN(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)); }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD(c, p_fmi2EnterInitializationMode(IN(c))); }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD(c, p_fmi2ExitInitializationMode(IN(c))); }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { FORWARD(c, p_fmi2Terminate(IN(c))); }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { FORWARD(c, p_fmi2Reset(IN(c))); }

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{ FORWARD(c, p_fmi2GetReal(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ FORWARD(c, p_fmi2GetInteger(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ FORWARD(c, p_fmi2GetBoolean(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ FORWARD(c, p_fmi2GetString(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{ FORWARD(c, p_fmi2SetReal(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ FORWARD(c, p_fmi2SetInteger(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ FORWARD(c, p_fmi2SetBoolean(IN(c), vr, nvr, value)); }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ FORWARD(c, p_fmi2SetString(IN(c), vr, nvr, value)); }

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* state) { FORWARD(c, p_fmi2GetFMUstate(IN(c), state)); }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) { FORWARD(c, p_fmi2SetFMUstate(IN(c), state)); }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* state) { FORWARD(c, p_fmi2FreeFMUstate(IN(c), state)); }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t* size)
{ FORWARD(c, p_fmi2SerializedFMUstateSize(IN(c), state, size)); }
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{ FORWARD(c, p_fmi2SerializeFMUstate(IN(c), state, bytes, size)); }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* state)
{ FORWARD(c, p_fmi2DeSerializeFMUstate(IN(c), bytes, size, state)); }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                               const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{ FORWARD(c, p_fmi2GetDirectionalDerivative(IN(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown)); }

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{ FORWARD(c, p_fmi2SetRealInputDerivatives(IN(c), vr, nvr, order, value)); }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{ FORWARD(c, p_fmi2GetRealOutputDerivatives(IN(c), vr, nvr, order, value)); }
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                             fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{ FORWARD(c, p_fmi2DoStep(IN(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)); }
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD(c, p_fmi2CancelStep(IN(c))); }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value)
{ FORWARD(c, p_fmi2GetStatus(IN(c), s, value)); }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value)
{ FORWARD(c, p_fmi2GetRealStatus(IN(c), s, value)); }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value)
{ FORWARD(c, p_fmi2GetIntegerStatus(IN(c), s, value)); }
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value)
{ FORWARD(c, p_fmi2GetBooleanStatus(IN(c), s, value)); }
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value)
{ FORWARD(c, p_fmi2GetStringStatus(IN(c), s, value)); }
"""

_shim_cache: dict[str, bytes] = {}


def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers shipped with fmpy (``fmpy/c-code``)."""
    import fmpy

    return Path(os.path.dirname(fmpy.__file__)) / "c-code"


def compile_shim(dest: PathLike, cc: Optional[str] = None) -> Path:
    """Compile :data:`SHIM_SOURCE` into ``dest`` (a shared library); result cached per process."""
    dest = Path(dest)
    compiler = cc or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not compiler:
        raise BuildError("a C compiler (cc) is needed to build the FMI shim; set CC or install gcc")
    key = hashlib.sha256((compiler + SHIM_SOURCE).encode()).hexdigest()
    if key not in _shim_cache:
        with tempfile.TemporaryDirectory(prefix="boostsim_shim_") as tmp:
            (Path(tmp) / "shim.c").write_text(SHIM_SOURCE)
            cmd = [compiler, "-shared", "-fPIC", "-O2", "-s", "-fvisibility=hidden", "-Wall",
                   f"-I{fmi_headers_dir()}", "-o", "shim.so", "shim.c", "-ldl", "-lpthread"]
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


def _postprocess_model_description(data: bytes, timestamp: Optional[_dt.datetime]) -> tuple[bytes, str, str]:
    root = ET.fromstring(data)
    cs = root.find("CoSimulation")
    if cs is None:
        raise BuildError("modelDescription.xml has no CoSimulation element")
    identifier = cs.get("modelIdentifier") or ""
    root.set("generationTool", f"{root.get('generationTool', 'PythonFMU')} + boostsim.build")
    root.set("generationDateAndTime", _build_date(timestamp))
    guid = stable_guid(root)
    root.set("guid", guid)
    ET.indent(root, space="  ")
    out = ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"
    return out, identifier, guid


# ---------------------------------------------------------------------------------------------
# archive
# ---------------------------------------------------------------------------------------------
def _package_files(package_root: Path) -> dict[str, bytes]:
    """``resources/<pkg>/...`` entries for the embedded package, without caches and C sources."""
    files: dict[str, bytes] = {}
    base = package_root.parent
    for dirpath, dirnames, filenames in os.walk(package_root):
        dirnames[:] = sorted(d for d in dirnames if d not in EXCLUDED_DIRS and not d.startswith("."))
        for name in sorted(filenames):
            if name.endswith(EXCLUDED_SUFFIXES) or name.startswith("."):
                continue
            path = Path(dirpath) / name
            files["resources/" + path.relative_to(base).as_posix()] = path.read_bytes()
    return files


def _entry_module(model_module: str, model_class: str) -> str:
    return (
        '"""Generated by boostsim.build: set up sys.path, then load the adapter."""\n'
        "import os as _os\n"
        "import fmus.common.embedded as _embedded\n"
        "_embedded.retain(globals())  # pythonfmu's findClass DECREFs this (borrowed) dict per instance\n"
        "_embedded.bootstrap(_os.path.dirname(_os.path.abspath(__file__)))\n"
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
) -> Path:
    """Build ``out_dir/<ModelName>.fmu`` from a pythonfmu adapter script.

    Args:
        script: Python file defining one ``FmuAdapter``/``Fmi2Slave`` subclass (e.g.
            ``fmus/vehicle/vehicle_fmu.py``).
        out_dir: destination folder (created).
        requires: packages the FMU imports at start-up; recorded with their build-time versions
            and site-packages folders, and checked by name when the FMU starts.
        package_root: package embedded in ``resources/`` (default: the ``fmus`` package), without
            ``__pycache__``, ``guidance_c``, hidden files and ``*.pyc``.
        project_files: further files/folders passed to pythonfmu (copied into ``resources/``).
        timestamp: ``generationDateAndTime`` (default ``SOURCE_DATE_EPOCH`` or now).
        cc: C compiler for the shim (default ``$CC`` or ``cc``).
        strict: raise :class:`BuildError` if :func:`validate` reports problems.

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
    info = runtime_info(requires)
    if not info.libpython:
        raise BuildError(f"{sys.executable} is not a --enable-shared build: no libpython for C hosts")
    model_module = script.stem

    with tempfile.TemporaryDirectory(prefix="boostsim_build_") as tmp:
        raw = Path(
            FmuBuilder.build_FMU(script, dest=Path(tmp) / "raw", project_files=[Path(p) for p in project_files])
        )
        with zipfile.ZipFile(raw) as zf:
            raw_files = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
        md, identifier, _guid = _postprocess_model_description(raw_files.pop("modelDescription.xml"), timestamp)
        from pythonfmu.builder import get_model_class

        model_class = get_model_class(script).__name__  # modelName may differ from the class name
        inner = raw_files.get(f"binaries/linux64/{identifier}.so")
        if inner is None:
            raise BuildError("pythonfmu produced no binaries/linux64 library (unsupported platform?)")
        prefix = f"resources/{package_root.name}/"
        files: dict[str, bytes] = {
            n: b
            for n, b in raw_files.items()
            if not n.startswith("binaries/") and not n.startswith(prefix)
            and "/__pycache__/" not in n and not n.endswith(EXCLUDED_SUFFIXES)
        }
        files.update(_package_files(package_root))
        entry = f"boostsim_entry_{identifier}"
        files["resources/slavemodule.txt"] = entry.encode()
        files[f"resources/{entry}.py"] = _entry_module(model_module, model_class).encode()
        files[f"resources/{RUNTIME_FILE}"] = info.to_text(identifier).encode()
        files["modelDescription.xml"] = md
        files[f"binaries/linux64/{INNER_LIBRARY}"] = inner
        files[f"binaries/linux64/{identifier}.so"] = compile_shim(Path(tmp) / "shim.so", cc).read_bytes()
        target = out_dir / f"{identifier}.fmu"
        write_zip(target, files)

    if strict:
        problems = validate(target)
        if problems:
            raise BuildError(f"{target} does not validate:\n  " + "\n  ".join(problems))
    return target
