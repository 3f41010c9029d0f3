"""The Vehicle's dispersion parameters (docs/montecarlo.md): density perturbation, wind jet, C_L/C_D
scales; their physics, their checks, and that Vehicle.fmu takes them from an SSP binding/override."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from fmus.vehicle import atmosphere
from fmus.vehicle.constants import FT
from fmus.vehicle.dynamics import Vehicle, VehicleParams

#: in flight at 30,000 ft, 2,000 ft/s inertial, heading east (inside the wind jet and the density layer)
IN_FLIGHT = VehicleParams(initial_altitude=30_000 * FT, initial_speed=2_000 * FT, initial_flight_path_angle=0.3)


def observe(**changes):
    return Vehicle(replace(IN_FLIGHT, **changes)).observe()


def test_density_factor_shapes_vanish_smoothly_at_the_ends():
    top = 60_000.0
    for h in (-10.0, 0.0, top, top + 1.0, 1e6):
        assert atmosphere.density_factor(h, 1.07, 0.3, -0.2, top) == 1.07
    eps = 1e-3
    for h in (eps, top - eps):  # zero slope at both ends: the perturbation is ~ (distance)^2
        assert abs(atmosphere.density_factor(h, 1.0, 0.3, -0.2, top) - 1.0) < 1e-12
    assert atmosphere.density_factor(top / 2, 1.0, 0.3, 0.0, top) == pytest.approx(1.3)
    lo, hi = (atmosphere.density_factor(h, 1.0, 0.0, 0.2, top) for h in (top / 4, 3 * top / 4))
    assert lo > 1.0 > hi and lo - 1.0 == pytest.approx(1.0 - hi)  # b2: opposite signs below/above mid-layer


def test_wind_jet_profile():
    assert atmosphere.wind_speed_at(12_000.0, 40.0, 12_000.0, 5_000.0) == 40.0
    assert atmosphere.wind_speed_at(17_000.0, 40.0, 12_000.0, 5_000.0) == pytest.approx(40.0 / math.e)
    assert atmosphere.wind_speed_at(7_000.0, 40.0, 12_000.0, 5_000.0) == pytest.approx(40.0 / math.e)
    assert atmosphere.wind_speed_at(12_000.0, 0.0, 12_000.0, 5_000.0) == 0.0


def test_density_scale_and_perturbation_move_q_not_the_state():
    nominal = observe()
    scaled = observe(density_scale=1.1)
    assert scaled.dynamic_pressure == pytest.approx(1.1 * nominal.dynamic_pressure, rel=1e-12)
    assert scaled.v_earth == nominal.v_earth and scaled.altitude == nominal.altitude
    top = 60_000.0
    factor = atmosphere.density_factor(nominal.altitude, 1.0, 0.2, 0.1, top)
    waved = observe(density_wave1=0.2, density_wave2=0.1, density_wave_top=top)
    assert waved.dynamic_pressure == pytest.approx(factor * nominal.dynamic_pressure, rel=1e-12)


def test_tail_wind_lowers_the_airspeed_by_the_wind():
    nominal = observe()
    w = 30.0
    windy = observe(wind_speed=w, wind_altitude=nominal.altitude, wind_width=5_000.0)
    # nearly horizontal eastward flight: the along-track airspeed drops by w, the climb rate stays
    vx = nominal.v_earth * math.cos(nominal.gamma_earth)
    vz = nominal.v_earth * math.sin(nominal.gamma_earth)
    airspeed = math.hypot(vx - w, vz)
    assert windy.dynamic_pressure == pytest.approx(nominal.dynamic_pressure * (airspeed / nominal.v_earth) ** 2,
                                                   rel=1e-6)
    assert windy.v_earth == nominal.v_earth  # V_e stays relative to the ground
    head = observe(wind_speed=-w, wind_altitude=nominal.altitude, wind_width=5_000.0)
    assert head.dynamic_pressure > nominal.dynamic_pressure > windy.dynamic_pressure


def test_lift_and_drag_scales():
    nominal = observe()
    assert observe(lift_scale=0.0).lift == 0.0
    assert observe(lift_scale=1.2).lift == pytest.approx(1.2 * nominal.lift, rel=1e-12)
    assert observe(drag_scale=2.0).drag == pytest.approx(2.0 * nominal.drag, rel=1e-12)


def test_defaults_are_the_nominal_model():
    p = VehicleParams()
    assert (p.lift_scale, p.drag_scale, p.density_scale, p.density_wave1, p.density_wave2, p.wind_speed) == \
        (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    a, b = Vehicle(IN_FLIGHT), Vehicle(replace(IN_FLIGHT, wind_altitude=1.0, density_wave_top=1.0))
    for _ in range(20):  # shape parameters without amplitude change nothing, bit for bit
        a.step(0.1, 0.2, 1.0)
        b.step(0.1, 0.2, 1.0)
    assert a.state == b.state


@pytest.mark.parametrize("changes, name", [({"density_scale": 0.0}, "density_scale"),
                                           ({"wind_width": -1.0}, "wind_width"),
                                           ({"drag_scale": -0.1}, "drag_scale"),
                                           ({"density_wave1": 0.6, "density_wave2": -0.5}, "density_wave1")])
def test_non_physical_values_are_rejected(changes, name):
    with pytest.raises(ValueError, match=name):
        VehicleParams(**changes).validate()


def test_vehicle_fmu_takes_them_through_the_ssp(build_dir: Path):
    """Vehicle.fmu declares them (bound in vehicle_truth.ssv) and an override changes the flight."""
    import orchestrator

    ssp = build_dir / "BoostAscent-CGuidance.ssp"
    system = orchestrator.load(ssp)
    try:
        from boostsim import mission

        params = mission.used_parameters(system)
    finally:
        system.close()
    for name in ("lift_scale", "drag_scale", "density_scale", "density_wave1", "density_wave2", "density_wave_top",
                 "wind_speed", "wind_altitude", "wind_width"):
        assert params[f"Vehicle.{name}"] == getattr(VehicleParams(), name)
    nominal = orchestrator.run(ssp, stop_time=40.0, progress=False)
    denser = orchestrator.run(ssp, stop_time=40.0, progress=False, overrides={"Vehicle.density_scale": 1.2})
    assert denser.ok and denser.signals["Vehicle.q"].max() > 1.1 * nominal.signals["Vehicle.q"].max()
    with pytest.raises(orchestrator.OrchestratorError, match="density_scale': -1 is outside"):  # declared range
        orchestrator.run(ssp, stop_time=1.0, progress=False, overrides={"Vehicle.density_scale": -1.0})
    bad = orchestrator.run(ssp, stop_time=1.0, progress=False, overrides={"Vehicle.density_scale": 0.0})
    assert not bad.ok and "density_scale" in bad.status  # in range, rejected by the FMU's own check
