"""``boostsim optimum`` (boostsim/optimum/, docs/optimum.md).

* the CasADi right-hand sides equal the Vehicle's (fmus/vehicle/dynamics.py) at 200 random states
  (away from the smoothed Mach switches of the lift coefficient);
* a reduced problem with a known optimum: constant thrust in vacuum over a flat Earth (uniform
  gravity), minimum time = maximum final mass to a horizontal velocity at a given altitude; the
  optimal steering is the linear-tangent law tan(theta_T) = a + b t;
* the open-loop replay of the optimal controls through Vehicle.fmu (BoostAscent-CGuidance.ssp as a
  table player) agrees with the optimiser at V_f (tolerance: the error budget of docs/optimum.md);
* the nominal solve through the CLI ends with IPOPT's "Optimal Solution Found" and the payload
  ratio recorded in docs/optimum.md;
* a failed solve (unreachable target, time-out) and bad parameters: one-line error, exit 1, no traceback.
"""
from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from boostsim.optimum.collocation import Mission, Transcription, initial_state, pitch_program_guess, solve
from boostsim.optimum.dynamics import AscentModel, diagnostics, functions
from boostsim.optimum.replay import replay
from fmus.vehicle.dynamics import Vehicle, VehicleParams

FT, DEG = 0.3048, math.pi / 180.0
ROOT = Path(__file__).resolve().parents[2]
NOMINAL_PAYLOAD = 0.099767  # docs/optimum.md, `boostsim optimum` (160 intervals)


def nominal_model(**changes: float) -> AscentModel:
    params = VehicleParams()
    return replace(AscentModel.from_parameters({"Vehicle." + k: v for k, v in asdict(params).items()}), **changes)


def nominal_mission(**changes) -> Mission:
    return Mission(v_final=26_000 * FT, h_final=400_000 * FT, **changes)


def test_rhs_matches_vehicle_at_random_states() -> None:
    p = VehicleParams()
    model = nominal_model()
    f, qf = functions(model)
    diag = diagnostics(model)
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 200:
        h, v, gam = rng.uniform(0, 130e3), rng.uniform(470, 8000), rng.uniform(-0.3, 1.2)
        m, theta, throttle = rng.uniform(0.08, 1) * p.m0, rng.uniform(-0.2, 1.3), rng.uniform(0.3, 1)
        x = [p.r_earth + h, v, gam, m]
        mach = float(diag(x)[1])
        if abs(mach - 1) < 0.3 or abs(mach - 5) < 1.5:
            continue  # inside the smoothed lift-regime switches (documented difference)
        vehicle = Vehicle(p)
        vehicle.lifted_off = True
        phi = rng.uniform(0, 2 * math.pi)
        up, east = np.array([math.cos(phi), math.sin(phi), 0.0]), np.array([-math.sin(phi), math.cos(phi), 0.0])
        vehicle.state = [*((p.r_earth + h) * up), *(v * (math.cos(gam) * east + math.sin(gam) * up)), m]
        vehicle.step(0.0, theta, throttle)  # zero-length step: sets the controls, keeps the state
        obs = vehicle.observe()
        xdot = np.array(f(x, [theta, throttle])).ravel()
        r = p.r_earth + h
        # along the path: F_xb = m dV/dt (Eq. 3); normal: -F_zb = m (V dgamma/dt - V^2 cos(gamma)/r) (Eq. 5)
        assert xdot[1] == pytest.approx(obs.force_body_x / m, rel=1e-7, abs=1e-6)  # terms are O(10-100) m/s^2
        assert xdot[2] * v - v * v * math.cos(gam) / r == pytest.approx(-obs.force_body_z / m, rel=1e-7, abs=1e-6)
        assert xdot[0] == pytest.approx(obs.h_dot, rel=1e-12, abs=1e-9)
        assert xdot[3] == pytest.approx(-obs.thrust / (p.isp * p.g0), rel=1e-12)
        assert float(qf(x)) == pytest.approx(obs.dynamic_pressure, rel=1e-12)
        assert float(diag(x)[2]) == pytest.approx(obs.lift, rel=1e-7, abs=1e-6)
        checked += 1


def test_linear_tangent_law_in_vacuum_over_a_flat_earth() -> None:
    """Known optimum: with constant thrust, no air and uniform gravity, the minimum-time (= maximum
    final mass) steering to a horizontal velocity at an altitude satisfies tan(theta_T) = a + b t."""
    r_flat = 1.0e10  # m: curvature and centrifugal relief negligible (V^2/r < 1e-3 m/s^2)
    g = 9.80665
    model = nominal_model(rho0=0.0, r_earth=r_flat, mu=g * r_flat**2, omega=100.0 / r_flat)  # V_0 = 100 m/s
    mission = Mission(v_final=3000.0, h_final=60_000.0, throttle_min=1.0, theta_min=-80 * DEG,
                      theta_max=85 * DEG, q_max=1e9)
    tr = Transcription(model, mission, 60)
    t, x, u = pitch_program_guess(model, replace(mission, theta_max=60 * DEG), t_guess=150.0)
    tr.set_guess(t, x, u)
    sol = tr.solve(timeout=60)
    assert sol.status == "Solve_Succeeded"
    theta = sol.u[::2, 0]
    assert np.all((theta > mission.theta_min + 1 * DEG) & (theta < mission.theta_max - 1 * DEG))  # interior
    tn = sol.t[::2]
    b, a = np.polyfit(tn, np.tan(theta), 1)  # tan(theta_T) ~ a + b t
    residual = np.tan(theta) - (a + b * tn)
    assert b < 0  # pitching down
    assert np.max(np.abs(residual)) < 2e-3 * np.ptp(np.tan(theta))
    # the quadratic coefficient of a fit is ~0 (the law is linear, not just monotonic)
    c2 = np.polyfit(tn / tn[-1], np.tan(theta), 2)[0]
    assert abs(c2) < 2e-3 * np.ptp(np.tan(theta))


def test_mesh_refinement_converges() -> None:
    sols = solve(nominal_model(), nominal_mission(), meshes=(40, 80, 160), timeout=120)
    assert [s.status for s in sols] == ["Solve_Succeeded"] * 3
    j = [s.payload_ratio for s in sols]
    assert abs(j[2] - j[1]) < abs(j[1] - j[0]) + 1e-6
    assert abs(j[2] - j[1]) < 1e-5
    for s in sols:  # the constraints hold at every collocation point
        assert s.q.max() <= s.mission.q_max * (1 + 1e-6)
        assert s.altitude[-1] == pytest.approx(400_000 * FT, abs=1e-3)
        assert s.x[-1, 1] == pytest.approx(26_000 * FT, abs=1e-6)


def test_open_loop_replay_through_vehicle_fmu_agrees(build_dir: Path) -> None:
    """Tolerances from the error budget (docs/optimum.md): mesh 80 ~ 1e-5 in m/m0 and ~100 ft; the
    64-knot table in V_i ~ +1,950 ft, 2.4e-5; the 0.1 s zero-order hold ~ +1,050 ft, 1.3e-5."""
    sol = solve(nominal_model(), nominal_mission(), meshes=(40, 80), timeout=120)[-1]
    rep = replay(sol, build_dir / "BoostAscent-CGuidance.ssp")
    assert rep.status == "ok"
    assert abs(rep.dpayload) < 1e-4
    assert abs(rep.dh) < 4_000 * FT
    assert abs(rep.dgamma) < 0.1 * DEG
    assert rep.q_max < sol.mission.q_max * 1.01
    assert np.all(rep.signals["Guidance.phase"][:-2] == 1)  # a pure table player (no terminal PD)


def _boostsim(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "boostsim.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


def test_cli_nominal_optimal_solution_found(build_dir: Path, tmp_path: Path) -> None:
    res = _boostsim("optimum", str(build_dir / "BoostAscent.ssp"), "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert "Optimal Solution Found" in res.stdout
    data = json.loads((tmp_path / "optimum.json").read_text())
    assert [m["status"] for m in data["meshes"]] == ["Solve_Succeeded"] * 3
    assert data["meshes"][-1]["payload_ratio"] == pytest.approx(NOMINAL_PAYLOAD, abs=5e-6)
    assert (tmp_path / "optimum.csv").exists() and (tmp_path / "fig_optimum_controls.png").exists()


@pytest.mark.parametrize("args, words", [
    (("--set", "Guidance.v_final=18000", "--timeout", "60"), "IPOPT failed"),  # beyond the ideal delta-V
    (("--timeout", "0.05"), "IPOPT failed"),
    (("--set", "Vehicle.isp=-5"), "isp"),
    (("--meshes", "2,x"), "--meshes"),
])
def test_cli_failures_are_one_line_errors(build_dir: Path, tmp_path: Path, args, words) -> None:
    res = _boostsim("optimum", str(build_dir / "BoostAscent.ssp"), "--out", str(tmp_path), *args, timeout=120)
    assert res.returncode == (1 if "IPOPT" in words else 2), res.stdout + res.stderr  # a failed solve / bad input
    assert words in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("args, message", [
    (("--out", "{file}"), "error: --out {file}: exists and is not a folder"),
    (("--replay", "--replay-step", "0"), "error: --replay-step 0.0: must be a positive number of seconds"),
    (("--replay",), "error: {lone}: file not found (the replay flies the C guidance system"),
])
def test_bad_input_exits_2_before_any_solve(build_dir: Path, tmp_path: Path, args, message: str) -> None:
    """Refused before IPOPT runs (nothing printed on stdout), one line naming the option or file."""
    a_file, lone = tmp_path / "a-file", tmp_path / "lone" / "BoostAscent.ssp"
    a_file.write_text("")
    lone.parent.mkdir()
    shutil.copy(build_dir / "BoostAscent.ssp", lone)  # a system without BoostAscent-CGuidance.ssp beside it
    system = lone if args == ("--replay",) else build_dir / "BoostAscent.ssp"
    args = tuple(x.format(file=a_file) for x in args)
    out = () if "--out" in args else ("--out", str(tmp_path / "o"))
    res = _boostsim("optimum", str(system), *args, *out, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message.format(file=a_file, lone=lone.with_name(
        "BoostAscent-CGuidance.ssp"))), res.stderr
    assert res.stdout == "" and not (tmp_path / "o").exists()


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_a_solve_exits_130_143(build_dir: Path, tmp_path: Path, sig: int, code: int) -> None:
    """A signal inside IPOPT (which CasADi reports as a failed solve) is an interruption: one line, 130/143."""
    proc = subprocess.Popen([sys.executable, "-m", "boostsim.cli", "optimum", str(build_dir / "BoostAscent.ssp"),
                             "--meshes", "400,800", "--out", str(tmp_path / "o")], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)  # imports and problem set-up take ~1.5 s; the 400-interval solve takes longer
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, out[-2000:] + err
    assert err.strip().splitlines()[-1] == f"error: interrupted by {signal.Signals(sig).name}", err
    assert "Traceback" not in err and "IPOPT failed" not in err


def test_initial_state_is_the_pad() -> None:
    model = nominal_model()
    x0 = initial_state(model)
    assert x0[0] == model.r_earth and x0[1] == pytest.approx(463.82, abs=0.01) and x0[2] == 0 and x0[3] == model.m0


def test_solve_is_deterministic() -> None:
    a = solve(nominal_model(), nominal_mission(), meshes=(40,))[-1]
    b = solve(nominal_model(), nominal_mission(), meshes=(40,))[-1]
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u) and a.t_final == b.t_final


def test_error_driven_refinement_lowers_the_local_error() -> None:
    from boostsim.optimum.collocation import interval_errors

    # two passes: for the 22,000 slug default the first takes the worst error from 1.0e-3 to 6.9e-5 (42 intervals),
    # the second to 4.6e-5 (47); for the 24,000 slug vehicle one bisection of the worst interval (the 8th of 40)
    # left its error where it was (5.3e-4 -> 5.4e-4, 41 intervals) and the second pass brought it to 5.5e-5
    sols = solve(nominal_model(), nominal_mission(), meshes=(40,), refine=2, timeout=120)
    assert [s.status for s in sols] == ["Solve_Succeeded"] * 3
    coarse, refined = sols[0], sols[-1]
    assert coarse.intervals < refined.intervals < 2 * coarse.intervals  # only the worst intervals split
    assert interval_errors(refined).max() < 0.5 * interval_errors(coarse).max()
    assert np.all(np.diff(refined.t[::2]) > 0)
    x, u = refined.sample(refined.t[::2])  # the sampler reproduces the nodes of a non-uniform mesh
    assert np.allclose(x, refined.x[::2], rtol=1e-12, atol=1e-9) and np.allclose(u, refined.u[::2])
