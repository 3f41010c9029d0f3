"""The guidance computer on bad and extreme input: events, held commands, cutoff latching.
"""
from __future__ import annotations

import dataclasses
import math

import pytest

from fmus.guidance.computer import Event, GuidanceComputer, GuidanceSettings, Navigation, Phase
from fmus.guidance.flight_model import OnboardModel
from fmus.vehicle.dynamics import VehicleParams
from support.guidance import pad_navigation, HF


# ---------------------------------------------------------------------------------------------
# guidance computer: bad and extreme input
# ---------------------------------------------------------------------------------------------
def assert_finite(c) -> None:
    for name in ("theta_t", "throttle", "h_des", "hp_des", "h1", "h1p", "hstar_p", "J_predicted", "J_initial",
                 "J_terminal"):
        assert math.isfinite(getattr(c, name)), name
    s = GuidanceSettings()
    assert s.theta_min <= c.theta_t <= s.theta_max
    assert 0.0 <= c.throttle <= 1.0


def computer(model: OnboardModel, **settings) -> tuple[GuidanceComputer, list[str]]:
    messages: list[str] = []
    return GuidanceComputer(model, GuidanceSettings(**settings), log=messages.append), messages


@pytest.mark.parametrize("mass", [1.0, 0.02 * VehicleParams().m0])
def test_infeasible_start_is_an_event_and_holds_the_command(model: OnboardModel, mass: float) -> None:
    """No flyable profile (almost no mass left): INFEASIBLE_PROFILE, no profile, the initial
    command (theta_max, full throttle) held, nothing raised."""
    gc, messages = computer(model, mode="paper")
    c = gc.step(pad_navigation(model, mass=mass))
    assert gc.profile is None
    assert c.events >= 1 and c.last_event == Event.INFEASIBLE_PROFILE
    assert any("INFEASIBLE_PROFILE" in m for m in messages)
    assert (c.theta_t, c.throttle, c.phase, c.cutoff) == (GuidanceSettings().theta_max, 1.0, Phase.INITIAL, False)
    assert_finite(c)


def test_failed_first_plan_is_retried_no_sooner_than_the_interval(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    for k in range(5):  # 0.4 s < replan_interval = 1 s
        c = gc.step(pad_navigation(model, mass=1.0, t=0.1 * k))
    assert c.events == 1


def test_velocity_beyond_v_final_is_cutoff_and_latches(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    vf = GuidanceSettings().v_final
    c = gc.step(pad_navigation(model, v_i=vf + 100.0, h=HF, t=250.0))
    assert c.cutoff and c.phase == Phase.CUTOFF and c.throttle == 0.0 and c.events == 0
    frozen = dataclasses.asdict(c)
    c = gc.step(pad_navigation(model, t=250.1))  # back on the pad: still cut off, outputs frozen
    assert c.cutoff and dataclasses.asdict(c) == frozen


def test_start_just_below_v_final_never_raises(model: OnboardModel) -> None:
    gc, _ = computer(model, mode="paper")
    c = gc.step(pad_navigation(model, v_i=GuidanceSettings().v_final - 1.0, h=HF - 100.0, t=240.0))
    assert not c.cutoff
    assert_finite(c)


@pytest.mark.parametrize("mode", ["paper", "scipy"])
def test_arcsine_out_of_range_holds_the_last_good_command(model: OnboardModel, mode: str) -> None:
    """A state needing more normal force than the thrust (a vehicle 3x too heavy on the
    profile): Eq. (17)'s arcsine argument > 1. One ARCSINE_OUT_OF_RANGE event per episode, the
    last good theta_T held, normal operation when the state is flyable again."""
    gc, messages = computer(model, mode=mode)
    c = gc.step(pad_navigation(model))
    assert gc.profile is not None
    e0 = c.events  # the first plan may already count OPTIMISER_NOT_CONVERGED
    v = model.v_surface + 150.0
    on_profile = dict(v_i=v, h=float(gc.profile.h(v)), v_dot=10.0, h_dot=10.0 * float(gc.profile.dh(v)))
    good = gc.step(pad_navigation(model, t=1.0, **on_profile)).theta_t
    assert c.events == e0
    for k in range(3):
        c = gc.step(pad_navigation(model, t=1.1 + 0.1 * k, mass=3.0 * model.m0, **on_profile))
        assert c.theta_t == good and c.events == e0 + 1 and c.last_event == Event.ARCSINE_OUT_OF_RANGE
        assert_finite(c)
    assert sum("ARCSINE_OUT_OF_RANGE" in m for m in messages) == 1
    c = gc.step(pad_navigation(model, t=1.5, **on_profile))
    assert c.theta_t == pytest.approx(good, abs=1e-3) and c.events == e0 + 1
    gc.step(pad_navigation(model, t=1.6, mass=3.0 * model.m0, **on_profile))
    assert gc.cmd.events == e0 + 2  # a new episode is a new event


@pytest.mark.parametrize("mode", ["paper", "scipy"])
def test_optimiser_not_converged_is_an_event_but_flies(model: OnboardModel, mode: str) -> None:
    """max_iterations = 1: the optimiser stops early; the profile is still flown (it is feasible),
    OPTIMISER_NOT_CONVERGED is counted."""
    gc, messages = computer(model, mode=mode, max_iterations=1)
    c = gc.step(pad_navigation(model))
    assert gc.profile is not None
    assert c.events == 1 and c.last_event == Event.OPTIMISER_NOT_CONVERGED
    assert any("OPTIMISER_NOT_CONVERGED" in m for m in messages)
    assert_finite(c)


@pytest.mark.parametrize("field,value", [("mass", math.nan), ("h", math.nan), ("v_dot", math.inf),
                                         ("mass", -1.0), ("h", -500.0), ("q", 1e9)])
def test_garbage_navigation_never_raises(model: OnboardModel, field: str, value: float) -> None:
    """The FMU rejects non-finite inputs before they reach the computer; the computer itself
    still never raises and never returns a non-finite command."""
    gc, _ = computer(model, mode="scipy", max_iterations=3)
    gc.step(pad_navigation(model))
    v = model.v_surface + 150.0
    nav = pad_navigation(model, t=1.0, v_i=v, h=float(gc.profile.h(v)), v_dot=10.0)
    c = gc.step(dataclasses.replace(nav, **{field: value}))
    assert_finite(c)
    c = gc.step(dataclasses.replace(nav, t=1.1))
    assert_finite(c)


def test_signum_refinements_out_of_range_is_named() -> None:
    with pytest.raises(ValueError, match="signum_refinements"):
        GuidanceSettings(signum_refinements=11).validate()


def test_zero_navigation_first_holds_then_plans_as_a_fresh_start(model: OnboardModel) -> None:
    """Stepped on FMI start values (all 0: a host that steps before its first exchange): no plan,
    the initial command held, one NO_VALID_NAVIGATION event for the episode, no command time
    recorded; the first valid state plans at once, giving the command a fresh computer gives."""
    gc, messages = computer(model, mode="paper")
    zero = Navigation(0.0, *(0.0,) * 9)
    for t in (0.0, 0.0, 0.1):
        c = gc.step(dataclasses.replace(zero, t=t))
    assert gc.profile is None and (c.events, c.last_event) == (1, Event.NO_VALID_NAVIGATION)
    assert (c.theta_t, c.throttle, c.phase, c.cutoff) == (GuidanceSettings().theta_max, 1.0, Phase.INITIAL, False)
    assert sum("NO_VALID_NAVIGATION" in m for m in messages) == 1
    late = dataclasses.asdict(gc.step(pad_navigation(model, t=0.2)))
    fresh, _ = computer(model, mode="paper")
    first = dataclasses.asdict(fresh.step(pad_navigation(model, t=0.0)))
    assert gc.profile is not None and late["J_initial"] > 0.0
    assert {k: v for k, v in late.items() if k not in ("events", "last_event")} == \
        {k: v for k, v in first.items() if k not in ("events", "last_event")}
    assert first["events"] == 0 and late["events"] == 1  # the plan itself raised nothing


def test_vehicle_actuator_waits_for_ignition(model: OnboardModel) -> None:
    """The vehicle's first step with the engine off on the pad (throttle 0, theta_T 0: a host's step
    before any exchange) leaves the thrust-vector actuator unaligned; it aligns with the first
    command that comes with thrust, as when that command is the first one."""
    from fmus.vehicle.dynamics import Vehicle

    late, first = Vehicle(), Vehicle()
    late.step(0.1, 0.0, 0.0)
    assert not late.lifted_off and late.state[6] == VehicleParams().m0  # no propellant burnt
    late.step(0.1, 1.2, 1.0)
    first.step(0.1, 1.2, 1.0)
    assert late.theta_achieved == first.theta_achieved == 1.2
