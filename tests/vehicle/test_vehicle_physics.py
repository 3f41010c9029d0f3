"""Vehicle physics (plain Python): gravity, atmosphere, Appendix C aerodynamics, Appendix A frames,
the body-force signs of Eqs. (3)-(5), Kepler orbits and the rocket equation.

Everything here runs without an FMU; tests/vehicle/test_vehicle_fmu.py repeats the key checks through
Vehicle.fmu.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.units import DEG, FT, G0, LBF, PSF, SLUG
from fmus.vehicle import aero, atmosphere, earth
from fmus.vehicle.constants import BETA, DRAG_C1, DRAG_C2, MU_EARTH, OMEGA_EARTH, R_EARTH, RHO0
from fmus.vehicle.dynamics import Vehicle, VehicleParams

H_ORBIT = 400_000.0 * FT  # the paper's h_f


def geopotential_to_geometric(hp: float) -> float:
    """Inverse of US-76's H = r0 z / (r0 + z), r0 = 6,356,766 m."""
    r0 = 6_356_766.0
    return r0 * hp / (r0 - hp)


# -- gravity -------------------------------------------------------------------------------
@pytest.mark.parametrize("r", [(R_EARTH, 0.0, 0.0), (0.0, -7.0e6, 1.0e6), (3.0e6, 4.0e6, -5.0e6)])
def test_gravity_inverse_square_towards_centre(r):
    g = earth.gravity_acceleration(r, MU_EARTH)
    rn = earth.norm(r)
    assert earth.norm(g) == pytest.approx(MU_EARTH / rn**2, rel=1e-14)
    assert earth.dot(earth.unit(g), earth.unit(r)) == pytest.approx(-1.0, abs=1e-15)
    # doubling the distance quarters the acceleration
    g2 = earth.gravity_acceleration(tuple(2.0 * c for c in r), MU_EARTH)
    assert earth.norm(g2) == pytest.approx(earth.norm(g) / 4.0, rel=1e-14)


def test_surface_gravity_is_about_g0():
    assert MU_EARTH / R_EARTH**2 == pytest.approx(9.798, abs=1e-3)  # 9.7983 m/s^2 at the equator radius


# -- atmosphere ------------------------------------------------------------------------------
def test_density_exponential_with_paper_beta():
    assert atmosphere.density(0.0) == RHO0
    assert RHO0 == pytest.approx(0.0023769 * SLUG / FT**3, rel=1e-15)
    assert RHO0 == pytest.approx(1.2250, abs=1e-4)  # kg/m^3
    e_fold = 1.0 / abs(BETA)
    assert e_fold / FT == pytest.approx(28_818.44, abs=0.01)  # 1/0.0000347 ft
    assert atmosphere.density(e_fold) == pytest.approx(RHO0 / math.e, rel=1e-14)
    assert atmosphere.density(3 * e_fold) == pytest.approx(RHO0 / math.e**3, rel=1e-14)
    h = np.linspace(0.0, 150_000.0, 31)
    np.testing.assert_allclose(atmosphere.density_array(h), [atmosphere.density(x) for x in h], rtol=1e-15)


@pytest.mark.parametrize("hp, expected", [
    (0.0, 288.15),
    (5_000.0, 288.15 - 0.0065 * 5_000.0),
    (11_000.0, 216.65), (11_100.0, 216.65), (15_000.0, 216.65), (19_990.0, 216.65),
    (32_000.0, 228.65),
    (47_000.0, 270.65), (49_000.0, 270.65), (50_990.0, 270.65),
    (71_000.0, 214.65),
])
def test_us76_temperature_at_geopotential_altitudes(hp, expected):
    z = geopotential_to_geometric(hp)
    assert atmosphere.temperature(z) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("z_km", [12.0, 15.0, 20.0])
def test_us76_tropopause_isothermal_in_geometric_km(z_km):
    assert atmosphere.temperature(z_km * 1000.0) == pytest.approx(216.65, abs=1e-12)


@pytest.mark.parametrize("z_km", [47.5, 49.0, 51.0])
def test_us76_stratopause_isothermal_in_geometric_km(z_km):
    assert atmosphere.temperature(z_km * 1000.0) == pytest.approx(270.65, abs=1e-12)


def test_temperature_above_86_km_and_below_ground():
    assert atmosphere.temperature(86_500.0) == 186.87
    assert atmosphere.temperature(H_ORBIT) == 186.87
    assert atmosphere.temperature(-100.0) == 288.15  # clamped at the surface


def test_speed_of_sound():
    assert atmosphere.speed_of_sound(0.0) == pytest.approx(340.294, abs=1e-3)
    assert atmosphere.speed_of_sound(15_000.0) == pytest.approx(295.07, abs=1e-2)
    h = np.array([0.0, 100.0, 12_300.0, 50_000.0, 199_900.0])  # table nodes: exact
    np.testing.assert_allclose(atmosphere.speed_of_sound_array(h), [atmosphere.speed_of_sound(x) for x in h],
                               rtol=1e-15)


# -- aerodynamics, Appendix C --------------------------------------------------------------
GEO = VehicleParams().geometry()


@pytest.mark.parametrize("mach", [0.0, 0.3, 0.999])
@pytest.mark.parametrize("alpha_deg", [-3.0, 0.0, 2.0, 6.0])
def test_cl_subsonic(mach, alpha_deg):
    assert aero.lift_coefficient(mach, alpha_deg * DEG, GEO) == pytest.approx(0.035 * alpha_deg, abs=1e-15)


@pytest.mark.parametrize("mach", [1.0, 2.5, 4.999])
@pytest.mark.parametrize("alpha_deg", [-3.0, 0.0, 2.0, 6.0])
def test_cl_supersonic(mach, alpha_deg):
    assert aero.lift_coefficient(mach, alpha_deg * DEG, GEO) == pytest.approx(0.02 * alpha_deg, abs=1e-15)


def test_cl_hypersonic_newtonian_build_up():
    assert aero.lift_coefficient(5.0, 0.0, GEO) == 0.0
    assert aero.lift_coefficient(25.0, 0.0, GEO) == 0.0
    alphas = np.radians(np.linspace(0.25, 15.0, 60))  # up to the nose semivertex (sharp-cone formula)
    cl = [aero.lift_coefficient(5.0, a, GEO) for a in alphas]
    assert all(c > 0.0 for c in cl)
    assert all(b > a for a, b in zip(cl, cl[1:]))
    # independent of Mach above 5 (Newtonian limit), odd in alpha
    assert aero.lift_coefficient(20.0, 2 * DEG, GEO) == aero.lift_coefficient(5.0, 2 * DEG, GEO)
    assert aero.lift_coefficient(8.0, -2 * DEG, GEO) == pytest.approx(-aero.lift_coefficient(8.0, 2 * DEG, GEO),
                                                                     rel=1e-14)
    # lift_coefficient_array agrees with the scalar version in all three regimes
    mach = np.array([0.5, 1.0, 3.0, 5.0, 12.0])
    np.testing.assert_allclose(aero.lift_coefficient_array(mach, 2 * DEG, GEO),
                               [aero.lift_coefficient(float(m), 2 * DEG, GEO) for m in mach], rtol=1e-15)


@pytest.mark.parametrize("alpha_deg", [0.5, 2.0, 5.0, 10.0, 30.0])
def test_cl_hypersonic_wing_is_newtonian_flat_plate(alpha_deg):
    a = alpha_deg * DEG
    wing_only = aero.AeroGeometry(wing_area=GEO.wing_area, body_diameter=0.0, body_length=0.0,
                                  nose_semivertex=GEO.nose_semivertex, newtonian_cp_max=2.0)
    assert aero.hypersonic_lift_coefficient(a, wing_only) == pytest.approx(2 * math.sin(a) ** 2 * math.cos(a),
                                                                          rel=1e-14)


def test_cl_hypersonic_components_by_hand():
    """Default geometry at alpha = 2 deg: cone + cross-flow cylinder + flat plate, on S_W."""
    a, d = 2 * DEG, GEO.nose_semivertex
    s_w, dia, length = 2000.0, 20.0, 120.0  # ft^2, ft, ft (ratios are unit-free)
    base = math.pi * dia**2 / 4
    cn_cone = math.cos(d) ** 2 * math.sin(2 * a)
    ca_cone_alpha = math.sin(a) ** 2 * (1 - 3 * math.sin(d) ** 2)  # alpha part of C_A (C_A0 is drag)
    cl_cone = (cn_cone * math.cos(a) - ca_cone_alpha * math.sin(a)) * base / s_w
    cl_body = (4 / 3) * math.sin(a) ** 2 * math.cos(a) * length * dia / s_w
    cl_wing = 2 * math.sin(a) ** 2 * math.cos(a)
    expected = cl_cone + cl_body + cl_wing
    assert aero.hypersonic_lift_coefficient(a, GEO) == pytest.approx(expected, rel=1e-12)
    # cone 0.010212 + body 0.001948 + wing 0.002434 (cone and body scale with 1/S_W)
    assert expected == pytest.approx(0.0145938, abs=1e-7)


def test_drag_paper_units_by_hand():
    """D = q C1 sqrt(m0/C2): q = 575 psf, m0 = 22,000 slug -> sqrt(22,000 / 57,772) = sqrt(0.3808073) =
    0.6170959, C1 sqrt(m0/C2) = 542.61 * 0.6170959 = 334.8424 ft^2, D = 575 * 334.8424 = 192,534.4 lbf."""
    assert DRAG_C1 == pytest.approx(542.61 * FT**2, rel=1e-15)
    assert DRAG_C2 == pytest.approx(57_772.0 * SLUG, rel=1e-15)
    area = aero.drag_area(22_000.0 * SLUG)
    assert area / FT**2 == pytest.approx(334.8424, abs=1e-4)
    assert 575.0 * PSF * area / LBF == pytest.approx(192_534.4, abs=0.05)
    # the plain model uses the same drag: q * area, independent of alpha and Mach
    veh = Vehicle(VehicleParams(omega=OMEGA_EARTH))
    r = (R_EARTH + 10_000.0, 0.0, 0.0)
    v = earth.earth_rate_cross(r, OMEGA_EARTH)
    s = [*r, v[0] + 300.0, v[1], v[2], veh.params.m0]  # 300 m/s straight up relative to the air
    fr = veh._forces(s, 0.0, 1.0)
    assert fr.q == pytest.approx(0.5 * atmosphere.density(10_000.0) * 300.0**2, rel=1e-12)
    assert fr.drag == pytest.approx(fr.q * area, rel=1e-15)


# -- frames, Appendix A --------------------------------------------------------------------
@pytest.mark.parametrize("t", [0.0, 1.0, 600.0, 86_400.0 / 3])
def test_inertial_earth_round_trip(t):
    c = earth.inertial_to_earth_matrix(t, OMEGA_EARTH)
    ct = earth.transpose(c)
    r = (1.0e6, -6.0e6, 2.5e6)
    back = earth.matvec(ct, earth.matvec(c, r))
    assert back == pytest.approx(r, rel=0, abs=1e-8)
    for i in range(3):
        for j in range(3):
            assert earth.dot(c[i], c[j]) == pytest.approx(float(i == j), abs=1e-15)
    # an Earth-fixed point (the pad) has constant Earth-fixed coordinates
    lat, lon = 0.3, -1.0
    pad_e = earth.position_on_surface(lat, lon, R_EARTH)
    pad_i = earth.position_on_surface(lat, lon + OMEGA_EARTH * t, R_EARTH)
    assert earth.matvec(c, pad_i) == pytest.approx(pad_e, abs=1e-6)


def test_frames_coincide_at_t0():
    c = earth.inertial_to_earth_matrix(0.0, OMEGA_EARTH)
    assert c == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@pytest.mark.parametrize("lat_deg, lon_deg", [(0, 0), (28.5, -80.6), (-45, 135), (60, -150), (-80, 179)])
def test_navigation_matrix_and_lat_lon_round_trip(lat_deg, lon_deg):
    lat, lon = lat_deg * DEG, lon_deg * DEG
    r = earth.position_on_surface(lat, lon, R_EARTH + 1000.0)
    lat2, lon2 = earth.latitude_longitude(r)
    assert lat2 == pytest.approx(lat, abs=1e-14)
    assert lon2 == pytest.approx(lon, abs=1e-14)  # beyond +-90 deg too (atan2, not the paper's asin)
    north, east, down = earth.earth_to_navigation_matrix(lat, lon)
    rows = (north, east, down)
    for i in range(3):
        for j in range(3):
            assert earth.dot(rows[i], rows[j]) == pytest.approx(float(i == j), abs=1e-15)
    assert earth.cross(north, east) == pytest.approx(down, abs=1e-15)  # right-handed N-E-D
    assert down == pytest.approx(tuple(-c for c in earth.unit(r)), abs=1e-15)  # z_n towards the centre
    assert north[2] >= 0.0 and east[2] == 0.0  # x_n to the north, y_n to the east
    # an eastward surface velocity maps to (0, V, 0) in N-E-D
    ned = earth.matvec(earth.earth_to_navigation_matrix(lat, lon), earth.earth_rate_cross(r, OMEGA_EARTH))
    assert ned == pytest.approx((0.0, OMEGA_EARTH * (R_EARTH + 1000.0) * math.cos(lat), 0.0), abs=1e-9)


@pytest.mark.parametrize("r, v", [
    ((R_EARTH, 0.0, 0.0), (300.0, 465.0, 0.0)),
    ((0.0, R_EARTH + 1e5, 0.0), (-7000.0, 500.0, 0.0)),
    ((3e6, -2e6, 5e6), (100.0, 7000.0, -2000.0)),
])
def test_body_axes_orthonormal_right_handed(r, v):
    xb, yb, zb = earth.body_axes(r, v)
    axes = (xb, yb, zb)
    for i in range(3):
        for j in range(3):
            assert earth.dot(axes[i], axes[j]) == pytest.approx(float(i == j), abs=1e-15)
    assert earth.cross(xb, yb) == pytest.approx(zb, abs=1e-15)
    assert xb == pytest.approx(earth.unit(v), abs=1e-15)  # x_b along the inertial velocity
    assert earth.dot(yb, r) == pytest.approx(0.0, abs=1e-6) and earth.dot(yb, v) == pytest.approx(0.0, abs=1e-9)
    assert earth.dot(zb, r) < 0.0  # z_b "down", towards the Earth


def test_body_axes_eastward_equatorial():
    xb, yb, zb = earth.body_axes((R_EARTH, 0.0, 0.0), (0.0, 7000.0, 0.0))
    assert xb == (0.0, 1.0, 0.0) and zb == (-1.0, 0.0, 0.0) and yb == (0.0, 0.0, -1.0)  # y_b = right wing = south


# -- Eqs. (3)-(5): signs of the body-axis forces -----------------------------------------------
def planar_state(h, v_i, gamma_i, phi, m):
    """Equatorial state at longitude phi (inertial), inertial speed v_i at gamma_i, flying east."""
    rn = R_EARTH + h
    up = (math.cos(phi), math.sin(phi), 0.0)
    east = (-math.sin(phi), math.cos(phi), 0.0)
    r = tuple(rn * u for u in up)
    v = tuple(v_i * (math.cos(gamma_i) * e + math.sin(gamma_i) * u) for e, u in zip(east, up))
    return [*r, *v, m]


CASES = [  # h (m), V_i (m/s), gamma_i (deg), theta_T (deg), throttle, longitude (deg)
    (2_000.0, 560.0, 25.0, 60.0, 1.0, 0.0),  # subsonic, thrust above the velocity, gamma_e >> gamma_i
    (9_000.0, 900.0, 40.0, 30.0, 1.0, 33.0),  # supersonic, thrust below the velocity
    (20_000.0, 1_500.0, 20.0, 74.5, 0.6, -120.0),  # gimbal at its upper limit, throttled
    (35_000.0, 2_500.0, 10.0, -11.5, 1.0, 170.0),  # hypersonic, gimbal at its lower limit
    (30_000.0, 2_000.0, -5.0, 0.0, 0.3, 90.0),  # descending
    (60_000.0, 7_000.0, 2.0, 2.0, 1.0, 45.0),  # thrust along the velocity
]


@pytest.mark.parametrize("h, v_i, gamma_deg, theta_deg, throttle, lon_deg", CASES)
def test_body_forces_match_scalar_eqs_3_and_5(h, v_i, gamma_deg, theta_deg, throttle, lon_deg):
    veh = Vehicle()
    p = veh.params
    m = 0.7 * p.m0
    gi, th = gamma_deg * DEG, theta_deg * DEG
    s = planar_state(h, v_i, gi, lon_deg * DEG, m)
    fr = veh._forces(s, th, throttle)
    r, v = s[0:3], s[3:6]
    # independent evaluation of the scalars of Eqs. (3), (5)
    surf = earth.earth_rate_cross(r, p.omega)
    ve = [v[i] - surf[i] for i in range(3)]
    ve_n = earth.norm(ve)
    ge = math.asin(earth.dot(earth.unit(r), ve) / ve_n)
    assert abs(ge - gi) > 0.3 * DEG or h > 50_000  # gamma_e != gamma_i where it matters
    q = 0.5 * p.rho0 * math.exp(p.beta * h) * ve_n**2
    mach = ve_n / atmosphere.speed_of_sound(h)
    lift = q * p.wing_area * aero.lift_coefficient(mach, p.alpha, p.geometry())
    drag = q * p.drag_c1 * math.sqrt(p.m0 / p.drag_c2)
    thrust = p.thrust * throttle
    g = p.mu / (R_EARTH + h) ** 2
    f_xb = thrust * math.cos(th - gi) - lift * math.sin(ge - gi) - drag * math.cos(ge - gi) - m * g * math.sin(gi)
    f_zb = -thrust * math.sin(th - gi) - lift * math.cos(ge - gi) + drag * math.sin(ge - gi) + m * g * math.cos(gi)
    assert fr.thrust == pytest.approx(thrust, rel=1e-15)
    assert fr.lift == pytest.approx(lift, rel=1e-12) and fr.drag == pytest.approx(drag, rel=1e-12)
    assert lift > 0.0 and drag > 0.0
    scale = max(thrust, m * g)
    assert fr.force_body[0] == pytest.approx(f_xb, abs=1e-12 * scale)
    assert fr.force_body[1] == pytest.approx(f_zb, abs=1e-12 * scale)
    # Eq. (4): no side force; Eq. (6): the total force is C_b^i (F_xb, 0, F_zb)
    xb, yb, zb = earth.body_axes(r, v)
    total = [m * a for a in fr.accel]
    assert earth.dot(total, yb) == pytest.approx(0.0, abs=1e-12 * scale)
    rebuilt = [f_xb * xb[i] + f_zb * zb[i] for i in range(3)]
    assert total == pytest.approx(rebuilt, abs=1e-11 * scale)
    # sensed acceleration = everything but gravity
    assert fr.sensed[0] == pytest.approx((f_xb + m * g * math.sin(gi)) / m, abs=1e-12 * scale / m)
    assert fr.sensed[1] == pytest.approx((f_zb - m * g * math.cos(gi)) / m, abs=1e-12 * scale / m)


def test_thrust_above_velocity_pushes_up():
    """theta_T > gamma_i: the thrust has a negative z_b (upward) component, Eq. (5)."""
    veh = Vehicle(VehicleParams(rho0=0.0))
    s = planar_state(100_000.0, 3_000.0, 10 * DEG, 0.0, veh.params.m0)
    up = veh._forces(s, 40 * DEG, 1.0).force_body[1]
    down = veh._forces(s, -10 * DEG, 1.0).force_body[1]
    coast = veh._forces(s, 0.0, 0.0).force_body[1]
    assert up < coast < down


# -- orbits --------------------------------------------------------------------------------
def test_orbit_apsides_circular():
    r = R_EARTH + H_ORBIT
    ra, rp, e = earth.orbit_apsides((r, 0.0, 0.0), (0.0, math.sqrt(MU_EARTH / r), 0.0), MU_EARTH)
    assert ra == pytest.approx(r, rel=1e-12) and rp == pytest.approx(r, rel=1e-12)
    assert e == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("nu_deg", [0.0, 60.0, 180.0, 250.0])
def test_orbit_apsides_elliptic(nu_deg):
    rp0, ra0 = R_EARTH + H_ORBIT, R_EARTH + 1_000_000.0
    a, e0 = (rp0 + ra0) / 2, (ra0 - rp0) / (ra0 + rp0)
    p = a * (1 - e0**2)
    nu = nu_deg * DEG
    rn = p / (1 + e0 * math.cos(nu))
    vr, vt = math.sqrt(MU_EARTH / p) * e0 * math.sin(nu), math.sqrt(MU_EARTH / p) * (1 + e0 * math.cos(nu))
    # in an inclined plane, to exercise all three components
    inc = 30 * DEG
    rhat = (math.cos(nu), math.sin(nu) * math.cos(inc), math.sin(nu) * math.sin(inc))
    that = (-math.sin(nu), math.cos(nu) * math.cos(inc), math.cos(nu) * math.sin(inc))
    r = tuple(rn * c for c in rhat)
    v = tuple(vr * a_ + vt * b_ for a_, b_ in zip(rhat, that))
    ra, rp, e = earth.orbit_apsides(r, v, MU_EARTH)
    assert ra == pytest.approx(ra0, rel=1e-11) and rp == pytest.approx(rp0, rel=1e-11)
    assert e == pytest.approx(e0, rel=1e-9)


def test_orbit_apsides_unbound():
    r = R_EARTH + H_ORBIT
    ra, rp, e = earth.orbit_apsides((r, 0.0, 0.0), (0.0, 1.2 * math.sqrt(2 * MU_EARTH / r), 0.0), MU_EARTH)
    assert ra == math.inf and e > 1.0 and rp == pytest.approx(r, rel=1e-12)


def in_orbit(speed_factor: float, params: VehicleParams | None = None) -> Vehicle:
    """A vehicle coasting (throttle 0) at 400,000 ft, horizontal, speed_factor x circular speed."""
    veh = Vehicle(params or VehicleParams(rho0=0.0))  # no aerodynamics: pure Kepler problem
    r = R_EARTH + H_ORBIT
    veh.state = [r, 0.0, 0.0, 0.0, speed_factor * math.sqrt(MU_EARTH / r), 0.0, veh.params.m0]
    veh.lifted_off = True
    return veh


def invariants(s):
    r, v = s[0:3], s[3:6]
    return 0.5 * earth.dot(v, v) - MU_EARTH / earth.norm(r), earth.norm(earth.cross(r, v))


@pytest.mark.parametrize("speed_factor", [1.0, 1.01])  # circular; elliptic (e = 0.0201, apogee 389 km)
def test_kepler_orbit_one_period_with_fmu_step_size(speed_factor):
    """RK4 (0.025 s sub-steps) over 0.1 s communication steps, one full period: the invariants
    drift < 1e-8 (relative) and the vehicle returns to its starting point."""
    veh = in_orbit(speed_factor)
    s0 = list(veh.state)
    e0, h0 = invariants(s0)
    period = 2 * math.pi * math.sqrt((-MU_EARTH / (2 * e0)) ** 3 / MU_EARTH)
    dt = 0.1
    n = int(period / dt)
    worst_e = worst_h = 0.0
    for k in range(n):
        veh.step(dt, 0.0, 0.0)
        if k % 50 == 0:
            e, h = invariants(veh.state)
            worst_e, worst_h = max(worst_e, abs(e / e0 - 1)), max(worst_h, abs(h / h0 - 1))
    veh.step(period - n * dt, 0.0, 0.0)
    e, h = invariants(veh.state)
    worst_e, worst_h = max(worst_e, abs(e / e0 - 1)), max(worst_h, abs(h / h0 - 1))
    assert worst_e < 1e-8 and worst_h < 1e-8, (worst_e, worst_h)
    assert earth.norm([veh.state[i] - s0[i] for i in range(3)]) < 0.01  # m, after ~41,000 km (measured 4e-6 m)
    assert earth.norm([veh.state[i] - s0[i] for i in range(3, 6)]) < 1e-5  # m/s
    assert veh.state[6] == s0[6] and not veh.impacted
    obs = veh.observe()
    assert obs.thrust == 0.0 and obs.drag == 0.0 and obs.lift == 0.0
    assert obs.perigee_altitude == pytest.approx(H_ORBIT, abs=0.01)


def test_orbit_with_atmosphere_decays():
    """With the paper's density, 400,000 ft is not drag-free: energy decreases monotonically."""
    veh = in_orbit(1.0, VehicleParams())
    e0, _ = invariants(veh.state)
    assert veh.observe().dynamic_pressure / PSF == pytest.approx(0.649, abs=1e-3)  # V_e = V_i - Omega r
    for _ in range(100):
        veh.step(0.1, 0.0, 0.0)
    assert invariants(veh.state)[0] < e0


# -- vertical burn: the rocket equation -------------------------------------------------------
def test_vertical_burn_from_rest_rocket_equation():
    """Omega = 0, no air, theta_T = 90 deg: V = Isp g0 ln(m0/m) - integral g(r) dt (exact for
    thrust along the velocity; the gravity integral uses the simulated radius)."""
    p = VehicleParams(omega=0.0, rho0=0.0)
    veh = Vehicle(p)
    obs = veh.observe()  # at rest on the pad: body axes are defined (degenerate trajectory plane)
    assert obs.v_inertial == 0.0 and math.isfinite(obs.sensed_accel)
    fr = veh._forces(veh.state, 0.5 * math.pi, 1.0)  # thrust straight up, x_b = up at rest
    assert fr.sensed == pytest.approx((p.thrust / p.m0, 0.0), abs=1e-12)
    assert fr.accel == pytest.approx((p.thrust / p.m0 - p.mu / p.r_earth**2, 0.0, 0.0), abs=1e-12)
    dt, n = 0.1, 600
    g_int, h_int = 0.0, 0.0
    g_prev, v_prev = p.mu / p.r_earth**2, 0.0
    for _ in range(n):
        veh.step(dt, 0.5 * math.pi, 1.0)
        o = veh.observe()
        g = p.mu / (p.r_earth + o.altitude) ** 2
        g_int += 0.5 * dt * (g_prev + g)
        h_int += 0.5 * dt * (v_prev + o.v_inertial)
        g_prev, v_prev = g, o.v_inertial
    assert veh.lifted_off and not veh.burned_out
    assert o.mass == pytest.approx(p.m0 - p.thrust / (p.isp * p.g0) * n * dt, rel=1e-12)
    ideal = p.isp * p.g0 * math.log(p.m0 / o.mass)
    assert o.v_inertial == pytest.approx(ideal - g_int, abs=1e-3)  # trapezoid error ~ 1e-5 m/s
    assert o.altitude == pytest.approx(h_int, abs=0.1)  # trapezoid error ~ 0.01 m
    assert o.gamma_inertial == pytest.approx(0.5 * math.pi, abs=1e-6)
    assert abs(veh.state[1]) < 1e-9 and veh.state[2] == 0.0  # on the radial line (cos(pi/2) = 6e-17)
    # small-height check of the numbers: gravity loss within g0 t (1 - 2 h_mean/R)..g0 t
    assert p.mu / p.r_earth**2 * n * dt * (1 - 2 * o.altitude / p.r_earth) < g_int < p.mu / p.r_earth**2 * n * dt


# -- pad hold and impact ----------------------------------------------------------------------
def test_pad_hold_when_thrust_cannot_lift():
    veh = Vehicle(VehicleParams(thrust=0.5 * VehicleParams().m0 * G0))  # T/W = 0.5
    r0 = veh.state[:3]
    for _ in range(10):
        veh.step(0.1, 0.5 * math.pi, 1.0)
    assert not veh.lifted_off
    obs = veh.observe()
    assert obs.altitude == pytest.approx(0.0, abs=1e-6) and obs.v_earth == pytest.approx(0.0, abs=1e-9)
    assert obs.longitude == pytest.approx(0.0, abs=1e-15)  # rides with the Earth
    assert earth.norm([veh.state[i] - r0[i] for i in range(3)]) == pytest.approx(
        R_EARTH * OMEGA_EARTH * 1.0, rel=1e-6)
    assert obs.mass == pytest.approx(veh.params.m0 - veh.params.thrust / (veh.params.isp * G0), rel=1e-12)


def test_ground_impact_freezes_state():
    veh = Vehicle()
    for _ in range(100):
        veh.step(0.1, 1.3, 1.0)
    k = 0
    while not veh.impacted and k < 2000:
        veh.step(0.1, 0.0, 0.0)
        k += 1
    assert veh.impacted
    frozen = list(veh.state)
    obs = veh.observe()
    assert -200.0 < obs.altitude < 0.0  # within one step below the surface
    veh.step(0.1, 0.0, 1.0)
    assert veh.state == frozen
    obs = veh.observe()
    assert all(math.isfinite(getattr(obs, f)) for f in ("altitude", "mach", "dynamic_pressure", "h_dot",
                                                        "gamma_earth", "apogee_altitude", "sensed_accel"))
