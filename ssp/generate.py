"""Generate (or check) the SSP 1.0 system ``BoostAscent.ssd`` and its parameter sets ``*.ssv``.

Sources of truth:

* the FMU interfaces (variables, causalities, units, descriptions) are read from the
  modelDescriptions of ``Vehicle.fmu``/``Guidance.fmu`` (``--fmu-dir``; default: build both into a
  temporary folder with :func:`boostsim.build.build_python_fmu`, about one second);
* the parameter values are the Python defaults -- :class:`fmus.vehicle.dynamics.VehicleParams` and
  :class:`fmus.guidance.computer.GuidanceSettings` (the current calibration) -- written in the
  paper's English units (the variable's display unit, see :data:`PAPER_UNITS`) with a ``unit``
  attribute; the orchestrator converts them to the FMU's SI unit when it applies the set;
* the units (SI and display) come from :mod:`fmus.common.units`.

Usage::

    python ssp/generate.py [--fmu-dir build]          # rewrite ssp/*.ssd, ssp/*.ssv
    python ssp/generate.py --check [--fmu-dir build]  # exit 1 if a .ssv value differs from the defaults

``--check`` compares values (after unit conversion, relative tolerance :data:`REL_TOL`), not bytes,
so hand-formatting the files is harmless; the test ``tests/test_ssp_cli.py`` makes the same check
through the orchestrator.

Parameter sets (``name`` -> which components they are bound to):

=================  ====================  ==========================================================
file               bound to              parameters
=================  ====================  ==========================================================
vehicle.ssv        Guidance, Vehicle     vehicle characteristics (the on-board model uses them too)
environment.ssv    Guidance, Vehicle     Earth and atmosphere
launch.ssv         Guidance, Vehicle     launch latitude
vehicle_truth.ssv  Vehicle               truth-model-only values (burnout ratio, longitude, RK4 step)
mission.ssv        Guidance              targets and the q limit
guidance.ssv       Guidance              every other guidance setting (gains, limits, optimiser)
=================  ====================  ==========================================================
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any, Iterable, Optional
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).resolve().parent
SYSTEM_NAME = "BoostAscent"
SSD_FILE = "BoostAscent.ssd"
REL_TOL = 1e-12  # --check / the tests: .ssv value (converted to SI) vs the Python default
WRITE_TOL = 1e-14  # values are written with the fewest digits within this (bit-exact when <= 10 digits do)
STEP_SIZE = 0.1
STOP_TIME = 400.0
ORDER = ("Guidance", "Vehicle")  # guidance computes the command at t, the vehicle integrates [t, t+h]
STOP_CONDITIONS = (("Guidance", "cutoff"), ("Vehicle", "impact"))

#: Vehicle outputs wired to the Guidance inputs of the same name, then the commands
NAVIGATION = ("h", "V_i", "gamma_i", "V_e", "gamma_e", "m", "q", "h_dot", "V_i_dot")
COMMANDS = ("theta_T", "throttle")

#: parameter sets: file -> (components, parameter names or None for "every remaining one")
VEHICLE_SET = ("thrust", "m0", "isp", "g0", "alpha", "wing_area", "body_diameter", "body_length",
               "nose_semivertex", "newtonian_cp_max", "drag_c1", "drag_c2")
ENVIRONMENT_SET = ("rho0", "beta", "omega", "r_earth", "mu")
LAUNCH_SET = ("latitude0",)
MISSION_SET = ("v_final", "h_final", "hp_final", "q_max", "v_junction", "h1_max", "h_star")
SETS: dict[str, tuple[tuple[str, ...], Optional[tuple[str, ...]], str]] = {
    "vehicle.ssv": (("Guidance", "Vehicle"), VEHICLE_SET,
                    "Vehicle characteristics (truth model and the guidance's on-board model)"),
    "environment.ssv": (("Guidance", "Vehicle"), ENVIRONMENT_SET, "Earth, gravity and atmosphere"),
    "launch.ssv": (("Guidance", "Vehicle"), LAUNCH_SET, "Launch site (the paper: equatorial, L = lambda = 0)"),
    "vehicle_truth.ssv": (("Vehicle",), None, "Truth-model-only parameters of Vehicle.fmu"),
    "mission.ssv": (("Guidance",), MISSION_SET, "Target orbit conditions and the dynamic-pressure limit"),
    "guidance.ssv": (("Guidance",), None, "Guidance gains, limits and optimiser settings"),
}

#: the paper's unit for a parameter where the adapter declares no display unit
PAPER_UNITS = {"mu": "ft3/s2", "g0": "ft/s2", "omega": "rad/s", "k2": "rad/s"}


# -- inputs ----------------------------------------------------------------------------------------
def model_descriptions(fmu_dir: Optional[Path]) -> dict[str, Any]:
    """fmpy ModelDescriptions of Vehicle and Guidance (built into a temporary folder without fmu_dir)."""
    from fmpy import read_model_description

    if fmu_dir is None:
        from boostsim.build import build_python_fmu

        root = HERE.parent
        with tempfile.TemporaryDirectory(prefix="boostsim-ssp-gen-") as tmp:
            paths = {n: build_python_fmu(root / "fmus" / n.lower() / f"{n.lower()}_fmu.py", Path(tmp))
                     for n in ("Vehicle", "Guidance")}
            return {n: read_model_description(str(p)) for n, p in paths.items()}
    return {n: read_model_description(str(Path(fmu_dir) / f"{n}.fmu")) for n in ("Vehicle", "Guidance")}


def python_defaults() -> dict[str, dict[str, Any]]:
    """Default value of every parameter of each component, from the Python dataclasses (SI)."""
    from fmus.guidance.computer import GuidanceSettings
    from fmus.vehicle.dynamics import VehicleParams

    vp, gs = VehicleParams(), GuidanceSettings()
    vehicle = {f.name: getattr(vp, f.name) for f in fields(vp)}
    guidance = dict(vehicle)
    guidance.update({f.name: getattr(gs, f.name) for f in fields(gs)})
    guidance["optimizer"] = {"paper": 0, "scipy": 1}[gs.mode]  # the FMU's Integer for GuidanceSettings.mode
    return {"Vehicle": vehicle, "Guidance": guidance}


def display_units() -> dict[str, tuple[dict[str, int], float]]:
    """Every unit name -> (SI base exponents, factor to SI), SI units with factor 1."""
    from fmus.common.units import UNITS

    out: dict[str, tuple[dict[str, int], float]] = {}
    for si, (base, displays) in UNITS.items():
        out[si] = (base, 1.0)
        for disp, factor in displays.items():
            out[disp] = (base, factor)
    return out


def paper_unit(md_var: Any, adapter_display: dict[str, Optional[str]]) -> Optional[str]:
    """The unit a parameter value is written in: the paper's (display) unit, else the FMU's SI unit."""
    if md_var.name in PAPER_UNITS:
        return PAPER_UNITS[md_var.name]
    disp = adapter_display.get(md_var.name)
    return disp or md_var.unit


def adapter_display_units() -> dict[str, Optional[str]]:
    """Display unit each adapter declares for its parameters (by variable name; shared names agree)."""
    from fmus.guidance import guidance_fmu
    from fmus.vehicle import vehicle_fmu

    out: dict[str, Optional[str]] = {"alpha": "deg"}
    for name, (unit, disp, _desc) in vehicle_fmu.PARAMETERS.items():
        out[name] = disp
    for table in (guidance_fmu.MODEL_PARAMETERS, guidance_fmu.SETTINGS):
        for name, (unit, disp, _desc) in table.items():
            out[name] = disp
    return out


# -- assignment of parameters to sets ----------------------------------------------------------------
def parameters_of(md: Any) -> dict[str, Any]:
    return {v.name: v for v in md.modelVariables if v.causality == "parameter" and v.variability != "constant"}


def set_members(mds: dict[str, Any]) -> dict[str, list[str]]:
    """Parameter names of each set; the catch-all sets take every parameter not bound otherwise."""
    members: dict[str, list[str]] = {}
    for file, (comps, names, _d) in SETS.items():
        if names is not None:
            members[file] = list(names)
    for file, (comps, names, _d) in SETS.items():
        if names is None:
            (comp,) = comps
            taken = {n for f, (cs, _n, _d) in SETS.items() if comp in cs and f in members for n in members[f]}
            members[file] = [n for n in parameters_of(mds[comp]) if n not in taken]
    return members


# -- formatting ------------------------------------------------------------------------------------
def format_value(value_si: Any, type_: str, unit: Optional[str], units: dict) -> str:
    if type_ == "Boolean":
        return "true" if value_si else "false"
    if type_ == "Integer":
        return str(int(value_si))
    factor = units[unit][1] if unit is not None else 1.0
    x = value_si / factor
    candidates = [float(f"{x:.{n}g}") for n in range(1, 18)] + [x]
    exact = [y for y in candidates[:10] if y * factor == value_si]  # short and converts back exactly
    close = [y for y in candidates if math.isclose(y * factor, value_si, rel_tol=WRITE_TOL, abs_tol=0.0)]
    y = (exact or close or [x])[0]
    text = repr(y)
    return text[:-2] if text.endswith(".0") else text


def _unit_xml(name: str, base: dict[str, int], factor: float, indent: str) -> str:
    attrs = "".join(f" {k}={quoteattr(str(v))}" for k, v in base.items())
    if factor != 1.0:
        attrs += f" factor={quoteattr(repr(factor))}"
    return f"{indent}<ssc:Unit name={quoteattr(name)}><ssc:BaseUnit{attrs}/></ssc:Unit>\n"


def ssv_text(file: str, comps: tuple[str, ...], names: list[str], description: str, mds: dict[str, Any],
             defaults: dict[str, dict[str, Any]], units: dict, disp: dict[str, Optional[str]]) -> str:
    first = "Vehicle" if "Vehicle" in comps else comps[0]  # descriptions of the truth model
    comps = (first,) + tuple(c for c in comps if c != first)
    md_vars = parameters_of(mds[first])
    lines, used = [], []
    for name in names:
        var = md_vars[name]
        for other in comps[1:]:  # a set bound to several components must mean the same there
            o = parameters_of(mds[other]).get(name)
            if o is None or o.type != var.type or o.unit != var.unit:
                raise SystemExit(f"{file}: parameter {name!r} differs between {comps[0]} and {other}")
            if defaults[other][name] != defaults[comps[0]][name]:
                raise SystemExit(f"{file}: default of {name!r} differs between {comps[0]} and {other}")
        unit = paper_unit(var, disp) if var.type == "Real" else None
        value = format_value(defaults[comps[0]][name], var.type, unit, units)
        unit_attr = "" if unit in (None, "1") else f" unit={quoteattr(unit)}"
        if unit_attr and unit not in used:
            used.append(unit)
        desc = f" description={quoteattr(var.description)}" if var.description else ""
        lines.append(f'    <ssv:Parameter name="{name}"{desc}><ssv:{var.type} value="{value}"{unit_attr}/>'
                     f"</ssv:Parameter>\n")
    unit_lines = "".join(_unit_xml(u, units[u][0], units[u][1], "    ") for u in used)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f"<!-- Generated by ssp/generate.py from the Python defaults (values in the paper's units). -->\n"
            f'<ssv:ParameterSet version="1.0" name="{Path(file).stem}" description={quoteattr(description)}\n'
            f'    generationTool="{generation_tool()}"\n'
            '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"\n'
            '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">\n'
            "  <ssv:Parameters>\n" + "".join(lines) + "  </ssv:Parameters>\n"
            + ("  <ssv:Units>\n" + unit_lines + "  </ssv:Units>\n" if unit_lines else "")
            + "</ssv:ParameterSet>\n")


def generation_tool() -> str:
    try:
        from importlib.metadata import version

        v = version("boostsim")
    except Exception:  # pragma: no cover - not installed
        v = "dev"
    return f"boostsim {v} (ssp/generate.py)"


_KIND = {"input": "input", "output": "output", "parameter": "parameter", "calculatedParameter": "calculatedParameter"}


def _connectors(md: Any, indent: str) -> str:
    out = []
    order = {"input": 0, "output": 1, "parameter": 2, "calculatedParameter": 3}
    for v in sorted((v for v in md.modelVariables if v.causality in order and v.variability != "constant"),
                    key=lambda v: order[v.causality]):
        unit = f" unit={quoteattr(v.unit)}" if v.type == "Real" and v.unit else ""
        desc = f" description={quoteattr(v.description)}" if v.description else ""
        out.append(f'{indent}<ssd:Connector name="{v.name}" kind="{_KIND[v.causality]}"{desc}>'
                   f"<ssc:{v.type}{unit}/></ssd:Connector>\n")
    return "".join(out)


def ssd_text(mds: dict[str, Any], members: dict[str, list[str]], units: dict) -> str:
    comps = []
    for name in ORDER:
        md = mds[name]
        bindings = "".join(f'          <ssd:ParameterBinding source="{f}"/>\n'
                           for f, (cs, _n, _d) in SETS.items() if name in cs and members[f])
        comps.append(f'      <ssd:Component name="{name}" source="{name}.fmu" type="application/x-fmu-sharedlibrary"'
                     f' implementation="CoSimulation" description={quoteattr(md.description or name)}>\n'
                     "        <ssd:Connectors>\n" + _connectors(md, "          ") + "        </ssd:Connectors>\n"
                     "        <ssd:ParameterBindings>\n" + bindings + "        </ssd:ParameterBindings>\n"
                     "      </ssd:Component>\n")
    conns = [("Vehicle", n, "Guidance", n) for n in NAVIGATION] + [("Guidance", n, "Vehicle", n) for n in COMMANDS]
    conn_lines = "".join(f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                         f'endConnector="{d}"/>\n' for a, b, c, d in conns)
    unit_lines = "".join(_unit_xml(u, b, f, "    ") for u, (b, f) in units.items())
    stops = "".join(f'          <StopCondition component="{c}" variable="{v}"/>\n' for c, v in STOP_CONDITIONS)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            "<!-- Generated by ssp/generate.py from the FMU interfaces; edit the generator, not this file.\n"
            "     Connectors carry the FMUs' SI units; the parameter sets (*.ssv) are written in the paper's\n"
            "     English units and converted by the importing tool. -->\n"
            f'<ssd:SystemStructureDescription version="1.0" name="{SYSTEM_NAME}"\n'
            '    description="Ascent of an aero-assisted boost vehicle to low Earth orbit under adaptive spline '
            'guidance"\n'
            f'    generationTool="{generation_tool()}"\n'
            '    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"\n'
            '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"\n'
            '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">\n'
            f'  <ssd:System name="{SYSTEM_NAME}">\n'
            "    <ssd:Elements>\n" + "".join(comps) + "    </ssd:Elements>\n"
            "    <ssd:Connections>\n" + conn_lines + "    </ssd:Connections>\n"
            "  </ssd:System>\n"
            "  <ssd:Units>\n" + unit_lines + "  </ssd:Units>\n"
            f'  <ssd:DefaultExperiment startTime="0" stopTime="{STOP_TIME:g}">\n'
            "    <ssd:Annotations>\n"
            '      <ssc:Annotation type="org.boostsim.master">\n'
            f'        <Master algorithm="gauss-seidel" stepSize="{STEP_SIZE:g}" order="{" ".join(ORDER)}"/>\n'
            "      </ssc:Annotation>\n"
            '      <ssc:Annotation type="org.boostsim.stop">\n'
            "        <StopConditions>\n" + stops + "        </StopConditions>\n"
            "      </ssc:Annotation>\n"
            "    </ssd:Annotations>\n"
            "  </ssd:DefaultExperiment>\n"
            "</ssd:SystemStructureDescription>\n")


def generate(fmu_dir: Optional[Path] = None) -> dict[str, str]:
    """File name -> text of the .ssd and every .ssv."""
    mds = model_descriptions(fmu_dir)
    defaults = python_defaults()
    units = display_units()
    disp = adapter_display_units()
    members = set_members(mds)
    files = {SSD_FILE: ssd_text(mds, members, units)}
    for file, (comps, _names, description) in SETS.items():
        if members[file]:
            files[file] = ssv_text(file, comps, members[file], description, mds, defaults, units, disp)
    return files


# -- checking ----------------------------------------------------------------------------------------
def read_ssv_si(path: Path) -> dict[str, Any]:
    """Values of an .ssv file converted to SI with its own (or the shared) unit table."""
    from lxml import etree

    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}
    root = etree.parse(str(path)).getroot()
    units = {n: f for n, (_b, f) in display_units().items()}
    for u in root.findall("ssv:Units/ssc:Unit", ns):
        units[u.get("name")] = float(u.find("ssc:BaseUnit", ns).get("factor", "1"))
    out: dict[str, Any] = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", ns):
        typed = next(c for c in p if isinstance(c.tag, str))
        kind, text = etree.QName(typed).localname, typed.get("value")
        if kind == "Real":
            out[p.get("name")] = float(text) * units[typed.get("unit") or "1"]
        elif kind == "Integer":
            out[p.get("name")] = int(text)
        else:
            out[p.get("name")] = text.strip().lower() in ("true", "1")
    return out


def drift(directory: Path = HERE) -> list[str]:
    """Differences between the .ssv files in ``directory`` and the Python defaults (empty: none)."""
    defaults = python_defaults()
    problems = []
    for file, (comps, names, _d) in SETS.items():
        path = directory / file
        if not path.is_file():
            problems.append(f"{file}: missing")
            continue
        for name, value in read_ssv_si(path).items():
            for comp in comps:
                want = defaults[comp].get(name)
                if want is None:
                    problems.append(f"{file}: {name} is not a parameter default of {comp}")
                elif isinstance(want, float) and not math.isclose(value, want, rel_tol=REL_TOL, abs_tol=1e-300):
                    problems.append(f"{file}: {name} = {value!r} (SI) but the {comp} default is {want!r}")
                elif not isinstance(want, float) and value != want:
                    problems.append(f"{file}: {name} = {value!r} but the {comp} default is {want!r}")
    return problems


def main(argv: Optional[Iterable[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--fmu-dir", type=Path, help="folder with Vehicle.fmu and Guidance.fmu (default: build them)")
    p.add_argument("--out", type=Path, default=HERE, help="destination folder (default: ssp/)")
    p.add_argument("--check", action="store_true", help="only report .ssv values that differ from the defaults")
    args = p.parse_args(list(argv) if argv is not None else None)
    if args.check:
        problems = drift(args.out)
        for problem in problems:
            print(problem, file=sys.stderr)
        print("parameter sets match the Python defaults" if not problems else f"{len(problems)} difference(s)")
        return 1 if problems else 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in generate(args.fmu_dir).items():
        (args.out / name).write_text(text, encoding="utf-8")
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
