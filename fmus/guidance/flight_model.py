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

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..vehicle import aero, atmosphere


@dataclass(frozen=True, kw_only=True)
class OnboardModel:
    """What the flight software knows about its vehicle and the world (SI).

    Built by keyword, usually from the vehicle's parameters: :meth:`from_vehicle`.
    """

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

    @classmethod
    def from_vehicle(cls, p: Any, *, centrifugal: bool = True) -> "OnboardModel":
        """The model of a vehicle with the parameters ``p`` (a :class:`fmus.vehicle.dynamics.VehicleParams`),
        launched from its latitude (as Guidance.fmu builds it)."""
        return cls(thrust=p.thrust, m0=p.m0, isp=p.isp, g0=p.g0, alpha=p.alpha, geometry=p.geometry(),
                   drag_area=aero.drag_area(p.m0, p.drag_c1, p.drag_c2), rho0=p.rho0, beta=p.beta, mu=p.mu,
                   r_earth=p.r_earth, v_surface=v_surface(p.omega, p.r_earth, p.latitude0), centrifugal=centrifugal)

    @property
    def cl_hypersonic(self) -> float:
        return self.lift_coefficients[2]

    @functools.cached_property
    def lift_coefficients(self) -> tuple[float, float, float]:
        """C_L below Mach 1, from 1 to 5, from 5 on (Appendix C): fixed for a model, computed once."""
        return (aero.lift_coefficient(0.0, self.alpha, self.geometry), aero.lift_coefficient(1.0, self.alpha, self.geometry),
                aero.hypersonic_lift_coefficient(self.alpha, self.geometry))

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
        cl = self.lift_coefficient(ve / atmosphere.speed_of_sound_array(h))
        return q, q * self.geometry.wing_area * cl, q * self.drag_area

    def lift_coefficient(self, mach: np.ndarray) -> np.ndarray:
        """C_L by Mach regime (Appendix C), vectorised."""
        sub, sup, hyper = self.lift_coefficients
        return np.where(mach < 1.0, sub, np.where(mach < 5.0, sup, hyper))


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

    def reshaped(self, shape: tuple[int, ...]) -> "FlightCondition":
        return FlightCondition(*(getattr(self, f).reshape(shape) for f in self.__dataclass_fields__))


@dataclass(frozen=True)
class _Air:
    """What the balance needs at fixed (V_i, h): it does not change while Vdot is solved for."""

    half_rho: np.ndarray  # rho / 2 (Eq. 20's exponential density)
    sound: np.ndarray  # speed of sound, for the Mach regime of C_L
    g: np.ndarray  # mu / r^2
    g_n: np.ndarray  # g in Eq. (14), with the centrifugal relief when the model has it
    r: np.ndarray  # R_e + h


def _air(model: OnboardModel, v: np.ndarray, h: np.ndarray) -> _Air:
    r = model.r_earth + h
    g = model.mu / r**2
    return _Air(0.5 * atmosphere.density_array(h, model.rho0, model.beta), atmosphere.speed_of_sound_array(h), g,
                g - v * v / r if model.centrifugal else g, r)


@dataclass
class _Balance:
    """Eqs. (13)-(15) at one trial Vdot; angles as sines and cosines (no inverse trigonometry in
    the iteration). ``rhs`` is the right-hand side of Eq. (13) solved for Vdot."""

    rhs: np.ndarray
    sin_gi: np.ndarray
    cos_gi: np.ndarray
    sin_ge: np.ndarray
    cos_ge: np.ndarray
    ve: np.ndarray
    q: np.ndarray
    lift: np.ndarray
    drag: np.ndarray
    sin_rel: np.ndarray  # sin(theta_T - gamma_i) of Eq. (14), before clipping to [-1, 1]
    clipped_gi: np.ndarray  # |h' Vdot / V| > 1: gamma_i pinned at +-90 deg
    d_rhs: np.ndarray | None = None  # d rhs / d Vdot (analytic), when asked for

    @property
    def feasible(self) -> np.ndarray:
        return np.abs(self.sin_rel) <= 1.0

    def angles(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """gamma_i, gamma_e, theta_T (rad)."""
        gi = np.arcsin(self.sin_gi)
        moving = self.ve > 0.0  # gamma_e = atan2(0, 0) = 0 at rest
        ge = np.arctan2(np.where(moving, self.sin_ge, 0.0), np.where(moving, self.cos_ge, 1.0))
        return gi, ge, np.arcsin(np.minimum(np.maximum(self.sin_rel, -1.0), 1.0)) + gi


def _balance_at(model: OnboardModel, air: _Air, v, hp, m, thrust, a, hpp, derivative: bool = False,
                seed: np.ndarray | None = None) -> _Balance:
    """Eq. (13)'s right-hand side for a trial Vdot ``a`` with theta_T from Eq. (14); gamma_i from
    Eq. (15), V_e and gamma_e from the launch-site speed; with ``hpp`` the normal acceleration
    V gamma_dot of Eq. (16). ``derivative``: also d rhs/d Vdot by the chain rule (Newton's step),
    or, given ``seed`` = d sin(gamma_i)/dx (no ``hpp``), d rhs/dx."""
    raw = hp * a / v
    s = np.minimum(np.maximum(raw, -1.0), 1.0)  # Eq. (15)
    c = np.sqrt(1.0 - s * s)
    vh = v * c - model.v_surface
    vv = v * s
    ve = np.sqrt(vh * vh + vv * vv)
    # gamma_e = atan2(vv, vh); at V_e = 0 (on the pad) q, L and D vanish, so its value does not matter
    ve_safe = np.maximum(ve, 1e-300)
    sge = vv / ve_safe
    cge = vh / ve_safe
    sdg = sge * c - cge * s  # sin, cos of gamma_e - gamma_i
    cdg = cge * c + sge * s
    q = air.half_rho * ve * ve
    cl_area = model.geometry.wing_area * model.lift_coefficient(ve / air.sound)
    lift = q * cl_area
    drag = q * model.drag_area
    weight_n = m * air.g_n * c
    if hpp is None:
        normal = 0.0
    else:
        c_floor = np.maximum(c, 1e-6)
        curvature = hpp - hp / v
        normal = a * a * curvature / c_floor  # V gamma_dot, Eq. (16)
    sr = (m * normal + weight_n + drag * sdg - lift * cdg) / thrust
    src = np.minimum(np.maximum(sr, -1.0), 1.0)
    cr = np.sqrt(1.0 - src * src)
    rhs = (thrust * cr - lift * sdg - drag * cdg) / m - air.g * s
    clipped = np.abs(raw) > 1.0
    out = _Balance(rhs, s, c, sge, cge, ve, q, lift, drag, sr, clipped)
    if derivative:
        ds = np.where(clipped, 0.0, hp / v if seed is None else seed)
        dc = -s / np.where(c > 0.0, c, 1.0) * ds
        dvh, dvv = v * dc, v * ds
        dve = (vh * dvh + vv * dvv) / ve_safe
        dsge = (dvv - sge * dve) / ve_safe
        dcge = (dvh - cge * dve) / ve_safe
        dsdg = dsge * c + sge * dc - dcge * s - cge * ds
        dcdg = dcge * c + cge * dc + dsge * s + sge * ds
        dq = 2.0 * air.half_rho * ve * dve
        dlift, ddrag = dq * cl_area, dq * model.drag_area
        dsr = m * air.g_n * dc + ddrag * sdg + drag * dsdg - dlift * cdg - lift * dcdg
        if hpp is not None:
            dc_floor = np.where(c > 1e-6, dc, 0.0)
            dsr = dsr + m * (2.0 * a * curvature / c_floor - a * a * curvature * dc_floor / (c_floor * c_floor))
        dsr = dsr / thrust
        dcr = np.where(np.abs(sr) < 1.0, -src / np.where(cr > 0.0, cr, 1.0) * dsr, 0.0)
        out.d_rhs = (thrust * dcr - dlift * sdg - lift * dsdg - ddrag * cdg - drag * dcdg) / m - air.g * ds
    return out


def balance_partials(model: OnboardModel, v, h, hp, m, thrust, vdot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """dF/dVdot, dF/dh, dF/dh' of the quasi-steady balance Vdot = F(Vdot, h, h') (B6-B7, gamma_dot
    = 0), analytic: the chain rule through Eq. (15) for Vdot and h'; through the density, gravity
    and normal gravity for h (C_L is constant within a Mach regime)."""
    air = _air(model, v, h)
    # without V gamma_dot the chain rule is linear in d sin(gamma_i)/dx, which is h'/V for Vdot and
    # Vdot/V for h' (Eq. 15): one pass with 1/V gives both
    b = _balance_at(model, air, v, hp, m, thrust, vdot, None, derivative=True, seed=1.0 / v)
    f_a, f_hp = hp * b.d_rhs, vdot * b.d_rhs
    s, c = b.sin_gi, b.cos_gi
    sdg = b.sin_ge * c - b.cos_ge * s
    cdg = b.cos_ge * c + b.sin_ge * s
    dg = -2.0 * air.g / air.r  # d(mu/r^2)/dh
    dg_n = dg + v * v / (air.r * air.r) if model.centrifugal else dg
    src = np.clip(b.sin_rel, -1.0, 1.0)
    cr = np.sqrt(1.0 - src * src)
    dsr = (m * c * dg_n + model.beta * (b.drag * sdg - b.lift * cdg)) / thrust  # q, L, D scale with exp(beta h)
    dcr = np.where(np.abs(b.sin_rel) < 1.0, -src / np.where(cr > 0.0, cr, 1.0) * dsr, 0.0)
    f_h = (thrust * dcr - model.beta * (b.lift * sdg + b.drag * cdg)) / m - dg * s
    return f_a, f_h, f_hp


def _balance(model: OnboardModel, v, h, hp, m, thrust, vdot, normal_accel):
    """Right-hand side of Eq. (13) for a trial Vdot, given the normal acceleration V gamma_dot
    (the tests' view of :func:`_balance_at`): rhs, gamma_i, gamma_e, V_e, q, L, D, theta_T, feasible."""
    v, h, hp, m, vdot = (np.asarray(x, dtype=float) for x in (v, h, hp, m, vdot))
    air = _air(model, v, h)
    b = _balance_at(model, air, v, hp, m, thrust, vdot, None)
    if np.any(np.asarray(normal_accel) != 0.0):  # fold m * normal into Eq. (14) directly
        sr = b.sin_rel + m * normal_accel / thrust
        cdg, sdg = b.cos_ge * b.cos_gi + b.sin_ge * b.sin_gi, b.sin_ge * b.cos_gi - b.cos_ge * b.sin_gi
        b.sin_rel = sr
        b.rhs = (thrust * np.sqrt(1.0 - np.clip(sr, -1.0, 1.0) ** 2) - b.lift * sdg - b.drag * cdg) / m - air.g * b.sin_gi
    gi, ge, theta = b.angles()
    return b.rhs, gi, ge, b.ve, b.q, b.lift, b.drag, theta, b.feasible


def _bracketed(newton: "_Newton", lo: np.ndarray, hi: np.ndarray, iterations: int) -> np.ndarray:
    """Illinois (modified regula falsi) on [lo, hi] where the Newton iteration did not converge."""
    r_lo, _ = newton.residual(lo, slope=False)
    r_hi, _ = newton.residual(hi, slope=False)
    bracketed = (r_lo > 0.0) != (r_hi > 0.0)
    if not np.all(bracketed):  # no sign change: no root to refine (reported infeasible by the caller)
        a = np.where(np.abs(r_lo) <= np.abs(r_hi), lo, hi)
        idx = np.flatnonzero(bracketed)
        if idx.size:
            a[idx] = _bracketed(newton.subset(idx), lo[idx], hi[idx], iterations)
        return a
    a = lo.copy()
    kept = np.zeros(lo.shape)  # +1: lo was replaced last time, -1: hi was
    for _ in range(iterations):
        denom = r_lo - r_hi
        safe = np.abs(denom) > 0
        a = np.where(safe, (lo * -r_hi + hi * r_lo) / np.where(safe, denom, 1.0), 0.5 * (lo + hi))
        a = np.minimum(np.maximum(a, np.minimum(lo, hi)), np.maximum(lo, hi))
        r_a, _ = newton.residual(a, slope=False)
        like_lo = (r_a > 0.0) == (r_lo > 0.0)
        r_hi = np.where(like_lo, np.where(kept > 0, 0.5 * r_hi, r_hi), r_a)
        r_lo = np.where(like_lo, r_a, np.where(kept < 0, 0.5 * r_lo, r_lo))
        lo = np.where(like_lo, a, lo)
        hi = np.where(like_lo, hi, a)
        kept = np.where(like_lo, 1.0, -1.0)
        if np.all(np.abs(r_a) <= 1e-9 * np.maximum(1.0, np.abs(a))):
            break
    return a


class _Newton:
    """Eqs. (13)-(15) written for the Newton iteration on Vdot at fixed (V_i, h, h', m, T): what does not
    depend on Vdot is computed once per solve. With sin(gamma_i) = s, cos(gamma_i) = c and
    u = V_i - V_0 c, the relative angle gamma_e - gamma_i has sin = V_0 s / V_e and cos = u / V_e, so
    L sin + D cos and D sin - L cos of it are rho/2 V_e times (S_W C_L V_0 s + C_D A u) and
    (C_D A V_0 s - S_W C_L u), and V_e^2 = (V_i - V_0)^2 + 2 V_i V_0 s^2 / (1 + c) (no cancellation on
    the pad). The same equations as :func:`_balance_at` (tests), in about half the array operations."""

    def __init__(self, model: OnboardModel, air: _Air, v, hp, m, thrust, hpp) -> None:
        geo = model.geometry
        self.v, self.v0 = v, model.v_surface
        self.k = hp / v  # d sin(gamma_i) / d Vdot, Eq. (15)
        self.d0sq = (v - model.v_surface) ** 2
        self.b = 2.0 * model.v_surface * v
        self.neg_half_b = -0.5 * self.b
        self.half_rho, self.sound, self.sound5 = air.half_rho, air.sound, 5.0 * air.sound
        self.cl_area = tuple(geo.wing_area * cl for cl in model.lift_coefficients)
        self.cda, self.cda_v0 = model.drag_area, model.drag_area * model.v_surface
        self.mgn, self.g = m * air.g_n, air.g
        self.cda_v0_k, self.g_k = self.cda_v0 * self.k, self.g * self.k  # the slope's terms where nothing is clipped
        self.m, self.inv_m, self.thrust, self.inv_t = m, 1.0 / m, thrust, 1.0 / thrust
        self.m_curv = None if hpp is None else m * (hpp - hp / v)  # m V gamma_dot = m_curv Vdot^2 / c, Eq. (16)

    def subset(self, idx: np.ndarray) -> "_Newton":
        out = object.__new__(_Newton)
        for name, value in self.__dict__.items():
            out.__dict__[name] = value[idx] if isinstance(value, np.ndarray) and value.ndim else value
        return out

    def residual(self, a: np.ndarray, slope: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """r = F(Vdot) - Vdot and, with ``slope``, dr/dVdot (the chain rule through Eqs. 13-16)."""
        raw = self.k * a
        inside = float(np.abs(raw).max(initial=0.0)) < 1.0  # |sin gamma_i| < 1 everywhere: no clipping (the usual case)
        s = raw if inside else np.minimum(np.maximum(raw, -1.0), 1.0)  # Eq. (15)
        s2 = s * s
        c = np.sqrt(1.0 - s2)
        ve = np.sqrt(self.d0sq + self.b * s2 / (1.0 + c))
        u = self.v - self.v0 * c
        low, mid, high = self.cl_area
        cla = np.where(ve < self.sound, low, np.where(ve < self.sound5, mid, high))  # C_L by Mach regime
        hv = self.half_rho * ve
        x = self.cda_v0 * s - cla * u
        cla_v0 = cla * self.v0
        y = cla_v0 * s + self.cda * u
        sr = self.mgn * c + hv * x  # T sin(theta_T - gamma_i), Eq. (14)
        if self.m_curv is not None:
            c_floor = np.maximum(c, 1e-6)
            sr = sr + self.m_curv * a * a / c_floor
        sr = sr * self.inv_t
        src = np.minimum(np.maximum(sr, -1.0), 1.0)
        cr = np.sqrt(1.0 - src * src)
        r = (self.thrust * cr - hv * y) * self.inv_m - self.g * s - a  # Eq. (13)
        if not slope:
            return r, None
        # (the branches on inside / unclipped give the same values as the general expressions, fewer passes)
        if inside:  # c > 0
            ds = self.k
            dc = -s / c * ds
            cda_v0_ds, g_ds = self.cda_v0_k, self.g_k
        else:
            ds = np.where(np.abs(raw) > 1.0, 0.0, self.k)
            dc = -s / np.maximum(c, 1e-300) * ds
            cda_v0_ds, g_ds = self.cda_v0 * ds, self.g * ds
        dve = self.neg_half_b * dc / np.maximum(ve, 1e-300)
        du = -self.v0 * dc
        dhv = self.half_rho * dve
        dsr = self.mgn * dc + dhv * x + hv * (cda_v0_ds - cla * du)
        if self.m_curv is not None:
            dc_floor = np.where(c > 1e-6, dc, 0.0)
            dsr = dsr + self.m_curv * a * (2.0 - a * dc_floor / c_floor) / c_floor
        if float(np.abs(sr).max(initial=0.0)) < 1.0:  # src = sr, cr > 0
            dcr = -src / cr * (dsr * self.inv_t)
        else:
            dcr = np.where(np.abs(sr) < 1.0, -src / np.where(cr > 0.0, cr, 1.0), 0.0) * (dsr * self.inv_t)
        dr = (self.thrust * dcr - dhv * y - hv * (cla_v0 * ds + self.cda * du)) * self.inv_m - g_ds - 1.0
        return r, dr


#: a Newton step of Vdot at most this fraction of max(1, Vdot) is taken as the solution (quadratic
#: convergence puts it ~1e-12 of Vdot from the root, inside the 1e-9 residual tolerance) instead of
#: checking it with one more residual
NEWTON_FINAL_STEP = 1e-6


def solve_flat(model: OnboardModel, air: _Air, v: np.ndarray, hp: np.ndarray, m: np.ndarray, thrust: np.ndarray,
               hpp: np.ndarray | None = None, guess: np.ndarray | None = None, iterations: int = 30) -> np.ndarray:
    """Vdot of Eqs. (13)-(15) at each point: 1-D arrays of one size, ``air`` for the same points.

    With ``hpp`` the normal acceleration V gamma_dot of Eq. (16) (Vddot neglected as in the
    paper) is included (the control law, Eq. 17); without it gamma_dot = 0 (Appendix B).
    Newton steps on r(Vdot) = F(Vdot) - Vdot with the analytic dF/dVdot, from ``guess`` (a
    nearby solution, e.g. at another mass) or from the thrust acceleration, converge in a few
    passes where the balance is smooth; points where they do not are solved by bracketing.
    All points are solved together, every iteration one array pass.
    """
    lo = np.full(v.shape, 1e-6)
    hi = np.minimum(3.0 * thrust / m, (1.0 - 1e-9) * v / np.maximum(hp, 1e-12))
    a = np.minimum(np.maximum(thrust / m if guess is None else guess, lo), hi)
    live = np.arange(v.size)  # points still iterating; the arrays shrink once most have converged
    pinned = []  # points whose residual keeps its sign at a bound: no root inside, for the bracketing
    # safeguarded Newton: [below, above] holds the root as far as the residuals seen so far
    # tell (r > 0 below it, r < 0 above); a step leaving it is replaced by the midpoint
    everywhere = newton = _Newton(model, air, v, hp, m, thrust, hpp)
    lo_l, hi_l, below, above = lo, hi, lo.copy(), hi.copy()
    a_l = a
    near_bound = True  # a point may sit on lo or hi: not after a pass of Newton steps all strictly inside them
    for _ in range(12):
        r, dr = newton.residual(a_l)
        scale = np.maximum(1.0, a_l)  # a >= lo > 0
        going = np.abs(r) > 1e-9 * scale
        rising = r > 0.0
        if near_bound:
            at_bound = going & np.where(rising, a_l >= hi_l, a_l <= lo_l)
            if at_bound.any():
                pinned.append(live[at_bound])
                going &= ~at_bound
        n_going = np.count_nonzero(going)
        if n_going == 0:
            a[live] = a_l
            live = live[:0]
            break
        below = np.where(rising, a_l, below)
        above = np.where(rising, above, a_l)
        steep = dr < -1e-12  # r falls through its root; otherwise Newton points the wrong way
        delta = r / np.where(steep, dr, -1.0)
        step = a_l - delta
        inside = steep & (step > below) & (step < above)
        near_bound = not inside.all()
        if near_bound:
            # outside: bisect; but first try the bound itself while no residual of the other sign was seen
            fallback = np.where(rising & (above >= hi_l), hi_l,
                                np.where(~rising & (below <= lo_l), lo_l, 0.5 * (below + above)))
            step = np.where(inside, step, fallback)
        step = np.where(going, step, a_l)
        # a Newton step this small lands within (step / a)^2 of the root: final, without another residual
        final = inside & (np.abs(delta) <= NEWTON_FINAL_STEP * scale)
        going &= ~final
        n_going = np.count_nonzero(going)
        if n_going < going.size:  # drop the points that are done: every pass works on the live ones only
            a[live] = step
            if n_going == 0:
                live = live[:0]
                break
            keep = np.flatnonzero(going)
            live = live[keep]
            newton = newton.subset(keep)
            lo_l, hi_l, below, above, step = lo_l[keep], hi_l[keep], below[keep], above[keep], step[keep]
        a_l = step
    else:  # the last step's result has not been checked yet
        a[live] = a_l
        r, _ = newton.residual(a_l, slope=False)
        live = live[np.abs(r) > 1e-9 * np.maximum(1.0, a_l)]
    live = np.concatenate([live, *pinned]) if pinned else live
    if live.size:  # not converged: bracketing
        a[live] = _bracketed(everywhere.subset(live), lo[live], hi[live], iterations)
    return a


def solve_vdot(model: OnboardModel, v: np.ndarray, h: np.ndarray, hp: np.ndarray, m: np.ndarray,
               thrust: np.ndarray | float, hpp: np.ndarray | None = None, iterations: int = 30,
               guess: np.ndarray | None = None) -> np.ndarray:
    """Vdot of Eqs. (13)-(15) at each point (arrays broadcast together): :func:`solve_flat`."""
    v = np.asarray(v, dtype=float)
    shape = v.shape
    v1, h1, hp1, m1, t1 = (np.broadcast_to(np.asarray(x, dtype=float), shape).ravel() for x in (v, h, hp, m, thrust))
    flat = None if hpp is None else np.broadcast_to(np.asarray(hpp, dtype=float), shape).ravel()
    start = None if guess is None else np.broadcast_to(np.asarray(guess, dtype=float), shape).ravel()
    return solve_flat(model, _air(model, v1, h1), v1, hp1, m1, t1, flat, start, iterations).reshape(shape)


def flight_condition(model: OnboardModel, v, h, hp, m, thrust, vdot, hpp=None, air: _Air | None = None) -> FlightCondition:
    """The flight quantities of Eqs. (13)-(16) at the solved ``vdot`` (1-D arrays of one size; ``air``
    for the same points when the caller has it)."""
    b = _balance_at(model, _air(model, v, h) if air is None else air, v, hp, m, thrust, vdot, hpp)
    r = b.rhs - vdot
    gi, ge, theta = b.angles()
    feasible = b.feasible & (np.abs(r) <= 1e-6 * np.maximum(1.0, np.abs(vdot)) + 1e-3) & (vdot > 1e-5)
    return FlightCondition(vdot, gi, ge, b.ve, b.q, b.lift, b.drag, theta, feasible)


def dynamic_pressure_and_gamma(model: OnboardModel, air: _Air, v, hp, vdot) -> tuple[np.ndarray, np.ndarray]:
    """q and gamma_i of :func:`flight_condition` at the solved ``vdot`` (the same expressions), without the rest."""
    s = np.minimum(np.maximum(hp * vdot / v, -1.0), 1.0)  # Eq. (15)
    c = np.sqrt(1.0 - s * s)
    vh = v * c - model.v_surface
    vv = v * s
    ve = np.sqrt(vh * vh + vv * vv)
    return air.half_rho * ve * ve, np.arcsin(s)


def quasi_steady(model: OnboardModel, v: np.ndarray, h: np.ndarray, hp: np.ndarray, m: np.ndarray,
                 thrust: np.ndarray | float, hpp: np.ndarray | None = None, iterations: int = 30,
                 guess: np.ndarray | None = None) -> FlightCondition:
    """Solve Eqs. (13)-(15) for Vdot and theta_T at each point (vectorised): :func:`solve_flat`, then
    the flight quantities there (:func:`flight_condition`)."""
    v = np.asarray(v, dtype=float)
    shape = v.shape
    v1, h1, hp1, m1, t1 = (np.broadcast_to(np.asarray(x, dtype=float), shape).ravel() for x in (v, h, hp, m, thrust))
    flat = None if hpp is None else np.broadcast_to(np.asarray(hpp, dtype=float), shape).ravel()
    start = None if guess is None else np.broadcast_to(np.asarray(guess, dtype=float), shape).ravel()
    air = _air(model, v1, h1)
    a = solve_flat(model, air, v1, hp1, m1, t1, flat, start, iterations)
    return flight_condition(model, v1, h1, hp1, m1, t1, a, flat, air).reshaped(shape)


def q_boundary_altitude(model: OnboardModel, v_earth: np.ndarray, q_max: float) -> np.ndarray:
    """h on q = q_max for Earth-relative speed V_e, Eq. (20)."""
    return np.log(2.0 * q_max / (model.rho0 * np.asarray(v_earth) ** 2)) / model.beta


def q_boundary_flight(model: OnboardModel, v: np.ndarray, m: np.ndarray, gamma_c: float | np.ndarray,
                      q_max: float) -> tuple[np.ndarray, ...]:
    """Flight along q = q_max with gamma_i held at gamma_ic, Eqs. (20)-(25).

    Returns h, h', Vdot, gamma_e, theta_T, T. Eqs. (24) and (25) are solved together in
    closed form: T cos(theta_T - gamma) = X and T sin(theta_T - gamma) = Y. Only theta_T and T
    depend on the mass: ``m`` may have more dimensions than ``v`` (e.g. trial masses by row),
    broadcast against the rest, which is computed once per velocity.
    """
    v = np.asarray(v, dtype=float)
    gc = np.broadcast_to(np.asarray(gamma_c, dtype=float), v.shape)
    cos_gc, sin_gc = np.cos(gc), np.sin(gc)
    vh = v * cos_gc - model.v_surface
    vv = v * sin_gc
    ve = np.sqrt(vh * vh + vv * vv)
    h = q_boundary_altitude(model, ve, q_max)  # Eq. (20)
    rho = atmosphere.density_array(h, model.rho0, model.beta)
    hp = -rho / (model.beta * q_max) * (vh * cos_gc + v * sin_gc ** 2)  # Eq. (21)
    vdot = v * sin_gc / np.where(np.abs(hp) > 1e-12, hp, 1e-12)  # Eq. (22)
    ge = np.arcsin(np.clip(v * sin_gc / ve, -1.0, 1.0))  # Eq. (23)
    _, lift, drag = model.aero_forces(h, ve)
    dg = ge - gc
    cos_dg, sin_dg = np.cos(dg), np.sin(dg)
    x = m * vdot + drag * cos_dg + lift * sin_dg + m * model.gravity(h) * sin_gc  # Eq. (24)
    y = drag * sin_dg - lift * cos_dg + m * model.normal_gravity(h, v) * cos_gc  # Eq. (25)
    thrust = np.hypot(x, y)
    theta = gc + np.arctan2(y, x)
    return h, hp, vdot, ge, theta, thrust


def v_surface(omega: float, r_earth: float, latitude: float) -> float:
    """V_0 = Omega R_e cos(lambda) (section 'Optimal Ascent Profile')."""
    return omega * r_earth * math.cos(latitude)
