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


def _residual(model: OnboardModel, a, v, h, hp, m, thrust, hpp):
    """Eq. (13) right-hand side minus the trial Vdot, and the balance it came from."""
    if hpp is None:
        normal = 0.0
    else:
        gi = np.arcsin(np.clip(hp * a / v, -1.0, 1.0))
        normal = (hpp * a * a - hp * a * a / v) / np.maximum(np.cos(gi), 1e-6)  # V gamma_dot, Eq. (16)
    out = _balance(model, v, h, hp, m, thrust, a, normal)
    return out[0] - a, out


def _bracketed(model: OnboardModel, v, h, hp, m, thrust, hpp, lo, hi, iterations: int):
    """Illinois (modified regula falsi) on [lo, hi] where the secant iteration did not converge."""
    r_lo, _ = _residual(model, lo, v, h, hp, m, thrust, hpp)
    r_hi, _ = _residual(model, hi, v, h, hp, m, thrust, hpp)
    bracketed = (r_lo > 0.0) != (r_hi > 0.0)
    if not np.all(bracketed):  # no sign change: no root to refine (reported infeasible by the caller)
        a = np.where(np.abs(r_lo) <= np.abs(r_hi), lo, hi)
        idx = np.flatnonzero(bracketed)
        if idx.size:
            sub = (v[idx], h[idx], hp[idx], m[idx], thrust[idx], None if hpp is None else hpp[idx])
            a[idx] = _bracketed(model, *sub, lo[idx], hi[idx], iterations)
        return a
    a = lo.copy()
    kept = np.zeros(v.shape)  # +1: lo was replaced last time, -1: hi was
    for _ in range(iterations):
        denom = r_lo - r_hi
        safe = np.abs(denom) > 0
        a = np.where(safe, (lo * -r_hi + hi * r_lo) / np.where(safe, denom, 1.0), 0.5 * (lo + hi))
        a = np.clip(a, np.minimum(lo, hi), np.maximum(lo, hi))
        r_a, _ = _residual(model, a, v, h, hp, m, thrust, hpp)
        like_lo = (r_a > 0.0) == (r_lo > 0.0)
        r_hi = np.where(like_lo, np.where(kept > 0, 0.5 * r_hi, r_hi), r_a)
        r_lo = np.where(like_lo, r_a, np.where(kept < 0, 0.5 * r_lo, r_lo))
        lo = np.where(like_lo, a, lo)
        hi = np.where(like_lo, hi, a)
        kept = np.where(like_lo, 1.0, -1.0)
        if np.all(np.abs(r_a) <= 1e-9 * np.maximum(1.0, np.abs(a))):
            break
    return a


def quasi_steady(model: OnboardModel, v: np.ndarray, h: np.ndarray, hp: np.ndarray, m: np.ndarray,
                 thrust: np.ndarray | float, hpp: np.ndarray | None = None, iterations: int = 30) -> FlightCondition:
    """Solve Eqs. (13)-(15) for Vdot and theta_T at each point (vectorised).

    With ``hpp`` the normal acceleration V gamma_dot of Eq. (16) (Vddot neglected as in the
    paper) is included (the control law, Eq. 17); without it gamma_dot = 0 (Appendix B).
    Secant iterations from the thrust acceleration converge in a few passes where the balance
    is smooth; points where they do not are solved by bracketing.
    """
    v = np.asarray(v, dtype=float)
    shape = v.shape
    flat = [np.broadcast_to(np.asarray(x, dtype=float), shape).ravel() for x in (v, h, hp, m, thrust)]
    hpp_flat = None if hpp is None else np.broadcast_to(np.asarray(hpp, dtype=float), shape).ravel()
    v1, h1, hp1, m1, t1 = flat
    lo = np.full(v1.shape, 1e-6)
    hi = np.minimum(3.0 * t1 / m1, (1.0 - 1e-9) * v1 / np.maximum(hp1, 1e-12))
    a0 = np.clip(t1 / m1, lo, hi)
    r0, _ = _residual(model, a0, v1, h1, hp1, m1, t1, hpp_flat)
    a = np.clip(a0 + r0, lo, hi)
    converged = np.zeros(v1.shape, dtype=bool)
    for _ in range(8):
        r, _ = _residual(model, a, v1, h1, hp1, m1, t1, hpp_flat)
        converged = np.abs(r) <= 1e-9 * np.maximum(1.0, np.abs(a))
        if np.all(converged):
            break
        denom = r - r0
        safe = np.abs(denom) > 1e-300
        step = np.where(safe, r * (a - a0) / np.where(safe, denom, 1.0), 0.0)
        a0, r0 = a, r
        a = np.clip(a - step, lo, hi)
    rest = np.flatnonzero(~converged)
    if rest.size:
        sub = (v1[rest], h1[rest], hp1[rest], m1[rest], t1[rest], None if hpp_flat is None else hpp_flat[rest])
        a = a.copy()
        a[rest] = _bracketed(model, *sub, lo[rest], hi[rest], iterations)
    r, (rhs, gi, ge, ve, q, lift, drag, theta, feasible) = _residual(model, a, v1, h1, hp1, m1, t1, hpp_flat)
    feasible = feasible & (np.abs(r) <= 1e-6 * np.maximum(1.0, np.abs(a)) + 1e-3) & (a > 1e-5)
    out = [x.reshape(shape) for x in (a, gi, ge, ve, q, lift, drag, theta, feasible)]
    return FlightCondition(*out)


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
