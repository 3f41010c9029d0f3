"""Build the C guidance computer as co-simulation FMUs: ``GuidanceC.fmu`` (FMI 2.0) and ``GuidanceC3.fmu``
(FMI 3.0), the same variables and law behind either interface.

API::

    from boostsim.build_c import build_c_fmu, build_c3_fmu
    fmu = build_c_fmu(Path("build"), cc=None)        # -> build/GuidanceC.fmu
    fmu3 = build_c3_fmu(Path("build"))               # -> build/GuidanceC3.fmu

or ``python -m boostsim.build_c [OUT_DIR] [--cc CC] [--table SSV] [--fmi3]``. (The build chain lives in
``boostsim/``: :mod:`boostsim.build` the Python FMUs, this module the C FMUs, :mod:`boostsim.ssp_package`
the .ssp; the sources under ``fmus/`` import none of it.)

What it does (self-contained: needs a C compiler, fmpy for the FMI headers and validation, numpy for the
table module); one build, :func:`_build`, for both FMI versions (:class:`FmiVersion` says what differs):

1. the variables (:func:`variables`) -- the guidance interface of ``fmus/guidance/guidance_fmu.py``
   (inputs h, V_i, gamma_i, V_e, gamma_e, m, q, h_dot, V_i_dot; outputs theta_T, throttle,
   cutoff, phase, h_des, hp_des, plus hp and delta_theta), the law's parameters (same names as
   the Python guidance: v_final, h_star, k1, k2, theta_min, theta_max, theta_rate_max,
   slope_from_model) and the table parameters ``table_n``, ``table_{x,theta,throttle,h,hp,vdot}_k``
   whose start values are the table of
   ``ssp/guidance_c_table.ssv`` (or ``table=``);
2. ``modelDescription.xml`` from them (units and display units of :mod:`fmus.common.units`), with a
   GUID / instantiation token that is a hash of its content, and ``gc_model.h`` (value references,
   names, start values, the GUID) for the C sources -- one source of truth for both;
3. ``cc -shared -fPIC -O2 -s -fvisibility=hidden -I<gen> -I<fmpy>/c-code <adapter> guidance_law.c gc_fmu.c
   -lm`` (the adapter ``guidance_c.c`` or ``guidance_c3.c``) into ``binaries/<platform>/<id>.so`` (the FMI
   headers are used from fmpy's package at build time and never copied into the repository);
4. a deterministic zip (sorted entries, fixed timestamps and permissions): with equal sources,
   table, compiler and ``timestamp``/``SOURCE_DATE_EPOCH`` (or neither: then no
   generationDateAndTime is written) two builds are byte-identical;
5. ``fmpy.validation.validate_fmu`` must report nothing (else :class:`CBuildError`).
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Union
from xml.sax.saxutils import quoteattr

REPO = Path(__file__).resolve().parents[1]
HERE = REPO / "fmus" / "guidance_c"  # the C sources
if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(REPO))

from boostsim.build import fmi_headers_dir, write_zip  # noqa: E402  (shared build chain)
from fmus.common.units import UNITS  # noqa: E402
from fmus.guidance_c.make_table import CURVES, TABLE_SIZE, read_ssv  # noqa: E402

__all__ = ["CBuildError", "FmiVersion", "FMI2", "FMI3", "build_c_fmu", "build_c3_fmu", "variables",
           "model_description", "model_description3", "MODEL_IDENTIFIER", "MODEL_IDENTIFIER3", "SOURCE", "SOURCE3",
           "SHARED_SOURCES", "DEFAULT_TABLE", "TABLE_SIZE"]

#: what both FMUs compile besides their adapter: the law (guidance_law.c/.h) and the FMU part the FMI 2.0 and
#: 3.0 adapters share (gc_fmu.c/.h)
SHARED_SOURCES = (HERE / "guidance_law.c", HERE / "guidance_law.h", HERE / "gc_fmu.c", HERE / "gc_fmu.h")
DEFAULT_TABLE = REPO / "ssp" / "guidance_c_table.ssv"
FT = 0.3048
DEG = math.pi / 180.0

PathLike = Union[str, os.PathLike]


@dataclass(frozen=True)
class FmiVersion:
    """What the FMI 2.0 and the FMI 3.0 build of the C guidance do differently."""

    version: str  # fmiVersion
    identifier: str  # modelName, modelIdentifier and the binary's name
    source: Path  # the adapter, compiled with SHARED_SOURCES
    platform: str  # binaries/<platform>/
    token_attribute: str  # the modelDescription's attribute holding the GUID
    title: str  # start of the model's description
    root_attributes: str  # of <fmiModelDescription>, after variableNamingConvention
    capabilities: str  # of <CoSimulation>, after needsExecutionTool

    @property
    def fmi3(self) -> bool:
        return self.version == "3.0"


FMI2 = FmiVersion(
    "2.0", "GuidanceC", HERE / "guidance_c.c", "linux64", "guid", "Guidance computer in C",
    ' numberOfEventIndicators="0"',
    'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0"'
    ' canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"'
    ' canNotUseMemoryManagementFunctions="false" canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
    ' providesDirectionalDerivative="false"')
#: GuidanceC3.fmu: the same variables and law against the FMI 3.0 headers
FMI3 = FmiVersion(
    "3.0", "GuidanceC3", HERE / "guidance_c3.c", "x86_64-linux", "instantiationToken",
    "Guidance computer in C (FMI 3.0)", "",
    'canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true"'
    ' providesDirectionalDerivatives="false" providesAdjointDerivatives="false"'
    ' canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" hasEventMode="false"'
    ' providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"')
MODEL_IDENTIFIER, SOURCE = FMI2.identifier, FMI2.source
MODEL_IDENTIFIER3, SOURCE3 = FMI3.identifier, FMI3.source
#: FMI 3.0 type of each FMI 2.0 type of :func:`variables`
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


class CBuildError(RuntimeError):
    """GuidanceC.fmu could not be built or does not validate."""


@dataclass(frozen=True)
class Var:
    name: str
    type: str  # Real, Integer, Boolean
    causality: str  # input, parameter, output
    description: str
    unit: Optional[str] = None
    display_unit: Optional[str] = None
    start: Optional[float] = None  # None for outputs (initial="calculated")
    minimum: Optional[float] = None
    maximum: Optional[float] = None


#: navigation inputs (same names, units and order as the Python guidance's INPUTS)
INPUTS = (
    ("h", "m", "ft", "Altitude above the spherical Earth (navigation, required)"),
    ("V_i", "m/s", "ft/s", "Inertial speed (navigation, required; abscissa of the tables)"),
    ("gamma_i", "rad", "deg", "Inertial flight-path angle (navigation, required; not used by this law)"),
    ("V_e", "m/s", "ft/s", "Earth-relative speed (navigation, required; not used by this law)"),
    ("gamma_e", "rad", "deg", "Earth-relative flight-path angle (navigation, required; not used by this law)"),
    ("m", "kg", "slug", "Vehicle mass (navigation, required; not used by this law)"),
    ("q", "Pa", "psf", "Dynamic pressure (navigation, required; not used by this law: the q limit is in the "
                       "tabulated throttle)"),
    ("h_dot", "m/s", "ft/s", "Rate of climb dh/dt (navigation, required)"),
    ("V_i_dot", "m/s2", "ft/s2", "Acceleration along the inertial flight path dV_i/dt (navigation, required)"),
)

#: law parameters: (name, unit, display unit, start, description) -- names as in the Python guidance
PARAMETERS = (
    ("v_final", "m/s", "ft/s", 26_000.0 * FT, "Target inertial speed V_f (cutoff when reached)"),
    ("h_star", "m", "ft", 200_000.0 * FT, "Altitude h* where the terminal phase (Eq. 26 feedback) begins"),
    ("k1", "rad/m", "rad/ft", -5e-5 / FT, "PD gain K1 on the altitude error h - h_table(V_i), Eq. (26)"),
    ("k2", "rad/s", None, -0.175, "PD gain K2 on the slope error h' - h'_table(V_i) (h' in s), Eq. (26)"),
    ("theta_min", "rad", "deg", -11.5 * DEG, "Lower gimbal limit"),
    ("theta_max", "rad", "deg", 74.5 * DEG, "Upper gimbal limit"),
    ("theta_rate_max", "rad/s", "deg/s", 10.0 * DEG, "Largest rate of the theta_T command (0 = unbounded, the paper)"),
)
#: Boolean law parameters: (name, start, description)
BOOLEAN_PARAMETERS = (
    ("slope_from_model", True, "Eq. (26) slope h' = h_dot / V_dot with V_dot the table's vdot_table(V_i), the "
                               "nominal's acceleration (false: h_dot / measured V_i_dot, the paper)"),
)

#: Real outputs
OUTPUTS = (
    ("theta_T", "rad", "deg", "Thrust gimbal angle command above the local horizontal (clamped to "
                              "[theta_min, theta_max]; held after cutoff)"),
    ("throttle", "1", None, "Throttle command: table value in the initial phase, 1 in the terminal phase, "
                            "0 after cutoff"),
    ("h_des", "m", "ft", "Reference altitude h_table(V_i) at the current V_i"),
    ("hp_des", "s", None, "Reference slope h'_table(V_i) = dh/dV_i at the current V_i"),
    ("hp", "s", None, "Slope h' of Eq. (26): h_dot / vdot_table(V_i) (slope_from_model) or h_dot / V_i_dot "
                      "(0 when the divisor is <= 1e-6 m/s2)"),
    ("delta_theta", "rad", "deg", "Eq. (26) correction K1 (h - h_des) + K2 (h' - hp_des) before clamping "
                                  "(0 outside the terminal phase)"),
)


def _table_defaults(table: Union[None, PathLike, Mapping[str, float]]) -> dict[str, float]:
    if table is None:
        table = DEFAULT_TABLE
    if isinstance(table, Mapping):
        values = dict(table)
    else:
        path = Path(table)
        if not path.is_file():
            raise CBuildError(f"table parameter set {path} not found (generate it with fmus/guidance_c/make_table.py)")
        values = read_ssv(path)
    names = ["table_n"] + [f"{CURVES[c][0]}_{k}" for c in CURVES for k in range(TABLE_SIZE)]
    missing = [n for n in names if n not in values]
    if missing:
        raise CBuildError(f"table lacks {len(missing)} parameters, e.g. {', '.join(missing[:3])}")
    bad = [n for n in names if not math.isfinite(values[n])]
    if bad:
        raise CBuildError(f"table values not finite: {', '.join(bad[:3])}")
    return {n: values[n] for n in names}


#: physical ranges (SI) of the inputs and parameters that physics bounds, as the Python guidance
#: declares them; the FMU rejects a value outside with fmi2Error naming variable, value and range
RANGES: dict[str, tuple[Optional[float], Optional[float]]] = {
    "V_i": (0.0, None), "V_e": (0.0, None), "m": (0.0, None), "q": (0.0, None),
    "gamma_i": (-math.pi / 2, math.pi / 2), "gamma_e": (-math.pi / 2, math.pi / 2),
    "v_final": (0.0, None), "h_star": (0.0, None), "theta_rate_max": (0.0, None),
    "theta_min": (-math.pi / 2, math.pi / 2), "theta_max": (-math.pi / 2, math.pi / 2),
}


def variables(table: Union[None, PathLike, Mapping[str, float]] = None) -> list[Var]:
    """All variables in modelDescription order (value references are per type, in this order)."""
    t = _table_defaults(table)
    none = (None, None)
    out = [Var(n, "Real", "input", d, u, du, 0.0, *RANGES.get(n, none)) for n, u, du, d in INPUTS]
    out += [Var(n, "Real", "parameter", d, u, du, s, *RANGES.get(n, none)) for n, u, du, s, d in PARAMETERS]
    out += [Var(n, "Boolean", "parameter", d, start=s) for n, s, d in BOOLEAN_PARAMETERS]
    out.append(Var("table_n", "Integer", "parameter", f"Number of table knots in use (2..{TABLE_SIZE}); "
                   "knots beyond are ignored", start=int(t["table_n"]), minimum=2, maximum=TABLE_SIZE))
    units = {"x": ("m/s", "ft/s"), "theta": ("rad", "deg"), "throttle": ("1", None), "h": ("m", "ft"),
             "hp": ("s", None), "vdot": ("m/s2", "ft/s2")}
    for curve, (prefix, _, _, desc, _) in CURVES.items():
        unit, disp = units[curve]
        lim = (0.0, 1.0) if curve == "throttle" else (None, None)
        for k in range(TABLE_SIZE):
            out.append(Var(f"{prefix}_{k}", "Real", "parameter", f"Table knot {k}: {desc}", unit, disp,
                           t[f"{prefix}_{k}"], *lim))
    out += [Var(n, "Real", "output", d, u, du) for n, u, du, d in OUTPUTS]
    out.append(Var("phase", "Integer", "output", "Guidance phase: 1 initial (open-loop table), 3 terminal "
                   "(Eq. 26 feedback, latched once h >= h_star), 4 cutoff"))
    out.append(Var("cutoff", "Boolean", "output", "True once V_i >= v_final (latched): throttle 0, the system stops"))
    return out


def _value_references(vars_: list[Var]) -> dict[str, int]:
    """FMI 2.0 value references: per type, in :func:`variables` order."""
    counters: dict[str, int] = {}
    refs = {}
    for v in vars_:
        refs[v.name] = counters.get(v.type, 0)
        counters[v.type] = refs[v.name] + 1
    return refs


def value_references3(vars_: list[Var]) -> dict[str, int]:
    """FMI 3.0 value references (unique over all types): Float64 k -> k, Int32 k -> n_Real + k, Boolean k ->
    n_Real + n_Integer + k (guidance_c3.c maps them back); ``time`` (the independent variable) after them."""
    refs = _value_references(vars_)
    n = {t: sum(v.type == t for v in vars_) for t in FMI3_TYPES}
    base = {"Real": 0, "Integer": n["Real"], "Boolean": n["Real"] + n["Integer"]}
    out = {v.name: base[v.type] + refs[v.name] for v in vars_}
    out["time"] = sum(n.values())
    return out


def _num(x: float) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _date(timestamp: Optional[_dt.datetime]) -> Optional[str]:
    if timestamp is None and os.environ.get("SOURCE_DATE_EPOCH"):
        timestamp = _dt.datetime.fromtimestamp(int(os.environ["SOURCE_DATE_EPOCH"]), _dt.timezone.utc)
    if timestamp is None:
        return None
    if timestamp.tzinfo is None:
        timestamp = timestamp.replace(tzinfo=_dt.timezone.utc)
    return timestamp.astimezone(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _unit_definitions(vars_: list[Var]) -> list[str]:
    """The units the variables use (FMI: display = factor * value + offset)."""
    lines = ["  <UnitDefinitions>"]
    for unit in sorted({v.unit for v in vars_ if v.unit}):
        base, displays = UNITS[unit]
        attrs = "".join(f' {k}="{e}"' for k, e in base.items())
        if not displays:
            lines.append(f'    <Unit name="{unit}"><BaseUnit{attrs}/></Unit>')
            continue
        lines.append(f'    <Unit name="{unit}">')
        lines.append(f"      <BaseUnit{attrs}/>")
        for name, si_per_display in displays.items():
            lines.append(f'      <DisplayUnit name="{name}" factor="{_num(1.0 / si_per_display)}"/>')
        lines.append("    </Unit>")
    return lines + ["  </UnitDefinitions>"]


LOG_CATEGORIES = [
    "  <LogCategories>",
    '    <Category name="logEvents" description="Phase changes: terminal phase, cutoff (when logging is on)"/>',
    '    <Category name="logStatusWarning" description="Warnings (always reported)"/>',
    '    <Category name="logStatusError" description="Errors: invalid values, wrong call sequence (always '
    'reported)"/>',
    '    <Category name="logAll" description="All messages"/>',
    "  </LogCategories>",
]


def _variable_attributes(v: Var) -> tuple[str, str]:
    """A variable's causality, variability and initial; its typed attributes (start first, for reading)."""
    if v.causality == "input":
        attrs = f'causality="input" variability="{"continuous" if v.type == "Real" else "discrete"}"'
    elif v.causality == "parameter":
        attrs = 'causality="parameter" variability="fixed" initial="exact"'
    else:
        attrs = f'causality="output" variability="{"continuous" if v.type == "Real" else "discrete"}" ' \
                'initial="calculated"'
    typed = []
    if v.start is not None:
        typed.append(f'start="{_num(v.start) if v.type != "Boolean" else _num(bool(v.start))}"')
    if v.unit:
        typed.append(f'unit="{v.unit}"')
    if v.display_unit:
        typed.append(f'displayUnit="{v.display_unit}"')
    if v.minimum is not None:
        typed.append(f'min="{_num(v.minimum)}"')
    if v.maximum is not None:
        typed.append(f'max="{_num(v.maximum)}"')
    return attrs, " ".join(typed)


def _model_description(fmi: FmiVersion, vars_: list[Var], token: str = "", date: Optional[str] = None) -> str:
    """modelDescription.xml of ``fmi``'s FMU (``token=""`` and no date: the canonical form hashed into the token)."""
    refs = value_references3(vars_) if fmi.fmi3 else _value_references(vars_)
    date_attr = f'\n    generationDateAndTime="{date}"' if date else ""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="{fmi.version}" modelName="{fmi.identifier}" '
        f'{fmi.token_attribute}="{token}"',
        f'    description="{fmi.title}: tabulated open-loop pitch/throttle program in V_i and the terminal-phase PD '
        'law of Eq. (26)"',
        '    author="boostsim" version="1.0" generationTool="boostsim (boostsim/build_c.py)"' + date_attr,
        f'    variableNamingConvention="structured"{fmi.root_attributes}>',
        f'  <CoSimulation modelIdentifier="{fmi.identifier}" needsExecutionTool="false" {fmi.capabilities}/>',
        *_unit_definitions(vars_),
        *LOG_CATEGORIES,
        '  <DefaultExperiment startTime="0" stopTime="400" stepSize="0.1"/>',
        "  <ModelVariables>",
    ]
    outputs = [v for v in vars_ if v.causality == "output"]
    if fmi.fmi3:
        lines.append(f'    <Float64 name="time" valueReference="{refs["time"]}" causality="independent" '
                     'variability="continuous" description="Simulation time" unit="s"/>')
        for v in vars_:  # one element holds both kinds of attributes
            attrs, typed = _variable_attributes(v)
            lines.append(f'    <{FMI3_TYPES[v.type]} name="{v.name}" valueReference="{refs[v.name]}" '
                         f'description={quoteattr(v.description)} {attrs}{" " if typed else ""}{typed}/>')
        structure = [f'    <{kind} valueReference="{refs[v.name]}"/>' for kind in ("Output", "InitialUnknown")
                     for v in outputs]
    else:
        for i, v in enumerate(vars_, start=1):
            attrs, typed = _variable_attributes(v)
            lines += [f"    <!-- index {i} -->",
                      f'    <ScalarVariable name="{v.name}" valueReference="{refs[v.name]}" '
                      f'description={quoteattr(v.description)} {attrs}>',
                      f"      <{v.type}{' ' if typed else ''}{typed}/>",
                      "    </ScalarVariable>"]
        index = {v.name: i for i, v in enumerate(vars_, start=1)}
        structure = [line for kind in ("Outputs", "InitialUnknowns")
                     for line in (f"    <{kind}>", *(f'      <Unknown index="{index[v.name]}"/>' for v in outputs),
                                  f"    </{kind}>")]
    lines += ["  </ModelVariables>", "  <ModelStructure>", *structure, "  </ModelStructure>",
              "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def model_description(vars_: list[Var], guid: str = "", date: Optional[str] = None) -> str:
    """FMI 2.0 modelDescription.xml of GuidanceC (``guid=""`` and no date: the form hashed into the GUID)."""
    return _model_description(FMI2, vars_, guid, date)


def model_description3(vars_: list[Var], token: str = "", date: Optional[str] = None) -> str:
    """FMI 3.0 modelDescription.xml of GuidanceC3 (``token=""`` and no date: the form hashed into the token)."""
    return _model_description(FMI3, vars_, token, date)


def _token(fmi: FmiVersion, vars_: list[Var]) -> str:
    """The GUID / instantiation token: a hash of the canonical modelDescription."""
    digest = hashlib.sha256(_model_description(fmi, vars_).encode()).digest()
    return "{" + str(uuid.UUID(bytes=digest[:16], version=5)) + "}"


def c_header(vars_: list[Var], guid: str) -> str:
    """``gc_model.h``: the variable table of :func:`variables` for ``guidance_c.c``."""
    refs = _value_references(vars_)
    causality = {"input": "GC_INPUT", "parameter": "GC_PARAMETER", "output": "GC_OUTPUT"}
    out = ["/* Generated by boostsim/build_c.py -- do not edit. */",
           "#ifndef GC_MODEL_H", "#define GC_MODEL_H", "", "#include <math.h>", "",
           f'#define GC_GUID "{guid}"', f"#define GC_N {TABLE_SIZE}",
           "#define GC_INPUT 0", "#define GC_PARAMETER 1", "#define GC_OUTPUT 2", ""]
    # plain C types: the header serves the FMI 2.0 and the FMI 3.0 build (guidance_law.h)
    for type_, tag, ctype in (("Real", "R", "double"), ("Integer", "I", "int"), ("Boolean", "B", "int")):
        vs = [v for v in vars_ if v.type == type_]
        out.append(f"#define GC_N{tag} {len(vs)}")
        for v in vs:
            if v.name.startswith("table_") and not v.name.endswith("_0") and v.name != "table_n":
                continue
            macro = v.name[:-2] if v.name.startswith("table_") and v.name.endswith("_0") else v.name
            out.append(f"#define GC_{tag}_{macro} {refs[v.name]}")

        def start(v: Var) -> str:
            if v.start is None:
                return "0"
            if type_ == "Real":
                return _num(float(v.start)) if "." in _num(float(v.start)) or "e" in _num(float(v.start)) \
                    else _num(float(v.start)) + ".0"
            return str(int(v.start))

        out.append(f"static const {ctype} GC_{type_.upper()}_START[GC_N{tag}] = {{")
        out += [f"    {start(v)}, /* {v.name} */" for v in vs]
        out.append("};")
        out.append(f"static const char *const GC_{type_.upper()}_NAMES[GC_N{tag}] = {{")
        out += [f'    "{v.name}",' for v in vs]
        out.append("};")
        out.append(f"static const unsigned char GC_{type_.upper()}_CAUSALITY[GC_N{tag}] = {{")
        out += [f"    {causality[v.causality]}, /* {v.name} */" for v in vs]
        out.append("};")
        if type_ == "Real":  # the declared min/max, checked by every setter
            def bound(x: Optional[float], missing: str) -> str:
                return missing if x is None else repr(float(x))

            out.append("static const double GC_REAL_MIN[GC_NR] = {")
            out += [f"    {bound(v.minimum, '-HUGE_VAL')}, /* {v.name} */" for v in vs]
            out.append("};")
            out.append("static const double GC_REAL_MAX[GC_NR] = {")
            out += [f"    {bound(v.maximum, 'HUGE_VAL')}, /* {v.name} */" for v in vs]
            out.append("};")
            out.append("static const char *const GC_REAL_UNITS[GC_NR] = {")
            out += [f'    "{v.unit or "1"}",' for v in vs]
            out.append("};")
        out.append("")
    # the table blocks must be contiguous runs of GC_N value references
    for prefix in (c[0] for c in CURVES.values()):
        first = refs[f"{prefix}_0"]
        if any(refs[f"{prefix}_{k}"] != first + k for k in range(TABLE_SIZE)):
            raise CBuildError(f"{prefix}_k value references are not contiguous")
    out.append("#endif")
    return "\n".join(out) + "\n"


def _compiler(cc: Optional[str]) -> str:
    compiler = cc or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not compiler:
        raise CBuildError("a C compiler is needed to build GuidanceC.fmu: install gcc or set CC")
    return compiler


def _compile(compiler: str, source: Path, identifier: str, header: str) -> bytes:
    """``source`` + :data:`SHARED_SOURCES` with ``gc_model.h`` = ``header`` into a shared library (its bytes)."""
    with tempfile.TemporaryDirectory(prefix="boostsim_guidance_c_") as tmp:
        tmpdir = Path(tmp)
        (tmpdir / "gc_model.h").write_text(header)
        for f in (source, *SHARED_SOURCES):
            shutil.copyfile(f, tmpdir / f.name)
        cmd = [compiler, "-shared", "-fPIC", "-O2", "-s", "-std=c99", "-fvisibility=hidden", "-Wall", "-Wextra",
               "-Wno-unused-parameter", "-I.", f"-I{fmi_headers_dir()}", "-o", f"{identifier}.so",
               source.name, *(f.name for f in SHARED_SOURCES if f.suffix == ".c"), "-lm"]
        proc = subprocess.run(cmd, cwd=tmpdir, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CBuildError(f"compiling {identifier} failed ({' '.join(cmd)}):\n{proc.stderr}")
        if proc.stderr.strip():
            print(proc.stderr, file=sys.stderr)
        return (tmpdir / f"{identifier}.so").read_bytes()


def _build(fmi: FmiVersion, out_dir: PathLike, cc: Optional[str],
           table: Union[None, PathLike, Mapping[str, float]], timestamp: Optional[_dt.datetime], strict: bool) -> Path:
    """Compile ``fmi``'s adapter with :data:`SHARED_SOURCES` and write ``out_dir/<identifier>.fmu``."""
    if not (sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")):
        raise CBuildError(f"{fmi.identifier}.fmu is built for {fmi.platform} only "
                          f"(this is {sys.platform}/{platform.machine()})")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    vars_ = variables(table)
    token = _token(fmi, vars_)
    md = _model_description(fmi, vars_, token, _date(timestamp))
    binary = _compile(_compiler(cc), fmi.source, fmi.identifier, c_header(vars_, token))
    fmu = out_dir / f"{fmi.identifier}.fmu"
    write_zip(fmu, {"modelDescription.xml": md.encode("utf-8"),
                     f"binaries/{fmi.platform}/{fmi.identifier}.so": binary})
    if strict:
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(fmu))
        if problems:
            raise CBuildError(f"{fmu} does not validate:\n" + "\n".join(problems))
    return fmu


def build_c_fmu(out_dir: PathLike, cc: Optional[str] = None, *,
                table: Union[None, PathLike, Mapping[str, float]] = None,
                timestamp: Optional[_dt.datetime] = None, strict: bool = True) -> Path:
    """Compile ``guidance_c.c`` (FMI 2.0) and write ``out_dir/GuidanceC.fmu``.

    Args:
        out_dir: destination folder (created).
        cc: C compiler (default ``$CC``, else ``cc``/``gcc`` on PATH).
        table: start values of the table parameters: an .ssv file, or a mapping name -> SI value
            (default ``ssp/guidance_c_table.ssv``).
        timestamp: ``generationDateAndTime`` (default ``SOURCE_DATE_EPOCH``; none if unset).
        strict: raise :class:`CBuildError` if fmpy's validation reports problems.

    Returns:
        Path of the FMU.
    """
    return _build(FMI2, out_dir, cc, table, timestamp, strict)


def build_c3_fmu(out_dir: PathLike, cc: Optional[str] = None, *,
                 table: Union[None, PathLike, Mapping[str, float]] = None,
                 timestamp: Optional[_dt.datetime] = None, strict: bool = True) -> Path:
    """Compile ``guidance_c3.c`` (FMI 3.0) and write ``out_dir/GuidanceC3.fmu``; arguments as :func:`build_c_fmu`."""
    return _build(FMI3, out_dir, cc, table, timestamp, strict)


def main(argv: Optional[list[str]] = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Build GuidanceC.fmu")
    ap.add_argument("out_dir", nargs="?", type=Path, default=REPO / "build")
    ap.add_argument("--cc", default=None)
    ap.add_argument("--table", type=Path, default=None, help=f"table .ssv (default {DEFAULT_TABLE})")
    ap.add_argument("--fmi3", action="store_true", help="build GuidanceC3.fmu (FMI 3.0) instead")
    args = ap.parse_args(argv)
    try:
        print((build_c3_fmu if args.fmi3 else build_c_fmu)(args.out_dir, args.cc, table=args.table))
    except CBuildError as exc:
        print(f"build: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
