"""Shared by the guidance unit tests: the on-board model as Guidance.fmu builds it, the pad state, and a
two-segment profile in the paper's shape."""
from __future__ import annotations

import dataclasses
import math

from fmus.common.units import FT
from fmus.guidance.computer import Navigation
from fmus.guidance.flight_model import OnboardModel
from fmus.guidance.spline import Profile
from fmus.vehicle.dynamics import VehicleParams


def onboard_model(params: VehicleParams | None = None, **changes) -> OnboardModel:
    """The on-board model exactly as Guidance.fmu builds it from the vehicle parameters."""
    p = params or VehicleParams()
    model = OnboardModel.from_vehicle(p)
    return dataclasses.replace(model, **changes) if changes else model


def pad_navigation(model: OnboardModel, **changes) -> Navigation:
    """On the pad: V_i = V_0 (Earth's rotation), at rest relative to the Earth."""
    nav = Navigation(t=0.0, h=0.0, v_i=model.v_surface, gamma_i=0.0, v_e=0.0, gamma_e=math.pi / 2,
                     mass=model.m0, q=0.0, h_dot=0.0, v_dot=0.0)
    return dataclasses.replace(nav, **changes)


#: a two-segment profile in the paper's shape (SI): V_0 -> V_1 = 5500 ft/s -> V_f = 26000 ft/s
V0, V1, VF = 1520.0 * FT, 5500.0 * FT, 26000.0 * FT
H1, H1P, HF = 160_000.0 * FT, 12.0, 400_000.0 * FT


def paper_profile(h1: float = H1, h1p: float = H1P, h0: float = 0.0, hp0: float = 0.0) -> Profile:
    return Profile.two_segment(V0, h0, hp0, V1, h1, h1p, VF, HF, 0.0)
