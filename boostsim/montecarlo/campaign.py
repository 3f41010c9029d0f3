"""Monte Carlo campaigns on Dask distributed: draw, fly every run on a worker, append the table.

Execution: a ``distributed.LocalCluster`` of process workers (one thread each; default one per
core), or an existing cluster (``--scheduler tcp://host:port``, started with ``dask scheduler`` /
``dask worker``). A worker plugin (:class:`SystemOnWorker`) carries the .ssp to every worker,
which extracts it once and keeps an :class:`orchestrator.session.Session` (FMUs instantiated once,
``fmi2Reset`` between runs). Each run's draws are made on the client from (seed, run id) only
(:mod:`.dispersions`); results come back with :func:`distributed.as_completed` and are appended at
once to ``runs.csv`` (:mod:`.table`). A run whose worker dies is recorded ``crashed`` (the local
scheduler allows no retry of a task that killed its worker; give an external scheduler
``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0`` for the same) and the campaign goes on.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import numpy as np
from distributed import WorkerPlugin

from .dispersions import DispersionSet
from .table import Table

TABLE, TIMING, META = "runs.csv", "timing.csv", "campaign.json"
PLUGIN_NAME = "boostsim-mc-system"
#: outcome of a run: reached the target orbit / flew but missed it / an FMU failed / its worker died /
#: the task raised (a bug)
OUTCOMES = ("orbit", "no orbit", "failed", "crashed", "error")
#: mission summary values tabulated per run (boostsim.mission.KEYS, in their paper units)
SUMMARY_COLUMNS = ("t_cutoff_s", "h_cutoff_ft", "V_cutoff_fps", "gamma_i_cutoff_deg", "altitude_error_ft",
                   "payload_ratio", "apogee_ft", "perigee_ft", "q_max_psf", "q_boundary_dev_pct", "throttle_min",
                   "replans", "steps")
#: per-run values computed from the recorded signals (see :func:`flight_extras`)
EXTRA_COLUMNS = ("q_limit_psf", "q_over_limit_s", "throttle_floor_s", "gimbal_limit_s")
TIMING_COLUMNS = ("run_id", "wall_s", "cpu_s", "worker", "fresh_instance")
GIMBAL_TOL = 1e-9  # rad: "at the limit"
THROTTLE_TOL = 1e-9


class CampaignError(ValueError):
    """A campaign that cannot start (bad resume, unusable system); the message says why."""


def table_columns(dispersions: DispersionSet) -> list[str]:
    return ["run_id", "outcome", "reason", *dispersions.columns, *SUMMARY_COLUMNS, *EXTRA_COLUMNS]


# -- on the worker ---------------------------------------------------------------------------------
def flight_extras(result: Any, params: dict[str, Any]) -> dict[str, Any]:
    """Time above the q limit, at the throttle floor and at a gimbal limit (s, while burning)."""
    from fmus.common.units import PSF
    from fmus.guidance.computer import GuidanceSettings

    nominal = GuidanceSettings()
    sig, t = result.signals, np.asarray(result.time)
    q_lim = float(params.get("Guidance.q_max", nominal.q_max))
    out: dict[str, Any] = {"q_limit_psf": q_lim / PSF, "q_over_limit_s": None, "throttle_floor_s": None,
                           "gimbal_limit_s": None}
    if len(t) < 2:
        return out
    dt = np.diff(t, append=t[-1])  # each sample stands for the step that follows it
    cutoff = sig.get("Guidance.cutoff")
    flying = np.ones(len(t), bool) if cutoff is None else ~np.asarray(cutoff, bool)
    lifted = sig.get("Vehicle.lifted_off")
    if lifted is not None:
        flying &= np.asarray(lifted, bool)
    if "Vehicle.q" in sig:
        out["q_over_limit_s"] = float(dt[flying & (sig["Vehicle.q"] > q_lim)].sum())
    if "Guidance.throttle" in sig:
        floor = float(params.get("Guidance.throttle_min", nominal.throttle_min))
        out["throttle_floor_s"] = float(dt[flying & (sig["Guidance.throttle"] <= floor + THROTTLE_TOL)].sum())
    if "Guidance.theta_T" in sig:
        lo = float(params.get("Guidance.theta_min", nominal.theta_min))
        hi = float(params.get("Guidance.theta_max", nominal.theta_max))
        th = sig["Guidance.theta_T"]
        at = (th <= lo + GIMBAL_TOL) | (th >= hi - GIMBAL_TOL)
        out["gimbal_limit_s"] = float(dt[flying & at].sum())
    return out


def outcome_of(summary: dict[str, Any], result: Any) -> tuple[str, str]:
    status = summary["status"]
    if status == "orbit":
        return "orbit", ""
    if not result.ok:
        return "failed", status.removeprefix("failed: ")
    return "no orbit", status.removeprefix("missed: ")


class SystemOnWorker(WorkerPlugin):
    """Worker plugin: the system extracted once per worker, its FMUs kept in a reusable session."""

    name = PLUGIN_NAME

    def __init__(self, ssp_name: str, ssp_bytes: Optional[bytes], ssp_path: str, reuse: bool = True) -> None:
        self.ssp_name, self.ssp_bytes, self.ssp_path, self.reuse = ssp_name, ssp_bytes, ssp_path, reuse
        self.session: Any = None
        self._dir: Optional[str] = None

    def setup(self, worker: Any = None) -> None:
        from orchestrator.session import Session

        scratch = getattr(worker, "local_directory", None)
        if scratch:
            # everything this worker process extracts (the system, its FMUs) goes into the worker's scratch
            # directory, which distributed removes with the worker, also with one that was killed
            tempfile.tempdir = scratch
        path = self.ssp_path
        if self.ssp_bytes is not None:  # shipped: works on workers of other machines too
            self._dir = tempfile.mkdtemp(prefix="boostsim-mc-")
            path = os.path.join(self._dir, self.ssp_name)
            with open(path, "wb") as f:
                f.write(self.ssp_bytes)
        self.session = Session(path, reuse=self.reuse)

    def teardown(self, worker: Any = None) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None
        if self._dir:
            shutil.rmtree(self._dir, ignore_errors=True)


def _plugin() -> SystemOnWorker:
    from distributed import get_worker

    return get_worker().plugins[PLUGIN_NAME]


def fly(run_id: int, values: dict[str, float]) -> dict[str, Any]:
    """One run on this worker (the task): its table row and timing."""
    from boostsim import mission

    t0, cpu0 = time.perf_counter(), time.process_time()
    session = _plugin().session
    fresh_before = session.instantiations
    params = mission.used_parameters(session.system, values)
    result = session.run(values)
    summary = mission.summarize(result, params.get("Vehicle.m0"), params)
    outcome, reason = outcome_of(summary, result)
    row: dict[str, Any] = {"run_id": run_id, "outcome": outcome, "reason": reason, **values}
    row.update({k: summary.get(k) for k in SUMMARY_COLUMNS})
    row.update(flight_extras(result, params))
    timing = {"run_id": run_id, "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - cpu0,
              "worker": f"{os.uname().nodename}:{os.getpid()}",
              "fresh_instance": session.instantiations > fresh_before}
    return {"row": row, "timing": timing}


# -- on the client ---------------------------------------------------------------------------------
@dataclass
class Campaign:
    """What to fly: the system, the dispersions, the seed and the number of runs."""

    ssp: Path
    dispersions: DispersionSet
    seed: int
    runs: int
    out: Path
    workers: Optional[int] = None  # LocalCluster size (default: one per core)
    scheduler: Optional[str] = None  # an existing cluster instead
    resume: bool = False
    reuse: bool = True  # keep FMU instances between runs (fmi2Reset)
    command: str = "boostsim mc"

    def meta(self) -> dict[str, Any]:
        return {"system": self.ssp.name, "system_sha256": hashlib.sha256(self.ssp.read_bytes()).hexdigest(),
                "dispersions": str(self.dispersions.path),
                "dispersions_sha256": hashlib.sha256(self.dispersions.text.encode()).hexdigest(),
                "seed": self.seed}


@dataclass
class Outcome:
    """A finished (or interrupted) campaign."""

    table: Path
    counts: dict[str, int] = field(default_factory=dict)
    flown: int = 0  # runs flown in this invocation
    wall_s: float = 0.0  # the whole invocation: cluster start, runs, shutdown
    flying_s: float = 0.0  # from submitting the runs to the last result
    interrupted: bool = False
    workers: int = 0


def _check_resume(c: Campaign) -> None:
    meta_path, table_path = c.out / META, c.out / TABLE
    if not c.resume:
        if table_path.exists():
            raise CampaignError(f"{table_path} exists: continue it with --resume, or choose another --out")
        return
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        new = c.meta()
        for key in ("system_sha256", "dispersions_sha256", "seed"):
            if old.get(key) != new[key]:
                raise CampaignError(f"--resume: {meta_path} was made with another {key.split('_')[0]} "
                                    f"({old.get(key)!r} != {new[key]!r})")


def _client(c: Campaign) -> tuple[Any, Any]:
    import logging

    import dask
    from distributed import Client, LocalCluster

    if c.scheduler:
        try:
            return Client(c.scheduler, timeout="10s"), None
        except ValueError as e:  # not an address (distributed's parser)
            raise CampaignError(f"--scheduler {c.scheduler}: {e} (e.g. tcp://127.0.0.1:8786)") from None
    n = c.workers or os.cpu_count() or 1
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    return Client(cluster), cluster


@contextmanager
def _held_interrupts() -> Iterator[None]:
    """SIGINT/SIGTERM while the cluster starts are held until it has started, then handled as they would
    have been (an interrupted start leaves distributed's processes in a state it cannot close cleanly)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        for s in held[:1]:
            handler = previous[s]
            if callable(handler):
                handler(s, None)
            elif handler == signal.SIG_DFL:
                raise KeyboardInterrupt


def nominal_row(c: Campaign) -> dict[str, Any]:
    """The undispersed mission flown once on the client (reference of the report)."""
    from boostsim.flight import FlightCase, fly

    flown = fly(FlightCase(system=Path(c.ssp)))
    result, params, summary = flown.result, flown.params, flown.mission_summary
    if result.stop_reason == "interrupted":  # Ctrl-C stopped the flight: not a reference, stop the campaign
        raise KeyboardInterrupt
    row = {k: summary.get(k) for k in SUMMARY_COLUMNS}
    row.update(flight_extras(result, params))
    row["outcome"] = outcome_of(summary, result)[0]
    return row


def run(c: Campaign, progress: Optional[Callable[[int, int, int], None]] = None,
        log: Callable[[str], None] = print) -> Outcome:
    """Fly the campaign's missing runs; ``progress(done, total, failures)`` after each one."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    _check_resume(c)
    t0 = time.perf_counter()
    early = _client(c) if c.scheduler else None  # an unreachable scheduler fails before any file is made
    new_out = not c.out.exists()
    c.out.mkdir(parents=True, exist_ok=True)
    columns = table_columns(c.dispersions)
    table, timing = Table(c.out / TABLE, columns), Table(c.out / TIMING, list(TIMING_COLUMNS))
    try:
        table.open(c.resume)
        timing.open(c.resume)
    except ValueError as e:
        raise CampaignError(str(e)) from e
    meta_path = c.out / META
    meta = json.loads(meta_path.read_text()) if c.resume and meta_path.exists() else {}
    meta.update(c.meta())
    meta["runs"] = max(int(meta.get("runs", 0)), c.runs)
    meta["command"] = c.command
    meta["blind_guidance"] = c.dispersions.guidance_blind()
    if "nominal" not in meta:
        log("flying the nominal mission ...")
        try:
            meta["nominal"] = nominal_row(c)
        except KeyboardInterrupt:  # nothing flown yet: a new campaign leaves nothing behind
            table.close(sort=False)
            timing.close(sort=False)
            if not c.resume:
                for made in (table.path, timing.path):
                    made.unlink(missing_ok=True)
                if new_out:
                    shutil.rmtree(c.out, ignore_errors=True)
            raise
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")

    todo = [i for i in range(c.runs) if i not in table.rows]
    failures = sum(1 for ln in table.rows.values() if ",orbit," not in ln)
    done = len(table.rows)
    out = Outcome(c.out / TABLE)
    if not todo:
        table.close()
        timing.close()
        if early is not None:
            early[0].close()
        out.counts = _counts(table)
        return out
    client = cluster = None
    try:
        with _held_interrupts():
            client, cluster = early or _client(c)
        out.workers = len(client.scheduler_info()["workers"])
        data = c.ssp.read_bytes() if c.ssp.suffix.lower() == ".ssp" else None
        client.register_plugin(SystemOnWorker(c.ssp.name, data, str(c.ssp.resolve()), c.reuse), name=PLUGIN_NAME)
        token = uuid.uuid4().hex[:8]
        draws = {i: c.dispersions.draw(c.seed, i) for i in todo}
        futures = {client.submit(fly, i, draws[i], key=f"boostsim-mc-{token}-{i}", pure=False): i for i in todo}
        if progress:
            progress(done, c.runs, failures)
        t_submit = time.perf_counter()
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    res = fut.result()
                    row, tim = res["row"], res["timing"]
                except KilledWorker as e:
                    row = {"run_id": i, "outcome": "crashed", "reason": f"worker died: {e}", **draws[i]}
                    tim = {"run_id": i}
                except Exception as e:  # a bug in a task: recorded, the campaign goes on
                    row = {"run_id": i, "outcome": "error", "reason": f"{type(e).__name__}: {e}", **draws[i]}
                    tim = {"run_id": i}
                table.append(row)
                timing.append(tim)
                fut.release()
                done += 1
                out.flown += 1
                failures += row["outcome"] != "orbit"
                if progress:
                    progress(done, c.runs, failures)
        except KeyboardInterrupt:
            out.interrupted = True
        out.flying_s = time.perf_counter() - t_submit
    finally:
        out.wall_s = time.perf_counter() - t0
        table.close()
        timing.close()
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        except Exception:
            pass
    out.counts = _counts(table)
    return out


def _counts(table: Table) -> dict[str, int]:
    counts = {k: 0 for k in OUTCOMES}
    for ln in table.rows.values():
        counts[ln.split(",", 2)[1]] += 1
    return counts


def finite(x: Any) -> bool:
    return isinstance(x, float) and math.isfinite(x)
