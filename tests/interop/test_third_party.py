"""Our FMUs and BoostAscent.ssp outside this project's own master (numbers: docs/third-party.md).

* fmpy: each FMU alone under fmpy's own master (the ``fmpy simulate`` command, ``fmpy.simulate_fmu``)
  and the coupled system under fmpy's SSP runner (``fmpy.ssp.simulation.simulate_ssp``), with the
  limits of that runner pinned down.
* tests/support/hosts/host.c, a plain C FMI host run with an *empty* environment: the coupled nominal
  mission to cutoff, bit-identical with ``orchestrator.run(algorithm="jacobi")``; what a missing libpython,
  a wrong Python version or a broken numpy look like there.
* libcosim (Open Simulation Platform) through libcosimpy, and ecos (ecospy), on the *unchanged*
  BoostAscent.ssp (SI .ssv values, the OSP FixedStepAlgorithm annotation): what their SSP loaders
  apply, and the nominal mission to cutoff -- libcosim bit-identical with a Jacobi master on its
  nanosecond time grid, ecos bit-identical with orchestrator jacobi, both within MISSION_TOLERANCE
  of orchestrator.run.

Third-party engines run in fresh processes (``run_worker``), the orchestrator in this one; that
machinery, and the measurement script, are in tests/support/third_party.py.
"""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from support.chost import extract  # build_dir, ssp and host are tests/conftest.py's fixtures
from support.third_party import (
    HOST_STEPS, Mission, RECORD, ROOT, STATE, STEP, STEP_NS, SystemInfo, assert_same_mission, chost_arguments,
    connections_text, differences, fmpy_parameters, hidden_python_command, host_env, host_rows,
    libcosim_mission, orchestrator_mission, read_fmpy_csv, require_ecos, require_libcosim, run_clean,
    run_worker, ssv_text_of, system_info, with_ssv_value, with_text_edits)


@pytest.fixture(scope="module")
def info(ssp: Path) -> SystemInfo:
    return system_info(ssp)


@pytest.fixture(scope="module")
def reference(ssp: Path):
    """``reference("jacobi" | "gauss-seidel")``: the orchestrator's nominal mission, run once each."""
    cache: dict[str, Mission] = {}

    def get(algorithm: str) -> Mission:
        if algorithm not in cache:
            cache[algorithm] = orchestrator_mission(ssp, algorithm)
        return cache[algorithm]

    return get


def test_vehicle_fmu_in_fmpy_simulate_command(build_dir: Path, tmp_path: Path) -> None:
    """``fmpy simulate`` (its own CLI process and master), constant inputs: full throttle, 80 deg gimbal."""
    from fmpy import read_model_description

    fmpy_cli = Path(sys.executable).with_name("fmpy")
    command = [str(fmpy_cli) if fmpy_cli.exists() else "fmpy", "simulate", str(build_dir / "Vehicle.fmu"),
               "--start-values", "theta_T", "1.3962634015954636", "throttle", "1",
               "--stop-time", "20", "--step-size", "0.1", "--output-interval", "0.1",
               "--output-variables", "h", "V_i", "gamma_i", "m", "T", "q", "apogee",
               "--output-file", str(tmp_path / "vehicle.csv")]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = read_fmpy_csv(tmp_path / "vehicle.csv")
    assert len(out["time"]) == 201 and out["time"][-1] == pytest.approx(20.0)
    for name in ("h", "V_i", "gamma_i", "m", "T", "q", "apogee"):
        assert np.isfinite(out[name]).all(), name
    # fmpy knows nothing of the .ssp: the FMU flies its own defaults (the modelDescription start values;
    # those are written with 16 significant digits: thrust 4448221.6152605 for 4448221.6152604995)
    md = {v.name: v for v in read_model_description(str(build_dir / "Vehicle.fmu")).modelVariables}
    m0, thrust, isp, g0 = (float(md[n].start) for n in ("m0", "thrust", "isp", "g0"))
    assert out["m"][0] == pytest.approx(m0, rel=1e-15) and out["T"][1:] == pytest.approx(thrust, rel=1e-15)
    # constant mass flow T/(Isp g0) at full throttle: the rocket-equation mass after 20 s
    assert out["m"][-1] == pytest.approx(m0 - thrust / (isp * g0) * 20.0, rel=1e-12)
    # lifted off and climbing; by hand, at 80 deg: T/W sin 80 = 1.4128 x 0.98481 = 1.3913 at lift-off, 1.4957 after
    # 20 s (22,400 kg burnt): a = 3.84 m/s^2 rising by 0.0512 m/s^3, h = a t^2 / 2 + a' t^3 / 6 + the centrifugal
    # relief 0.0339 t^2 / 2 = 767 + 68 + 7 = 842 m
    assert out["h"][-1] > 700.0 and np.all(np.diff(out["h"][1:]) > 0)
    assert out["V_i"][-1] > out["V_i"][0]


def test_guidance_fmu_in_fmpy_simulate_fmu(build_dir: Path, info: SystemInfo, tmp_path: Path) -> None:
    """``fmpy.simulate_fmu`` (fmpy's master), constant inputs: the pad state at t = 0."""
    si = {(c, v): x for c, v, x in info.values}
    pad = {"h": 0.0, "V_i": 463.8181226399996, "gamma_i": 0.0, "V_e": 0.0, "gamma_e": 0.0,
           "m": si[("Vehicle", "m0")], "q": 0.0, "h_dot": 0.0, "V_i_dot": 5.44}
    result = run_worker("fmpy_fmu", tmp_path, fmu=str(build_dir / "Guidance.fmu"), stop_time=3.0, start_values=pad,
                        output=["theta_T", "throttle", "phase", "cutoff", "J_predicted", "h_des", "events"])
    assert len(result["time"]) == 31
    for name in ("theta_T", "throttle", "J_predicted", "h_des"):
        assert np.isfinite(result[name]).all(), name
    assert (result["phase"] == 1).all() and not result["cutoff"].any()
    theta_min, theta_max = si[("Guidance", "theta_min")], si[("Guidance", "theta_max")]
    assert ((theta_min <= result["theta_T"]) & (result["theta_T"] <= theta_max)).all()
    assert ((si[("Guidance", "throttle_min")] <= result["throttle"]) & (result["throttle"] <= 1.0)).all()
    assert 0.0 < result["J_predicted"][-1] < 0.5  # a payload ratio


def test_fmpy_ssp_runner_ignores_bindings_units_and_the_first_exchange(ssp: Path, info: SystemInfo,
                                                                      tmp_path: Path) -> None:
    si = {(c, v): x for c, v, x in info.values}
    default_m0 = float(info.variables["Vehicle"]["m0"].start)
    # 1. the .ssd's ParameterBindings are read but never applied: vehicle.ssv says m0 = 10000 kg
    #    (which the orchestrator would use); fmpy flies the FMU's start value
    light = with_ssv_value(ssp, tmp_path / "light.ssp", "vehicle.ssv", "m0", "10000")
    first = run_worker("fmpy_ssp", tmp_path, ssp=str(light), stop_time=STEP)
    assert len(first["time"]) == 1 and first["time"][0] == 0.0
    # 2. no exchange before the first step: every connector starts at 0.0, so the Vehicle's first step
    #    runs with throttle 0 (no propellant used, still on the pad) and the Guidance's with h = V_i = m = 0;
    #    the row labelled t = 0 holds the outputs *after* that first step
    assert first["Vehicle.m"][0] == pytest.approx(default_m0, rel=1e-15) and abs(first["Vehicle.h"][0]) < 1e-6
    assert first["Guidance.m"][0] == first["Vehicle.m"][0]  # connections are applied after the step
    # 3. parameter_set= values are applied as float(value): the unit is ignored (22000 slug -> 22000 kg)
    slug = run_worker("fmpy_ssp", tmp_path, ssp=str(ssp), stop_time=STEP,
                      parameters=fmpy_parameters(info, [("Vehicle.m0", "22000", "slug")]))
    assert slug["Vehicle.m"][0] == 22000.0
    assert si[("Vehicle", "m0")] == pytest.approx(22000 * 14.59390293720636, rel=1e-14)  # what it should be


def test_fmpy_ssp_runner_flies_the_mission(ssp: Path, build_dir: Path, info: SystemInfo, reference,
                                           tmp_path: Path) -> None:
    """simulate_ssp on the unchanged .ssp (no parameter_set: it applies no bindings, and the FMUs' own
    defaults equal the .ssv values) flies the orchestrator's mission: cutoff state within the mission
    tolerance of orchestrator jacobi. Its first step has no inputs (the Guidance sees m = 0 and holds
    its initial command without planning, the Vehicle gets throttle 0 and waits on the pad with its
    actuator not yet driven), so it flies the mission one step late under Jacobi coupling; it is
    reproduced exactly by the reference Jacobi master with that start (no first exchange, t += h)."""
    ref = reference("jacobi").at_cutoff()
    result = run_worker("fmpy_ssp", tmp_path, ssp=str(ssp), stop_time=ref["t"] + 15.0)
    # row k holds the values after step k+1 and is labelled with the accumulated (time += step) start time
    time = np.arange(1, len(result["time"]) + 1) * STEP
    assert np.allclose(result["time"], time - STEP, atol=1e-9) and not np.array_equal(result["time"], time - STEP)
    mission = Mission("fmpy simulate_ssp", time, {k: result[f"Vehicle.{k}"] for k in STATE},
                      result["Guidance.cutoff"])
    got = mission.at_cutoff()
    si = {(c, v): x for c, v, x in info.values}
    assert got["V_i"] >= si[("Guidance", "v_final")]
    print(f"\nfmpy simulate_ssp cutoff {got}\n  - orchestrator jacobi {ref}\n  = {differences(got, ref)}")
    assert_same_mission(got, ref, "fmpy simulate_ssp vs orchestrator jacobi")
    assert result["Guidance.events"][0] == 1 and result["Guidance.last_event"][0] == 5  # no valid input yet
    n = got["step"] + 1
    same = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                      step_ns=STEP_NS, steps=n, grid="accumulated", first_exchange=False)["values"]
    for j, k in enumerate(STATE):
        assert np.array_equal(same[:, j], mission.state[k][:n]), k


@pytest.fixture(scope="module")
def unzipped(build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("unzipped")
    return {name: extract(build_dir / f"{name}.fmu", base / name) for name in ("Vehicle", "Guidance")}


def test_c_host_flies_the_mission_bit_identical_to_orchestrator_jacobi(host, info: SystemInfo, unzipped, reference,
                                                                      tmp_path: Path) -> None:
    """Both FMUs coupled by host.c (Jacobi: all connections copied, then all FMUs stepped), a fixed
    :data:`HOST_STEPS` steps (it has no stop conditions), cutoff found in its output."""
    connections = tmp_path / "mission_connections.txt"
    connections.write_text(connections_text(info))
    gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
    proc = run_clean([str(host)] + chost_arguments(info, unzipped["Vehicle"], unzipped["Guidance"],
                                                   connections, HOST_STEPS, gets))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert "LOG Guidance Error" not in proc.stdout and "LOG Vehicle Error" not in proc.stdout
    rows = host_rows(proc.stdout)
    assert rows.shape == (HOST_STEPS + 1, 1 + len(gets))
    chost = Mission("C host", rows[:, 0], {k: rows[:, 1 + j] for j, k in enumerate(STATE)}, rows[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = chost.at_cutoff(), ref.at_cutoff()
    assert got == want  # same step, same doubles (host prints %.17g)
    n = want["step"] + 1  # and the whole trajectory up to cutoff
    for k in STATE:
        assert np.array_equal(chost.state[k][:n], ref.state[k][:n]), k
    assert np.array_equal(chost.time[:n], ref.time[:n])


def _runtime_case(kind: str, directory: Path) -> tuple[dict[str, str], list[str]]:
    """Edit an unzipped Vehicle.fmu's runtime file for one case of the shim's search rules
    (docs/third-party.md); returns the host's environment and what its log must contain."""
    runtime = directory / "resources" / "boostsim_runtime.txt"
    venv_python = str(Path(sys.executable).parent / "python3")
    if kind == "python=":  # rule 2: an interpreter named in the runtime file, empty environment
        runtime.write_text(runtime.read_text() + f"python={venv_python}\n")
        return {}, []
    if kind == "numpy":  # a numpy that does not import (stub first on the site= dirs)
        stub = directory / "broken-site"
        (stub / "numpy").mkdir(parents=True)
        (stub / "numpy" / "__init__.py").write_text("raise ImportError('stub numpy: C extensions missing')\n")
        runtime.write_text(runtime.read_text() + f"site={stub}\n")
        return host_env(), ["numpy not importable (ImportError: stub numpy: C extensions missing)",
                            "this FMU needs CPython 3.10-3.13 with numpy", "found as: python3 on PATH"]
    # nothing named and no python3 on PATH: the last rule (sonames 3.13 .. 3.10) finds this machine's
    # Debian libpython3.11, whose Python has no numpy -- the message names how that Python was found
    runtime.write_text(runtime.read_text() + "libpython=/nonexistent/libpython3.99.so.1.0\npython=/nonexistent/python3\n")
    return {"PATH": "/nonexistent"}, [
        "numpy not importable", "found as: libpython3.", "found by the dynamic loader"]


@pytest.mark.parametrize("kind", ["python=", "numpy", "fallback"])
def test_c_host_search_rules_for_python(kind: str, host, build_dir: Path, tmp_path: Path) -> None:
    directory = extract(build_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    env, expected = _runtime_case(kind, directory)
    proc = subprocess.run([str(host), "--fmu", "Vehicle", str(directory), "-", "-", "--get", "Vehicle.0"],
                          env=env, capture_output=True, text=True, timeout=60)
    if not expected:
        assert proc.returncode == 0 and "LOG Vehicle Error" not in proc.stdout, proc.stdout + proc.stderr
        return
    if kind == "fallback" and not Path("/usr/lib/x86_64-linux-gnu").glob("libpython3.1*.so.1.0"):
        pytest.skip("no system libpython3.1x for the soname rule on this machine")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "LOG Vehicle Error" in proc.stdout and "FAILED fmi2Instantiate Vehicle" in proc.stdout, proc.stdout
    log = proc.stdout.split("LOG Vehicle Error", 1)[1]
    for text in expected:
        assert text in log, (text, proc.stdout)


def test_c_host_without_any_python_names_what_it_tried(host, build_dir: Path, tmp_path: Path) -> None:
    """No Python visible at all: fmi2Instantiate fails with one message listing every rule it tried."""
    directory = extract(build_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    command = hidden_python_command([str(host), "--fmu", "Vehicle", str(directory), "-", "-", "--get", "Vehicle.0"],
                                    tmp_path)
    proc = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "no Python 3.10+ shared library found for this FMU" in proc.stdout, proc.stdout
    assert "[python3: not found or did not run]" in proc.stdout and "[libpython3.10.so.1.0:" in proc.stdout


# -- standalone FMUs (boostsim build --standalone): no Python on the machine ------------------------
STANDALONE_MAX_BYTES = 40_000_000


@pytest.fixture(scope="module")
def standalone_dir(build_dir: Path) -> Path:
    """``boostsim build --standalone --out <build>`` as a user types it (writes ``<build>/standalone``)."""
    cli = Path(sys.executable).with_name("boostsim")
    proc = subprocess.run([str(cli), "build", "--standalone", "--out", str(build_dir)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("Vehicle.fmu", "Guidance.fmu", "BoostAscent.ssp"):
        assert f"built {build_dir / 'standalone' / name}" in proc.stdout, proc.stdout
    return build_dir / "standalone"


def test_standalone_fmus_carry_their_python(standalone_dir: Path) -> None:
    from fmpy import read_model_description

    for name in ("Vehicle", "Guidance"):
        fmu = standalone_dir / f"{name}.fmu"
        size = fmu.stat().st_size
        print(f"\n{fmu.name}: {size / 1e6:.1f} MB")
        assert size < STANDALONE_MAX_BYTES, (fmu, size)
        assert read_model_description(str(fmu)).coSimulation.needsExecutionTool is False
        with zipfile.ZipFile(fmu) as zf:
            names = zf.namelist()
            runtime = zf.read("resources/boostsim_runtime.txt").decode()
            assert "\nlibpython=python/lib/libpython3." in runtime and "\nhome=python\n" in runtime
            assert any(n.startswith("resources/python/lib/python3.") and "/site-packages/numpy/" in n for n in names)
            # this machine's paths: only libpython's compiled-in default prefix (unused: home= is set; see
            # boostsim/standalone.py); RUNPATHs are $ORIGIN, the build configuration _sysconfigdata_* left out
            import io

            markers = [m.encode() for m in (str(ROOT), sys.prefix, sys.base_prefix)]
            found = []
            for n in names:
                data = zf.read(n)
                if n.endswith(".zip"):
                    with zipfile.ZipFile(io.BytesIO(data)) as inner:
                        found += [f"{n}:{m}" for m in inner.namelist() if any(k in inner.read(m) for k in markers)]
                elif any(k in data for k in markers):
                    found.append(n)
            assert found == [f"resources/python/lib/libpython{sys.version_info[0]}.{sys.version_info[1]}.so.1.0"], found
    assert (standalone_dir / "BoostAscent.ssp").is_file()


def test_standalone_fmus_fly_the_mission_with_no_python_on_the_machine(host, info: SystemInfo, standalone_dir: Path,
                                                                      reference, tmp_path: Path) -> None:
    """Both standalone FMUs in host.c under ``env -i``, every interpreter and venv of the machine hidden
    (private mount namespace): the mission to cutoff, bit-identical with orchestrator jacobi (same
    CPython and numpy as the build's, now from the FMUs' resources/)."""
    dirs = {name: extract(standalone_dir / f"{name}.fmu", tmp_path / name) for name in ("Vehicle", "Guidance")}
    connections = tmp_path / "mission_connections.txt"
    connections.write_text(connections_text(info))
    gets = [f"Vehicle.{k}" for k in STATE] + ["Guidance.cutoff"]
    command = hidden_python_command([str(host)] + chost_arguments(info, dirs["Vehicle"], dirs["Guidance"], connections,
                                                                  HOST_STEPS, gets), tmp_path)
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr
    assert "LOG Guidance Error" not in proc.stdout and "LOG Vehicle Error" not in proc.stdout
    rows = host_rows(proc.stdout)
    chost = Mission("standalone", rows[:, 0], {k: rows[:, 1 + j] for j, k in enumerate(STATE)}, rows[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = chost.at_cutoff(), ref.at_cutoff()
    assert got == want
    n = want["step"] + 1
    for k in STATE:
        assert np.array_equal(chost.state[k][:n], ref.state[k][:n]), k


@pytest.fixture(scope="module")
def libcosim_run(ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The nominal mission in libcosim from the unchanged BoostAscent.ssp (its OSP FixedStepAlgorithm
    annotation gives the step), stepped until Guidance.cutoff."""
    require_libcosim()
    tmp = tmp_path_factory.mktemp("libcosim")
    return run_worker("libcosim", tmp, source=str(ssp), steps=4000, record=RECORD, stop_at="Guidance.cutoff")


def test_libcosim_applies_only_the_first_parameter_binding(ssp: Path, info: SystemInfo, tmp_path: Path) -> None:
    """Each component's first ParameterBinding is applied (vehicle.ssv), the later ones are not
    (environment.ssv): harmless for the unchanged .ssp, whose sets equal the FMUs' own defaults."""
    require_libcosim()
    si = {f"{c}.{v}": x for c, v, x in info.values}
    thrust, r_earth = si["Vehicle.thrust"], si["Vehicle.r_earth"]
    edited = with_text_edits(ssp, tmp_path / "edited.ssp", [
        ("resources/vehicle.ssv", f'value="{ssv_text_of(thrust)}"', 'value="4000000"'),
        ("resources/environment.ssv", f'value="{ssv_text_of(r_earth)}"', 'value="6000000"')])
    names = ["Vehicle.thrust", "Vehicle.r_earth", "Guidance.thrust"]
    result = run_worker("libcosim", tmp_path, source=str(edited), steps=1, record=["Vehicle.h"], parameters=names)
    got = dict(zip(names, result["parameters"]))
    assert got["Vehicle.thrust"] == got["Guidance.thrust"] == 4_000_000.0  # first binding: applied, SI as written
    assert got["Vehicle.r_earth"] == r_earth  # second binding: not applied (the FMU's default)


def test_libcosim_mission_is_bit_identical_to_jacobi_on_its_time_grid(libcosim_run: dict, build_dir: Path,
                                                                      info: SystemInfo, tmp_path: Path) -> None:
    """libcosim's fixed-step algorithm = Jacobi (all FMUs step with the inputs of the previous point),
    on nanosecond time: reproduced exactly, step by step, by the reference master ``_job_jacobi``."""
    lib = libcosim_mission(libcosim_run)
    n = lib.at_cutoff()["step"] + 1
    assert len(lib.time) == n  # stepped until the first sample with cutoff
    assert np.array_equal(libcosim_run["time_ns"], np.arange(1, n + 1) * STEP_NS)
    ref = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values,
                     connections=info.connections, step_ns=STEP_NS, steps=n)["values"]
    assert ref.shape == libcosim_run["values"].shape
    assert np.array_equal(ref, libcosim_run["values"])


def test_reference_jacobi_master_on_the_orchestrator_grid_is_orchestrator_jacobi(build_dir: Path, info: SystemInfo,
                                                                                  reference, tmp_path: Path) -> None:
    """The same reference master with t_k = k*0.1 and step 0.1 reproduces orchestrator jacobi exactly: the
    time grid is the only difference between libcosim and the orchestrator."""
    ref = reference("jacobi")
    n = ref.at_cutoff()["step"]  # steps after t0
    got = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                     step_ns=STEP_NS, steps=n + 10, grid="orchestrator")["values"]
    assert len(got) == n  # stopped at the same first cutoff sample
    want = np.column_stack([ref.state[k][1:n + 1] for k in STATE] + [ref.cutoff[1:n + 1].astype(float)])
    assert np.array_equal(got, want)


def test_libcosim_cutoff_state_vs_orchestrator(libcosim_run: dict, reference) -> None:
    lib = libcosim_mission(libcosim_run).at_cutoff()
    jacobi, gauss_seidel = reference("jacobi").at_cutoff(), reference("gauss-seidel").at_cutoff()
    d_j, d_gs = differences(lib, jacobi), differences(lib, gauss_seidel)
    print(f"\nlibcosim cutoff {lib}\n  - orchestrator jacobi {jacobi}\n  = {d_j}"
          f"\n  - orchestrator gauss-seidel {gauss_seidel}\n  = {d_gs}")
    # vs jacobi: the same algorithm; the only difference is libcosim's step size t_{k+1} - t_k, which differs
    # from 0.1 by up to 2.8e-14 s (ulp of t near 250 s; test above): an ulp-level perturbation, so the
    # difference is of the size of the mission's ulp sensitivity (MISSION_TOLERANCE).
    assert_same_mission(lib, jacobi, "libcosim vs orchestrator jacobi")
    # vs gauss-seidel: plus one step of latency in the guidance loop (Jacobi) vs none.
    assert_same_mission(lib, gauss_seidel, "libcosim vs orchestrator gauss-seidel")


@pytest.fixture(scope="module")
def ecos_run(ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> dict:
    """The nominal mission in ecos from the unchanged BoostAscent.ssp, until Guidance.cutoff."""
    require_ecos()
    return run_worker("ecos", tmp_path_factory.mktemp("ecos"), ssp=str(ssp), steps=4000, record=RECORD,
                      stop_at="Guidance.cutoff")


def test_ecos_flies_the_unchanged_ssp(ecos_run: dict, build_dir: Path, info: SystemInfo, reference,
                                     tmp_path: Path) -> None:
    """ecos's fixed-step master is Jacobi on accumulated time (t += h): reproduced exactly, step by step,
    by the reference master on that grid; within the mission tolerance of orchestrator jacobi."""
    values = ecos_run["values"]
    mission = Mission("ecos", ecos_run["time"], {k: values[:, j] for j, k in enumerate(STATE)}, values[:, -1] > 0.5)
    ref = reference("jacobi")
    got, want = mission.at_cutoff(), ref.at_cutoff()
    print(f"\necos cutoff {got}\n  - orchestrator jacobi {want}\n  = {differences(got, want)}")
    assert_same_mission(got, want, "ecos vs orchestrator jacobi")
    n = got["step"] + 1
    assert len(values) == n  # stepped until the first sample with cutoff
    same = run_worker("jacobi", tmp_path, build_dir=str(build_dir), values=info.values, connections=info.connections,
                      step_ns=STEP_NS, steps=n, grid="accumulated")["values"]
    assert np.array_equal(same, values)


def test_ecos_applies_one_named_parameter_set_per_init(ssp: Path, info: SystemInfo, tmp_path: Path) -> None:
    """ecos names each .ssv by its ParameterSet name and applies only the one given to init (none by
    default): the unchanged .ssp flies the FMUs' own defaults, equal to the .ssv values by construction."""
    require_ecos()
    si = {f"{c}.{v}": x for c, v, x in info.values}
    edited = with_text_edits(ssp, tmp_path / "edited.ssp", [
        ("resources/vehicle.ssv", f'value="{ssv_text_of(si["Vehicle.m0"])}"', 'value="280000"'),
        ("resources/environment.ssv", f'value="{ssv_text_of(si["Vehicle.r_earth"])}"', 'value="6000000"')])
    names = ["Vehicle.m0", "Guidance.m0", "Vehicle.r_earth"]
    got = {}
    for chosen in (None, "vehicle", "environment"):
        result = run_worker("ecos", tmp_path, ssp=str(edited), steps=1, record=["Vehicle.h"], parameter_set=chosen,
                            parameters=names)
        got[chosen] = dict(zip(names, result["parameters"]))
    assert got[None] == {n: si[n] for n in names}  # no set applied: the FMUs' defaults
    assert got["vehicle"] == {"Vehicle.m0": 280000.0, "Guidance.m0": 280000.0, "Vehicle.r_earth": si["Vehicle.r_earth"]}
    assert got["environment"] == {"Vehicle.m0": si["Vehicle.m0"], "Guidance.m0": si["Guidance.m0"],
                                  "Vehicle.r_earth": 6000000.0}


def test_ecos_does_not_report_a_failed_fmi2instantiate(ssp: Path, tmp_path: Path) -> None:
    """A limit of ecos 0.7.2, pinned down: Vehicle.fmu refuses a wrong GUID (fmi2Instantiate returns NULL,
    fmi2Error logged), yet ecos's init reports success and the Vehicle's outputs read 0."""
    import io
    import re

    require_ecos()
    bad = tmp_path / "bad-guid.ssp"
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(bad, "w") as out:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "resources/Vehicle.fmu":
                buffer = io.BytesIO()
                with zipfile.ZipFile(io.BytesIO(data)) as fi, zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as fo:
                    for entry in fi.infolist():
                        content = fi.read(entry)
                        if entry.filename == "modelDescription.xml":
                            content = re.sub(rb'guid="[^"]*"', b'guid="{00000000-0000-0000-0000-000000000000}"', content)
                        fo.writestr(entry, content)
                data = buffer.getvalue()
            out.writestr(item, data)
    result = run_worker("ecos", tmp_path, ssp=str(bad), steps=3, record=["Vehicle.m", "Vehicle.h"])  # init() asserted true
    assert (result["values"] == 0.0).all()
