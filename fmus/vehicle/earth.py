"""Rotating spherical Earth: inverse-square gravity and the frames of Appendix A.

Frames (Appendix A): inertial x_i y_i z_i (Earth-centred, z_i along the spin axis, fixed in
space); Earth-fixed x_e y_e z_e (coincides with the inertial frame at t = 0 and rotates with
Omega about z); navigational x_n y_n z_n at the sub-vehicle point (x_n north, y_n east, z_n
towards the centre); body x_b y_b z_b (x_b along the inertial velocity, z_b in the plane of
symmetry, here the trajectory plane, pointing "down").
"""
from __future__ import annotations

import math
from typing import Sequence

Vec = tuple[float, float, float]


def dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Sequence[float], b: Sequence[float]) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Sequence[float]) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def unit(a: Sequence[float]) -> Vec:
    n = norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def gravity_acceleration(r: Sequence[float], mu: float) -> Vec:
    """Inverse-square gravity -mu r/|r|^3 (the paper's 'inverse square gravity field')."""
    rn = norm(r)
    k = -mu / (rn * rn * rn)
    return (k * r[0], k * r[1], k * r[2])


def earth_rate_cross(r: Sequence[float], omega: float) -> Vec:
    """Omega x r for Omega = (0, 0, omega): the velocity of the Earth's surface at r."""
    return (-omega * r[1], omega * r[0], 0.0)


def inertial_to_earth_matrix(t: float, omega: float) -> tuple[Vec, Vec, Vec]:
    """C_i^e: rotation by -Omega t about z (the frames coincide at t = 0, Appendix A)."""
    c, s = math.cos(omega * t), math.sin(omega * t)
    return ((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0))


def matvec(m: tuple[Vec, Vec, Vec], v: Sequence[float]) -> Vec:
    return (dot(m[0], v), dot(m[1], v), dot(m[2], v))


def transpose(m: tuple[Vec, Vec, Vec]) -> tuple[Vec, Vec, Vec]:
    return ((m[0][0], m[1][0], m[2][0]), (m[0][1], m[1][1], m[2][1]), (m[0][2], m[1][2], m[2][2]))


def latitude_longitude(r_earth_fixed: Sequence[float]) -> tuple[float, float]:
    """Geocentric latitude asin(z_e/|R|) and longitude of an Earth-fixed position (Appendix A).

    The paper's L_0 = asin(y_e/(|R| cos lambda)) is ambiguous beyond +-90 deg; atan2 is the
    same angle without the ambiguity.
    """
    rn = norm(r_earth_fixed)
    return math.asin(max(-1.0, min(1.0, r_earth_fixed[2] / rn))), math.atan2(r_earth_fixed[1], r_earth_fixed[0])


def earth_to_navigation_matrix(lat: float, lon: float) -> tuple[Vec, Vec, Vec]:
    """C_e^n: rows are the north, east, down unit vectors of the navigational frame in Earth axes."""
    sl, cl = math.sin(lat), math.cos(lat)
    so, co = math.sin(lon), math.cos(lon)
    north = (-sl * co, -sl * so, cl)
    east = (-so, co, 0.0)
    down = (-cl * co, -cl * so, -sl)
    return (north, east, down)


def position_on_surface(lat: float, lon: float, radius: float) -> Vec:
    """Earth-fixed (= inertial at t = 0) position of a point at geocentric lat/lon."""
    return (radius * math.cos(lat) * math.cos(lon), radius * math.cos(lat) * math.sin(lon), radius * math.sin(lat))


def body_axes(r: Sequence[float], v: Sequence[float]) -> tuple[Vec, Vec, Vec]:
    """Body axes x_b, y_b, z_b in inertial coordinates: C_b^i columns (Eq. 6).

    x_b along the inertial velocity, z_b normal to it in the trajectory plane (r, v) pointing
    towards the Earth, y_b completing the right-handed set (the right wing for eastward flight).
    Where the trajectory plane is undefined (v = 0 or v parallel to r: at rest or in vertical
    flight without Earth rotation) the plane of r and the local east is used, and x_b = up if v = 0.
    """
    rv = cross(r, v)
    if norm(rv) > 1e-14 * norm(r) * norm(v):
        xb = unit(v)
        n = unit(rv)  # trajectory-plane normal
    else:
        east = cross((0.0, 0.0, 1.0), r)
        n = unit(cross(r, east if norm(east) > 0.0 else (0.0, 1.0, 0.0)))
        xb = unit(v) if norm(v) > 0.0 else unit(r)
    zb = cross(n, xb)
    yb = cross(zb, xb)
    return xb, yb, zb


def orbit_apsides(r: Sequence[float], v: Sequence[float], mu: float) -> tuple[float, float, float]:
    """Radii of apogee and perigee and the eccentricity of the osculating Kepler orbit.

    An unbound orbit (e >= 1) has no apogee: +inf is returned for it.
    """
    rn = norm(r)
    energy = 0.5 * dot(v, v) - mu / rn
    hvec = cross(r, v)
    h2 = dot(hvec, hvec)
    e = math.sqrt(max(0.0, 1.0 + 2.0 * energy * h2 / (mu * mu)))
    r_perigee = h2 / (mu * (1.0 + e))
    r_apogee = h2 / (mu * (1.0 - e)) if e < 1.0 else math.inf
    return r_apogee, r_perigee, e
