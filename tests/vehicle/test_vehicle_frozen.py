"""The Vehicle flies bit for bit as the implementation of commit 8b759b2 (issue 18: a cheaper step,
the same results).

tests/vehicle/fixtures/vehicle_8b759b2.json is what that commit's fmus/vehicle/dynamics.py flew with
the same controls through pad hold-down, lift-off, the three lift regimes, burnout and coast
(actuated and ideal thrust vector, nominal and dispersed truth model, an in-flight start at a
latitude, an alpha change in flight), and what it observed at single states: every state and every
Observation field as ``float.hex`` (signed zeros included), after every step (a digest of all steps,
and every CHECKPOINT-th step in full). Re-record from another commit's module with
``git show REV:fmus/vehicle/dynamics.py > /tmp/old.py && python tests/vehicle/test_vehicle_frozen.py
--record /tmp/old.py``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import math
import sys
from pathlib import Path
from typing import Any, Iterator

import pytest

from fmus.common.units import DEG, FT
from fmus.vehicle import dynamics
from fmus.vehicle.dynamics import OBSERVATION_VALUES, Observation, Vehicle, VehicleParams

CASES = {
    "nominal": {},
    "ideal actuator": {"tvc_ideal": True},
    "dispersed": {"lift_scale": 1.2, "drag_scale": 0.85, "density_scale": 1.08, "density_wave1": 0.1,
                  "density_wave2": -0.05, "wind_speed": 45.0, "isp": 395.0, "thrust": 4.3e6},
    "in flight at a latitude": {"initial_altitude": 20_000.0 * FT, "initial_speed": 900.0,
                                "initial_flight_path_angle": 20.0 * DEG, "latitude0": 0.5, "longitude0": -1.0},
}


STATES = [
    [6_378_137.0, 0.0, 0.0, 0.0, 465.1, 0.0, 3e5],  # on the pad: Earth-relative rest (the general form)
    [6_378_137.0 + 1000.0, 0.0, 0.0, 300.0, 0.0, 0.0, 5e4],  # vertical: no trajectory plane
    [6_378_137.0 + 80e3, 0.0, 0.0, 10.0, 7500.0, 100.0, 5e4],  # out of the equatorial plane
    [-3.1e6, -5.5e6, 0.2e6, 5e3, -3e3, 10.0, 100.0],  # negative coordinates, below the burnout mass
    [6_378_137.0 + 400e3, 0.0, 0.0, 0.0, 11_500.0, 0.0, 5e4],  # unbound (no apogee)
]
STATE_PARAMS = ({}, {"wind_speed": 30.0, "density_wave1": 0.2}, {"omega": 0.0})
#: every step's state and Observation of each case and each single state below, as flown by the
#: dynamics.py of commit 8b759b2 (written by ``python tests/vehicle/test_vehicle_frozen.py --record
#: OLD_DYNAMICS.py``): a digest of the exact values, and every CHECKPOINT-th step's values to say what moved
RECORDED = Path(__file__).parent / "fixtures" / "vehicle_8b759b2.json"
CHECKPOINT = 250


def _controls(k: int) -> tuple[float, float]:
    t = 0.1 * k
    theta = 1.4 if t < 15 else 0.9 - 0.004 * (t - 15) + 0.05 * math.sin(0.7 * t)
    return theta, (1.0 if t < 120 else 0.6 + 0.4 * math.cos(0.1 * t) ** 2)


def _hex(value: object) -> object:
    return [float.hex(x) for x in value] if isinstance(value, tuple) else float.hex(float(value))


def _observed(veh: Any) -> dict[str, Any]:
    """Everything the step leaves, exactly (``float.hex``, signed zeros included)."""
    obs = veh.observe()
    return {"state": [float.hex(x) for x in veh.state],
            "flags": [veh.lifted_off, veh.burned_out, veh.impacted],
            "observation": {f.name: _hex(getattr(obs, f.name)) for f in dataclasses.fields(obs)},
            "actuator": [_hex(veh.theta_achieved), _hex(veh.theta_rate)], "mach": obs.mach}


def fly(module: Any, case: str) -> Iterator[dict[str, Any]]:
    """The flight of ``case`` with ``module``'s Vehicle: what each step leaves."""
    veh = module.Vehicle(module.VehicleParams(**CASES[case]))
    for k in range(3200):
        veh.step(0.1, *_controls(k))
        if k == 400:
            veh.set_alpha(3.0 * DEG)
        yield _observed(veh)
        if veh.impacted:
            break


def single_states(module: Any) -> Iterator[dict[str, Any]]:
    for state in STATES:
        for params in STATE_PARAMS:
            veh = module.Vehicle(module.VehicleParams(**params))
            veh.state, veh.t, veh._controls, veh.lifted_off = list(state), 123.4, (0.4, 0.8), True
            veh.actuator = None
            yield _observed(veh)


def _digest(steps: list[dict[str, Any]]) -> str:
    return hashlib.sha256(json.dumps(steps, sort_keys=True).encode()).hexdigest()


def record(module: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"cases": {}}
    for case in sorted(CASES):
        steps = list(fly(module, case))
        out["cases"][case] = {"steps": len(steps), "sha256": _digest(steps),
                              "checkpoints": {str(k): steps[k] for k in range(0, len(steps), CHECKPOINT)}}
    states = list(single_states(module))
    out["single states"] = {"sha256": _digest(states), "values": states}
    return out


@pytest.fixture(scope="module")
def recorded() -> dict[str, Any]:
    return json.loads(RECORDED.read_text())


@pytest.mark.parametrize("case", sorted(CASES))
def test_flies_bit_identical_to_8b759b2(case: str, recorded: dict[str, Any]) -> None:
    ref = recorded["cases"][case]
    steps = list(fly(dynamics, case))
    for k, values in ref["checkpoints"].items():  # first: which value moved, if one did
        assert steps[int(k)] == values, (case, k)
    assert len(steps) == ref["steps"] and _digest(steps) == ref["sha256"], case
    phases = {(s["flags"][0], s["flags"][1], 0 if s["mach"] < 1 else 1 if s["mach"] < 5 else 2) for s in steps}
    if case != "in flight at a latitude":  # every lift regime flown (and, at nominal thrust, burnout)
        assert {(True, False, 0), (True, False, 1), (True, False, 2)} <= phases, phases
        assert (True, True, 2) in phases or case == "dispersed", phases


def test_observation_of_any_state_is_the_recorded_one(recorded: dict[str, Any]) -> None:
    ref = recorded["single states"]
    states = list(single_states(dynamics))
    assert states == ref["values"]
    assert _digest(states) == ref["sha256"]


def test_observation_values_are_the_observation_flattened() -> None:
    veh = Vehicle()
    for _ in range(300):
        veh.step(0.1, 1.2, 1.0)
    values = veh.observe_values()
    assert len(values) == len(OBSERVATION_VALUES) == len(dataclasses.fields(Observation)) + 4
    assert Observation.from_values(values) == veh.observe() == veh._observe_general()
    assert Observation.from_values(values).values() == values
    assert dynamics.OBSERVATION_VALUES[1:4] == ("x_i", "y_i", "z_i")


if __name__ == "__main__":  # python tests/vehicle/test_vehicle_frozen.py --record OLD_DYNAMICS.py
    assert sys.argv[1:2] == ["--record"] and len(sys.argv) == 3, __doc__
    # a module of the package fmus.vehicle, so that its relative imports find the sibling modules
    spec = importlib.util.spec_from_file_location("fmus.vehicle.dynamics_recorded", sys.argv[2])
    old = sys.modules.setdefault("fmus.vehicle.dynamics_recorded", importlib.util.module_from_spec(spec))
    spec.loader.exec_module(old)  # (registered first: its dataclasses look their module up)
    RECORDED.write_text(json.dumps(record(old), indent=1, sort_keys=True) + "\n")
