"""``boostsim optimum``: solve, optionally replay through the co-simulation, sweep alpha, compare.

Writes ``<out>/optimum.json`` (every number printed), ``<out>/optimum.csv`` (the finest mesh's
trajectory), ``<out>/optimum_table.ssv`` (the GuidanceC table of the replay) and the figures.
Exit codes: 0 solved; 1 the solve failed (IPOPT's status named: infeasible target, time-out), or the
replay failed; 2 bad input refused before any solve (options, --set, non-physical parameters, a missing
system or replay system, an unusable --out); 130/143 interrupted by SIGINT/SIGTERM.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path
from typing import Any

from fmus.common.units import DEG, FT, PSF

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
IPOPT_MESSAGES = {"Solve_Succeeded": "Optimal Solution Found",
                  "Solved_To_Acceptable_Level": "Solved To Acceptable Level",
                  "Infeasible_Problem_Detected": "Converged to a point of local infeasibility. Problem may be infeasible",
                  "Maximum_Iterations_Exceeded": "Maximum Number of Iterations Exceeded",
                  "Maximum_WallTime_Exceeded": "Maximum wall time exceeded",
                  "Maximum_CpuTime_Exceeded": "Maximum CPU time exceeded",
                  "Restoration_Failed": "Restoration Failed"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``boostsim optimum`` (no CasADi import: ``boostsim --help`` stays fast)."""
    p.add_argument("ssp", nargs="?", help="system whose Vehicle/Guidance parameters define the problem "
                                          "(default: <build-dir>/BoostAscent.ssp, built first)")
    p.add_argument("--meshes", default="40,80,160",
                   help="collocation intervals of the successive meshes, comma-separated (default: 40,80,160)")
    p.add_argument("--refine", type=int, default=0, metavar="PASSES",
                   help="after the equal meshes, passes of error-driven refinement: bisect the intervals whose "
                        "local error is above 1/4 of the largest (default: 0)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter of the system, SI (e.g. Vehicle.alpha=0.1, Guidance.q_max=20000)")
    p.add_argument("--theta-rate-max", type=float, default=None, metavar="DEG_PER_S",
                   help="gimbal rate limit |dtheta_T/dt| [deg/s]; 0: none (default: the Vehicle's tvc_rate_limit "
                        "unless tvc_ideal)")
    p.add_argument("--replay", action="store_true",
                   help="fly each mesh's optimal controls open-loop through Vehicle.fmu (BoostAscent-CGuidance.ssp "
                        "as a table player) and compare the state at V_f")
    p.add_argument("--replay-step", type=float, default=None, help="communication step of the replay [s] "
                                                                     "(default: the system's, 0.1)")
    p.add_argument("--replay-actuator", action="store_true",
                   help="replay with the system's thrust-vector actuator (default: Vehicle.tvc_ideal=true, since "
                        "the optimiser models only its rate limit, not its lag)")
    p.add_argument("--sweep", action="store_true", help="also solve alpha = 0, 2, 5, 10, 15 deg (warm starts)")
    p.add_argument("--sweep-cold", action="store_true",
                   help="with --sweep: also solve each alpha without warm start (to measure what it saves)")
    p.add_argument("--compare", action="store_true",
                   help="fly the adaptive guidance (the system) at the same alpha(s) and compare payloads")
    p.add_argument("--timeout", type=float, default=300.0,
                   help="wall-time limit of all IPOPT solves together [s] (default: 300)")
    p.add_argument("--out", default="out/optimum", help="folder for optimum.json/.csv, table and figures")
    p.add_argument("--build-dir", default="build", help="where the default systems are built (default: build)")
    p.add_argument("--verbose", action="store_true", help="print IPOPT's iteration log")


def _meshes(text: str) -> list[int]:
    try:
        meshes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--meshes {text!r}: expected comma-separated integers, e.g. 40,80,160") from None
    if not meshes or any(n < 4 or n > 5000 for n in meshes):
        raise ValueError(f"--meshes {text!r}: each mesh needs 4..5000 intervals")
    return meshes


def _fail(message: str, code: int = EXIT_FAILED) -> int:
    print(f"error: {message}", file=sys.stderr)
    return code


def main(args: argparse.Namespace, system_path: Path) -> int:
    """``boostsim optimum``; SIGINT/SIGTERM end it with one line and 130/143 (README "Exit codes")."""
    from ..cli import EXIT_INTERRUPTED, EXIT_TERMINATED

    received: list[int] = []

    def on_signal(signum: int, frame: object) -> None:
        received.append(signum)
        raise KeyboardInterrupt  # inside an IPOPT callback CasADi turns it into a failed solve: see _main

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _main(args, system_path, received)
    except KeyboardInterrupt:
        term = signal.SIGTERM in received
        print(f"error: interrupted by {'SIGTERM' if term else 'SIGINT'}", file=sys.stderr)
        return EXIT_TERMINATED if term else EXIT_INTERRUPTED
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _main(args: argparse.Namespace, system_path: Path, received: list[int]) -> int:
    def stop_if_signalled() -> None:
        if received:  # a signal during a solve: IPOPT reports a failure, it is an interruption
            raise KeyboardInterrupt

    import orchestrator
    from orchestrator import OrchestratorError
    from rich.console import Console
    from rich.table import Table

    from .. import mission as mission_summary
    from . import study
    from .collocation import solve
    from .replay import replay

    try:
        meshes = _meshes(args.meshes)
    except ValueError as e:
        return _fail(str(e), EXIT_USAGE)
    if not 0 <= args.refine <= 20:
        return _fail(f"--refine {args.refine}: must be 0..20 passes", EXIT_USAGE)
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        return _fail(f"--timeout {args.timeout!r}: must be a positive number of seconds", EXIT_USAGE)
    if args.theta_rate_max is not None and not (args.theta_rate_max >= 0 and math.isfinite(args.theta_rate_max)):
        return _fail(f"--theta-rate-max {args.theta_rate_max!r}: must be a rate >= 0 in deg/s", EXIT_USAGE)
    if args.replay_step is not None and not (args.replay_step > 0 and math.isfinite(args.replay_step)):
        return _fail(f"--replay-step {args.replay_step!r}: must be a positive number of seconds", EXIT_USAGE)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _fail(f"--out {args.out}: exists and is not a folder", EXIT_USAGE)
    c_system = Path(args.build_dir) / "BoostAscent-CGuidance.ssp" if args.ssp is None else \
        Path(args.ssp).with_name("BoostAscent-CGuidance.ssp")
    if args.replay and not c_system.exists():  # checked before the solves, not after them
        return _fail(f"{c_system}: file not found (the replay flies the C guidance system; boostsim build)",
                     EXIT_USAGE)
    try:
        system = orchestrator.load(system_path)
        try:
            params = mission_summary.used_parameters(system, args.overrides)
        finally:
            system.close()
    except OrchestratorError as e:
        from ..cli import _error

        _error(e)
        return EXIT_USAGE
    try:
        model, target = study.problem(params, None if args.theta_rate_max is None else args.theta_rate_max * DEG)
    except KeyError as e:
        return _fail(f"{system_path}: the system has no parameter {e.args[0]} (needs Vehicle and Guidance)", EXIT_USAGE)
    except ValueError as e:
        return _fail(f"optimum: bad parameter: {e}", EXIT_USAGE)
    console = Console(width=max(120, Console().width))
    sols = solve(model, target, meshes, timeout=args.timeout, verbose=args.verbose, refine=args.refine)
    stop_if_signalled()
    rate = "no gimbal rate limit" if target.theta_rate_max is None else \
        f"|dtheta_T/dt| <= {target.theta_rate_max / DEG:g} deg/s"
    tab = Table(title=f"Maximum-payload ascent, alpha = {model.alpha / DEG:g} deg, {rate} (Hermite-Simpson, IPOPT)")
    for col in ("intervals", "IPOPT", "iterations", "solve s", "t_f (s)", "m_p/m0", "h_f (ft)", "gamma_f (deg)",
                "max q (psf)"):
        tab.add_column(col, justify="right")
    for s in sols:
        tab.add_row(str(s.intervals), IPOPT_MESSAGES.get(s.status, s.status), str(s.iterations), f"{s.wall_s:.2f}",
                    f"{s.t_final:.2f}", f"{s.payload_ratio:.6f}", f"{s.altitude[-1] / FT:,.0f}",
                    f"{s.x[-1, 2] / DEG:.4f}", f"{s.q.max() / PSF:.2f}")
    console.print(tab)
    result: dict[str, Any] = {"system": str(system_path), "overrides": list(args.overrides),
                              "meshes": [study.summary(s) for s in sols]}
    if args.refine:
        import numpy as np

        from .collocation import interval_errors

        for s, row in zip(sols, result["meshes"]):
            dts = np.diff(s.t[::2])
            row.update(max_local_error=float(interval_errors(s).max()), dt_min_s=float(dts.min()),
                       dt_max_s=float(dts.max()))
            print(f"mesh of {s.intervals} intervals ({dts.min():.2f}-{dts.max():.2f} s): largest local error "
                  f"(scaled state) {row['max_local_error']:.2e}, m_p/m0 = {s.payload_ratio:.7f}")
    if not sols or not sols[-1].success:
        last = sols[-1] if sols else None
        where = f"on the {last.intervals}-interval mesh: " + IPOPT_MESSAGES.get(last.status, last.status) \
            if last is not None else "time-out before the first mesh was solved"
        study.write_json(out / "optimum.json", result)
        return _fail(f"optimum: IPOPT failed {where} "
                     f"(target V_f = {target.v_final / FT:,.0f} ft/s, h_f = {target.h_final / FT:,.0f} ft; "
                     f"--timeout {args.timeout:g} s)")
    best = sols[-1]
    print(f"IPOPT: {IPOPT_MESSAGES.get(best.status, best.status)} on the {best.intervals}-interval mesh: "
          f"m_p/m0 = {best.payload_ratio:.6f}, t_f = {best.t_final:.2f} s ({best.iterations} iterations, "
          f"{best.wall_s:.2f} s)")
    if len(sols) >= 2:
        result["mesh_change_payload"] = abs(sols[-1].payload_ratio - sols[-2].payload_ratio)
    result["arcs"] = study.arcs(best)
    study.trajectory_csv(best, out / "optimum.csv")
    flown_case = None
    failed = False
    if args.replay:
        rt = Table(title=f"Open-loop replay through Vehicle.fmu ({c_system.name}), state at V_i = V_f")
        for col in ("intervals", "status", "h - h_opt (ft)", "gamma - gamma_opt (deg)", "m/m0 replay",
                    "m/m0 - optimum", "max q (psf)"):
            rt.add_column(col, justify="right")
        result["replay"] = []
        for s in sols:
            r = replay(s, c_system, step=args.replay_step, ideal_actuator=not args.replay_actuator)
            result["replay"].append({"intervals": s.intervals, "status": r.status, "dh_ft": r.dh / FT,
                                     "dgamma_deg": r.dgamma / DEG, "payload_ratio": r.payload_ratio,
                                     "dpayload": r.dpayload, "q_max_psf": r.q_max / PSF, "t_final_s": r.t_final})
            rt.add_row(str(s.intervals), r.status, f"{r.dh / FT:+,.0f}", f"{r.dgamma / DEG:+.4f}",
                       f"{r.payload_ratio:.6f}", f"{r.dpayload:+.6f}", f"{r.q_max / PSF:.1f}")
            failed |= r.status != "ok"
        (out / "optimum_table.ssv").write_text(r.table_ssv)
        console.print(rt)
        from .replay import error_budget

        budget = error_budget(best)
        result["error_budget"] = budget
        for name, d in budget.items():
            print(f"error budget, the optimiser's ODE flown with {name} (RK4 0.01 s): h {d['dh_ft']:+,.0f} ft, "
                  f"gamma_i {d['dgamma_deg']:+.4f} deg, m/m0 {d['dpayload']:+.6f}")
    if args.compare:
        from ..report import run_case

        flown_case = run_case(system_path, "guidance", [f"{k}={v!r}" for k, v in _alpha_overrides(model.alpha)]
                              + list(args.overrides))
        j = flown_case.summary.get("payload_ratio")
        result["guidance"] = {"payload_ratio": j, "status": flown_case.summary.get("status"),
                              "ratio_to_optimum": None if j is None else j / best.payload_ratio}
        result["guidance_arcs"] = study.guidance_arcs(flown_case.time, flown_case.signals, target)
        for arc in result["guidance_arcs"]:
            extra = f", throttle {arc['throttle_min']:.3f}-{arc['throttle_max']:.3f}" if "throttle_min" in arc else ""
            print(f"guidance flown: {arc['constraint']} for t = {arc['t0_s']:.1f}-{arc['t1_s']:.1f} s, "
                  f"V_i = {arc['V0_fps']:,.0f}-{arc['V1_fps']:,.0f} ft/s{extra}")
        for arc in result["arcs"]:
            print(f"optimum: {arc['constraint']} for t = {arc['t0_s']:.1f}-{arc['t1_s']:.1f} s, "
                  f"V_i = {arc['V0_fps']:,.0f}-{arc['V1_fps']:,.0f} ft/s")
        if j is not None:
            print(f"adaptive guidance flown: m_p/m0 = {j:.5f} ({flown_case.summary.get('status')}), "
                  f"{100 * j / best.payload_ratio:.2f} % of the optimum {best.payload_ratio:.5f} "
                  f"({100 * (j / best.payload_ratio - 1):+.2f} %)")
    sweep_rows = []
    if args.sweep:
        left = max(1.0, args.timeout - sum(s.wall_s for s in sols))
        for s in study.solve_alpha_sweep(best, timeout=left):
            stop_if_signalled()
            row = study.summary(s)
            if args.compare and s.success:
                c = run_case(system_path, f"alpha{row['alpha_deg']:g}",
                             [f"{k}={v!r}" for k, v in _alpha_overrides(s.model.alpha)] + list(args.overrides))
                row["flown_payload_ratio"] = c.summary.get("payload_ratio")
            sweep_rows.append(row)
            failed |= not s.success
        by_alpha = {round(r["alpha_deg"], 6): r["payload_ratio"] for r in sweep_rows if r["success"]}
        result["alpha_sweep"] = sweep_rows
        result["alpha15_gain_pct"] = study.alpha_gain_pct(by_alpha)
        flown = {round(r["alpha_deg"], 6): r.get("flown_payload_ratio") for r in sweep_rows if r.get("flown_payload_ratio")}
        result["alpha15_gain_pct_flown"] = study.alpha_gain_pct(flown)
        st = Table(title="Optimum vs angle of attack (warm starts on the finest mesh)")
        for col in ("alpha (deg)", "IPOPT", "iterations", "solve s", "m_p/m0", "flown m_p/m0", "flown / optimum"):
            st.add_column(col, justify="right")
        for r in sweep_rows:
            fj = r.get("flown_payload_ratio")
            st.add_row(f"{r['alpha_deg']:g}", IPOPT_MESSAGES.get(r["status"], r["status"]), str(r["iterations"]),
                       f"{r['wall_s']:.2f}", f"{r['payload_ratio']:.6f}", "" if fj is None else f"{fj:.5f}",
                       "" if fj is None else f"{100 * fj / r['payload_ratio']:.2f} %")
        console.print(st)
        if args.sweep_cold:
            cold = study.solve_alpha_sweep_cold(best, timeout=left)
            stop_if_signalled()
            result["alpha_sweep_cold"] = [study.summary(s) for s in cold]
            for r, c in zip(sweep_rows, cold):
                print(f"alpha {r['alpha_deg']:g} deg: warm start {r['iterations']} iterations {r['wall_s']:.2f} s, "
                      f"cold start (pitch-program guess) {c.iterations} iterations {c.wall_s:.2f} s "
                      f"({IPOPT_MESSAGES.get(c.status, c.status)}, m_p/m0 {c.payload_ratio:.6f})")
            total_w, total_c = sum(r["wall_s"] for r in sweep_rows), sum(c.wall_s for c in cold)
            print(f"alpha sweep total: warm {total_w:.2f} s, cold {total_c:.2f} s")
        gain = result["alpha15_gain_pct"]
        if gain is not None:
            print(f"optimal payload gain alpha 15 vs 0 deg: {gain:+.2f} % (paper's guidance: "
                  f"+{study.PAPER_ALPHA15_GAIN_PCT} %" + (f", ours flown: {result['alpha15_gain_pct_flown']:+.2f} %)"
                                                          if result["alpha15_gain_pct_flown"] is not None else ")"))
    guidance = (flown_case.time, flown_case.signals) if flown_case is not None else None
    result["figures"] = [str(p) for p in study.draw_figures(best, out, guidance, sweep_rows)]
    study.write_json(out / "optimum.json", result)
    print(f"optimum: {out / 'optimum.json'}")
    return EXIT_FAILED if failed else EXIT_OK


def _alpha_overrides(alpha: float) -> list[tuple[str, float]]:
    return [("Vehicle.alpha", alpha), ("Guidance.alpha", alpha)]
