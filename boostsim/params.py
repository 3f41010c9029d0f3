"""Parameters as a person types and reads them: values with units, the parameter list, near misses.

* :func:`convert_overrides`: ``--set Vehicle.thrust="1e6 lbf"`` -> ``Vehicle.thrust=4448221.6152605``
  (the FMU's SI unit), with the unit taken from the FMU's UnitDefinitions (its DisplayUnits) or the
  system's Units; a bare number stays in the FMU's unit. An unknown name gets difflib suggestions.
* :func:`unshared_changes`: a quantity that both truth and guidance carry (the same parameter name
  in ``Vehicle`` and ``Guidance``, e.g. ``thrust``, ``m0``, ``isp``) set in only one of them.
* :func:`parameter_rows`: every parameter of a system with its value (display and SI unit), range,
  description and the parameter set (.ssv) that sets it (``boostsim params``).

FMI 2.0 DisplayUnits convert from the FMU's unit (``display = factor * value + offset``, e.g. deg =
57.29... for rad); :func:`display_units` returns the inverse, the FMU's value of one display unit,
as the SSP ``BaseUnit`` of the system's Units gives the SI value.
"""
from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from typing import Any, Iterable, Optional

#: the components whose parameters of the same name describe the same quantity (truth and on-board model)
SHARED = ("Vehicle", "Guidance")


class ParameterError(ValueError):
    """A ``--set`` or a parameter name a person typed that cannot be used (one line)."""


def near(name: str, candidates: Iterable[str], n: int = 3) -> str:
    """`` (did you mean a, b?)`` for the closest ``candidates`` (difflib), or ''."""
    close = difflib.get_close_matches(name, list(candidates), n=n, cutoff=0.6)
    return f" (did you mean {', '.join(close)}?)" if close else ""


def display_units(model: Any, component: str, unit_name: Optional[str]) -> dict[str, tuple[float, float]]:
    """Units a value of ``component`` in unit ``unit_name`` may be typed in: name -> (factor, offset) to it."""
    from orchestrator.units import compatible, conversion

    if not unit_name:
        return {}
    out = {unit_name: (1.0, 0.0)}
    cm = model.components.get(component)
    if cm is not None:
        for u in cm.description.unitDefinitions:
            if u.name == unit_name:
                for d in u.displayUnits:  # FMI: display = factor * value + offset; here value = f * display + o
                    factor, offset = float(d.factor), float(d.offset or 0.0)
                    out[d.name] = (1.0 / factor, -offset / factor)
    target = model.unit(component, unit_name)
    if target is not None:
        for name, u in model.system.units.items():
            if name not in out and compatible(u, target):
                out[name] = conversion(u, target)
    return out


def _fmt(x: float) -> str:
    """A number without float noise (up to 10 significant digits)."""
    return f"{x:.10g}"


def convert_overrides(system: Any, overrides: Iterable[str]) -> tuple[list[str], list[str]]:
    """``(overrides in the FMUs' units, echo lines)``; raises :class:`ParameterError` for an unknown name or unit."""
    from orchestrator.model import resolve

    model = resolve(system)
    out, echo = [], []
    for text in overrides:
        name, sep, raw = str(text).partition("=")
        name, raw = name.strip(), raw.strip()
        if not sep or not name:
            out.append(text)  # the orchestrator names the malformed override
            continue
        comp, var_name = model.split_name(name)
        if comp is None:
            raise ParameterError(f"override '{name}': unknown component (known: {', '.join(system.components)})"
                                 f"{near(name.partition('.')[0], system.components)}")
        cm = model.components.get(comp)
        var = None if cm is None else cm.variables.get(var_name)
        if cm is not None and var is None:
            settable = [v.name for v in cm.variables.values() if v.settable]
            raise ParameterError(f"override '{name}': variable '{var_name}' not found in {cm.fmu_name}"
                                 f"{near(var_name, settable)} (boostsim params lists the parameters)")
        number, _, unit = raw.partition(" ")
        unit = unit.strip()
        if not unit and var is not None and var.type == "Real":  # "15deg": a known unit without the space
            number, unit = _split_value(raw, display_units(model, comp, var.unit_name))
        if var is None or var.type != "Real" or not unit:
            out.append(f"{name}={raw}")
            if var is not None and var.type == "Real" and var.unit_name not in (None, "1"):
                try:
                    echo.append(f"{name} = {_fmt(float(raw))} {var.unit_name}")
                except ValueError:
                    pass
            continue
        known = display_units(model, comp, var.unit_name)
        if unit not in known:
            hint = f"; it is in {var.unit_name}, also accepts {', '.join(k for k in known if k != var.unit_name)}" \
                if known else "; it has no unit: give a bare number"
            raise ParameterError(f"override '{name}': unknown unit '{unit}'{near(unit, known)}{hint}")
        try:
            x = float(number)
        except ValueError:
            raise ParameterError(f"override '{name}': value '{number}' is not a valid Real") from None
        factor, offset = known[unit]
        si = factor * x + offset
        out.append(f"{name}={si!r}")
        echo.append(f"{name} = {_fmt(x)} {unit} = {_fmt(si)} {var.unit_name}")
    return out, echo


#: a number and the unit right after it, without a space ("15deg", "1.1e6lbf")
_VALUE_WITH_UNIT = re.compile(r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)([A-Za-z%].*)")


def _split_value(raw: str, known: Iterable[str]) -> tuple[str, str]:
    """(number, unit) of a --set value typed without a space, when the unit is one of ``known``;
    else (raw, ''): a bare number (SI), or a value the caller reports as not a number."""
    m = _VALUE_WITH_UNIT.fullmatch(raw.strip())
    if m and m.group(2) in known:
        return m.group(1), m.group(2)
    return raw, ""


def unshared_changes(system: Any, overrides: Iterable[str]) -> list[str]:
    """Warnings for a parameter both ``Vehicle`` and ``Guidance`` carry that is set in only one of them."""
    from orchestrator.model import resolve

    model = resolve(system)
    if not all(c in model.components for c in SHARED):
        return []
    items = [str(o).partition("=") for o in overrides]
    names = [n.strip() for n, _s, _v in items]
    new_values = {n.strip(): v.strip() for n, _s, v in items}
    current = {a.variable.qualified: a.value for a in model.assignments}
    warnings = []
    for name in names:
        comp, var = model.split_name(name)
        if comp not in SHARED:
            continue
        other = SHARED[1 - SHARED.index(comp)]
        mine, theirs = model.components[comp].variables.get(var), model.components[other].variables.get(var)
        if mine is None or theirs is None or theirs.causality != "parameter" or f"{other}.{var}" in names:
            continue
        try:  # the same value as the other component's: nothing differs
            if float(new_values[name]) == float(current.get(theirs.qualified, theirs.start)):
                continue
        except (TypeError, ValueError):
            pass
        warnings.append(f"{name} is changed but {other}.{var} is not: {'the guidance plans with' if other == 'Guidance' else 'the vehicle flies'} "
                        f"the old value (add --set {other}.{var}=... for the same quantity)")
    return warnings


@dataclass
class ParameterRow:
    name: str  # Component.variable
    type: str
    value_si: Any
    unit: str  # the FMU's unit ('' when none)
    display: Optional[str]  # the display value and unit, e.g. "1e+06 lbf"
    range: str
    description: str
    source: str  # the .ssv (or "FMU default")


def parameter_rows(system: Any, pattern: Optional[str] = None) -> list[ParameterRow]:
    """Every parameter of ``system`` (optionally only names containing ``pattern``, case-insensitive)."""
    from orchestrator.model import parse_value, resolve

    model = resolve(system)
    set_by = {}
    for a in model.assignments:
        set_by[a.variable.qualified] = (a.value, a.origin.split(": Parameter")[0])
    rows = []
    for comp, cm in model.components.items():
        descriptions = {v.name: v.description or "" for v in cm.description.modelVariables}
        display_of = {v.name: v.displayUnit for v in cm.description.modelVariables}
        for v in cm.variables.values():
            if v.causality != "parameter" or v.variability == "constant":
                continue
            if pattern and pattern.lower() not in v.qualified.lower():
                continue
            if v.qualified in set_by:
                value, source = set_by[v.qualified]
            else:
                try:
                    value = None if v.start is None else parse_value(v.type, v.start)
                except ValueError:
                    value = v.start
                source = "FMU default"
            display = None
            disp = display_of.get(v.name)
            if v.type == "Real" and disp and value is not None:
                factor, offset = display_units(model, comp, v.unit_name).get(disp, (None, None))
                if factor:
                    display = f"{_fmt((float(value) - offset) / factor)} {disp}"
            lo = "" if v.minimum is None else _fmt(v.minimum)
            hi = "" if v.maximum is None else _fmt(v.maximum)
            rng = f"[{lo or '-inf'}, {hi or 'inf'}]" if lo or hi else ""
            shown = _fmt(value) if isinstance(value, float) else str(value)
            rows.append(ParameterRow(v.qualified, v.type, shown, v.unit_name if v.unit_name not in (None, "1") else "",
                                     display, rng, descriptions.get(v.name, ""), source))
    return rows


def paper_units(system: Any) -> dict[str, tuple[str, float, float]]:
    """``{"Component.variable": (display unit, factor, offset)}`` of every output with a display unit."""
    from orchestrator.model import resolve

    model = resolve(system)
    out = {}
    for comp, cm in model.components.items():
        for v in cm.description.modelVariables:
            disp = getattr(v, "displayUnit", None)
            var = cm.variables.get(v.name)
            if not disp or var is None or var.type != "Real":
                continue
            conv = display_units(model, comp, var.unit_name).get(disp)
            if conv and conv[0]:
                out[var.qualified] = (disp, conv[0], conv[1])
    return out


def convert_results(path: Any, units: dict[str, tuple[str, float, float]]) -> int:
    """Rewrite a results file (.csv or .npz) in the display units ``units``; the number of converted columns."""
    import os
    from pathlib import Path

    import numpy as np

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    converted = 0
    if path.suffix == ".csv":
        with open(path, encoding="utf-8") as f:
            header = f.readline().rstrip("\n").split(",")
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=float) if path.stat().st_size > 0 else None
        names = [h.split(" [")[0] for h in header]
        fmts = []
        for j, name in enumerate(names):
            integer = data is not None and data.size and np.all(data[:, j] == np.round(data[:, j])) \
                and name not in units and "[" not in header[j]
            fmts.append("%d" if integer else "%.17g")
            if name in units and data is not None:
                unit, factor, offset = units[name]
                data[:, j] = (data[:, j] - offset) / factor
                header[j] = f"{name} [{unit}]"
                converted += 1
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(",".join(header) + "\n")
            if data is not None and data.size:
                np.savetxt(f, data, delimiter=",", fmt=fmts)
    else:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        signal_names = [k for k in arrays if k not in ("time", "__units__")]
        unit_list = list(arrays["__units__"])
        for i, name in enumerate(signal_names):
            if name in units:
                unit, factor, offset = units[name]
                arrays[name] = (arrays[name] - offset) / factor
                unit_list[i] = unit
                converted += 1
        arrays["__units__"] = np.array(unit_list)
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
    os.replace(tmp, path)
    return converted
