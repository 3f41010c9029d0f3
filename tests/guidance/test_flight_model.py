"""On-board model: the q boundary, Eqs. (19)-(25), and the quasi-steady balance, Eqs. (13)-(16).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fmus.guidance import control
from fmus.guidance.computer import GuidanceSettings
from fmus.guidance.flight_model import OnboardModel, _balance, q_boundary_altitude, q_boundary_flight, quasi_steady
from fmus.guidance.spline import Segment
from support.guidance import paper_profile, V0, VF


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
