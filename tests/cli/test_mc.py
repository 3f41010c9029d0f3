"""`boostsim mc` as a user runs it (subprocess), on the C guidance (fast runs), few runs each:

* a campaign on a real LocalCluster of 2 worker processes gives the same table, byte for byte,
  as 1 worker, as an external cluster started with `dask scheduler` / `dask worker`, and as an
  interrupted (Ctrl-C, SIGTERM) and resumed campaign (12 runs, so that the signal lands mid-campaign also under load);
* a worker killed mid-campaign: its run is recorded `crashed`, the campaign completes;
* malformed dispersion files and a mismatched --resume: exit 2, one line naming the entry.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from boostsim.montecarlo.table import read

BIN = Path(sys.executable).parent
RUNS, SEED = 4, 7


def mc(*args: str, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "boostsim"), "mc", *args, "--no-progress"], capture_output=True, text=True,
                          timeout=timeout, **kw)


def start_mc(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "boostsim"), "mc", *args, "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_rows(table: Path, n: int, proc: subprocess.Popen, timeout: float = 240) -> None:
    """Wait until ``table`` has at least ``n`` finished runs."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if table.exists() and len(table.read_text().splitlines()) - 1 >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    raise AssertionError(f"{table}: fewer than {n} runs after {timeout} s")


@pytest.fixture(scope="module")
def c_ssp(build_dir: Path) -> Path:
    """The system with GuidanceC (fast: a table, no re-plans), so the campaigns here stay short."""
    return build_dir / "BoostAscent-CGuidance.ssp"


@pytest.fixture(scope="module")
def reference(c_ssp: Path, tmp_path_factory) -> Path:
    """The campaign on a LocalCluster of 2 worker processes."""
    out = tmp_path_factory.mktemp("mc") / "two"
    tmp = tmp_path_factory.mktemp("mc-tmpdir")
    p = mc(str(c_ssp), "--runs", str(RUNS), "--seed", str(SEED), "--workers", "2", "--out", str(out),
           env={**os.environ, "TMPDIR": str(tmp)})
    assert p.returncode == 0, p.stderr
    assert "on 2 workers" in p.stdout
    assert leftovers(tmp) == []
    return out


def leftovers(tmp: Path) -> list[str]:
    """What a campaign left in its TMPDIR besides distributed's scratch space (which distributed purges)."""
    return sorted(p.name for p in tmp.iterdir() if p.name != "dask-scratch-space")


def test_two_local_workers(reference: Path):
    rows = read(reference / "runs.csv")
    assert [r["run_id"] for r in rows] == [str(i) for i in range(RUNS)]
    assert all(r["outcome"] == "orbit" for r in rows)
    assert len({r["Vehicle.thrust"] for r in rows}) == RUNS  # dispersed
    timing = read(reference / "timing.csv")
    assert len({t["worker"] for t in timing}) == 2  # both processes flew
    assert any(t["fresh_instance"] == "false" for t in timing)  # FMU instances reused (fmi2Reset)
    text = (reference / "mc_report.md").read_text()
    assert "Clopper-Pearson" in text and f"{RUNS} of {RUNS} runs reached the target orbit" in text
    for png in ("mc_histograms.png", "mc_cutoff_ellipse.png", "mc_payload_cdf.png", "mc_failures.png"):
        assert (reference / png).stat().st_size > 1000


def test_one_worker_gives_the_same_table(c_ssp: Path, reference: Path, tmp_path: Path):
    p = mc(str(c_ssp), "--runs", str(RUNS), "--seed", str(SEED), "--workers", "1", "--out", str(tmp_path / "one"))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "one" / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()


#: runs of the interrupted campaign: enough that the signal, sent once the first run is in the table,
#: lands before the last one has flown also on a loaded machine (~0.25 s a run with GuidanceC)
STOPPED_RUNS = 12


@pytest.fixture(scope="module")
def stopped_reference(c_ssp: Path, tmp_path_factory) -> Path:
    """The uninterrupted campaign of STOPPED_RUNS runs (2 workers)."""
    out = tmp_path_factory.mktemp("mc") / "uninterrupted"
    p = mc(str(c_ssp), "--runs", str(STOPPED_RUNS), "--seed", str(SEED), "--workers", "2", "--out", str(out))
    assert p.returncode == 0, p.stderr
    return out


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_then_resumed(c_ssp: Path, stopped_reference: Path, tmp_path: Path, sig: int, code: int):
    """Ctrl-C or SIGTERM mid-campaign: 130/143, the finished runs kept and the report written; --resume
    completes the same table."""
    out = tmp_path / "stopped"
    args = (str(c_ssp), "--runs", str(STOPPED_RUNS), "--seed", str(SEED), "--workers", "1", "--out", str(out))
    proc = start_mc(*args)
    wait_rows(out / "runs.csv", 1, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert f"interrupted by {signal.Signals(sig).name}: continue with --resume --out {out}" in err
    assert "Traceback" not in err and (out / "mc_report.md").is_file()
    assert 1 <= len(read(out / "runs.csv")) < STOPPED_RUNS
    again = mc(*args, "--resume")
    assert again.returncode == 0, again.stderr
    assert (out / "runs.csv").read_bytes() == (stopped_reference / "runs.csv").read_bytes()
    assert len(read(out / "timing.csv")) == STOPPED_RUNS


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_cluster_through_scheduler(c_ssp: Path, reference: Path, tmp_path: Path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0")
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard",
                                           "--host", "127.0.0.1"], stdout=subprocess.DEVNULL,
                                          stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        p = mc(str(c_ssp), "--runs", str(RUNS), "--seed", str(SEED), "--scheduler", address, "--out",
               str(tmp_path / "ext"))
        assert p.returncode == 0, p.stderr
        assert "on 2 workers" in p.stdout
        assert (tmp_path / "ext" / "runs.csv").read_bytes() == (reference / "runs.csv").read_bytes()
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


def test_killed_worker_is_recorded_crashed(c_ssp: Path, reference: Path, tmp_path: Path):
    import psutil

    out = tmp_path / "killed"
    runs = 6
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    proc = subprocess.Popen([str(BIN / "boostsim"), "mc", str(c_ssp), "--runs", str(runs), "--seed", str(SEED),
                             "--workers", "2", "--out", str(out), "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "TMPDIR": str(tmp)})
    wait_rows(out / "runs.csv", 1, proc)
    workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if "spawn_main" in " ".join(c.cmdline())]
    assert len(workers) == 2
    workers[0].send_signal(signal.SIGKILL)
    stdout, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    rows = read(out / "runs.csv")
    assert [r["run_id"] for r in rows] == [str(i) for i in range(runs)]
    crashed = [r for r in rows if r["outcome"] == "crashed"]
    assert crashed and all("worker died" in r["reason"] for r in crashed)
    ref = {r["run_id"]: r for r in read(reference / "runs.csv")}
    for r in rows:  # every run that flew equals the reference's (same seed, same run id)
        if r["outcome"] != "crashed" and r["run_id"] in ref:
            assert r == ref[r["run_id"]]
    assert "crashed" in (out / "mc_report.md").read_text()
    assert leftovers(tmp) == []  # the killed worker's extracted system is in its scratch space, not left in /tmp


BAD = {
    "unknown variable": ('[thrust]\nvariables = ["Vehicle.thrustt"]\nsigma3 = 0.03\n', "[thrust] unknown variable"),
    "negative sigma": ('[isp]\nvariables = ["Vehicle.isp"]\nsigma3 = -0.01\n', "[isp] negative sigma"),
    "unit mismatch": ('[m0]\nvariables = ["Vehicle.m0"]\nmode = "absolute"\nunit = "ft"\nsigma3 = 100.0\n',
                      "[m0] unit mismatch"),
    "relative with a unit": ('[m0]\nvariables = ["Vehicle.m0"]\nunit = "slug"\nsigma3 = 0.01\n', "[m0] unit mismatch"),
    "not TOML": ("[thrust\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_malformed_dispersion_file(c_ssp: Path, tmp_path: Path, case: str):
    text, message = BAD[case]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = mc(str(c_ssp), "--runs", "2", "--dispersions", str(f), "--out", str(tmp_path / "o"))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and str(f) in lines[0], p.stderr
    assert not (tmp_path / "o" / "runs.csv").exists()


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_the_nominal_flight_stops_and_leaves_nothing(build_dir: Path, tmp_path: Path, sig: int,
                                                                   code: int):
    """A signal before the first run (while the reference mission flies: the adaptive guidance, ~1 s) ends
    the command at once, one line, and a new campaign leaves no folder behind (the interrupted flight is
    not kept as the reference)."""
    out = tmp_path / "new"
    proc = subprocess.Popen([str(BIN / "boostsim"), "mc", str(build_dir / "BoostAscent.ssp"), "--runs", "2", "--out",
                             str(out), "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.stdout.readline().startswith("flying the nominal mission")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    message = f"error: interrupted by {signal.Signals(sig).name} before any run was flown"
    if err.strip() == f"{message}: continue with --resume --out {out}":
        # on a loaded machine the ~1 s reference flight can end before the signal lands: the flown
        # reference is then kept (and only it), which --resume continues
        assert len((out / "runs.csv").read_text().splitlines()) <= 1  # the header, no run
        pytest.skip("the signal landed after the reference flight (loaded machine): that window is checked")
    assert err.strip() == message, err
    assert not out.exists()


@pytest.mark.parametrize("args, message", [
    (("--seed", "-1"), "error: --seed -1: must be an integer >= 0"),
    (("--scheduler", "garbage"), "error: --scheduler garbage: missing port number in address 'garbage'"),
    (("--out", "{file}"), "error: --out {file}: exists and is not a folder"),
])
def test_bad_options_exit_2_before_anything_flies(c_ssp: Path, tmp_path: Path, args, message: str):
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    args = tuple(x.format(file=a_file) for x in args)
    out = ("--out", str(tmp_path / "o")) if "--out" not in args else ()
    p = mc(str(c_ssp), "--runs", "2", *args, *out)
    assert p.returncode == 2, p.stdout + p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(message.format(file=a_file)), p.stderr
    assert "flying" not in p.stdout and not (tmp_path / "o").exists()


def test_resume_with_another_seed_is_refused(c_ssp: Path, reference: Path, tmp_path: Path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    p = mc(str(c_ssp), "--runs", str(RUNS + 1), "--seed", str(SEED + 1), "--resume", "--out", str(out))
    assert p.returncode == 2 and "another seed" in p.stderr and "Traceback" not in p.stderr
    p = mc(str(c_ssp), "--runs", str(RUNS), "--seed", str(SEED), "--out", str(out))  # no --resume: not overwritten
    assert p.returncode == 2 and "--resume" in p.stderr


def test_unreachable_scheduler(c_ssp: Path, tmp_path: Path):
    p = mc(str(c_ssp), "--runs", "2", "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "cannot connect to the scheduler" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()  # nothing written: the same command works once the cluster is up
