"""Calibrate the unknown vehicle parameters against the paper's quantitative statements (issue 10).

    nice -n 10 .venv/bin/python tools/calibrate.py [--out out/calibration] [--workers 2] [--no-verify]
        [--centre m0=20000 isp=405 wing_area=2000 body_diameter=20] [--point m0=24000 ...]

Unknowns (both components carry them, as in every calibration run): m0, Isp, S_W (wing_area) and
the hypersonic lift through the body diameter of the Newtonian build-up (``body_diameter``; nose and
aft-body lift grow with its square / length), with T/W at lift-off > 1 (m0 < T/g0).

Targets fitted (the mutually consistent ones, docs/calibration.md): flown m_p/m0 = 0.08677 (alpha =
2 deg), +7.25 % payload at alpha = 15 deg vs 0, throttle 0.82 on A-B, J = 0.1214 at t = 0 by the
Reported, not fitted (the arithmetic of ``consistency``): J = 0.1214 at t = 0 by the paper's algorithm
as printed, h_1 = 160,000 ft, the terminal J = 0.103, "approaching 10 g", q within 5 %, the +6,800 ft
altitude error.

Search (modest, on the report's parallel runner: dask processes): ``--iterations`` (2) Gauss-Newton
steps, each from a design of the centre and one one-sided step in each unknown (5 points x 3
closed-loop runs: alpha 2, 0, 15 deg), minimum-norm, bounded to +-2 steps; then the fitted point
flown again (3 runs + alpha 5 and 10 deg for the shape of Fig. 15). m/m0 is taken at V_i = V_f
(interpolated, as ``boostsim report``'s convergence rows), not at the cutoff step. Deterministic: same inputs,
same numbers. Writes ``<out>/calibration.json`` and ``<out>/calibration.md``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmus.common.units import DEG, FT, LBF, SLUG  # noqa: E402
from fmus.guidance.computer import Phase  # noqa: E402
from fmus.vehicle.dynamics import VehicleParams  # noqa: E402

G0 = 9.80665
#: unknown -> (display factor to SI, display unit, finite-difference step in display units)
UNKNOWNS = {"m0": (SLUG, "slug", 2_000.0), "isp": (1.0, "s", 10.0), "wing_area": (FT**2, "ft^2", 1_000.0),
            "body_diameter": (FT, "ft", 8.0)}
#: fitted targets: key -> (paper value, weight)
TARGETS = {"payload_ratio": (0.08677, 1.0), "alpha15_gain_pct": (7.25, 1.0), "throttle_on_ab": (0.82, 1.0)}
#: reported next to the fit, not fitted (inconsistent with the targets above, or inequalities)
REPORTED = {"J_initial_paper": 0.1214, "h1_initial_paper_ft": 160_000.0, "J_terminal": 0.103, "max_accel_g": 10.0,
            "q_boundary_dev_pct": 5.0, "altitude_error_ft": 6_800.0}
ALPHAS = (2.0, 0.0, 15.0)


def overrides(point: dict[str, float], alpha_deg: float) -> tuple[str, ...]:
    out = []
    for name, value in point.items():
        out += [f"Vehicle.{name}={float(value)!r}", f"Guidance.{name}={float(value)!r}"]
    rad = alpha_deg * DEG
    return tuple(out + [f"Vehicle.alpha={rad!r}", f"Guidance.alpha={rad!r}"])


def fly(system: Path, points: list[dict[str, float]], alphas: tuple[float, ...], workers: int) -> list[list]:
    """Closed-loop runs of every point at every alpha (dask processes, as ``boostsim report``)."""
    import dask

    from boostsim import report

    jobs = [(system, f"p{i}-a{a:g}", overrides(p, a), None, None) for i, p in enumerate(points) for a in alphas]
    cases = dask.compute(*[dask.delayed(report._run_case_worker)(j) for j in jobs], scheduler="processes",
                         num_workers=workers)
    n = len(alphas)
    return [list(cases[i * n:(i + 1) * n]) for i in range(len(points))]


def paper_t0(point: dict[str, float], base_params: dict) -> dict[str, float]:
    """J and h_1 at t = 0 by the paper's algorithm as printed (plain Python, same parameters)."""
    from boostsim import report

    params = dict(base_params)
    params.update({f"Guidance.{k}": v for k, v in point.items()})
    t0 = report.initial_optimum(params)
    first = next(iter(t0.values()))  # "paper's algorithm as printed"
    return {"J": first["J"], "h1_ft": first["h1_ft"]}


def measures(cases: list, point: dict[str, float], base_params: dict) -> dict[str, float]:
    by_alpha = dict(zip(ALPHAS, cases))
    nominal = by_alpha[2.0]
    sig, s = nominal.signals, nominal.summary
    on_ab = sig["Guidance.phase"] == Phase.Q_BOUNDARY
    # m/m0 interpolated to the instant V_i = V_f: the cutoff mass itself moves in steps of one macro
    # step of mass flow (112 kg, 3.8e-4 in m/m0), too coarse for finite differences
    j = lambda c: c.summary.get("insertion", {}).get("payload_ratio", math.nan)  # noqa: E731
    j0, j15 = j(by_alpha[0.0]), j(by_alpha[15.0])
    t0 = paper_t0(point, base_params)
    return {
        "status": s["status"], "payload_ratio": j(nominal), "payload_ratio_at_cutoff": s["payload_ratio"],
        "alpha15_gain_pct": 100.0 * (j15 / j0 - 1.0) if j0 and j15 else math.nan,
        "throttle_on_ab": float(np.mean(sig["Guidance.throttle"][on_ab])) if on_ab.any() else math.nan,
        "J_initial_paper": t0["J"], "h1_initial_paper_ft": t0["h1_ft"],
        "J_terminal": s["J_terminal_predicted"], "q_boundary_dev_pct": s["q_boundary_dev_pct"],
        "max_accel_g": float(np.max(sig["Vehicle.V_i_dot"]) / G0), "altitude_error_ft": s["altitude_error_ft"],
        "statuses": {f"{a:g}": c.summary["status"] for a, c in by_alpha.items()},
    }


def residuals(m: dict[str, float]) -> np.ndarray:
    return np.array([w * (m[k] / target - 1.0) for k, (target, w) in TARGETS.items()])


def consistency() -> list[str]:
    """The arithmetic of which statements can hold together (docs/calibration.md)."""
    thrust = 1_000_000.0 * LBF
    j = TARGETS["payload_ratio"][0]
    m0_max = thrust / G0
    lines = [
        f"T/W at lift-off > 1 means m0 < T/g0 = {m0_max / SLUG:,.0f} slug.",
        f"At cutoff the engine is at full thrust and m = J m0, so a_f = T/(J m0) = (T/W0) g0 / J "
        f"> g0 / {j} = {1 / j:.2f} g for any T/W0 > 1: 'approaching 10 g' and m_p/m0 = {j} with the "
        "mass at cutoff = payload cannot both hold (10 g needs T/W0 = 10 J = "
        f"{10 * j:.4f} < 1, a vehicle that cannot lift off).",
        f"J predicted at t = 0 / J flown = 0.1214 / {j} = {0.1214 / j:.3f}: the flight loses "
        f"ln({0.1214 / j:.3f}) Isp g0 = {math.log(0.1214 / j):.3f} Isp g0 ({math.log(0.1214 / j) * 405 * G0:,.0f} m/s "
        "at Isp = 405 s) more than "
        "the quasi-steady prediction, a property of the guidance (normal acceleration neglected), nearly "
        "independent of m0 and S_W; with our guidance the same ratio is exp(dV/(Isp g0)) with dV the loss the "
        "prediction misses, so fitting both J's at once would need Isp to absorb a guidance property.",
        f"Terminal J / J flown = 0.103 / {j} = {0.103 / j:.3f}: {math.log(0.103 / j):.3f} Isp g0 "
        f"({math.log(0.103 / j) * 405 * G0:,.0f} m/s at 405 s) lost above h* beyond the terminal prediction.",
    ]
    return lines


LABELS = {"payload_ratio": ("payload ratio m_p/m0 flown (alpha = 2 deg, at V_i = V_f)", "{:.5f}"),
          "alpha15_gain_pct": ("payload gain alpha = 15 vs 0 deg (%)", "{:+.2f}"),
          "throttle_on_ab": ("mean throttle on A-B", "{:.3f}"),
          "J_initial_paper": ("J at t = 0, the paper's algorithm as printed", "{:.4f}"),
          "h1_initial_paper_ft": ("h_1 at t = 0, the paper's algorithm as printed (ft)", "{:,.0f}"),
          "J_terminal": ("J predicted by the terminal segment", "{:.4f}"),
          "max_accel_g": ("max acceleration (g)", "{:.2f}"),
          "q_boundary_dev_pct": ("max |q - q_max|/q_max on A-B (%)", "{:.2f}"),
          "altitude_error_ft": ("altitude error at cutoff (ft)", "{:+,.0f}")}


def table(result: dict) -> str:
    """Markdown: paper / before / after / residual for every statement, then the parameters."""
    before = result["design"][0]["measures"]
    after = result.get("verified", {}).get("measures", {})
    paper = {**{k: v for k, (v, _w) in TARGETS.items()}, **REPORTED}
    fmt = lambda f, x: "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f.format(x)  # noqa: E731
    rows = ["| statement | paper | before (start of the search) | after (fitted) | residual after | fitted? |",
            "|---|---|---|---|---|---|"]
    for k, (label, f) in LABELS.items():
        a = after.get(k)
        res = "-" if a is None else f"{100 * (a / paper[k] - 1):+.1f} %"
        rows.append(f"| {label} | {fmt(f, paper[k])} | {fmt(f, before.get(k))} | {fmt(f, a)} | {res} | "
                    f"{'yes' if k in TARGETS else 'no'} |")
    rows += ["", "| parameter | before | after |", "|---|---|---|"]
    for i, (k, (_f, unit, _s)) in enumerate(UNKNOWNS.items()):
        rows.append(f"| {k} ({unit}) | {result['design'][0]['point'][k]:,.6g} | {result['fitted'][k]:,.6g} |")
    rows += ["", "Sensitivity of the relative residuals to one step of each unknown (finite differences at the start of the "
             "search):", "", "| unknown (step) | " + " | ".join(TARGETS) + " |", "|---" * (len(TARGETS) + 1) + "|"]
    for k, sens in result["sensitivity_per_step"].items():
        rows.append(f"| {k} (+{UNKNOWNS[k][2]:g} {UNKNOWNS[k][1]}) | "
                    + " | ".join(f"{100 * sens[t]:+.2f} %" for t in TARGETS) + " |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/calibration"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--system", type=Path, default=Path("build/BoostAscent.ssp"))
    p.add_argument("--no-verify", action="store_true", help="stop after the Gauss-Newton steps")
    p.add_argument("--iterations", type=int, default=2, help="Gauss-Newton steps (each a new design, default 2)")
    p.add_argument("--table", action="store_true", help="only rewrite <out>/calibration.md from calibration.json")
    p.add_argument("--point", nargs="+", metavar="NAME=VALUE", help="verify this point instead of the fit "
                   "(display units, e.g. m0=24000 isp=405 wing_area=4000 body_diameter=20): the rounded defaults")
    p.add_argument("--centre", nargs="+", metavar="NAME=VALUE", help="start the search here instead of at the "
                   "defaults (display units, e.g. m0=20000 wing_area=2000: the vehicle before the calibration)")
    args = p.parse_args(argv)
    if args.table:
        (args.out / "calibration.md").write_text(table(json.loads((args.out / "calibration.json").read_text())))
        print((args.out / "calibration.md").read_text())
        return 0

    import orchestrator

    from boostsim import mission
    from boostsim.build_all import build

    t_start = time.perf_counter()
    if args.system == Path("build/BoostAscent.ssp"):
        build(args.system.parent, targets=[args.system.name])
    system = orchestrator.load(args.system)
    try:
        base_params = mission.used_parameters(system)
    finally:
        system.close()
    args.out.mkdir(parents=True, exist_ok=True)
    vp = VehicleParams()
    base = {k: getattr(vp, k) for k in UNKNOWNS}
    for item in args.centre or ():
        name, value = item.split("=", 1)
        if name not in UNKNOWNS:
            p.error(f"--centre {item}: {name} is not one of {', '.join(UNKNOWNS)}")
        base[name] = float(value) * UNKNOWNS[name][0]
    cache = args.out / "design.json"  # measures of the design points (a re-run after a failure reuses them)
    known = json.loads(cache.read_text()) if cache.is_file() else {}
    key = lambda pt: json.dumps({k: float(v) for k, v in sorted(pt.items())})  # noqa: E731
    centre, steps = dict(base), []
    for it in range(args.iterations):
        points = [dict(centre)] + [{**centre, k: centre[k] + step * factor} for k, (factor, _u, step) in UNKNOWNS.items()]
        todo = [pt for pt in points if key(pt) not in known]
        print(f"iteration {it + 1}: {len(points)} points x {len(ALPHAS)} runs ({len(todo)} to fly) on "
              f"{args.workers} workers ...", flush=True)
        for pt, r in zip(todo, fly(args.system, todo, ALPHAS, args.workers) if todo else []):
            known[key(pt)] = measures(r, pt, base_params)
        cache.write_text(json.dumps(known, indent=1, default=str) + "\n")
        ms = [known[key(pt)] for pt in points]
        r0 = residuals(ms[0])
        jac = np.stack([(residuals(m) - r0) for m in ms[1:]], axis=1)  # per display step
        # Gauss-Newton on the display-step scale (minimum norm: 3 targets, 4 unknowns), +-2 steps
        delta, *_ = np.linalg.lstsq(jac, -r0, rcond=None)
        delta = np.clip(delta, -2.0, 2.0)
        fitted = {k: float(centre[k] + d * UNKNOWNS[k][2] * UNKNOWNS[k][0]) for k, d in zip(UNKNOWNS, delta)}
        fitted["m0"] = min(fitted["m0"], 0.95 * 1_000_000.0 * LBF / G0)  # keep T/W0 >= 1.05
        steps.append({"centre": {k: v / UNKNOWNS[k][0] for k, v in centre.items()}, "residuals": dict(zip(TARGETS, r0.tolist())),
                      "sensitivity_per_step": {k: dict(zip(TARGETS, jac[:, i].tolist())) for i, k in enumerate(UNKNOWNS)},
                      "predicted_residuals": dict(zip(TARGETS, (r0 + jac @ delta).tolist()))})
        if it == 0:
            design0, jac0 = [{"point": {k: v / UNKNOWNS[k][0] for k, v in pt.items()}, "measures": m}
                             for pt, m in zip(points, ms)], jac
        centre = fitted
    points, ms, jac = None, None, jac0
    result = {"command": "nice -n 10 .venv/bin/python tools/calibrate.py " + " ".join(sys.argv[1:]),
              "consistency": consistency(), "unknowns": {k: {"unit": u, "step": s} for k, (_f, u, s) in UNKNOWNS.items()},
              "design": design0, "iterations": steps,
              "sensitivity_per_step": {k: dict(zip(TARGETS, jac[:, i].tolist())) for i, k in enumerate(UNKNOWNS)},
              "fitted": {k: v / UNKNOWNS[k][0] for k, v in fitted.items()},
              "predicted_residuals": steps[-1]["predicted_residuals"]}
    if args.point:  # a rounded point next to the fit, e.g. the chosen defaults
        given = dict(item.split("=", 1) for item in args.point)
        fitted = {k: float(given[k]) * UNKNOWNS[k][0] if k in given else fitted[k] for k in UNKNOWNS}
        result["fitted"] = {k: v / UNKNOWNS[k][0] for k, v in fitted.items()}
        result["fitted_by"] = "--point " + " ".join(args.point)
    if not args.no_verify:
        print("verifying the fitted point ...", flush=True)
        (check,) = fly(args.system, [fitted], ALPHAS + (5.0, 10.0), args.workers)
        m = measures(check[:3], fitted, base_params)
        curve = {f"{a:g}": c.summary.get("insertion", {}).get("payload_ratio") for a, c in zip(ALPHAS + (5.0, 10.0), check)}
        result["verified"] = {"measures": m, "residuals": dict(zip(TARGETS, residuals(m).tolist())),
                              "payload_vs_alpha": curve}
        result["baseline_residuals"] = steps[0]["residuals"]
    result["wall_s"] = time.perf_counter() - t_start
    (args.out / "calibration.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
    (args.out / "calibration.md").write_text(table(result))
    print(json.dumps({k: result[k] for k in ("fitted", "predicted_residuals")}, indent=2))
    if "verified" in result:
        print(json.dumps(result["verified"], indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
