"""``boostsim report``: fly the cases the comparison needs, draw the paper's figures, tabulate.

Figures in the spirit of the paper's Figs. 9-15 (PNG, paper units) and ``report.md``: each
number the paper states next to ours. Cases: the nominal mission, the same at half the
communication step (convergence), an angle-of-attack sweep (Fig. 15, run in parallel with
dask) and the t = 0 profile optimisation in both optimiser modes (plain Python, no FMI).
Each case is flown by :func:`boostsim.flight.fly`; the figures are drawn by :mod:`boostsim.report_figures`.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from fmus.common.units import DEG, FT, LBF, PSF, SLUG
from fmus.guidance.computer import Phase

from .report_figures import draw_figures  # the figures; this module flies and tabulates

#: the paper's numbers ("Results and Discussion", "Application")
PAPER = {
    "h1_initial_ft": 160_000.0,
    "h1p_initial_s": 0.0,
    "J_initial": 0.1214,
    "J_terminal": 0.103,
    "payload_ratio": 0.08677,
    "altitude_error_ft": 6_800.0,
    "throttle_on_ab": 0.82,
    "q_boundary_dev_pct": 5.0,
    "alpha15_gain_pct": 7.25,
    "max_accel_g": 10.0,
}
ALPHAS_DEG = (0.0, 2.0, 5.0, 10.0, 15.0)
#: relative Isp perturbations of the alpha sweep: the adaptive re-planning makes the flown J
#: sensitive to tiny changes (discrete re-plan instants), so each point is a small ensemble
ENSEMBLE = (-1e-6, 0.0, 1e-6)


@dataclass
class Case:
    """One run of the system: its overrides, step, and what came out."""

    name: str
    overrides: list[str] = field(default_factory=list)
    step: Optional[float] = None
    summary: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))


def run_case(system_path: Path, name: str, overrides: Sequence[str] = (), step: Optional[float] = None,
             out_dir: Optional[Path] = None) -> Case:
    """Fly ``system_path`` once (:func:`boostsim.flight.fly`) and summarise it."""
    from .flight import FlightCase, fly

    flown = fly(FlightCase(system=Path(system_path), overrides=list(overrides), step=step, out_dir=out_dir,
                           output_name=f"results-{name}" if out_dir else None))
    result, params = flown.result, flown.params
    summary = flown.mission_summary
    summary["insertion"] = state_at_velocity(result.time, result.signals, params.get("Guidance.v_final"))
    return Case(name, list(overrides), step, summary, dict(result.signals), np.asarray(result.time))


def _run_case_worker(args: tuple) -> Case:
    return run_case(*args)


def state_at_velocity(t: np.ndarray, signals: dict[str, np.ndarray], v_target: Optional[float]) -> dict[str, Any]:
    """Vehicle state interpolated to the instant V_i crosses ``v_target`` (the ideal cutoff).

    The engine is cut on the first communication point with V_i >= V_f, up to one step late;
    interpolating removes that quantisation so that step-size convergence is judged on the
    trajectory itself.
    """
    v = signals.get("Vehicle.V_i")
    if v is None or v_target is None or not np.any(v >= v_target):
        return {}
    k = int(np.argmax(v >= v_target))
    if k == 0:
        return {}
    w = (v_target - v[k - 1]) / (v[k] - v[k - 1])

    def at(name: str) -> float:
        y = signals[name]
        return float(y[k - 1] + w * (y[k] - y[k - 1]))

    m0 = float(signals["Vehicle.m"][0])
    return {"t_s": float(t[k - 1] + w * (t[k] - t[k - 1])), "h_ft": at("Vehicle.h") / FT,
            "gamma_i_deg": at("Vehicle.gamma_i") / DEG, "payload_ratio": at("Vehicle.m") / m0}


def initial_optimum(params: dict[str, Any]) -> dict[str, dict[str, float]]:
    """h_1, h_1', J of the t = 0 optimisation in both modes, with and without the penalty."""
    from fmus.guidance import payload
    from fmus.guidance.computer import GuidanceSettings
    from fmus.guidance.flight_model import OnboardModel
    from fmus.vehicle.dynamics import VehicleParams

    def pick(component: str, cls: Any) -> dict[str, Any]:
        names = cls.__dataclass_fields__
        return {k.split(".", 1)[1]: v for k, v in params.items()
                if k.startswith(component + ".") and k.split(".", 1)[1] in names}

    vp = VehicleParams(**pick("Guidance", VehicleParams))
    gs = GuidanceSettings(**pick("Guidance", GuidanceSettings))
    model = OnboardModel.from_vehicle(vp, centrifugal=gs.centrifugal)
    start = (model.v_surface, 0.0, 0.0)
    base = gs.targets().__dict__
    cases = {
        "paper's algorithm as printed (SIGNUM, its stop rule, J of Eq. B2)":
            (payload.optimise_signum, {"gimbal_penalty": 0.0, "signum_refinements": 0}),
        "nominal: SIGNUM + %d step halvings + feasibility penalty" % gs.signum_refinements:
            (payload.optimise_signum, {}),
        "modern: L-BFGS-B + feasibility penalty": (payload.optimise_scipy, {}),
        "modern: L-BFGS-B, J of Eq. B2": (payload.optimise_scipy, {"gimbal_penalty": 0.0}),
    }
    out = {}
    for label, (optimise, changes) in cases.items():
        targets = payload.Targets(**{**base, **changes})
        t0 = time.perf_counter()
        r = optimise(start, vp.m0, model, targets, gs.h1_guess, gs.h1p_guess)
        out[label] = {"h1_ft": r.h1 / FT, "h1p_s": r.h1p, "J": r.J, "iterations": r.iterations,
                      "ms": 1000 * (time.perf_counter() - t0)}
    return out


# -- the table --------------------------------------------------------------------------------
def _fraction(mask: np.ndarray, where: np.ndarray) -> float:
    return float(np.count_nonzero(mask & where) / max(np.count_nonzero(where), 1))


def comparison(nominal: Case, half_step: Case, sweep: list[tuple[float, float]], t0: dict, params: dict) -> list[tuple]:
    """Rows (quantity, paper, ours, note)."""
    s = nominal.summary
    sig = nominal.signals
    v = sig["Vehicle.V_i"] / FT
    theta = sig["Guidance.theta_T"]
    phase = sig["Guidance.phase"]
    on_ab = phase == Phase.Q_BOUNDARY
    lo, hi = params["Guidance.theta_min"], params["Guidance.theta_max"]
    early = (v < 5000) & (phase < Phase.CUTOFF)
    middle = (v >= 5500) & (v <= 12500)
    alpha_gain = None
    if sweep:
        by_alpha = {a: j for a, j, *_ in sweep}
        if 0.0 in by_alpha and 15.0 in by_alpha:
            alpha_gain = 100 * (by_alpha[15.0] / by_alpha[0.0] - 1)
    paper_t0 = next(iter(t0.values()))  # the paper's algorithm as printed
    ins, ins2 = s.get("insertion", {}), half_step.summary.get("insertion", {})
    rows = [
        ("status", "orbit", s["status"], "criteria: |h - h_f| <= 7,000 ft, |gamma_i| <= 1 deg, perigee > 300,000 ft, max q <= 1.05 q_max"),
        ("h_1 of the t = 0 profile (ft)", PAPER["h1_initial_ft"], s["h1_initial_ft"], "nominal optimiser (see t = 0 table)"),
        ("h_1' of the t = 0 profile (s)", PAPER["h1p_initial_s"], s["h1p_initial_s"], ""),
        ("J predicted at t = 0", PAPER["J_initial"], s["J_initial_predicted"], ""),
        ("J predicted at t = 0 by the paper's algorithm as printed", PAPER["J_initial"], paper_t0["J"],
         "SIGNUM (B3) with its stop rule, J of Eq. (B2): h_1 = %.0f ft, h_1' = %.1f s"
         % (paper_t0["h1_ft"], paper_t0["h1p_s"])),
        ("J predicted by the terminal segment", PAPER["J_terminal"], s["J_terminal_predicted"], ""),
        ("payload ratio m_p/m0 flown", PAPER["payload_ratio"], s["payload_ratio"],
         "%+.1f%% vs the paper" % (100 * (s["payload_ratio"] / PAPER["payload_ratio"] - 1))),
        ("final altitude error (ft)", PAPER["altitude_error_ft"], s["altitude_error_ft"], ""),
        ("gamma_i at cutoff (deg)", None, s["gamma_i_cutoff_deg"], "paper: not stated"),
        ("perigee (ft)", None, s["perigee_ft"], "Hohmann transfer orbit perigee = h_f"),
        ("throttle on A-B (mean)", PAPER["throttle_on_ab"], float(np.mean(sig["Guidance.throttle"][on_ab])) if on_ab.any() else None,
         "min %.3f" % s["throttle_min"]),
        ("max |q - q_max|/q_max on A-B (%)", PAPER["q_boundary_dev_pct"], s["q_boundary_dev_pct"], ""),
        ("max q (psf)", 575.0, s["q_max_psf"], "limit 575 psf"),
        ("gimbal at upper limit, V_i < 5,000 ft/s (fraction of time)", "often", _fraction(theta >= hi - 1e-9, early), ""),
        ("gimbal at lower limit, 5,500-12,500 ft/s (fraction)", "mostly", _fraction(theta <= lo + 1e-9, middle), ""),
        ("max acceleration (g)", PAPER["max_accel_g"], float(np.max(sig["Vehicle.V_i_dot"]) / 9.80665), "'approaching 10 g'"),
        ("payload gain at alpha = 15 deg vs 0 (%)", PAPER["alpha15_gain_pct"], alpha_gain, "Fig. 15"),
        ("re-plans in the initial phase", None, s["replans"], ""),
        ("max rate of the theta_T command (deg/s)", None, s.get("theta_rate_cmd_max_dps"),
         "guidance bound theta_rate_max; the paper's law: 719 (docs/guidance.md)"),
        ("max rate of the achieved theta_T (deg/s)", None, s.get("theta_rate_achieved_max_dps"), "actuator limit 10 deg/s"),
        ("max command reversals in 2 s, outside mode switches", None, s.get("theta_reversals_max"),
         "the paper's law: 20 (docs/guidance.md)"),
        ("step 0.1 -> 0.05 s: altitude at V_f (change, %)", "< 0.1", 100 * abs(ins2["h_ft"] / ins["h_ft"] - 1) if ins and ins2 else None,
         "interpolated to V_i = V_f"),
        ("step 0.1 -> 0.05 s: payload ratio at V_f (change)", "< 0.001", abs(ins2["payload_ratio"] - ins["payload_ratio"]) if ins and ins2 else None, ""),
    ]
    return rows


def _fmt(x: Any) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        if abs(x) >= 1000:
            return f"{x:,.0f}"
        return f"{x:.4g}"
    return str(x)


def write_markdown(rows: list[tuple], t0: dict, sweep: list, figures: list[Path], command: str, out: Path,
                   copy_to: Optional[Path] = None) -> Path:
    lines = ["# BoostAscent against the paper", "", f"Made by `{command}`.", "",
             "| quantity | paper | ours | note |", "|---|---|---|---|"]
    lines += [f"| {q} | {_fmt(p)} | {_fmt(o)} | {n} |" for q, p, o, n in rows]
    lines += ["", "## The t = 0 optimisation (plain Python, same parameters)", "",
              "| optimiser | h_1 (ft) | h_1' (s) | J | iterations | ms |", "|---|---|---|---|---|---|"]
    lines += [f"| {k} | {v['h1_ft']:,.0f} | {v['h1p_s']:.2f} | {v['J']:.4f} | {v['iterations']} | {v['ms']:.0f} |"
              for k, v in t0.items()]
    lines += ["", "## Payload ratio vs angle of attack (Fig. 15)", "",
              f"Each alpha is flown {len(ENSEMBLE)} times with Isp (vehicle and guidance) perturbed by "
              f"{', '.join(f'{e:+g}' for e in ENSEMBLE)} (relative): the spread is the sensitivity of the adaptive "
              "re-planning to its discrete re-plan instants, not noise in the co-simulation (which is deterministic).",
              "", "| alpha (deg) | m_p/m0 (mean) | min | max |", "|---|---|---|---|"]
    lines += [f"| {a:g} | {j:.5f} | {lo:.5f} | {hi:.5f} |" for a, j, lo, hi in sweep]
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    if copy_to is not None:  # e.g. docs/results.md, with the figure links relative to it
        import os

        rel = os.path.relpath(out.resolve(), copy_to.resolve().parent)
        text = "\n".join(lines).replace("](fig", f"]({rel}/fig")
        copy_to.write_text(text + "\n")
    return path


def make_report(system_path: Path, out: Path, alphas: Sequence[float] = ALPHAS_DEG, workers: int = 2,
                command: str = "boostsim report", log: Callable[[str], None] = print,
                markdown_copy: Optional[Path] = None, optimum: bool = True) -> Path:
    """Run every case, draw the figures, write ``report.md``; returns its path.

    ``optimum``: also solve the optimal-control reference ascent (boostsim.optimum, ~10 s) and add
    its rows and figures."""
    import dask

    import orchestrator

    from . import mission

    out.mkdir(parents=True, exist_ok=True)
    system = orchestrator.load(system_path)
    try:
        params = mission.used_parameters(system)
        step = system.step_size
    finally:
        system.close()
    jobs = [(system_path, "nominal", (), None, out), (system_path, "half_step", (), step / 2, None)]
    isp = params["Vehicle.isp"]
    for a in alphas:
        rad = a * DEG
        for k, eps in enumerate(ENSEMBLE):
            jobs.append((system_path, f"alpha{a:g}-{k}", (f"Vehicle.alpha={rad!r}", f"Guidance.alpha={rad!r}",
                                                         f"Vehicle.isp={isp * (1 + eps)!r}",
                                                         f"Guidance.isp={isp * (1 + eps)!r}"), None, None))
    log(f"flying {len(jobs)} cases (nominal, half step, alpha sweep {list(alphas)} deg) on {workers} workers ...")
    tasks = [dask.delayed(_run_case_worker)(j, dask_key_name=f"case-{j[1]}") for j in jobs]
    with _CaseProgress(len(jobs), log):
        cases = dask.compute(*tasks, scheduler="processes", num_workers=workers, chunksize=1)
    nominal, half = cases[0], cases[1]
    runs = cases[2:]
    n = len(ENSEMBLE)
    sweep = []
    for i, a in enumerate(alphas):
        js = [c.summary["payload_ratio"] for c in runs[i * n:(i + 1) * n] if c.summary["payload_ratio"] is not None]
        sweep.append((a, float(np.mean(js)), float(np.min(js)), float(np.max(js))))
    log("optimising the t = 0 profile in both modes ...")
    t0 = initial_optimum(params)
    figures = draw_figures(nominal, sweep, params, out)
    rows = comparison(nominal, half, sweep, t0, params)
    optimum_numbers: dict[str, Any] = {}
    if optimum:
        log("solving the optimal-control reference ascent (CasADi + IPOPT) ...")
        from .optimum.study import report_section

        optimum_rows, optimum_figures, optimum_numbers = report_section(nominal, sweep, params, out)
        rows += optimum_rows
        figures += optimum_figures
    (out / "report.json").write_text(json.dumps({"rows": rows, "t0": t0, "sweep": sweep,
                                                 "nominal": nominal.summary, "half_step": half.summary,
                                                 "optimum": optimum_numbers},
                                                indent=2, default=str) + "\n")
    md = write_markdown(rows, t0, sweep, figures, command, out, markdown_copy)
    print_comparison(rows, log)
    return md


def print_comparison(rows: list[tuple], log: Callable[[str], None] = print) -> None:
    """The comparison table (paper vs ours) as text, as report.md has it."""
    width = [max(len(str(_fmt(r[i]))) for r in rows + [("quantity", "paper", "ours", "")]) for i in range(3)]
    log("")
    log(f"{'quantity':<{width[0]}}  {'paper':>{width[1]}}  {'ours':>{width[2]}}")
    for q, p, o, _n in rows:
        log(f"{_fmt(q):<{width[0]}}  {_fmt(p):>{width[1]}}  {_fmt(o):>{width[2]}}")


class _CaseProgress:
    """One line per finished case (dask local-scheduler callback, runs in this process)."""

    def __init__(self, total: int, log: Callable[[str], None]) -> None:
        from dask.callbacks import Callback

        self.total, self.log, self.done, self.t0 = total, log, 0, time.perf_counter()
        outer = self

        class _Posttask(Callback):
            def _posttask(self, key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
                if isinstance(key, str) and key.startswith("case-") and hasattr(result, "summary"):
                    outer.finished(key[len("case-"):], result.summary)

        self.callback = _Posttask()

    def finished(self, name: str, summary: dict) -> None:
        self.done += 1
        j = summary.get("payload_ratio")
        self.log(f"  [{self.done}/{self.total}] {name}: {summary.get('status')}"
                 + ("" if j is None else f", m/m0 {j:.4f}") + f" ({time.perf_counter() - self.t0:.0f} s)")

    def __enter__(self) -> "_CaseProgress":
        self.callback.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.callback.__exit__(*exc)
