"""Control law: theta_T along a profile (Eqs. 17-18) and the PD correction (Eq. 26).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.common.units import FT
from fmus.guidance import control
from fmus.guidance.computer import GuidanceSettings
from fmus.guidance.flight_model import OnboardModel, quasi_steady
from support.guidance import paper_profile


@pytest.mark.parametrize("v_ft,mass_ratio", [(1_525.0, 1.0), (1_600.0, 1.0), (1_800.0, 0.95), (2_000.0, 0.9),
                                             (4_000.0, 0.6), (5_500.0, 0.45), (9_000.0, 0.3), (15_000.0, 0.2),
                                             (24_000.0, 0.12)])
def test_profile_command_agrees_with_quasi_steady_with_hpp(model: OnboardModel, v_ft, mass_ratio) -> None:
    """Eqs. (17)-(18) (scalar, control.py) and Eqs. (13)-(16) (vectorised, flight_model.py) are
    the same equations: at the same point they give the same theta_T and Vdot.

    Regression: near lift-off (h' ~ 0, h'' large) the normal-acceleration term h'' Vdot^2 makes
    dF/dVdot < -1 and the former damped fixed-point iteration cycled: "no solution" at 1525 and
    1600 ft/s (the guidance held theta_max instead of ~71 deg), a wrong theta_T = 88 deg reported
    as ok at 1800 ft/s, 0.02 deg off at 4000 ft/s, no solution at 5500 ft/s."""
    prof = paper_profile()
    v, m = v_ft * FT, mass_ratio * model.m0
    h, hp, hpp = float(prof.h(v)), float(prof.dh(v)), float(prof.d2h(v))
    cmd = control.profile_command(model, v, h, hp, hpp, m, model.thrust)
    fc = quasi_steady(model, np.array([v]), np.array([h]), np.array([hp]), np.array([m]), model.thrust,
                      hpp=np.array([hpp]))
    assert cmd.ok == bool(fc.feasible[0])
    if cmd.ok:
        assert cmd.theta_t == pytest.approx(float(fc.theta_t[0]), abs=1e-6)
        assert cmd.vdot == pytest.approx(float(fc.vdot[0]), rel=1e-6)
        assert math.sin(float(fc.gamma_i[0])) == pytest.approx(hp * cmd.vdot / v, rel=1e-6)


def test_pd_correction_eq26() -> None:
    s = GuidanceSettings()
    assert control.pd_correction(s.k1, s.k2, 1000.0, 1000.0, 3.0, 3.0) == 0.0
    # 1,000 ft too high with the paper's K1 = -5e-5 rad/ft: -0.05 rad (pitch down)
    assert control.pd_correction(s.k1, s.k2, 1000.0 * FT, 0.0, 0.0, 0.0) == pytest.approx(-0.05)
    assert control.pd_correction(s.k1, s.k2, 0.0, 0.0, 2.0, 1.0) == pytest.approx(-0.175)
