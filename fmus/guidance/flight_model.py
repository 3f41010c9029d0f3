"""The guidance computer's on-board model of the vehicle flying along a profile h(V_i).

Quasi-steady point-mass relations of the paper, evaluated vectorised along a velocity grid:
    sin(gamma_i) = h' Vdot / V_i                                   (Eq. 15, B6-B7)
    V_e = sqrt((V_i cos gamma_i - V_0)^2 + (h' Vdot)^2),  sin(gamma_e) = h' Vdot / V_e
    m Vdot = T cos(theta_T - gamma_i) - m g sin gamma_i - L sin(gamma_e - gamma_i)
             - D cos(gamma_e - gamma_i)                             (Eq. 13 / B6)
    T sin(theta_T - gamma_i) = m V_i gamma_i_dot + m g_n cos gamma_i + D sin(gamma_e - gamma_i)
             - L cos(gamma_e - gamma_i)                             (Eq. 14 / B7)
with V_0 = Omega R_e cos(lambda) the speed of the launch site. g_n is the paper's g, or, with
``centrifugal=True`` (our default, docs/guidance.md), g - V_i^2/r: Eq. (14) written in the
rotating local-horizontal frame. Without it the model asks for thrust against full gravity at
orbital speed, which is the flat-Earth error the paper's results show near V_f.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..vehicle import aero, atmosphere


@dataclass(frozen=True)
class OnboardModel:
    """What the flight software knows about its vehicle and the world (SI)."""

    thrust: float
    m0: float
    isp: float
    g0: float
    alpha: float
    geometry: aero.AeroGeometry
    drag_area: float  # C1 (m0/C2)^0.5, m^2
    rho0: float
    beta: float
    mu: float
    r_earth: float
    v_surface: float  # V_0 = Omega R_e cos(lambda), m/s
    centrifugal: bool = True

    @property
    def cl_hypersonic(self) -> float:
        return aero.hypersonic_lift_coefficient(self.alpha, self.geometry)

    def gravity(self, h: np.ndarray) -> np.ndarray:
        return self.mu / (self.r_earth + h) ** 2

    def normal_gravity(self, h: np.ndarray, v: np.ndarray) -> np.ndarray:
        """g in Eq. (14): with centrifugal relief g - V^2/r."""
        g = self.gravity(h)
        return g - v * v / (self.r_earth + h) if self.centrifugal else g

    def aero_forces(self, h: np.ndarray, ve: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, L, D (Appendix C) at altitude h and Earth-relative speed ve."""
        rho = atmosphere.density_array(h, self.rho0, self.beta)
        q = 0.5 * rho * ve * ve
        mach = ve / atmosphere.speed_of_sound_array(h)
        cl = aero.lift_coefficient_array(mach, self.alpha, self.geometry)
        return q, q * self.geometry.wing_area * cl, q * self.drag_area


@dataclass
class FlightCondition:
    """Quasi-steady flight along a profile at each grid point (arrays)."""

    vdot: np.ndarray
    gamma_i: np.ndarray
    gamma_e: np.ndarray
    v_earth: np.ndarray
    q: np.ndarray
    lift: np.ndarray
    drag: np.ndarray
    theta_t: np.ndarray
    feasible: np.ndarray  # the force balance has a solution with Vdot > 0


def _angles(model: OnboardModel, v, hp, vdot):
    sin_gi = np.clip(hp * vdot / v, -1.0, 1.0)
    gi = np.arcsin(sin_gi)
    vh = v * np.cos(gi) - model.v_surface
    vv = v * sin_gi
    ve = np.sqrt(vh * vh + vv * vv)
    ge = np.arctan2(vv, vh)
    return gi, ge, ve


def _balance(model: OnboardModel, v, h, hp, m, thrust, vdot, normal_accel):
    """Right-hand side of Eq. (13) for a trial Vdot, and the gimbal angle of Eq. (14)."""
    gi, ge, ve = _angles(model, v, hp, vdot)
    q, lift, drag = model.aero_forces(h, ve)
    d_gamma = ge - gi
    sin_rel = (m * normal_accel + m * model.normal_gravity(h, v) * np.cos(gi)
               + drag * np.sin(d_gamma) - lift * np.cos(d_gamma)) / thrust
    feasible = np.abs(sin_rel) <= 1.0
    rel = np.arcsin(np.clip(sin_rel, -1.0, 1.0))
    rhs = (thrust * np.cos(rel) - lift * np.sin(d_gamma) - drag * np.cos(d_gamma)) / m - model.gravity(h) * np.sin(gi)
    return rhs, gi, ge, ve, q, lift, drag, rel + gi, feasible


def quasi_steady(model: OnboardModel, v: np.ndarray, h: np.ndarray, hp: np.ndarray, m: np.ndarray,
                 thrust: np.ndarray | float, hpp: np.ndarray | None = None, iterations: int = 14) -> FlightCondition:
    """Solve Eqs. (13)-(15) for Vdot and theta_T at each point (vectorised Illinois root finding).

    With ``hpp`` the normal acceleration V gamma_dot of Eq. (16) (Vddot neglected as in the
    paper) is included (the control law, Eq. 17); without it gamma_dot = 0 (Appendix B).
    """
    v = np.asarray(v, dtype=float)
    shape = v.shape
    h = np.broadcast_to(np.asarray(h, dtype=float), shape)
    hp = np.broadcast_to(np.asarray(hp, dtype=float), shape)
    m = np.broadcast_to(np.asarray(m, dtype=float), shape)
    thrust = np.broadcast_to(np.asarray(thrust, dtype=float), shape)
    hp_pos = np.maximum(hp, 1e-12)
    lo = np.full(shape, 1e-6)
    hi = np.minimum(3.0 * thrust / m, (1.0 - 1e-9) * v / hp_pos)

    def residual(a):
        if hpp is None:
            normal = np.zeros(shape)
        else:
            gi = np.arcsin(np.clip(hp * a / v, -1.0, 1.0))
            normal = (hpp * a * a - hp * a * a / v) / np.maximum(np.cos(gi), 1e-6)  # V gamma_dot, Eq. (16)
        out = _balance(model, v, h, hp, m, thrust, a, normal)
        return out[0] - a, out

    # secant iterations from the thrust acceleration converge in a few passes where the balance
    # is smooth; Illinois bracketing is the fallback for points that do not
    a0 = np.clip(thrust / m, lo, hi)
    r0, _ = residual(a0)
    a1 = np.clip(a0 + r0, lo, hi)
    for _ in range(8):
        r1, _ = residual(a1)
        converged = np.abs(r1) <= 1e-9 * np.maximum(1.0, np.abs(a1))
        if np.all(converged):
            break
        denom = r1 - r0
        step = np.where(np.abs(denom) > 1e-300, r1 * (a1 - a0) / np.where(denom == 0, 1.0, denom), 0.0)
        a0, r0 = a1, r1
        a1 = np.clip(a1 - step, lo, hi)
    else:
        converged = np.zeros(shape, dtype=bool)
    if np.all(converged):
        r, (rhs, gi, ge, ve, q, lift, drag, theta, feasible) = residual(a1)
        a = a1
        feasible = feasible & (a > 1e-5)
        return FlightCondition(a, gi, ge, ve, q, lift, drag, theta, feasible)
    r_lo, _ = residual(lo)
    r_hi, _ = residual(hi)
    a = lo.copy()
    side = np.zeros(shape)
    for _ in range(iterations):
        denom = r_lo - r_hi
        a = np.where(np.abs(denom) > 0, (lo * (-r_hi) + hi * r_lo) / np.where(denom == 0, 1.0, denom), 0.5 * (lo + hi))
        a = np.clip(a, np.minimum(lo, hi), np.maximum(lo, hi))
        r_a, _ = residual(a)
        same_as_lo = (r_a > 0.0) == (r_lo > 0.0)
        # replace the end point with the same sign; halve the other's residual if it is kept twice
        lo = np.where(same_as_lo, a, lo)
        r_lo_new = np.where(same_as_lo, r_a, r_lo)
        hi = np.where(same_as_lo, hi, a)
        r_hi_new = np.where(same_as_lo, r_hi, r_a)
        r_hi_new = np.where(same_as_lo & (side > 0), 0.5 * r_hi_new, r_hi_new)
        r_lo_new = np.where(~same_as_lo & (side < 0), 0.5 * r_lo_new, r_lo_new)
        side = np.where(same_as_lo, 1.0, -1.0)
        r_lo, r_hi = r_lo_new, r_hi_new
        if np.all(np.abs(r_a) <= 1e-9 * np.maximum(1.0, np.abs(a))):
            break
    r, (rhs, gi, ge, ve, q, lift, drag, theta, feasible) = residual(a)
    feasible = feasible & (np.abs(r) <= 1e-6 * np.maximum(1.0, np.abs(a)) + 1e-3) & (a > 1e-5)
    return FlightCondition(a, gi, ge, ve, q, lift, drag, theta, feasible)


def q_boundary_altitude(model: OnboardModel, v_earth: np.ndarray, q_max: float) -> np.ndarray:
    """h on q = q_max for Earth-relative speed V_e, Eq. (20)."""
    return np.log(2.0 * q_max / (model.rho0 * np.asarray(v_earth) ** 2)) / model.beta


def q_boundary_flight(model: OnboardModel, v: np.ndarray, m: np.ndarray, gamma_c: float | np.ndarray,
                      q_max: float) -> tuple[np.ndarray, ...]:
    """Flight along q = q_max with gamma_i held at gamma_ic, Eqs. (20)-(25).

    Returns h, h', Vdot, gamma_e, theta_T, T. Eqs. (24) and (25) are solved together in
    closed form: T cos(theta_T - gamma) = X and T sin(theta_T - gamma) = Y.
    """
    v = np.asarray(v, dtype=float)
    gc = np.broadcast_to(np.asarray(gamma_c, dtype=float), v.shape)
    vh = v * np.cos(gc) - model.v_surface
    vv = v * np.sin(gc)
    ve = np.sqrt(vh * vh + vv * vv)
    h = q_boundary_altitude(model, ve, q_max)  # Eq. (20)
    rho = atmosphere.density_array(h, model.rho0, model.beta)
    hp = -rho / (model.beta * q_max) * (vh * np.cos(gc) + v * np.sin(gc) ** 2)  # Eq. (21)
    vdot = v * np.sin(gc) / np.where(np.abs(hp) > 1e-12, hp, 1e-12)  # Eq. (22)
    ge = np.arcsin(np.clip(v * np.sin(gc) / ve, -1.0, 1.0))  # Eq. (23)
    _, lift, drag = model.aero_forces(h, ve)
    dg = ge - gc
    x = m * vdot + drag * np.cos(dg) + lift * np.sin(dg) + m * model.gravity(h) * np.sin(gc)  # Eq. (24)
    y = drag * np.sin(dg) - lift * np.cos(dg) + m * model.normal_gravity(h, v) * np.cos(gc)  # Eq. (25)
    thrust = np.hypot(x, y)
    theta = gc + np.arctan2(y, x)
    return h, hp, vdot, ge, theta, thrust


def v_surface(omega: float, r_earth: float, latitude: float) -> float:
    """V_0 = Omega R_e cos(lambda) (section 'Optimal Ascent Profile')."""
    return omega * r_earth * math.cos(latitude)
