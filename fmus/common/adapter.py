"""Shared FMI 2.0 boilerplate for the pythonfmu adapters.

A model adapter subclasses :class:`FmuAdapter`, declares each variable once with
:meth:`FmuAdapter.declare` (name, causality, SI unit, display unit, description) and maps
values onto a plain-Python model. ``to_xml`` adds what pythonfmu leaves out of the
modelDescription: unit definitions, unit/displayUnit attributes and a complete ModelStructure.

Error handling inside an FMU built by :mod:`boostsim.build`: an exception raised by a setter,
getter or one of the FMI hooks (``setup_experiment``, ``enter/exit_initialization_mode``,
``do_step``, ``terminate``) is caught here, logged with status fmi2Error (the message reaches the
host's logger), and reported to the FMU's FMI shim, which makes the FMI call return ``fmi2Error``.
Without the shim (plain Python use, unit tests) the exception propagates unchanged. Non-finite
values set on any Real input/parameter are rejected, naming the variable; so are values outside
the ``minimum``/``maximum`` a variable declares (written to the modelDescription as min/max),
naming variable, value and range.
"""
from __future__ import annotations

import functools
import math
import operator
import sys
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Initial, Fmi2Status

from . import embedded
from .units import UNITS

FMI2_ERROR = 3

#: FMI hooks a subclass may override; they are wrapped by :func:`_guard` automatically.
_GUARDED_HOOKS = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
                  "do_step", "terminate")

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


@dataclass(frozen=True)
class VariableSpec:
    """Unit metadata pythonfmu cannot express, kept per variable name."""

    unit: Optional[str]
    display_unit: Optional[str]
    minimum: Optional[float]
    maximum: Optional[float]


class FmuInputError(ValueError):
    """A value set by the host was rejected (already logged)."""

    fmi_logged = True


def _guard(hook: str, function: Callable[..., Any], fallback: Callable[[tuple], Any]) -> Callable[..., Any]:
    """Wrap an FMI entry point: exceptions become an fmi2Error log message + fmi2Error status."""

    @functools.wraps(function)
    def wrapper(self: "FmuAdapter", *args: Any) -> Any:
        try:
            return function(self, *args)
        except Exception as exc:  # noqa: BLE001 - every error must reach the host
            channel = getattr(self, "_status_channel", None)
            if channel is None:  # plain Python use / no boostsim shim: behave as before
                raise
            if not getattr(exc, "fmi_logged", False):
                self.log_error(f"{hook}: {type(exc).__name__}: {exc}")
            channel(FMI2_ERROR)
            return fallback(args)

    wrapper._fmi_guarded = True  # type: ignore[attr-defined]
    return wrapper


def _locking_fixed_parameters(function: Callable[..., Any]) -> Callable[..., Any]:
    """After a successful exitInitializationMode, fixed parameters are read-only."""

    @functools.wraps(function)
    def wrapper(self: "FmuAdapter", *args: Any) -> Any:
        result = function(self, *args)
        self._fixed_locked = True
        return result

    return wrapper


class FmuAdapter(Fmi2Slave):
    """Base class of the project's Python FMUs.

    A Real output declared with ``slot=i`` reads ``self.real_slots[i]``: a model that computes all its
    outputs at once keeps them in that sequence (of floats), and fmi2GetReal of slot outputs only is one
    item lookup instead of a getter call per variable."""

    #: the values of the Real outputs declared with a ``slot`` (kept current by the subclass)
    real_slots: Sequence[float] = ()

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._specs: dict[str, VariableSpec] = {}
        self._slots: dict[int, int] = {}  # value reference -> slot of a slot output
        self.error_count = 0
        self._status_channel = embedded.status_channel(self.resources)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for hook in _GUARDED_HOOKS:
            function = cls.__dict__.get(hook)
            if function is not None and not getattr(function, "_fmi_guarded", False):
                fallback = (lambda args: True) if hook == "do_step" else (lambda args: None)
                if hook == "exit_initialization_mode":
                    function = _locking_fixed_parameters(function)
                setattr(cls, hook, _guard(hook, function, fallback))

    # -- guarded value access -------------------------------------------------------------
    def _set_real(self, vrs: list[int], values: list[float]) -> None:
        """Every value checked (finite, in range: :meth:`check_finite`, :meth:`check_range`), then set.

        The setters and checks of the Real variables are looked up once (a master sets the inputs every
        step); anything unusual (a value reference that is not a Real, a value that is not a number, a
        value the checks refuse) takes the general path, which names the problem."""
        cached = self.__dict__.get("_real_setters")
        if cached is None or cached[1] != len(self.vars):  # (re)built when variables were registered
            cached = self._real_setters = ({vr: (var.setter, *self._finite_bounds(var)) for vr, var in self.vars.items()
                                            if isinstance(var, Real)}, len(self.vars))
        plan = cached[0]
        try:
            items = [plan[vr] for vr in vrs]
            if len(items) != len(values):
                raise TypeError
            for (_, lo, hi), value in zip(items, values):
                if not lo <= value <= hi:  # NaN, +-inf and values out of range fail (lo, hi are finite)
                    raise TypeError
        except (KeyError, TypeError):
            return self._set_real_checked(vrs, values)
        for (setter, _, _), value in zip(items, values):
            setter(value)

    def _finite_bounds(self, var: Any) -> tuple[float, float]:
        """[lo, hi] a value set on ``var`` passes the fast check in: the declared range (each end at most the
        largest finite float, so that NaN and +-inf fail too); [-inf, inf] if not checked (not an input or
        parameter: only NaN takes the general path, which sets it as well)."""
        bounds = self._bounds(var)
        if bounds is None:
            return -math.inf, math.inf
        lo, hi = bounds
        return (-sys.float_info.max if lo is None else max(float(lo), -sys.float_info.max),
                sys.float_info.max if hi is None else min(float(hi), sys.float_info.max))

    def _bounds(self, var: Any) -> Optional[tuple[Optional[float], Optional[float]]]:
        """(min, max) a set value of ``var`` is checked against (None: not checked, not an input/parameter)."""
        if var.causality not in (Fmi2Causality.input, Fmi2Causality.parameter):
            return None
        spec = self._specs.get(var.name)
        return (None, None) if spec is None else (spec.minimum, spec.maximum)

    def _set_real_checked(self, vrs: list[int], values: list[float]) -> None:
        for vr, value in zip(vrs, values):
            var = self.vars[vr]
            if isinstance(var, Real) and var.causality in (Fmi2Causality.input, Fmi2Causality.parameter):
                self.check_finite(var.name, value)
                self.check_range(var.name, value)
        super().set_real(vrs, values)

    def _set_integer(self, vrs: list[int], values: list[int]) -> None:
        for vr, value in zip(vrs, values):
            self.check_range(self.vars[vr].name, value)
        super().set_integer(vrs, values)

    set_real = _guard("fmi2SetReal", _set_real, lambda args: None)
    set_integer = _guard("fmi2SetInteger", _set_integer, lambda args: None)
    set_boolean = _guard("fmi2SetBoolean", Fmi2Slave.set_boolean, lambda args: None)
    set_string = _guard("fmi2SetString", Fmi2Slave.set_string, lambda args: None)

    def _get_real(self, vrs: list[int]) -> list[float]:
        """Fmi2Slave.get_real with what to read planned once per list of value references (a master reads
        the same outputs every step): slot outputs from :attr:`real_slots`, the others by their getters."""
        plans = self.__dict__.get("_real_plans")
        if plans is None or plans[0] != len(self.vars) or len(plans[1]) > 64:  # (re)planned when variables change
            plans = self._real_plans = (len(self.vars), {})
        key = tuple(vrs)
        plan = plans[1].get(key)
        if plan is None:
            plan = plans[1][key] = self._plan_get_real(key)
        return plan()

    def _plan_get_real(self, vrs: tuple[int, ...]) -> Callable[[], list[float]]:
        real = {vr: var for vr, var in self.vars.items() if isinstance(var, Real)}
        missing = [vr for vr in vrs if vr not in real]
        if missing:
            raise TypeError(f"Variable with valueReference={missing[0]} is not of type Real!")
        if len(vrs) > 1 and all(vr in self._slots for vr in vrs):
            read = operator.itemgetter(*(self._slots[vr] for vr in vrs))
            return lambda: list(read(self.real_slots))
        getters = [real[vr].getter for vr in vrs]
        return lambda: [float(getter()) for getter in getters]

    get_real = _guard("fmi2GetReal", _get_real, lambda args: [math.nan] * len(args[0]))
    get_integer = _guard("fmi2GetInteger", Fmi2Slave.get_integer, lambda args: [0] * len(args[0]))
    get_boolean = _guard("fmi2GetBoolean", Fmi2Slave.get_boolean, lambda args: [False] * len(args[0]))
    get_string = _guard("fmi2GetString", Fmi2Slave.get_string, lambda args: [""] * len(args[0]))

    # -- declaration -------------------------------------------------------------------
    def declare(
        self,
        name: str,
        causality: str,
        description: str,
        *,
        type_: str = "Real",
        variability: Optional[str] = None,
        unit: Optional[str] = None,
        display_unit: Optional[str] = None,
        minimum: Optional[float] = None,
        maximum: Optional[float] = None,
        initial: Optional[str] = None,
        getter: Optional[Callable[[], Any]] = None,
        setter: Optional[Callable[[Any], None]] = None,
        slot: Optional[int] = None,
    ) -> None:
        """Register one variable; the value lives in the attribute ``name`` unless a getter is given, or, for a
        Real output with a ``slot``, in ``self.real_slots[slot]``."""
        if slot is not None:
            if type_ != "Real" or causality != "output" or getter is not None:
                raise ValueError(f"variable {name!r}: a slot is for a Real output without a getter")
            getter = lambda: self.real_slots[slot]  # noqa: E731
        if unit is not None and unit not in UNITS:
            raise ValueError(f"variable {name!r}: unknown unit {unit!r}")
        if display_unit is not None and display_unit not in UNITS[unit][1]:
            raise ValueError(f"variable {name!r}: {display_unit!r} is not a display unit of {unit!r}")
        if variability is None:
            variability = {"parameter": "fixed", "input": "continuous" if type_ == "Real" else "discrete",
                           "output": "continuous" if type_ == "Real" else "discrete"}.get(causality, "continuous")
        kwargs: dict[str, Any] = dict(
            causality=Fmi2Causality[causality],
            variability=Fmi2Variability[variability],
            description=description,
        )
        if initial is not None:
            kwargs["initial"] = Fmi2Initial[initial]
        if getter is not None:
            kwargs["getter"] = getter
        if setter is not None:
            kwargs["setter"] = setter
        var = _TYPES[type_](name, **kwargs)
        self.register_variable(var)
        self._specs[name] = VariableSpec(unit, display_unit, minimum, maximum)
        if slot is not None:
            self._slots[var.value_reference] = slot
        if causality == "parameter" and variability == "fixed" and var.setter is not None:
            var.setter = self._fixed_setter(name, var.setter)

    def _fixed_setter(self, name: str, setter: Callable[[Any], None]) -> Callable[[Any], None]:
        """FMI 2.0: a fixed parameter may not change after initialisation (fmi2Error, named)."""

        def guarded(value: Any) -> None:
            if getattr(self, "_fixed_locked", False):
                message = f"{name} is a fixed parameter: it cannot be set after initialisation (value {value!r})"
                self.log_error(message)
                raise FmuInputError(message)
            setter(value)

        return guarded

    # -- errors ----------------------------------------------------------------------------
    def log_error(self, message: str) -> None:
        """Log an fmi2Error-level message (the caller then returns/raises so the call fails)."""
        self.error_count += 1
        self.log(message, Fmi2Status.error)

    def check_finite(self, name: str, value: float) -> float:
        """Reject NaN/inf values set by the host, naming the variable."""
        value = float(value)
        if not math.isfinite(value):
            self.log_error(f"{name} = {value!r} is not a finite number")
            raise FmuInputError(f"{name} = {value!r} is not a finite number")
        return value

    def check_range(self, name: str, value: float) -> None:
        """Reject a value outside the variable's declared [min, max], naming variable, value and range."""
        spec = self._specs.get(name)
        if spec is None or (spec.minimum is None and spec.maximum is None):
            return
        if (spec.minimum is not None and value < spec.minimum) or (spec.maximum is not None and value > spec.maximum):
            lo = "-inf" if spec.minimum is None else f"{spec.minimum:.17g}"
            hi = "inf" if spec.maximum is None else f"{spec.maximum:.17g}"
            unit = f" {spec.unit}" if spec.unit not in (None, "1") else ""
            message = f"{name} = {value!r} is outside [{lo}, {hi}]{unit}"
            self.log_error(message)
            raise FmuInputError(message)

    # -- modelDescription -----------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] = dict()) -> Element:  # noqa: B006 (pythonfmu signature)
        root = super().to_xml(model_options)
        used = sorted({s.unit for s in self._specs.values() if s.unit is not None})
        if used:
            unit_defs = Element("UnitDefinitions")
            for unit in used:
                base, displays = UNITS[unit]
                u = SubElement(unit_defs, "Unit", {"name": unit})
                SubElement(u, "BaseUnit", {k: str(v) for k, v in base.items()})
                for disp, si_per_display in displays.items():  # FMI: display = factor * value + offset
                    SubElement(u, "DisplayUnit", {"name": disp, "factor": f"{1.0 / si_per_display:.17g}"})
            root.insert(list(root).index(root.find("CoSimulation")) + 1, unit_defs)
        for sv in root.find("ModelVariables"):
            spec = self._specs.get(sv.get("name"))
            integer = sv.find("Integer")
            if spec is not None and integer is not None:
                if spec.minimum is not None:
                    integer.set("min", str(int(spec.minimum)))
                if spec.maximum is not None:
                    integer.set("max", str(int(spec.maximum)))
            typed = sv.find("Real")
            if spec is None or typed is None:
                continue
            if spec.unit is not None:
                typed.set("unit", spec.unit)
            if spec.display_unit is not None:
                typed.set("displayUnit", spec.display_unit)
            if spec.minimum is not None:
                typed.set("min", repr(float(spec.minimum)))
            if spec.maximum is not None:
                typed.set("max", repr(float(spec.maximum)))
        self._rebuild_model_structure(root)
        return root

    @staticmethod
    def _rebuild_model_structure(root: Element) -> None:
        """Outputs and InitialUnknowns as FMI 2.0 section 2.2.8 requires (pythonfmu omits the latter).

        InitialUnknowns are the outputs whose ``initial`` is approx/calculated (default for a
        non-constant output is calculated; initial="exact" outputs are known) and all
        calculatedParameters. Dependencies are not declared (= may depend on all knowns).
        """
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs, initial_unknowns = [], []
        for index, sv in enumerate(root.find("ModelVariables"), start=1):
            causality = sv.get("causality")
            if causality == "output":
                outputs.append(index)
                default = "exact" if sv.get("variability") == "constant" else "calculated"
                if sv.get("initial", default) in ("approx", "calculated"):
                    initial_unknowns.append(index)
            elif causality == "calculatedParameter":
                initial_unknowns.append(index)
        if outputs:
            node = SubElement(structure, "Outputs")
            for i in outputs:
                SubElement(node, "Unknown", {"index": str(i)})
        if initial_unknowns:
            node = SubElement(structure, "InitialUnknowns")
            for i in initial_unknowns:
                SubElement(node, "Unknown", {"index": str(i)})
