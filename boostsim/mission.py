"""Run summaries: the generic one of any system (:func:`run_summary`) and the mission summary of a
BoostAscent run (:func:`summarize`), in the paper's units (ft, ft/s, deg, psf, slug).

:func:`summary_of` picks: the mission summary (with the generic one under ``"run"``) where the
guidance contract applies (:func:`is_mission`: the system has ``Guidance`` and ``Vehicle``
components, see :mod:`boostsim.contract`), else the generic summary alone: how the run ended
(``completed at stop time``, ``stopped by <component>.<signal> at t=...``, ``terminated by <FMU> at
t=...``, ``failed: ...``), the master and step, steps, wall time and the final value of every output.

:func:`summarize` reads the recorded signals of an :class:`orchestrator.RunResult` (columns
``Component.variable``, SI units) and the parameter values the run used (:func:`used_parameters`:
FMU start values, then the parameter sets, then the ``--set`` overrides, exactly as the orchestrator
applies them).

"The state at cutoff" is the first recorded row where ``Guidance.cutoff`` is true; without cutoff
it is the last recorded row (and ``t_cutoff_s`` is None). Orbit criteria (paper, "Results"), in
this order: stopped on ``Guidance.cutoff``, ``|h - h_f| <= 7000 ft``, ``|gamma_i| <= 1 deg``, perigee
``> 300000 ft``, and max q ``<= 1.05 q_max`` (the q limit held, with a 5 % allowance for the
boundary's tracking error). The status is ``orbit`` when every criterion holds, else ``missed:
<the first failed criterion>`` (every criterion with its value is in ``criteria``), or the run's
own ``failed: ...`` / ``interrupted ...`` when the simulation did not complete. A guidance FMU with
its own names (``boostsim new-system --map``) is read through the connections: the cutoff is its
Boolean stop-condition output, the commands are the outputs connected to ``Vehicle.theta_T`` and
``Vehicle.throttle`` (:func:`signal_names`).
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Optional

import numpy as np

from fmus.common.units import DEG, FT, PSF, SLUG

ALTITUDE_TOLERANCE_FT = 7000.0
GAMMA_TOLERANCE_DEG = 1.0
PERIGEE_MIN_FT = 300_000.0
Q_LIMIT_ALLOWANCE = 1.05  # max q may exceed the guidance's q_max by this factor (boundary tracking)
UNBOUND_APOGEE_M = 1e12  # Vehicle.fmu reports this apogee for an unbound (hyperbolic) orbit

#: every key of the summary (in display order)
KEYS = ("status", "t_cutoff_s", "h_cutoff_ft", "V_cutoff_fps", "gamma_i_cutoff_deg", "altitude_error_ft",
        "payload_ratio", "apogee_ft", "perigee_ft", "q_max_psf", "q_boundary_dev_pct", "throttle_min", "replans",
        "h1_initial_ft", "h1p_initial_s", "J_initial_predicted", "J_terminal_predicted",
        "theta_rate_cmd_max_dps", "theta_rate_achieved_max_dps", "theta_reversals_max", "steps", "wall_s",
        "fmu_time_s", "stop_reason", "reference", "criteria")


REVERSAL_WINDOW_S = 2.0  # chatter measure: sign reversals of the command's step change in this window
SWITCH_SETTLING_S = 2.0  # reversals this soon after a phase change or re-plan belong to that switch


def mode_switch_times(time: np.ndarray, signals: Mapping[str, np.ndarray]) -> np.ndarray:
    """Instants of deliberate guidance mode switches: phase changes and re-plans."""
    t = np.asarray(time)
    marks = np.zeros(t.size, dtype=bool)
    for name in ("Guidance.phase", "Guidance.replans"):
        a = signals.get(name)
        if a is not None and len(a) == t.size:
            marks[1:] |= np.diff(np.asarray(a, dtype=float)) != 0
    return t[marks]


def command_reversals(time: np.ndarray, theta: np.ndarray, switches: np.ndarray = np.zeros(0),
                      window: float = REVERSAL_WINDOW_S, settling: float = SWITCH_SETTLING_S) -> tuple[int, float]:
    """Largest number of sign reversals of the step change of ``theta`` within any ``window``
    (reversals less than ``settling`` after a switch in ``switches`` not counted) and where it starts."""
    t = np.asarray(time, dtype=float)
    step = np.diff(np.asarray(theta, dtype=float))
    moving = np.flatnonzero(step != 0.0)
    if moving.size < 2:
        return 0, math.nan
    signs = np.sign(step[moving])
    at = t[moving[1:][signs[1:] != signs[:-1]] + 1]  # instant of each reversal
    sw = np.sort(np.asarray(switches, dtype=float))
    if sw.size and at.size:
        k = np.searchsorted(sw, at, side="right") - 1  # the last switch at or before each reversal
        recent = (k >= 0) & (at - sw[np.maximum(k, 0)] < settling)
        at = at[~recent]
    if at.size == 0:
        return 0, math.nan
    counts = np.searchsorted(at, at + window - 1e-9, side="left") - np.arange(at.size)
    i = int(np.argmax(counts))
    return int(counts[i]), float(at[i])


def used_parameters(system: Any, overrides: Any = None) -> dict[str, Any]:
    """``{"Component.variable": value}`` of every parameter as set in the run (SI).

    FMU start values, overwritten by the parameter sets and then by ``overrides`` (raises
    :class:`orchestrator.OrchestratorError` for a bad override, like the run would).
    """
    from orchestrator.model import FMI3_KINDS
    from orchestrator.overrides import start_values

    values: dict[str, Any] = {}
    for comp, md in system.model_descriptions.items():
        for v in md.modelVariables:
            if v.causality == "parameter" and v.start is not None:
                conv = {"Real": float, "Integer": int, "Boolean": lambda s: str(s).lower() in ("true", "1")}
                try:
                    values[f"{comp}.{v.name}"] = conv.get(FMI3_KINDS.get(v.type, v.type), str)(v.start)
                except ValueError:
                    values[f"{comp}.{v.name}"] = v.start
    for comp, name, value in start_values(system, overrides):
        values[f"{comp}.{name}"] = value
    return values


def _num(x: Any) -> Optional[float]:
    """JSON-friendly float (None for NaN/inf/missing)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _first_line(status: str) -> str:
    return status.splitlines()[0] if status else status


def is_mission(system: Any) -> bool:
    """True when the guidance contract applies (a ``Guidance`` and a ``Vehicle`` component)."""
    return "Guidance" in system.components and "Vehicle" in system.components


def outcome(result: Any) -> str:
    """How a run ended, in one line (see the module docstring)."""
    if not result.ok:
        return _first_line(result.status)
    reason = tidy_time(result.stop_reason)
    if reason == "stop time":
        return "completed at stop time"
    if reason.startswith("stop condition "):
        return "stopped by " + reason[len("stop condition "):]
    return reason  # "terminated by <FMU> at t=..."


def _final(value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, str):
        return value
    x = float(value)
    return x if math.isfinite(x) else repr(x)  # JSON has no nan/inf: kept as text


def run_summary(result: Any, system_name: str = "") -> dict:
    """The generic summary of any run: outcome, master, steps, times and the final value of every output."""
    n = len(result.time)
    final = {name: _final(values[-1]) for name, values in result.signals.items() if n}
    final.update(result.strings)
    return {
        "status": outcome(result),
        "system": system_name,
        "algorithm": result.algorithm,
        "step_size_s": float(result.step_size),
        "steps": int(result.steps),
        "t_end_s": _num(result.time[-1]) if n else None,
        "wall_s": float(result.wall_s),
        "fmu_time_s": float(result.fmu_time_s),
        "final": final,
        "units": {name: unit for name, unit in result.units.items() if unit},
    }


#: suffix of a summary key in paper units -> (SI suffix, factor to SI)
_SI_OF = {"_ft": ("_m", FT), "_fps": ("_mps", FT), "_deg": ("_rad", DEG), "_psf": ("_Pa", PSF), "_dps": ("_radps", DEG)}


def si_values(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary's values in paper units, in SI (``h_cutoff_ft`` -> ``h_cutoff_m``), for the ``"si"`` block."""
    out = {}
    for key, value in summary.items():
        for suffix, (si_suffix, factor) in _SI_OF.items():
            if key.endswith(suffix) and (value is None or isinstance(value, (int, float))):
                out[key[: -len(suffix)] + si_suffix] = None if value is None else float(value) * factor
                break
    return out


def signal_names(system: Any) -> dict[str, str]:
    """Recorded names of the guidance's ``cutoff``, ``theta_T`` and ``throttle`` in ``system`` (see the docstring)."""
    names = {"cutoff": "Guidance.cutoff", "theta_T": "Guidance.theta_T", "throttle": "Guidance.throttle"}
    g_vars = system.var_index.get("Guidance", {})
    for s in system.stop_conditions:
        v = g_vars.get(s.variable)
        if s.component == "Guidance" and v is not None and v.type == "Boolean":
            names["cutoff"] = f"Guidance.{s.variable}"
            break
    for c in system.connections:
        if c.start_element == "Guidance" and c.end_element == "Vehicle" and c.end_connector in ("theta_T", "throttle"):
            names[c.end_connector] = f"Guidance.{c.start_connector}"
    return names


def summary_of(system: Any, result: Any, params: Optional[Mapping[str, Any]] = None) -> dict:
    """The summary ``boostsim run`` writes: mission summary plus ``"run"`` for the mission, else generic."""
    generic = run_summary(result, system.name)
    if not is_mission(system):
        return generic
    params = dict(params or {})
    summary = summarize(result, params.get("Vehicle.m0"), params, signal_names(system))
    summary["si"] = si_values(summary)
    summary["run"] = generic
    return summary


def run_table(summary: Mapping[str, Any], title: str) -> Any:
    """A ``rich.table.Table`` of the generic summary: how the run ended and the final outputs."""
    from rich.table import Table

    t = Table(title=f"{title}: {summary['status']}", title_justify="left")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("unit")
    t.add_row("master", f"{summary['algorithm']}, step {summary['step_size_s']:g}", "s")
    t.add_row("macro steps", str(summary["steps"]), "")
    t.add_row("end time", "-" if summary["t_end_s"] is None else f"{summary['t_end_s']:.15g}", "s")
    t.add_row("wall time", f"{summary['wall_s']:.3f}", "s")
    for name, value in summary["final"].items():
        text = repr(value) if isinstance(value, str) else f"{value:.17g}" if isinstance(value, float) else str(value)
        t.add_row(f"{name} (final)", text, summary["units"].get(name, ""))
    return t


def summarize(result: Any, m0_kg: Optional[float] = None, params: Optional[Mapping[str, Any]] = None,
              names: Optional[Mapping[str, str]] = None) -> dict:
    """Summary dict of a run (see the module docstring and :data:`KEYS`).

    Args:
        result: the :class:`orchestrator.RunResult`.
        m0_kg: initial mass for ``payload_ratio`` (default ``params["Vehicle.m0"]``).
        params: parameter values used (:func:`used_parameters`); ``Guidance.h_final`` and
            ``Guidance.q_max`` give the targets, else the nominal mission's values are used.
        names: recorded names of ``cutoff``/``theta_T``/``throttle`` (:func:`signal_names`; default ``Guidance.*``).
    """
    names = {"cutoff": "Guidance.cutoff", "theta_T": "Guidance.theta_T", "throttle": "Guidance.throttle",
             **dict(names or {})}
    params = dict(params or {})
    if m0_kg is None:
        m0_kg = params.get("Vehicle.m0")
    # the mission's targets: what the guidance was given, else (a flight-software FMU that does
    # not expose them, e.g. GuidanceC) the mission's nominal values (the paper's, docs/guidance.md);
    # Phase: the codes of the ICD's Guidance.phase output. (Imported here: the guidance package costs
    # ~14 ms, which ``boostsim run`` spends while the simulation runs, see :func:`summary_modules`.)
    from fmus.guidance.computer import GuidanceSettings, Phase

    nominal = GuidanceSettings()
    target_source = "Guidance parameters" if "Guidance.h_final" in params else "nominal mission (GuidanceSettings)"
    h_f = params.get("Guidance.h_final", nominal.h_final)
    q_lim = params.get("Guidance.q_max", nominal.q_max)
    sig = result.signals
    n = len(result.time)

    def col(name: str) -> Optional[np.ndarray]:
        a = sig.get(name)
        return None if a is None or len(a) == 0 else np.asarray(a)

    cutoff_col = col(names["cutoff"])
    cut_rows = np.flatnonzero(cutoff_col) if cutoff_col is not None else np.array([], dtype=int)
    cut = cut_rows.size > 0
    i = int(cut_rows[0]) if cut else n - 1  # the state at cutoff (or the last one recorded)

    def at(name: str, row: int = i, scale: float = 1.0) -> Optional[float]:
        a = col(name)
        return None if a is None or row < 0 else _num(a[row] / scale)

    h = at("Vehicle.h")
    gamma_deg = at("Vehicle.gamma_i", scale=DEG)
    perigee = at("Vehicle.perigee", scale=FT)
    apogee_m = at("Vehicle.apogee")
    m = at("Vehicle.m")
    q = col("Vehicle.q")
    phase = col("Guidance.phase")
    throttle = col(names["throttle"])
    alt_err = None if h is None or h_f is None else (h - h_f) / FT

    q_dev = None
    if q is not None and phase is not None and q_lim:
        on = phase == Phase.Q_BOUNDARY
        if on.any():
            q_dev = float(np.max(np.abs(q[on] - q_lim)) / q_lim * 100.0)
    thr_min = None
    if throttle is not None:
        flying = ~cutoff_col.astype(bool) if cutoff_col is not None else np.ones(len(throttle), bool)
        if flying.any():
            thr_min = float(np.min(throttle[flying]))
    reached_terminal = phase is not None and bool((phase[: i + 1] == Phase.TERMINAL).any())
    theta_cmd, rate_achieved = col(names["theta_T"]), col("Vehicle.theta_T_rate")
    cmd_rate = reversals = None
    if theta_cmd is not None and n > 1:
        tt = np.asarray(result.time[: i + 1], dtype=float)
        cmd_rate = float(np.max(np.abs(np.diff(theta_cmd[: i + 1]) / np.diff(tt))) / DEG) if i > 0 else 0.0
        reversals = command_reversals(tt, theta_cmd[: i + 1],
                                      mode_switch_times(tt, {k: np.asarray(a)[: i + 1] for k, a in sig.items()}))[0]

    stopped_on_cutoff = result.stop_reason.startswith(f"stop condition {names['cutoff']}")
    q_max_psf = None if q is None else _num(np.max(q) / PSF)
    q_allowed = None if not q_lim else Q_LIMIT_ALLOWANCE * q_lim / PSF
    criteria = {
        "stopped_on_cutoff": {"value": stopped_on_cutoff, "ok": stopped_on_cutoff},
        "altitude_error_ft": {"value": alt_err, "limit": ALTITUDE_TOLERANCE_FT,
                              "ok": alt_err is not None and abs(alt_err) <= ALTITUDE_TOLERANCE_FT},
        "gamma_i_deg": {"value": gamma_deg, "limit": GAMMA_TOLERANCE_DEG,
                        "ok": gamma_deg is not None and abs(gamma_deg) <= GAMMA_TOLERANCE_DEG},
        "perigee_ft": {"value": perigee, "min": PERIGEE_MIN_FT,
                       "ok": perigee is not None and perigee > PERIGEE_MIN_FT},
        "q_max_psf": {"value": q_max_psf, "limit": q_allowed,
                      "ok": q_max_psf is not None and (q_allowed is None or q_max_psf <= q_allowed)},
    }
    if result.status != "ok":
        status = _first_line(result.status)
    else:
        failed = [k for k, c in criteria.items() if not c["ok"]]
        status = "orbit" if not failed else f"missed: {_why(failed[0], criteria[failed[0]], result.stop_reason)}"

    return {
        "status": status,
        "t_cutoff_s": _num(result.time[i]) if cut else None,
        "h_cutoff_ft": None if h is None else h / FT,
        "V_cutoff_fps": at("Vehicle.V_i", scale=FT),
        "gamma_i_cutoff_deg": gamma_deg,
        "altitude_error_ft": alt_err,
        "payload_ratio": None if m is None or not m0_kg else m / m0_kg,
        "apogee_ft": None if apogee_m is None or apogee_m >= UNBOUND_APOGEE_M else apogee_m / FT,
        "perigee_ft": perigee,
        "q_max_psf": q_max_psf,
        "q_boundary_dev_pct": q_dev,
        "throttle_min": thr_min,
        "replans": None if col("Guidance.replans") is None else int(col("Guidance.replans")[i]),
        "h1_initial_ft": at("Guidance.h1", 0, FT),
        "h1p_initial_s": at("Guidance.h1p", 0),
        "J_initial_predicted": at("Guidance.J_initial"),
        "J_terminal_predicted": at("Guidance.J_terminal") if reached_terminal else None,
        "theta_rate_cmd_max_dps": cmd_rate,
        "theta_rate_achieved_max_dps": None if rate_achieved is None else float(np.max(np.abs(rate_achieved[: i + 1])) / DEG),
        "theta_reversals_max": reversals,
        "steps": int(result.steps),
        "wall_s": float(result.wall_s),
        "fmu_time_s": float(result.fmu_time_s),
        "stop_reason": tidy_time(result.stop_reason),
        "reference": {"m0_slug": None if not m0_kg else m0_kg / SLUG,
                      "h_final_ft": None if h_f is None else h_f / FT,
                      "targets_from": target_source,
                      "q_max_limit_psf": None if q_lim is None else q_lim / PSF,
                      "run_status": result.status},
        "criteria": criteria,
    }


def _tidy_match(m: Any) -> str:
    text = m.group(1)
    short = repr(float(f"{float(text):.10g}"))
    return f"t={short if len(short) < len(text) else text}"


def tidy_time(text: str) -> str:
    """``t=239.10000000000002`` -> ``t=239.1`` (``t=1.0`` stays) in a message (float noise of the master's time grid)."""
    import re

    return re.sub(r"\bt=(-?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)", _tidy_match, text)


def _why(key: str, c: Mapping[str, Any], stop_reason: str) -> str:
    """One line for a failed criterion."""
    v = c.get("value")
    if key == "stopped_on_cutoff":
        return f"no cutoff ({tidy_time(stop_reason)})"
    if v is None:
        return f"{key} unknown (not recorded)"
    if key == "altitude_error_ft":
        return f"|altitude error| {abs(v):,.0f} ft > {c['limit']:,.0f} ft"
    if key == "gamma_i_deg":
        return f"|gamma_i| {abs(v):.3f} deg > {c['limit']:g} deg"
    if key == "perigee_ft":
        return f"perigee {v:,.0f} ft <= {c['min']:,.0f} ft"
    if key == "q_max_psf":
        return f"max q {v:.1f} psf > {c['limit']:.1f} psf ({Q_LIMIT_ALLOWANCE:g} q_max)"
    return key


#: label, unit and format of the keys shown in the table
_ROWS = {
    "t_cutoff_s": ("cutoff time", "s", "{:.1f}"),
    "h_cutoff_ft": ("altitude at cutoff (or end)", "ft", "{:,.0f}"),
    "V_cutoff_fps": ("inertial speed at cutoff (or end)", "ft/s", "{:,.1f}"),
    "gamma_i_cutoff_deg": ("inertial flight-path angle", "deg", "{:.3f}"),
    "altitude_error_ft": ("altitude error h - h_f", "ft", "{:,.0f}"),
    "payload_ratio": ("m / m0 at cutoff (or end)", "", "{:.4f}"),
    "apogee_ft": ("apogee altitude", "ft", "{:,.0f}"),
    "perigee_ft": ("perigee altitude", "ft", "{:,.0f}"),
    "q_max_psf": ("max dynamic pressure", "psf", "{:.1f}"),
    "q_boundary_dev_pct": ("max |q - q_max| on the q boundary", "%", "{:.2f}"),
    "throttle_min": ("min throttle", "", "{:.3f}"),
    "replans": ("re-plans", "", "{}"),
    "h1_initial_ft": ("initial h_1", "ft", "{:,.0f}"),
    "h1p_initial_s": ("initial h_1'", "s", "{:.3f}"),
    "J_initial_predicted": ("J predicted at t = 0", "", "{:.4f}"),
    "J_terminal_predicted": ("J predicted at h*", "", "{:.4f}"),
    "theta_rate_cmd_max_dps": ("max rate of the theta_T command", "deg/s", "{:.2f}"),
    "theta_rate_achieved_max_dps": ("max rate of the achieved theta_T", "deg/s", "{:.2f}"),
    "theta_reversals_max": ("max theta_T command reversals in 2 s (outside switches)", "", "{}"),
    "steps": ("macro steps", "", "{}"),
    "wall_s": ("wall time", "s", "{:.2f}"),
    "stop_reason": ("stop reason", "", "{}"),
}


def summary_modules() -> None:
    """Import what :func:`summary_of` and :func:`table` need (``boostsim run`` does it while it waits)."""
    import fmus.guidance.computer  # noqa: F401
    import rich.console  # noqa: F401
    import rich.table  # noqa: F401


def table(summary: Mapping[str, Any], title: str = "BoostAscent") -> Any:
    """A ``rich.table.Table`` of the summary."""
    from rich.table import Table

    t = Table(title=f"{title}: {summary['status']}", title_justify="left")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_column("unit")
    for key, (label, unit, fmt) in _ROWS.items():
        value = summary.get(key)
        text = "-" if value is None else fmt.format(value)
        t.add_row(label, tidy_time(text) if key == "stop_reason" else text, unit)
    return t
