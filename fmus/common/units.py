"""SI unit definitions shared by the FMUs, with the English display units of the paper.

Each unit maps to its SI base-unit exponents (FMI 2.0 <BaseUnit>) and the display units
(name -> factor, offset) such that value_in_display = (value_si - offset) / factor.
"""
from __future__ import annotations

FT = 0.3048  # m
SLUG = 14.59390293720636  # kg
LBF = 4.4482216152605  # N
PSF = LBF / FT**2  # Pa
DEG = 0.017453292519943295  # rad
G0 = 9.80665  # m/s^2

#: unit name -> (SI base exponents, {display unit: factor})
UNITS: dict[str, tuple[dict[str, int], dict[str, float]]] = {
    "1": ({}, {}),
    "s": ({"s": 1}, {}),
    "m": ({"m": 1}, {"ft": FT, "kft": 1000 * FT}),
    "m/s": ({"m": 1, "s": -1}, {"ft/s": FT}),
    "m/s2": ({"m": 1, "s": -2}, {"ft/s2": FT, "g": G0}),
    "kg": ({"kg": 1}, {"slug": SLUG}),
    "kg/s": ({"kg": 1, "s": -1}, {"slug/s": SLUG}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {"lbf": LBF}),
    "Pa": ({"kg": 1, "m": -1, "s": -2}, {"psf": PSF}),
    "rad": ({"rad": 1}, {"deg": DEG}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": DEG}),
    "rad/m": ({"rad": 1, "m": -1}, {"rad/ft": 1 / FT}),
    "m2": ({"m": 2}, {"ft2": FT**2}),
    "kg/m3": ({"kg": 1, "m": -3}, {"slug/ft3": SLUG / FT**3}),
    "1/m": ({"m": -1}, {"1/ft": 1 / FT}),
    "m2/s": ({"m": 2, "s": -1}, {}),
    "m2/s2": ({"m": 2, "s": -2}, {}),
    "m3/s2": ({"m": 3, "s": -2}, {"ft3/s2": FT**3}),
}


def to_display(value_si: float, unit: str, display_unit: str) -> float:
    """Convert an SI value to one of its unit's display units."""
    return value_si / UNITS[unit][1][display_unit]
