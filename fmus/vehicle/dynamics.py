"""3-DOF point-mass ascent dynamics in the inertial frame, Eqs. (1)-(6) of the paper.

The plain-Python truth model behind Vehicle.fmu: :class:`VehicleParams` (what an SSP parameter
set can change), :class:`Vehicle` (state, fixed-step RK4 propagation over a communication
step with zero-order-hold controls) and :class:`Observation` (every quantity a guidance
computer or a user reads).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Callable, Optional, Sequence

from . import actuator, aero, atmosphere, earth
from .constants import BETA, DEG, FT, G0, LBF, MU_EARTH, OMEGA_EARTH, R_EARTH, RHO0, SLUG, DRAG_C1, DRAG_C2


_A_MIN, _A_MAX = atmosphere.SPEED_OF_SOUND_RANGE
# Earth-relative speeds (m/s) whose Mach regime holds at every altitude, with a 0.5 % margin
# (far more than the rounding of V_e / a)
_SURELY_SUBSONIC = 0.995 * _A_MIN
_SURELY_SUPERSONIC_LOW, _SURELY_SUPERSONIC_HIGH = 1.005 * _A_MAX, 0.995 * 5.0 * _A_MIN
_SURELY_HYPERSONIC = 1.005 * 5.0 * _A_MAX


@dataclass(frozen=True)
class VehicleParams:
    """Vehicle, Earth and launch parameters (SI). Defaults: docs/vehicle.md."""

    thrust: float = 1_000_000.0 * LBF  # N, paper: 1,000,000 lb held constant
    m0: float = 22_000.0 * SLUG  # kg, initial mass (project assumption, fitted: docs/calibration.md)
    isp: float = 405.0  # s, specific impulse (project assumption, calibrated: docs/vehicle.md)
    burnout_mass_ratio: float = 0.02  # engine stops when m <= this * m0 (propellant exhausted); mass floor
    alpha: float = 2.0 * DEG  # rad, angle of attack held constant (paper: 2 deg baseline)
    wing_area: float = 2_000.0 * FT**2  # m^2, S_W (project assumption, fitted: docs/calibration.md)
    body_diameter: float = 20.0 * FT  # m
    body_length: float = 120.0 * FT  # m, cylindrical aft body
    nose_semivertex: float = 15.0 * DEG  # rad
    newtonian_cp_max: float = 2.0
    drag_c1: float = DRAG_C1  # m^2, Appendix C
    drag_c2: float = DRAG_C2  # kg, Appendix C
    rho0: float = RHO0  # kg/m^3
    beta: float = BETA  # 1/m
    omega: float = OMEGA_EARTH  # rad/s
    r_earth: float = R_EARTH  # m
    mu: float = MU_EARTH  # m^3/s^2
    g0: float = G0  # m/s^2, for mass flow T/(Isp g0)
    latitude0: float = 0.0  # rad, launch site (paper: L = lambda = 0)
    longitude0: float = 0.0  # rad
    max_substep: float = 0.025  # s, RK4 sub-step inside a communication step
    initial_altitude: float = 0.0  # m; > 0 starts in flight instead of on the pad
    initial_speed: float = 0.0  # m/s, inertial, heading east (used with initial_altitude > 0)
    initial_flight_path_angle: float = 0.0  # rad, inertial, above the local horizontal
    tvc_rate_limit: float = 10.0 * DEG  # rad/s, thrust-vector actuator slew limit (docs/vehicle.md)
    tvc_time_constant: float = 0.1  # s, its first-order lag (0 = rate limit only)
    tvc_ideal: bool = False  # True: theta_T is achieved instantly (no actuator)
    # truth-model dispersions (docs/montecarlo.md); the defaults fly the nominal model exactly
    lift_scale: float = 1.0  # multiplies C_L
    drag_scale: float = 1.0  # multiplies the drag area C1 (m0/C2)^(1/2)
    density_scale: float = 1.0  # true / model density, see atmosphere.density_factor
    density_wave1: float = 0.0
    density_wave2: float = 0.0
    density_wave_top: float = 200_000.0 * FT  # m, the perturbation shapes vanish above
    wind_speed: float = 0.0  # m/s, peak of the eastward (tail) wind, atmosphere.wind_speed_at
    wind_altitude: float = 40_000.0 * FT  # m, altitude of the wind peak (jet stream)
    wind_width: float = 15_000.0 * FT  # m, half-width of the wind jet

    def validate(self) -> None:
        """Raise ValueError naming the first non-physical parameter and its value."""
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"{f.name} = {value!r} is not finite")
        positive = ("thrust", "m0", "isp", "drag_c2", "r_earth", "mu", "g0", "max_substep", "tvc_rate_limit")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0")
        for name in ("drag_c1", "rho0", "body_diameter", "body_length", "wing_area", "tvc_time_constant"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be >= 0")
        if self.beta >= 0.0:
            raise ValueError(f"beta = {self.beta!r} must be < 0 (density falls with altitude)")
        if not 0.0 < self.burnout_mass_ratio < 1.0:  # the burnout mass is the floor of the mass: > 0
            raise ValueError(f"burnout_mass_ratio = {self.burnout_mass_ratio!r} must be in (0, 1)")
        if self.initial_altitude < 0.0 or self.initial_speed < 0.0:
            raise ValueError(f"initial_altitude = {self.initial_altitude!r}, initial_speed = {self.initial_speed!r}: "
                             "must be >= 0")
        if self.initial_altitude > 0.0 and self.initial_speed <= 0.0:
            raise ValueError(f"initial_speed = {self.initial_speed!r} must be > 0 when starting in flight "
                             f"(initial_altitude = {self.initial_altitude!r})")
        for name in ("density_scale", "density_wave_top", "wind_width"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0")
        for name in ("lift_scale", "drag_scale"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be >= 0")
        if abs(self.density_wave1) + abs(self.density_wave2) >= 1.0:
            raise ValueError(f"density_wave1 = {self.density_wave1!r}, density_wave2 = {self.density_wave2!r}: "
                             "|wave1| + |wave2| must be < 1 (density stays positive)")
        if abs(self.latitude0) >= math.radians(89.0):
            raise ValueError(f"latitude0 = {self.latitude0!r} rad: launch due east is undefined near a pole")
        self.geometry().validate()

    def geometry(self) -> aero.AeroGeometry:
        return aero.AeroGeometry(self.wing_area, self.body_diameter, self.body_length,
                                 self.nose_semivertex, self.newtonian_cp_max)


#: physical range [min, max] (SI, None: unbounded) of each parameter, declared in the FMU's
#: modelDescription and enforced when a value is set; :meth:`VehicleParams.validate` adds the strict
#: bounds (> 0) and the relations between parameters
PARAMETER_RANGES: dict[str, tuple[float | None, float | None]] = {
    "thrust": (0.0, None), "m0": (0.0, None), "isp": (0.0, None), "burnout_mass_ratio": (0.0, 1.0),
    "alpha": (-math.pi / 2, math.pi / 2), "wing_area": (0.0, None), "body_diameter": (0.0, None),
    "body_length": (0.0, None), "nose_semivertex": (0.0, math.pi / 2), "newtonian_cp_max": (0.0, 2.0),
    "drag_c1": (0.0, None), "drag_c2": (0.0, None), "rho0": (0.0, None), "beta": (None, 0.0),
    "r_earth": (0.0, None), "mu": (0.0, None), "g0": (0.0, None), "latitude0": (-math.pi / 2, math.pi / 2),
    "longitude0": (-2 * math.pi, 2 * math.pi), "max_substep": (0.0, None), "initial_altitude": (0.0, None),
    "initial_speed": (0.0, None), "initial_flight_path_angle": (-math.pi / 2, math.pi / 2),
    "tvc_rate_limit": (0.0, None), "tvc_time_constant": (0.0, None), "lift_scale": (0.0, None),
    "drag_scale": (0.0, None), "density_scale": (0.0, None), "density_wave1": (-1.0, 1.0),
    "density_wave2": (-1.0, 1.0), "density_wave_top": (0.0, None), "wind_altitude": (0.0, None),
    "wind_width": (0.0, None),
}


@dataclass
class Observation:
    """Derived quantities at one instant (SI; angles in rad)."""

    t: float = 0.0
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # inertial, m
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)  # inertial, m/s
    altitude: float = 0.0
    latitude: float = 0.0
    longitude: float = 0.0
    v_inertial: float = 0.0
    v_earth: float = 0.0
    gamma_inertial: float = 0.0
    gamma_earth: float = 0.0
    heading: float = 0.0  # of the Earth-relative velocity, from north towards east
    h_dot: float = 0.0
    v_inertial_dot: float = 0.0  # dV_i/dt, acceleration along the inertial path
    dynamic_pressure: float = 0.0
    mach: float = 0.0
    mass: float = 0.0
    thrust: float = 0.0
    lift: float = 0.0
    drag: float = 0.0
    force_body_x: float = 0.0  # F_xb of Eq. (3), gravity included
    force_body_z: float = 0.0  # F_zb of Eq. (5)
    sensed_accel_x: float = 0.0  # non-gravitational acceleration along x_b
    sensed_accel_z: float = 0.0  # along z_b
    sensed_accel: float = 0.0  # magnitude, m/s^2
    apogee_altitude: float = 0.0
    perigee_altitude: float = 0.0
    eccentricity: float = 0.0
    specific_energy: float = 0.0
    angular_momentum: float = 0.0

    @classmethod
    def from_values(cls, values: Sequence[float]) -> "Observation":
        """The Observation of a flat :data:`OBSERVATION_VALUES` sequence (position and velocity unpacked)."""
        return cls(values[0], (values[1], values[2], values[3]), (values[4], values[5], values[6]), *values[7:])

    def values(self) -> tuple[float, ...]:
        """The flat sequence :meth:`from_values` reads."""
        return (self.t, *self.position, *self.velocity, *(getattr(self, name) for name in OBSERVATION_VALUES[7:]))


#: the fields of an :class:`Observation` as :meth:`Vehicle.observe_values` gives them: ``position`` and
#: ``velocity`` unpacked into their inertial components
OBSERVATION_VALUES: tuple[str, ...] = (
    "t", "x_i", "y_i", "z_i", "vx_i", "vy_i", "vz_i",
    *(f.name for f in fields(Observation) if f.name not in ("t", "position", "velocity")))


@dataclass
class _Forces:
    accel: tuple[float, float, float]
    mdot: float
    thrust: float
    lift: float
    drag: float
    q: float
    mach: float
    force_body: tuple[float, float]
    sensed: tuple[float, float]


class Vehicle:
    """The boost vehicle: state, controls and fixed-step propagation."""

    def __init__(self, params: VehicleParams | None = None) -> None:
        self.params = params or VehicleParams()
        self.params.validate()
        self.reset()

    def reset(self) -> None:
        """At rest on the surface at the launch site (Appendix A, t = 0), full mass; or, with
        ``initial_altitude`` > 0, in flight there with the given inertial speed and angle."""
        p = self.params
        in_flight = p.initial_altitude > 0.0
        r = earth.position_on_surface(p.latitude0, p.longitude0, p.r_earth + p.initial_altitude)
        if in_flight:  # for studies that start above the pad (e.g. an orbit, to check the integrator)
            east = earth.earth_to_navigation_matrix(p.latitude0, p.longitude0)[1]
            up = earth.unit(r)
            cg, sg = math.cos(p.initial_flight_path_angle), math.sin(p.initial_flight_path_angle)
            v = tuple(p.initial_speed * (cg * east[i] + sg * up[i]) for i in range(3))
        else:
            v = earth.earth_rate_cross(r, p.omega)
        self.t = 0.0
        self.state = [*r, *v, p.m0]
        self.lifted_off = in_flight
        self.impacted = False
        self.burned_out = False
        self._drag_area = aero.drag_area(p.m0, p.drag_c1, p.drag_c2) * p.drag_scale
        self._density_perturbed = (p.density_scale, p.density_wave1, p.density_wave2) != (1.0, 0.0, 0.0)
        self._geo = p.geometry()
        self._cl_hyper = aero.hypersonic_lift_coefficient(p.alpha, self._geo)
        self._controls = (0.0, 0.0)
        self.actuator = None if p.tvc_ideal else actuator.ThrustVectorActuator(p.tvc_rate_limit, p.tvc_time_constant)
        self._prepare_constants()

    def _prepare_constants(self) -> None:
        """Per-parameter-set constants of the fast right-hand side (the same float values
        :meth:`_forces` computes on every call, so the results stay bit-identical)."""
        p = self.params
        self._cl_by_regime = (aero.lift_coefficient(0.0, p.alpha, self._geo),
                              aero.lift_coefficient(1.0, p.alpha, self._geo), self._cl_hyper)
        self._acceleration = self._make_acceleration()
        self._observation = self._make_observation()

    def set_alpha(self, alpha: float) -> None:
        """Change the angle of attack in flight (a tunable parameter)."""
        self.params = replace(self.params, alpha=alpha)
        self.params.validate()
        self._cl_hyper = aero.hypersonic_lift_coefficient(alpha, self._geo)
        self._prepare_constants()

    def set_params(self, params: VehicleParams) -> None:
        """Replace parameters (before the first step) and reset to the launch state."""
        params.validate()
        self.params = params
        self.reset()

    # -- forces, Eqs. (3)-(6) -----------------------------------------------------------
    def _lift_coefficient(self, mach: float) -> float:
        p = self.params
        if mach < 5.0:
            return aero.lift_coefficient(mach, p.alpha, self._geo)
        return self._cl_hyper

    def _forces(self, s: list[float], theta_t: float, throttle: float) -> _Forces:
        p = self.params
        r = (s[0], s[1], s[2])
        v = (s[3], s[4], s[5])
        floor = p.burnout_mass_ratio * p.m0
        burning = s[6] > floor
        m = s[6] if burning else floor  # an RK4 stage past burnout sees the burnout mass
        rn = earth.norm(r)
        r_hat = (r[0] / rn, r[1] / rn, r[2] / rn)
        h = rn - p.r_earth
        g_acc = earth.gravity_acceleration(r, p.mu)
        thrust = p.thrust * throttle if burning else 0.0
        xb, yb, zb = earth.body_axes(r, v)
        # thrust at gimbal angle theta_T above the local horizontal of the trajectory plane
        horizontal = earth.cross(earth.cross(r_hat, xb), r_hat)
        if earth.norm(horizontal) <= 1e-12:  # x_b vertical: the trajectory plane's horizontal
            horizontal = earth.cross(r_hat, yb)
        horizontal = earth.unit(horizontal)
        ct, st = math.cos(theta_t), math.sin(theta_t)
        f = [thrust * (ct * horizontal[i] + st * r_hat[i]) for i in range(3)]
        # aerodynamics on the Earth-relative velocity
        surf = earth.earth_rate_cross(r, p.omega)
        ve = (v[0] - surf[0], v[1] - surf[1], v[2] - surf[2])
        if p.wind_speed != 0.0:  # relative to the air, which moves east
            w = atmosphere.wind_speed_at(h, p.wind_speed, p.wind_altitude, p.wind_width) / math.hypot(r[0], r[1])
            ve = (ve[0] + w * r[1], ve[1] - w * r[0], ve[2])
        ve_n = earth.norm(ve)
        rho = atmosphere.density(h, p.rho0, p.beta)
        if self._density_perturbed:
            rho *= atmosphere.density_factor(h, p.density_scale, p.density_wave1, p.density_wave2,
                                             p.density_wave_top)
        q = 0.5 * rho * ve_n * ve_n
        lift = drag = mach = 0.0
        if ve_n > 1e-9:
            mach = ve_n / atmosphere.speed_of_sound(h)
            drag = q * self._drag_area  # Appendix C
            lift = q * p.wing_area * p.lift_scale * self._lift_coefficient(mach)  # L = q S_W C_L
            ve_hat = (ve[0] / ve_n, ve[1] / ve_n, ve[2] / ve_n)
            up = earth.dot(r_hat, ve_hat)
            lift_dir = (r_hat[0] - up * ve_hat[0], r_hat[1] - up * ve_hat[1], r_hat[2] - up * ve_hat[2])
            ln = earth.norm(lift_dir)
            lift_dir = (lift_dir[0] / ln, lift_dir[1] / ln, lift_dir[2] / ln) if ln > 1e-12 else (0.0, 0.0, 0.0)
            for i in range(3):
                f[i] += -drag * ve_hat[i] + lift * lift_dir[i]
        sensed = (earth.dot(f, xb) / m, earth.dot(f, zb) / m)
        total = (f[0] + m * g_acc[0], f[1] + m * g_acc[1], f[2] + m * g_acc[2])
        force_body = (earth.dot(total, xb), earth.dot(total, zb))  # Eqs. (3), (5); F_yb = 0 (4)
        accel = (total[0] / m, total[1] / m, total[2] / m)  # Eq. (1)
        mdot = -thrust / (p.isp * p.g0)
        return _Forces(accel, mdot, thrust, lift, drag, q, mach, force_body, sensed)

    def _derivative(self, s: list[float], theta_t: float, throttle: float) -> list[float]:
        fr = self._forces(s, theta_t, throttle)
        return [s[3], s[4], s[5], fr.accel[0], fr.accel[1], fr.accel[2], fr.mdot]

    def _make_acceleration(self) -> Callable[..., tuple[float, float, float, float]]:
        """The RK4 stages' right-hand side for the current parameters (rebuilt when they change):
        ``acceleration(x, y, z, vx, vy, vz, m, cos_t, sin_t, throttle, theta_t)`` gives the
        acceleration and mass rate of Eq. (1), :meth:`_forces` in scalar form.

        The same floating-point operations in the same order as :meth:`_forces` (so the
        trajectory is bit-identical, tests/vehicle/test_vehicle_speed.py), without the outputs only
        :meth:`observe` needs, tuples or calls per vector operation; the parameters are the
        closure's constants (no attribute look-ups per call). Where the body axes or the
        thrust's horizontal are degenerate (vertical flight, rest) it defers to :meth:`_forces`.
        """
        p = self.params
        r_earth, mu, m_burnout, full_thrust, omega = p.r_earth, p.mu, p.burnout_mass_ratio * p.m0, p.thrust, p.omega
        rho0, beta, drag_area, wing_area, exhaust_speed = p.rho0, p.beta, self._drag_area, p.wing_area, p.isp * p.g0
        lift_scale, wind_speed, wind_altitude, wind_width = p.lift_scale, p.wind_speed, p.wind_altitude, p.wind_width
        perturbed, density_scale, density_wave1, density_wave2, density_wave_top = (
            self._density_perturbed, p.density_scale, p.density_wave1, p.density_wave2, p.density_wave_top)
        cl_subsonic, cl_supersonic, cl_hypersonic = self._cl_by_regime
        neg_omega, neg_mu = -omega, -mu  # (negation is exact: -a * b == (-a) * b, -a / b == (-a) / b)
        general = self._acceleration_general
        sqrt, exp, hypot = math.sqrt, math.exp, math.hypot
        wind_speed_at, density_factor, speed_of_sound = (atmosphere.wind_speed_at, atmosphere.density_factor,
                                                         atmosphere.speed_of_sound)

        def acceleration(x: float, y: float, z: float, vx: float, vy: float, vz: float, m: float,
                         cos_t: float, sin_t: float, throttle: float, theta_t: float
                         ) -> tuple[float, float, float, float]:
            rn = sqrt(x * x + y * y + z * z)
            vn = sqrt(vx * vx + vy * vy + vz * vz)
            # trajectory-plane normal r x v (earth.body_axes); degenerate plane: the general code
            nx, ny, nz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
            if not sqrt(nx * nx + ny * ny + nz * nz) > 1e-14 * rn * vn:
                return general(x, y, z, vx, vy, vz, m, theta_t, throttle)
            rx, ry, rz = x / rn, y / rn, z / rn
            bx, by, bz = vx / vn, vy / vn, vz / vn  # x_b
            # horizontal = (r_hat x x_b) x r_hat
            cx, cy, cz = ry * bz - rz * by, rz * bx - rx * bz, rx * by - ry * bx
            hx, hy, hz = cy * rz - cz * ry, cz * rx - cx * rz, cx * ry - cy * rx
            hn = sqrt(hx * hx + hy * hy + hz * hz)
            if hn <= 1e-12:
                return general(x, y, z, vx, vy, vz, m, theta_t, throttle)
            hx, hy, hz = hx / hn, hy / hn, hz / hn
            if m > m_burnout:
                thrust = full_thrust * throttle
            else:  # an RK4 stage past burnout sees the burnout mass (as :meth:`_forces`)
                thrust, m = 0.0, m_burnout
            fx = thrust * (cos_t * hx + sin_t * rx)
            fy = thrust * (cos_t * hy + sin_t * ry)
            fz = thrust * (cos_t * hz + sin_t * rz)
            ex, ey, ez = vx - neg_omega * y, vy - omega * x, vz  # V_e = V - Omega x r (vz - 0.0 is vz)
            h = rn - r_earth
            if wind_speed != 0.0:  # relative to the air, which moves east (as :meth:`_forces`)
                w = wind_speed_at(h, wind_speed, wind_altitude, wind_width) / hypot(x, y)
                ex, ey = ex + w * y, ey - w * x
            ve_n = sqrt(ex * ex + ey * ey + ez * ez)
            if ve_n > 1e-9:
                rho = rho0 * exp(beta * h)
                if perturbed:
                    rho *= density_factor(h, density_scale, density_wave1, density_wave2, density_wave_top)
                q = 0.5 * rho * ve_n * ve_n
                drag = q * drag_area  # Appendix C
                # the Mach regime (1 and 5 are the thresholds): exactly as :meth:`_forces` decides it, with
                # the speed of sound looked up only within 0.5 % of a threshold's speed range
                if ve_n < _SURELY_SUBSONIC:
                    cl = cl_subsonic
                elif _SURELY_SUPERSONIC_LOW < ve_n < _SURELY_SUPERSONIC_HIGH:
                    cl = cl_supersonic
                elif ve_n > _SURELY_HYPERSONIC:
                    cl = cl_hypersonic
                else:
                    mach = ve_n / speed_of_sound(h)
                    cl = cl_subsonic if mach < 1.0 else cl_supersonic if mach < 5.0 else cl_hypersonic
                lift = q * wing_area * lift_scale * cl
                ex, ey, ez = ex / ve_n, ey / ve_n, ez / ve_n
                up = rx * ex + ry * ey + rz * ez
                lx, ly, lz = rx - up * ex, ry - up * ey, rz - up * ez
                ln = sqrt(lx * lx + ly * ly + lz * lz)
                if ln > 1e-12:
                    lx, ly, lz = lx / ln, ly / ln, lz / ln
                else:
                    lx = ly = lz = 0.0
                drag = -drag
                fx += drag * ex + lift * lx
                fy += drag * ey + lift * ly
                fz += drag * ez + lift * lz
            k = neg_mu / (rn * rn * rn)  # inverse-square gravity
            return ((fx + m * (k * x)) / m, (fy + m * (k * y)) / m, (fz + m * (k * z)) / m, -thrust / exhaust_speed)

        return acceleration

    def _acceleration_general(self, x: float, y: float, z: float, vx: float, vy: float, vz: float, m: float,
                              theta_t: float, throttle: float) -> tuple[float, float, float, float]:
        fr = self._forces([x, y, z, vx, vy, vz, m], theta_t, throttle)
        return fr.accel[0], fr.accel[1], fr.accel[2], fr.mdot

    # -- propagation --------------------------------------------------------------------
    def _on_pad_would_rise(self, theta_t: float, throttle: float) -> bool:
        s = self.state
        fr = self._forces(s, theta_t, throttle)
        r = (s[0], s[1], s[2])
        surf_centripetal = earth.cross((0.0, 0.0, self.params.omega), earth.earth_rate_cross(r, self.params.omega))
        radial = earth.dot(earth.unit(r), (fr.accel[0] - surf_centripetal[0], fr.accel[1] - surf_centripetal[1],
                                           fr.accel[2] - surf_centripetal[2]))
        return radial > 0.0

    def step(self, dt: float, theta_t: float, throttle: float) -> None:
        """Advance by dt with controls held (zero-order hold), RK4 sub-steps <= max_substep."""
        p = self.params
        # hold the actuator's mean angle over the step; observe its end angle. Not driven before ignition
        # (on the pad with the engine off, e.g. a host's first step before any exchange gives throttle 0,
        # theta_T 0): it aligns with the first command that comes with thrust
        if self.actuator is not None and (self.lifted_off or throttle > 0.0):
            theta_t = self.actuator.advance(theta_t, dt)
        self._controls = (theta_t, throttle)
        if self.impacted:
            self.t += dt
            return
        if not self.lifted_off:
            if self._on_pad_would_rise(theta_t, throttle):
                self.lifted_off = True
            else:  # held down on the pad: ride with the Earth, engines burning
                s = self.state
                m = max(s[6] + self._forces(s, theta_t, throttle).mdot * dt, p.burnout_mass_ratio * p.m0)
                self.t += dt
                lat, lon = p.latitude0, p.longitude0 + p.omega * self.t
                r = earth.position_on_surface(lat, lon, p.r_earth)
                self.state = [*r, *earth.earth_rate_cross(r, p.omega), m]
                return
        n = max(1, math.ceil(dt / p.max_substep - 1e-9))
        hs = dt / n
        half, sixth = 0.5 * hs, hs / 6.0
        cos_t, sin_t = math.cos(theta_t), math.sin(theta_t)
        accel = self._acceleration
        x, y, z, vx, vy, vz, m = self.state
        for _ in range(n):  # classic RK4 (the RHS's position derivative is the velocity itself)
            a1x, a1y, a1z, m1 = accel(x, y, z, vx, vy, vz, m, cos_t, sin_t, throttle, theta_t)
            v2x, v2y, v2z = vx + half * a1x, vy + half * a1y, vz + half * a1z
            a2x, a2y, a2z, m2 = accel(x + half * vx, y + half * vy, z + half * vz, v2x, v2y, v2z, m + half * m1,
                                      cos_t, sin_t, throttle, theta_t)
            v3x, v3y, v3z = vx + half * a2x, vy + half * a2y, vz + half * a2z
            a3x, a3y, a3z, m3 = accel(x + half * v2x, y + half * v2y, z + half * v2z, v3x, v3y, v3z, m + half * m2,
                                      cos_t, sin_t, throttle, theta_t)
            v4x, v4y, v4z = vx + hs * a3x, vy + hs * a3y, vz + hs * a3z
            a4x, a4y, a4z, m4 = accel(x + hs * v3x, y + hs * v3y, z + hs * v3z, v4x, v4y, v4z, m + hs * m3,
                                      cos_t, sin_t, throttle, theta_t)
            x, y, z, vx, vy, vz, m = (
                x + sixth * (vx + 2.0 * v2x + 2.0 * v3x + v4x), y + sixth * (vy + 2.0 * v2y + 2.0 * v3y + v4y),
                z + sixth * (vz + 2.0 * v2z + 2.0 * v3z + v4z), vx + sixth * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
                vy + sixth * (a1y + 2.0 * a2y + 2.0 * a3y + a4y), vz + sixth * (a1z + 2.0 * a2z + 2.0 * a3z + a4z),
                m + sixth * (m1 + 2.0 * m2 + 2.0 * m3 + m4))
        if m <= p.burnout_mass_ratio * p.m0:  # never below the burnout mass
            m = p.burnout_mass_ratio * p.m0
            self.burned_out = True
        s = self.state = [x, y, z, vx, vy, vz, m]
        self.t += dt
        if earth.norm(s[:3]) < p.r_earth:
            self.impacted = True

    # -- observation --------------------------------------------------------------------
    def observe(self) -> Observation:
        """All outputs at the current state, with the controls of the last step."""
        return Observation.from_values(self.observe_values())

    def observe_values(self) -> tuple[float, ...]:
        """:meth:`observe` as a flat tuple in :data:`OBSERVATION_VALUES` order (what the FMU reads every step)."""
        theta_t, throttle = self._controls
        a = self.actuator
        if a is not None and math.isfinite(a.angle):
            theta_t = a.angle
        x, y, z, vx, vy, vz, m = self.state
        values = self._observation(x, y, z, vx, vy, vz, m, self.t, theta_t, throttle,
                                   self.lifted_off and not self.impacted)
        return values if values is not None else self._observe_general().values()

    def _make_observation(self) -> Callable[..., Optional[tuple[float, ...]]]:
        """:meth:`_observe_general` in scalar form for the current parameters (rebuilt when they change):
        ``observation(x, y, z, vx, vy, vz, m, t, theta_t, throttle, accelerating)`` gives the values of
        :data:`OBSERVATION_VALUES`, or None where the body axes, the thrust's horizontal or the air-relative
        velocity are degenerate (at rest, vertical flight), which :meth:`_observe_general` handles.

        The same floating-point operations in the same order as :meth:`_observe_general` and
        :meth:`_forces` (so every output is bit-identical, tests/vehicle/test_vehicle_speed.py), without a
        tuple, call or matrix per vector operation: the Observation of every step costs a third as much."""
        p = self.params
        r_earth, mu, m_burnout, full_thrust, omega = p.r_earth, p.mu, p.burnout_mass_ratio * p.m0, p.thrust, p.omega
        rho0, beta, drag_area, wing_area, exhaust_speed = p.rho0, p.beta, self._drag_area, p.wing_area, p.isp * p.g0
        lift_scale, wind_speed, wind_altitude, wind_width = p.lift_scale, p.wind_speed, p.wind_altitude, p.wind_width
        perturbed, density_scale, density_wave1, density_wave2, density_wave_top = (
            self._density_perturbed, p.density_scale, p.density_wave1, p.density_wave2, p.density_wave_top)
        cl_subsonic, cl_supersonic, cl_hypersonic = self._cl_by_regime
        mu_squared, half_pi = mu * mu, 0.5 * math.pi
        sqrt, exp, hypot, sin, cos, asin, atan2, inf = (math.sqrt, math.exp, math.hypot, math.sin, math.cos,
                                                        math.asin, math.atan2, math.inf)
        wind_speed_at, density_factor, speed_of_sound = (atmosphere.wind_speed_at, atmosphere.density_factor,
                                                         atmosphere.speed_of_sound)

        def observation(x: float, y: float, z: float, vx: float, vy: float, vz: float, m_state: float, t: float,
                        theta_t: float, throttle: float, accelerating: bool) -> Optional[tuple[float, ...]]:
            rn = sqrt(x * x + y * y + z * z)
            vv = vx * vx + vy * vy + vz * vz
            vn = sqrt(vv)
            # body axes (earth.body_axes): x_b along v, the trajectory-plane normal n = unit(r x v)
            nx, ny, nz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
            nn = sqrt(nx * nx + ny * ny + nz * nz)
            if not nn > 1e-14 * rn * vn:
                return None
            bx, by, bz = vx / vn, vy / vn, vz / vn
            ux, uy, uz = nx / nn, ny / nn, nz / nn
            zx, zy, zz = uy * bz - uz * by, uz * bx - ux * bz, ux * by - uy * bx  # z_b = n x x_b
            rx, ry, rz = x / rn, y / rn, z / rn
            # the thrust's horizontal (r_hat x x_b) x r_hat
            cx, cy, cz = ry * bz - rz * by, rz * bx - rx * bz, rx * by - ry * bx
            hx, hy, hz = cy * rz - cz * ry, cz * rx - cx * rz, cx * ry - cy * rx
            hn = sqrt(hx * hx + hy * hy + hz * hz)
            if hn <= 1e-12:
                return None
            hx, hy, hz = hx / hn, hy / hn, hz / hn
            # forces (:meth:`_forces`)
            burning = m_state > m_burnout
            m = m_state if burning else m_burnout
            h = rn - r_earth
            k = -mu / (rn * rn * rn)
            thrust = full_thrust * throttle if burning else 0.0
            ct, st = cos(theta_t), sin(theta_t)
            fx = thrust * (ct * hx + st * rx)
            fy = thrust * (ct * hy + st * ry)
            fz = thrust * (ct * hz + st * rz)
            sx, sy = -omega * y, omega * x  # Omega x r
            ex, ey, ez = vx - sx, vy - sy, vz - 0.0  # V_e
            ax, ay, az = ex, ey, ez  # relative to the air
            if wind_speed != 0.0:
                w = wind_speed_at(h, wind_speed, wind_altitude, wind_width) / hypot(x, y)
                ax, ay = ax + w * y, ay - w * x
            an = sqrt(ax * ax + ay * ay + az * az)
            if not an > 1e-9:
                return None
            rho = rho0 * exp(beta * h)
            if perturbed:
                rho *= density_factor(h, density_scale, density_wave1, density_wave2, density_wave_top)
            q = 0.5 * rho * an * an
            mach = an / speed_of_sound(h)
            drag = q * drag_area  # Appendix C
            cl = cl_subsonic if mach < 1.0 else cl_supersonic if mach < 5.0 else cl_hypersonic
            lift = q * wing_area * lift_scale * cl
            ax, ay, az = ax / an, ay / an, az / an
            up = rx * ax + ry * ay + rz * az
            lx, ly, lz = rx - up * ax, ry - up * ay, rz - up * az
            ln = sqrt(lx * lx + ly * ly + lz * lz)
            if ln > 1e-12:
                lx, ly, lz = lx / ln, ly / ln, lz / ln
            else:
                lx = ly = lz = 0.0
            fx += -drag * ax + lift * lx
            fy += -drag * ay + lift * ly
            fz += -drag * az + lift * lz
            sensed_x = (fx * bx + fy * by + fz * bz) / m
            sensed_z = (fx * zx + fy * zy + fz * zz) / m
            tx, ty, tz = fx + m * (k * x), fy + m * (k * y), fz + m * (k * z)
            force_x = tx * bx + ty * by + tz * bz  # Eqs. (3), (5)
            force_z = tx * zx + ty * zy + tz * zz
            # Earth-fixed position and velocity (C_i^e, earth.matvec with its zero terms: signed zeros kept)
            c, s = cos(omega * t), sin(omega * t)
            px, py, pz = c * x + s * y + 0.0 * z, -s * x + c * y + 0.0 * z, 0.0 * x + 0.0 * y + 1.0 * z
            latitude = asin(max(-1.0, min(1.0, pz / sqrt(px * px + py * py + pz * pz))))
            longitude = atan2(py, px)
            en = sqrt(ex * ex + ey * ey + ez * ez)
            h_dot = rx * vx + ry * vy + rz * vz
            if en > 1e-9:
                gamma_e = asin(max(-1.0, min(1.0, (rx * ex + ry * ey + rz * ez) / en)))
                qx, qy, qz = c * ex + s * ey + 0.0 * ez, -s * ex + c * ey + 0.0 * ez, 0.0 * ex + 0.0 * ey + 1.0 * ez
                sl, cl_, so, co = sin(latitude), cos(latitude), sin(longitude), cos(longitude)
                heading = atan2(-so * qx + co * qy + 0.0 * qz, -sl * co * qx + -sl * so * qy + cl_ * qz)
            else:
                gamma_e, heading = 0.0, half_pi
            # osculating orbit (earth.orbit_apsides)
            energy = 0.5 * vv - mu / rn
            h2 = nx * nx + ny * ny + nz * nz
            e = sqrt(max(0.0, 1.0 + 2.0 * energy * h2 / mu_squared))
            r_perigee = h2 / (mu * (1.0 + e))
            r_apogee = h2 / (mu * (1.0 - e)) if e < 1.0 else inf
            return (t, x, y, z, vx, vy, vz, h, latitude, longitude, vn, en,
                    asin(max(-1.0, min(1.0, h_dot / vn))), gamma_e, heading, h_dot,
                    ((tx / m) * vx + (ty / m) * vy + (tz / m) * vz) / vn if accelerating else 0.0,
                    q, mach, m_state, thrust, lift, drag, force_x, force_z, sensed_x, sensed_z,
                    hypot(sensed_x, sensed_z), r_apogee - r_earth, r_perigee - r_earth, e,
                    0.5 * vn * vn - mu / rn, nn)

        return observation

    def _observe_general(self) -> Observation:
        """All outputs at the current state (the general form, every case; :meth:`observe_values` is the
        same in scalar form where the frames are defined)."""
        p = self.params
        s = self.state
        theta_t, throttle = self._controls
        if self.actuator is not None and math.isfinite(self.actuator.angle):
            theta_t = self.actuator.angle
        r = (s[0], s[1], s[2])
        v = (s[3], s[4], s[5])
        rn = earth.norm(r)
        vn = earth.norm(v)
        r_hat = (r[0] / rn, r[1] / rn, r[2] / rn)
        fr = self._forces(s, theta_t, throttle)
        surf = earth.earth_rate_cross(r, p.omega)
        ve = (v[0] - surf[0], v[1] - surf[1], v[2] - surf[2])
        ve_n = earth.norm(ve)
        c_ie = earth.inertial_to_earth_matrix(self.t, p.omega)
        r_e = earth.matvec(c_ie, r)
        lat, lon = earth.latitude_longitude(r_e)
        ve_earth_axes = earth.matvec(c_ie, ve)
        ned = earth.matvec(earth.earth_to_navigation_matrix(lat, lon), ve_earth_axes)
        r_a, r_p, ecc = earth.orbit_apsides(r, v, p.mu)
        h_dot = earth.dot(r_hat, v)
        v_dot = earth.dot(fr.accel, v) / vn if vn > 0 else 0.0
        hvec = earth.cross(r, v)
        return Observation(
            t=self.t, position=r, velocity=v, altitude=rn - p.r_earth, latitude=lat, longitude=lon,
            v_inertial=vn, v_earth=ve_n,
            gamma_inertial=math.asin(max(-1.0, min(1.0, h_dot / vn))) if vn > 0 else 0.0,
            gamma_earth=math.asin(max(-1.0, min(1.0, earth.dot(r_hat, ve) / ve_n))) if ve_n > 1e-9 else 0.0,
            heading=math.atan2(ned[1], ned[0]) if ve_n > 1e-9 else 0.5 * math.pi,
            h_dot=h_dot, v_inertial_dot=v_dot if self.lifted_off and not self.impacted else 0.0,
            dynamic_pressure=fr.q, mach=fr.mach, mass=s[6], thrust=fr.thrust, lift=fr.lift, drag=fr.drag,
            force_body_x=fr.force_body[0], force_body_z=fr.force_body[1],
            sensed_accel_x=fr.sensed[0], sensed_accel_z=fr.sensed[1],
            sensed_accel=math.hypot(fr.sensed[0], fr.sensed[1]),
            apogee_altitude=r_a - p.r_earth, perigee_altitude=r_p - p.r_earth, eccentricity=ecc,
            specific_energy=0.5 * vn * vn - p.mu / rn, angular_momentum=earth.norm(hvec),
        )


    @property
    def theta_achieved(self) -> float:
        """Thrust angle the actuator has reached (the last command without an actuator)."""
        a = self.actuator
        return a.angle if a is not None and math.isfinite(a.angle) else self._controls[0]

    @property
    def theta_rate(self) -> float:
        """Its rate at the end of the last step (0 without an actuator)."""
        return self.actuator.rate if self.actuator is not None else 0.0


__all__ = ["Vehicle", "VehicleParams", "Observation"]
