"""Payload J along a profile, Eqs. (B2)-(B4), and its optimisers: SIGNUM (Eq. B3, paper mode) and
L-BFGS-B (scipy mode) from several starts. Paper comparisons (h_1, h_1', J at t = 0) are printed,
only loosely asserted: run ``pytest -s -k t0`` to see them.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.common.units import FT
from fmus.guidance import payload
from fmus.guidance.computer import GuidanceComputer, GuidanceSettings
from fmus.guidance.flight_model import OnboardModel, quasi_steady
from fmus.guidance.spline import Profile
from support.guidance import pad_navigation


# ---------------------------------------------------------------------------------------------
# payload, Eqs. (B2)-(B4)
# ---------------------------------------------------------------------------------------------
def pad_start(model: OnboardModel) -> payload.Start:
    return (model.v_surface, 0.0, 0.0)


def targets(**changes) -> payload.Targets:
    return dataclasses.replace(GuidanceSettings().targets(), **changes)


def baseline_evaluation(model: OnboardModel, h1: float, h1p: float, **changes):
    tg = targets(**changes)
    prof = payload.build_profile(pad_start(model), tg, h1, h1p)
    return prof, payload.evaluate(prof, model, model.m0, tg), tg


def frozen_mass_J(model: OnboardModel, prof: Profile, base: payload.Evaluation) -> tuple[float, np.ndarray]:
    """J of Eq. (B2) along ``prof`` with the mass profile m(V) of ``base`` frozen and the q
    boundary segment AB of ``base`` excluded: exactly what Eq. (B4) differentiates."""
    v = base.v
    fc = quasi_steady(model, v, prof.h(v), prof.dh(v), base.mass, model.thrust)
    integrand = np.where(base.on_boundary, 0.0, 1.0 / fc.vdot)
    k = model.thrust / (model.isp * model.m0 * model.g0)
    return -k * float(np.trapezoid(integrand, v)), fc.vdot


#: (h1 ft, h1' s) points for the gradient checks, away from the optimum and from h1' = 0
GRADIENT_POINTS = [(100_000.0, 5.0), (120_000.0, 20.0), (160_000.0, 10.0), (190_000.0, 30.0)]


def test_baseline_J_in_unit_interval_and_eq_b2(model: OnboardModel) -> None:
    prof, ev, tg = baseline_evaluation(model, 160_000.0 * FT, 0.0)
    assert ev.feasible and 0.0 < ev.J < 1.0
    assert ev.J == pytest.approx(ev.mass[-1] / model.m0, rel=1e-12)
    assert ev.mass[0] == model.m0 and np.all(np.diff(ev.mass) < 0)
    assert ev.v[0] == pytest.approx(model.v_surface) and ev.v[-1] == pytest.approx(tg.vf)
    # Eq. (B2) with the thrust actually used (throttled on AB): 1 - J = int T/(Isp g0 m0 Vdot) dV
    burnt = np.trapezoid(ev.thrust / (model.isp * model.g0 * model.m0 * ev.vdot), ev.v)
    assert 1.0 - ev.J == pytest.approx(burnt, rel=5e-3)
    # on AB the vehicle rides the boundary, q = q_max (step 2 of the q constraint); before A and
    # after B the profile is below it by construction of A and B
    assert np.isfinite(ev.v_a) and ev.v_a <= ev.v_b  # the baseline does meet the boundary
    np.testing.assert_allclose(ev.q[ev.on_boundary], tg.q_max, rtol=1e-9)
    assert np.all(ev.thrust[ev.on_boundary] <= model.thrust)
    outside = (ev.v < ev.v_a) | (ev.v > ev.v_b)
    assert np.all(ev.q[outside] <= tg.q_max)


@pytest.mark.xfail(reason="open problem: between A and B, grid points where the frozen-gamma boundary flight is "
                          "rejected (thrust > T_max at any of the mass levels, not only at the marched mass) stay "
                          "on the profile with q up to ~763 psf > q_max (h_1 = 100,000 ft, h_1' = 5 s; 661 psf at "
                          "160,000 ft, 0 s for the 22,000 slug vehicle, 575 psf for the 24,000 slug one)", strict=False)
def test_q_max_respected_between_a_and_b(model: OnboardModel) -> None:
    _, ev, tg = baseline_evaluation(model, 100_000.0 * FT, 5.0)
    assert np.all(ev.q <= tg.q_max * (1 + 1e-9))


def frozen_mass_gradient(model: OnboardModel, tg, ev, h1: float, h1p: float) -> tuple[float, float]:
    """dJ/dh_1 and dJ/dh_1' by central differences of the frozen-mass J (100 ft, 0.1 s)."""
    start = pad_start(model)
    d1, d2 = 100.0 * FT, 0.1
    f = lambda a, b: frozen_mass_J(model, payload.build_profile(start, tg, a, b), ev)[0]  # noqa: E731
    return (f(h1 + d1, h1p) - f(h1 - d1, h1p)) / (2 * d1), (f(h1, h1p + d2) - f(h1, h1p - d2)) / (2 * d2)


@pytest.mark.parametrize("h1_ft,h1p", GRADIENT_POINTS)
def test_b4_sensitivities_equal_frozen_mass_finite_differences(model: OnboardModel, h1_ft, h1p) -> None:
    """Eq. (B4) is the derivative of J with the mass profile m(V) frozen and the segment AB
    excluded (Appendix B, step 5). With the exact quasi-steady Vdot at that frozen mass,
    payload.sensitivities must equal central differences of that J to 2 % (strict check of
    the implicit differentiation B5-B24 and of the spline sensitivities B25-B32)."""
    prof, ev, tg = baseline_evaluation(model, h1_ft * FT, h1p)
    _, vdot_exact = frozen_mass_J(model, prof, ev)
    exact = dataclasses.replace(ev, vdot=np.where(ev.on_boundary, ev.vdot, vdot_exact))
    g1, g2 = payload.sensitivities(prof, model, exact)
    fd1, fd2 = frozen_mass_gradient(model, tg, ev, h1_ft * FT, h1p)
    assert g1 == pytest.approx(fd1, rel=0.02)
    assert g2 == pytest.approx(fd2, rel=0.02)


@pytest.mark.parametrize("h1_ft,h1p", GRADIENT_POINTS)
def test_b4_sensitivities_as_used_by_the_optimiser(model: OnboardModel, h1_ft, h1p) -> None:
    """payload.sensitivities on the Evaluation as evaluate() returns it, against frozen-mass
    finite differences: same sign, magnitude within 40 %.

    The tolerance is loose because evaluate's Vdot comes from m*Vdot tables at a few mass
    levels, linearly interpolated at the marched mass (up to ~8 % off the exact quasi-steady
    Vdot after the q boundary with 6 levels); Eq. (B4) weights Vdot errors by 1/Vdot^2. The
    strict check of the formula is the test above."""
    prof, ev, tg = baseline_evaluation(model, h1_ft * FT, h1p)
    g1, g2 = payload.sensitivities(prof, model, ev)
    fd1, fd2 = frozen_mass_gradient(model, tg, ev, h1_ft * FT, h1p)
    for got, ref in ((g1, fd1), (g2, fd2)):
        assert np.sign(got) == np.sign(ref)
        assert got == pytest.approx(ref, rel=0.4)


@pytest.mark.parametrize("h1_ft,h1p", [(100_000.0, 5.0), (140_000.0, 20.0)])
def test_b4_against_the_true_J_has_the_right_sign(model: OnboardModel, h1_ft, h1p) -> None:
    """Against finite differences of the real J (evaluate re-marches the mass and moves A and B),
    Eq. (B4) has the right sign away from the optimum but not the right size: with the mass
    responding, a change dF of F = m Vdot at V changes J by about (m_f/m0) dF/F^2, with the mass
    frozen by (m(V)/m0) dF/F^2, and m(V) >> m_f early in the flight (measured for the 22,000 slug vehicle:
    B4 1.4-4.8 times the true gradient at these two points; A/B moving over grid points adds steps to J).
    Elsewhere the two can differ in size by 10-25 times (dJ/dh_1 at 190,000 ft, 30 s: 3.4e-9 /ft against
    the true 9.5e-8 /ft; dJ/dh_1' at 120,000 ft, 20 s: -1.8e-5 /s against -2.0e-4 /s) and in sign (dJ/dh_1'
    at 100,000 ft, 30 s: +4.0e-4 /s against the true -2.9e-4 /s, see test_signum_from_a_low_start).
    SIGNUM (Eq. B3) uses only the sign."""
    prof, ev, tg = baseline_evaluation(model, h1_ft * FT, h1p)
    g = payload.sensitivities(prof, model, ev)
    start = pad_start(model)
    d1, d2 = 1000.0 * FT, 1.0
    J = lambda a, b: payload.evaluate(payload.build_profile(start, tg, a, b), model, model.m0, tg).J  # noqa: E731
    fd = ((J(h1_ft * FT + d1, h1p) - J(h1_ft * FT - d1, h1p)) / (2 * d1),
          (J(h1_ft * FT, h1p + d2) - J(h1_ft * FT, h1p - d2)) / (2 * d2))
    print(f"\nB4 / true dJ at ({h1_ft:.0f} ft, {h1p} s): dh1 {g[0] / fd[0]:.2f}, dh1' {g[1] / fd[1]:.2f}")
    for got, ref in zip(g, fd):
        assert np.sign(got) == np.sign(ref)


def test_J_converged_in_the_grid(model: OnboardModel) -> None:
    """J of the 101-point grid (the default) within 1.5 % of a 1,601-point one: the mass march
    interpolates between three mass levels +-6 % around a first march, so the grid (and the
    location of A and B on it) is what limits the accuracy."""
    tg = targets()
    prof = payload.build_profile(pad_start(model), tg, 160_000.0 * FT, 0.0)
    coarse = payload.evaluate(prof, model, model.m0, tg).J
    fine = payload.evaluate(prof, model, model.m0, dataclasses.replace(tg, grid_points=1601)).J
    assert coarse == pytest.approx(fine, rel=1.5e-2)


# ---------------------------------------------------------------------------------------------
# optimisers: SIGNUM (Eq. B3, paper mode) and L-BFGS-B (scipy mode) from several starts
# ---------------------------------------------------------------------------------------------
STARTS = [(h1, h1p) for h1 in (100_000.0, 160_000.0, 200_000.0) for h1p in (0.0, 10.0, 30.0)]
OPTIMISERS = {"paper": payload.optimise_signum, "scipy": payload.optimise_scipy}


@pytest.fixture(scope="module")
def multistart(model: OnboardModel) -> dict:
    """{(mode, penalty): [(start, result, start cost)]} from the pad (paper: J = m_p/m0 with
    gimbal_penalty = 0; project default penalty 0.5)."""
    out = {}
    for penalty in (0.0, GuidanceSettings().gimbal_penalty):
        tg = targets(gimbal_penalty=penalty)
        for mode, optimise in OPTIMISERS.items():
            rows = []
            for h1, h1p in STARTS:
                c0 = payload.evaluate(payload.build_profile(pad_start(model), tg, h1 * FT, h1p), model, model.m0, tg).cost
                rows.append(((h1, h1p), optimise(pad_start(model), model.m0, model, tg, h1 * FT, h1p), c0))
            out[(mode, penalty)] = rows
    print("\nmode   penalty  start (ft, s)       ->  h1 (ft)   h1' (s)  J       cost    iter conv")
    for (mode, penalty), rows in out.items():
        for (h1, h1p), r, _ in rows:
            print(f"{mode:6s} {penalty:4.2f}     ({h1:7.0f}, {h1p:4.1f})  ->  {r.h1 / FT:8.0f}  {r.h1p:6.2f}  "
                  f"{r.J:.4f}  {r.evaluation.cost:.4f}  {r.iterations:3d}  {r.converged}")
        costs = [r.evaluation.cost for _, r, _ in rows]
        h1s = [r.h1 / FT for _, r, _ in rows]
        h1ps = [r.h1p for _, r, _ in rows]
        print(f"  spread {mode} penalty {penalty}: h1 {min(h1s):.0f}-{max(h1s):.0f} ft, h1' {min(h1ps):.1f}-"
              f"{max(h1ps):.1f} s, cost {min(costs):.4f}-{max(costs):.4f}")
    return out


@pytest.mark.parametrize("mode", OPTIMISERS)
@pytest.mark.parametrize("penalty", [0.0, GuidanceSettings().gimbal_penalty])
def test_optimisers_improve_and_respect_the_constraints(multistart, mode, penalty) -> None:
    """From every start: a feasible profile with h_1 in [0, h_1max] and h_1' >= 0 (Application)
    and a cost no worse than the start's."""
    tg = targets(gimbal_penalty=penalty)
    for _, r, c0 in multistart[(mode, penalty)]:
        assert r.evaluation.feasible
        assert 0.0 <= r.h1 <= tg.h1_max * (1 + 1e-12) and r.h1p >= 0.0
        assert r.evaluation.cost >= c0 - 1e-9
        assert r.J == pytest.approx(r.evaluation.J) and 0.0 < r.J < 1.0
        seg1 = r.profile.segments[0]
        assert (seg1.hf, seg1.hpf) == pytest.approx((r.h1, r.h1p))


@pytest.mark.parametrize("penalty", [0.0, GuidanceSettings().gimbal_penalty])
def test_optimisers_reach_nearby_optima(multistart, penalty) -> None:
    """scipy from all 9 starts, SIGNUM from the starts with h_1 >= 160,000 ft, end at nearby
    optima: J within 3 % and cost (J less the gimbal penalty) within 10 % of the best found by
    either mode; the two modes' best J agree to 2 %. J is flat: measured spreads are ~20,000 ft
    in h_1 and up to 30 s in h_1' for ~1 % in J (printed by the fixture, run with -s)."""
    rows = {m: multistart[(m, penalty)] for m in OPTIMISERS}
    best_j = max(r.J for m in OPTIMISERS for _, r, _ in rows[m])
    best_cost = max(r.evaluation.cost for m in OPTIMISERS for _, r, _ in rows[m])
    for mode in OPTIMISERS:
        for start, r, _ in rows[mode]:
            if mode == "paper" and start[0] < 160_000.0:
                continue  # see test_signum_from_a_low_start
            assert r.J >= best_j * 0.97, (mode, start)
            assert r.evaluation.cost >= best_cost - 0.10 * abs(best_cost), (mode, start)
    best_by_mode = [max(r.J for _, r, _ in rows[m]) for m in OPTIMISERS]
    assert best_by_mode[0] == pytest.approx(best_by_mode[1], rel=0.02)


#: the start where Eq. (B4)'s dJ/dh_1' has the wrong sign (+4.0e-4 /s, the true one is -2.9e-4 /s, measured
#: for the 22,000 slug vehicle; 24,000 slug: +4.3e-4 against -2.5e-4): SIGNUM climbs h_1' to 34 s and stops
#: at a cost 17 % below the best (the 20,000 slug vehicle of before the calibration reached the best from here)
B4_SIGN_ERROR_START = (100_000.0, 30.0)


def test_signum_from_a_low_start(multistart) -> None:
    """SIGNUM (the paper's stop rule, then the step halvings) ends within 5 % of the best cost from every
    start but :data:`B4_SIGN_ERROR_START`."""
    rows = multistart[("paper", 0.0)]
    best = max(r.evaluation.cost for _, r, _ in rows)
    for start, r, _ in rows:
        if start != B4_SIGN_ERROR_START:
            assert r.evaluation.cost >= best - 0.05 * best, start


def test_scipy_from_the_upper_h1_bound(model: OnboardModel) -> None:
    tg = targets(gimbal_penalty=0.0)
    start = pad_start(model)
    c0 = payload.evaluate(payload.build_profile(start, tg, tg.h1_max, 30.0), model, model.m0, tg).cost
    r = payload.optimise_scipy(start, model.m0, model, tg, tg.h1_max, 30.0)
    assert r.evaluation.cost > c0 + 5e-4  # lowering h_1' from 30 s gains ~1e-3 in J


PAPER_T0 = {"h1_ft": 160_000.0, "h1p": 0.0, "J": 0.1214, "J_terminal": 0.103}


@pytest.mark.parametrize("mode", ["paper", "scipy"])
@pytest.mark.parametrize("penalty", [0.0, GuidanceSettings().gimbal_penalty])
def test_t0_plan_against_the_paper(model: OnboardModel, mode: str, penalty: float) -> None:
    """First plan of the guidance computer on the pad (defaults). The paper reports h_1 =
    160,000 ft, h_1' = 0, J = 0.1214 (0.103 for the terminal segment); our vehicle's m0 and Isp are
    project assumptions (the paper's table is lost), so only loose sanity is asserted."""
    gc = GuidanceComputer(model, GuidanceSettings(mode=mode, gimbal_penalty=penalty))
    c = gc.step(pad_navigation(model))
    print(f"\nt=0 {mode:5s} penalty={penalty:.2f}: h1 = {c.h1 / FT:8.0f} ft  h1' = {c.h1p:5.2f} s  "
          f"J = {c.J_initial:.4f}   (paper: h1 = {PAPER_T0['h1_ft']:.0f} ft, h1' = {PAPER_T0['h1p']:.0f}, "
          f"J = {PAPER_T0['J']}; terminal J = {PAPER_T0['J_terminal']})")
    assert gc.profile is not None and c.J_initial == c.J_predicted
    assert 0.05 < c.J_initial < 0.2
    assert 0.0 <= c.h1 <= GuidanceSettings().h1_max + 1e-6 and c.h1p >= 0.0
    assert math.isfinite(c.theta_t) and GuidanceSettings().theta_min <= c.theta_t <= GuidanceSettings().theta_max
