"""Median wall time of the guidance computer's work: one re-plan and one ordinary step.

Usage::

    python benchmarks/bench_guidance.py [--repeat 7] [--steps 500] [--fly] [--vehicle both] [--tree DIR]
    python benchmarks/bench_guidance.py --batch-cost [--repeat 7]
    python benchmarks/bench_guidance.py --terminal-stages [--repeat 7]

Re-plan: ``GuidanceComputer.plan`` (multi-start choice + optimiser, Appendix B) in both modes,
``paper`` (SIGNUM steps, Eq. B3) and ``scipy`` (L-BFGS-B), from representative states:

- launch: on the pad, the first plan (no previous profile);
- q exit: leaving the q boundary at ~3,700 ft/s and ~76,000 ft;
- past V_1: ~6,500 ft/s and ~178,000 ft (the junction moves ahead of the vehicle);

the later two re-plan warm-started from a profile planned at launch, as in flight. Each repeat
re-plans a fresh copy of the same computer. Terminal plan: ``GuidanceComputer.plan_terminal`` (the bounded
scalar search over the terminal slope h*', once per mission at h*) from the ``terminal`` state, on a copy
of a computer that planned at launch. Ordinary step: ``GuidanceComputer.step`` on the
current profile with no re-plan (initial phase, Eq. 17; terminal phase, Eq. 17 + PD of Eq. 26),
timed over ``--steps`` calls per repeat. The medians over ``--repeat`` repeats are printed, and for each
re-plan the number of batches of solves (``payload._evaluate_many`` calls) and of profiles they evaluated.

Two vehicles are benchmarked (``--vehicle``):

- ``0ffa4e1``: :data:`VEHICLE_0FFA4E1` with :func:`settings_0ffa4e1`, the vehicle and guidance
  settings of commit 0ffa4e1 pinned by keyword (the re-plan equivalence test,
  tests/guidance/test_replan_speed.py, compares its optima with that commit's), from the fixed states
  :data:`FIXED_STATES` (taken from a paper-mode closed-loop flight of that vehicle); ``--fly`` takes
  them instead from a fresh closed-loop flight of the plain-Python Vehicle + GuidanceComputer
  (paper mode, 0.1 s steps);
- ``defaults``: ``VehicleParams()`` and ``GuidanceSettings()`` as they are now, the states always
  from such a fresh flight (fixed states of another vehicle would not be on its path). Skipped
  when the defaults equal the pinned vehicle and settings.

``--tree DIR`` times the guidance of another checkout (e.g. a worktree of an older commit) with
this script's cases: its ``fmus`` package is imported instead of this one's.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import math
import os
import statistics
import sys
import time
from pathlib import Path

def _tree() -> Path:
    """The checkout whose fmus package is timed: ``--tree DIR`` (read before the imports) or this one."""
    tree = Path(__file__).resolve().parents[1]
    for k, arg in enumerate(sys.argv):
        if arg == "--tree" and k + 1 < len(sys.argv):
            tree = Path(sys.argv[k + 1]).resolve()
        elif arg.startswith("--tree="):
            tree = Path(arg.split("=", 1)[1]).resolve()
    if not (tree / "fmus" / "guidance" / "computer.py").is_file():  # else the installed package would be timed
        print(f"{Path(sys.argv[0]).name}: error: --tree {tree}: not a checkout of this project (no "
              "fmus/guidance/computer.py)", file=sys.stderr)
        raise SystemExit(2)
    return tree


sys.path.insert(0, str(_tree()))

from fmus.common.units import DEG, FT, LBF, PSF, SLUG  # noqa: E402
from fmus.guidance import payload  # noqa: E402
from fmus.guidance.computer import GuidanceComputer, GuidanceSettings, Navigation, Phase  # noqa: E402
from fmus.guidance.flight_model import OnboardModel  # noqa: E402
from fmus.vehicle.dynamics import Vehicle, VehicleParams  # noqa: E402

#: VehicleParams' defaults at commit 0ffa4e1 for everything the on-board model and the pad state read
#: (the vehicle's design; physical constants are the module's), pinned by keyword so that a change of
#: the defaults (e.g. m0, S_W) leaves the reference optima and FIXED_STATES valid
VEHICLE_0FFA4E1 = VehicleParams(thrust=1_000_000.0 * LBF, m0=20_000.0 * SLUG, isp=405.0, alpha=2.0 * DEG,
                                wing_area=2_000.0 * FT**2, body_diameter=20.0 * FT, body_length=120.0 * FT,
                                nose_semivertex=15.0 * DEG, newtonian_cp_max=2.0, latitude0=0.0)

#: GuidanceSettings' defaults at commit 0ffa4e1 for everything GuidanceComputer.plan reads
GUIDANCE_0FFA4E1 = dict(
    v_final=26_000.0 * FT, h_final=400_000.0 * FT, hp_final=0.0, v_junction=5_500.0 * FT, h1_max=200_000.0 * FT,
    q_max=575.0 * PSF, step_h1=5_000.0 * FT, step_h1p=5.0, tolerance=1e-4, max_iterations=60,
    theta_min=-11.5 * DEG, theta_max=74.5 * DEG, h1_guess=160_000.0 * FT, h1p_guess=5.0, grid_points=101,
    gimbal_penalty=0.5, gimbal_margin=4.0 * DEG, signum_refinements=2, centrifugal=True)


def settings_0ffa4e1(mode: str = "paper") -> GuidanceSettings:
    """The guidance settings of commit 0ffa4e1 in optimiser ``mode``."""
    return GuidanceSettings(mode=mode, **GUIDANCE_0FFA4E1)


#: Navigation(t, h, V_i, gamma_i, V_e, gamma_e, m, q, h_dot, V_i_dot) from a reference flight
FIXED_STATES = {
    "q exit": Navigation(117.2, 23_212.95, 1_128.444, 0.417721, 727.888, 0.680167, 178_205.5, 23_095.87, 457.786, 9.03024),
    "past V_1": Navigation(164.6, 54_235.80, 1_982.218, 0.313847, 1_544.072, 0.407507, 125_118.4, 3_040.17, 611.950, 31.6324),
    "terminal": Navigation(175.9, 61_002.33, 2_365.821, 0.248340, 1_915.394, 0.308466, 112_462.6, 2_165.34, 581.509, 36.2803),
}


def onboard_model(p: VehicleParams, settings: GuidanceSettings | None = None) -> OnboardModel:
    return OnboardModel.from_vehicle(p, centrifugal=(settings or GuidanceSettings()).centrifugal)


def navigation(o) -> Navigation:
    return Navigation(o.t, o.altitude, o.v_inertial, o.gamma_inertial, o.v_earth, o.gamma_earth, o.mass,
                      o.dynamic_pressure, o.h_dot, o.v_inertial_dot)


def fly_states(model: OnboardModel, params: VehicleParams, settings: GuidanceSettings) -> dict[str, Navigation]:
    veh = Vehicle(params)
    gc = GuidanceComputer(model, dataclasses.replace(settings, mode="paper"))
    conditions = {"q exit": lambda n, c: n.v_i >= 3_700 * FT, "past V_1": lambda n, c: n.v_i >= 6_500 * FT,
                  "terminal": lambda n, c: c.phase == Phase.TERMINAL}
    states: dict[str, Navigation] = {}
    for _ in range(5_000):
        nav = navigation(veh.observe())
        c = gc.step(nav)
        for name, cond in conditions.items():
            if name not in states and cond(nav, c):
                states[name] = nav
        if len(states) == len(conditions) or c.cutoff:
            break
        veh.step(0.1, c.theta_t, c.throttle)
    return states  # the states the flight reached (a vehicle that does not reach one: fewer cases)


def hp_of(nav: Navigation) -> float:
    return nav.h_dot / nav.v_dot if nav.v_dot > 1e-6 else 0.0


def median_ms(samples: list[float]) -> float:
    return 1e3 * statistics.median(samples)


def bench_replans(model: OnboardModel, settings: GuidanceSettings, pad: Navigation, states: dict[str, Navigation],
                  repeat: int) -> dict:
    rows = {}
    for mode in ("paper", "scipy"):
        fresh = GuidanceComputer(model, dataclasses.replace(settings, mode=mode))
        warm = copy.deepcopy(fresh)
        assert warm.plan(pad, 0.0)
        cases = [("launch", fresh, pad)] + [(name, warm, states[name]) for name in ("q exit", "past V_1")]
        for name, base, nav in cases:
            times, cpus, ok = [], [], True
            for _ in range(repeat):
                gc = copy.deepcopy(base)
                t0, c0 = time.perf_counter(), time.process_time()
                ok &= gc.plan(nav, hp_of(nav) if name != "launch" else 0.0)
                times.append(time.perf_counter() - t0)
                cpus.append(time.process_time() - c0)
            batches = count_solves(lambda: copy.deepcopy(base).plan(nav, hp_of(nav) if name != "launch" else 0.0))
            # what the optimisers maximise (J less the feasibility penalty), untimed; NaN for a plan not taken
            cost = payload.evaluate(gc.profile, model, nav.mass, gc.settings.targets()).cost if ok else math.nan
            rows[(mode, name)] = (median_ms(times), min(times) * 1e3, max(times) * 1e3, ok, gc.cmd.J_predicted,
                                  median_ms(cpus), gc.cmd.h1, gc.cmd.h1p, len(batches), sum(batches), cost)
    return rows


def bench_terminal(model: OnboardModel, settings: GuidanceSettings, pad: Navigation, nav: Navigation,
                   repeat: int) -> tuple:
    """Median (wall, CPU) of ``GuidanceComputer.plan_terminal`` from ``nav``, its result and batches."""
    base = GuidanceComputer(model, dataclasses.replace(settings, mode="paper"))
    assert base.plan(pad, 0.0)
    times, cpus, ok = [], [], True
    for _ in range(repeat):
        gc = copy.deepcopy(base)
        t0, c0 = time.perf_counter(), time.process_time()
        ok &= gc.plan_terminal(nav, hp_of(nav))
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    batches = count_solves(lambda: copy.deepcopy(base).plan_terminal(nav, hp_of(nav)))
    return (median_ms(times), min(times) * 1e3, max(times) * 1e3, ok, gc.cmd.J_terminal, median_ms(cpus),
            gc.cmd.hstar_p, len(batches), sum(batches))


def count_solves(run) -> list[int]:
    """The sizes (profiles) of the batches of solves ``run()`` makes (payload._evaluate_many calls;
    untimed). An empty list for a tree without that function."""
    batches: list[int] = []
    solve = getattr(payload, "_evaluate_many", None)
    if solve is None:
        run()
        return batches

    def counting(profiles, *args, **kwargs):
        batches.append(len(profiles))
        return solve(profiles, *args, **kwargs)

    payload._evaluate_many = counting
    try:
        run()
    finally:
        payload._evaluate_many = solve
    return batches


def bench_steps(model: OnboardModel, settings: GuidanceSettings, pad: Navigation, states: dict[str, Navigation],
                repeat: int, steps: int) -> dict:
    rows = {}
    settings = dataclasses.replace(settings, mode="paper")
    # initial phase: fly the launch profile 300 m/s into the climb, on the profile (no re-plan)
    gc = GuidanceComputer(model, settings)
    gc.step(pad)
    v = pad.v_i + 300.0
    prof = gc.profile
    on = dataclasses.replace(pad, t=20.0, v_i=v, h=float(prof.h(v)), v_dot=8.0, h_dot=8.0 * float(prof.dh(v)),
                             q=10_000.0, mass=0.9 * pad.mass)
    # terminal phase: plan the terminal segment at h*, then step 50 m/s further on it
    term = GuidanceComputer(model, settings)
    term.step(pad)
    nav_t = states["terminal"]
    term.step(nav_t)
    assert term.cmd.phase == Phase.TERMINAL
    v_t = nav_t.v_i + 50.0
    on_t = dataclasses.replace(nav_t, t=nav_t.t + 1.5, v_i=v_t, h=float(term.profile.h(v_t)),
                               h_dot=nav_t.v_dot * float(term.profile.dh(v_t)))
    for name, base, nav in (("initial (Eq. 17)", gc, on), ("terminal (Eq. 17 + 26)", term, on_t)):
        times = []
        for _ in range(repeat):
            c = copy.deepcopy(base)
            profile, replans = c.profile, c.cmd.replans
            t0 = time.perf_counter()
            for k in range(steps):
                c.step(nav)
            times.append((time.perf_counter() - t0) / steps)
            assert c.profile is profile and c.cmd.replans == replans, "an ordinary step re-planned"
            assert math.isfinite(c.cmd.theta_t)
        rows[name] = (median_ms(times), min(times) * 1e3, max(times) * 1e3)
    return rows


def bench_batch_cost(model: OnboardModel, settings: GuidanceSettings, repeat: int) -> None:
    """Median wall time of one batch of solves (payload.evaluate_many) of k new launch profiles,
    after one warm-up profile in the same Replan (as inside a re-plan), k = 1 ... 12."""
    targets = settings.targets()
    start = (model.v_surface, 0.0, 0.0)
    print(f"\nbatch of solves (payload.evaluate_many of k new profiles, launch start), median of {repeat}:")
    for k in (1, 2, 3, 6, 9, 12):
        times = []
        for rep in range(repeat):
            replan = payload.Replan()
            payload.evaluate_many([payload.build_profile(start, targets, 50_000.0, 20.0)], model, model.m0, targets, replan)
            profiles = [payload.build_profile(start, targets, 50_000.0 + 30.0 * i + rep, 20.0 + 0.01 * i) for i in range(k)]
            t0 = time.perf_counter()
            payload.evaluate_many(profiles, model, model.m0, targets, replan)
            times.append(time.perf_counter() - t0)
        print(f"  {k:2d} profiles {median_ms(times):7.2f} ms ({median_ms(times) / k:.2f} ms a profile)")


def bench_terminal_stages(model: OnboardModel, settings: GuidanceSettings, nav: Navigation, repeat: int) -> None:
    """Where the terminal plan's CPU time goes (payload.optimise_terminal_slope from ``nav``): the
    quasi-steady solves of the coarse march, of the two refinement passes and the dynamic solve of
    the gimbal penalty, the mass marches (Python recurrences along V), the rest; and each evaluation's
    time in search order."""
    names = ("coarse solves", "refinement solves", "dynamic solve", "mass marches", "evaluations")
    totals: dict[str, list[float]] = {k: [] for k in names}
    per_eval: list[list[float]] = []
    calls: dict[str, int] = {}
    # the mass marches: the refined ones and, where the tree has it apart, the coarse march's path
    marches = [k for k in ("_march_mass", "_coarse_path") if hasattr(payload, k)]
    saved = {k: getattr(payload, k) for k in ("solve_flat", "_coarse_march", "_evaluate_many", *marches)}
    inside_coarse = [False]

    def timed(name, fn, key=None):
        def run(*args, **kwargs):
            c0 = time.process_time()
            out = fn(*args, **kwargs)
            spent = time.process_time() - c0
            stage = key(args, kwargs) if key else name
            if stage:
                totals[stage][-1] += spent
                calls[stage] = calls.get(stage, 0) + 1
            if name == "evaluations":
                per_eval[-1].append(spent)
            return out
        return run

    def coarse(*args, **kwargs):
        inside_coarse[0] = True
        try:
            return saved["_coarse_march"](*args, **kwargs)
        finally:
            inside_coarse[0] = False

    def solve_stage(args, kwargs):
        if inside_coarse[0]:
            return "coarse solves"
        return "dynamic solve" if (len(args) > 6 and args[6] is not None) or kwargs.get("hpp") is not None \
            else "refinement solves"

    payload.solve_flat = timed("solve", saved["solve_flat"], solve_stage)
    payload._coarse_march = coarse
    for k in marches:
        setattr(payload, k, timed("mass marches", saved[k]))
    payload._evaluate_many = timed("evaluations", saved["_evaluate_many"])
    args = ((nav.v_i, nav.h), nav.mass, model, settings.targets(), hp_of(nav))
    try:
        for _ in range(repeat):
            for k in names:
                totals[k].append(0.0)
            per_eval.append([])
            payload.optimise_terminal_slope(*args)
    finally:
        for k, fn in saved.items():
            setattr(payload, k, fn)
    n_eval = len(per_eval[0])
    print(f"\nterminal plan (payload.optimise_terminal_slope), CPU (process_time), median of {repeat}: "
          f"{n_eval} evaluations")
    whole = median_ms(totals["evaluations"])
    parts = 0.0
    for k in names[:-1]:
        parts += median_ms(totals[k])
        print(f"  {k:18s} {median_ms(totals[k]):7.2f} ms a plan  {median_ms(totals[k]) / n_eval:6.3f} ms an evaluation "
              f"({calls[k] // repeat} calls)")
    print(f"  {'the rest':18s} {whole - parts:7.2f} ms a plan  {(whole - parts) / n_eval:6.3f} ms an evaluation")
    print(f"  {'all evaluations':18s} {whole:7.2f} ms a plan  {whole / n_eval:6.3f} ms an evaluation")
    print("  each evaluation, in search order (ms): "
          + " ".join(f"{1e3 * statistics.median(col):.2f}" for col in zip(*per_eval)))
    print(f"  (load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")


def report(title: str, model: OnboardModel, params: VehicleParams, settings: GuidanceSettings,
           states: dict[str, Navigation] | None, args: argparse.Namespace) -> None:
    """Benchmark one vehicle: re-plans from ``states`` (None: from a fresh flight) and ordinary steps."""
    pad = navigation(Vehicle(params).observe())
    fresh = states is None
    states = fly_states(model, params, settings) if fresh else states
    missing = [name for name in FIXED_STATES if name not in states]
    if missing:  # no re-plan case (q exit, past V_1) or no terminal step without them
        print(f"{title}: the flight did not reach {', '.join(missing)}: not benchmarked")
        return
    print(f"{title}: m0 = {params.m0 / SLUG:,.0f} slug, S_W = {params.wing_area / FT**2:,.0f} ft^2; "
          f"states ({'fresh flight' if fresh else 'fixed'}):")
    for name, nav in [("launch", pad)] + list(states.items()):
        print(f"  {name:9s} t={nav.t:6.1f} s  V_i={nav.v_i / FT:7.0f} ft/s  h={nav.h / FT:8.0f} ft  "
              f"m={nav.mass / params.m0:5.3f} m0  h'={hp_of(nav):5.1f} s")
    replans = bench_replans(model, settings, pad, states, args.repeat)
    terminal = bench_terminal(model, settings, pad, states["terminal"], args.repeat)
    steps = bench_steps(model, settings, pad, states, args.repeat, args.steps)
    print(f"\nre-plan (GuidanceComputer.plan), median of {args.repeat}:")
    print(f"  {'mode':6s} {'state':9s} {'median ms':>10s} {'min ms':>8s} {'max ms':>8s} {'CPU ms':>8s}  ok    "
          f"{'h_1 m':>10s} {'h_1p s':>9s}  {'J':9s} {'batches':>7s} {'profiles':>8s}  {'cost':9s}")
    for (mode, name), (med, lo, hi, ok, j, cpu, h1, h1p, n_batch, n_prof, cost) in replans.items():
        print(f"  {mode:6s} {name:9s} {med:10.1f} {lo:8.1f} {hi:8.1f} {cpu:8.1f}  {str(ok):5s} {h1:10.1f} {h1p:9.4f}  "
              f"{j:.7f} {n_batch:7d} {n_prof:8d}  {cost:.7f}")
    med, lo, hi, ok, j, cpu, hsp, n_batch, n_prof = terminal
    print(f"  {'paper':6s} {'terminal':9s} {med:10.1f} {lo:8.1f} {hi:8.1f} {cpu:8.1f}  {str(ok):5s} {'':>10s} {hsp:9.4f}  "
          f"{j:.6f} {n_batch:7d} {n_prof:8d}   (plan_terminal: h*' in the h_1p column)")
    print("  (batches: evaluate_many batches of solves in one re-plan; profiles: the profiles they evaluated;\n"
          "   cost: J less the feasibility penalty of the plan's profile, what the optimisers maximise)")
    print(f"  (wall: perf_counter; CPU: process_time, median; load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    print(f"\nordinary step (GuidanceComputer.step, no re-plan), {args.steps} steps x {args.repeat}:")
    print(f"  {'phase':24s} {'median ms':>10s} {'min ms':>8s} {'max ms':>8s}")
    for name, (med, lo, hi) in steps.items():
        print(f"  {name:24s} {med:10.3f} {lo:8.3f} {hi:8.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="repeats (median over them, >= 5 recommended)")
    ap.add_argument("--steps", type=int, default=500, help="ordinary steps timed per repeat")
    ap.add_argument("--fly", action="store_true", help="0ffa4e1 vehicle: take the states from a fresh closed-loop flight")
    ap.add_argument("--vehicle", choices=("0ffa4e1", "defaults", "both"), default="both",
                    help="the pinned vehicle of commit 0ffa4e1, the current defaults, or both (default)")
    ap.add_argument("--m0", type=float, help="defaults section: this initial mass (slug) instead of the default")
    ap.add_argument("--wing-area", type=float, help="defaults section: this wing area (ft^2) instead of the default")
    ap.add_argument("--tree", type=Path, help="time the fmus package of this checkout instead of this one's")
    ap.add_argument("--batch-cost", action="store_true",
                    help="only the cost of one batch of solves of 1-12 profiles (0ffa4e1 vehicle, launch profiles)")
    ap.add_argument("--terminal-stages", action="store_true",
                    help="only where the terminal plan's time goes (0ffa4e1 vehicle, the fixed terminal state)")
    args = ap.parse_args(argv)
    print(f"guidance of {Path(sys.modules[GuidanceComputer.__module__].__file__).resolve().parents[2]}")
    pinned = settings_0ffa4e1()
    if args.batch_cost:
        bench_batch_cost(onboard_model(VEHICLE_0FFA4E1, pinned), pinned, args.repeat)
        return 0
    if args.terminal_stages:
        bench_terminal_stages(onboard_model(VEHICLE_0FFA4E1, pinned), pinned, FIXED_STATES["terminal"], args.repeat)
        return 0
    if args.vehicle in ("0ffa4e1", "both"):
        report("vehicle 0ffa4e1 (VEHICLE_0FFA4E1, settings_0ffa4e1)", onboard_model(VEHICLE_0FFA4E1, pinned),
               VEHICLE_0FFA4E1, pinned, None if args.fly else FIXED_STATES, args)
    if args.vehicle in ("defaults", "both"):
        changes = {k: v for k, v in (("m0", None if args.m0 is None else args.m0 * SLUG),
                                     ("wing_area", None if args.wing_area is None else args.wing_area * FT**2)) if v is not None}
        params, settings = VehicleParams(**changes), GuidanceSettings()
        if args.vehicle == "both" and params == VEHICLE_0FFA4E1 and settings == pinned:
            print("\ncurrent defaults: the same vehicle and settings as 0ffa4e1 (not repeated)")
        else:
            print()
            report(f"current defaults (VehicleParams({', '.join(f'{k}=...' for k in changes)}), GuidanceSettings())",
                   onboard_model(params, settings),
                   params, settings, None, args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
