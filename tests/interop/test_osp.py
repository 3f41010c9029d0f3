"""Systems authored for libcosim (Open Simulation Platform) run unchanged: ``boostsim run SYSTEM`` with no
flags against libcosimpy on the same file.

The systems are written the way OSP tools write them (:mod:`interop.systems`): literal ``ssd:``/``ssc:``/
``ssv:``/``osp:`` prefixes, ``osp:FixedStepAlgorithm baseStepSize`` in the DefaultExperiment and no
annotation of ours, inline ParameterValues, FMUs at the archive root and under ``resources/``.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .engines import boostsim_run, boostsim_validate, libcosim_run
from .systems import REFERENCE_FMUS, Element, ssd_text, write_ssp

FMI2 = REFERENCE_FMUS / "fmi2"
needs_reference_fmus = pytest.mark.skipif(not FMI2.is_dir(), reason=f"Reference-FMUs not found at {REFERENCE_FMUS}")


def require_libcosim() -> None:
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed: pip install -e '.[cosim]'")
    try:
        from libcosimpy._internal import libcosimc

        libcosimc()
    except OSError as exc:
        pytest.skip(f"libcosimpy's libcosimc.so does not load: {exc}")


def reference_system(tmp: Path, base_step: float, stop: float, **kw) -> Path:
    """Dahlquist (k = 0.5, inline) and BouncingBall under resources/, Stair and Feedthrough at the root;
    Dahlquist.x, BouncingBall.h and Stair.counter drive Feedthrough's inputs. (Not VanDerPol: it has
    Stair's GUID in this build, and libcosim caches FMUs by GUID; docs/conformance.md.)"""
    elements = [Element("dq", FMI2 / "Dahlquist.fmu", "resources/Dahlquist.fmu", parameters={"k": ("Real", "0.5")}),
                Element("bb", FMI2 / "BouncingBall.fmu", "resources/BouncingBall.fmu"),
                Element("stair", FMI2 / "Stair.fmu"), Element("ft", FMI2 / "Feedthrough.fmu")]
    connections = [("dq", "x", "ft", "Float64_continuous_input"), ("bb", "h", "ft", "Float64_discrete_input"),
                   ("stair", "counter", "ft", "Int32_input")]
    # connectors only where connected: libcosim 0.0.6 aborts on an Enumeration connector
    text = ssd_text("OspReference", elements, connections, stop=stop, osp_step=base_step, all_connectors=False, **kw)
    return write_ssp(tmp / "osp-reference.ssp", text, elements)


@needs_reference_fmus
@pytest.mark.parametrize("base_step,stop", [(0.1, 5.0), (1e-3, 2.0)])
def test_reference_fmus_osp_system_is_bit_identical_to_libcosim(base_step: float, stop: float, tmp_path: Path) -> None:
    require_libcosim()
    ssp = reference_system(tmp_path, base_step, stop)
    run = boostsim_run(ssp, tmp_path / "out")  # no flags
    assert run.returncode == 0, run.stderr
    assert run.summary["algorithm"] == "jacobi" and run.summary["step_size_s"] == base_step
    assert run.summary["status"] == "completed at stop time"
    n = round(stop / base_step)
    lib = libcosim_run(ssp, n)
    assert np.array_equal(lib["time_ns"], np.arange(1, n + 1) * round(base_step * 1e9))
    names = [k for k in lib if k != "time_ns"]
    assert len(names) == 8
    for name in names:  # row 0 of ours is t0; libcosim's observer reads after each step
        assert np.array_equal(run.columns[name][1:], lib[name]), name
    # the inline parameter set was applied by both (k = 0.5 instead of the FMU's 1: x(T) ~ exp(-T/2))
    assert run.columns["dq.x"][-1] > 2 * np.exp(-stop) and np.array_equal(run.columns["ft.Float64_continuous_output"][2:],
                                                          run.columns["dq.x"][1:-1])


@needs_reference_fmus
def test_gauss_seidel_is_not_what_the_author_saw(tmp_path: Path) -> None:
    """With our old default (Gauss-Seidel, forced by the flag) the Feedthrough outputs come one step
    earlier than in libcosim: the OSP semantics matter."""
    require_libcosim()
    ssp = reference_system(tmp_path, 0.1, 2.0)
    gs = boostsim_run(ssp, tmp_path / "gs", "--algorithm", "gauss-seidel")
    lib = libcosim_run(ssp, 20)
    assert gs.returncode == 0 and gs.summary["algorithm"] == "gauss-seidel"
    assert not np.array_equal(gs.columns["ft.Float64_continuous_output"][1:], lib["ft.Float64_continuous_output"])


def test_project_fmus_osp_system_vs_libcosim(ramp_fmus: Path, tmp_path: Path) -> None:
    """The project's own test FMUs (pythonfmu) in an OSP-authored system. Source.y = y0 + slope*t depends
    on the communication points: bit-identical because the engine steps an OSP system on libcosim's
    nanosecond grid. Source.y is in m and Gain.u in ft (their modelDescriptions): the engine converts
    connected values between the FMUs' units (SSP 1.0), libcosim ignores units, so Gain.y differs by the
    conversion factor: ours * 0.3048 = libcosim to 1 ulp (the product rounded in another order)."""
    require_libcosim()
    elements = [Element("Source", ramp_fmus / "Source.fmu", "resources/Source.fmu",
                        parameters={"slope": ("Real", "3.048"), "y0": ("Real", "0.5")}),
                Element("Gain", ramp_fmus / "Gain.fmu", parameters={"k": ("Real", "2.0")})]
    ssp = write_ssp(tmp_path / "ramp-osp.ssp", ssd_text("RampOsp", elements, [("Source", "y", "Gain", "u")], stop=1.0,
                                                         osp_step=0.1, all_connectors=False), elements)
    run = boostsim_run(ssp, tmp_path / "out")
    assert run.returncode == 0, run.stderr
    lib = libcosim_run(ssp, 10)
    assert np.array_equal(run.columns["Source.y"][1:], lib["Source.y"])
    np.testing.assert_allclose(run.columns["Gain.y"][1:] * 0.3048, lib["Gain.y"], rtol=2.3e-16, atol=0)
    assert not np.array_equal(run.columns["Gain.y"][1:], lib["Gain.y"])


@needs_reference_fmus
def test_validate_reports_the_master_and_precedence(tmp_path: Path) -> None:
    """Per setting: command line > org.boostsim.master > com.opensimulationplatform > default."""
    osp_only = reference_system(tmp_path, 1e-3, 1.0)
    out = boostsim_validate(osp_only).stdout
    assert ("OspReference: master: jacobi (annotation com.opensimulationplatform (FixedStepAlgorithm)), step 0.001 s "
            "(annotation com.opensimulationplatform (baseStepSize))") in out, out
    (tmp_path / "b").mkdir()
    both = reference_system(tmp_path / "b", 1e-3, 1.0, algorithm="gauss-seidel")  # ours names the algorithm only
    out = boostsim_validate(both).stdout
    assert ("master: gauss-seidel (annotation org.boostsim.master), step 0.001 s (annotation "
            "com.opensimulationplatform (baseStepSize))") in out, out
    run = boostsim_run(both, tmp_path / "out", "--algorithm", "jacobi", "--step", "0.01")
    assert run.summary["algorithm"] == "jacobi" and run.summary["step_size_s"] == 0.01 and run.summary["steps"] == 100


@needs_reference_fmus
def test_step_size_hint_needing_multi_rate_is_refused(tmp_path: Path) -> None:
    elements = [Element("dq", FMI2 / "Dahlquist.fmu", step_size_hint=0.01), Element("bb", FMI2 / "BouncingBall.fmu")]
    ssp = write_ssp(tmp_path / "hint.ssp", ssd_text("Hint", elements, stop=1.0, osp_step=1e-3, all_connectors=False),
                    elements)
    run = boostsim_run(ssp, tmp_path / "out")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.splitlines()[0] == (
        "error: SystemStructure.ssd: Component dq: osp:StepSizeHint 0.01 s asks for a step every 10 macro steps of "
        "0.001 s (multi-rate); this engine steps every component at every macro step: remove the hint or make it "
        "the step size"), run.stderr
    same = write_ssp(tmp_path / "same.ssp", ssd_text("Hint", [Element("dq", FMI2 / "Dahlquist.fmu", step_size_hint=1e-3)],
                                                       stop=0.01, osp_step=1e-3, all_connectors=False),
                     [Element("dq", FMI2 / "Dahlquist.fmu")])
    assert boostsim_run(same, tmp_path / "out2").returncode == 0  # a hint equal to the step is one rate


def two_system_ssp(tmp_path: Path) -> Path:
    """An .ssp with SystemStructure.ssd (stop 1 s, step 0.1 s) and Variant.ssd (stop 2 s, step 0.5 s, k = 2
    from a .ssv only the variant references)."""
    elements = [Element("dq", FMI2 / "Dahlquist.fmu", "resources/Dahlquist.fmu")]
    default = ssd_text("Default", elements, stop=1.0, osp_step=0.1)
    variant = ssd_text("Variant", elements, stop=2.0, osp_step=0.5).replace(
        "</ssd:Connectors>", '</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding source="resources/dq.ssv"/>'
                             '</ssd:ParameterBindings>', 1)  # schema order: Connectors, ParameterBindings
    ssv = ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet version="1.0" name="dq" '
           'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:Parameters>'
           '<ssv:Parameter name="k"><ssv:Real value="2.0"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')
    return write_ssp(tmp_path / "two.ssp", default, elements, extra={"Variant.ssd": variant.encode(),
                                                                    "resources/dq.ssv": ssv.encode()})


@needs_reference_fmus
def test_several_ssd_files_and_referenced_ssv(tmp_path: Path) -> None:
    """SystemStructure.ssd by default, --system for another; a .ssv referenced by the second one."""
    ssp = two_system_ssp(tmp_path)
    a = boostsim_run(ssp, tmp_path / "a")
    b = boostsim_run(ssp, tmp_path / "b", "--system", "Variant.ssd")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert a.summary["system"] == "Default" and a.summary["steps"] == 10
    assert b.summary["system"] == "Variant" and b.summary["steps"] == 4 and b.summary["step_size_s"] == 0.5
    assert b.columns["dq.x"][-1] != a.columns["dq.x"][-1]  # k = 2 from the .ssv


@needs_reference_fmus
def test_generic_cli_takes_system_like_boostsim(tmp_path: Path) -> None:
    """``python -m orchestrator validate|run --system NAME.ssd``, typed as a user would: the same flag as
    ``boostsim``; a name the archive does not hold is exit 2 naming it."""
    ssp = two_system_ssp(tmp_path)
    generic = [sys.executable, "-m", "orchestrator"]
    valid = subprocess.run([*generic, "validate", str(ssp), "--system", "Variant.ssd"], capture_output=True,
                           text=True, timeout=120)
    assert valid.returncode == 0 and valid.stdout.strip().endswith("valid"), valid.stdout + valid.stderr
    run = subprocess.run([*generic, "run", str(ssp), "--system", "Variant.ssd", "--out", str(tmp_path / "o"),
                          "--no-progress"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "steps: 4" in run.stdout and (tmp_path / "o" / "Variant.csv").is_file(), run.stdout
    missing = subprocess.run([*generic, "run", str(ssp), "--system", "Nope.ssd", "--out", str(tmp_path / "n")],
                             capture_output=True, text=True, timeout=120)
    assert missing.returncode == 2 and "system 'Nope.ssd' not found" in missing.stderr, missing.stderr
    assert "Traceback" not in missing.stderr


@needs_reference_fmus
def test_generic_summary_has_no_rocket_fields(tmp_path: Path) -> None:
    run = boostsim_run(reference_system(tmp_path, 0.1, 1.0), tmp_path / "out")
    assert set(run.summary) == {"status", "system", "algorithm", "step_size_s", "steps", "t_end_s", "wall_s",
                                "fmu_time_s", "final", "units"}
    assert run.summary["final"]["stair.counter"] == 2 and run.summary["units"]["bb.h"] == "m"  # counts seconds from 1
    assert "payload_ratio" not in run.stdout and "apogee" not in run.stdout


SSV = ('<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet version="1.0" name="p" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"><ssv:Parameters>'
       '<ssv:Parameter name="decay"><ssv:Real value="1.5"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet>')


def _mapping(transformation: str) -> str:
    return ('<?xml version="1.0" encoding="UTF-8"?><ssm:ParameterMapping version="1.0" '
            'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">'
            f'<ssm:MappingEntry source="decay" target="k">{transformation}</ssm:MappingEntry></ssm:ParameterMapping>')


@needs_reference_fmus
@pytest.mark.parametrize("inline", [False, True])
def test_parameter_mapping_renames_and_transforms(inline: bool, tmp_path: Path) -> None:
    """An .ssv value 'decay' = 1.5 mapped to Dahlquist's k with factor 2 (from an .ssm, or inline)."""
    import orchestrator
    from orchestrator.model import resolve

    elements = [Element("dq", FMI2 / "Dahlquist.fmu", "resources/Dahlquist.fmu")]
    mapping = _mapping('<ssc:LinearTransformation factor="2" offset="0"/>')
    ref = (f'<ssd:ParameterMapping>{mapping.split("?>", 1)[1]}</ssd:ParameterMapping>' if inline
           else '<ssd:ParameterMapping source="resources/map.ssm"/>')
    text = ssd_text("Mapped", elements, stop=1.0, osp_step=0.1).replace(
        "</ssd:Connectors>", '</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv">'
                             f'{ref}</ssd:ParameterBinding></ssd:ParameterBindings>', 1)
    ssp = write_ssp(tmp_path / "mapped.ssp", text, elements,
                    extra={"resources/p.ssv": SSV.encode(), "resources/map.ssm": mapping.encode()})
    with orchestrator.load(ssp) as system:
        assert [(a.variable.qualified, a.value) for a in resolve(system).assignments] == [("dq.k", 3.0)]
    assert boostsim_run(ssp, tmp_path / "out").returncode == 0


@needs_reference_fmus
def test_parameter_mapping_transformation_not_supported_is_refused(tmp_path: Path) -> None:
    elements = [Element("dq", FMI2 / "Dahlquist.fmu")]
    text = ssd_text("Mapped", elements, stop=1.0, osp_step=0.1).replace(
        "</ssd:Connectors>", '</ssd:Connectors><ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv">'
                             '<ssd:ParameterMapping source="map.ssm"/></ssd:ParameterBinding></ssd:ParameterBindings>', 1)
    mapping = _mapping('<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
                       '</ssc:BooleanMappingTransformation>')
    ssp = write_ssp(tmp_path / "mapped.ssp", text, elements, extra={"p.ssv": SSV.encode(), "map.ssm": mapping.encode()})
    run = boostsim_run(ssp, tmp_path / "out")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.splitlines()[0] == ("error: map.ssm: MappingEntry decay -> k: BooleanMappingTransformation is "
                                          "not supported (only LinearTransformation)"), run.stderr
