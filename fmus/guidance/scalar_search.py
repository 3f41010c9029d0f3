"""Bounded minimisation of a scalar function of one variable, without scipy.

The default guidance needs one bounded scalar search (the free terminal slope h*',
:func:`fmus.guidance.payload.optimise_terminal_slope`); the FMUs need only numpy at run time, so
this is the classic golden-section search with parabolic interpolation of Forsythe, Malcolm and
Moler ("fmin", after Brent's *Algorithms for Minimization without Derivatives*, ch. 5). The
arithmetic follows the same sequence as scipy's ``minimize_scalar(method="bounded")`` so both
return the same point for the same function, bounds and ``xatol`` (``tests/guidance/test_scalar_search.py``
compares them when scipy is installed).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

_SQRT_EPS = math.sqrt(2.2e-16)
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))  # 1 - 1/phi: the golden-section fraction


@dataclass(frozen=True)
class ScalarMinimum:
    x: float
    fun: float
    evaluations: int
    converged: bool  # False: the evaluation budget ran out first


def _sign(value: float) -> float:
    """+1 for value >= 0 (0 counts as positive), -1 below."""
    return -1.0 if value < 0.0 else 1.0


def minimise_bounded(f: Callable[[float], float], lower: float, upper: float, xatol: float = 1e-5,
                     max_evaluations: int = 500) -> ScalarMinimum:
    """Local minimum of ``f`` on ``[lower, upper]`` to ``xatol`` (absolute) plus a relative sqrt(eps)."""
    if not (math.isfinite(lower) and math.isfinite(upper)) or lower > upper:
        raise ValueError(f"bounds ({lower!r}, {upper!r}) must be finite with lower <= upper")
    a, b = lower, upper
    # best point so far (x, fx), second best (w, fw), previous second best (v, fv)
    v = w = x = a + _GOLDEN * (b - a)
    fx = f(x)
    fv = fw = fx
    evaluations = 1
    step = last_step = 0.0  # the step taken, and the one before (Brent's d and e)
    mid = 0.5 * (a + b)
    tol1 = _SQRT_EPS * abs(x) + xatol / 3.0
    tol2 = 2.0 * tol1
    converged = True
    while abs(x - mid) > tol2 - 0.5 * (b - a):
        use_golden = True
        if abs(last_step) > tol1:  # try a parabola through x, w, v
            use_golden = False
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            older = last_step
            last_step = step
            if abs(p) < abs(0.5 * q * older) and q * (a - x) < p < q * (b - x):
                step = (p + 0.0) / q
                if (x + step - a) < tol2 or (b - (x + step)) < tol2:
                    step = tol1 * (_sign(mid - x) if mid != x else 1.0)
            else:
                use_golden = True
        if use_golden:  # golden section into the larger part
            last_step = (a - x) if x >= mid else (b - x)
            step = _GOLDEN * last_step
        u = x + _sign(step) * max(abs(step), tol1)
        fu = f(u)
        evaluations += 1
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv = w, fw
            w, fw = x, fx
            x, fx = u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv = w, fw
                w, fw = u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
        mid = 0.5 * (a + b)
        tol1 = _SQRT_EPS * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol1
        if evaluations >= max_evaluations:
            converged = False
            break
    return ScalarMinimum(x, fx, evaluations, converged and not (math.isnan(x) or math.isnan(fx)))
