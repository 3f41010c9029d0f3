"""One co-simulation execution: instantiated FMUs (slaves), pre-resolved connections and the value buffer.

libcosim-like roles: an :class:`Execution` owns the slaves and the shared value buffer; a master
algorithm (:mod:`orchestrator.master`) advances it; observers (:mod:`orchestrator.recording`) read
the buffer after each step; manipulators (:mod:`orchestrator.overrides`) set start values.

Performance: every recorded output of every slave lives in one float64 buffer ``values``.  Each slave
fetches its outputs with one ``fmi2GetReal``/``fmi2GetInteger``/``fmi2GetBoolean`` call per type into
preallocated ctypes arrays (numpy views), and computes its inputs with one vectorised gather
``a * values[src] + b`` per type.  No dicts are built per step.

FMI versions: :class:`Slave` is the FMI 2.0 slave; :class:`orchestrator.fmi3.Fmi3Slave` overrides what
differs in FMI 3.0 (loading, instantiation, initialization, the typed ports, ``fmi3DoStep``).
:func:`slave_class` picks one per component; the engine, masters and observers only use the
methods of :class:`Slave`.
"""
from __future__ import annotations

import ctypes
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from .model import Assignment, SystemModel
from .recording import Signal
from . import fmu_cache

_perf = time.perf_counter
#: FMI 2.0 variable type -> the port (FMI get/set function family) that carries it: an Enumeration
#: is read and written with fmi2GetInteger/fmi2SetInteger (FMI 2.0 section 2.1.7)
PORT_TYPE = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean"}
FMI2_WARNING, FMI2_DISCARD = 1, 2
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3  # fmi2StatusKind
STATUS_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
#: log categories enabled when an FMU declares them (FMI 2.0 standard categories for non-OK statuses)
LOG_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logStatusPending")
MAX_LOG_MESSAGES = 10_000
#: FMI calls by code, as written to an execution's ``trace`` (code 0: none)
CALLS = ("", "fmi2DoStep", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal", "fmi2SetInteger",
         "fmi2SetBoolean", "fmi2SetString", "loadLibrary", "fmi2Instantiate", "fmi2SetDebugLogging",
         "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
         "fmi2FreeInstance",
         # FMI 3.0 (orchestrator.fmi3)
         "fmi3DoStep", "fmi3InstantiateCoSimulation", "fmi3SetDebugLogging", "fmi3EnterInitializationMode",
         "fmi3ExitInitializationMode", "fmi3Terminate", "fmi3FreeInstance", "fmi3SetString", "fmi3GetString",
         *(f"fmi3{kind}{t}" for kind in ("Get", "Set") for t in ("Float64", "Float32", "Int8", "UInt8", "Int16",
                                                                  "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                                                                  "Boolean")))
_CODE = {name: i for i, name in enumerate(CALLS)}
#: ``trace[0] = component position * TRACE_BASE + call code``
TRACE_BASE = 64


def traced_call(trace: np.ndarray, components: list[str]) -> tuple[Optional[str], str, float]:
    """Decode an execution's trace: ``(component or None, FMI call, t)`` of the last call started."""
    pos, code = divmod(int(trace[0]), TRACE_BASE)
    if code == 0:
        return None, "", float(trace[1])
    name = components[pos] if 0 <= pos < len(components) else None
    return name, CALLS[code] if code < len(CALLS) else "an FMI call", float(trace[1])


def _status_error(function: str, status: int) -> Exception:
    """fmpy's exception for an FMI call returning ``status`` (as its own wrapper raises it)."""
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=function, status=status)


class FmuCallError(Exception):
    """An FMI call of a slave failed (fmi2Discard/Error/Fatal or a Python exception)."""

    def __init__(self, component: str, call: str, t: float, cause: BaseException) -> None:
        self.component, self.call, self.t, self.cause = component, call, t, cause
        super().__init__(f"{component}.{call} at t={t!r}: {cause}")


class StepDiscarded(Exception):
    """fmi2DoStep returned fmi2Discard and the FMU did not ask to terminate (FMI 2.0 section 4.2.3):
    this fixed-step master does not retry the step with a smaller size, so the run fails."""


@dataclass
class Termination:
    """An FMU asked to end the simulation (fmi2Discard from fmi2DoStep, then fmi2Terminated = true)."""

    component: str
    t: float  # fmi2LastSuccessfulTime (the end of the step when the FMU does not report it)

    def __str__(self) -> str:
        return f"terminated by {self.component} at t={self.t:.15g}"


#: logger callback structs handed to fmpy's process-wide logger proxy (kept for the process's life)
_CALLBACKS_ALIVE: list[Any] = []


@dataclass
class LogMessage:
    """A message the FMU passed to the logger callback."""

    instance: str
    status: int
    category: str
    message: str

    def __str__(self) -> str:
        label = STATUS_LABELS[self.status] if 0 <= self.status < len(STATUS_LABELS) else str(self.status)
        return f"[{label}] {self.instance}: {self.message}"


class _Port:
    """Pre-resolved value references and ctypes buffers of one variable type of one slave.

    ``into``: the slots of the value buffer the values go to, when they have the port's type (float64):
    the FMI call then writes them there itself (``direct``), without a copy per step."""

    __slots__ = ("vr", "buf", "view", "n", "direct")

    def __init__(self, ctype: Any, dtype: Any, vrs: list[int], into: Optional[np.ndarray] = None) -> None:
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * max(self.n, 1))(*vrs)
        self.direct = into is not None and self.n > 0 and into.dtype == np.dtype(dtype) and into.size == self.n \
            and into.flags.c_contiguous and ctypes.sizeof(ctype) == into.itemsize
        if self.direct:
            self.buf = (ctype * self.n).from_buffer(into)
            self.view = into
        else:
            self.buf = (ctype * max(self.n, 1))()
            self.view = np.frombuffer(self.buf, dtype=dtype, count=self.n)


@dataclass
class Slave:
    """One instantiated FMI 2.0 FMU with its outputs' slots in the value buffer and its input gathers.

    The FMI-version-specific parts are the class attributes and the methods ``load``, ``instantiate``,
    ``enter_initialization``, ``exit_initialization``, ``set_start``, ``port_of`` and ``do_step``
    (:class:`orchestrator.fmi3.Fmi3Slave` overrides them)."""

    #: port (get/set function family) -> (ctypes type, numpy dtype), in value-buffer order
    PORTS = {"Real": (ctypes.c_double, np.float64), "Integer": (ctypes.c_int, np.int32),
             "Boolean": (ctypes.c_int, np.int32)}
    PREFIX = "fmi2"  # of the FMI function names (trace, error messages)

    name: str
    fmu: Any  # fmpy.fmi2.FMU2Slave
    outputs: dict[str, _Port] = field(default_factory=dict)  # type -> port
    out_slices: dict[str, slice] = field(default_factory=dict)
    inputs: dict[str, _Port] = field(default_factory=dict)
    in_src: dict[str, np.ndarray] = field(default_factory=dict)
    in_factor: dict[str, np.ndarray] = field(default_factory=dict)
    in_offset: dict[str, np.ndarray] = field(default_factory=dict)
    fmu_time: float = 0.0
    instantiated: bool = False
    terminations: list = field(default_factory=list)  # shared by all slaves of an Execution
    strings_out: tuple = ()  # (value references, slots in Execution.strings) of String outputs
    strings_in: tuple = ()  # (value references, source slots in Execution.strings) of String inputs
    strings: list = field(default_factory=list)  # Execution.strings (the String value buffer)
    position: int = 0  # in the master order (for the trace)
    trace: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        self._trace = memoryview(self.trace)  # (item assignment: half the cost of the array's)

    # -- FMI 2.0 specifics (overridden per FMI version) ---------------------------------------------
    @staticmethod
    def port_of(var: Any) -> Optional[str]:
        """The port carrying a variable's values in the value buffer (None: not a number)."""
        return PORT_TYPE.get(var.type)

    @staticmethod
    def signal_type(port: str) -> str:
        """Type of a port's recorded signals (Real, Integer, Boolean)."""
        return port

    def _array_args(self, port: "_Port") -> tuple:
        """Arguments of the per-type get/set calls after the instance: ``(vr, nvr, values)``."""
        return (port.vr, port.n, port.buf)

    @classmethod
    def load(cls, comp: Any, unzip_dir: str, name: str) -> Any:
        """The fmpy object of an extracted FMU (raises when the binary cannot be loaded)."""
        from fmpy.fmi2 import FMU2Slave

        return FMU2Slave(guid=comp.guid, unzipDirectory=unzip_dir, modelIdentifier=comp.model_identifier,
                         instanceName=name)

    def instantiate(self, start_time: float, stop_time: Optional[float], log: list, keep: list,
                    categories: list[str]) -> None:
        """Instantiate (logging to ``log``; callback objects kept alive in ``keep``), enable the
        ``categories`` and set up the experiment."""
        self.call("fmi2Instantiate", start_time, self.fmu.instantiate, False, _fmi2_callbacks(log, keep), True)
        self.instantiated = True
        if categories:  # warnings and errors only (pythonfmu drops everything when logging is off)
            self.call("fmi2SetDebugLogging", start_time, self.fmu.setDebugLogging, True, categories)
        self.call("fmi2SetupExperiment", start_time, self.fmu.setupExperiment, None, start_time, stop_time)

    def enter_initialization(self, t: float) -> None:
        self.call("fmi2EnterInitializationMode", t, self.fmu.enterInitializationMode)

    def exit_initialization(self, t: float) -> None:
        self.call("fmi2ExitInitializationMode", t, self.fmu.exitInitializationMode)

    def set_start(self, var: Any, value: Any, t: float) -> None:
        """Set one start value before initialization."""
        fmu = self.fmu
        setter = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger,
                  "Boolean": fmu.setBoolean, "String": fmu.setString}[var.type]
        self.call(f"fmi2Set{var.type}({var.name})", t, setter, [var.value_reference], [value])

    # -- generic ----------------------------------------------------------------------------------
    def prepare(self) -> None:
        """Freeze the per-step call lists (tuples of bound functions and arguments)."""
        c = self.fmu.component
        base = self.position * TRACE_BASE
        pre = self.PREFIX
        self._get = tuple((self._direct(f"{pre}Get{t}"), (c,) + self._array_args(p), None if p.direct else p.view,
                           self.out_slices[t], f"{pre}Get{t}", float(base + _CODE[f"{pre}Get{t}"]))
                          for t, p in self.outputs.items() if p.n)
        self._set = tuple((self._direct(f"{pre}Set{t}"), (c,) + self._array_args(p), p.view, self.in_src[t],
                           self.in_factor[t], self.in_offset[t], self.signal_type(t) == "Real", f"{pre}Set{t}",
                           float(base + _CODE[f"{pre}Set{t}"]))
                          for t, p in self.inputs.items() if p.n)
        self._step_code = float(base + _CODE[f"{pre}DoStep"])
        self._trace = memoryview(self.trace)
        self._step = self._direct(f"{pre}DoStep")

    def _direct(self, function: str) -> Callable[..., int]:
        """The FMI function as loaded from the binary (ctypes, returning the status; fmpy's wrapper adds a
        Python call per FMI call that only checks the status, which the per-step methods do themselves);
        fmpy's wrapper (status 0 when it returns) when fmpy logs the calls or the function is not there."""
        functions = getattr(self.fmu, "_functions", None)
        if getattr(self.fmu, "fmiCallLogger", None) is None and isinstance(functions, dict) and function in functions:
            return functions[function]
        wrapped = getattr(self.fmu, function)

        def call(*args: Any) -> int:
            wrapped(*args)
            return 0

        return call

    def get_outputs(self, values: np.ndarray, t: float) -> None:
        """The slave's outputs into the value buffer (one FMI call per type; copied unless written there)."""
        trace = self._trace
        for fn, args, view, sl, call, code in self._get:
            trace[0] = code
            trace[1] = t
            t0 = _perf()
            try:
                status = fn(*args)
                if status > FMI2_WARNING:
                    raise _status_error(call, status)
            except Exception as e:
                raise FmuCallError(self.name, call, t, e) from e
            finally:
                self.fmu_time += _perf() - t0
            if view is not None:
                values[sl] = view
        if self.strings_out:
            self._get_strings(t)

    def _get_strings(self, t: float) -> None:
        vrs, slots = self.strings_out
        try:
            got = self.fmu.getString(vrs)
        except Exception as e:
            raise FmuCallError(self.name, f"{self.PREFIX}GetString", t, e) from e
        for slot, value in zip(slots, got):  # bytes from fmpy's FMI 2.0 getString, str from FMI 3.0's
            self.strings[slot] = (value.decode("utf-8", "replace") if isinstance(value, bytes) else value) or ""

    def _set_strings(self, t: float) -> None:
        vrs, sources = self.strings_in
        try:
            self.fmu.setString(vrs, [self.strings[i] for i in sources])
        except Exception as e:
            raise FmuCallError(self.name, f"{self.PREFIX}SetString", t, e) from e

    def set_inputs(self, values: np.ndarray, t: float) -> None:
        """Set the slave's connected inputs from the value buffer (one FMI call per type)."""
        trace = self._trace
        for fn, args, view, src, a, b, real, call, code in self._set:
            if real:
                view[:] = a * values[src] + b
            else:
                view[:] = values[src]
            trace[0] = code
            trace[1] = t
            t0 = _perf()
            try:
                status = fn(*args)
                if status > FMI2_WARNING:
                    raise _status_error(call, status)
            except Exception as e:
                raise FmuCallError(self.name, call, t, e) from e
            finally:
                self.fmu_time += _perf() - t0
        if self.strings_in:
            self._set_strings(t)

    def do_step(self, t: float, h: float) -> None:
        trace = self._trace
        trace[0] = self._step_code
        trace[1] = t
        t0 = _perf()
        try:
            status = self._step(self.fmu.component, t, h, 1)
            if status and status > FMI2_WARNING:  # (a wrapper that raises may return None)
                raise _status_error("fmi2DoStep", status)
        except Exception as e:
            if getattr(e, "status", None) != FMI2_DISCARD:
                raise FmuCallError(self.name, "fmi2DoStep", t, e) from e
            self._discarded(t, h, e)
        finally:
            self.fmu_time += _perf() - t0

    def _discarded(self, t: float, h: float, e: BaseException) -> None:
        """FMI 2.0 section 4.2.3: after fmi2Discard from fmi2DoStep, ask whether the FMU wants to end the
        simulation. If so the step counts as done (the master finishes the macro step for the other
        slaves, records it and ends the run); otherwise the run fails."""
        try:
            terminated = self.fmu.getBooleanStatus(FMI2_TERMINATED)
        except Exception:  # fmi2GetBooleanStatus is optional: no answer means no termination request
            terminated = False
        if not terminated:
            raise FmuCallError(self.name, "fmi2DoStep", t, StepDiscarded(
                "fmi2DoStep returned fmi2Discard without a termination request (fmi2Terminated = false); "
                "this fixed-step master does not retry a step with a smaller size")) from e
        try:
            at = float(self.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME))
        except Exception:
            at = t + h
        self.terminations.append(Termination(self.name, at))

    def call(self, call: str, t: float, fn: Callable[..., Any], *args: Any) -> Any:
        """Run a (non per-step) FMU call, timing it and attributing failures to ``call``."""
        self.trace[0] = self.position * TRACE_BASE + _CODE.get(call.partition("(")[0], 0)
        self.trace[1] = t
        t0 = _perf()
        try:
            return fn(*args)
        except Exception as e:
            raise FmuCallError(self.name, call, t, e) from e
        finally:
            self.fmu_time += _perf() - t0


def _fmi2_callbacks(log: list, keep: list) -> Any:
    """fmi2CallbackFunctions whose logger appends :class:`LogMessage` to ``log`` (structs kept in ``keep``)."""
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE)
    from fmpy.fmi1 import calloc, free

    def logger(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
        dec = lambda b: b.decode("utf-8", "replace") if b else ""  # noqa: E731
        if len(log) < MAX_LOG_MESSAGES:
            log.append(LogMessage(dec(instance), int(status), dec(category), dec(message)))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(cb))  # formats the printf-style varargs
    except Exception:  # pragma: no cover - proxy unavailable: messages stay unformatted
        pass
    keep.append(cb)
    # fmpy's logger proxy is one process-wide slot that keeps pointing at the last callback
    # registered: it must never be freed, or a later FMU in this process that logs through
    # fmpy's own callbacks calls freed memory (found with fmpy.ssp after a run)
    _CALLBACKS_ALIVE.append(cb)
    return cb


def slave_class(fmi_version: str) -> type:
    """The :class:`Slave` class of an FMI version ("2.0" or "3.0")."""
    if fmi_version == "3.0":
        from .fmi3 import Fmi3Slave

        return Fmi3Slave
    return Slave


class StringRecorder:
    """Observer writing every String output per step to ``<results>.strings.csv`` (``time [s],C.v,...``,
    values quoted as CSV needs); String values are not in the numeric value buffer."""

    def __init__(self, path: Path, strings: list[str], signals: list[Signal]) -> None:
        self.path, self.strings, self.signals = path, strings, signals
        self._file: Any = None

    def start(self, signals: list[Signal], n_steps: int, t0: float, t_end: float) -> None:
        import csv

        self._file = open(self.path, "w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(["time [s]"] + [s.name for s in self.signals])

    def observe(self, t: float, values: np.ndarray) -> None:
        self._csv.writerow([f"{t:.17g}"] + [self.strings[s.index] for s in self.signals])

    def finish(self, status: str) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class Execution:
    """Instantiated system ready to initialise and step (use as a context manager to free the FMUs)."""

    def __init__(self, model: SystemModel, order: list[str], trace: Optional[np.ndarray] = None) -> None:
        self.model = model
        self.system = model.system
        #: ``(position * TRACE_BASE + call code, t)`` of the FMI call in progress (see :func:`traced_call`)
        self.trace = np.zeros(2) if trace is None else trace
        self.order = order
        self.slaves: list[Slave] = []
        self.signals: list[Signal] = []
        self.log: list[LogMessage] = []
        self._callbacks: list[Any] = []  # ctypes callback structs must outlive the FMUs
        self._dirs: list[str] = []
        self.values = np.zeros(0)
        self.strings: list[str] = []  # String outputs (not in ``values``): see ``string_signals``
        self.string_signals: list[Signal] = []
        self.terminations: list[Termination] = []  # FMUs that asked to end the simulation
        self._layout()

    # -- setup -----------------------------------------------------------------------------------
    def _layout(self) -> None:
        """Assign buffer slots: per component (in order), per type, outputs in modelDescription order."""
        index = 0
        self._out_vars: dict[str, dict[str, list[Any]]] = {}
        self._slot: dict[tuple[str, str], int] = {}
        self._string_slot: dict[tuple[str, str], int] = {}
        self._classes = {name: slave_class(self.model.components[name].fmi_version) for name in self.order}
        for name in self.order:
            cm = self.model.components[name]
            cls = self._classes[name]
            by_type = {t: [v for v in cm.variables.values() if v.causality == "output" and cls.port_of(v) == t]
                       for t in cls.PORTS}
            for v in cm.outputs("String"):
                self._string_slot[(name, v.name)] = len(self.strings)
                self.string_signals.append(Signal(f"{name}.{v.name}", None, "String", len(self.strings)))
                self.strings.append("")
            self._out_vars[name] = by_type
            for t in cls.PORTS:
                for v in by_type[t]:
                    self._slot[(name, v.name)] = index
                    self.signals.append(Signal(v.qualified, v.unit_name, cls.signal_type(t), index))
                    index += 1
        self.values = np.zeros(index)

    def slot(self, component: str, variable: str) -> int:
        """Index of an output in the value buffer."""
        return self._slot[(component, variable)]

    def instantiate(self, start_time: float, stop_time: float,
                    start_values: list[Assignment]) -> None:
        """Extract each FMU once, instantiate, set up the experiment and apply ``start_values``."""
        extracted: dict[Path, str] = {}
        for name in self.order:
            comp = self.model.components[name]
            md = comp.description
            cls = self._classes[name]
            key = comp.fmu_path.resolve()
            if key not in extracted:
                d, cached = fmu_cache.extract(comp.fmu_path, comp.fmu_name, f"orchestrator-{Path(comp.source).stem}-")
                if not cached:
                    self._dirs.append(d)
                extracted[key] = d
            position = len(self.slaves)
            self.trace[0] = position * TRACE_BASE + _CODE["loadLibrary"]
            self.trace[1] = start_time
            cwd = os.getcwd()
            try:
                fmu = cls.load(comp, extracted[key], name)
            except Exception as e:  # missing binary for this platform, unloadable library
                raise FmuCallError(name, "loadLibrary", start_time, e) from e
            finally:  # fmpy changes into the binaries folder and stays there when loading fails
                os.chdir(cwd)
            slave = cls(name, fmu, position=position, trace=self.trace, terminations=self.terminations,
                        strings=self.strings)
            self.slaves.append(slave)
            categories = [c.name for c in md.logCategories]
            slave.instantiate(start_time, stop_time, self.log, self._callbacks,
                              [c for c in categories if c in LOG_CATEGORIES])
            for t, (ctype, dtype) in cls.PORTS.items():
                slave.out_slices[t] = sl = slice(self.slot(name, self._out_vars[name][t][0].name),
                                                 self.slot(name, self._out_vars[name][t][-1].name) + 1) \
                    if self._out_vars[name][t] else slice(0, 0)
                slave.outputs[t] = _Port(ctype, dtype, [v.value_reference for v in self._out_vars[name][t]],
                                         into=self.values[sl])
            outs = [(v.value_reference, self._string_slot[(name, v.name)])
                    for v in self.model.components[name].outputs("String")]
            if outs:
                slave.strings_out = ([vr for vr, _ in outs], [i for _, i in outs])
        self._connect()
        by_name = {s.name: s for s in self.slaves}
        for a in start_values:
            by_name[a.variable.component].set_start(a.variable, a.value, start_time)
        for s in self.slaves:
            s.prepare()

    def _connect(self) -> None:
        """Pre-resolve every connection into (source slot, factor, offset) arrays per target slave and type."""
        per: dict[str, dict[str, list[tuple[int, int, float, float]]]] = {s.name: {t: [] for t in s.PORTS}
                                                                         for s in self.slaves}
        strings: dict[str, list[tuple[int, int]]] = {s.name: [] for s in self.slaves}
        for link in self.model.links:
            end = link.end
            if end.type == "String":
                source = self._string_slot[(link.start.component, link.start.name)]
                strings[end.component].append((end.value_reference, source))
                continue
            per[end.component][self._classes[end.component].port_of(end)].append(
                (end.value_reference, self.slot(link.start.component, link.start.name), link.factor, link.offset))
        for s in self.slaves:
            if strings[s.name]:
                s.strings_in = ([vr for vr, _ in strings[s.name]], [i for _, i in strings[s.name]])
            for t, (ctype, dtype) in s.PORTS.items():
                items = per[s.name][t]
                s.inputs[t] = _Port(ctype, dtype, [i[0] for i in items])
                s.in_src[t] = np.array([i[1] for i in items], dtype=np.intp)
                s.in_factor[t] = np.array([i[2] for i in items], dtype=np.float64)
                s.in_offset[t] = np.array([i[3] for i in items], dtype=np.float64)

    def initialize(self, start_time: float) -> None:
        """Initialization mode with one exchange pass (outputs -> inputs, in master order), then exit."""
        t = start_time
        for s in self.slaves:
            s.enter_initialization(t)
        for s in self.slaves:
            s.get_outputs(self.values, t)
        for s in self.slaves:
            s.set_inputs(self.values, t)
            s.get_outputs(self.values, t)
        for s in self.slaves:
            s.exit_initialization(t)
        for s in self.slaves:
            s.get_outputs(self.values, t)

    @property
    def fmu_time(self) -> float:
        return sum(s.fmu_time for s in self.slaves)

    def messages_of(self, component: str, last: int = 5) -> list[str]:
        """The last log messages of one instance."""
        return [str(m) for m in self.log if m.instance == component][-last:]

    # -- teardown --------------------------------------------------------------------------------
    def close(self, terminate: bool = True) -> None:
        """Terminate (when the run did not fail) and free every instance, then remove the extracted FMUs."""
        for s in reversed(self.slaves):
            if not s.instantiated:
                continue
            if terminate:
                self.trace[0] = s.position * TRACE_BASE + _CODE[f"{s.PREFIX}Terminate"]
                try:
                    s.fmu.terminate()
                except Exception:
                    pass
            self.trace[0] = s.position * TRACE_BASE + _CODE[f"{s.PREFIX}FreeInstance"]
            try:
                s.fmu.freeInstance()
            except Exception:
                pass
            s.instantiated = False
        for d in self._dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._dirs.clear()

    def __enter__(self) -> "Execution":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
