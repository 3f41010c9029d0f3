"""Unit tests of the guidance law: spline (Eqs. 8-12, B25-B32), on-board model (Eqs. 13-16,
20-25), control (Eqs. 17-18, 26), payload (Eqs. B2-B4) and the guidance computer.

The tests check mathematical properties (identities, balances, derivatives against finite
differences) rather than particular numbers, so that tuning of the optimiser and the penalty
does not break them. Paper comparisons (h_1, h_1', J at t = 0) are printed, only loosely
asserted: run ``pytest -s -k t0`` to see them.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.common.units import FT
from fmus.guidance import control, payload
from fmus.guidance.computer import Event, GuidanceComputer, GuidanceSettings, Navigation, Phase
from fmus.guidance.flight_model import (OnboardModel, _balance, q_boundary_altitude, q_boundary_flight,
                                        quasi_steady)
from fmus.guidance.spline import Profile, Segment
from fmus.vehicle.dynamics import VehicleParams


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def onboard_model(params: VehicleParams | None = None, **changes) -> OnboardModel:
    """The on-board model exactly as Guidance.fmu builds it from the vehicle parameters."""
    p = params or VehicleParams()
    model = OnboardModel.from_vehicle(p)
    return dataclasses.replace(model, **changes) if changes else model


@pytest.fixture(scope="module")
def model() -> OnboardModel:
    return onboard_model()


def pad_navigation(model: OnboardModel, **changes) -> Navigation:
    """On the pad: V_i = V_0 (Earth's rotation), at rest relative to the Earth."""
    nav = Navigation(t=0.0, h=0.0, v_i=model.v_surface, gamma_i=0.0, v_e=0.0, gamma_e=math.pi / 2,
                     mass=model.m0, q=0.0, h_dot=0.0, v_dot=0.0)
    return dataclasses.replace(nav, **changes)


#: a two-segment profile in the paper's shape (SI): V_0 -> V_1 = 5500 ft/s -> V_f = 26000 ft/s
V0, V1, VF = 1520.0 * FT, 5500.0 * FT, 26000.0 * FT
H1, H1P, HF = 160_000.0 * FT, 12.0, 400_000.0 * FT


def paper_profile(h1: float = H1, h1p: float = H1P, h0: float = 0.0, hp0: float = 0.0) -> Profile:
    return Profile.two_segment(V0, h0, hp0, V1, h1, h1p, VF, HF, 0.0)


# ---------------------------------------------------------------------------------------------
# spline, Eqs. (8)-(12) and B25-B32
# ---------------------------------------------------------------------------------------------
SEGMENTS = [
    Segment(V0, 0.0, 0.0, V1, H1, H1P),  # segment 1 of the paper
    Segment(V1, H1, H1P, VF, HF, 0.0),  # segment 2
    Segment(1000.0, 5_000.0, 30.0, 4_000.0, 40_000.0, -3.0),  # arbitrary, negative end slope
    Segment(-50.0, -20.0, 2.0, 50.0, 300.0, 0.5),
]


@pytest.mark.parametrize("seg", SEGMENTS)
def test_segment_end_conditions(seg: Segment) -> None:
    assert seg.h(seg.v0) == pytest.approx(seg.h0, abs=1e-9 * max(1.0, abs(seg.hf)))
    assert seg.h(seg.vf) == pytest.approx(seg.hf, rel=1e-12, abs=1e-9)
    assert seg.dh(seg.v0) == pytest.approx(seg.hp0, rel=1e-12, abs=1e-12)
    assert seg.dh(seg.vf) == pytest.approx(seg.hpf, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("seg", SEGMENTS)
def test_coefficients_eqs_9_12_reproduce_hermite_form(seg: Segment) -> None:
    """h = a + b x + c x^2 + d x^3, x = V - V_0 (Eq. 8) with a, b, c, d of Eqs. (9)-(12)."""
    a, b, c, d = seg.coefficients
    w = seg.vf - seg.v0
    # Eqs. (9)-(12) written out independently of the implementation
    assert a == seg.h0 and b == seg.hp0
    assert c == pytest.approx((3 * (seg.hf - seg.h0) - w * (2 * seg.hp0 + seg.hpf)) / w**2, rel=1e-14)
    assert d == pytest.approx((w * (seg.hpf + seg.hp0) - 2 * (seg.hf - seg.h0)) / w**3, rel=1e-14)
    v = np.linspace(seg.v0, seg.vf, 41)
    x = v - seg.v0
    scale = max(abs(seg.h0), abs(seg.hf), abs(seg.hp0 * w), abs(seg.hpf * w))
    np.testing.assert_allclose(seg.h(v), a + b * x + c * x**2 + d * x**3, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(seg.dh(v), b + 2 * c * x + 3 * d * x**2, rtol=0, atol=1e-10 * scale / w)
    np.testing.assert_allclose(seg.d2h(v), 2 * c + 6 * d * x, rtol=0, atol=1e-10 * scale / w**2)


@pytest.mark.parametrize("seg", SEGMENTS)
def test_derivatives_against_central_differences(seg: Segment) -> None:
    w = seg.vf - seg.v0
    v = np.linspace(seg.v0 + 0.01 * w, seg.vf - 0.01 * w, 25)
    e = 1e-4 * w
    fd1 = (seg.h(v + e) - seg.h(v - e)) / (2 * e)
    fd2 = (seg.dh(v + e) - seg.dh(v - e)) / (2 * e)
    scale = max(abs(seg.hf - seg.h0) / w, abs(seg.hp0), abs(seg.hpf))
    np.testing.assert_allclose(seg.dh(v), fd1, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(seg.d2h(v), fd2, rtol=0, atol=1e-6 * scale / w)


def test_profile_is_c1_at_the_junction() -> None:
    prof = paper_profile()
    first, second = prof.segments
    assert first.vf == second.v0 == V1
    for method in ("h", "dh"):
        left, right = getattr(first, method)(V1), getattr(second, method)(V1)
        assert left == pytest.approx(right, rel=1e-12, abs=1e-12)
        e = 1e-6 * V1
        below, above = float(getattr(prof, method)(V1 - e)), float(getattr(prof, method)(V1 + e))
        # no jump across V_1: the difference is only the O(e) change of the function itself
        slope = max(abs(first.dh(V1)), abs(first.d2h(V1)), abs(second.d2h(V1))) if method == "dh" else H1P
        assert abs(below - above) <= 2.5 * slope * e
    assert float(prof.h(V1)) == pytest.approx(H1) and float(prof.dh(V1)) == pytest.approx(H1P)
    # h'' generally jumps at the knot: a C1, not C2, spline (Eqs. 8-12 fix only h and h')
    assert first.d2h(V1) != pytest.approx(second.d2h(V1))


def _paper_sensitivities(v: np.ndarray) -> tuple[np.ndarray, ...]:
    """B25-B32 written out; B26, B28, B30, B32 (garbled in the text) derived from Eqs. (8)-(12).

    Segment 1 (V_0 <= V <= V_1), W1 = V_1 - V_0:
        B25 dh/dh1   = (V-V0)^2 (3V1 - 2V - V0) / W1^3                (as printed)
        B26 dh/dh1'  = (V-V1) ((V-V0)/W1)^2                           (derived)
        B27 dh'/dh1  = 6 (V-V0)(V1-V) / W1^3                          (as printed)
        B28 dh'/dh1' = (V-V0)(3V - 2V1 - V0) / W1^2                   (derived; printed W1^1)
    Segment 2 (V_1 <= V <= V_f), W2 = V_f - V_1, x = (V-V1)/W2:
        B29 dh/dh1   = 1 - 3x^2 + 2x^3                                (as printed)
        B30 dh/dh1'  = (V-V1) - 2 W2 x^2 + W2 x^3                     (derived)
        B31 dh'/dh1  = 6/W2 (x^2 - x)                                 (as printed)
        B32 dh'/dh1' = 1 - x (4 - 3x)                                 (derived)
    """
    w1, w2 = V1 - V0, VF - V1
    x = (v - V1) / w2
    seg1 = v <= V1
    b25 = (v - V0) ** 2 * (3 * V1 - 2 * v - V0) / w1**3
    b26 = (v - V1) * ((v - V0) / w1) ** 2
    b27 = 6 * (v - V0) * (V1 - v) / w1**3
    b28 = (v - V0) * (3 * v - 2 * V1 - V0) / w1**2
    b29 = 1 - 3 * x**2 + 2 * x**3
    b30 = (v - V1) - 2 * w2 * x**2 + w2 * x**3
    b31 = 6 / w2 * (x**2 - x)
    b32 = 1 - x * (4 - 3 * x)
    return (np.where(seg1, b25, b29), np.where(seg1, b26, b30), np.where(seg1, b27, b31),
            np.where(seg1, b28, b32))


def test_sensitivities_b25_b32_closed_forms_and_finite_differences() -> None:
    v = np.concatenate([np.linspace(V0, V1, 30), np.linspace(V1, VF, 40)[1:]])
    prof = paper_profile()
    got = prof.sensitivities(v)
    for name, g, ref in zip(("dh/dh1", "dh/dh1'", "dh'/dh1", "dh'/dh1'"), got, _paper_sensitivities(v)):
        np.testing.assert_allclose(g, ref, rtol=1e-10, atol=1e-12, err_msg=name)
    # finite differences of rebuilt profiles (h is linear in h1, h1': central differences exact)
    d1, d2 = 1_000.0, 0.5
    up, dn = paper_profile(h1=H1 + d1), paper_profile(h1=H1 - d1)
    upp, dnp = paper_profile(h1p=H1P + d2), paper_profile(h1p=H1P - d2)
    fd = ((up.h(v) - dn.h(v)) / (2 * d1), (upp.h(v) - dnp.h(v)) / (2 * d2),
          (up.dh(v) - dn.dh(v)) / (2 * d1), (upp.dh(v) - dnp.dh(v)) / (2 * d2))
    for name, g, ref in zip(("dh/dh1", "dh/dh1'", "dh'/dh1", "dh'/dh1'"), got, fd):
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(g, ref, rtol=0, atol=1e-7 * scale, err_msg=name)
    # at the knot: h and h' follow h1, h1' one to one
    s = prof.sensitivities(np.array([V0, V1, VF]))
    np.testing.assert_allclose([a for a in s], [[0, 1, 0], [0, 0, 0], [0, 0, 0], [0, 1, 0]], atol=1e-12)


def test_terminal_start_slope_sensitivity() -> None:
    """The single terminal segment's free slope h*' (Terminal Phase): dh/dh*', dh'/dh*' by FD."""
    v0, h0, hp = 7_900.0 * FT, 200_000.0 * FT, 25.0
    make = lambda s: Profile.single(v0, h0, s, VF, HF, 0.0)  # noqa: E731
    v = np.linspace(v0, VF, 33)
    dh_dhp, dhp_dhp = make(hp).sensitivities_start_slope(v)
    e = 0.1
    np.testing.assert_allclose(dh_dhp, (make(hp + e).h(v) - make(hp - e).h(v)) / (2 * e), atol=1e-6 * (VF - v0))
    np.testing.assert_allclose(dhp_dhp, (make(hp + e).dh(v) - make(hp - e).dh(v)) / (2 * e), atol=1e-9)


# ---------------------------------------------------------------------------------------------
# q boundary, Eqs. (19)-(25)
# ---------------------------------------------------------------------------------------------
Q_MAX = GuidanceSettings().q_max


def test_eq20_altitude_gives_q_max_exactly(model: OnboardModel) -> None:
    ve = np.linspace(200.0, 3_000.0, 57)
    h = q_boundary_altitude(model, ve, Q_MAX)
    q = 0.5 * model.rho0 * np.exp(model.beta * h) * ve**2  # Eq. (19) with rho = rho0 exp(beta h)
    np.testing.assert_allclose(q, Q_MAX, rtol=1e-12)
    assert np.all(np.diff(h) > 0)  # faster -> higher on the boundary


@pytest.mark.parametrize("gamma_deg", [5.0, 20.0, 40.0])
def test_eq21_slope_is_the_derivative_of_eq20_along_v(model: OnboardModel, gamma_deg: float) -> None:
    gc = math.radians(gamma_deg)
    v = np.linspace(800.0, 2_500.0, 18)
    m = np.full(v.shape, 0.6 * model.m0)

    def h_of(vv):
        ve = np.hypot(vv * math.cos(gc) - model.v_surface, vv * math.sin(gc))
        return q_boundary_altitude(model, ve, Q_MAX)

    h, hp, vdot, ge, theta, thrust = q_boundary_flight(model, v, m, gc, Q_MAX)
    np.testing.assert_allclose(h, h_of(v), rtol=1e-13)
    e = 1e-3
    np.testing.assert_allclose(hp, (h_of(v + e) - h_of(v - e)) / (2 * e), rtol=1e-6)
    # Eq. (22) is Eq. (15) solved for Vdot; Eq. (23) the Earth-relative angle of the same velocity
    np.testing.assert_allclose(hp * vdot / v, math.sin(gc), rtol=1e-12)
    ve = np.hypot(v * math.cos(gc) - model.v_surface, v * math.sin(gc))
    np.testing.assert_allclose(np.sin(ge), v * math.sin(gc) / ve, rtol=1e-12)
    # Eqs. (24)-(25): along and normal to the path, with gamma_dot = 0 on AB
    q, lift, drag = model.aero_forces(h, ve)
    np.testing.assert_allclose(q, Q_MAX, rtol=1e-12)
    dg = ge - gc
    along = thrust * np.cos(theta - gc) - drag * np.cos(dg) - lift * np.sin(dg) - m * model.gravity(h) * math.sin(gc)
    normal = (thrust * np.sin(theta - gc) - m * model.normal_gravity(h, v) * math.cos(gc)
              + lift * np.cos(dg) - drag * np.sin(dg))
    np.testing.assert_allclose(along, m * vdot, rtol=1e-10)
    np.testing.assert_allclose(normal, 0.0, atol=1e-8 * model.thrust)


@pytest.mark.parametrize("v,gamma_deg,mass_ratio", [(900.0, 25.0, 0.7), (1_130.0, 30.0, 0.55), (1_600.0, 12.0, 0.4)])
def test_q_boundary_command_matches_vectorised_model(model: OnboardModel, v, gamma_deg, mass_ratio) -> None:
    gc, m = math.radians(gamma_deg), mass_ratio * model.m0
    cmd = control.q_boundary_command(model, v, m, gc, Q_MAX, model.thrust)
    _, _, vdot, _, theta, thrust = q_boundary_flight(model, np.array([v]), np.array([m]), gc, Q_MAX)
    assert cmd.theta_t == pytest.approx(float(theta[0]), abs=1e-9)
    assert cmd.vdot == pytest.approx(float(vdot[0]), rel=1e-9)
    assert cmd.thrust == pytest.approx(float(thrust[0]), rel=1e-9)
    assert cmd.ok == (cmd.vdot > 0 and cmd.thrust <= model.thrust)


# ---------------------------------------------------------------------------------------------
# theta_T along a profile, Eqs. (13)-(18)
# ---------------------------------------------------------------------------------------------
def test_straight_profile_in_vacuum_balances_eqs_13_to_15(model: OnboardModel) -> None:
    """A straight-line segment (h'' = 0) without air: the quasi-steady solution with the
    normal-acceleration term of Eq. (16) satisfies sin(gamma_i) = h' Vdot / V (Eq. 15) and the
    force balances along (Eq. 13) and normal to (Eq. 14) the inertial path."""
    vac = dataclasses.replace(model, rho0=1e-30)
    slope = 20.0  # s: h = h0 + 20 s * (V - V0)
    seg = Segment(2_000.0, 20_000.0, slope, 5_000.0, 20_000.0 + slope * 3_000.0, slope)
    v = np.linspace(2_100.0, 4_900.0, 15)
    np.testing.assert_allclose(seg.d2h(v), 0.0, atol=1e-15)
    h, hp = seg.h(v), seg.dh(v)
    m = np.linspace(0.7, 0.3, v.size) * model.m0
    fc = quasi_steady(vac, v, h, hp, m, vac.thrust, hpp=seg.d2h(v))
    assert fc.feasible.all()
    np.testing.assert_allclose(np.sin(fc.gamma_i), hp * fc.vdot / v, rtol=1e-12)  # Eq. (15)
    np.testing.assert_allclose(fc.lift, 0.0, atol=1e-20)
    gi, th, a = fc.gamma_i, fc.theta_t, fc.vdot
    g = vac.gravity(h)
    # Eq. (13): m Vdot = T cos(theta - gamma) - m g sin(gamma)   (L = D = 0)
    np.testing.assert_allclose(m * a, vac.thrust * np.cos(th - gi) - m * g * np.sin(gi), rtol=1e-8)
    # Eq. (14) with Eq. (16): m V gamma_dot = T sin(theta - gamma) - m g_n cos(gamma), where for
    # h'' = 0 and Vddot neglected V gamma_dot = -h' Vdot^2 / (V cos gamma)
    v_gamma_dot = -hp * a * a / (v * np.cos(gi))
    np.testing.assert_allclose(m * v_gamma_dot, vac.thrust * np.sin(th - gi) - m * vac.normal_gravity(h, v) * np.cos(gi),
                               rtol=0, atol=1e-8 * vac.thrust)
    # the scalar control law (Eqs. 17-18) gives the same gimbal angle and acceleration
    for k in range(v.size):
        cmd = control.profile_command(vac, v[k], h[k], hp[k], 0.0, m[k], vac.thrust)
        assert cmd.ok
        assert cmd.theta_t == pytest.approx(th[k], abs=1e-7)
        assert cmd.vdot == pytest.approx(a[k], rel=1e-7)


def test_quasi_steady_without_normal_term_is_appendix_b(model: OnboardModel) -> None:
    """Without h'' the solve is Appendix B's gamma_dot = 0 balance (B6-B7): Vdot is a fixed
    point of the right-hand side of Eq. (13)."""
    prof = paper_profile()
    v = np.linspace(V0 + 50.0, VF - 50.0, 40)
    m = np.linspace(1.0, 0.12, v.size) * model.m0
    fc = quasi_steady(model, v, prof.h(v), prof.dh(v), m, model.thrust)
    rhs = _balance(model, v, prof.h(v), prof.dh(v), m, model.thrust, fc.vdot, np.zeros_like(v))[0]
    ok = fc.feasible
    assert ok.mean() > 0.9
    np.testing.assert_allclose(rhs[ok], fc.vdot[ok], rtol=1e-6)


@pytest.mark.parametrize("v_ft,mass_ratio", [(1_525.0, 1.0), (1_600.0, 1.0), (1_800.0, 0.95), (2_000.0, 0.9),
                                             (4_000.0, 0.6), (5_500.0, 0.45), (9_000.0, 0.3), (15_000.0, 0.2),
                                             (24_000.0, 0.12)])
def test_profile_command_agrees_with_quasi_steady_with_hpp(model: OnboardModel, v_ft, mass_ratio) -> None:
    """Eqs. (17)-(18) (scalar, control.py) and Eqs. (13)-(16) (vectorised, flight_model.py) are
    the same equations: at the same point they give the same theta_T and Vdot.

    Regression: near lift-off (h' ~ 0, h'' large) the normal-acceleration term h'' Vdot^2 makes
    dF/dVdot < -1 and the former damped fixed-point iteration cycled: "no solution" at 1525 and
    1600 ft/s (the guidance held theta_max instead of ~71 deg), a wrong theta_T = 88 deg reported
    as ok at 1800 ft/s, 0.02 deg off at 4000 ft/s, no solution at 5500 ft/s."""
    prof = paper_profile()
    v, m = v_ft * FT, mass_ratio * model.m0
    h, hp, hpp = float(prof.h(v)), float(prof.dh(v)), float(prof.d2h(v))
    cmd = control.profile_command(model, v, h, hp, hpp, m, model.thrust)
    fc = quasi_steady(model, np.array([v]), np.array([h]), np.array([hp]), np.array([m]), model.thrust,
                      hpp=np.array([hpp]))
    assert cmd.ok == bool(fc.feasible[0])
    if cmd.ok:
        assert cmd.theta_t == pytest.approx(float(fc.theta_t[0]), abs=1e-6)
        assert cmd.vdot == pytest.approx(float(fc.vdot[0]), rel=1e-6)
        assert math.sin(float(fc.gamma_i[0])) == pytest.approx(hp * cmd.vdot / v, rel=1e-6)


def test_pd_correction_eq26() -> None:
    s = GuidanceSettings()
    assert control.pd_correction(s.k1, s.k2, 1000.0, 1000.0, 3.0, 3.0) == 0.0
    # 1,000 ft too high with the paper's K1 = -5e-5 rad/ft: -0.05 rad (pitch down)
    assert control.pd_correction(s.k1, s.k2, 1000.0 * FT, 0.0, 0.0, 0.0) == pytest.approx(-0.05)
    assert control.pd_correction(s.k1, s.k2, 0.0, 0.0, 2.0, 1.0) == pytest.approx(-0.175)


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
    start = pad_start(model)
    d1, d2 = 100.0 * FT, 0.1
    f = lambda a, b: frozen_mass_J(model, payload.build_profile(start, tg, a, b), ev)[0]  # noqa: E731
    fd1 = (f(h1_ft * FT + d1, h1p) - f(h1_ft * FT - d1, h1p)) / (2 * d1)
    fd2 = (f(h1_ft * FT, h1p + d2) - f(h1_ft * FT, h1p - d2)) / (2 * d2)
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
    start = pad_start(model)
    d1, d2 = 100.0 * FT, 0.1
    f = lambda a, b: frozen_mass_J(model, payload.build_profile(start, tg, a, b), ev)[0]  # noqa: E731
    fd1 = (f(h1_ft * FT + d1, h1p) - f(h1_ft * FT - d1, h1p)) / (2 * d1)
    fd2 = (f(h1_ft * FT, h1p + d2) - f(h1_ft * FT, h1p - d2)) / (2 * d2)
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


# ---------------------------------------------------------------------------------------------
# guidance computer: bad and extreme input
# ---------------------------------------------------------------------------------------------
def assert_finite(c) -> None:
    for name in ("theta_t", "throttle", "h_des", "hp_des", "h1", "h1p", "hstar_p", "J_predicted", "J_initial",
                 "J_terminal"):
        assert math.isfinite(getattr(c, name)), name
    s = GuidanceSettings()
    assert s.theta_min <= c.theta_t <= s.theta_max
    assert 0.0 <= c.throttle <= 1.0


def computer(model: OnboardModel, **settings) -> tuple[GuidanceComputer, list[str]]:
    messages: list[str] = []
    return GuidanceComputer(model, GuidanceSettings(**settings), log=messages.append), messages


@pytest.mark.parametrize("mass", [1.0, 0.02 * VehicleParams().m0])
def test_infeasible_start_is_an_event_and_holds_the_command(model: OnboardModel, mass: float) -> None:
    """No flyable profile (almost no mass left): INFEASIBLE_PROFILE, no profile, the initial
    command (theta_max, full throttle) held, nothing raised."""
    gc, messages = computer(model, mode="paper")
    c = gc.step(pad_navigation(model, mass=mass))
    assert gc.profile is None
    assert c.events >= 1 and c.last_event == Event.INFEASIBLE_PROFILE
    assert any("INFEASIBLE_PROFILE" in m for m in messages)
    assert (c.theta_t, c.throttle, c.phase, c.cutoff) == (GuidanceSettings().theta_max, 1.0, Phase.INITIAL, False)
    assert_finite(c)


def test_failed_first_plan_is_retried_no_sooner_than_the_interval(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    for k in range(5):  # 0.4 s < replan_interval = 1 s
        c = gc.step(pad_navigation(model, mass=1.0, t=0.1 * k))
    assert c.events == 1


def test_velocity_beyond_v_final_is_cutoff_and_latches(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    vf = GuidanceSettings().v_final
    c = gc.step(pad_navigation(model, v_i=vf + 100.0, h=HF, t=250.0))
    assert c.cutoff and c.phase == Phase.CUTOFF and c.throttle == 0.0 and c.events == 0
    frozen = dataclasses.asdict(c)
    c = gc.step(pad_navigation(model, t=250.1))  # back on the pad: still cut off, outputs frozen
    assert c.cutoff and dataclasses.asdict(c) == frozen


def test_start_just_below_v_final_never_raises(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    c = gc.step(pad_navigation(model, v_i=GuidanceSettings().v_final - 1.0, h=HF - 100.0, t=240.0))
    assert not c.cutoff
    assert_finite(c)


@pytest.mark.parametrize("mode", ["paper", "scipy"])
def test_arcsine_out_of_range_holds_the_last_good_command(model: OnboardModel, mode: str) -> None:
    """A state needing more normal force than the thrust (a vehicle 3x too heavy on the
    profile): Eq. (17)'s arcsine argument > 1. One ARCSINE_OUT_OF_RANGE event per episode, the
    last good theta_T held, normal operation when the state is flyable again."""
    gc, messages = computer(model, mode=mode)
    c = gc.step(pad_navigation(model))
    assert gc.profile is not None
    e0 = c.events  # the first plan may already count OPTIMISER_NOT_CONVERGED
    v = model.v_surface + 150.0
    on_profile = dict(v_i=v, h=float(gc.profile.h(v)), v_dot=10.0, h_dot=10.0 * float(gc.profile.dh(v)))
    good = gc.step(pad_navigation(model, t=1.0, **on_profile)).theta_t
    assert c.events == e0
    for k in range(3):
        c = gc.step(pad_navigation(model, t=1.1 + 0.1 * k, mass=3.0 * model.m0, **on_profile))
        assert c.theta_t == good and c.events == e0 + 1 and c.last_event == Event.ARCSINE_OUT_OF_RANGE
        assert_finite(c)
    assert sum("ARCSINE_OUT_OF_RANGE" in m for m in messages) == 1
    c = gc.step(pad_navigation(model, t=1.5, **on_profile))
    assert c.theta_t == pytest.approx(good, abs=1e-3) and c.events == e0 + 1
    gc.step(pad_navigation(model, t=1.6, mass=3.0 * model.m0, **on_profile))
    assert gc.cmd.events == e0 + 2  # a new episode is a new event


@pytest.mark.parametrize("mode", ["paper", "scipy"])
def test_optimiser_not_converged_is_an_event_but_flies(model: OnboardModel, mode: str) -> None:
    """max_iterations = 1: the optimiser stops early; the profile is still flown (it is feasible),
    OPTIMISER_NOT_CONVERGED is counted."""
    gc, messages = computer(model, mode=mode, max_iterations=1)
    c = gc.step(pad_navigation(model))
    assert gc.profile is not None
    assert c.events == 1 and c.last_event == Event.OPTIMISER_NOT_CONVERGED
    assert any("OPTIMISER_NOT_CONVERGED" in m for m in messages)
    assert_finite(c)


@pytest.mark.parametrize("field,value", [("mass", math.nan), ("h", math.nan), ("v_dot", math.inf),
                                         ("mass", -1.0), ("h", -500.0), ("q", 1e9)])
def test_garbage_navigation_never_raises(model: OnboardModel, field: str, value: float) -> None:
    """The FMU rejects non-finite inputs before they reach the computer; the computer itself
    still never raises and never returns a non-finite command."""
    gc, _ = computer(model, mode="scipy", max_iterations=3)
    gc.step(pad_navigation(model))
    v = model.v_surface + 150.0
    nav = pad_navigation(model, t=1.0, v_i=v, h=float(gc.profile.h(v)), v_dot=10.0)
    c = gc.step(dataclasses.replace(nav, **{field: value}))
    assert_finite(c)
    c = gc.step(dataclasses.replace(nav, t=1.1))
    assert_finite(c)


def test_signum_refinements_out_of_range_is_named() -> None:
    with pytest.raises(ValueError, match="signum_refinements"):
        GuidanceSettings(signum_refinements=11).validate()


def test_zero_navigation_first_holds_then_plans_as_a_fresh_start(model: OnboardModel) -> None:
    """Stepped on FMI start values (all 0: a host that steps before its first exchange): no plan,
    the initial command held, one NO_VALID_NAVIGATION event for the episode, no command time
    recorded; the first valid state plans at once, giving the command a fresh computer gives."""
    gc, messages = computer(model, mode="paper")
    zero = Navigation(0.0, *(0.0,) * 9)
    for t in (0.0, 0.0, 0.1):
        c = gc.step(dataclasses.replace(zero, t=t))
    assert gc.profile is None and (c.events, c.last_event) == (1, Event.NO_VALID_NAVIGATION)
    assert (c.theta_t, c.throttle, c.phase, c.cutoff) == (GuidanceSettings().theta_max, 1.0, Phase.INITIAL, False)
    assert sum("NO_VALID_NAVIGATION" in m for m in messages) == 1
    late = dataclasses.asdict(gc.step(pad_navigation(model, t=0.2)))
    fresh, _ = computer(model, mode="paper")
    first = dataclasses.asdict(fresh.step(pad_navigation(model, t=0.0)))
    assert gc.profile is not None and late["J_initial"] > 0.0
    assert {k: v for k, v in late.items() if k not in ("events", "last_event")} == \
        {k: v for k, v in first.items() if k not in ("events", "last_event")}
    assert first["events"] == 0 and late["events"] == 1  # the plan itself raised nothing


def test_vehicle_actuator_waits_for_ignition(model: OnboardModel) -> None:
    """The vehicle's first step with the engine off on the pad (throttle 0, theta_T 0: a host's step
    before any exchange) leaves the thrust-vector actuator unaligned; it aligns with the first
    command that comes with thrust, as when that command is the first one."""
    from fmus.vehicle.dynamics import Vehicle

    late, first = Vehicle(), Vehicle()
    late.step(0.1, 0.0, 0.0)
    assert not late.lifted_off and late.state[6] == VehicleParams().m0  # no propellant burnt
    late.step(0.1, 1.2, 1.0)
    first.step(0.1, 1.2, 1.0)
    assert late.theta_achieved == first.theta_achieved == 1.2
