"""How SIGNUM's re-plan optimum depends on its start and on the grid (docs/replan-search.md).

Usage::

    python benchmarks/study_replan_search.py starts   # 25 starts within a step of each paper-mode optimum
    python benchmarks/study_replan_search.py grid     # the visited lattice points on coarser grids
    python benchmarks/study_replan_search.py penalty  # profiles whose feasibility penalty is 0
    python benchmarks/study_replan_search.py mission  # every plan of a nominal flight: its solves
    python benchmarks/study_replan_search.py optima   # the bench re-plans' optima, 0ffa4e1 vehicle (JSON)
    python benchmarks/study_replan_search.py lbfgsb-stop  # L-BFGS-B stopped at a tolerance, not its budget
    python benchmarks/study_replan_search.py launch-starts  # the launch plan with one more start candidate
    python benchmarks/study_replan_search.py alpha-launch   # flights at alpha 0/2/15 deg with and without it

The cases are benchmarks/bench_guidance.py's paper-mode re-plans (launch, q exit, past V_1) of both
vehicles (the pinned 0ffa4e1 one from its fixed states, the defaults from a fresh flight).
"""
from __future__ import annotations

import copy
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_guidance as bg  # noqa: E402

from fmus.guidance import payload  # noqa: E402
from fmus.guidance.computer import GuidanceComputer, GuidanceSettings  # noqa: E402
from fmus.vehicle.dynamics import Vehicle, VehicleParams  # noqa: E402


def cases():
    """(vehicle, case, model, settings, start, mass, candidates of plan) of every paper-mode bench re-plan."""
    for vname, params, settings, states in (("0ffa4e1", bg.VEHICLE_0FFA4E1, bg.settings_0ffa4e1(), bg.FIXED_STATES),
                                            ("defaults", VehicleParams(), GuidanceSettings(), None)):
        model = bg.onboard_model(params, settings)
        states = states if states is not None else bg.fly_states(model, params, settings)
        pad = bg.navigation(Vehicle(params).observe())
        warm = GuidanceComputer(model, settings)
        warm.plan(pad, 0.0)
        for case in ("launch", "q exit", "past V_1"):
            nav = pad if case == "launch" else states[case]
            hp = 0.0 if case == "launch" else bg.hp_of(nav)
            start = (nav.v_i, max(nav.h, 0.0), max(hp, 0.0))
            candidates = [(settings.h1_guess, settings.h1p_guess), (0.5 * (start[1] + settings.h1_max), start[2])]
            if case != "launch":
                candidates.insert(0, (warm.cmd.h1, warm.cmd.h1p))
            yield vname, case, model, settings, start, nav.mass, candidates


def search(model, settings, start, mass, candidates, targets=None):
    targets = targets or settings.targets()
    replan = payload.Replan()
    h1, h1p = payload.best_start(start, mass, model, targets, candidates, replan)
    return payload.optimise_signum(start, mass, model, targets, h1, h1p, replan)


def _fly(vehicle: Vehicle, gc: GuidanceComputer):
    """The closed loop to cutoff (0.1 s steps, at most 500 s): the last navigation."""
    for _ in range(5_000):
        nav = bg.navigation(vehicle.observe())
        c = gc.step(nav)
        if c.cutoff:
            break
        vehicle.step(0.1, c.theta_t, c.throttle)
    return nav


def study_starts() -> None:
    for vname, case, model, settings, start, mass, candidates in cases():
        targets = settings.targets()
        ref = search(model, settings, start, mass, candidates)
        print(f"{vname} {case}: optimum h_1 = {ref.h1:.1f} m, h_1' = {ref.h1p:.3f} s, J = {ref.J:.6f}, "
              f"cost = {ref.evaluation.cost:.6f}")
        ends = {}
        replan = payload.Replan()
        for d1 in (-1.0, -0.5, 0.0, 0.5, 1.0):
            for d2 in (-1.0, -0.5, 0.0, 0.5, 1.0):
                r = payload.optimise_signum(start, mass, model, targets, ref.h1 + d1 * targets.step_h1,
                                            ref.h1p + d2 * targets.step_h1p, replan)
                ends.setdefault((round(r.h1, 3), round(r.h1p, 4)), []).append(r)
        for (h1, h1p), runs in sorted(ends.items()):
            r = runs[0]
            print(f"   {len(runs):2d} starts end at h_1 = {h1:9.1f} m, h_1' = {h1p:7.3f} s: dJ = {r.J - ref.J:+.2e}, "
                  f"dcost = {r.evaluation.cost - ref.evaluation.cost:+.2e}")


def study_grid() -> None:
    for vname, case, model, settings, start, mass, candidates in cases():
        ref = search(model, settings, start, mass, candidates)
        path = [(a, b) for a, b, _ in ref.history]
        for points in (31, 41, 61):
            r = search(model, settings, start, mass, candidates, dataclasses.replace(settings.targets(), grid_points=points))
            coarse = [(a, b) for a, b, _ in r.history]
            print(f"{vname} {case}, {points} grid points: the same path as at {settings.grid_points}: {coarse == path}; "
                  f"optimum ({r.h1:.1f}, {r.h1p:.2f}) against ({ref.h1:.1f}, {ref.h1p:.2f})")


def study_penalty() -> None:
    solve = payload._evaluate_many
    for vname, case, model, settings, start, mass, candidates in cases():
        penalties = []

        def recording(profiles, *args, **kwargs):
            out = solve(profiles, *args, **kwargs)
            penalties.extend(ev.penalty for ev in out)
            return out

        payload._evaluate_many = recording
        try:
            search(model, settings, start, mass, copy.copy(candidates))
        finally:
            payload._evaluate_many = solve
        print(f"{vname} {case}: {len(penalties)} profiles evaluated, {sum(p == 0.0 for p in penalties)} with penalty 0, "
              f"smallest penalty {min(penalties):.2e}")


def study_mission() -> None:
    """Every plan of a nominal closed-loop flight (plain-Python Vehicle + GuidanceComputer with the
    defaults, paper mode, 0.1 s steps), with its batches of solves and profiles."""
    import time

    params, settings = VehicleParams(), GuidanceSettings()
    vehicle, gc = Vehicle(params), GuidanceComputer(bg.onboard_model(params, settings), settings)
    plan, rows = gc.plan, []

    def counted(nav, hp):
        t0 = time.perf_counter()
        batches = bg.count_solves(lambda: rows.append(plan(nav, hp)))
        ok = rows.pop()
        rows.append((nav.t, nav.v_i, gc.cmd.h1, gc.cmd.h1p, gc.cmd.J_predicted, time.perf_counter() - t0, batches))
        return ok

    gc.plan = counted
    _fly(vehicle, gc)
    for t, v, h1, h1p, j, dt, batches in rows:
        print(f"t = {t:6.1f} s, V_i = {v / bg.FT:6.0f} ft/s: h_1 = {h1:9.2f} m, h_1' = {h1p:7.4f} s, J = {j:.8f}; "
              f"{dt * 1e3:6.1f} ms (with counting), {len(batches):2d} batches, {sum(batches):3d} profiles")
    o = vehicle.observe()
    print(f"{len(rows)} plans, {sum(sum(r[6]) for r in rows)} profiles; cutoff t = {o.t:.1f} s, "
          f"h = {o.altitude / bg.FT:,.1f} ft, m/m0 = {o.mass / params.m0:.6f}")


def study_optima() -> None:
    """(h_1, h_1', J, cost, ok) of GuidanceComputer.plan for each bench re-plan of the pinned 0ffa4e1
    vehicle (fixed states), both modes, the later two warm-started from the launch plan: the JSON of
    tests/guidance/fixtures/replan_optima_s5.json."""
    import json
    import subprocess

    model = bg.onboard_model(bg.VEHICLE_0FFA4E1, bg.settings_0ffa4e1())
    pad = bg.navigation(Vehicle(bg.VEHICLE_0FFA4E1).observe())
    out = {}
    for mode in ("paper", "scipy"):
        launch = GuidanceComputer(model, bg.settings_0ffa4e1(mode))
        ok = launch.plan(pad, 0.0)
        for case in ("launch", "q exit", "past V_1"):
            gc, nav, hp = (launch, pad, 0.0) if case == "launch" else (copy.deepcopy(launch), bg.FIXED_STATES[case], None)
            if case != "launch":
                ok = gc.plan(nav, bg.hp_of(nav))
            targets = gc.settings.targets()
            cost = payload.evaluate(gc.profile, model, nav.mass, targets).cost if ok else None
            out[f"{mode}/{case}"] = {"h1": gc.cmd.h1, "h1p": gc.cmd.h1p, "J": gc.cmd.J_predicted, "cost": cost, "ok": ok}
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parent).stdout.strip()
    print(json.dumps({"made_at": commit, "command": "python benchmarks/study_replan_search.py optima", "cases": out},
                     indent=1))


def _lbfgsb_variant(unit: float, ftol: float):
    """payload.lbfgsb_minimise on the cost divided by ``unit`` with scipy's ``ftol`` (a patch to undo)."""
    minimise, saved = payload.lbfgsb_minimise, payload.LBFGSB_FTOL

    def variant(costs, *args, **kwargs):
        return minimise(lambda points: [c / unit for c in costs(points)], *args, **kwargs)

    payload.lbfgsb_minimise, payload.LBFGSB_FTOL = variant, ftol
    return lambda: (setattr(payload, "lbfgsb_minimise", minimise), setattr(payload, "LBFGSB_FTOL", saved))


def study_lbfgsb_stop() -> None:
    """L-BFGS-B's end with a tolerance stop against its 15-call budget: the bench's scipy re-plans
    (both vehicles), then every plan of an L-BFGS-B closed-loop flight (defaults, plain Python, 0.1 s)
    with the cost in tolerance units and ftol 1e-4, each plan also made with the budget stop from the
    same computer state."""
    tol = GuidanceSettings().tolerance
    variants = [(1.0, payload.LBFGSB_FTOL), (1.0, 1e-6), (1.0, 1e-4), (tol, 1e-4)]
    for vname, params, settings, states in (("0ffa4e1", bg.VEHICLE_0FFA4E1, bg.settings_0ffa4e1(), bg.FIXED_STATES),
                                            ("defaults", VehicleParams(), GuidanceSettings(), None)):
        model = bg.onboard_model(params, settings)
        states = states if states is not None else bg.fly_states(model, params, settings)
        pad = bg.navigation(Vehicle(params).observe())
        launch = GuidanceComputer(model, dataclasses.replace(settings, mode="scipy"))
        launch.plan(pad, 0.0)  # the warm start of the later two, with the budget stop
        for case in ("launch", "q exit", "past V_1"):
            nav = pad if case == "launch" else states[case]
            ref = None
            for unit, ftol in variants:
                gc = GuidanceComputer(model, launch.settings) if case == "launch" else copy.deepcopy(launch)
                undo = _lbfgsb_variant(unit, ftol)
                try:
                    ok = []
                    batches = bg.count_solves(lambda: ok.append(gc.plan(nav, 0.0 if case == "launch" else bg.hp_of(nav))))
                finally:
                    undo()
                cost = payload.evaluate(gc.profile, model, nav.mass, settings.targets()).cost if ok[0] else float("nan")
                ref = ref or (gc.cmd.J_predicted, cost)
                print(f"{vname} {case}, cost / {unit:g}, ftol {ftol:g}: {len(batches):2d} batches, {sum(batches):3d} "
                      f"profiles, h_1 = {gc.cmd.h1:9.1f} m, h_1' = {gc.cmd.h1p:7.4f} s, J = {gc.cmd.J_predicted:.7f} "
                      f"({gc.cmd.J_predicted - ref[0]:+.1e}), cost = {cost:.7f} ({cost - ref[1]:+.1e}), plan taken {ok[0]}")
    params, settings = VehicleParams(), dataclasses.replace(GuidanceSettings(), mode="scipy")
    model = bg.onboard_model(params, settings)
    vehicle, gc = Vehicle(params), GuidanceComputer(model, settings)
    plan = gc.plan

    def compared(nav, hp):
        before = copy.deepcopy(gc)
        before.plan = GuidanceComputer.plan.__get__(before)
        before.plan(nav, hp)  # the budget stop from the same state
        undo = _lbfgsb_variant(tol, 1e-4)
        try:
            ok = plan(nav, hp)
        finally:
            undo()
        own, budget = (payload.evaluate(c.profile, model, nav.mass, settings.targets()).cost for c in (gc, before))
        print(f"t = {nav.t:6.1f} s: cost {own:.7f}, with the budget stop {budget:.7f} ({own - budget:+.1e})")
        return ok

    gc.plan = compared
    _fly(vehicle, gc)
    print(f"tolerance-stop flight: cutoff m/m0 = {vehicle.observe().mass / params.m0:.6f}")


def study_launch_starts() -> None:
    """The launch plan (both vehicles, both modes) from the paper's guess and the mid-range point
    alone, and with one more candidate: h_1 on its bound with the slope of a chord (start to junction,
    junction to target, start to target) or the mean of the first two (measured, not kept: study_alpha_launch)."""
    for vname, params, settings in (("0ffa4e1", bg.VEHICLE_0FFA4E1, bg.settings_0ffa4e1()),
                                    ("defaults", VehicleParams(), GuidanceSettings())):
        model = bg.onboard_model(params, settings)
        pad = bg.navigation(Vehicle(params).observe())
        t = settings.targets()
        start = (pad.v_i, 0.0, 0.0)
        up, down = t.h1_max / (t.v1 - start[0]), (t.hf - t.h1_max) / (t.vf - t.v1)
        extras = {"none": None, "chord start-junction": (t.h1_max, up), "chord junction-target": (t.h1_max, down),
                  "chord start-target": (t.h1_max, t.hf / (t.vf - start[0])),
                  "mean of the first two": (t.h1_max, 0.5 * (up + down))}
        for mode, optimise in (("paper", payload.optimise_signum), ("scipy", payload.optimise_scipy)):
            for name, extra in extras.items():
                candidates = ([extra] if extra else []) + [(settings.h1_guess, settings.h1p_guess), (0.5 * t.h1_max, 0.0)]
                out = []

                def run():
                    replan = payload.Replan()
                    h1, h1p = payload.best_start(start, pad.mass, model, t, candidates, replan, for_signum=mode == "paper")
                    out.append(optimise(start, pad.mass, model, t, h1, h1p, replan))

                batches = bg.count_solves(run)
                r = out[0]
                extra_s = "" if extra is None else f" ({extra[0]:.0f} m, {extra[1]:.2f} s)"
                print(f"{vname} {mode} launch, extra candidate {name}{extra_s}: {len(batches):2d} batches, "
                      f"{sum(batches):3d} profiles, h_1 = {r.h1:.1f} m, h_1' = {r.h1p:.4f} s, J = {r.J:.7f}, "
                      f"cost = {r.evaluation.cost:.7f}")


def study_alpha_launch() -> None:
    """Why the chord-mean launch candidate was not kept: plain-Python closed-loop flights of the defaults
    vehicle (Vehicle + GuidanceComputer, paper mode, 0.1 s steps) at alpha = 0, 2, 15 deg (truth and
    on-board model), the first plan with and without that candidate first: m/m0 at cutoff, re-plans and
    the launch plan's J."""
    from fmus.common.units import DEG

    def fly(alpha_deg: float, chord: bool) -> tuple[float, int, float]:
        params = dataclasses.replace(VehicleParams(), alpha=alpha_deg * DEG)
        settings = GuidanceSettings()
        gc = GuidanceComputer(bg.onboard_model(params, settings), settings)
        vehicle = Vehicle(params)
        if chord:
            plain_plan = gc.plan

            def plan(nav, hp_now):  # the candidate first, as it was in GuidanceComputer.plan at 3d6a826
                if gc.profile is not None:
                    return plain_plan(nav, hp_now)
                t = settings.targets()
                start = (nav.v_i, max(nav.h, 0.0), max(hp_now, 0.0))
                up, down = t.h1_max / (t.v1 - start[0]), (t.hf - t.h1_max) / (t.vf - t.v1)
                candidates = [(t.h1_max, 0.5 * (up + down)), (settings.h1_guess, settings.h1p_guess),
                              (0.5 * (start[1] + settings.h1_max), start[2])]
                replan = payload.Replan()
                h1, h1p = payload.best_start(start, nav.mass, gc.model, t, candidates, replan)
                res = payload.optimise_signum(start, nav.mass, gc.model, t, h1, h1p, replan)
                gc.profile, gc._v_b = res.profile, res.evaluation.v_b
                gc.profiles.append(res.profile)
                gc.cmd.h1, gc.cmd.h1p, gc.cmd.J_predicted = res.h1, res.h1p, res.J
                gc._last_plan_t = nav.t
                return True

            gc.plan = plan
        nav = _fly(vehicle, gc)
        return nav.mass / params.m0, gc.cmd.replans, gc.cmd.J_initial

    for alpha in (0.0, 2.0, 15.0):
        for chord in (False, True):
            m, replans, j0 = fly(alpha, chord)
            print(f"alpha {alpha:4.1f} deg, chord-mean launch candidate {'yes' if chord else 'no '}: m/m0 at cutoff "
                  f"{m:.5f}, {replans} re-plans, launch J {j0:.5f}")


if __name__ == "__main__":
    studies = {"starts": study_starts, "grid": study_grid, "penalty": study_penalty, "mission": study_mission,
               "optima": study_optima, "lbfgsb-stop": study_lbfgsb_stop,
               "launch-starts": study_launch_starts, "alpha-launch": study_alpha_launch}
    if len(sys.argv) != 2 or sys.argv[1] not in studies:
        raise SystemExit(f"usage: {sys.argv[0]} {{{','.join(studies)}}}")
    studies[sys.argv[1]]()
