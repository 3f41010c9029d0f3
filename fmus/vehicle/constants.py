"""Physical constants of the paper's world, in SI (the paper's English values converted).

Values the paper states are cited; values it does not state are this project's documented
choices (docs/vehicle.md).
"""
from __future__ import annotations

from ..common.units import DEG, FT, G0, LBF, PSF, SLUG  # noqa: F401  (re-exported)

OMEGA_EARTH = 0.7272e-4  # rad/s, the paper ("Optimal Ascent Profile")
R_EARTH = 6_378_137.0  # m, WGS-84 equatorial radius (paper: spherical Earth, radius not given)
MU_EARTH = 3.986004418e14  # m^3/s^2, EGM-96/WGS-84 gravitational parameter
RHO0 = 0.0023769 * SLUG / FT**3  # kg/m^3, sea-level density of the exponential model
BETA = -0.0000347 / FT  # 1/m, paper: beta = -0.0000347 per ft
DRAG_C1 = 542.61 * FT**2  # m^2, Appendix C constant C1 (ft^2 in the paper's units)
DRAG_C2 = 57_772.0 * SLUG  # kg, Appendix C constant C2 (slug in the paper's units)
