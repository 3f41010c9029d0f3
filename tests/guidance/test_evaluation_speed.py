"""The cheaper profile evaluation (issue 18, docs/replan-evaluation.md) gives the J of the one it replaced.

J and the penalty of profiles from the three re-plan states of benchmarks/bench_guidance.py (one crossing
the q boundary at launch, one leaving it, one past V_1, where the junction moves ahead) are pinned to
the values of main at 8b759b2 (before the change), evaluated alone and in one batch; the mechanisms
(the Newton step taken as final, the residual's unclipped branch, the zipped mass march) are checked
against their plain forms.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus.guidance import flight_model, payload
from fmus.vehicle.dynamics import Vehicle

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_guidance  # noqa: E402

MODEL = bench_guidance.onboard_model(bench_guidance.VEHICLE_0FFA4E1, bench_guidance.settings_0ffa4e1())
TARGETS = bench_guidance.settings_0ffa4e1().targets()


def _start(case: str) -> tuple[tuple[float, float, float], float]:
    if case == "launch":
        pad = bench_guidance.navigation(Vehicle(bench_guidance.VEHICLE_0FFA4E1).observe())
        return (pad.v_i, 0.0, 0.0), pad.mass
    nav = bench_guidance.FIXED_STATES[case]
    return (nav.v_i, nav.h, bench_guidance.hp_of(nav)), nav.mass


#: (h_1 m, h_1' s) -> (J, penalty) at 8b759b2 (/tmp script: payload.evaluate of build_profile there)
PINNED = {
    "launch": {(56_388.0, 30.0): (0.10710900211454509, 0.018280056125541042),
               (50_000.0, 20.0): (0.10658367803813269, 0.042402003290031444),
               (60_000.0, 25.0): (0.10790543743457537, 0.022077067034167078)},
    "q exit": {(56_007.0, 31.25): (0.094602650186441, 0.0323299114798874),
               (60_000.0, 28.0): (0.09448886856272658, 0.03175825139392571),
               (52_000.0, 35.0): (0.09464069658964684, 0.03375341053389608)},
    "past V_1": {(72_075.9, 5.0): (0.09049475195996376, 0.07412667288842914),
                 (80_000.0, 10.0): (0.09053175720807183, 0.0649751550263813),
                 (70_000.0, 2.0): (0.09041319861386612, 0.08017292992956085)},
}


@pytest.mark.parametrize("case", list(PINNED))
def test_J_equals_the_replaced_evaluation(case: str) -> None:
    start, m_start = _start(case)
    points = list(PINNED[case])
    profiles = [payload.build_profile(start, TARGETS, h1, h1p) for h1, h1p in points]
    alone = [payload.evaluate(p, MODEL, m_start, TARGETS) for p in profiles]
    batch = payload.evaluate_many(profiles, MODEL, m_start, TARGETS, payload.Replan())
    for point, one, many in zip(points, alone, batch):
        j_ref, penalty_ref = PINNED[case][point]
        for ev in (one, many):
            assert ev.feasible
            assert ev.J == pytest.approx(j_ref, rel=1e-9)
            assert ev.penalty == pytest.approx(penalty_ref, rel=1e-7, abs=1e-12)
    if case == "launch":
        assert all(ev.on_boundary.any() for ev in alone)  # the q boundary's A-B segment is in these J
    if case == "past V_1":
        assert profiles[0].segments[0].vf > TARGETS.v1  # the junction moved ahead


def _points(n_clipped: int):
    """(V, h, h', m, trial Vdot) at the launch profile's points, and ``n_clipped`` more with
    |sin gamma_i| = |h' Vdot / V| = 2 at the trial Vdot."""
    start, m_start = _start("launch")
    prof = payload.build_profile(start, TARGETS, 56_388.0, 30.0)
    ev = payload.evaluate(prof, MODEL, m_start, TARGETS)
    v, h, hp, m = ev.v[1:], ev.h[1:], prof.dh(ev.v[1:]), ev.mass[1:]
    a = 0.97 * ev.vdot[1:]  # near the solution: sin(gamma_i) < 1 at every point
    if n_clipped:
        v, h, m, a = (np.append(x, x[-n_clipped:]) for x in (v, h, m, a))
        hp = np.append(hp, 2.0 * v[-n_clipped:] / a[-n_clipped:])
    return v, h, hp, m, a


def _newton(v, h, hp, m) -> flight_model._Newton:
    return flight_model._Newton(MODEL, flight_model._air(MODEL, v, h), v, hp, m, np.full(v.shape, MODEL.thrust), None)


def test_residual_unclipped_branch_equals_the_general_expressions() -> None:
    """The points' r and dr/dVdot are the same bit for bit whether the residual takes its unclipped branch
    (no point clipped) or the general one (some other point clipped)."""
    v, h, hp, m, a = _points(0)
    v2, h2, hp2, m2, a2 = _points(3)
    plain, general = _newton(v, h, hp, m), _newton(v2, h2, hp2, m2)
    assert float(np.abs(plain.k * a).max()) < 1.0 < float(np.abs(general.k * a2).max())
    r, dr = plain.residual(a)
    r2, dr2 = general.residual(a2)
    np.testing.assert_array_equal(r, r2[:r.size])
    np.testing.assert_array_equal(dr, dr2[:r.size])


def test_final_newton_steps_satisfy_the_balance() -> None:
    """Vdot whose last Newton step was taken without a residual check solves Eq. (13) within the tolerance,
    from a cold start, a near one and one within NEWTON_FINAL_STEP (the step taken at once)."""
    v, h, hp, m, _ = _points(0)
    newton = _newton(v, h, hp, m)
    air, thrust = flight_model._air(MODEL, v, h), np.full(v.shape, MODEL.thrust)
    exact = flight_model.solve_flat(MODEL, air, v, hp, m, thrust)
    for guess in (None, 0.99 * exact, exact * (1.0 + 0.5 * flight_model.NEWTON_FINAL_STEP)):
        vdot = flight_model.solve_flat(MODEL, air, v, hp, m, thrust, guess=guess)
        r, _ = newton.residual(vdot, slope=False)
        assert np.all(np.abs(r) <= 1e-9 * np.maximum(1.0, vdot))
        np.testing.assert_allclose(vdot, exact, rtol=1e-9)


def _reference_march(v, levels, m_vdot, thrust, model, m_start, m_floor):
    """The Heun mass march of payload._march_mass written plainly (m Vdot linear in m per level interval)."""
    n = v.size

    def accel(j, m):
        k = int(np.clip(np.searchsorted(levels[1:-1, j], m, "right"), 0, levels.shape[0] - 2))
        slope = (m_vdot[k + 1, j] - m_vdot[k, j]) / (levels[k + 1, j] - levels[k, j])
        return (m_vdot[k, j] - slope * levels[k, j]) / m + slope

    flow = thrust / (model.isp * model.g0)
    mass, vdot, predicted = np.zeros(n), np.zeros(n), np.zeros(n - 1)
    m = m_start
    for j in range(n - 1):
        a = accel(j, m)
        mass[j], vdot[j] = m, a
        rate = flow[j] / max(a, payload.MIN_MARCH_ACCELERATION)
        predicted[j] = m_pred = max(m - rate * (v[j + 1] - v[j]), m_floor)
        rate2 = flow[j + 1] / max(accel(j + 1, m_pred), payload.MIN_MARCH_ACCELERATION)
        m = max(m - 0.5 * (rate + rate2) * (v[j + 1] - v[j]), m_floor)
    mass[-1], vdot[-1] = m, accel(n - 1, m)
    return mass, vdot, predicted


def _levels_and_m_vdot(n_levels: int):
    start, m_start = _start("launch")
    prof = payload.build_profile(start, TARGETS, 56_388.0, 30.0)
    ev = payload.evaluate(prof, MODEL, m_start, TARGETS)
    v, n = ev.v, ev.v.size
    m_floor = payload.MASS_FLOOR_FRACTION * MODEL.m0
    if n_levels == 3:
        levels = ev.mass * np.array(payload.MASS_BRACKET)[:, None]
    else:
        levels = np.broadcast_to(np.geomspace(m_floor, m_start, n_levels)[:, None], (n_levels, n))
    air = flight_model._air(MODEL, np.tile(v, n_levels), np.tile(ev.h, n_levels))
    vd = flight_model.solve_flat(MODEL, air, np.tile(v, n_levels), np.tile(prof.dh(v), n_levels), levels.ravel(),
                                 np.full(levels.size, MODEL.thrust))
    return v, levels, levels * vd.reshape(levels.shape), np.full(v.shape, MODEL.thrust), m_start, m_floor


def test_three_level_march_equals_its_plain_form() -> None:
    v, levels, m_vdot, thrust, m_start, m_floor = _levels_and_m_vdot(3)
    mass, vdot = payload._march_mass(v, levels, m_vdot, thrust, MODEL, m_start, m_floor)
    want = _reference_march(v, levels, m_vdot, thrust, MODEL, m_start, m_floor)
    np.testing.assert_allclose(mass, want[0], rtol=1e-13)
    np.testing.assert_allclose(vdot, want[1], rtol=1e-13)


def _first_unsolved_read(levels, m_vdot, mass, predicted):
    """The reads of the plain march (each mass at its point, each predictor mass one point on) and the
    first one whose interval has a level not solved: (point, interval) or (-1, -1)."""
    n = mass.size
    at = np.concatenate([mass, predicted])
    col = np.concatenate([np.arange(n), np.arange(1, n)])
    ok = np.isfinite(at)
    k = np.clip(np.searchsorted(levels, at[ok], "right") - 1, 0, levels.size - 2)
    col = col[ok]
    missing = ~(np.isfinite(m_vdot[k, col]) & np.isfinite(m_vdot[k + 1, col]))
    if not missing.any():
        return -1, -1
    first = int(col[missing].min())
    return first, int(k[missing & (col == first)].max())


@pytest.mark.parametrize("unsolved", [None, (2, 0), (3, 40), (1, 90)])
def test_coarse_march_equals_its_plain_form(unsolved) -> None:
    """The coarse march between five shared levels (intervals found by walking down) gives the plain
    march's mass path, and the first read of a level not solved (here: level k from point j on)."""
    v, levels, m_vdot, thrust, m_start, m_floor = _levels_and_m_vdot(5)
    m_vdot = m_vdot.copy()
    if unsolved is not None:
        m_vdot[unsolved[0], unsolved[1]:] = np.nan
    mass, first, k = payload._coarse_path(v, levels[:, 0], m_vdot, thrust, MODEL, m_start, m_floor)
    want_mass, _, predicted = _reference_march(v, levels, m_vdot, thrust, MODEL, m_start, m_floor)
    np.testing.assert_allclose(mass, want_mass, rtol=1e-13)
    assert (first, k) == _first_unsolved_read(levels[:, 0], m_vdot, want_mass, predicted)
    if unsolved is not None and unsolved[0] > 1:
        assert first >= 0  # the path crosses these levels: the case is exercised


def test_coarse_march_from_a_misleading_last_path_equals_a_cold_one(monkeypatch) -> None:
    """The coarse march warm-started from a path that is this profile's for the first half and far below
    it after (so it reads levels it did not solve, solves them and marches again) gives the path of the
    march with every level solved."""
    start, m_start = _start("launch")
    prof = payload.build_profile(start, TARGETS, 56_388.0, 30.0)
    grid = payload._grid(prof, MODEL, TARGETS.grid_points, None)
    h, hp, _ = grid.basis.values(prof)
    air = flight_model._air(MODEL, grid.v, h)
    m_floor = payload.MASS_FLOOR_FRACTION * MODEL.m0
    levels = np.geomspace(m_floor, m_start, payload.COARSE_MASS_LEVELS)
    cold, solved = payload._coarse_march(MODEL, grid, hp[None, :], air, levels, m_start, m_floor, None)
    vdot_last = solved[0] / levels[:, None]
    misleading = cold[0].copy()
    misleading[grid.v.size // 2:] = 1.05 * m_floor
    solves = []
    monkeypatch.setattr(payload, "solve_flat", lambda *a, **k: solves.append(a[2].size) or flight_model.solve_flat(*a, **k))
    warm, solved_warm = payload._coarse_march(MODEL, grid, hp[None, :], air, levels, m_start, m_floor,
                                              (vdot_last, misleading))
    assert len(solves) >= 2 and np.isnan(solved_warm).any()  # re-solved, and not on every level
    np.testing.assert_allclose(warm[0], cold[0], rtol=1e-9)


@pytest.mark.parametrize("case", list(PINNED))
def test_sensitivities_from_the_grid_equal_the_profiles(case: str) -> None:
    """B4 from the h' and spline sensitivities an evaluation carries (the grid's, shared by a re-plan's
    profiles) equals B4 from the profile itself."""
    import dataclasses

    start, m_start = _start(case)
    for h1, h1p in PINNED[case]:
        prof = payload.build_profile(start, TARGETS, h1, h1p)
        ev = payload.evaluate(prof, MODEL, m_start, TARGETS)
        for got, want in zip(ev.junction_sensitivities, prof.sensitivities(ev.v)):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(ev.hp, prof.dh(ev.v), rtol=1e-12, atol=1e-15)
        plain = dataclasses.replace(ev, hp=None, junction_sensitivities=None)
        np.testing.assert_allclose(payload.sensitivities(prof, MODEL, ev), payload.sensitivities(prof, MODEL, plain),
                                   rtol=1e-11)


#: |dJ| a warm evaluation (Replan.path: the coarse march only up to a few points past the last q > q_max
#: segment) may differ from a cold one: 4.3e-8 was the largest over the 779 profiles of bench_evaluate.py's
#: re-plans (docs/replan-evaluation.md), the optimiser's tolerance is 1e-4
WARM_J_TOLERANCE = 1e-7


def _coarse_points(monkeypatch) -> list[int]:
    """The grid points each coarse march of the evaluations that follow covers."""
    points: list[int] = []
    march = payload._coarse_march
    monkeypatch.setattr(payload, "_coarse_march", lambda model, grid, *a: points.append(grid.v.size) or march(model, grid, *a))
    return points


@pytest.mark.parametrize("case", list(PINNED))
def test_warm_evaluation_equals_a_cold_one(case: str, monkeypatch) -> None:
    """In a Replan, each profile after the first brackets the last one's mass path beyond the q boundary
    segment instead of marching the coarse levels there: its J and penalty are the cold evaluation's
    within WARM_J_TOLERANCE, and its coarse march is cut short (none past V_1, where q stays below q_max)."""
    start, m_start = _start(case)
    points = list(PINNED[case])
    replan = payload.Replan()
    coarse = _coarse_points(monkeypatch)
    warm = [payload.evaluate(payload.build_profile(start, TARGETS, h1, h1p), MODEL, m_start, TARGETS, replan)
            for h1, h1p in points]
    n = warm[0].v.size
    assert coarse[0] == n and all(k < n // 4 for k in coarse[1:])  # the first is cold, the others warm
    if case == "past V_1":
        assert len(coarse) == 1
    for (h1, h1p), ev in zip(points, warm):
        cold = payload.evaluate(payload.build_profile(start, TARGETS, h1, h1p), MODEL, m_start, TARGETS)
        assert abs(ev.J - cold.J) <= WARM_J_TOLERANCE
        assert abs(ev.penalty - cold.penalty) <= WARM_J_TOLERANCE
        assert (ev.v_a, ev.v_b, ev.feasible) == (cold.v_a, cold.v_b, cold.feasible)
        np.testing.assert_allclose(ev.mass, cold.mass, rtol=1e-6)


def test_q_segment_beyond_the_coarse_march_falls_back_to_a_cold_one(monkeypatch) -> None:
    """A warm evaluation whose q > q_max segment reaches past the points its coarse march covered (here the
    last evaluation's segment end made to lie before this profile's) marches the coarse levels everywhere,
    as a cold one: the same J within the solver's tolerance (not only within WARM_J_TOLERANCE)."""
    start, m_start = _start("launch")
    (a, ap), (b, bp) = list(PINNED["launch"])[:2]
    replan = payload.Replan()
    payload.evaluate(payload.build_profile(start, TARGETS, a, ap), MODEL, m_start, TARGETS, replan)
    assert replan.path[4] > 3  # the launch profile crosses the q boundary
    coarse = _coarse_points(monkeypatch)
    for segment_end in (-1, 0, replan.path[4] - payload.COARSE_SEGMENT_MARGIN - 2):
        replan.path = (*replan.path[:4], segment_end)
        replan.evaluations.clear()
        coarse.clear()
        prof = payload.build_profile(start, TARGETS, b, bp)
        ev = payload.evaluate(prof, MODEL, m_start, TARGETS, replan)
        assert coarse[-1] == ev.v.size  # the fallback: the coarse march on every point
        assert ev.J == pytest.approx(PINNED["launch"][(b, bp)][0], rel=1e-9)



def _refinement_solves(monkeypatch) -> list[int]:
    """The sizes of the quasi-steady solves without V gamma_dot (coarse and refinement) that follow."""
    sizes: list[int] = []
    solve = payload.solve_flat

    def counted(*args, **kwargs):
        if kwargs.get("hpp") is None and (len(args) < 7 or args[6] is None):
            sizes.append(args[2].size)
        return solve(*args, **kwargs)

    monkeypatch.setattr(payload, "solve_flat", counted)
    return sizes


@pytest.mark.parametrize("far, passes", [(False, 1), (True, 2)])
def test_one_refinement_pass_only_while_the_path_stays_close(far: bool, passes: int, monkeypatch) -> None:
    """Past V_1 (no q segment) a warm evaluation is one refinement pass bracketing the last path when its
    path stays within SINGLE_PASS_PATH_CHANGE of it (a penalty difference's neighbour), two when it moves
    further (a SIGNUM step to (80,000 m, 10 s)): J within WARM_J_TOLERANCE of a cold evaluation either way,
    and for the far profile one pass alone would not be (the criterion is what keeps the shortcut accurate)."""
    start, m_start = _start("past V_1")
    h1, h1p = (80_000.0, 10.0) if far else (72_075.9 + payload.PENALTY_DIFFERENCE_FRACTION * TARGETS.step_h1, 5.0)
    cold = payload.evaluate(payload.build_profile(start, TARGETS, h1, h1p), MODEL, m_start, TARGETS).J

    def warm(threshold: float) -> tuple[float, int]:
        monkeypatch.setattr(payload, "SINGLE_PASS_PATH_CHANGE", threshold)
        replan = payload.Replan()
        payload.evaluate(payload.build_profile(start, TARGETS, 72_075.9, 5.0), MODEL, m_start, TARGETS, replan)
        sizes = _refinement_solves(monkeypatch)
        ev = payload.evaluate(payload.build_profile(start, TARGETS, h1, h1p), MODEL, m_start, TARGETS, replan)
        monkeypatch.undo()
        return ev.J, len(sizes)

    j, solves = warm(payload.SINGLE_PASS_PATH_CHANGE)
    assert solves == passes  # no coarse march: the refinement passes only
    assert abs(j - cold) <= WARM_J_TOLERANCE
    if far:
        j_one, one = warm(math.inf)
        assert one == 1 and abs(j_one - cold) > WARM_J_TOLERANCE
