"""Median wall time of the payload evaluation alone: one ``evaluate_many`` batch, and the batches of a re-plan.

Usage::

    python benchmarks/bench_evaluate.py [--repeat 7] [--vehicle defaults|0ffa4e1] [--batches FILE] [--scaling]
                                        [--dump FILE] [--compare FILE] [--tree DIR]

The batches are recorded from ``GuidanceComputer.plan`` in both modes (paper: SIGNUM, scipy: L-BFGS-B,
which evaluates one profile at a time) for the re-plan cases of benchmarks/bench_guidance.py (launch,
q exit, past V_1), then replayed, in the same order, into a
fresh ``payload.Replan`` (so the warm starts are those of the re-plan) and timed:

- ``batch of 1`` / ``batch of 3``: median time of the replayed batches with that many new profiles
  (not evaluated before in the re-plan: ``best_start``'s candidates; each SIGNUM step's profile with
  its two penalty differences; a penalty difference alone); ``batches`` and ``profiles`` count
  those that evaluated something;
- ``all batches``: the replay of every batch of the re-plan (the evaluation part of its wall time);
- ``fastest``: the sum over the batches that evaluated something of each one's fastest replay (less
  disturbed by other processes than the median), and ``ms/profile`` that divided by ``profiles``.

``--scaling`` adds the time of one batch of k = 1, 2, 3, 5, 9 new profiles (SIGNUM-like neighbours of the
launch optimum, in a Replan warmed by one evaluation), which says what a profile costs once the batch's
fixed part is paid.

``--dump FILE`` writes every replayed profile's (J, penalty, feasible) to a JSON file;
``--compare FILE`` reads such a file (e.g. made with ``--tree`` on an older checkout) and prints the
largest change of J (absolute and relative), of the penalty and of the cost J - penalty, profile by profile,
per re-plan and over all of them.
``--batches FILE`` replays the batches pickled in FILE (recorded and written there if it does not exist),
so that two checkouts evaluate the same profiles (L-BFGS-B's path, unlike SIGNUM's lattice, moves
with any change of J in the last digits). ``--tree DIR`` times the ``fmus`` package of another
checkout.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import math
import os
import pickle
import statistics
import sys
import time
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_guidance as bg  # noqa: E402  (puts the --tree checkout, or this one, first on sys.path)
from fmus.guidance import payload  # noqa: E402
from fmus.guidance.computer import GuidanceComputer, GuidanceSettings  # noqa: E402
from fmus.vehicle.dynamics import Vehicle, VehicleParams  # noqa: E402


def record(model, settings, pad, states, mode: str) -> dict[str, list]:
    """The evaluate_many batches of a re-plan in ``mode`` per case: (profiles, m_start, targets)."""
    out = {}
    fresh = GuidanceComputer(model, dataclasses.replace(settings, mode=mode))
    warm = copy.deepcopy(fresh)
    assert warm.plan(pad, 0.0)
    original = payload.evaluate_many
    for name, base, nav in [("launch", fresh, pad)] + [(n, warm, states[n]) for n in ("q exit", "past V_1")]:
        batches: list = []

        def recording(profiles, model_, m_start, targets, replan, _b=batches):
            _b.append((list(profiles), m_start, targets))
            return original(profiles, model_, m_start, targets, replan)

        def single(profile, model_, m_start, targets, replan=None, _b=batches):
            _b.append(([profile], m_start, targets))
            return original([profile], model_, m_start, targets, replan if replan is not None else payload.Replan())[0]

        payload.evaluate_many, evaluate = recording, payload.evaluate
        payload.evaluate = single
        try:
            copy.deepcopy(base).plan(nav, bg.hp_of(nav) if name != "launch" else 0.0)
        finally:
            payload.evaluate_many, payload.evaluate = original, evaluate
        out[f"{mode}/{name}"] = batches
    return out


def replay(model, batches) -> tuple[list[float], list, list[int]]:
    """Evaluate the batches in order into one fresh Replan: the time of each batch, the evaluations and
    how many profiles of each batch were new (not evaluated before in the re-plan)."""
    replan = payload.Replan()
    times, evaluations, new = [], [], []
    for profiles, m_start, targets in batches:
        new.append(len({p for p in profiles if (p, m_start, targets) not in replan.evaluations}))
        t0 = time.perf_counter()
        evs = payload.evaluate_many(profiles, model, m_start, targets, replan)
        times.append(time.perf_counter() - t0)
        evaluations.extend(evs)
    return times, evaluations, new


def scaling(model, settings, pad, repeat: int) -> None:
    """Median time of one evaluate_many batch of k new profiles near the launch optimum."""
    targets = settings.targets()
    start = (pad.v_i, max(pad.h, 0.0), 0.0)
    h1, h1p = settings.h1_guess, settings.h1p_guess
    print(f"  one batch of k new profiles (launch, around h_1 = {h1:.0f} m, h_1' = {h1p:.1f} s), median of {repeat}:")
    for k in (1, 2, 3, 5, 9):
        times = []
        for r in range(repeat):
            replan = payload.Replan()
            payload.evaluate(payload.build_profile(start, targets, h1, h1p), model, pad.mass, targets, replan)
            shift = 1.0 + 0.1 * r  # other profiles every repeat (the Replan memo would answer a revisited one)
            profiles = [payload.build_profile(start, targets, h1 + (i + 1) * shift * 0.02 * targets.step_h1,
                                              h1p + shift * 0.02 * targets.step_h1p * (i % 2)) for i in range(k)]
            t0 = time.perf_counter()
            payload.evaluate_many(profiles, model, pad.mass, targets, replan)
            times.append(time.perf_counter() - t0)
        med = 1e3 * statistics.median(times)
        print(f"    k = {k}: {med:6.2f} ms ({med / k:5.2f} ms per profile)")


def _print_changes(label: str, pairs: list) -> None:
    """The largest changes of J (absolute and relative), of the penalty and of the cost J - penalty
    between (J, penalty, feasible) rows of a reference and of this run."""
    dj = max(abs(b[0] - a[0]) for a, b in pairs)
    dj_rel = max(abs(b[0] - a[0]) / abs(a[0]) for a, b in pairs)
    dp = max(abs(b[1] - a[1]) for a, b in pairs)
    dc = max(abs((b[0] - b[1]) - (a[0] - a[1])) for a, b in pairs)
    flips = sum(a[2] != b[2] for a, b in pairs)
    print(f"  {label}: {len(pairs)} profiles, max |dJ| = {dj:.2e} (|dJ|/J {dj_rel:.2e}), "
          f"max |d penalty| = {dp:.2e}, max |d cost| = {dc:.2e}, feasibility changed: {flips}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--vehicle", choices=("defaults", "0ffa4e1"), default="defaults")
    ap.add_argument("--dump", type=Path)
    ap.add_argument("--compare", type=Path)
    ap.add_argument("--tree", type=Path)
    ap.add_argument("--scaling", action="store_true", help="also time batches of 1, 2, 3, 5, 9 new profiles")
    ap.add_argument("--batches", type=Path, help="replay the batches pickled in this file (written if missing)")
    args = ap.parse_args(argv)
    if args.compare is not None and not args.compare.is_file():
        ap.error(f"--compare {args.compare}: no such file (write one with --dump)")
    if args.vehicle == "defaults":
        params, settings = VehicleParams(), GuidanceSettings()
        model = bg.onboard_model(params, settings)
        states = bg.fly_states(model, params, settings)
    else:
        params, settings = bg.VEHICLE_0FFA4E1, bg.settings_0ffa4e1()
        model = bg.onboard_model(params, settings)
        states = bg.FIXED_STATES
    pad = bg.navigation(Vehicle(params).observe())
    if args.batches and args.batches.exists():
        recorded = pickle.loads(args.batches.read_bytes())
    else:
        recorded = {**record(model, settings, pad, states, "paper"), **record(model, settings, pad, states, "scipy")}
        if args.batches:
            args.batches.write_bytes(pickle.dumps(recorded))
    print(f"payload evaluation of {Path(payload.__file__).resolve().parents[2]}, vehicle {args.vehicle}, "
          f"median of {args.repeat} replays")
    print(f"  {'case':15s} {'batches':>7s} {'profiles':>8s} {'batch of 1 ms':>13s} {'batch of 3 ms':>13s} "
          f"{'all batches ms':>14s} {'fastest ms':>13s} {'ms/profile':>9s}")
    dumped: dict[str, list] = {}
    for name, batches in recorded.items():
        per_size: dict[int, list[float]] = {1: [], 3: []}
        totals = []
        fastest = [math.inf] * len(batches)
        for _ in range(args.repeat):
            times, evaluations, new = replay(model, batches)
            totals.append(sum(times))
            fastest = [min(f, t) for f, t in zip(fastest, times)]
            for k, t in zip(new, times):
                if k in per_size:
                    per_size[k].append(t)
        least = sum(f for f, k in zip(fastest, new) if k)  # robust to the other sessions' load
        dumped[name] = [(ev.J, ev.penalty, ev.feasible) for ev in evaluations]
        med = {k: (f"{1e3 * statistics.median(v):13.2f}" if v else f"{'-':>13s}") for k, v in per_size.items()}
        print(f"  {name:15s} {sum(k > 0 for k in new):7d} {sum(new):8d} {med[1]} {med[3]} "
              f"{1e3 * statistics.median(totals):14.1f} {1e3 * least:13.1f} {1e3 * least / max(sum(new), 1):9.2f}")
    print(f"  (load average {' '.join(f'{x:.2f}' for x in os.getloadavg())})")
    if args.scaling:
        scaling(model, settings, pad, args.repeat)
    if args.dump:
        args.dump.write_text(json.dumps(dumped))
    if args.compare:
        ref = json.loads(args.compare.read_text())
        everything: list = []
        for name, rows in dumped.items():
            pairs = list(zip(ref[name], rows))
            everything += pairs
            _print_changes(f"{name:15s} vs {args.compare.name}", pairs)
        _print_changes(f"{'all':15s} vs {args.compare.name}", everything)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
