"""Aerodynamics of Appendix C: lift coefficient by Mach regime and the empirical drag law.

Lift (Appendix C), alpha in degrees for the two empirical regimes:
    M < 1:      C_L = 0.035 alpha
    1 <= M < 5: C_L = 0.02 alpha
    M >= 5:     C_L = C_LN + C_L,aft + C_LW (nose, cylindrical aft body, wing; no interference)
The hypersonic build-up method of the paper's Ref. 9 is not available; we use Newtonian
impact theory (our documented choice, docs/vehicle.md):
    nose cone, semivertex delta:  C_N = cos^2(delta) sin(2 alpha) * Cp_max/2   (on base area)
                                  C_A = (2 sin^2 delta + sin^2 alpha (1 - 3 sin^2 delta)) * Cp_max/2
    aft cylinder, cross-flow:     C_N = (2/3) Cp_max sin^2 alpha              (on planform l*d)
    flat-plate wing, windward:    C_N = Cp_max sin^2 alpha                     (on S_W)
and C_L = C_N cos(alpha) - C_A sin(alpha) per component, referred to S_W.
Drag (Appendix C): D = q C1 (m0/C2)^(1/2), independent of alpha and Mach.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import DRAG_C1, DRAG_C2

SUBSONIC_CL_PER_DEG = 0.035
SUPERSONIC_CL_PER_DEG = 0.02


@dataclass(frozen=True)
class AeroGeometry:
    """Reference area and body geometry (SI) of the generic winged booster."""

    wing_area: float  # S_W, m^2
    body_diameter: float  # m
    body_length: float  # cylindrical aft body length, m
    nose_semivertex: float  # delta, rad
    newtonian_cp_max: float = 2.0  # 2 = classic Newtonian; ~1.84 = modified Newtonian at M -> inf

    def validate(self) -> None:
        """Raise ValueError naming the first non-physical field."""
        for name in ("wing_area", "body_diameter", "body_length"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} = {value!r} must be finite and >= 0")
        if self.wing_area <= 0.0:
            raise ValueError(f"wing_area = {self.wing_area!r} must be > 0 (lift is referred to it)")
        if not (0.0 < self.nose_semivertex < math.pi / 2):
            raise ValueError(f"nose_semivertex = {self.nose_semivertex!r} rad must be in (0, pi/2)")
        if not (0.0 < self.newtonian_cp_max <= 2.0):
            raise ValueError(f"newtonian_cp_max = {self.newtonian_cp_max!r} must be in (0, 2]")


def hypersonic_lift_coefficient(alpha: float, geo: AeroGeometry) -> float:
    """Newtonian build-up C_LN + C_L,aft + C_LW referred to S_W (Appendix C, M > 5)."""
    k = geo.newtonian_cp_max / 2.0
    sa, ca = math.sin(alpha), math.cos(alpha)
    sign = 1.0 if alpha >= 0.0 else -1.0  # impact theory: only the windward side loads
    sd2 = math.sin(geo.nose_semivertex) ** 2
    cn_nose = k * math.cos(geo.nose_semivertex) ** 2 * math.sin(2.0 * alpha)
    ca_nose = k * (2.0 * sd2 + sa**2 * (1.0 - 3.0 * sd2))
    base_area = math.pi * geo.body_diameter**2 / 4.0
    cl_nose = (cn_nose * ca - ca_nose * sa) * base_area / geo.wing_area
    # the cone's zero-alpha axial force is drag, already in the empirical drag law: keep only
    # the alpha-dependent lift part so that C_L(0) = 0
    cl_nose += k * 2.0 * sd2 * sa * base_area / geo.wing_area
    cn_body = sign * (2.0 / 3.0) * geo.newtonian_cp_max * sa**2
    cl_body = cn_body * ca * geo.body_length * geo.body_diameter / geo.wing_area
    cn_wing = sign * geo.newtonian_cp_max * sa**2
    cl_wing = cn_wing * ca
    return cl_nose + cl_body + cl_wing


def lift_coefficient(mach: float, alpha: float, geo: AeroGeometry) -> float:
    """C_L by regime (Appendix C); alpha in rad."""
    if mach < 1.0:
        return SUBSONIC_CL_PER_DEG * math.degrees(alpha)
    if mach < 5.0:
        return SUPERSONIC_CL_PER_DEG * math.degrees(alpha)
    return hypersonic_lift_coefficient(alpha, geo)


def lift_coefficient_array(mach: np.ndarray, alpha: float, geo: AeroGeometry) -> np.ndarray:
    """Vectorised :func:`lift_coefficient` over Mach numbers."""
    alpha_deg = math.degrees(alpha)
    return np.where(
        mach < 1.0,
        SUBSONIC_CL_PER_DEG * alpha_deg,
        np.where(mach < 5.0, SUPERSONIC_CL_PER_DEG * alpha_deg, hypersonic_lift_coefficient(alpha, geo)),
    )


def drag_area(m0: float, c1: float = DRAG_C1, c2: float = DRAG_C2) -> float:
    """C1 (m0/C2)^(1/2): the drag area of Appendix C (m^2), so that D = q * drag_area."""
    return c1 * math.sqrt(m0 / c2)
