"""Numbers quoted in docs/vehicle.md, from the plain vehicle model (no FMU).

Usage::

    python benchmarks/bench_vehicle.py sizing    # T/W, mass flow, burn times, ideal delta-V, L/D by regime
    python benchmarks/bench_vehicle.py substep   # RK4 sub-step convergence of a powered ascent
    python benchmarks/bench_vehicle.py kepler    # invariant drift over one period at 400,000 ft
    python benchmarks/bench_vehicle.py timing    # wall time per 0.1 s step of the plain model

For the FMU's time per communication step use benchmarks/bench_fmu_step.py.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time

from fmus.common.units import DEG, FT, LBF, SLUG
from fmus.vehicle import aero, atmosphere, earth
from fmus.vehicle.dynamics import Vehicle, VehicleParams

J_PAPER = 0.08677  # payload ratio of the simulated vehicle, alpha = 2 deg ("Results and Discussion")
V_F = 26_000.0 * FT  # m/s, the paper's terminal speed at h_f = 400,000 ft


def sizing() -> None:
    p = VehicleParams()
    c = p.isp * p.g0
    mdot = p.thrust / c
    g_surface = p.mu / p.r_earth**2
    print(f"m0 = {p.m0 / SLUG:.1f} slug = {p.m0:.1f} kg; T = {p.thrust / LBF:.0f} lbf; Isp = {p.isp} s")
    print(f"T/W at lift-off (m0 g0) = {p.thrust / (p.m0 * p.g0):.4f}; with mu/R^2 = {g_surface:.4f} m/s^2: "
          f"{p.thrust / (p.m0 * g_surface):.4f}")
    print(f"mass flow = {mdot:.2f} kg/s = {mdot / SLUG:.3f} slug/s")
    print(f"ideal delta-V to J = {J_PAPER}: Isp g0 ln(1/J) = {c * math.log(1 / J_PAPER):.1f} m/s "
          f"= {c * math.log(1 / J_PAPER) / FT:.1f} ft/s; burn time {(1 - J_PAPER) * p.m0 / mdot:.2f} s")
    print(f"ideal delta-V to burnout (m = {p.burnout_mass_ratio} m0): {c * math.log(1 / p.burnout_mass_ratio):.1f} m/s"
          f"; burn time {(1 - p.burnout_mass_ratio) * p.m0 / mdot:.2f} s")
    v_rot = p.omega * p.r_earth
    losses = c * math.log(1 / J_PAPER) - (V_F - v_rot)
    print(f"Earth rotation Omega R_e = {v_rot:.2f} m/s = {v_rot / FT:.1f} ft/s; V_f - Omega R_e = "
          f"{(V_F - v_rot) / FT:.1f} ft/s; left for gravity/drag/steering losses: {losses:.1f} m/s "
          f"= {losses / FT:.1f} ft/s")
    r_f = p.r_earth + 400_000.0 * FT
    print(f"circular speed at 400,000 ft: {math.sqrt(p.mu / r_f) / FT:.1f} ft/s (V_f = 26,000 ft/s)")
    print(f"minimum throttle to lift off: {p.m0 * (g_surface - p.omega**2 * p.r_earth) / p.thrust:.4f}")
    geo = p.geometry()
    drag_area = aero.drag_area(p.m0, p.drag_c1, p.drag_c2)
    print(f"drag area C1 sqrt(m0/C2) = {drag_area / FT**2:.2f} ft^2")
    for label, mach in (("subsonic", 0.5), ("supersonic", 2.0), ("hypersonic", 8.0)):
        cl = aero.lift_coefficient(mach, p.alpha, geo)
        print(f"alpha = {p.alpha / DEG:.0f} deg {label}: C_L = {cl:.6f}, C_L S_W = {cl * p.wing_area / FT**2:.2f} ft^2, "
              f"L/D = {cl * p.wing_area / drag_area:.4f}")
    a = p.alpha
    base = math.pi * geo.body_diameter**2 / 4
    k = geo.newtonian_cp_max / 2
    print(f"hypersonic parts at {a / DEG:.0f} deg: removed cone C_A0 lift term = "
          f"{k * 2 * math.sin(geo.nose_semivertex) ** 2 * math.sin(a) * base / geo.wing_area:.3e}")
    print(f"speed of sound: sea level {atmosphere.speed_of_sound(0.0):.3f} m/s = "
          f"{atmosphere.speed_of_sound(0.0) / FT:.2f} ft/s; above 86 km {atmosphere.speed_of_sound(90e3):.3f} m/s")
    print(f"density e-folding height 1/|beta| = {1 / abs(p.beta) / FT:.2f} ft; rho0 = {p.rho0:.6f} kg/m^3 = "
          f"{p.rho0 / (SLUG / FT**3):.7f} slug/ft^3; rho(400,000 ft)/rho0 = {math.exp(p.beta * 400_000 * FT):.3e}")
    print(f"R_e = {p.r_earth:.1f} m = {p.r_earth / FT:.1f} ft; mu = {p.mu:.6e} m^3/s^2 = {p.mu / FT**3:.6e} ft^3/s^2")


def substep() -> None:
    """Powered ascent (theta_T = 1.3 rad for 60 s, then 0.4 rad) to 250 s with several sub-steps."""
    results = {}
    for hs in (0.1, 0.05, 0.025, 0.0125, 0.00625):
        veh = Vehicle(VehicleParams(max_substep=hs))
        for k in range(2500):
            veh.step(0.1, 1.3 if k < 600 else 0.4, 1.0)
        o = veh.observe()
        results[hs] = (o.altitude, o.v_inertial)
    h_ref, v_ref = results[0.00625]
    for hs, (h, v) in results.items():
        print(f"max_substep {hs:<8} h(250 s) = {h:.4f} m, V_i = {v:.6f} m/s, "
              f"vs 0.00625 s: dh = {h - h_ref:+.2e} m, dV = {v - v_ref:+.2e} m/s")


def kepler() -> None:
    """Coast (no air) from 400,000 ft, horizontal, 1.00 and 1.01 x circular speed, for one period."""
    for factor in (1.0, 1.01):
        veh = Vehicle(VehicleParams(rho0=0.0))
        r = veh.params.r_earth + 400_000.0 * FT
        veh.state = [r, 0.0, 0.0, 0.0, factor * math.sqrt(veh.params.mu / r), 0.0, veh.params.m0]
        veh.lifted_off = True
        s0 = list(veh.state)

        def inv(s):
            return (0.5 * earth.dot(s[3:6], s[3:6]) - veh.params.mu / earth.norm(s[0:3]),
                    earth.norm(earth.cross(s[0:3], s[3:6])))

        e0, h0 = inv(s0)
        period = 2 * math.pi * math.sqrt((-veh.params.mu / (2 * e0)) ** 3 / veh.params.mu)
        n = int(period / 0.1)
        worst_e = worst_h = 0.0
        for k in range(n + 1):
            veh.step(0.1 if k < n else period - n * 0.1, 0.0, 0.0)
            e, h = inv(veh.state)
            worst_e, worst_h = max(worst_e, abs(e / e0 - 1)), max(worst_h, abs(h / h0 - 1))
        o = veh.observe()
        closure = earth.norm([veh.state[i] - s0[i] for i in range(3)])
        print(f"{factor:.2f} x circular: period {period:.2f} s, e = {o.eccentricity:.5f}, apogee "
              f"{o.apogee_altitude / 1000:.2f} km; max |dE/E| = {worst_e:.1e}, max |dH/H| = {worst_h:.1e}, "
              f"position after one period off by {closure:.1e} m")


def timing(steps: int = 2000, repeat: int = 5) -> None:
    times = []
    for _ in range(repeat):
        veh = Vehicle()
        start = time.perf_counter()
        for _ in range(steps):
            veh.step(0.1, 1.3, 1.0)
            veh.observe()
        times.append((time.perf_counter() - start) / steps)
    print(f"plain model step(0.1 s) + observe(): median {statistics.median(times) * 1e6:.1f} us "
          f"({steps} steps, {repeat} repeats)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("sizing", "substep", "kepler", "timing"))
    args = parser.parse_args(argv)
    {"sizing": sizing, "substep": substep, "kepler": kepler, "timing": timing}[args.what]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
