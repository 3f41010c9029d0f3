"""The fast Vehicle step (issue 18) flies the trajectory of the implementation it replaced, bit for bit.

tests/vehicle/fixtures/vehicle_trajectory_0ffa4e1.json holds states and every Observation field, as
float.hex, of the Vehicle at commit 0ffa4e1 (before the scalar right-hand side), for a pad launch
through all three lift regimes, burnout and coast, and for an in-flight start at a latitude,
with an alpha change in flight. Equality is exact (==), not a tolerance, up to the reference's
burnout: from there the burnout mass is a floor (issue 9, on purpose), which 0ffa4e1 did not have,
and only that floor is checked.
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from fmus.common.units import DEG
from fmus.vehicle import atmosphere
from fmus.vehicle.dynamics import Vehicle, VehicleParams

FIXTURE = json.loads((Path(__file__).parent / "fixtures" / "vehicle_trajectory_0ffa4e1.json").read_text())


def _schedule(k: int) -> tuple[float, float]:
    """The controls the fixture was flown with (its "control" entry)."""
    t = k * 0.1
    return (1.3 if t < 60 else 0.4 - 0.002 * (t - 60)), (1.0 if t < 150 else 0.7)


@pytest.mark.parametrize("case", sorted(FIXTURE["cases"]))
def test_trajectory_bit_identical_to_0ffa4e1(case: str) -> None:
    data = FIXTURE["cases"][case]
    veh = Vehicle(VehicleParams(**{**data["params"], "tvc_ideal": True}))  # 0ffa4e1 had no actuator
    rows = {row["step"]: row for row in data["rows"]}
    compared = 0
    for k in range(max(rows)):
        veh.step(0.1, *_schedule(k))
        if k == 120:
            veh.set_alpha(3.0 * DEG)
        row = rows.get(k + 1)
        if row is None:
            continue
        if row["flags"][1]:  # burned out: 0ffa4e1 let the mass undershoot the burnout mass, now its floor (issue 9)
            floor = veh.params.burnout_mass_ratio * veh.params.m0
            assert float.fromhex(row["state"][6]) < floor and veh.state[6] == floor and veh.burned_out
            compared += 1
            continue
        assert veh.state == [float.fromhex(x) for x in row["state"]], f"{case}: state differs at step {k + 1}"
        obs = veh.observe()
        for f in dataclasses.fields(obs):
            value, expected = getattr(obs, f.name), row["observation"][f.name]
            if isinstance(value, tuple):
                assert value == tuple(float.fromhex(x) for x in expected), (case, k + 1, f.name)
            else:
                assert value == float.fromhex(expected), (case, k + 1, f.name, value, float.fromhex(expected))
        assert [veh.lifted_off, veh.burned_out, veh.impacted] == row["flags"]
        compared += 1
    assert compared == len(rows) >= 40


@pytest.mark.parametrize("state", [
    [6_378_137.0 + 1000.0, 0.0, 0.0, 300.0, 0.0, 0.0, 5e4],  # vertical, no Earth-relative plane
    [6_378_137.0 + 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5e4],  # at rest in inertial space
    [6_378_137.0 + 80e3, 0.0, 0.0, 10.0, 7500.0, 100.0, 5e4],  # hypersonic, out of the equatorial plane
    [6_378_137.0 + 90e3, 0.0, 0.0, 500.0, 7000.0, 0.0, 100.0],  # an RK4 stage below the burnout mass
])
def test_scalar_right_hand_side_equals_the_vector_forces(state: list[float]) -> None:
    """The RK4 stages' scalar acceleration is exactly :meth:`Vehicle._forces` (degenerate axes included)."""
    veh = Vehicle(VehicleParams(omega=0.0) if state[4] == 0.0 else VehicleParams())
    theta, throttle = 0.7, 0.9
    fr = veh._forces(list(state), theta, throttle)
    fast = veh._acceleration(*state, math.cos(theta), math.sin(theta), throttle, theta)
    assert fast == (*fr.accel, fr.mdot)
    assert all(math.isfinite(a) for a in fast)


def test_alpha_change_reaches_the_fast_right_hand_side() -> None:
    veh = Vehicle()
    state = [6_378_137.0 + 30e3, 0.0, 0.0, 200.0, 1200.0, 0.0, 5e4]
    before = veh._acceleration(*state, 1.0, 0.0, 1.0, 0.0)
    veh.set_alpha(5.0 * DEG)
    after = veh._acceleration(*state, 1.0, 0.0, 1.0, 0.0)
    fr = veh._forces(state, 0.0, 1.0)
    assert after == (*fr.accel, fr.mdot) != before


def test_mach_regime_shortcut_matches_the_speed_of_sound_everywhere() -> None:
    """Across the three lift regimes, near both Mach thresholds and at all altitudes, the fast
    right-hand side picks the same C_L as the full Mach computation (results equal exactly)."""
    veh = Vehicle()
    r_earth = veh.params.r_earth
    compared = 0
    for h in (0.0, 5e3, 11e3, 25e3, 50e3, 80e3, 90e3, 150e3):
        a = veh.params.omega * (r_earth + h)  # Earth-relative speed = inertial - this, eastward
        for mach in [0.3, 0.99, 0.9999999, 1.0, 1.0000001, 1.01, 3.0, 4.99, 4.9999999, 5.0, 5.0000001, 5.01, 9.0]:
            ve = mach * atmosphere.speed_of_sound(h)
            state = [r_earth + h, 0.0, 0.0, 30.0, a + ve, 0.0, 5e4]
            fr = veh._forces(state, 0.3, 1.0)
            assert veh._acceleration(*state, math.cos(0.3), math.sin(0.3), 1.0, 0.3) == (*fr.accel, fr.mdot), (h, mach)
            compared += 1
    assert compared == 8 * 13


def test_adapter_get_real_reads_every_output_and_rejects_non_reals() -> None:
    """The adapter's cached get_real path returns what the Observation holds and still names a
    value reference that is not a Real."""
    from pythonfmu import Boolean, Fmi2Causality, Real

    from fmus.vehicle.vehicle_fmu import OUTPUTS, Vehicle as VehicleFmu

    fmu = VehicleFmu(instance_name="speed", resources=None)
    fmu.enter_initialization_mode()
    fmu.exit_initialization_mode()
    fmu.set_real([vr for vr, v in fmu.vars.items() if v.name == "theta_T"], [1.2])
    for _ in range(20):
        fmu.do_step(0.0, 0.1)
    by_name = {v.name: vr for vr, v in fmu.vars.items()}
    outputs = [vr for vr, v in fmu.vars.items() if isinstance(v, Real) and v.causality == Fmi2Causality.output]
    values = dict(zip(outputs, fmu.get_real(outputs)))
    assert values[by_name["h"]] == fmu.model.observe().altitude > 0.0
    assert values[by_name["vy_i"]] == fmu.model.state[4]
    assert set(OUTPUTS) <= {fmu.vars[vr].name for vr in outputs}  # + the actuator's outputs
    flag = next(vr for vr, v in fmu.vars.items() if isinstance(v, Boolean))
    with pytest.raises(TypeError, match=f"valueReference={flag} is not of type Real"):
        fmu.get_real([outputs[0], flag])


def test_fast_right_hand_side_carries_the_truth_dispersions() -> None:
    """Wind, density perturbation and the lift/drag scales act in the RK4 stages' scalar right-hand
    side exactly as in the general one (_forces), so a dispersed run flies the dispersed model."""
    params = VehicleParams(initial_altitude=12_000.0, initial_speed=600.0, initial_flight_path_angle=0.5,
                           lift_scale=1.3, drag_scale=0.8, density_scale=1.1, density_wave1=0.1,
                           density_wave2=-0.05, wind_speed=40.0, tvc_ideal=True)
    veh = Vehicle(params)
    x, y, z, vx, vy, vz, m = veh.state
    theta, throttle = 0.3, 0.9
    fast = veh._acceleration(x, y, z, vx, vy, vz, m, math.cos(theta), math.sin(theta), throttle, theta)
    general = veh._acceleration_general(x, y, z, vx, vy, vz, m, theta, throttle)
    assert fast == pytest.approx(general, rel=1e-12, abs=1e-12)
    nominal = Vehicle(dataclasses.replace(params, lift_scale=1.0, drag_scale=1.0, density_scale=1.0,
                                          density_wave1=0.0, density_wave2=0.0, wind_speed=0.0))
    assert nominal._acceleration(x, y, z, vx, vy, vz, m, math.cos(theta), math.sin(theta), throttle, theta) != fast
