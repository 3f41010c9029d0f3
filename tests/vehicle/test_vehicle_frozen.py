"""The Vehicle flies bit for bit as the implementation of commit 8b759b2 (issue 18: a cheaper step,
the same results).

tests/vehicle/fixtures/dynamics_8b759b2.py is that commit's fmus/vehicle/dynamics.py, frozen. Both
are flown side by side with the same controls through pad hold-down, lift-off, the three lift
regimes, burnout and coast (actuated and ideal thrust vector, nominal and dispersed truth model, an
in-flight start at a latitude, an alpha change in flight), and every state and every Observation
field is compared as ``float.hex`` (signed zeros included), after every step.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path

import pytest

from fmus.common.units import DEG, FT
from fmus.vehicle import dynamics
from fmus.vehicle.dynamics import OBSERVATION_VALUES, Observation, Vehicle, VehicleParams

_spec = importlib.util.spec_from_file_location("dynamics_8b759b2", Path(__file__).parent / "fixtures" / "dynamics_8b759b2.py")
frozen = sys.modules.setdefault("dynamics_8b759b2", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(frozen)  # (registered first: its dataclasses look their module up)

CASES = {
    "nominal": {},
    "ideal actuator": {"tvc_ideal": True},
    "dispersed": {"lift_scale": 1.2, "drag_scale": 0.85, "density_scale": 1.08, "density_wave1": 0.1,
                  "density_wave2": -0.05, "wind_speed": 45.0, "isp": 395.0, "thrust": 4.3e6},
    "in flight at a latitude": {"initial_altitude": 20_000.0 * FT, "initial_speed": 900.0,
                                "initial_flight_path_angle": 20.0 * DEG, "latitude0": 0.5, "longitude0": -1.0},
}


def _controls(k: int) -> tuple[float, float]:
    t = 0.1 * k
    theta = 1.4 if t < 15 else 0.9 - 0.004 * (t - 15) + 0.05 * math.sin(0.7 * t)
    return theta, (1.0 if t < 120 else 0.6 + 0.4 * math.cos(0.1 * t) ** 2)


def _hex(value: object) -> object:
    return tuple(float.hex(x) for x in value) if isinstance(value, tuple) else float.hex(float(value))


@pytest.mark.parametrize("case", sorted(CASES))
def test_flies_bit_identical_to_8b759b2(case: str) -> None:
    now = Vehicle(VehicleParams(**CASES[case]))
    then = frozen.Vehicle(frozen.VehicleParams(**CASES[case]))
    phases = set()
    for k in range(3200):
        theta, throttle = _controls(k)
        now.step(0.1, theta, throttle)
        then.step(0.1, theta, throttle)
        if k == 400:
            now.set_alpha(3.0 * DEG)
            then.set_alpha(3.0 * DEG)
        assert [float.hex(x) for x in now.state] == [float.hex(x) for x in then.state], (case, k)
        assert (now.lifted_off, now.burned_out, now.impacted) == (then.lifted_off, then.burned_out, then.impacted)
        a, b = now.observe(), then.observe()
        for f in dataclasses.fields(b):
            assert _hex(getattr(a, f.name)) == _hex(getattr(b, f.name)), (case, k, f.name)
        assert (now.theta_achieved, now.theta_rate) == (then.theta_achieved, then.theta_rate)
        phases.add((now.lifted_off, now.burned_out, 0 if b.mach < 1 else 1 if b.mach < 5 else 2))
        if now.impacted:
            break
    if case != "in flight at a latitude":  # every lift regime flown (and, at nominal thrust, burnout)
        assert {(True, False, 0), (True, False, 1), (True, False, 2)} <= phases, phases
        assert (True, True, 2) in phases or case == "dispersed", phases


@pytest.mark.parametrize("state", [
    [6_378_137.0, 0.0, 0.0, 0.0, 465.1, 0.0, 3e5],  # on the pad: Earth-relative rest (the general form)
    [6_378_137.0 + 1000.0, 0.0, 0.0, 300.0, 0.0, 0.0, 5e4],  # vertical: no trajectory plane
    [6_378_137.0 + 80e3, 0.0, 0.0, 10.0, 7500.0, 100.0, 5e4],  # out of the equatorial plane
    [-3.1e6, -5.5e6, 0.2e6, 5e3, -3e3, 10.0, 100.0],  # negative coordinates, below the burnout mass
    [6_378_137.0 + 400e3, 0.0, 0.0, 0.0, 11_500.0, 0.0, 5e4],  # unbound (no apogee)
])
def test_observation_of_any_state_is_the_frozen_one(state: list[float]) -> None:
    for params in ({}, {"wind_speed": 30.0, "density_wave1": 0.2}, {"omega": 0.0}):
        now, then = Vehicle(VehicleParams(**params)), frozen.Vehicle(frozen.VehicleParams(**params))
        for veh in (now, then):
            veh.state, veh.t, veh._controls, veh.lifted_off = list(state), 123.4, (0.4, 0.8), True
            veh.actuator = None
        a, b = now.observe(), then.observe()
        for f in dataclasses.fields(b):
            assert _hex(getattr(a, f.name)) == _hex(getattr(b, f.name)), (state, params, f.name)


def test_observation_values_are_the_observation_flattened() -> None:
    veh = Vehicle()
    for _ in range(300):
        veh.step(0.1, 1.2, 1.0)
    values = veh.observe_values()
    assert len(values) == len(OBSERVATION_VALUES) == len(dataclasses.fields(Observation)) + 4
    assert Observation.from_values(values) == veh.observe() == veh._observe_general()
    assert Observation.from_values(values).values() == values
    assert dynamics.OBSERVATION_VALUES[1:4] == ("x_i", "y_i", "z_i")
