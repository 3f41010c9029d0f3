"""Issue 10 evidence: a flyable thrust-vector command and a rate-limited actuator.

Over the nominal and every regression case (regression/cases.toml), flown through the built
.ssp with the orchestrator, as `boostsim regress` flies them:

* the commanded theta_T has no more than 2 sign reversals of its step change within any 2 s
  window, outside the 2 s after a deliberate mode switch (phase change or re-plan);
* the achieved theta_T rate (Vehicle.theta_T_rate, and the finite difference of
  Vehicle.theta_T_achieved) never exceeds the actuator limit;
* the orbit criteria are met.

Plus the actuator's exact solution, and the paper's law (still selectable) as the counter-example.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from boostsim import mission, regress
from fmus.common.units import DEG
from fmus.vehicle.actuator import ThrustVectorActuator
from fmus.vehicle.dynamics import VehicleParams

REPO = Path(__file__).resolve().parents[2]
CASES, _ = regress.load_cases(REPO / "regression" / "cases.toml")
RATE_LIMIT = VehicleParams().tvc_rate_limit
#: GuidanceC/GuidanceC3 (a table in V_i plus Eq. 26) meet the same bound as the Python guidance: the slope
#: of Eq. (26) from the table's V_dot and the same command rate bound (with the paper's law, a table made
#: from the nominal reverses 13 times in 2 s after terminal entry: test_paper_law_chatters_* below).
REVERSALS_ALLOWED = 2


def fly(case: regress.Case, build_dir: Path, extra: tuple[str, ...] = ()):
    """The case as `boostsim regress` flies it, its system taken from the session's build (tests/conftest.py)
    when it is a build target, so the suite builds the products once."""
    import orchestrator
    from boostsim.build_all import TARGETS

    path = build_dir / case.system.name if case.system.name in {t.name for t in TARGETS} else case.system
    system = orchestrator.load(path)
    try:
        overrides = list(case.overrides)
        used = mission.used_parameters(system, overrides)
        overrides += [f"{name}={float(used[name]) * factor!r}" for name, factor in case.scale.items()]
        overrides += list(extra)
        params = mission.used_parameters(system, overrides)
        result = orchestrator.run(system, step=case.step, stop_time=case.stop_time, algorithm=case.algorithm,
                                  overrides=overrides, progress=False)
    finally:
        system.close()
    return result, mission.summarize(result, params.get("Vehicle.m0"), params)


@pytest.fixture(scope="module")
def flights(build_dir: Path):
    return {case.name: fly(case, build_dir) for case in CASES}


@pytest.mark.parametrize("name", [c.name for c in CASES])
def test_orbit_smooth_command_and_achieved_rate_within_limit(flights, name):
    result, summary = flights[name]
    assert summary["status"] == "orbit", summary["status"]
    t = np.asarray(result.time)
    cut = np.flatnonzero(np.asarray(result.signals["Guidance.cutoff"]) > 0.5)
    end = int(cut[0]) + 1 if cut.size else t.size
    theta = np.asarray(result.signals["Guidance.theta_T"])[:end]
    switches = mission.mode_switch_times(t[:end], {k: np.asarray(v)[:end] for k, v in result.signals.items()})
    reversals, where = mission.command_reversals(t[:end], theta, switches)
    assert reversals <= REVERSALS_ALLOWED, f"{reversals} reversals of the theta_T command in 2 s from t = {where:.1f} s"
    rate = np.abs(np.asarray(result.signals["Vehicle.theta_T_rate"]))
    assert rate.max() <= RATE_LIMIT * (1 + 1e-12), rate.max() / DEG
    # from t = h on: the t = 0 row shows the input's start value, before the first command arrives
    achieved = np.asarray(result.signals["Vehicle.theta_T_achieved"])[1:]
    assert np.max(np.abs(np.diff(achieved) / np.diff(t[1:]))) <= RATE_LIMIT * (1 + 1e-9)
    assert summary["theta_rate_achieved_max_dps"] <= RATE_LIMIT / DEG * (1 + 1e-12)


@pytest.mark.parametrize("name, reversals_above, rate_above_dps", [("nominal", None, 100.0), ("c_guidance", 5, 15.0)])
def test_paper_law_chatters_and_the_actuator_still_bounds_it(build_dir: Path, name, reversals_above, rate_above_dps):
    """The paper's law (measured h', no rate bound) is the counter-example the test above excludes,
    in the Python and in the C guidance: its command moves faster than any actuator (the C table's
    reverses more than 5 times in 2 s after terminal entry) and the actuator bounds what is flown.

    The Python guidance's paper-law nominal flight chattered up to main 1d9342d (18 reversals in 2 s,
    docs/replan-search.md); with session 5's re-plan start (the profile flown, continued to the moved
    junction: other profiles from the first re-plan past V_1 on) it reverses at most 4 times in 2 s
    outside the switches (`boostsim run --no-progress --set Guidance.slope_from_model=false --set
    Guidance.theta_rate_max=0`): the chatter depended on the path, not only on the law. What is the
    law's in every flight is the unbounded command: it steps by ~700 deg/s at re-plans (701.5 deg/s in
    this flight: one 0.1 s step to the new profile's Eq. 17 angle), where the default law is bounded to
    10 deg/s."""
    case = next(c for c in CASES if c.name == name)
    result, summary = fly(case, build_dir, ("Guidance.slope_from_model=false", "Guidance.theta_rate_max=0"))
    if reversals_above is not None:
        assert summary["theta_reversals_max"] > reversals_above
    assert summary["theta_rate_cmd_max_dps"] > rate_above_dps
    assert summary["theta_rate_achieved_max_dps"] <= RATE_LIMIT / DEG * (1 + 1e-12)


def _integrate(act_params, command, dt, n=20000):
    """Reference: the same ODE by explicit Euler on a fine grid."""
    rate_limit, tau, x = act_params
    h = dt / n
    area = 0.0
    for _ in range(n):
        r = (command - x) / tau if tau > 0 else math.copysign(math.inf, command - x) if command != x else 0.0
        r = max(-rate_limit, min(rate_limit, r))
        if tau == 0 and abs(command - x) < abs(r) * h:
            area += command * h
            x = command
            continue
        area += (x + 0.5 * r * h) * h
        x += r * h
    return x, area / dt


@pytest.mark.parametrize("x0, command, dt, tau", [(0.0, 1.0, 0.1, 0.1), (0.3, 0.29, 0.1, 0.1), (1.0, -0.2, 0.5, 0.05),
                                                   (0.0, 0.01, 0.1, 0.0), (0.0, 1.0, 0.1, 0.0), (0.5, 0.5, 0.1, 0.1)])
def test_actuator_exact_solution(x0, command, dt, tau):
    act = ThrustVectorActuator(10 * DEG, tau)
    act.angle = x0
    mean = act.advance(command, dt)
    x_ref, mean_ref = _integrate((10 * DEG, tau, x0), command, dt)
    assert act.angle == pytest.approx(x_ref, abs=2e-5)
    assert mean == pytest.approx(mean_ref, abs=2e-5)
    assert abs(act.rate) <= 10 * DEG * (1 + 1e-12)


def test_actuator_starts_at_first_command_and_rejects_bad_parameters():
    act = ThrustVectorActuator(10 * DEG, 0.1)
    assert act.advance(1.2, 0.1) == 1.2 and act.angle == 1.2 and act.rate == 0.0
    with pytest.raises(ValueError, match="tvc_rate_limit"):
        ThrustVectorActuator(0.0, 0.1)
    with pytest.raises(ValueError, match="tvc_time_constant"):
        VehicleParams(tvc_time_constant=-1.0).validate()
