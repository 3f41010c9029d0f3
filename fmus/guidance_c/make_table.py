"""Turn a nominal-run results CSV into the pitch/throttle table of GuidanceC.fmu (an SSP 1.0 .ssv).

The C guidance (``guidance_c.c``) flies an open-loop program ``theta_T(V_i)``, ``throttle(V_i)``
and, in the terminal phase, the PD law of Eq. (26) about a reference ``h(V_i)``, ``h'(V_i)``. FMI
2.0 has no arrays, so the table is :data:`TABLE_SIZE` knots of scalar parameters
``table_x_k`` (V_i, strictly increasing), ``table_theta_k``, ``table_throttle_k``, ``table_h_k``,
``table_hp_k``, ``table_vdot_k`` (k = 0 .. N-1) plus ``table_n`` (knots in use), linearly
interpolated in V_i and held constant outside ``[table_x_0, table_x_{n-1}]``.

Choices (and why):

* Abscissa V_i, not t: the paper schedules everything on V_i (h(V_i), h' = dh/dV_i) and the
  terminal law needs h_table(V_i) anyway; a vehicle that is a little faster or slower than the
  nominal then still gets the command for its energy state. V_i is not strictly monotonic on the
  pad (it can be constant or dip before lift-off), so samples are kept only where V_i exceeds the
  running maximum (the pitch program is constant there anyway).
* Reference ``trajectory`` (default): table_h/table_hp are the *flown* nominal h and
  h' = h_dot/V_i_dot (or dh/dV_i when the CSV has no h_dot/V_i_dot), not the guidance's
  h_des/hp_des. The tabulated theta_T already contains the Python guidance's own Eq. (26)
  correction, so feeding back about the flown trajectory gives zero correction on the nominal;
  feeding back about h_des would add that correction a second time. ``--reference profile`` uses
  h_des/hp_des instead (for comparison).
* ``table_vdot``: the nominal's V_i_dot (dV_i/dt of the time samples when the CSV has no V_i_dot
  column), the V_dot of GuidanceC's slope h' = h_dot / vdot_table(V_i) in Eq. (26): an acceleration
  that does not depend on the last command, so the K2 term has no one-step loop through it (the
  measured V_i_dot does). Its knots are those of the other curves.
* Knots: the rows where the phase or the throttle jumps (q-boundary entry/exit, terminal entry)
  are mandatory on both sides of the jump; the rest are inserted greedily where the piecewise
  linear interpolant of the (1.1 s box-smoothed, per phase) curves is worst, errors normalised by
  :data:`TOLERANCES`. Knot *values* are then a least-squares fit of the raw samples (uniform in
  time), so that the nominal's short command spikes and step-to-step chattering enter with their
  time-averaged effect instead of as point values. theta is clipped to the gimbal limits,
  throttle to [0, 1]; a theta knot whose sample sits at a gimbal limit keeps that limit exactly
  (the others are fitted around it): where the nominal holds the gimbal at a limit the table holds
  it too, instead of a least-squares dip of a few hundredths of a degree that would reverse the
  command twice.
* Cutoff rows (phase 4 or cutoff true: throttle 0) are dropped.
* Alignment: the table pairs each navigation state with the command computed *from* it. The Python
  nominal CSV has them on the same row; the orchestrator records after each macro step
  ``t -> t + h`` the vehicle state at ``t + h`` next to the commands computed at ``t`` (guidance
  first in the Gauss-Seidel order), so its ``Guidance.*`` columns are shifted back by one row
  (``command_lag = 1``, chosen automatically from the ``Guidance.`` column names; ``--command-lag``
  overrides).

Input CSVs accepted (header names, optional ``" [unit]"`` suffixes are checked against SI):

* the Python-guidance nominal run: ``t_s,V_i_mps,h_m,gamma_i_rad,theta_T_rad,throttle,phase,
  h_des_m,hp_des_s,q_Pa``;
* the orchestrator's ``results.csv``: ``time [s],Vehicle.V_i [m/s],Vehicle.h [m],
  Guidance.theta_T [rad],Guidance.throttle [1],Guidance.phase,Guidance.h_des [m],
  Guidance.hp_des [s]`` (and ``Vehicle.h_dot``/``Vehicle.V_i_dot`` if recorded).

The .ssv values are written in the paper's units (ft/s, deg, ft, s) with ``unit`` attributes and an
``ssv:Units`` section, like the project's other parameter sets.

Usage::

    python fmus/guidance_c/make_table.py /tmp/nominal_py.csv [-o ssp/guidance_c_table.ssv]
    python fmus/guidance_c/make_table.py out/results.csv --knots 64 --reference trajectory
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence
from xml.etree import ElementTree as ET
from xml.sax.saxutils import quoteattr

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
DEFAULT_OUTPUT = REPO / "ssp" / "guidance_c_table.ssv"

#: knots compiled into GuidanceC.fmu (FMI 2.0 has no arrays: 5 x N scalar parameters)
TABLE_SIZE = 64

FT = 0.3048
DEG = math.pi / 180.0
THETA_MIN = -11.5 * DEG
THETA_MAX = 74.5 * DEG
LIMIT_ATOL = 1e-9  # rad: a sample this close to a gimbal limit is at it

#: canonical column -> (accepted header names, SI unit or None, required)
COLUMNS: dict[str, tuple[tuple[str, ...], Optional[str], bool]] = {
    "time": (("t_s", "time", "t"), "s", True),
    "V_i": (("V_i_mps", "Vehicle.V_i", "V_i"), "m/s", True),
    "h": (("h_m", "Vehicle.h", "h"), "m", True),
    "theta_T": (("theta_T_rad", "Guidance.theta_T", "theta_T"), "rad", True),
    "throttle": (("throttle", "Guidance.throttle"), "1", True),
    "phase": (("phase", "Guidance.phase"), None, False),
    "cutoff": (("cutoff", "Guidance.cutoff"), None, False),
    "h_des": (("h_des_m", "Guidance.h_des", "h_des"), "m", False),
    "hp_des": (("hp_des_s", "Guidance.hp_des", "hp_des"), "s", False),
    "h_dot": (("h_dot_mps", "Vehicle.h_dot", "h_dot"), "m/s", False),
    "V_i_dot": (("V_i_dot_mps2", "Vehicle.V_i_dot", "V_i_dot"), "m/s2", False),
}

#: columns computed by the guidance (shifted by ``command_lag`` rows); the others are navigation
COMMAND_COLUMNS = ("theta_T", "throttle", "phase", "cutoff", "h_des", "hp_des")

#: table curve -> (parameter prefix, display unit, SI per display unit, description, tolerance for knot choice)
CURVES = {
    "x": ("table_x", "ft/s", FT, "inertial speed V_i (abscissa, strictly increasing)", None),
    "theta": ("table_theta", "deg", DEG, "open-loop thrust gimbal angle theta_T", 0.25 * DEG),
    "throttle": ("table_throttle", None, 1.0, "open-loop throttle", 0.005),
    "h": ("table_h", "ft", FT, "reference altitude h (terminal-phase PD law, output h_des)", 30.0),
    "hp": ("table_hp", "s", 1.0, "reference slope h' = dh/dV_i (terminal-phase PD law, output hp_des)", 0.1),
    "vdot": ("table_vdot", "ft/s2", FT, "reference acceleration V_dot = dV_i/dt (divisor of the slope h' = h_dot / "
             "V_dot in Eq. (26) with slope_from_model)", None),
}
TOLERANCES = {name: spec[4] for name, spec in CURVES.items() if spec[4] is not None}
SSV_UNITS = {  # display unit -> (SI base exponents, factor)
    "ft/s": ({"m": 1, "s": -1}, FT),
    "ft/s2": ({"m": 1, "s": -2}, FT),
    "deg": ({"rad": 1}, DEG),
    "ft": ({"m": 1}, FT),
    "s": ({"s": 1}, 1.0),
}
SMOOTH_WINDOW = 11  # samples (1.1 s at 0.1 s) of the box filter used only to choose knots
IMPULSE_WINDOW = 20  # samples (2 s): reported error of the table = worst mean error over such a window
NS = {
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
}


class TableError(ValueError):
    """The results file cannot be turned into a table."""


@dataclass
class Table:
    """Knot values in SI units (x m/s, theta rad, throttle 1, h m, hp s, vdot m/s^2)."""

    x: np.ndarray
    theta: np.ndarray
    throttle: np.ndarray
    h: np.ndarray
    hp: np.ndarray
    vdot: np.ndarray
    source: str = ""
    reference: str = "trajectory"
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.x)

    def parameters(self, size: int = TABLE_SIZE) -> dict[str, float | int]:
        """FMU parameter name -> SI value; knots beyond n repeat the last one (x continues upwards)."""
        if self.n > size:
            raise TableError(f"{self.n} knots do not fit into a table of {size}")
        values: dict[str, float | int] = {"table_n": self.n}
        for name in CURVES:
            arr = getattr(self, name)
            for k in range(size):
                if k < self.n:
                    values[f"{CURVES[name][0]}_{k}"] = float(arr[k])
                elif name == "x":  # unused knots: keep x strictly increasing
                    values[f"table_x_{k}"] = float(arr[-1]) + (k - self.n + 1) * 1.0
                else:
                    values[f"{CURVES[name][0]}_{k}"] = float(arr[-1])
        return values


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------
_HEADER = re.compile(r"^\s*(?P<name>[^\[]+?)\s*(?:\[(?P<unit>[^\]]*)\])?\s*$")


def read_results(path: Path) -> dict[str, np.ndarray]:
    """Canonical columns (see :data:`COLUMNS`) of a results CSV as float arrays."""
    return _read_csv(path)[0]


def _read_csv(path: Path) -> tuple[dict[str, np.ndarray], bool]:
    """(columns, True if the commands are the orchestrator's component-qualified Guidance.* columns)."""
    path = Path(path)
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 3:
        raise TableError(f"{path}: needs a header and at least two rows")
    header = []
    for cell in rows[0]:
        m = _HEADER.match(cell)
        header.append((m.group("name"), m.group("unit")) if m else (cell.strip(), None))
    index = {name: (i, unit) for i, (name, unit) in enumerate(header)}
    data = np.array([[float(c) if c.strip() else math.nan for c in row] for row in rows[1:] if row],
                    dtype=float)
    out: dict[str, np.ndarray] = {}
    for key, (names, si_unit, required) in COLUMNS.items():
        hit = next((n for n in names if n in index), None)
        if hit is None:
            if required:
                raise TableError(f"{path}: no column for {key} (looked for {', '.join(names)})")
            continue
        i, unit = index[hit]
        if unit not in (None, "") and si_unit is not None and unit != si_unit:
            raise TableError(f"{path}: column {hit!r} is in [{unit}], expected [{si_unit}]")
        out[key] = data[:, i]
    return out, "Guidance.theta_T" in index


def align(cols: dict[str, np.ndarray], command_lag: int) -> dict[str, np.ndarray]:
    """Pair row k of the navigation columns with row k + command_lag of the command columns."""
    if command_lag == 0:
        return dict(cols)
    if command_lag < 0:
        raise TableError(f"command_lag must be >= 0, not {command_lag}")
    return {key: v[command_lag:] if key in COMMAND_COLUMNS else v[:-command_lag] for key, v in cols.items()}


# ---------------------------------------------------------------------------------------------
# knots
# ---------------------------------------------------------------------------------------------
def _segments(breaks: Sequence[int], n: int) -> list[tuple[int, int]]:
    edges = sorted({0, n} | {b + 1 for b in breaks})
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _smooth(y: np.ndarray, segments: list[tuple[int, int]], window: int) -> np.ndarray:
    """Centred box filter inside each segment (window shrinks at the segment ends)."""
    out = np.empty_like(y)
    half = window // 2
    for a, b in segments:
        c = np.concatenate([[0.0], np.cumsum(y[a:b])])
        for i in range(a, b):
            lo, hi = max(a, i - half), min(b, i + half + 1)
            out[i] = (c[hi - a] - c[lo - a]) / (hi - lo)
    return out


def _hat_matrix(x: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Linear-spline (hat function) basis of ``knots`` evaluated at ``x``."""
    a = np.zeros((len(x), len(knots)))
    j = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 2)
    w = np.clip((x - knots[j]) / (knots[j + 1] - knots[j]), 0.0, 1.0)
    rows = np.arange(len(x))
    a[rows, j] = 1.0 - w
    a[rows, j + 1] += w
    return a


def select_knots(x: np.ndarray, curves: dict[str, np.ndarray], mandatory: Sequence[int], size: int) -> list[int]:
    """Sample indices of ``size`` knots: ``mandatory`` + the ends, then greedy worst-error insertion."""
    knots = sorted({0, len(x) - 1} | set(mandatory))
    if len(knots) > size:
        raise TableError(f"{len(knots)} mandatory knots (phase/throttle jumps) exceed the table size {size}")
    while len(knots) < size:
        kx = x[knots]
        worst, worst_i = -1.0, -1
        for name, y in curves.items():
            err = np.abs(y - np.interp(x, kx, y[knots])) / TOLERANCES[name]
            err[knots] = -1.0
            i = int(np.argmax(err))
            if err[i] > worst:
                worst, worst_i = float(err[i]), i
        if worst <= 0.0:
            break
        knots = sorted(set(knots) | {worst_i})
    return knots


def make_table(path: Path, size: int = TABLE_SIZE, reference: str = "trajectory",
               command_lag: Optional[int] = None) -> Table:
    """Build the table from a results CSV (see the module docstring for the method).

    ``command_lag``: rows by which the command columns trail the navigation state they were
    computed from; None: 1 for the orchestrator's ``Guidance.*`` columns, else 0.
    """
    raw_cols, qualified = _read_csv(path)
    if command_lag is None:
        command_lag = 1 if qualified else 0
    cols = align(raw_cols, command_lag)
    keep = np.isfinite(cols["V_i"]) & np.isfinite(cols["theta_T"]) & np.isfinite(cols["throttle"])
    if "phase" in cols:
        keep &= cols["phase"] != 4
    if "cutoff" in cols:
        keep &= cols["cutoff"] == 0
    idx = np.flatnonzero(keep)
    # strictly increasing V_i: keep samples above the running maximum
    v = cols["V_i"][idx]
    mono = [0]
    for i in range(1, len(v)):
        if v[i] > v[mono[-1]] + 1e-9:
            mono.append(i)
    idx = idx[mono]
    if len(idx) < size:
        raise TableError(f"{path}: only {len(idx)} usable rows (monotonic V_i, before cutoff) for {size} knots")
    x = cols["V_i"][idx]
    theta = cols["theta_T"][idx]
    throttle = cols["throttle"][idx]
    if reference == "trajectory":
        h = cols["h"][idx]
        if "h_dot" in cols and "V_i_dot" in cols:
            vd = cols["V_i_dot"][idx]
            hp = np.where(vd > 1e-6, cols["h_dot"][idx] / np.where(vd > 1e-6, vd, 1.0), 0.0)
        else:
            hp = np.gradient(h, x)
    elif reference == "profile":
        if "h_des" not in cols or "hp_des" not in cols:
            raise TableError(f"{path}: reference 'profile' needs h_des and hp_des columns")
        h, hp = cols["h_des"][idx], cols["hp_des"][idx]
    else:
        raise TableError(f"reference must be 'trajectory' or 'profile', not {reference!r}")
    vdot = cols["V_i_dot"][idx] if "V_i_dot" in cols else np.gradient(x, cols["time"][idx])
    # mandatory knots on both sides of phase changes and throttle jumps
    jumps = set(np.flatnonzero(np.abs(np.diff(throttle)) > 0.005))
    if "phase" in cols:
        jumps |= set(np.flatnonzero(np.diff(cols["phase"][idx]) != 0))
    mandatory = sorted(set(jumps) | {j + 1 for j in jumps})
    segments = _segments(sorted(jumps), len(x))
    smooth = {"theta": _smooth(theta, segments, SMOOTH_WINDOW), "throttle": throttle,
              "h": h, "hp": _smooth(hp, segments, SMOOTH_WINDOW)}
    knots = select_knots(x, smooth, mandatory, size)
    kx = x[knots]
    basis = _hat_matrix(x, kx)
    raw = {"theta": theta, "throttle": throttle, "h": h, "hp": hp, "vdot": vdot}
    fitted = {name: np.linalg.lstsq(basis, y, rcond=None)[0] for name, y in raw.items()}
    fitted["theta"] = np.clip(_fit_holding_limits(basis, theta, theta[knots]), THETA_MIN, THETA_MAX)
    fitted["throttle"] = np.clip(fitted["throttle"], 0.0, 1.0)
    stats: dict[str, float] = {"rows": float(len(x)), "v_first": float(x[0]), "v_last": float(x[-1])}
    w = IMPULSE_WINDOW
    for name in raw:
        err = np.interp(x, kx, fitted[name]) - raw[name]
        c = np.concatenate([[0.0], np.cumsum(err)])
        stats[f"{name}_rms_err"] = float(np.sqrt(np.mean(err ** 2)))
        stats[f"{name}_max_window_err"] = float(np.max(np.abs(c[w:] - c[:-w]) / w))
    stats["command_lag"] = float(command_lag)
    return Table(kx, fitted["theta"], fitted["throttle"], fitted["h"], fitted["hp"], fitted["vdot"],
                 source=Path(path).name + " (sha256 " + hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16] + ")",
                 reference=reference, stats=stats)


def _fit_holding_limits(basis: np.ndarray, y: np.ndarray, at_knots: np.ndarray) -> np.ndarray:
    """Least-squares knot values of ``y``, the knots whose own sample is at a gimbal limit fixed to it."""
    held = (np.abs(at_knots - THETA_MAX) <= LIMIT_ATOL) | (np.abs(at_knots - THETA_MIN) <= LIMIT_ATOL)
    values = np.where(held, np.clip(at_knots, THETA_MIN, THETA_MAX), 0.0)
    free = ~held
    if free.any():
        rest = y - basis[:, held] @ values[held]
        values[free] = np.linalg.lstsq(basis[:, free], rest, rcond=None)[0]
    return values


# ---------------------------------------------------------------------------------------------
# .ssv
# ---------------------------------------------------------------------------------------------
def _fmt(value: float) -> str:
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def ssv_text(table: Table, size: int = TABLE_SIZE) -> str:
    """The SSP 1.0 ParameterValues document for ``table`` (values in the paper's units)."""
    params = table.parameters(size)
    s = table.stats
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- Generated by fmus/guidance_c/make_table.py from {table.source}: {table.n} knots in V_i, "
        f"reference {table.reference}, command lag {int(s.get('command_lag', 0))} row(s). -->",
        f"<!-- Table vs the {int(s['rows'])} rows used (V_i {s['v_first']:.1f}..{s['v_last']:.1f} m/s): worst 2 s mean "
        f"error theta {s['theta_max_window_err'] / DEG:.3f} deg, throttle {s['throttle_max_window_err']:.4f}, "
        f"h {s['h_max_window_err']:.1f} m, h' {s['hp_max_window_err']:.3f} s; RMS error theta "
        f"{s['theta_rms_err'] / DEG:.3f} deg, throttle {s['throttle_rms_err']:.4f}, h {s['h_rms_err']:.1f} m, "
        f"h' {s['hp_rms_err']:.3f} s. -->",
        '<ssv:ParameterSet version="1.0" name="guidance_c_table"',
        '    description="Pitch/throttle program and terminal-phase reference of GuidanceC.fmu, '
        'linear in V_i, from a nominal run"',
        '    generationTool="boostsim (fmus/guidance_c/make_table.py)"',
        f'    xmlns:ssv="{NS["ssv"]}"',
        f'    xmlns:ssc="{NS["ssc"]}">',
        "  <ssv:Parameters>",
        f'    <ssv:Parameter name="table_n" description="Number of table knots in use (2..{size})">'
        f'<ssv:Integer value="{params["table_n"]}"/></ssv:Parameter>',
    ]
    for name, (prefix, unit, factor, desc, _) in CURVES.items():
        for k in range(size):
            pname = f"{prefix}_{k}"
            value = params[pname] / factor
            unit_attr = f' unit="{unit}"' if unit else ""
            lines.append(f'    <ssv:Parameter name="{pname}" description={quoteattr(f"Knot {k}: {desc}")}>'
                         f'<ssv:Real value="{_fmt(value)}"{unit_attr}/></ssv:Parameter>')
    lines.append("  </ssv:Parameters>")
    lines.append("  <ssv:Units>")
    for unit, (base, factor) in SSV_UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in base.items())
        fac = f' factor="{_fmt(factor)}"' if factor != 1.0 else ""
        lines.append(f'    <ssc:Unit name="{unit}"><ssc:BaseUnit {attrs}{fac}/></ssc:Unit>')
    lines.append("  </ssv:Units>")
    lines.append("</ssv:ParameterSet>")
    return "\n".join(lines) + "\n"


def read_ssv(path: Path) -> dict[str, float | int]:
    """Parameter name -> value in SI units (Real values converted with the file's ssv:Units)."""
    root = ET.parse(path).getroot()
    units: dict[str, tuple[float, float]] = {}
    for u in root.findall("ssv:Units/ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        units[u.get("name")] = (float(base.get("factor", "1")), float(base.get("offset", "0")))
    values: dict[str, float | int] = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", NS):
        typed = p[0]
        tag = typed.tag.split("}")[1]
        if tag == "Real":
            factor, offset = units[typed.get("unit")] if typed.get("unit") else (1.0, 0.0)
            values[p.get("name")] = float(typed.get("value")) * factor + offset
        elif tag == "Integer":
            values[p.get("name")] = int(typed.get("value"))
        else:
            raise TableError(f"{path}: parameter {p.get('name')!r} has unsupported type {tag}")
    return values


def schema_problems(path: Path) -> list[str]:
    """Validation of ``path`` against fmpy's SSP 1.0 SystemStructureParameterValues.xsd."""
    import fmpy
    from lxml import etree

    xsd = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureParameterValues.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    doc = etree.parse(str(path))
    return [] if schema.validate(doc) else [str(e) for e in schema.error_log]


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("csv", type=Path, help="results CSV of a nominal run (Python-guidance or orchestrator format)")
    ap.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT, help="the .ssv to write")
    ap.add_argument("--knots", type=int, default=TABLE_SIZE, help=f"knots to use (<= {TABLE_SIZE})")
    ap.add_argument("--reference", choices=("trajectory", "profile"), default="trajectory")
    ap.add_argument("--command-lag", type=int, default=None,
                    help="rows by which the commands trail the state (default: 1 for orchestrator results, else 0)")
    args = ap.parse_args(argv)
    try:
        table = make_table(args.csv, args.knots, args.reference, args.command_lag)
        args.output.write_text(ssv_text(table))
    except (TableError, OSError) as exc:
        print(f"make_table: {exc}", file=sys.stderr)
        return 1
    problems = schema_problems(args.output)
    for p in problems:
        print(f"make_table: schema: {p}", file=sys.stderr)
    s = table.stats
    print(f"{args.output}: {table.n} knots, V_i {s['v_first']:.1f}..{s['v_last']:.1f} m/s from {int(s['rows'])} rows; "
          f"worst 2 s mean error theta {s['theta_max_window_err'] / DEG:.3f} deg, "
          f"throttle {s['throttle_max_window_err']:.4f}, h {s['h_max_window_err']:.1f} m, h' {s['hp_max_window_err']:.3f} s")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
