"""The terminal plan (payload.optimise_terminal_slope, once per mission at h*) is the plain bounded
search over h*' with its evaluations sharing one Replan: the velocity grid built once, every
evaluation after the first warm-started from the last, the returned Evaluation the search's own
(no extra solve). Warm starts move a solution only within the Newton tolerance, so the search
takes the same trial slopes as one whose every evaluation is cold, to rounding.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from fmus.guidance import payload
from fmus.guidance.scalar_search import minimise_bounded
from fmus.guidance.spline import Profile

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import bench_guidance  # noqa: E402

SETTINGS = bench_guidance.settings_0ffa4e1()
MODEL = bench_guidance.onboard_model(bench_guidance.VEHICLE_0FFA4E1, SETTINGS)
NAV = bench_guidance.FIXED_STATES["terminal"]
ARGS = ((NAV.v_i, NAV.h), NAV.mass, MODEL, SETTINGS.targets(), bench_guidance.hp_of(NAV))


def _traced(run, monkeypatch) -> tuple[object, list[float], list[int], int]:
    """run()'s result, the trial slopes of its batches of solves, the batch sizes, the grids built."""
    slopes, batches, grids = [], [], []
    evaluate_many, velocity_grid = payload._evaluate_many, payload.velocity_grid

    def counting(profiles, *args, **kwargs):
        slopes.extend(p.segments[0].hp0 for p in profiles)
        batches.append(len(profiles))
        return evaluate_many(profiles, *args, **kwargs)

    def grid(*args, **kwargs):
        grids.append(1)
        return velocity_grid(*args, **kwargs)

    monkeypatch.setattr(payload, "_evaluate_many", counting)
    monkeypatch.setattr(payload, "velocity_grid", grid)
    try:
        return run(), slopes, batches, len(grids)
    finally:
        monkeypatch.undo()


def _cold_search() -> tuple[float, payload.Evaluation, int]:
    """The same search with every evaluation cold (no Replan)."""
    (v0, h0), m_start, model, targets, hp_guess = ARGS

    def ev_for(hp: float) -> payload.Evaluation:
        return payload.evaluate(Profile.single(v0, h0, hp, targets.vf, targets.hf, targets.hpf), model, m_start, targets)

    hp_hi = max(4.0 * abs(targets.hf - h0) / max(targets.vf - v0, 1.0), 2.0 * abs(hp_guess), 1.0)
    found = minimise_bounded(lambda hp: -ev_for(hp).cost, 0.0, hp_hi, xatol=1e-2)
    return found.x, ev_for(found.x), found.evaluations


def test_terminal_plan_is_the_cold_search_warm_started(monkeypatch) -> None:
    (hp, ev), slopes, batches, grids = _traced(lambda: payload.optimise_terminal_slope(*ARGS), monkeypatch)
    (hp_cold, ev_cold, n_cold), slopes_cold, _, grids_cold = _traced(_cold_search, monkeypatch)
    assert grids == 1 and grids_cold == len(slopes_cold)  # the grid once per plan, not per trial
    assert batches == [1] * n_cold  # one solve per trial slope, none for the result (the search's own)
    assert len(slopes_cold) == n_cold + 1  # (the cold search solves its result again)
    # the warm evaluations differ from cold ones by < 1e-7 in J (docs/replan-evaluation.md, session 5), so
    # the bounded search's later trials part a little (1e-9 relative from the 4th, 1e-4 from the 8th here):
    # its first trials are the same, its end is within its own tolerance (xatol = 1e-2 s), so is the cost
    assert slopes[:3] == pytest.approx(slopes_cold[:3], rel=1e-12, abs=0.0)
    assert slopes == pytest.approx(slopes_cold[:-1], rel=1e-3, abs=0.0)
    assert hp in slopes and hp == pytest.approx(hp_cold, abs=1e-2)
    assert ev.J == pytest.approx(ev_cold.J, abs=1e-7) and ev.cost == pytest.approx(ev_cold.cost, abs=1e-7)


def test_terminal_plan_is_deterministic() -> None:
    """Bit-identical in one process (the Replan is the plan's own, nothing carried between plans)."""
    first, second = payload.optimise_terminal_slope(*ARGS), payload.optimise_terminal_slope(*ARGS)
    assert first[0] == second[0] and first[1].J == second[1].J and first[1].penalty == second[1].penalty


def test_bench_times_the_terminal_plan_by_stage() -> None:
    """benchmarks/bench_guidance.py --terminal-stages as typed: every stage and the evaluation count."""
    import subprocess

    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_guidance.py"), "--terminal-stages",
                           "--repeat", "1"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for stage in ("coarse solves", "refinement solves", "dynamic solve", "mass marches", "the rest", "all evaluations"):
        assert stage in proc.stdout
    assert "19 evaluations" in proc.stdout  # the search's trials from the fixed terminal state
