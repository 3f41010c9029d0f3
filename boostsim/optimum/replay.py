"""Cross-validation: fly the optimal controls open-loop through Vehicle.fmu with the orchestrator.

The optimal theta_T and throttle, sampled every 0.1 s, go through the C guidance's own table
generator (``fmus/guidance_c/make_table.py``: 64 knots linear in V_i, chosen where the linear
interpolant is worst) into ``GuidanceC.fmu``'s table parameters. With K1 = K2 = 0 and h* above any
altitude the C guidance is a pure table player (phase 1 throughout, cutoff at V_i >= V_f), so the
system ``BoostAscent-CGuidance.ssp`` flies the optimiser's controls through the unchanged
Vehicle.fmu. The state "at V_f" of the replay is interpolated linearly in V_i between the last
recorded row below V_f and the first at or above it (the engine burns one more communication step
before the cutoff is seen).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .collocation import Solution
from .dynamics import functions

TABLE_STEP = 0.1  # s, sampling of the optimal trajectory for the table generator


@dataclass
class Replay:
    """Final state of the open-loop replay at V_i = V_f, and its difference from the optimiser."""

    status: str
    t_final: float
    h_final: float
    gamma_final: float
    payload_ratio: float
    q_max: float
    table_ssv: str
    dh: float  # replay - optimiser, m
    dgamma: float  # rad
    dpayload: float  # in m/m0
    time: np.ndarray
    signals: dict


def table_for(sol: Solution, knots: int = 64):
    """The C guidance's table (``make_table.Table``) for ``sol``'s controls.

    Knots by ``make_table.select_knots`` (greedy insertion where the linear interpolant in V_i of
    theta_T or throttle is worst, errors normalised by its tolerances); the knot values are the
    optimal controls there (they are smooth: no least-squares averaging of chatter is needed).
    """
    from fmus.guidance_c import make_table

    f, _ = functions(sol.model)
    t = np.arange(0.0, sol.t_final, TABLE_STEP)
    x, u = sol.sample(t)
    xdot = np.array(f.map(len(t))(x.T, u.T)).T
    v = x[:, 1]
    keep = np.concatenate([[True], np.diff(v) > 1e-9])  # strictly increasing abscissa
    v, x, u, xdot = v[keep], x[keep], u[keep], xdot[keep]
    h = x[:, 0] - sol.model.r_earth
    hp = xdot[:, 0] / xdot[:, 1]  # h' = h_dot / V_i_dot
    curves = {"theta": u[:, 0], "throttle": u[:, 1]}
    idx = make_table.select_knots(v, curves, [], knots)
    stats = {"rows": float(len(v)), "v_first": float(v[0]), "v_last": float(v[-1]), "command_lag": 0.0}
    w = make_table.IMPULSE_WINDOW
    for name, y in (("theta", u[:, 0]), ("throttle", u[:, 1]), ("h", h), ("hp", hp)):
        err = np.interp(v, v[idx], y[idx]) - y
        c = np.concatenate([[0.0], np.cumsum(err)])
        stats[f"{name}_rms_err"] = float(np.sqrt(np.mean(err ** 2)))
        stats[f"{name}_max_window_err"] = float(np.max(np.abs(c[w:] - c[:-w]) / w))
    source = (f"boostsim optimum ({sol.intervals} intervals, alpha {math.degrees(sol.model.alpha):g} deg, "
              f"m/m0 {sol.payload_ratio:.6f})")
    return make_table.Table(v[idx], u[idx, 0], u[idx, 1], h[idx], hp[idx], xdot[idx, 1], source=source, stats=stats)


def overrides_for(sol: Solution, table, ideal_actuator: bool = True) -> dict[str, Any]:
    """``Component.variable`` -> SI value that turn BoostAscent-CGuidance into the table replay.

    ``ideal_actuator``: the Vehicle's thrust-vector actuator off (its 0.1 s lag is not in the
    optimiser's model, only its rate limit); False keeps the system's actuator.
    """
    values: dict[str, Any] = {f"Guidance.{k}": v for k, v in table.parameters().items()}
    if ideal_actuator:
        values["Vehicle.tvc_ideal"] = True
    values.update({"Guidance.k1": 0.0, "Guidance.k2": 0.0, "Guidance.h_star": 1.0e9, "Guidance.theta_rate_max": 0.0,
                   "Guidance.v_final": sol.mission.v_final, "Guidance.theta_min": sol.mission.theta_min,
                   "Guidance.theta_max": sol.mission.theta_max, "Vehicle.alpha": sol.model.alpha})
    return values


def replay(sol: Solution, system_path: Path, step: Optional[float] = None, knots: int = 64,
           out_dir: Optional[Path] = None, ideal_actuator: bool = True) -> Replay:
    """Fly ``sol`` open-loop through ``system_path`` (BoostAscent-CGuidance.ssp) and compare at V_f."""
    import orchestrator
    from fmus.guidance_c import make_table

    table = table_for(sol, knots)
    result = orchestrator.run(system_path, step=step, stop_time=math.ceil(sol.t_final * 1.2 + 10.0),
                              overrides=overrides_for(sol, table, ideal_actuator), out_dir=out_dir, progress=False,
                              output_name="replay" if out_dir else None)
    s = result.signals
    v, h, gam, m = s["Vehicle.V_i"], s["Vehicle.h"], s["Vehicle.gamma_i"], s["Vehicle.m"]
    above = np.flatnonzero(v >= sol.mission.v_final)
    if not result.ok or len(above) == 0 or above[0] == 0:
        reason = result.status if not result.ok else "V_f never reached"
        nan = float("nan")
        return Replay(f"failed: {reason}", nan, nan, nan, nan, nan, make_table.ssv_text(table), nan, nan, nan,
                      result.time, s)
    k = int(above[0])
    w = (sol.mission.v_final - v[k - 1]) / (v[k] - v[k - 1])

    def at(y: np.ndarray) -> float:
        return float((1.0 - w) * y[k - 1] + w * y[k])

    m0 = sol.model.m0
    rep = Replay("ok", at(result.time), at(h), at(gam), at(m) / m0, float(np.max(s["Vehicle.q"][:k + 1])),
                 make_table.ssv_text(table), 0.0, 0.0, 0.0, result.time, s)
    rep.dh = rep.h_final - float(sol.altitude[-1])
    rep.dgamma = rep.gamma_final - float(sol.x[-1, 2])
    rep.dpayload = rep.payload_ratio - sol.payload_ratio
    return rep


def error_budget(sol: Solution, knots: int = 64, dt: float = 0.01) -> dict[str, dict[str, float]]:
    """Where a replay's difference comes from, without the co-simulation: the optimiser's own ODE
    integrated (RK4, ``dt``) with (a) the optimal controls in time (the collocation error of the
    mesh) and (b) the 64-knot table in V_i (a + the tabulation error). Differences at V_f from the
    optimiser's final state: h (ft), gamma_i (deg), m/m0."""
    from .collocation import initial_state

    f, _ = functions(sol.model)
    table = table_for(sol, knots)

    def fly(control) -> dict[str, float]:
        x, t = initial_state(sol.model), 0.0
        while x[1] < sol.mission.v_final and t < 2.0 * sol.t_final:
            u = control(t, x)
            k1 = np.array(f(x, u)).ravel()
            k2 = np.array(f(x + 0.5 * dt * k1, u)).ravel()
            k3 = np.array(f(x + 0.5 * dt * k2, u)).ravel()
            k4 = np.array(f(x + dt * k3, u)).ravel()
            prev, x, t = x, x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), t + dt
        w = (sol.mission.v_final - prev[1]) / (x[1] - prev[1])
        end = (1.0 - w) * prev + w * x
        return {"dh_ft": float((end[0] - sol.x[-1, 0]) / 0.3048), "dgamma_deg": float(math.degrees(end[2] - sol.x[-1, 2])),
                "dpayload": float((end[3] - sol.x[-1, 3]) / sol.model.m0)}

    tn, un = sol.t[::2], sol.u[::2]  # controls are linear between nodes: np.interp is exact
    return {"collocation": fly(lambda t, x: np.array([np.interp(t, tn, un[:, 0]), np.interp(t, tn, un[:, 1])])),
            "collocation + table": fly(lambda t, x: np.array([np.interp(x[1], table.x, table.theta),
                                                              np.interp(x[1], table.x, table.throttle)]))}
