"""FMI 3.0 co-simulation FMUs in the fixed-step engine: what is supported, and the FMI 3.0 slave.

Supported: scalar variables of every FMI 3.0 numeric type (Float64, Float32, Int8 ... UInt64, Boolean)
on the float64 value buffer, String and Enumeration (read and written with fmi3GetInt64/fmi3SetInt64),
units from the UnitDefinitions, start values, ``fmi3DoStep`` at fixed communication points with
``eventModeUsed = false`` and ``earlyReturnAllowed = false``.

Refused when the FMU is read (:func:`unsupported_features`), each with its reason: no co-simulation
interface, Clock variables and clocked variables (they need Event Mode, which this master never
enters), array variables (the value buffer is scalar). A Binary variable may exist but cannot be
connected (:mod:`orchestrator.model`). Int64/UInt64 values beyond 2**53 cannot be carried exactly
by the float64 buffer: an output that reaches one fails the run with that reason.

``fmi3DoStep`` results are handled like FMI 2.0's: ``terminateSimulation = true`` (with fmi3OK or
fmi3Discard) ends the run after this step at ``lastSuccessfulTime``; fmi3Discard without it fails
(this master does not retry steps); ``earlyReturn`` without a termination request fails (early
return was not allowed).
"""
from __future__ import annotations

import ctypes
from time import perf_counter as _perf_counter
from typing import Any, Optional

import numpy as np

from .execution import MAX_LOG_MESSAGES, FmuCallError, LogMessage, Slave, StepDiscarded, Termination

FMI3_DISCARD = 2
#: integers a float64 holds exactly
EXACT_INTEGER = 2 ** 53


def unsupported_features(md: Any) -> list[str]:
    """Why an FMI 3.0 modelDescription cannot run here (empty list: it can)."""
    reasons = []
    if md.coSimulation is None:
        kinds = [k for k, i in (("model exchange", md.modelExchange),
                                ("scheduled execution", getattr(md, "scheduledExecution", None))) if i is not None]
        reasons.append("no co-simulation interface" + (f" (only {' and '.join(kinds)})" if kinds else ""))
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        reasons.append(f"Clock variables ({_names(clocks)}) need Event Mode, which this fixed-step master does not "
                       f"use (eventModeUsed = false)")
    clocked = [v.name for v in md.modelVariables if v.type != "Clock" and getattr(v, "clocks", None)]
    if clocked:
        reasons.append(f"clocked variables ({_names(clocked)}) need Event Mode (eventModeUsed = false here)")
    arrays = [v.name for v in md.modelVariables if getattr(v, "dimensions", None)]
    if arrays:
        reasons.append(f"array variables ({_names(arrays)}) are not supported (scalar variables only)")
    return reasons


def _names(names: list[str], most: int = 3) -> str:
    return ", ".join(names[:most]) + (f" and {len(names) - most} more" if len(names) > most else "")


#: FMI 3.0 port -> (ctypes type, numpy dtype), in value-buffer order
PORTS = {"Float64": (ctypes.c_double, np.float64), "Float32": (ctypes.c_float, np.float32),
         "Int8": (ctypes.c_int8, np.int8), "UInt8": (ctypes.c_uint8, np.uint8),
         "Int16": (ctypes.c_int16, np.int16), "UInt16": (ctypes.c_uint16, np.uint16),
         "Int32": (ctypes.c_int32, np.int32), "UInt32": (ctypes.c_uint32, np.uint32),
         "Int64": (ctypes.c_int64, np.int64), "UInt64": (ctypes.c_uint64, np.uint64),
         "Boolean": (ctypes.c_bool, np.bool_)}
_WIDE = ("Int64", "UInt64")


class Fmi3Slave(Slave):
    """An FMI 3.0 co-simulation FMU (see the module docstring); the rest is :class:`Slave`'s."""

    PORTS = PORTS
    PREFIX = "fmi3"

    @staticmethod
    def port_of(var: Any) -> Optional[str]:
        native = var.native_type
        if native == "Enumeration":
            return "Int64"
        return native if native in PORTS else None

    @staticmethod
    def signal_type(port: str) -> str:
        return "Real" if port.startswith("Float") else "Boolean" if port == "Boolean" else "Integer"

    def _array_args(self, port: Any) -> tuple:
        return (port.vr, port.n, port.buf, port.n)  # fmi3Get/Set*(instance, vr, nvr, values, nValues)

    @classmethod
    def load(cls, comp: Any, unzip_dir: str, name: str) -> Any:
        from fmpy.fmi3 import FMU3Slave

        return FMU3Slave(guid=comp.guid, unzipDirectory=unzip_dir, modelIdentifier=comp.model_identifier,
                         instanceName=name)

    def instantiate(self, start_time: float, stop_time: Optional[float], log: list, keep: list,
                    categories: list[str]) -> None:
        name = self.name

        def log_message(env: Any, status: int, category: bytes, message: bytes) -> None:
            dec = lambda b: b.decode("utf-8", "replace") if b else ""  # noqa: E731
            if len(log) < MAX_LOG_MESSAGES:  # FMI 3.0 messages are plain text, without the instance name
                log.append(LogMessage(name, int(status), dec(category), dec(message)))

        self._times = (start_time, stop_time)
        self.call("fmi3InstantiateCoSimulation", start_time, self.fmu.instantiate, False, True, False, False,
                  log_message)
        keep.append(self.fmu.logMessage)
        self.instantiated = True
        if categories:
            self.call("fmi3SetDebugLogging", start_time, self.fmu.setDebugLogging, True, categories)

    def enter_initialization(self, t: float) -> None:
        # FMI 3.0 passes the experiment (start and stop time) here; there is no fmi3SetupExperiment
        self.call("fmi3EnterInitializationMode", t, self.fmu.enterInitializationMode, None, self._times[0],
                  self._times[1])

    def exit_initialization(self, t: float) -> None:
        self.call("fmi3ExitInitializationMode", t, self.fmu.exitInitializationMode)

    def set_start(self, var: Any, value: Any, t: float) -> None:
        port = "String" if var.type == "String" else self.port_of(var)
        if port is None:
            raise FmuCallError(self.name, f"fmi3Set{var.native_type}({var.name})", t,
                               ValueError(f"{var.native_type} start values are not supported"))
        if port.startswith(("Int", "UInt")):
            value = int(value)
        self.call(f"fmi3Set{port}({var.name})", t, getattr(self.fmu, f"set{port}"), [var.value_reference], [value])

    def prepare(self) -> None:
        super().prepare()
        self._step = getattr(self.fmu, "fmi3DoStep")  # fmpy's: raises on fmi3Discard (see do_step)
        self._event, self._terminate, self._early = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()
        self._last = ctypes.c_double()
        self._refs = (ctypes.byref(self._event), ctypes.byref(self._terminate), ctypes.byref(self._early),
                      ctypes.byref(self._last))
        self._wide = [(self.out_slices[t], t) for t in _WIDE if self.outputs[t].n]

    def get_outputs(self, values: np.ndarray, t: float) -> None:
        super().get_outputs(values, t)
        for sl, port in self._wide:
            view = self.outputs[port].view
            big = np.flatnonzero((view > EXACT_INTEGER) | (view < -EXACT_INTEGER)) if port == "Int64" \
                else np.flatnonzero(view > EXACT_INTEGER)
            if big.size:
                raise FmuCallError(self.name, f"fmi3Get{port}", t, ValueError(
                    f"{port} output value {int(view[big[0]])} (value reference {self.outputs[port].vr[big[0]]}) is "
                    f"beyond 2**53: the float64 value buffer cannot carry it exactly"))

    def do_step(self, t: float, h: float) -> None:
        trace = self.trace
        trace[0] = self._step_code
        trace[1] = t
        self._terminate.value = self._early.value = False
        t0 = _perf_counter()
        discarded: Optional[BaseException] = None
        try:
            self._step(self.fmu.component, t, h, True, *self._refs)
        except Exception as e:
            if getattr(e, "status", None) != FMI3_DISCARD:
                raise FmuCallError(self.name, "fmi3DoStep", t, e) from e
            discarded = e
        finally:
            self.fmu_time += _perf_counter() - t0
        if self._terminate.value:  # the FMU asks to end the simulation
            last = self._last.value
            self.terminations.append(Termination(self.name, last if t <= last <= t + h else t + h))
        elif discarded is not None:
            raise FmuCallError(self.name, "fmi3DoStep", t, StepDiscarded(
                "fmi3DoStep returned fmi3Discard without a termination request (terminateSimulation = false); "
                "this fixed-step master does not retry a step with a smaller size")) from discarded
        elif self._early.value:
            raise FmuCallError(self.name, "fmi3DoStep", t, StepDiscarded(
                f"fmi3DoStep returned early at lastSuccessfulTime = {self._last.value!r} although "
                f"earlyReturnAllowed = false"))

