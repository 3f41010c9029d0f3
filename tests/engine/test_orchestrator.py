"""Tests of the generic co-simulation engine with two tiny pythonfmu FMUs (Source: ramp in m, Gain: ft)."""
from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from orchestrator import OrchestratorError, SspError
from orchestrator.cli import main as cli_main

FIXTURES = Path(__file__).parent / "fixtures"
TEMPLATE = (FIXTURES / "ramp.ssd").read_text()
FT = 0.3048
SLOPE = 3.048  # m/s from source.ssv -> u = 10*t ft
K = 2.0  # inline parameter set of Gain


def make_ssd(directory: Path, ramp_fmus: Path, text: str = TEMPLATE, name: str = "ramp.ssd",
             transform: str = "", stop: str = "", replace: dict[str, str] | None = None) -> Path:
    """Write an SSD variant next to copies of the FMUs and source.ssv."""
    directory.mkdir(parents=True, exist_ok=True)
    for f in ("Source.fmu", "Gain.fmu"):
        shutil.copy(ramp_fmus / f, directory / f)
    shutil.copy(FIXTURES / "source.ssv", directory / "source.ssv")
    text = text.replace("<!--TRANSFORM-->", transform).replace("<!--STOP-->", stop)
    for old, new in (replace or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = directory / name
    path.write_text(text)
    return path


@pytest.fixture
def ssd(tmp_path: Path, ramp_fmus: Path) -> Path:
    return make_ssd(tmp_path, ramp_fmus)


def stop_annotation(*conditions: str) -> str:
    inner = "".join(conditions)
    return f'<ssc:Annotation type="org.boostsim.stop"><StopConditions>{inner}</StopConditions></ssc:Annotation>'


def problems_of(path: Path) -> list[str]:
    with pytest.raises(SspError) as info:
        orchestrator.load(path)
    assert info.value.problems == orchestrator.validate(path)
    return info.value.problems


# -- running -------------------------------------------------------------------------------------
def test_valid_system_loads(ssd: Path) -> None:
    assert orchestrator.validate(ssd) == []
    with orchestrator.load(ssd) as system:
        assert list(system.components) == ["Source", "Gain"]
        assert system.step_size == 0.1 and system.stop_time == 1.0 and system.algorithm == "gauss-seidel"


def test_gauss_seidel_sees_new_outputs_jacobi_delays_one_step(ssd: Path) -> None:
    gs = orchestrator.run(ssd, algorithm="gauss-seidel", progress=False)
    ja = orchestrator.run(ssd, algorithm="jacobi", progress=False)
    assert gs.ok and ja.ok and gs.steps == ja.steps == 10
    t = gs.time
    np.testing.assert_allclose(t, np.linspace(0, 1, 11), rtol=0, atol=1e-15)
    # unit conversion m -> ft: Source.y = 3.048 t m = 10 t ft; Gain.y = k*u
    np.testing.assert_allclose(gs.signals["Source.y"], SLOPE * t)
    np.testing.assert_allclose(gs.signals["Gain.y"], K * 10 * t, atol=1e-12)
    np.testing.assert_allclose(ja.signals["Gain.y"], K * 10 * np.r_[0.0, t[:-1]], atol=1e-12)


def test_linear_transformation_after_unit_conversion(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, transform='<ssc:LinearTransformation factor="0.5" offset="1"/>')
    r = orchestrator.run(path, progress=False)
    assert r.ok
    np.testing.assert_allclose(r.signals["Gain.y"], K * (0.5 * 10 * r.time + 1.0), atol=1e-12)
    np.testing.assert_allclose(r.signals["Gain.u0"], 1.0)  # initial exchange before the first step


def test_parameter_sets_and_overrides(ssd: Path) -> None:
    r = orchestrator.run(ssd, overrides={"Gain.k": 3, "Source.y0": "0.3048"}, progress=False)
    np.testing.assert_allclose(r.signals["Gain.y"], 3 * (1 + 10 * r.time), atol=1e-12)
    r = orchestrator.run(ssd, overrides=["Source.slope=0.6096"], step=0.25, stop_time=0.5, progress=False)
    assert r.steps == 2 and r.step_size == 0.25
    np.testing.assert_allclose(r.signals["Gain.y"], K * 2 * r.time, atol=1e-12)


def test_boolean_stop_condition(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, stop=stop_annotation('<StopCondition component="Source" variable="stop"/>'))
    r = orchestrator.run(path, overrides=["Source.t_stop=0.45"], progress=False)
    assert r.ok and r.steps == 5
    assert r.stop_reason.startswith("stop condition Source.stop at t=0.5")
    assert r.time[-1] == pytest.approx(0.5) and r.signals["Source.stop"][-1]


def test_real_threshold_stop_condition(tmp_path: Path, ramp_fmus: Path) -> None:
    stop = stop_annotation('<StopCondition component="Source" variable="count" threshold="7"/>',
                           '<StopCondition component="Source" variable="y" threshold="1.0"/>')
    r = orchestrator.run(make_ssd(tmp_path, ramp_fmus, stop=stop), progress=False)
    assert r.steps == 4 and "Source.y > 1" in r.stop_reason  # y = 1.2192 m at t = 0.4


def test_csv_header_units_and_npz(ssd: Path, tmp_path: Path) -> None:
    r = orchestrator.run(ssd, out_dir=tmp_path / "out", progress=False)
    lines = r.output_path.read_text().splitlines()
    assert lines[0] == "time [s],Source.y [m],Source.elapsed [s],Source.count,Source.stop,Gain.y [ft],Gain.u0"
    assert len(lines) == 12
    data = np.loadtxt(r.output_path, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 5], r.signals["Gain.y"])  # %.17g round-trips exactly
    n = orchestrator.run(ssd, out_dir=tmp_path / "npz", output_format="npz", progress=False)
    with np.load(n.output_path) as z:
        np.testing.assert_array_equal(z["Gain.y"], r.signals["Gain.y"])
        assert list(z["__units__"]) == ["m", "s", "", "", "ft", ""]


def test_runs_are_bit_identical(ssd: Path, tmp_path: Path) -> None:
    a = orchestrator.run(ssd, out_dir=tmp_path / "a", algorithm="jacobi", progress=False)
    b = orchestrator.run(ssd, out_dir=tmp_path / "b", algorithm="jacobi", progress=False)
    assert a.output_path.read_bytes() == b.output_path.read_bytes()
    for name in a.signals:
        assert a.signals[name].tobytes() == b.signals[name].tobytes()


def test_fmu_termination_request_ends_the_run_with_every_result(ssd: Path, tmp_path: Path) -> None:
    """fmi2Discard from fmi2DoStep with fmi2Terminated = true (pythonfmu's answer to do_step returning
    False) is the FMU asking to end the simulation (FMI 2.0 section 4.2.3): a normal end, and the step
    that asked is recorded (Gauss-Seidel finishes the macro step for the components after it). The time
    in the reason is the FMU's fmi2LastSuccessfulTime: pythonfmu reports the start of the refused step."""
    r = orchestrator.run(ssd, overrides=["Source.fail_at=0.35"], out_dir=tmp_path, progress=False)
    assert r.ok and r.stop_reason == "terminated by Source at t=0.3", (r.status, r.stop_reason)
    assert any("Source failure injected" in m for m in r.log)
    assert r.steps == 4 and len(r.time) == 5 and r.time[-1] == pytest.approx(0.4)
    assert r.signals["Source.count"][-1] == 3  # the discarded step did not count
    assert len(r.output_path.read_text().splitlines()) == 1 + 5


def test_ssp_archive_runs(tmp_path: Path, ramp_fmus: Path) -> None:
    text = TEMPLATE.replace('source="Source.fmu"', 'source="resources/Source.fmu"') \
        .replace('source="Gain.fmu"', 'source="resources/Gain.fmu"').replace('source="source.ssv"',
                                                                            'source="resources/source.ssv"')
    ssp = tmp_path / "ramp.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        zf.write(ramp_fmus / "Source.fmu", "resources/Source.fmu")
        zf.write(ramp_fmus / "Gain.fmu", "resources/Gain.fmu")
        zf.write(FIXTURES / "source.ssv", "resources/source.ssv")
    assert orchestrator.validate(ssp) == []
    r = orchestrator.run(ssp, progress=False)
    assert r.ok and r.steps == 10


# -- bad inputs ----------------------------------------------------------------------------------
def test_malformed_xml(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, replace={"</ssd:Elements>": "</ssd:Element>"})
    (problem,) = problems_of(path)
    assert problem.startswith("ramp.ssd: malformed XML")


def test_schema_violation(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, replace={'kind="input"': 'kind="sideways"'})
    problems = problems_of(path)
    assert any(p.startswith("ramp.ssd: line ") and "sideways" in p for p in problems)


def test_doctype_and_external_entity_rejected(tmp_path: Path, ramp_fmus: Path) -> None:
    evil = '<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>\n'
    path = make_ssd(tmp_path, ramp_fmus, replace={'<?xml version="1.0" encoding="UTF-8"?>\n': evil})
    (problem,) = problems_of(path)
    assert "DOCTYPE" in problem and problem.startswith("ramp.ssd:")


def test_ssp_entry_escaping_folder_rejected(tmp_path: Path) -> None:
    ssp = tmp_path / "evil.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", TEMPLATE)
        zf.writestr("../evil", "x")
        zf.writestr("/abs", "x")
    problems = problems_of(ssp)
    assert "evil.ssp: entry '../evil': path escapes the extraction folder ('..')" in problems
    assert "evil.ssp: entry '/abs': absolute path not allowed" in problems
    assert not (tmp_path.parent / "evil").exists()


def test_semantic_problems_reported_together(tmp_path: Path, ramp_fmus: Path) -> None:
    text = TEMPLATE.replace('source="Gain.fmu"', 'source="Missing.fmu"')  # missing FMU
    text = text.replace('<ssd:Connector name="stop" kind="output"><ssc:Boolean/></ssd:Connector>',
                        '<ssd:Connector name="stop" kind="output"><ssc:Real/></ssd:Connector>'  # type mismatch
                        '<ssd:Connector name="nope" kind="output"/>')  # unknown variable
    path = make_ssd(tmp_path, ramp_fmus, text=text)
    problems = problems_of(path)
    assert "ramp.ssd: Component Gain/source: FMU file 'Missing.fmu' not found" in problems
    assert "ramp.ssd: Component Source/Connector stop: type Real does not match Boolean variable in Source.fmu" \
        in problems
    assert "ramp.ssd: Component Source/Connector nope: variable 'nope' not found in Source.fmu" in problems


def test_unknown_connector_type_and_unit_mismatch(tmp_path: Path, ramp_fmus: Path) -> None:
    conns = ('<ssd:Connection startElement="Source" startConnector="y" endElement="Gain" endConnector="h_nav"/>'
             '<ssd:Connection startElement="Source" startConnector="stop" endElement="Gain" endConnector="u"/>'
             '<ssd:Connection startElement="Source" startConnector="elapsed" endElement="Gain" endConnector="u"/>')
    path = make_ssd(tmp_path, ramp_fmus, replace={"</ssd:Connections>": conns + "</ssd:Connections>"})
    problems = problems_of(path)
    assert "ramp.ssd: Connection Source.y -> Gain.h_nav: connector 'h_nav' not found in Gain.fmu" in problems
    assert any(p.startswith("ramp.ssd: Connection Source.stop -> Gain.u:") and "already connected" in p
               for p in problems)
    assert len(problems) == 3
    path = make_ssd(tmp_path, ramp_fmus, replace={'startConnector="y" endElement="Gain"': 'startConnector="stop" '
                                             'endElement="Gain"'})
    assert problems_of(path) == ["ramp.ssd: Connection Source.stop -> Gain.u: type mismatch: Boolean output "
                                 "to Real input"]
    path = make_ssd(tmp_path, ramp_fmus, replace={'startConnector="y" endElement="Gain"': 'startConnector="elapsed" '
                                             'endElement="Gain"'})
    assert problems_of(path) == ["ramp.ssd: Connection Source.elapsed -> Gain.u: unit mismatch: 's' [s] cannot "
                                 "be converted to 'ft' [m]"]


def test_connector_unit_dimension_mismatch(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, replace={'<ssd:Connector name="u" kind="input"><ssc:Real unit="ft"/>':
                                             '<ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/>'})
    problems = problems_of(path)
    assert "ramp.ssd: Component Gain/Connector u: unit 'm/s' [m.s-1] is incompatible with unit 'ft' [m] in " \
           "Gain.fmu" in problems


def test_bad_parameter_bindings(tmp_path: Path, ramp_fmus: Path) -> None:
    path = make_ssd(tmp_path, ramp_fmus, replace={'<ssv:Parameter name="k"><ssv:Real value="2.0"/></ssv:Parameter>':
                                             '<ssv:Parameter name="kk"><ssv:Real value="2.0"/></ssv:Parameter>'
                                             '<ssv:Parameter name="y"><ssv:Real value="2.0"/></ssv:Parameter>'})
    (tmp_path / "source.ssv").write_text((FIXTURES / "source.ssv").read_text().replace('unit="m/s"', 'unit="m"'))
    problems = problems_of(path)
    assert "ramp.ssd: Parameter kk: variable 'kk' not found in Gain.fmu" in problems
    assert any(p.startswith("ramp.ssd: Parameter y: 'Gain.y' is a continuous output") for p in problems)
    assert any(p.startswith("source.ssv: Parameter slope: unit 'm' [m] is incompatible") for p in problems)


def test_bad_overrides(ssd: Path) -> None:
    with pytest.raises(OrchestratorError) as info:
        orchestrator.run(ssd, overrides=["Gain.k=fast", "Gain.nope=1", "Nobody.x=1", "novalue"], progress=False)
    msg = str(info.value)
    assert "override 'Gain.k': value 'fast' is not a valid Real" in msg
    assert "override 'novalue': expected COMPONENT.VARIABLE=VALUE" in msg
    with pytest.raises(OrchestratorError) as info:
        orchestrator.run(ssd, overrides=["Gain.nope=1", "Nobody.x=1", "Gain.y=1"], progress=False)
    msg = str(info.value)
    assert "variable 'nope' not found in Gain.fmu" in msg and "override 'Nobody.x': unknown component" in msg
    assert "override 'Gain.y': is a continuous output" in msg
    with pytest.raises(OrchestratorError, match="step size"):
        orchestrator.run(ssd, step=-1.0, progress=False)


def test_validate_single_fmu(ramp_fmus: Path) -> None:
    assert isinstance(orchestrator.validate(ramp_fmus / "Source.fmu"), list)
    assert orchestrator.validate(ramp_fmus / "Nothing.fmu") == [f"{ramp_fmus / 'Nothing.fmu'}: file not found"]


def test_cli_exit_codes(ssd: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["validate", str(ssd)]) == 0
    assert cli_main(["run", str(ssd), "--out-dir", str(tmp_path), "--no-progress", "--algorithm", "jacobi"]) == 0
    assert (tmp_path / "Ramp.csv").is_file()
    assert cli_main(["run", str(ssd), "--set", "Gain.k=abc", "--no-progress"]) == 2
    assert cli_main(["run", str(ssd), "--set", "Source.fail_at=0.2", "--out-dir", str(tmp_path),
                     "--no-progress"]) == 0  # a termination request is a normal end
    assert cli_main(["validate", str(tmp_path / "missing.ssd")]) == 2
    err = capsys.readouterr().err
    assert "value 'abc' is not a valid Real" in err and "Traceback" not in err


def test_cli_conventions_match_boostsim(tmp_path: Path, ramp_fmus: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``python -m orchestrator`` as ``boostsim``: ``--out DIR``, problems on stdout with exit 1."""
    path = make_ssd(tmp_path, ramp_fmus, text=TEMPLATE.replace('source="Gain.fmu"', 'source="Missing.fmu"'))
    capsys.readouterr()
    assert cli_main(["validate", str(path)]) == 1
    out = capsys.readouterr().out
    assert "FMU file 'Missing.fmu' not found" in out and "problem(s)" in out
    good = make_ssd(tmp_path / "good", ramp_fmus)
    assert cli_main(["run", str(good), "--out", str(tmp_path / "res"), "--no-progress"]) == 0
    assert (tmp_path / "res" / "Ramp.csv").is_file()


def test_keyboard_interrupt_keeps_partial_results(ssd: Path, tmp_path: Path) -> None:
    class Interrupt:
        def start(self, signals, n_steps, t0, t_end):  # noqa: ANN001, ANN201
            self.n = 0

        def observe(self, t, values):  # noqa: ANN001, ANN201
            self.n += 1
            if self.n == 3:
                raise KeyboardInterrupt

        def finish(self, status):  # noqa: ANN001, ANN201
            self.status = status

    obs = Interrupt()
    r = orchestrator.run(ssd, out_dir=tmp_path, observers=[obs], progress=False)
    assert r.status == "interrupted by SIGINT at t=0.2" == obs.status and r.stop_reason == "interrupted"
    assert len(r.time) == 3 and len(r.output_path.read_text().splitlines()) == 4


def test_ssp_symlink_and_escaping_source_rejected(tmp_path: Path) -> None:
    ssp = tmp_path / "link.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", TEMPLATE)
        info = zipfile.ZipInfo("resources/link.fmu")
        info.external_attr = (0o120777 << 16)
        zf.writestr(info, "/etc/passwd")
    assert problems_of(ssp) == ["link.ssp: entry 'resources/link.fmu': symbolic links are not allowed"]
    ssp = tmp_path / "outside.ssp"
    with zipfile.ZipFile(ssp, "w") as zf:
        zf.writestr("SystemStructure.ssd", TEMPLATE.replace('source="Gain.fmu"', 'source="../Gain.fmu"'))
    problems = problems_of(ssp)
    assert "SystemStructure.ssd: Component Gain: source '../Gain.fmu' points outside the archive" in problems


def test_system_level_binding_and_prefix(tmp_path: Path, ramp_fmus: Path) -> None:
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding prefix="Gain."><ssd:ParameterValues>'
               '<ssv:ParameterSet version="1.0" name="sys"><ssv:Parameters>'
               '<ssv:Parameter name="bias"><ssv:Real value="0.3048" unit="m"/></ssv:Parameter>'
               '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>'
               '</ssd:ParameterBindings>')
    path = make_ssd(tmp_path, ramp_fmus, replace={"<ssd:Elements>": binding + "<ssd:Elements>"})
    r = orchestrator.run(path, progress=False)
    np.testing.assert_allclose(r.signals["Gain.y"], K * 10 * r.time + 1.0, atol=1e-12)  # 0.3048 m = 1 ft


def test_bad_annotations_and_parameter_file(tmp_path: Path, ramp_fmus: Path) -> None:
    stop = stop_annotation('<StopCondition component="Nope" variable="x"/>',
                           '<StopCondition component="Gain" variable="u"/>')
    path = make_ssd(tmp_path, ramp_fmus, stop=stop, replace={'algorithm="gauss-seidel"': 'algorithm="newton"'})
    (tmp_path / "source.ssv").write_text("<ssv:ParameterSet xmlns:ssv='http://ssp-standard.org/SSP1/"
                                         "SystemStructureParameterValues' version='1.0'/>")
    problems = problems_of(path)
    assert any(p.startswith("ramp.ssd: Annotation org.boostsim.master/Master/algorithm: 'newton'") for p in problems)
    assert "ramp.ssd: StopCondition Nope.x: component 'Nope' not found" in problems
    assert any(p.startswith("ramp.ssd: StopCondition Gain.u: 'u' must be a Boolean, Integer or Real output")
               for p in problems)
    assert any(p.startswith("source.ssv: line 1: schema:") for p in problems)


def test_fmu_validation_via_fmpy(ramp_fmus: Path) -> None:
    problems = orchestrator.validate(ramp_fmus / "Source.fmu")
    assert problems and all(p.startswith("Source.fmu: ") for p in problems)  # pythonfmu omits InitialUnknowns


@pytest.mark.parametrize("stop_time", [1.0, 1.05])  # 1.05: a shortened last step (one more row)
def test_session_runs_equal_orchestrator_run(ssd: Path, stop_time: float) -> None:
    """A campaign's Session (FMUs reset between runs, results in memory) gives what orchestrator.run gives:
    the same time, the same signals with the same types."""
    from orchestrator.session import Session

    want = orchestrator.run(ssd, step=0.1, stop_time=stop_time, progress=False)
    with Session(ssd, step=0.1, stop_time=stop_time) as s:
        runs = [s.run(), s.run()]
    assert s.resets == 1
    for got in runs:
        assert got.ok and got.steps == want.steps and np.array_equal(got.time, want.time)
        assert got.signals.keys() == want.signals.keys()
        for k in want.signals:
            assert got.signals[k].dtype == want.signals[k].dtype and np.array_equal(got.signals[k], want.signals[k]), k
    assert len(want.time) == (12 if stop_time == 1.05 else 11)


def test_same_fmu_twice_in_a_loop(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench", Path(__file__).parents[2] / "benchmarks" /
                                                  "bench_orchestrator.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    ssd = bench.build(tmp_path)
    r = orchestrator.run(ssd, step=0.5, stop_time=1.0, algorithm="jacobi", progress=False)
    assert r.ok and len(r.signals) == 40
    # y = 0.5*u + t with u = other's y at the previous point: y(0.5) = 0.5, y(1) = 0.25 + 1
    np.testing.assert_allclose(r.signals["A.y3"], [0.0, 0.5, 1.25])
    np.testing.assert_allclose(r.signals["B.y19"], [0.0, 0.5, 1.25])


def test_fmpy_default_logger_still_works_after_a_run(build_dir: Path) -> None:
    """A run registers its logger in fmpy's process-wide logger proxy; fmpy's own SSP runner used
    afterwards in the same process logs through that proxy and, before the fix, called freed
    memory (segmentation fault, exit 139). In a subprocess, so that a crash fails only this test."""
    import subprocess
    import sys

    code = ("import gc, orchestrator\n"
            "from fmpy.ssp.simulation import simulate_ssp\n"
            f"r = orchestrator.run({str(build_dir / 'BoostAscent.ssp')!r}, stop_time=0.5, progress=False)\n"
            "del r; gc.collect()\n"
            f"simulate_ssp({str(build_dir / 'BoostAscent.ssp')!r}, stop_time=0.1, step_size=0.1)\n")
    done = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])


def test_csv_rows_are_the_bytes_numpy_savetxt_writes() -> None:
    """The recorder's CSV formatting (orchestrator.recording._write_csv_rows) writes what
    ``numpy.savetxt`` wrote before it: 17 significant digits, integers and booleans as %d, nan/inf."""
    import io

    from orchestrator.recording import _write_csv_rows

    rng = np.random.default_rng(1)
    rows = rng.standard_normal((300, 12)) * 10.0 ** rng.integers(-300, 300, (300, 12))
    rows[0, 0], rows[1, 1], rows[2, 2], rows[3, 3] = np.nan, np.inf, -np.inf, -0.0
    rows[:, 5], rows[:, 6] = rng.integers(-3, 3, 300), rng.integers(0, 2, 300)
    fmts = ["%.17g"] * 5 + ["%d", "%d"] + ["%.17g"] * 5
    ours, numpy_s = io.StringIO(), io.StringIO()
    _write_csv_rows(ours, rows, fmts)
    np.savetxt(numpy_s, rows, fmt=fmts, delimiter=",")
    assert ours.getvalue() == numpy_s.getvalue()
