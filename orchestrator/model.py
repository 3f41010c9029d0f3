"""The resolved system model: a loaded :class:`~orchestrator.ssp.System` and its FMUs, resolved once.

:func:`resolve` reads every component's modelDescription and turns the document-level names of the
SSD into typed objects: :class:`Variable` (type, causality, value reference, FMU unit, range),
:class:`Link` (a connection with its unit conversion and LinearTransformation folded into one affine
map), :class:`Assignment` (a parameter-set value converted to the FMU unit) and :class:`StopRule`.
Whatever cannot be resolved is listed in ``SystemModel.problems`` (``FILE: element: what is wrong``);
:mod:`orchestrator.validation` checks the resolved model further, :mod:`orchestrator.execution`
runs it, :func:`SystemModel.overrides` resolves user values against it.  Nothing here knows what
the FMUs model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Union

from .errors import OrchestratorError
from .ssp import Connection, ParameterBinding, System, fmu_archive_problems
from .units import Unit, compatible, conversion, unit_from_fmpy

#: SSP connector kind -> FMI causalities it may describe
KIND_CAUSALITIES = {
    "input": ("input",),
    "output": ("output",),
    "parameter": ("parameter",),
    "calculatedParameter": ("calculatedParameter",),
    "inout": (),
}
#: FMI causalities a connection may start from / end at
START_CAUSALITIES = ("output", "calculatedParameter")
END_CAUSALITIES = ("input",)
#: FMI causalities that parameter bindings and overrides may set
SETTABLE_CAUSALITIES = ("parameter", "input")
NUMERIC_TYPES = ("Real", "Integer", "Boolean")
#: FMI 2.0 types a connection may carry (an Enumeration travels as its integer value)
CONNECTION_TYPES = ("Real", "Integer", "Boolean", "Enumeration", "String")
#: FMI 3.0 variable type -> the SSP 1.0 type it is connected and parametrised as (``Variable.type``)
FMI3_KINDS = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
              "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer",
              "Boolean": "Boolean", "String": "String", "Enumeration": "Enumeration", "Binary": "Binary",
              "Clock": "Clock"}
#: value range of each integer type (FMI 2.0 Integer and Enumeration are 32-bit, FMI 3.0 Enumerations 64-bit)
INTEGER_RANGES = {"Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
                  "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1),
                  "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1)}

Overrides = Union[Mapping[str, Any], Iterable[str], None]


@dataclass(frozen=True)
class Variable:
    """One variable of one component's FMU (from its modelDescription)."""

    component: str
    name: str
    type: str
    causality: str
    variability: str
    value_reference: int
    unit: Optional[Unit]  # the FMU's unit (a bare Unit(name) when the FMU does not define it)
    index: int  # 1-based position in ModelVariables (what ModelStructure refers to)
    start: Optional[str] = None
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    items: tuple[tuple[str, int], ...] = ()  # (name, value) of an Enumeration's declared type
    #: the FMU's own type name when it differs from ``type`` (FMI 3.0: Float64, Int32, ...; "" for FMI 2.0)
    fmi_type: str = ""

    @property
    def native_type(self) -> str:
        """The type in the FMU's FMI version (what its get/set functions are named after)."""
        return self.fmi_type or self.type

    def integer_range(self) -> tuple[int, int]:
        """Values an Integer/Enumeration variable can hold (its FMI type's range)."""
        native = self.native_type
        if native == "Enumeration":
            return INTEGER_RANGES["Int64" if self.fmi_type else "Integer"]
        return INTEGER_RANGES.get(native, INTEGER_RANGES["Integer"])

    def enumeration_value(self, text: Any) -> int:
        """An Enumeration value given as an item name (as an .ssv writes it) or as its integer (ValueError)."""
        names = dict(self.items)
        if isinstance(text, str) and text.strip() in names:
            return names[text.strip()]
        value = parse_value("Integer", text)
        if names and value not in names.values():
            raise ValueError
        return value

    @property
    def qualified(self) -> str:
        return f"{self.component}.{self.name}"

    @property
    def unit_name(self) -> Optional[str]:
        return None if self.unit is None else self.unit.name

    @property
    def settable(self) -> bool:
        return self.causality in SETTABLE_CAUSALITIES and self.variability != "constant"

    def range_problem(self, value: Any) -> Optional[str]:
        """Why ``value`` (in the FMU unit) cannot be set, or None: non-finite or outside min/max."""
        if self.type != "Real" and self.type != "Integer":
            return None
        if self.type == "Integer":
            lo, hi = self.integer_range()
            if not lo <= int(value) <= hi:  # ctypes would wrap it silently
                return f"{int(value)} is outside the {self.native_type} range [{lo}, {hi}]"
        v = float(value)
        if not math.isfinite(v):
            return f"{v!r} is not a finite number"
        if (self.minimum is not None and v < self.minimum) or (self.maximum is not None and v > self.maximum):
            lo = "-inf" if self.minimum is None else f"{self.minimum:.17g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:.17g}"
            unit = f" {self.unit_name}" if self.unit_name and self.unit_name != "1" else ""
            return f"{v:.17g} is outside [{lo}, {hi}]{unit}"
        return None


@dataclass
class ComponentModel:
    """A component: its FMU file, modelDescription and variables."""

    name: str
    source: str
    fmu_path: Path
    description: Any  # fmpy ModelDescription
    variables: dict[str, Variable] = field(default_factory=dict)
    #: output name -> names of the inputs it declares a direct dependency on (ModelStructure/Outputs)
    feedthrough: dict[str, list[str]] = field(default_factory=dict)

    @property
    def fmu_name(self) -> str:
        return Path(self.source).name

    @property
    def guid(self) -> str:
        return self.description.guid

    @property
    def model_identifier(self) -> str:
        return self.description.coSimulation.modelIdentifier

    @property
    def fmi_version(self) -> str:
        """``"2.0"`` or ``"3.0"`` (the FMI version family of the FMU)."""
        return "3.0" if str(self.description.fmiVersion).startswith("3.") else "2.0"

    def outputs(self, type_: str) -> list[Variable]:
        """Outputs of one type in modelDescription order."""
        return [v for v in self.variables.values() if v.causality == "output" and v.type == type_]


@dataclass(frozen=True)
class Link:
    """A connection: ``end = factor * start + offset`` (all unit conversions and the transformation folded)."""

    start: Variable
    end: Variable
    factor: float
    offset: float
    label: str


@dataclass(frozen=True)
class Assignment:
    """A start value to set before initialization, in the FMU unit; ``origin`` names where it comes from."""

    variable: Variable
    value: Any
    origin: str


@dataclass(frozen=True)
class StopRule:
    """Stop when ``variable`` > ``threshold`` (Booleans: true, threshold 0.5)."""

    variable: Variable
    threshold: float
    label: str


@dataclass
class SystemModel:
    """A system resolved against its FMUs (see the module docstring)."""

    system: System
    components: dict[str, ComponentModel] = field(default_factory=dict)  # only FMUs that could be read
    links: list[Link] = field(default_factory=list)
    assignments: list[Assignment] = field(default_factory=list)  # system bindings, then component bindings
    stop_rules: list[StopRule] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def split_name(self, qualified: str) -> tuple[Optional[str], str]:
        """Split ``Component.variable`` at the first dot that follows a component name."""
        head, sep, tail = qualified.partition(".")
        if sep and head in self.system.components:
            return head, tail
        return None, qualified

    def unit(self, component: Optional[str], name: Optional[str],
             extra: Optional[Mapping[str, Unit]] = None) -> Optional[Unit]:
        """Resolve a unit name: ``extra`` (.ssv units), the SSD's Units, then the component FMU's UnitDefinitions."""
        if name is None:
            return None
        if extra and name in extra:
            return extra[name]
        if name in self.system.units:
            return self.system.units[name]
        if component is not None and component in self.components:
            for u in self.components[component].description.unitDefinitions:
                if u.name == name:
                    return unit_from_fmpy(u)
        return None

    def connector_unit(self, var: Variable) -> Optional[Unit]:
        """Unit of a connection endpoint: the SSD connector's unit, else the FMU variable's."""
        decl = self.system.components[var.component].connectors.get(var.name)
        u = self.unit(var.component, decl.unit) if decl is not None and decl.unit is not None else None
        return u or var.unit

    def overrides(self, overrides: Overrides) -> list[Assignment]:
        """User values ``COMPONENT.VARIABLE=VALUE`` as assignments; every problem in one OrchestratorError.

        The first line of the error names the first problem (a command line shows it first)."""
        out: list[Assignment] = []
        problems: list[str] = []
        for name, raw in _override_items(overrides, problems):
            where = f"override '{name}'"
            comp, var_name = self.split_name(name)
            if comp is None:
                problems.append(f"{where}: unknown component (known: {', '.join(self.system.components)})")
                continue
            if comp not in self.components:
                problems.append(f"{where}: the FMU of {comp} could not be read")
                continue
            var = self.components[comp].variables.get(var_name)
            if var is None:
                problems.append(f"{where}: variable '{var_name}' not found in {self.components[comp].fmu_name}")
                continue
            if not var.settable:
                problems.append(f"{where}: is a {var.variability} {var.causality}, only parameters and "
                                f"inputs can be overridden")
                continue
            try:
                value = var.enumeration_value(raw) if var.type == "Enumeration" else parse_value(var.type, raw)
            except (TypeError, ValueError):
                problems.append(f"{where}: value '{raw}' is not a valid {var.type}")
                continue
            bad = var.range_problem(value)
            if bad:
                problems.append(f"{where}: {bad}")
                continue
            out.append(Assignment(var, value, where))
        if problems:
            raise OrchestratorError(problems[0] if len(problems) == 1 else
                                    "invalid overrides:\n" + "\n".join(f"  - {p}" for p in problems))
        return out

    def start_values(self, user: Optional[list[Assignment]] = None) -> list[Assignment]:
        """Assignments in the order they are applied: parameter sets, then ``user`` (later ones win)."""
        return list(self.assignments) + list(user or [])


def _override_items(overrides: Overrides, problems: list[str]) -> list[tuple[str, Any]]:
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [(str(k), v) for k, v in overrides.items()]
    if isinstance(overrides, str):
        overrides = [overrides]
    items: list[tuple[str, Any]] = []
    for text in overrides:
        name, sep, value = str(text).partition("=")
        if not sep or not name.strip():
            problems.append(f"override '{text}': expected COMPONENT.VARIABLE=VALUE")
            continue
        items.append((name.strip(), value.strip()))
    return items


def parse_value(type_: str, text: Any) -> Any:
    """Convert a parameter/override value to the Python value for ``type_`` (raises ValueError)."""
    if type_ == "Real":
        if isinstance(text, bool):
            raise ValueError
        value = float(text)
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError
        return value
    if type_ == "Integer":
        if isinstance(text, bool):
            raise ValueError
        if isinstance(text, float):
            if not text.is_integer():
                raise ValueError
            return int(text)
        return int(str(text).strip())
    if type_ == "Boolean":
        if isinstance(text, bool):
            return text
        if isinstance(text, (int, float)) and text in (0, 1):
            return bool(text)
        s = str(text).strip().lower()
        if s in ("true", "1"):
            return True
        if s in ("false", "0"):
            return False
        raise ValueError
    if type_ == "String":
        return str(text)
    raise ValueError


def units_compatible(a: Optional[Unit], b: Optional[Unit]) -> bool:
    """Missing units are compatible with everything; undefined units only with the same name."""
    if a is None or b is None or a.name == b.name:
        return True
    return compatible(a, b)


def affine(a: Optional[Unit], b: Optional[Unit]) -> tuple[float, float]:
    """Map from unit ``a`` to unit ``b`` (identity when either is missing or they are incompatible)."""
    if a is None or b is None or a.name == b.name or not compatible(a, b):
        return 1.0, 0.0
    return conversion(a, b)


def _compose(first: tuple[float, float], then: tuple[float, float]) -> tuple[float, float]:
    """Affine map ``then(first(x))``."""
    return then[0] * first[0], then[0] * first[1] + then[1]


def _float_or_none(x: Any) -> Optional[float]:
    try:
        return None if x is None else float(x)
    except (TypeError, ValueError):
        return None


# -- resolution ------------------------------------------------------------------------------------
#: modelDescriptions read (and validated) by fmpy, by the sha256 of their .fmu: a second load of the same
#: FMU in a process (the supervised run's forked child, a campaign) does not parse it again
_DESCRIPTIONS: dict[str, Any] = {}
_DESCRIPTIONS_KEPT = 64


def _model_description(path: Path) -> Any:
    from fmpy import read_model_description

    from .fmu_cache import _digest

    digest = _digest(path)
    md = _DESCRIPTIONS.get(digest)
    if md is None:
        md = read_model_description(str(path), validate=True)
        if len(_DESCRIPTIONS) >= _DESCRIPTIONS_KEPT:
            _DESCRIPTIONS.pop(next(iter(_DESCRIPTIONS)))
        _DESCRIPTIONS[digest] = md
    return md


def _read_component(system: System, name: str, problems: list[str]) -> Optional[ComponentModel]:
    comp = system.components[name]
    where = f"{system.ssd_file}: Component {name}/source"
    if not comp.fmu_path.is_file():
        problems.append(f"{where}: FMU file '{comp.source}' not found")
        return None
    unsafe = fmu_archive_problems(comp.fmu_path, comp.source)  # before fmpy reads modelDescription.xml
    if unsafe:
        problems += [f"{where}: {p}" for p in unsafe]
        return None
    try:
        md = _model_description(comp.fmu_path)
    except Exception as e:  # fmpy raises plain Exceptions / ValidationError with problems
        detail = "; ".join(getattr(e, "problems", []) or [str(e)])
        problems.append(f"{where}: cannot read modelDescription of '{comp.source}': {detail}")
        return None
    version = str(md.fmiVersion)
    if version.startswith("3."):
        from .fmi3 import unsupported_features

        unsupported = unsupported_features(md)
        if unsupported:
            problems.append(f"{where}: '{comp.source}' (FMI {version}) cannot run in this fixed-step co-simulation "
                            f"master: {'; '.join(unsupported)}")
            return None
    elif version != "2.0":
        problems.append(f"{where}: '{comp.source}' is FMI {version}: only FMI 2.0 and FMI 3.0 are supported")
        return None
    if md.coSimulation is None:
        problems.append(f"{where}: '{comp.source}' does not support co-simulation")
        return None
    units = {u.name: unit_from_fmpy(u) for u in md.unitDefinitions}
    model = ComponentModel(name, comp.source, comp.fmu_path, md)
    index_of = {id(v): i for i, v in enumerate(md.modelVariables, start=1)}
    for v in md.modelVariables:
        unit_name = v.unit if v.unit is not None else (v.declaredType.unit if v.declaredType is not None else None)
        unit = None if unit_name is None else units.get(unit_name, Unit(unit_name))
        lo = v.min if v.min is not None else (v.declaredType.min if v.declaredType is not None else None)
        hi = v.max if v.max is not None else (v.declaredType.max if v.declaredType is not None else None)
        items = tuple((i.name, int(i.value)) for i in v.declaredType.items) \
            if v.type == "Enumeration" and v.declaredType is not None else ()
        kind, fmi_type = (FMI3_KINDS.get(v.type, v.type), v.type) if version.startswith("3.") else (v.type, "")
        model.variables[v.name] = Variable(name, v.name, kind, v.causality, v.variability, v.valueReference,
                                           unit, index_of[id(v)], v.start, _float_or_none(lo), _float_or_none(hi),
                                           items, fmi_type)
    for unknown in md.outputs:
        deps = unknown.dependencies or []
        model.feedthrough[unknown.variable.name] = [d.name for d in deps if d.causality == "input"]
    # the index other modules (contract checks, mission summaries) read
    system.model_descriptions[name] = md
    system.var_index[name] = {v.name: v for v in md.modelVariables}
    return model


def _assignments(model: SystemModel, binding: ParameterBinding, component: Optional[str]) -> list[Assignment]:
    """Values of one parameter binding converted to the FMU units (problems go to ``model.problems``)."""
    problems = model.problems
    out = []
    for p in binding.values:
        name = binding.prefix + p.name
        where = f"{binding.file}: Parameter {p.name}"
        comp, var_name = (component, name) if component is not None else model.split_name(name)
        if comp is None:
            problems.append(f"{where}: no component matches '{name}' (expected COMPONENT.VARIABLE)")
            continue
        if comp not in model.components:
            continue  # FMU problem already reported
        cm = model.components[comp]
        var = cm.variables.get(var_name)
        if var is None:
            problems.append(f"{where}: variable '{var_name}' not found in {cm.fmu_name}")
            continue
        if not var.settable:
            problems.append(f"{where}: '{comp}.{var_name}' is a {var.variability} {var.causality}, "
                            f"only parameters and inputs can be set")
            continue
        if p.type != var.type:
            problems.append(f"{where}: type {p.type} does not match {var.type} variable '{var_name}' of {cm.fmu_name}")
            continue
        try:
            value = var.enumeration_value(p.value) if p.type == "Enumeration" else parse_value(p.type, p.value)
        except (TypeError, ValueError):
            problems.append(f"{where}: value '{p.value}' is not a valid {p.type}")
            continue
        if p.type != "Real" and (p.factor != 1.0 or p.offset != 0.0):
            problems.append(f"{where}: a LinearTransformation of the ParameterMapping needs a Real value")
            continue
        if p.type == "Real" and p.unit is not None and not p.suppress_unit_conversion:
            u_par = model.unit(comp, p.unit, binding.units)
            u_var = var.unit
            if u_par is None:
                problems.append(f"{where}: unit '{p.unit}' is not defined")
                continue
            if not units_compatible(u_par, u_var):
                problems.append(f"{where}: unit '{p.unit}' [{u_par.dimension()}] is incompatible with "
                                f"'{u_var.name}' [{u_var.dimension()}] of {comp}.{var_name}")
                continue
            f, o = affine(u_par, u_var)
            value = f * value + o
        if p.factor != 1.0 or p.offset != 0.0:  # ParameterMapping: in the target's unit, after conversion
            value = p.factor * value + p.offset
        out.append(Assignment(var, value, where))
    return out


def _endpoint(model: SystemModel, conn: Connection, element: Optional[str], connector: str,
              role: str) -> Optional[Variable]:
    system, problems = model.system, model.problems
    where = f"{system.ssd_file}: {conn.label()}"
    if element is None:
        problems.append(f"{where}: {role} on a system connector ('{connector}') is not supported")
        return None
    comp = system.components.get(element)
    if comp is None:
        problems.append(f"{where}: {role} element '{element}' is not a component of system {system.name}")
        return None
    if element not in model.components:
        return None
    var = model.components[element].variables.get(connector)
    if var is None:
        problems.append(f"{where}: connector '{connector}' not found in {model.components[element].fmu_name}")
        return None
    allowed = START_CAUSALITIES if role == "start" else END_CAUSALITIES
    if var.causality not in allowed:
        problems.append(f"{where}: {role} connector '{connector}' is a {var.causality} of "
                        f"{model.components[element].fmu_name}, expected {' or '.join(allowed)}")
        return None
    if var.type not in CONNECTION_TYPES:
        problems.append(f"{where}: {var.type} connections are not supported")
        return None
    return var


def _link(model: SystemModel, conn: Connection, start: Variable, end: Variable) -> Link:
    """Chain: start FMU unit -> start connector unit -> end connector unit (unless suppressUnitConversion)
    -> LinearTransformation (``factor*x + offset``, in the end connector's unit, as SSP 1.0 specifies)
    -> end FMU unit."""
    if start.type != "Real":
        return Link(start, end, 1.0, 0.0, conn.label())
    s_conn, e_conn = model.connector_unit(start), model.connector_unit(end)
    m = affine(start.unit, s_conn)
    if not conn.suppress_unit_conversion:
        m = _compose(m, affine(s_conn, e_conn))
    m = _compose(m, (conn.factor, conn.offset))
    m = _compose(m, affine(e_conn, end.unit))
    return Link(start, end, m[0], m[1], conn.label())


def _resolve_links(model: SystemModel) -> None:
    system, problems = model.system, model.problems
    ends: dict[tuple[str, str], str] = {}
    for conn in system.connections:
        where = f"{system.ssd_file}: {conn.label()}"
        start = _endpoint(model, conn, conn.start_element, conn.start_connector, "start")
        end = _endpoint(model, conn, conn.end_element, conn.end_connector, "end")
        if start is None or end is None:
            continue
        key = (end.component, end.name)
        if key in ends:
            problems.append(f"{where}: input {key[0]}.{key[1]} is already connected ({ends[key]})")
            continue
        ends[key] = conn.label()
        if start.type != end.type:
            problems.append(f"{where}: type mismatch: {start.type} output to {end.type} input")
            continue
        if start.type == "Enumeration" and start.items and end.items and start.items != end.items:
            problems.append(f"{where}: Enumeration items differ: {dict(start.items)} at the start, "
                            f"{dict(end.items)} at the end")
            continue
        if start.type != "Real" and (conn.factor != 1.0 or conn.offset != 0.0):
            problems.append(f"{where}: LinearTransformation is only valid for Real connections")
        if start.type == "Integer":  # (an Enumeration's values are its items, compared above)
            (lo, hi), (end_lo, end_hi) = start.integer_range(), end.integer_range()
            if lo < end_lo or hi > end_hi:
                problems.append(f"{where}: {start.native_type} output to {end.native_type} input: values outside "
                                f"[{end_lo}, {end_hi}] could not be carried (connect integers of a range the input "
                                f"holds)")
                continue
        if start.type == "Real" and not conn.suppress_unit_conversion:
            u_start, u_end = model.connector_unit(start), model.connector_unit(end)
            if not units_compatible(u_start, u_end):
                problems.append(f"{where}: unit mismatch: '{u_start.name}' [{u_start.dimension()}] cannot be "
                                f"converted to '{u_end.name}' [{u_end.dimension()}]")
                continue
        model.links.append(_link(model, conn, start, end))


def _resolve_stop_rules(model: SystemModel) -> None:
    system, problems = model.system, model.problems
    for sc in system.stop_conditions:
        where = f"{system.ssd_file}: StopCondition {sc.component}.{sc.variable}"
        if sc.component not in system.components:
            problems.append(f"{where}: component '{sc.component}' not found")
            continue
        if sc.component not in model.components:
            continue
        cm = model.components[sc.component]
        var = cm.variables.get(sc.variable)
        if var is None:
            problems.append(f"{where}: variable '{sc.variable}' not found in {cm.fmu_name}")
        elif var.causality != "output" or var.type not in NUMERIC_TYPES:
            problems.append(f"{where}: '{sc.variable}' must be a Boolean, Integer or Real output "
                            f"(is a {var.type} {var.causality})")
        elif var.type == "Boolean" and sc.threshold is not None:
            problems.append(f"{where}: threshold is not allowed for a Boolean variable")
        else:
            threshold = 0.5 if var.type == "Boolean" else (0.0 if sc.threshold is None else sc.threshold)
            label = var.qualified + ("" if var.type == "Boolean" else f" > {threshold:g}")
            model.stop_rules.append(StopRule(var, threshold, label))


def resolve(system: System) -> SystemModel:
    """Resolve ``system`` once (cached on it): components, links, assignments, stop rules, problems."""
    cached = getattr(system, "_resolved_model", None)
    if cached is not None:
        return cached
    model = SystemModel(system, problems=list(system.problems))
    for name in system.components:
        cm = _read_component(system, name, model.problems)
        if cm is not None:
            model.components[name] = cm
    _check_connectors(model)
    _resolve_links(model)
    for b in system.bindings:
        model.assignments += _assignments(model, b, None)
    for comp in system.components.values():
        for b in comp.bindings:
            model.assignments += _assignments(model, b, comp.name)
    _resolve_stop_rules(model)
    system._resolved_model = model  # type: ignore[attr-defined]
    return model


def _check_connectors(model: SystemModel) -> None:
    """Each declared SSD connector exists in its FMU with a matching type, causality and unit."""
    system, problems = model.system, model.problems
    for comp in system.components.values():
        cm = model.components.get(comp.name)
        if cm is None:
            continue
        for c in comp.connectors.values():
            where = f"{system.ssd_file}: Component {comp.name}/Connector {c.name}"
            var = cm.variables.get(c.name)
            if var is None:
                problems.append(f"{where}: variable '{c.name}' not found in {cm.fmu_name}")
                continue
            if c.type is not None and c.type != var.type:
                problems.append(f"{where}: type {c.type} does not match {var.type} variable in {cm.fmu_name}")
            if var.causality not in KIND_CAUSALITIES.get(c.kind, ()):
                problems.append(f"{where}: kind '{c.kind}' does not match causality '{var.causality}' in {cm.fmu_name}")
            if c.enumeration is not None and var.type == "Enumeration":
                declared = system.enumerations.get(c.enumeration)
                if declared is None:
                    problems.append(f"{where}: Enumeration '{c.enumeration}' is not declared in the SSD's Enumerations")
                elif var.items and declared != dict(var.items):
                    problems.append(f"{where}: Enumeration '{c.enumeration}' {declared} does not match the items "
                                    f"{dict(var.items)} of '{c.name}' in {cm.fmu_name}")
            if c.unit is not None:
                u_conn = model.unit(comp.name, c.unit)
                u_var = var.unit
                if u_conn is None:
                    problems.append(f"{where}: unit '{c.unit}' is not defined in the SSD Units or in {cm.fmu_name}")
                elif not units_compatible(u_conn, u_var):
                    problems.append(f"{where}: unit '{c.unit}' [{u_conn.dimension()}] is incompatible with "
                                    f"unit '{u_var.name}' [{u_var.dimension()}] in {cm.fmu_name}")
