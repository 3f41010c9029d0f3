"""Spline profile of the guidance, Eqs. (8)-(12), and its sensitivities, Eqs. (B25)-(B32).

Mathematical properties (end conditions, Hermite form, derivatives and sensitivities against
finite differences), not particular numbers.
"""
from __future__ import annotations

import numpy as np
import pytest

from fmus.common.units import FT
from fmus.guidance.computer import Phase
from fmus.guidance.spline import Profile, Segment
from support.guidance import paper_profile, V0, V1, VF, H1, H1P, HF


# ---------------------------------------------------------------------------------------------
# spline, Eqs. (8)-(12) and B25-B32
# ---------------------------------------------------------------------------------------------
SEGMENTS = [
    Segment(V0, 0.0, 0.0, V1, H1, H1P),  # segment 1 of the paper
    Segment(V1, H1, H1P, VF, HF, 0.0),  # segment 2
    Segment(1000.0, 5_000.0, 30.0, 4_000.0, 40_000.0, -3.0),  # arbitrary, negative end slope
    Segment(-50.0, -20.0, 2.0, 50.0, 300.0, 0.5),
]


@pytest.mark.parametrize("seg", SEGMENTS)
def test_segment_end_conditions(seg: Segment) -> None:
    assert seg.h(seg.v0) == pytest.approx(seg.h0, abs=1e-9 * max(1.0, abs(seg.hf)))
    assert seg.h(seg.vf) == pytest.approx(seg.hf, rel=1e-12, abs=1e-9)
    assert seg.dh(seg.v0) == pytest.approx(seg.hp0, rel=1e-12, abs=1e-12)
    assert seg.dh(seg.vf) == pytest.approx(seg.hpf, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("seg", SEGMENTS)
def test_coefficients_eqs_9_12_reproduce_hermite_form(seg: Segment) -> None:
    """h = a + b x + c x^2 + d x^3, x = V - V_0 (Eq. 8) with a, b, c, d of Eqs. (9)-(12)."""
    a, b, c, d = seg.coefficients
    w = seg.vf - seg.v0
    # Eqs. (9)-(12) written out independently of the implementation
    assert a == seg.h0 and b == seg.hp0
    assert c == pytest.approx((3 * (seg.hf - seg.h0) - w * (2 * seg.hp0 + seg.hpf)) / w**2, rel=1e-14)
    assert d == pytest.approx((w * (seg.hpf + seg.hp0) - 2 * (seg.hf - seg.h0)) / w**3, rel=1e-14)
    v = np.linspace(seg.v0, seg.vf, 41)
    x = v - seg.v0
    scale = max(abs(seg.h0), abs(seg.hf), abs(seg.hp0 * w), abs(seg.hpf * w))
    np.testing.assert_allclose(seg.h(v), a + b * x + c * x**2 + d * x**3, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(seg.dh(v), b + 2 * c * x + 3 * d * x**2, rtol=0, atol=1e-10 * scale / w)
    np.testing.assert_allclose(seg.d2h(v), 2 * c + 6 * d * x, rtol=0, atol=1e-10 * scale / w**2)


@pytest.mark.parametrize("seg", SEGMENTS)
def test_derivatives_against_central_differences(seg: Segment) -> None:
    w = seg.vf - seg.v0
    v = np.linspace(seg.v0 + 0.01 * w, seg.vf - 0.01 * w, 25)
    e = 1e-4 * w
    fd1 = (seg.h(v + e) - seg.h(v - e)) / (2 * e)
    fd2 = (seg.dh(v + e) - seg.dh(v - e)) / (2 * e)
    scale = max(abs(seg.hf - seg.h0) / w, abs(seg.hp0), abs(seg.hpf))
    np.testing.assert_allclose(seg.dh(v), fd1, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(seg.d2h(v), fd2, rtol=0, atol=1e-6 * scale / w)


def test_profile_is_c1_at_the_junction() -> None:
    prof = paper_profile()
    first, second = prof.segments
    assert first.vf == second.v0 == V1
    for method in ("h", "dh"):
        left, right = getattr(first, method)(V1), getattr(second, method)(V1)
        assert left == pytest.approx(right, rel=1e-12, abs=1e-12)
        e = 1e-6 * V1
        below, above = float(getattr(prof, method)(V1 - e)), float(getattr(prof, method)(V1 + e))
        # no jump across V_1: the difference is only the O(e) change of the function itself
        slope = max(abs(first.dh(V1)), abs(first.d2h(V1)), abs(second.d2h(V1))) if method == "dh" else H1P
        assert abs(below - above) <= 2.5 * slope * e
    assert float(prof.h(V1)) == pytest.approx(H1) and float(prof.dh(V1)) == pytest.approx(H1P)
    # h'' generally jumps at the knot: a C1, not C2, spline (Eqs. 8-12 fix only h and h')
    assert first.d2h(V1) != pytest.approx(second.d2h(V1))


def _paper_sensitivities(v: np.ndarray) -> tuple[np.ndarray, ...]:
    """B25-B32 written out; B26, B28, B30, B32 (garbled in the text) derived from Eqs. (8)-(12).

    Segment 1 (V_0 <= V <= V_1), W1 = V_1 - V_0:
        B25 dh/dh1   = (V-V0)^2 (3V1 - 2V - V0) / W1^3                (as printed)
        B26 dh/dh1'  = (V-V1) ((V-V0)/W1)^2                           (derived)
        B27 dh'/dh1  = 6 (V-V0)(V1-V) / W1^3                          (as printed)
        B28 dh'/dh1' = (V-V0)(3V - 2V1 - V0) / W1^2                   (derived; printed W1^1)
    Segment 2 (V_1 <= V <= V_f), W2 = V_f - V_1, x = (V-V1)/W2:
        B29 dh/dh1   = 1 - 3x^2 + 2x^3                                (as printed)
        B30 dh/dh1'  = (V-V1) - 2 W2 x^2 + W2 x^3                     (derived)
        B31 dh'/dh1  = 6/W2 (x^2 - x)                                 (as printed)
        B32 dh'/dh1' = 1 - x (4 - 3x)                                 (derived)
    """
    w1, w2 = V1 - V0, VF - V1
    x = (v - V1) / w2
    seg1 = v <= V1
    b25 = (v - V0) ** 2 * (3 * V1 - 2 * v - V0) / w1**3
    b26 = (v - V1) * ((v - V0) / w1) ** 2
    b27 = 6 * (v - V0) * (V1 - v) / w1**3
    b28 = (v - V0) * (3 * v - 2 * V1 - V0) / w1**2
    b29 = 1 - 3 * x**2 + 2 * x**3
    b30 = (v - V1) - 2 * w2 * x**2 + w2 * x**3
    b31 = 6 / w2 * (x**2 - x)
    b32 = 1 - x * (4 - 3 * x)
    return (np.where(seg1, b25, b29), np.where(seg1, b26, b30), np.where(seg1, b27, b31),
            np.where(seg1, b28, b32))


def test_sensitivities_b25_b32_closed_forms_and_finite_differences() -> None:
    v = np.concatenate([np.linspace(V0, V1, 30), np.linspace(V1, VF, 40)[1:]])
    prof = paper_profile()
    got = prof.sensitivities(v)
    for name, g, ref in zip(("dh/dh1", "dh/dh1'", "dh'/dh1", "dh'/dh1'"), got, _paper_sensitivities(v)):
        np.testing.assert_allclose(g, ref, rtol=1e-10, atol=1e-12, err_msg=name)
    # finite differences of rebuilt profiles (h is linear in h1, h1': central differences exact)
    d1, d2 = 1_000.0, 0.5
    up, dn = paper_profile(h1=H1 + d1), paper_profile(h1=H1 - d1)
    upp, dnp = paper_profile(h1p=H1P + d2), paper_profile(h1p=H1P - d2)
    fd = ((up.h(v) - dn.h(v)) / (2 * d1), (upp.h(v) - dnp.h(v)) / (2 * d2),
          (up.dh(v) - dn.dh(v)) / (2 * d1), (upp.dh(v) - dnp.dh(v)) / (2 * d2))
    for name, g, ref in zip(("dh/dh1", "dh/dh1'", "dh'/dh1", "dh'/dh1'"), got, fd):
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(g, ref, rtol=0, atol=1e-7 * scale, err_msg=name)
    # at the knot: h and h' follow h1, h1' one to one
    s = prof.sensitivities(np.array([V0, V1, VF]))
    np.testing.assert_allclose([a for a in s], [[0, 1, 0], [0, 0, 0], [0, 0, 0], [0, 1, 0]], atol=1e-12)


def test_terminal_start_slope_sensitivity() -> None:
    """The single terminal segment's free slope h*' (Terminal Phase): dh/dh*', dh'/dh*' by FD."""
    v0, h0, hp = 7_900.0 * FT, 200_000.0 * FT, 25.0
    make = lambda s: Profile.single(v0, h0, s, VF, HF, 0.0)  # noqa: E731
    v = np.linspace(v0, VF, 33)
    dh_dhp, dhp_dhp = make(hp).sensitivities_start_slope(v)
    e = 0.1
    np.testing.assert_allclose(dh_dhp, (make(hp + e).h(v) - make(hp - e).h(v)) / (2 * e), atol=1e-6 * (VF - v0))
    np.testing.assert_allclose(dhp_dhp, (make(hp + e).dh(v) - make(hp - e).dh(v)) / (2 * e), atol=1e-9)
