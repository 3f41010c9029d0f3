"""Units as SI base-unit exponents plus an affine map to SI (FMI 2.0 / SSP 1.0 ``BaseUnit``).

``value_si = factor * value + offset``.  Two units are compatible when their exponents match;
:func:`conversion` gives the affine map between compatible units.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Optional

#: the exponent attributes of a BaseUnit, in FMI/SSP order
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A named unit: exponents of the SI base units and the affine map to SI."""

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self) -> str:
        """Human readable dimension, e.g. ``kg.m.s-2`` (``1`` when dimensionless)."""
        parts = [b if e == 1 else f"{b}{e}" for b, e in zip(BASE_UNITS, self.exponents) if e]
        return ".".join(parts) or "1"


def unit_from_attributes(name: str, attrs: Optional[Mapping[str, Any]]) -> Unit:
    """Build a :class:`Unit` from BaseUnit attributes (strings or numbers; missing ones default)."""
    attrs = attrs or {}
    exps = tuple(int(attrs.get(b, 0) or 0) for b in BASE_UNITS)
    return Unit(name, exps, float(attrs.get("factor", 1.0) or 1.0), float(attrs.get("offset", 0.0) or 0.0))


def unit_from_fmpy(unit: Any) -> Unit:
    """Convert an ``fmpy.model_description.Unit`` (baseUnit may be None: dimensionless, factor 1)."""
    base = unit.baseUnit
    if base is None:
        return Unit(unit.name)
    return unit_from_attributes(unit.name, {b: getattr(base, b) for b in BASE_UNITS + ("factor", "offset")})


def compatible(a: Unit, b: Unit) -> bool:
    """True when ``a`` and ``b`` measure the same quantity (same base-unit exponents)."""
    return a.exponents == b.exponents


def conversion(source: Unit, target: Unit) -> tuple[float, float]:
    """``(factor, offset)`` such that ``value_target = factor * value_source + offset``."""
    if not compatible(source, target):
        raise ValueError(f"cannot convert {source.name!r} [{source.dimension()}] to {target.name!r} [{target.dimension()}]")
    if source.factor == target.factor and source.offset == target.offset:
        return 1.0, 0.0
    return source.factor / target.factor, (source.offset - target.offset) / target.factor
