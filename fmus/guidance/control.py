"""Gimbal and throttle commands for one guidance step (scalar, fast).

- flight along a profile: theta_T and Vdot from Eqs. (17)-(18) solved together (Vddot neglected
  as in the paper), the normal acceleration from Eq. (16);
- flight along the q boundary: Eqs. (21)-(25) with gamma_i frozen at gamma_ic;
- terminal PD correction, Eq. (26).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..vehicle import aero, atmosphere
from .flight_model import OnboardModel


@dataclass(frozen=True)
class Command:
    theta_t: float
    vdot: float
    thrust: float
    ok: bool  # the arcsine/arccos arguments were inside [-1, 1] and Vdot > 0


def _lift_drag(model: OnboardModel, h: float, ve: float) -> tuple[float, float]:
    q = 0.5 * atmosphere.density(h, model.rho0, model.beta) * ve * ve
    if ve <= 1e-9:
        return 0.0, 0.0
    mach = ve / atmosphere.speed_of_sound(h)
    cl = model.cl_hypersonic if mach >= 5.0 else aero.lift_coefficient(mach, model.alpha, model.geometry)
    return q * model.geometry.wing_area * cl, q * model.drag_area


def _gravity(model: OnboardModel, h: float, v: float) -> tuple[float, float]:
    r = model.r_earth + h
    g = model.mu / (r * r)
    return g, (g - v * v / r) if model.centrifugal else g


def profile_command(model: OnboardModel, v: float, h: float, hp: float, hpp: float, m: float,
                    thrust: float, iterations: int = 30) -> Command:
    """theta_T and Vdot along the profile at (V_i, h): Eqs. (15)-(18).

    Vdot is the root of r(Vdot) = F(Vdot) - Vdot, F the right-hand side of Eq. (18) with theta_T
    from Eq. (17): secant steps from the thrust acceleration, regula falsi (Illinois) on
    [1e-3, min(3 T/m, V/|h'|)] where they do not converge (the same solve as
    flight_model.quasi_steady; a damped fixed point cycles where h'' makes dF/dVdot < -1).
    """
    g, g_n = _gravity(model, h, v)
    # what does not depend on Vdot, once per command (the same operations as _lift_drag's per value)
    half_rho = 0.5 * atmosphere.density(h, model.rho0, model.beta)
    sound = atmosphere.speed_of_sound(h)
    cl_sub, cl_sup, cl_hyp = model.lift_coefficients
    wing_area, drag_area, v_surface = model.geometry.wing_area, model.drag_area, model.v_surface
    asin, cos, sin, hypot, atan2 = math.asin, math.cos, math.sin, math.hypot, math.atan2

    def residual(vdot: float) -> tuple[float, float, bool]:
        sin_gi = hp * vdot / v  # Eq. (15), clipped to [-1, 1] as max(-1, min(1, x)) does (NaN -> 1)
        sin_gi = sin_gi if sin_gi < 1.0 else 1.0
        sin_gi = sin_gi if sin_gi > -1.0 else -1.0
        gi = asin(sin_gi)
        cg = cos(gi)
        vh = v * cg - v_surface
        vv = v * sin_gi
        ve = hypot(vh, vv)
        ge = atan2(vv, vh)
        if ve <= 1e-9:
            lift = drag = 0.0
        else:
            q = half_rho * ve * ve
            mach = ve / sound
            cl = cl_sub if mach < 1.0 else (cl_sup if mach < 5.0 else cl_hyp)  # aero.lift_coefficient
            lift, drag = q * wing_area * cl, q * drag_area
        cos_rel, sin_rel = cos(ge - gi), sin(ge - gi)
        normal = (hpp * vdot * vdot - hp * vdot * vdot / v) / max(cg, 1e-6)  # V gamma_dot, Eq. (16)
        arg = (m * normal + m * g_n * cg - lift * cos_rel + drag * sin_rel) / thrust
        clipped = arg if arg < 1.0 else 1.0
        rel = asin(clipped if clipped > -1.0 else -1.0)
        new = (thrust * cos(rel) - lift * sin_rel - drag * cos_rel) / m - g * sin_gi  # (18)
        return new - vdot, rel + gi, -1.0 <= arg <= 1.0  # theta_T of Eq. (17)

    def done(r: float, a: float) -> bool:
        return abs(r) <= 1e-9 * max(1.0, abs(a))

    lo = 1e-3
    hi = max(min(3.0 * thrust / m, (1.0 - 1e-9) * v / max(abs(hp), 1e-12)), lo)
    a0 = min(max(thrust / m, lo), hi)
    r0, theta, ok = residual(a0)
    a = a0
    if not done(r0, a0):
        a = min(max(a0 + r0, lo), hi)
        for _ in range(iterations):
            r, theta, ok = residual(a)
            if done(r, a) or r == r0:
                break
            a0, r0, a = a, r, min(max(a - r * (a - a0) / (r - r0), lo), hi)
        else:
            r = math.inf
        if not done(r, a):  # bracketing fallback (Illinois)
            r_lo, r_hi = residual(lo)[0], residual(hi)[0]
            r = math.inf
            if r_lo * r_hi <= 0.0:
                side = 0
                for _ in range(2 * iterations):
                    a = (lo * r_hi - hi * r_lo) / (r_hi - r_lo) if r_hi != r_lo else 0.5 * (lo + hi)
                    r, theta, ok = residual(a)
                    if done(r, a):
                        break
                    if (r > 0.0) == (r_lo > 0.0):
                        lo, r_lo = a, r
                        r_hi = 0.5 * r_hi if side > 0 else r_hi
                        side = 1
                    else:
                        hi, r_hi = a, r
                        r_lo = 0.5 * r_lo if side < 0 else r_lo
                        side = -1
            ok = ok and abs(r) <= 1e-6 * max(1.0, abs(a)) + 1e-3
    return Command(theta, a, thrust, ok and a > 1e-3)


def q_boundary_command(model: OnboardModel, v: float, m: float, gamma_c: float, q_max: float,
                       thrust_max: float) -> Command:
    """theta_T and thrust on q = q_max with gamma_i = gamma_ic, Eqs. (20)-(25)."""
    sg, cg = math.sin(gamma_c), math.cos(gamma_c)
    vh = v * cg - model.v_surface
    ve = math.hypot(vh, v * sg)
    h = math.log(2.0 * q_max / (model.rho0 * ve * ve)) / model.beta  # Eq. (20)
    rho = atmosphere.density(h, model.rho0, model.beta)
    hp = -rho / (model.beta * q_max) * (vh * cg + v * sg * sg)  # Eq. (21)
    if hp <= 1e-9:
        return Command(math.nan, 0.0, 0.0, False)
    vdot = v * sg / hp  # Eq. (22)
    ge = math.asin(max(-1.0, min(1.0, v * sg / ve)))  # Eq. (23)
    lift, drag = _lift_drag(model, h, ve)
    g, g_n = _gravity(model, h, v)
    dg = ge - gamma_c
    x = m * vdot + drag * math.cos(dg) + lift * math.sin(dg) + m * g * sg  # Eq. (24): T cos(theta - gamma)
    y = drag * math.sin(dg) - lift * math.cos(dg) + m * g_n * cg  # Eq. (25): T sin(theta - gamma)
    thrust = math.hypot(x, y)
    return Command(gamma_c + math.atan2(y, x), vdot, thrust, vdot > 0.0 and thrust <= thrust_max)


def pd_correction(k1: float, k2: float, h: float, h_des: float, hp: float, hp_des: float) -> float:
    """Delta theta_T = K1 (h_a - h_des) + K2 (h_a' - h_des'), Eq. (26); K1 in rad/m, K2 in rad/s."""
    return k1 * (h - h_des) + k2 * (hp - hp_des)
