"""The Vehicle's equations of motion written for CasADi (an independent second implementation).

The truth model (``fmus/vehicle/dynamics.py``) integrates Eq. (1) in inertial Cartesian axes with
the forces of Eqs. (3)-(6). For the paper's equatorial launch due east the motion stays in the
equatorial plane, so the same physics is written here in flight-path form, the projections of
Eq. (1) along and normal to the inertial velocity (the paper's Eqs. 13 and 14, with the rotation
of the local horizontal over the spherical Earth, V cos(gamma)/r, that Eq. 14 omits):

    dr/dt      = V sin(gamma)
    dV/dt      = [T cos(theta - gamma) - D cos(gamma_e - gamma) - L sin(gamma_e - gamma)] / m - g sin(gamma)
    V dgamma/dt = [T sin(theta - gamma) + L cos(gamma_e - gamma) - D sin(gamma_e - gamma)] / m - (g - V^2/r) cos(gamma)
    dm/dt      = -T / (Isp g0)

State x = (r, V_i, gamma_i, m), control u = (theta_T, throttle); g = mu/r^2 (inverse square), the
Earth-relative velocity is the inertial one minus Omega r eastwards (Appendix A), and the
atmosphere and aerodynamics are the Vehicle's: rho = rho0 exp(beta h) (Eq. 20's model), US-76
speed of sound, Appendix C lift by Mach regime (Newtonian build-up above Mach 5, docs/vehicle.md)
and D = q C1 (m0/C2)^(1/2). Drag and lift are written with the Earth-relative velocity vector
(not with gamma_e) so that they stay differentiable at rest on the pad.

The one deliberate difference: the lift coefficient's jumps at M = 1 and M = 5 are blended with a
tanh step of half-width ``mach_blend`` x M (IPOPT needs derivatives). Away from the switches
(|M - 1| > 0.3, |M - 5| > 1.5 for the default blend) the right-hand sides agree with the
Vehicle's to rounding (tests/cli/test_optimum.py); the replay through Vehicle.fmu measures the rest.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import casadi as ca

GAMMA_AIR = 1.4
R_AIR = 287.05287  # J/(kg K), US-76
R0_US76 = 6_356_766.0  # m, US-76 radius for geopotential altitude
# US-76 lower layers: (base geopotential altitude m, base temperature K, lapse K/m)
US76_LAYERS = ((0.0, 288.15, -0.0065), (11_000.0, 216.65, 0.0), (20_000.0, 216.65, 0.001),
               (32_000.0, 228.65, 0.0028), (47_000.0, 270.65, 0.0), (51_000.0, 270.65, -0.0028),
               (71_000.0, 214.65, -0.002))
US76_TOP = 84_852.0  # m geopotential; isothermal above (the Vehicle's documented simplification)
US76_T_TOP = 186.87  # K
SUBSONIC_CL_PER_DEG = 0.035  # Appendix C
SUPERSONIC_CL_PER_DEG = 0.02


@dataclass(frozen=True)
class AscentModel:
    """Vehicle, Earth and atmosphere parameters (SI), named as the Vehicle.fmu parameters."""

    thrust: float
    m0: float
    isp: float
    alpha: float
    wing_area: float
    body_diameter: float
    body_length: float
    nose_semivertex: float
    newtonian_cp_max: float
    drag_c1: float
    drag_c2: float
    rho0: float
    beta: float
    omega: float
    r_earth: float
    mu: float
    g0: float
    burnout_mass_ratio: float
    latitude0: float = 0.0
    mach_blend: float = 0.03  # half-width of the smoothed lift-regime switches, relative to M

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], prefix: str = "Vehicle.", **extra: float) -> "AscentModel":
        """From ``{"Vehicle.thrust": ..., ...}`` (the parameters a run uses); a missing name raises KeyError."""
        optional = {"latitude0", "mach_blend"}
        kwargs = {f.name: float(values[prefix + f.name]) for f in fields(cls)
                  if f.name not in extra and (f.name not in optional or prefix + f.name in values)}
        kwargs.update(extra)
        return cls(**kwargs)

    def validate(self) -> None:
        """Raise ValueError naming the first parameter this model cannot use."""
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"{f.name} = {v!r} is not finite")
        for name in ("thrust", "m0", "isp", "g0", "mu", "r_earth", "drag_c2", "wing_area", "mach_blend"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0")
        if self.beta >= 0.0:
            raise ValueError(f"beta = {self.beta!r} must be < 0")
        if abs(self.latitude0) > 1e-12:
            raise ValueError(f"latitude0 = {self.latitude0!r} rad: the optimum is formulated for the paper's "
                             "equatorial launch due east (planar motion) only")

    @property
    def mass_flow(self) -> float:
        """Full-thrust mass flow T/(Isp g0), kg/s."""
        return self.thrust / (self.isp * self.g0)

    @property
    def drag_area(self) -> float:
        """C1 (m0/C2)^(1/2) of Appendix C, m^2."""
        return self.drag_c1 * math.sqrt(self.m0 / self.drag_c2)

    def hypersonic_lift_coefficient(self) -> float:
        """Newtonian impact build-up (nose cone + aft cylinder + flat-plate wing) on S_W, M > 5."""
        a, d, k = self.alpha, self.nose_semivertex, self.newtonian_cp_max / 2.0
        sa, ca_ = math.sin(a), math.cos(a)
        windward = 1.0 if a >= 0.0 else -1.0
        sd2 = math.sin(d) ** 2
        base = math.pi * self.body_diameter**2 / 4.0
        # cone: normal and axial coefficients on its base; the zero-alpha axial part is drag (left out)
        cn = k * math.cos(d) ** 2 * math.sin(2.0 * a)
        ca_alpha = k * sa**2 * (1.0 - 3.0 * sd2)
        nose = (cn * ca_ - ca_alpha * sa) * base / self.wing_area
        body = windward * (2.0 / 3.0) * self.newtonian_cp_max * sa**2 * ca_ * self.body_length \
            * self.body_diameter / self.wing_area
        wing = windward * self.newtonian_cp_max * sa**2 * ca_
        return nose + body + wing


def _step(x: Any, centre: float, half_width: float) -> Any:
    """Smooth 0 -> 1 step at ``centre`` (tanh, 98% done at +-half_width)."""
    return 0.5 * (1.0 + ca.tanh(2.3 * (x - centre) / half_width))


def temperature(h: Any) -> Any:
    """US-76 kinetic temperature (K) at geometric altitude h (m), as the Vehicle's atmosphere."""
    z = ca.fmax(h, 0.0)
    hp = R0_US76 * z / (R0_US76 + z)  # geopotential altitude
    tops = [layer[0] for layer in US76_LAYERS[1:]] + [US76_TOP]
    t = US76_T_TOP
    for (base, t0, lapse), top in reversed(list(zip(US76_LAYERS, tops))):  # the lowest layer tested first
        t = ca.if_else(hp < top, t0 + lapse * (hp - base), t)
    return t


def speed_of_sound(h: Any) -> Any:
    return ca.sqrt(GAMMA_AIR * R_AIR * temperature(h))


def aerodynamics(model: AscentModel, x: Any) -> dict[str, Any]:
    """Earth-relative velocity, q, Mach, C_L, lift and drag at state x = (r, V, gamma, m)."""
    r, v, gamma = x[0], x[1], x[2]
    h = r - model.r_earth
    ve_h = v * ca.cos(gamma) - model.omega * r  # eastward, relative to the rotating atmosphere
    ve_z = v * ca.sin(gamma)
    ve2 = ve_h * ve_h + ve_z * ve_z
    ve = ca.sqrt(ve2 + 1e-12)
    rho = model.rho0 * ca.exp(model.beta * h)
    q = 0.5 * rho * ve2
    mach = ve / speed_of_sound(h)
    alpha_deg = math.degrees(model.alpha)
    cl_sub, cl_sup = SUBSONIC_CL_PER_DEG * alpha_deg, SUPERSONIC_CL_PER_DEG * alpha_deg
    cl_hyp = model.hypersonic_lift_coefficient()
    cl = cl_sub + (cl_sup - cl_sub) * _step(mach, 1.0, model.mach_blend) \
        + (cl_hyp - cl_sup) * _step(mach, 5.0, 5.0 * model.mach_blend)
    drag = q * model.drag_area
    lift = q * model.wing_area * cl
    return {"h": h, "ve_h": ve_h, "ve_z": ve_z, "ve": ve, "rho": rho, "q": q, "mach": mach, "cl": cl,
            "drag": drag, "lift": lift}


def rhs(model: AscentModel, x: Any, u: Any) -> Any:
    """dx/dt for x = (r, V_i, gamma_i, m), u = (theta_T, throttle): Eqs. (13)-(14) on a sphere."""
    r, v, gamma, m = x[0], x[1], x[2], x[3]
    theta, throttle = u[0], u[1]
    air = aerodynamics(model, x)
    thrust = model.thrust * throttle
    # specific forces in (local horizontal east, local up): thrust at theta above the horizontal,
    # drag along -V_e, lift normal to V_e on its upper side (Eqs. 3-6 with F_yb = 0)
    k_d = 0.5 * air["rho"] * air["ve"] * model.drag_area / m
    # lift on the upper side of V_e (as the Vehicle: the component of r_hat normal to V_e), so it
    # flips with the sign of the eastward V_e; smoothed over +-0.01 m/s
    upper = air["ve_h"] / ca.sqrt(air["ve_h"] ** 2 + 1e-4)
    k_l = 0.5 * air["rho"] * air["ve"] * model.wing_area * air["cl"] * upper / m
    a_h = thrust * ca.cos(theta) / m - k_d * air["ve_h"] - k_l * air["ve_z"]
    a_z = thrust * ca.sin(theta) / m - k_d * air["ve_z"] + k_l * air["ve_h"]
    cg, sg = ca.cos(gamma), ca.sin(gamma)
    g = model.mu / (r * r)
    along = a_h * cg + a_z * sg  # along the inertial velocity
    normal = -a_h * sg + a_z * cg  # normal to it, upwards
    v_dot = along - g * sg  # Eq. (13)
    gamma_dot = (normal - (g - v * v / r) * cg) / v  # Eq. (14) + rotation of the local horizontal
    return ca.vertcat(v * sg, v_dot, gamma_dot, -thrust / (model.isp * model.g0))


def functions(model: AscentModel) -> tuple[ca.Function, ca.Function]:
    """CasADi functions f(x, u) -> dx/dt and q(x) -> dynamic pressure (for numbers and symbols)."""
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    air = aerodynamics(model, x)
    return (ca.Function("f", [x, u], [rhs(model, x, u)], ["x", "u"], ["xdot"]),
            ca.Function("q", [x], [air["q"]], ["x"], ["q"]))


def diagnostics(model: AscentModel) -> ca.Function:
    """x -> (q, Mach, lift, drag, gamma_e) for reporting."""
    x = ca.SX.sym("x", 4)
    air = aerodynamics(model, x)
    gamma_e = ca.atan2(air["ve_z"], air["ve_h"])
    return ca.Function("diag", [x], [air["q"], air["mach"], air["lift"], air["drag"], gamma_e])
