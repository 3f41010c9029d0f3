"""The array-speed re-plan (issue 18) finds the optima of the implementation it replaced, or better ones.

tests/guidance/fixtures/replan_optima_0ffa4e1.json holds (h_1, h_1', J, ok) of GuidanceComputer.plan at
commit 0ffa4e1 (secant solves, finite-difference B4 partials, per-evaluation cold starts) for
every case of benchmarks/bench_guidance.py, in both optimiser modes, for the vehicle and guidance
settings of that commit pinned by keyword (bench_guidance.VEHICLE_0FFA4E1, settings_0ffa4e1), so
that a change of the defaults leaves the comparison valid. SIGNUM from 0ffa4e1's start visits the same
lattice points as then (fixtures/signum_paths_0ffa4e1.json). GuidanceComputer.plan itself starts
elsewhere since session 5 when the junction has moved (the profile flown, continued to the moved junction;
docs/replan-search.md): its optima are pinned in
fixtures/replan_optima_s5.json (``python benchmarks/study_replan_search.py optima``), and each has a
cost (J less the penalty, what the optimisers maximise) not below the 0ffa4e1 optimum's at that state.
"""
from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus.guidance import flight_model, payload
from fmus.guidance.computer import GuidanceComputer

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_guidance  # noqa: E402

from fmus.vehicle.dynamics import Vehicle  # noqa: E402

REFERENCE = json.loads((Path(__file__).parent / "fixtures" / "replan_optima_0ffa4e1.json").read_text())["cases"]
PINNED = json.loads((Path(__file__).parent / "fixtures" / "replan_optima_s5.json").read_text())["cases"]
VEHICLE = bench_guidance.VEHICLE_0FFA4E1
MODEL = bench_guidance.onboard_model(VEHICLE, bench_guidance.settings_0ffa4e1())
PAD = bench_guidance.navigation(Vehicle(VEHICLE).observe())
TARGETS = bench_guidance.settings_0ffa4e1().targets()


def _plan(mode: str, case: str) -> GuidanceComputer:
    gc = GuidanceComputer(MODEL, bench_guidance.settings_0ffa4e1(mode))
    if case == "launch":
        assert gc.plan(PAD, 0.0) == PINNED[f"{mode}/launch"]["ok"]
        return gc
    gc.plan(PAD, 0.0)
    nav = bench_guidance.FIXED_STATES[case]
    warm = copy.deepcopy(gc)
    assert warm.plan(nav, bench_guidance.hp_of(nav)) == PINNED[f"{mode}/{case}"]["ok"]
    return warm


def _start(case: str) -> tuple[payload.Start, float]:
    """The re-plan's (V_0, h_0, h_0') and mass, as GuidanceComputer.plan forms them."""
    nav = PAD if case == "launch" else bench_guidance.FIXED_STATES[case]
    hp = 0.0 if case == "launch" else bench_guidance.hp_of(nav)
    return (nav.v_i, max(nav.h, 0.0), max(hp, 0.0)), nav.mass


def _cost(case: str, h1: float, h1p: float) -> float:
    start, mass = _start(case)
    return payload.evaluate(payload.build_profile(start, TARGETS, h1, h1p), MODEL, mass, TARGETS).cost


@pytest.mark.parametrize("case", ["launch", "q exit", "past V_1"])
def test_signum_optimum_pinned(case: str) -> None:
    """SIGNUM's optimum is a lattice point of its steps: the same point as pinned. From 0ffa4e1
    (fixtures/replan_optima_0ffa4e1.json; cost = J - penalty at the same state) launch and q exit are
    the same points (J within 3e-9: the warm evaluation, docs/replan-evaluation.md); past V_1 moved
    (72,076 m, 5 s) -> (104,658 m, 10.20 s), J -5.1e-4, cost +3.1e-2 (the profile flown, continued to the
    moved junction, as the start: the old walk stopped far below the cost's maximum)."""
    ref = PINNED[f"paper/{case}"]
    cmd = _plan("paper", case).cmd
    assert (cmd.h1, cmd.h1p) == pytest.approx((ref["h1"], ref["h1p"]), abs=1e-6)
    assert cmd.J_predicted == pytest.approx(ref["J"], abs=1e-6)  # well inside the 1e-4 tolerance


@pytest.mark.parametrize("case", ["launch", "q exit", "past V_1"])
def test_lbfgsb_optimum_pinned(case: str) -> None:
    """L-BFGS-B's optimum within its own accuracy. From 0ffa4e1 it moved: launch h_1' -4e-4 s,
    J +5e-8 (its 15-call budget stop follows the costs' last digits, which the warm evaluation moves
    by < 1e-7); q exit: the plan is still not taken (the start is the launch optimum, infeasible there);
    past V_1 (94,393 m, 18.82 s) -> (110,216 m, 7.61 s), J -3.6e-4, cost +2.1e-2 (the profile flown,
    continued to the moved junction, as the start)."""
    ref = PINNED[f"scipy/{case}"]
    cmd = _plan("scipy", case).cmd
    assert cmd.J_predicted == pytest.approx(ref["J"], abs=1e-6)
    assert cmd.h1 == pytest.approx(ref["h1"], abs=1.0)  # m
    assert cmd.h1p == pytest.approx(ref["h1p"], abs=1e-2)  # s


@pytest.mark.parametrize("mode", ["paper", "scipy"])
@pytest.mark.parametrize("case", ["launch", "q exit", "past V_1"])
def test_replan_cost_not_below_0ffa4e1(mode: str, case: str) -> None:
    """Where the optimum moved from 0ffa4e1, the plan's cost (what the optimisers maximise) is not
    lower than the 0ffa4e1 optimum's at the same state, to 1e-6 (L-BFGS-B's budget end follows the costs'
    last digits: -1.7e-8 at launch)."""
    ref = REFERENCE[f"{mode}/{case}"]
    gc = _plan(mode, case)
    if not ref["ok"]:
        assert not PINNED[f"{mode}/{case}"]["ok"]  # the L-BFGS-B q exit: not taken, as at 0ffa4e1
        return
    cost = payload.evaluate(gc.profile, MODEL, _start(case)[1], TARGETS).cost
    assert cost >= _cost(case, ref["h1"], ref["h1p"]) - 1e-6


def test_moved_junction_starts_from_the_profile_flown() -> None:
    """Past V_1 (the junction moves ahead of the vehicle) the first start candidate is the profile
    being flown, h and h' at the new junction (the last optimum's (h_1, h_1') are its values at the
    old junction, behind the new one); it wins, and SIGNUM's walk from it is 12 batches, not 0ffa4e1's 21; before the
    junction moves (q exit) the first candidate is the last optimum."""
    seen: list[list[tuple[float, float]]] = []
    best_start = payload.best_start

    def recording(start, m_start, model, targets, candidates, *args, **kwargs):
        seen.append(list(candidates))
        return best_start(start, m_start, model, targets, candidates, *args, **kwargs)

    gc = GuidanceComputer(MODEL, bench_guidance.settings_0ffa4e1())
    gc.plan(PAD, 0.0)
    for case in ("q exit", "past V_1"):
        warm = copy.deepcopy(gc)
        nav = bench_guidance.FIXED_STATES[case]
        payload.best_start = recording
        try:
            batches = bench_guidance.count_solves(lambda: warm.plan(nav, bench_guidance.hp_of(nav)))
        finally:
            payload.best_start = best_start
        first = seen[-1][0]
        if case == "q exit":
            assert first == (gc.cmd.h1, gc.cmd.h1p)
            continue
        v_junction = payload.junction_velocity(nav.v_i, TARGETS)
        assert v_junction > TARGETS.v1 and gc.profile.knots[1] == TARGETS.v1
        assert first == (float(gc.profile.h(v_junction)), float(gc.profile.dh(v_junction)))
        assert first[0] > max(nav.h, gc.cmd.h1)  # the climb continued: above the vehicle and the old junction
        assert seen[-1][1] == (gc.cmd.h1, gc.cmd.h1p)
        assert len(batches) == 12 and sum(batches) == 30
        assert _cost(case, warm.cmd.h1, warm.cmd.h1p) > _cost(case, REFERENCE["paper/past V_1"]["h1"],
                                                               REFERENCE["paper/past V_1"]["h1p"]) + 1e-2


def _launch_evaluation() -> tuple[payload.Profile, payload.Evaluation]:
    targets = bench_guidance.settings_0ffa4e1().targets()
    prof = payload.build_profile((MODEL.v_surface, 0.0, 0.0), targets, 56_388.0, 30.0)
    return prof, payload.evaluate(prof, MODEL, MODEL.m0, targets)


def test_analytic_balance_partials_equal_central_differences() -> None:
    """The B4 partials dF/dVdot, dF/dh, dF/dh' (analytic) against central differences of Eq. (13)."""
    prof, ev = _launch_evaluation()
    v, h, hp, m, a = ev.v, ev.h, prof.dh(ev.v), ev.mass, ev.vdot
    f_a, f_h, f_hp = flight_model.balance_partials(MODEL, v, h, hp, m, MODEL.thrust, a)
    zero = np.zeros_like(v)

    def rhs(a_, h_, hp_):
        return flight_model._balance(MODEL, v, h_, hp_, m, MODEL.thrust, a_, zero)[0]

    ea, eh, ep = 1e-6 * np.maximum(a, 1.0), 1e-4 * np.maximum(h, 1.0), 1e-6 * np.maximum(np.abs(hp), 1e-2)
    np.testing.assert_allclose(f_a, (rhs(a + ea, h, hp) - rhs(a - ea, h, hp)) / (2 * ea), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(f_h, (rhs(a, h + eh, hp) - rhs(a, h - eh, hp)) / (2 * eh), rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(f_hp, (rhs(a, h, hp + ep) - rhs(a, h, hp - ep)) / (2 * ep), rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("with_hpp", [False, True])
def test_newton_derivative_equals_central_differences(with_hpp: bool) -> None:
    prof, ev = _launch_evaluation()
    v, h, hp = ev.v, ev.h, prof.dh(ev.v)
    hpp = prof.d2h(v) if with_hpp else None
    air = flight_model._air(MODEL, v, h)
    a = 0.7 * MODEL.thrust / ev.mass
    b = flight_model._balance_at(MODEL, air, v, hp, ev.mass, MODEL.thrust, a, hpp, derivative=True)
    e = 1e-6 * a
    up = flight_model._balance_at(MODEL, air, v, hp, ev.mass, MODEL.thrust, a + e, hpp).rhs
    down = flight_model._balance_at(MODEL, air, v, hp, ev.mass, MODEL.thrust, a - e, hpp).rhs
    ok = b.feasible & (np.abs(b.sin_rel) < 0.999)
    assert ok.sum() > 0.8 * v.size
    np.testing.assert_allclose(b.d_rhs[ok], ((up - down) / (2 * e))[ok], rtol=1e-5, atol=1e-8)


def test_warm_started_evaluation_equals_a_cold_one() -> None:
    """A Replan's warm starts, memo and shortened coarse march (docs/replan-evaluation.md, session 5)
    change J and the penalty only within 1e-7 (the evaluation's stated bound; 1e-4 is the optimiser's
    tolerance)."""
    targets = bench_guidance.settings_0ffa4e1().targets()
    replan = payload.Replan()
    start = (MODEL.v_surface, 0.0, 0.0)
    for h1, h1p in ((50_000.0, 20.0), (56_388.0, 30.0), (60_000.0, 25.0)):
        prof = payload.build_profile(start, targets, h1, h1p)
        warm = payload.evaluate(prof, MODEL, MODEL.m0, targets, replan)
        cold = payload.evaluate(prof, MODEL, MODEL.m0, targets)
        assert warm.J == pytest.approx(cold.J, abs=1e-7)
        assert warm.penalty == pytest.approx(cold.penalty, abs=1e-7)
        assert (warm.v_a, warm.v_b, warm.feasible) == (cold.v_a, cold.v_b, cold.feasible)
        assert payload.evaluate(prof, MODEL, MODEL.m0, targets, replan) is warm


def test_pinned_vehicle_is_the_one_of_the_fixture() -> None:
    """The pinned vehicle starts from the pad mass the fixed states were flown from (20,000 slug)."""
    assert VEHICLE.m0 == pytest.approx(20_000.0 * 14.59390293720636)
    assert VEHICLE.wing_area == pytest.approx(2_000.0 * 0.3048**2)
    assert PAD.mass == VEHICLE.m0


def test_profile_basis_equals_the_profile() -> None:
    """h, h', h'' from the grid's Hermite basis (one matrix product per segment) equal Profile's."""
    targets = bench_guidance.settings_0ffa4e1().targets()
    for prof in (payload.build_profile((MODEL.v_surface, 0.0, 0.0), targets, 56_388.0, 30.0),
                 payload.build_profile((2_000.0, 20_000.0, 40.0), targets, 40_000.0, 0.0),
                 payload.Profile.single(2_400.0, 61_000.0, 16.0, targets.vf, targets.hf, targets.hpf)):
        v = payload.velocity_grid(prof, 101)
        h, hp, hpp = payload.ProfileBasis(prof.knots, v).values(prof)
        np.testing.assert_allclose(h, prof.h(v), rtol=1e-13, atol=1e-9)
        np.testing.assert_allclose(hp, prof.dh(v), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(hpp, prof.d2h(v), rtol=1e-11, atol=1e-15)


def test_batched_evaluations_equal_single_ones() -> None:
    """Profiles evaluated together in one batch of solves (the SIGNUM candidate with its penalty
    differences) get the J and penalty each gets alone, and the same q boundary points."""
    targets = bench_guidance.settings_0ffa4e1().targets()
    start = (MODEL.v_surface, 0.0, 0.0)
    profiles = [payload.build_profile(start, targets, h1, h1p)
                for h1, h1p in ((50_000.0, 20.0), (56_388.0, 30.0), (60_000.0, 25.0), (48_768.0, 5.0))]
    batch = payload.evaluate_many(profiles, MODEL, MODEL.m0, targets, payload.Replan())
    for prof, ev in zip(profiles, batch):
        alone = payload.evaluate(prof, MODEL, MODEL.m0, targets)
        assert ev.J == pytest.approx(alone.J, rel=1e-9)
        assert ev.penalty == pytest.approx(alone.penalty, rel=1e-7, abs=1e-12)
        assert (ev.v_a, ev.v_b, ev.feasible) == (alone.v_a, alone.v_b, alone.feasible)
        np.testing.assert_allclose(ev.mass, alone.mass, rtol=1e-9)


def test_coarse_march_on_the_levels_it_reads_equals_all_levels() -> None:
    """The coarse march solving only the levels its path reads (predicted from another profile's
    path, completed where the march reads more) gives the march of a solve on all five levels."""
    targets = bench_guidance.settings_0ffa4e1().targets()
    start = (MODEL.v_surface, 0.0, 0.0)
    first = payload.build_profile(start, targets, 30_000.0, 50.0)
    grid = payload._grid(first, MODEL, targets.grid_points, None)
    levels = payload._coarse_levels(payload.MASS_FLOOR_FRACTION * MODEL.m0, MODEL.m0, None)
    m_floor = payload.MASS_FLOOR_FRACTION * MODEL.m0

    def march(prof, last):
        h, hp, _ = grid.basis.values(prof)
        air = flight_model._air(MODEL, grid.v, h)
        masses, solved = payload._coarse_march(MODEL, grid, hp[None, :], air, levels, MODEL.m0, m_floor, last)
        return masses[0], solved[0]

    path, solved = march(first, None)
    assert np.isnan(solved).sum() == 0  # without a last path every level is solved
    last = (solved / levels[:, None], path)
    for h1, h1p, unsolved in ((30_030.0, 50.1, 0.3), (60_000.0, 10.0, 0.0)):  # near the last path; far from it
        prof = payload.build_profile(start, targets, h1, h1p)
        warm_path, warm_solved = march(prof, last)
        assert np.isnan(warm_solved).sum() > unsolved * warm_solved.size  # levels not solved
        cold_path, _ = march(prof, None)
        np.testing.assert_allclose(warm_path, cold_path, rtol=1e-9)


@pytest.mark.parametrize("with_hpp", [False, True])
def test_newton_kernel_is_the_balance(with_hpp: bool) -> None:
    """The Newton kernel (Vdot-independent terms precomputed, Eqs. 13-16 rewritten with
    V_0 s / V_e and u / V_e for the relative angle) gives Eq. (13)'s residual of _balance_at, and
    its slope equals central differences of that residual."""
    prof, ev = _launch_evaluation()
    v, h, hp = ev.v, ev.h, prof.dh(ev.v)
    hpp = prof.d2h(v) if with_hpp else None
    air = flight_model._air(MODEL, v, h)
    thrust = np.full(v.shape, MODEL.thrust)
    kernel = flight_model._Newton(MODEL, air, v, hp, ev.mass, thrust, hpp)
    for a in (0.7 * MODEL.thrust / ev.mass, ev.vdot, np.full(v.shape, 1e-3)):
        r, dr = kernel.residual(a)
        rhs = flight_model._balance_at(MODEL, air, v, hp, ev.mass, thrust, a, hpp).rhs
        np.testing.assert_allclose(r, rhs - a, rtol=1e-12, atol=1e-9)
        e = 1e-6 * np.maximum(a, 1.0)
        up, down = kernel.residual(a + e, slope=False)[0], kernel.residual(a - e, slope=False)[0]
        b = flight_model._balance_at(MODEL, air, v, hp, ev.mass, thrust, a, hpp)
        ok = b.feasible & (np.abs(b.sin_rel) < 0.999)
        assert ok.sum() > 0.5 * v.size
        np.testing.assert_allclose(dr[ok], ((up - down) / (2 * e))[ok], rtol=1e-5, atol=1e-8)


def _bowl(x: np.ndarray) -> float:
    """A smooth cost with its minimum beyond the first variable's upper bound (that bound active)."""
    return float((x[0] - 7.0) ** 2 + 3.0 * np.sin(0.3 * x[1]) + 0.01 * (x[1] - 30.0) ** 2)


@pytest.mark.parametrize("x0", [(5.0, 0.0), (6.096, 28.0), (1.0, 100.0)])
def test_batched_lbfgsb_takes_scipys_own_steps(x0) -> None:
    """L-BFGS-B with the cost and its forward differences from one batch (payload.lbfgsb_minimise)
    visits exactly the points, and ends at exactly the point, of scipy's L-BFGS-B making the
    differences itself (jac=None, eps and the 3x evaluation budget), on a deterministic cost;
    a start on a bound (differences reversed) included."""
    optimize = pytest.importorskip("scipy.optimize")
    bounds = [(0.0, 6.096), (0.0, 100.0)]
    own: list[tuple[float, ...]] = []

    def one(x):
        own.append(tuple(x))
        return _bowl(x)

    ref = optimize.minimize(one, np.array(x0), method="L-BFGS-B", bounds=bounds,
                            options={"maxiter": 15, "maxfun": 3 * payload.LBFGSB_MAX_EVALUATIONS,
                                     "eps": payload.LBFGSB_DIFFERENCE_STEP, "ftol": payload.LBFGSB_FTOL,
                                     "gtol": payload.LBFGSB_GTOL})
    batched: list[tuple[float, ...]] = []
    batches = []

    def many(points):
        batches.append(len(points))
        batched.extend(tuple(p) for p in points)
        return [_bowl(p) for p in points]

    res = payload.lbfgsb_minimise(many, np.array(x0), bounds, optimize, maxiter=15)
    assert batched == own  # bit for bit, in order
    assert tuple(res.x) == tuple(ref.x) and res.nit == ref.nit and res.fun == ref.fun
    assert set(batches) == {3} and len(batches) == len(own) // 3


def test_lbfgsb_forward_steps_are_scipys() -> None:
    """The difference steps equal scipy's own rule (its private helper, where this scipy has it)."""
    numdiff = pytest.importorskip("scipy.optimize._numdiff")
    adjust = getattr(numdiff, "_adjust_scheme_to_bounds", None)
    if adjust is None:
        pytest.skip("this scipy has no _adjust_scheme_to_bounds")
    lower, upper = np.array([0.0, 0.0]), np.array([6.096, 100.0])
    for x in ([0.0, 0.0], [6.096, 100.0], [6.0955, 99.9995], [3.0, 50.0]):
        x = np.array(x)
        want, _ = adjust(x, np.full(2, 1e-3), 1, "1-sided", lower, upper)
        np.testing.assert_array_equal(payload.lbfgsb_forward_steps(x, 1e-3, lower, upper), want)
    narrow_lo, narrow_hi = np.array([5.0, 0.0]), np.array([5.0005, 100.0])  # narrower than a step: to the far bound
    x = np.array([5.0002, 10.0])
    want, _ = adjust(x, np.full(2, 1e-3), 1, "1-sided", narrow_lo, narrow_hi)
    np.testing.assert_array_equal(payload.lbfgsb_forward_steps(x, 1e-3, narrow_lo, narrow_hi), want)


PATHS = json.loads((Path(__file__).parent / "fixtures" / "signum_paths_0ffa4e1.json").read_text())["paths"]


def _search_from_the_old_start(case: str) -> tuple[payload.OptimisationResult, list[int]]:
    """SIGNUM from the start GuidanceComputer.plan chose at 0ffa4e1 (its three candidates) for a
    bench case, and the sizes of the batches of solves it took."""
    settings = bench_guidance.settings_0ffa4e1()
    targets = settings.targets()
    nav = PAD if case == "launch" else bench_guidance.FIXED_STATES[case]
    hp = 0.0 if case == "launch" else bench_guidance.hp_of(nav)
    start = (nav.v_i, max(nav.h, 0.0), max(hp, 0.0))
    candidates = [(settings.h1_guess, settings.h1p_guess), (0.5 * (start[1] + settings.h1_max), start[2])]
    if case != "launch":
        launch = REFERENCE["paper/launch"]
        candidates.insert(0, (launch["h1"], launch["h1p"]))
    batches: list[int] = []
    evaluate_many = payload._evaluate_many

    def counting(profiles, *args, **kwargs):
        batches.append(len(profiles))
        return evaluate_many(profiles, *args, **kwargs)

    payload._evaluate_many = counting
    try:
        replan = payload.Replan()
        h1, h1p = payload.best_start(start, nav.mass, MODEL, targets, candidates, replan)
        return payload.optimise_signum(start, nav.mass, MODEL, targets, h1, h1p, replan), batches
    finally:
        payload._evaluate_many = evaluate_many


@pytest.mark.parametrize("case", ["launch", "q exit", "past V_1"])
def test_signum_visits_the_lattice_points_of_0ffa4e1(case: str) -> None:
    """From the same start, SIGNUM visits exactly the (h_1, h_1') of commit 8b759b2, in order
    (fixtures/signum_paths_0ffa4e1.json), although the penalty's differences of a point are now
    solved only once the point is taken after a rejected step or at a level's first step, and the
    first candidate's in best_start's batch: the same decisions from the same values."""
    res, _ = _search_from_the_old_start(case)
    visited = np.array([(h1, h1p) for h1, h1p, _ in res.history])
    assert visited.shape == np.shape(PATHS[case])
    np.testing.assert_allclose(visited, PATHS[case], rtol=0.0, atol=1e-9)


def test_penalty_differences_only_for_points_taken() -> None:
    """The q-exit re-plan (every level's first step rejected) solves 13 profiles, not 17: no
    differences for the three rejected trial points, the first candidate's in best_start's batch."""
    res, batches = _search_from_the_old_start("q exit")
    assert sum(batches) == 13 and len(batches) == 6
    assert (res.h1, res.h1p) == pytest.approx((REFERENCE["paper/q exit"]["h1"], REFERENCE["paper/q exit"]["h1p"]), abs=1e-6)


def test_lbfgsb_replan_is_batches_of_three() -> None:
    """An L-BFGS-B re-plan is best_start's batch of its candidates (no penalty differences: L-BFGS-B
    does not use them) and then one batch of three per point (the cost and its two differences)."""
    batches = bench_guidance.count_solves(lambda: _plan("scipy", "launch"))
    assert batches[0] == 2  # the two launch candidates alone
    assert batches[1] == 2  # the start again (in the Replan's memo) and its two differences
    assert set(batches[2:]) == {3}
