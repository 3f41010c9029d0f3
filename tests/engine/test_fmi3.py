"""FMI 3.0 flight software next to FMI 2.0 FMUs (issue 14), tested on the built products.

* GuidanceC3.fmu (FMI 3.0, ``boostsim build``) validates with fmpy and ``boostsim validate``;
* the mixed system BoostAscent-CGuidance3.ssp (Vehicle FMI 2.0 + GuidanceC3 FMI 3.0) flies to orbit
  through the CLI with every recorded signal bit-identical to BoostAscent-CGuidance.ssp (GuidanceC,
  FMI 2.0): the same commands at every step;
* FMI 3.0 FMUs this master cannot run are refused with exit 2 and the reason on the first line: one
  that needs Event Mode (a Clock), one with an unsupported type (Binary) on a connection;
* an Int64 beyond 2**53 fails the run with the reason (the float64 value buffer cannot carry it);
* tests/support/hosts/host3.c, a plain C FMI 3.0 host, steps GuidanceC3 to the same numbers host.c gets from
  GuidanceC.

The Reference-FMUs 3.0 are covered in tests/interop (docs/conformance.md).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from boostsim.build import fmi_headers_dir
from interop.systems import REFERENCE_FMUS, Element, ssd_text, write_ssp
from support.chost import HOSTS

BOOSTSIM = str(Path(sys.executable).with_name("boostsim"))

REFERENCE_FMI3 = REFERENCE_FMUS / "fmi3"


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([BOOSTSIM, *args], capture_output=True, text=True, timeout=timeout)


def test_guidance_c3_is_a_valid_fmi3_fmu(build_dir: Path) -> None:
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    fmu = build_dir / "GuidanceC3.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None and not md.coSimulation.hasEventMode
    names = {v.name: v.type for v in md.modelVariables}
    assert names["theta_T"] == "Float64" and names["phase"] == "Int32" and names["cutoff"] == "Boolean"
    proc = cli("validate", str(fmu))
    assert proc.returncode == 0, proc.stderr
    proc = cli("validate", str(build_dir / "BoostAscent-CGuidance3.ssp"))
    assert proc.returncode == 0 and "valid" in proc.stdout, proc.stderr


def _fly(ssp: Path, out: Path) -> tuple[dict, dict]:
    import json

    proc = cli("run", str(ssp), "--out", str(out), "--format", "npz", "--no-progress", "--require-orbit")
    assert proc.returncode == 0, proc.stderr
    with np.load(out / "results.npz") as data:
        columns = {k: data[k] for k in data.files}
    return columns, json.loads((out / "summary.json").read_text())


def test_mixed_fmi2_fmi3_system_flies_to_orbit_with_the_commands_of_guidance_c(build_dir: Path,
                                                                                  tmp_path: Path) -> None:
    c3, summary3 = _fly(build_dir / "BoostAscent-CGuidance3.ssp", tmp_path / "c3")
    c2, summary2 = _fly(build_dir / "BoostAscent-CGuidance.ssp", tmp_path / "c2")
    assert summary3["status"] == "orbit"
    assert set(c3) == set(c2)
    assert len(c3["time"]) > 2000
    for name in c2:  # commands (Guidance.*) and the flight they give (Vehicle.*), at every step
        assert np.array_equal(c3[name], c2[name]), name
    assert summary3["t_cutoff_s"] == summary2["t_cutoff_s"]



def test_fmi3_error_reaches_the_user_like_fmi2(build_dir: Path, tmp_path: Path) -> None:
    """The FMU's own log message (fmi3Error at initialization) is the first line, as with GuidanceC."""
    lines = {}
    for system in ("BoostAscent-CGuidance", "BoostAscent-CGuidance3"):
        proc = cli("run", str(build_dir / f"{system}.ssp"), "--set", "Guidance.theta_max=-1", "--out",
                   str(tmp_path / system), "--no-progress")
        assert proc.returncode == 2, proc.stderr
        lines[system] = _first_line(proc)
    want = "theta_max = -1 must exceed theta_min = -0.2007128639793479"
    assert lines["BoostAscent-CGuidance3"] == f"error: Guidance.fmi3ExitInitializationMode at t=0.0: {want}"
    assert lines["BoostAscent-CGuidance"] == f"error: Guidance.fmi2ExitInitializationMode at t=0.0: {want}"

def _system_with_guidance(build_dir: Path, dest: Path, edit) -> Path:  # noqa: ANN001
    """BoostAscent-CGuidance3.ssp with GuidanceC3.fmu's modelDescription.xml passed through ``edit``."""
    src = build_dir / "BoostAscent-CGuidance3.ssp"
    with zipfile.ZipFile(build_dir / "GuidanceC3.fmu") as z:
        fmu_entries = {i.filename: z.read(i) for i in z.infolist()}
    fmu_entries["modelDescription.xml"] = edit(fmu_entries["modelDescription.xml"].decode()).encode()
    fmu = dest.with_suffix(".fmu")
    with zipfile.ZipFile(fmu, "w") as z:
        for name, data in fmu_entries.items():
            z.writestr(name, data)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for i in zin.infolist():
            zout.writestr(i, fmu.read_bytes() if i.filename.endswith("GuidanceC3.fmu") else zin.read(i))
    return dest


def _first_line(proc: subprocess.CompletedProcess) -> str:
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.stderr.strip().splitlines()[0] if proc.stderr.strip() else ""


def test_fmi3_fmu_that_needs_event_mode_is_refused_naming_it(build_dir: Path, tmp_path: Path) -> None:
    def add_clock(xml: str) -> str:
        return xml.replace("  </ModelVariables>", '    <Clock name="tick" valueReference="9999" causality="input" '
                                                   'variability="discrete" intervalVariability="triggered"/>\n'
                                                   "  </ModelVariables>")

    ssp = _system_with_guidance(build_dir, tmp_path / "clocked.ssp", add_clock)
    proc = cli("run", str(ssp), "--out", str(tmp_path / "out"), "--no-progress")
    first = _first_line(proc)
    assert proc.returncode == 2, proc.stderr
    assert "GuidanceC3.fmu" in first and "Clock variables (tick) need Event Mode" in first, first
    proc = cli("validate", str(ssp))  # validate lists the problems on stdout, exit 1
    assert proc.returncode == 1 and "Clock variables (tick) need Event Mode" in proc.stdout, proc.stdout
    assert not (tmp_path / "out" / "results.csv").exists()


def test_fmi3_unsupported_type_on_a_connection_is_refused_naming_it(build_dir: Path, tmp_path: Path) -> None:
    def binary_throttle(xml: str) -> str:
        line = re.search(r'    <Float64 name="throttle" valueReference="(\d+)"[^\n]*\n', xml)
        return xml.replace(line.group(0), f'    <Binary name="throttle" valueReference="{line.group(1)}" '
                                          'causality="output" variability="discrete" initial="calculated"/>\n')

    ssp = _system_with_guidance(build_dir, tmp_path / "binary.ssp", binary_throttle)
    proc = cli("run", str(ssp), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    assert "throttle" in proc.stderr and "Binary" in proc.stderr, proc.stderr
    assert "Binary connections are not supported" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.skipif(not (REFERENCE_FMI3 / "Feedthrough.fmu").is_file(), reason="Reference-FMUs 3.0 not found")
def test_int64_beyond_2_53_fails_the_run_with_the_reason(tmp_path: Path) -> None:
    elements = [Element("F", REFERENCE_FMI3 / "Feedthrough.fmu",
                        parameters={"Int64_input": ("Integer", str(2 ** 53 + 2))})]
    ssp = write_ssp(tmp_path / "wide.ssp", ssd_text("Wide", elements, stop=1.0, step=0.5), elements)
    proc = cli("run", str(ssp), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode == 2, proc.stderr  # found at initialization (t = 0): exit 2, as a bad start value
    assert "beyond 2**53" in _first_line(proc) and "F.fmi3GetInt64" in _first_line(proc), proc.stderr


# -- the plain C FMI 3.0 host -----------------------------------------------------------------------
def _compile(tmp: Path, source: str) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp / Path(source).stem
    subprocess.run([cc, "-O2", "-Wall", "-Wextra", "-Wno-unused-parameter", f"-I{fmi_headers_dir()}", "-o",
                    str(exe), str(HOSTS / source), "-ldl"], check=True)
    return exe


def test_plain_c_fmi3_host_steps_guidance_c3_like_host_c_steps_guidance_c(build_dir: Path, tmp_path: Path) -> None:
    from fmpy import extract, read_model_description

    code = {"Real": "r", "Float64": "r", "Integer": "i", "Int32": "i", "Boolean": "b"}
    # the terminal phase from the first step (h > h_star); then cutoff (V_i >= v_final)
    cases = [{"h": 70000.0, "V_i": 5000.0, "h_dot": 900.0, "V_i_dot": 20.0},
             {"h": 120000.0, "V_i": 7930.0, "h_dot": 10.0, "V_i_dot": 30.0}]
    gets = ["theta_T", "throttle", "h_des", "hp", "delta_theta", "phase", "cutoff"]
    exes = {source: _compile(tmp_path, source) for source in ("host.c", "host3.c")}
    for k, sets in enumerate(cases):
        outputs = {}
        for source, fmu in (("host.c", "GuidanceC.fmu"), ("host3.c", "GuidanceC3.fmu")):
            directory = Path(extract(str(build_dir / fmu), str(tmp_path / f"{fmu}-{k}")))
            variables = {v.name: v for v in read_model_description(str(directory)).modelVariables}
            ref = lambda n: f"G.{code[variables[n].type]}{variables[n].valueReference}"  # noqa: E731
            args = [str(exes[source]), "--fmu", "G", str(directory), "-", "-", "--steps", "20", "--log"]
            args += [a for n, x in sets.items() for a in ("--set", f"{ref(n)}={x!r}")]
            args += [a for n in gets for a in ("--get", ref(n))]
            proc = subprocess.run(args, capture_output=True, text=True, timeout=60, env={"PATH": "/usr/bin:/bin"})
            assert proc.returncode == 0, proc.stderr
            lines = proc.stdout.splitlines()
            assert lines[-1] == "DONE"
            rows = [line for line in lines if line[:1].isdigit()]
            events = [line.split(": ", 1)[1] for line in lines if line.startswith("LOG G OK logEvents")]
            outputs[source] = (rows, [m for m in events if not m.startswith("instantiated")])
        rows, events = outputs["host3.c"]
        assert len(rows) == 21
        assert outputs["host3.c"] == outputs["host.c"]  # same numbers (%.17g), same phase-change messages
        assert events and events[0].startswith("terminal phase" if k == 0 else "cutoff"), events
        assert rows[-1].split()[-2:] == (["3", "0"] if k == 0 else ["4", "1"])  # phase, cutoff


@pytest.mark.skipif(not (REFERENCE_FMI3 / "Feedthrough.fmu").is_file(), reason="Reference-FMUs 3.0 not found")
def test_integer_start_value_outside_its_fmi3_type_is_refused(tmp_path: Path) -> None:
    elements = [Element("F", REFERENCE_FMI3 / "Feedthrough.fmu", parameters={"UInt8_input": ("Integer", "300")})]
    ssp = write_ssp(tmp_path / "u8.ssp", ssd_text("U8", elements, stop=1.0, step=0.5), elements)
    proc = cli("run", str(ssp), "--out", str(tmp_path / "out"), "--no-progress")
    assert proc.returncode == 2, proc.stderr
    assert "F.UInt8_input = 300 is outside the UInt8 range [0, 255]" in _first_line(proc)


# -- fmi3DoStep results, on the FMI 3.0 slave adapter with a stand-in for the FMU ----------------------
class _StepResult:
    """Stands in for fmpy's FMU3Slave: fmi3DoStep sets the out-arguments and returns/raises a status."""

    component = None

    def __init__(self, status: int, terminate: bool = False, early: bool = False, last: float = 0.05) -> None:
        self.status, self.terminate, self.early, self.last = status, terminate, early, last

    def fmi3DoStep(self, c, t, h, no_set, event, terminate, early, last):  # noqa: ANN001, N802
        terminate._obj.value, early._obj.value, last._obj.value = self.terminate, self.early, self.last
        if self.status > 1:
            from fmpy.fmi1 import FMICallException

            raise FMICallException("fmi3DoStep", self.status)
        return self.status


def _slave(fmu: _StepResult):
    from orchestrator.execution import _Port
    from orchestrator.fmi3 import PORTS, Fmi3Slave

    slave = Fmi3Slave("G", fmu, terminations=[])
    for port, (ctype, dtype) in PORTS.items():
        slave.outputs[port] = _Port(ctype, dtype, [])
        slave.out_slices[port] = slice(0, 0)
    slave.prepare()
    return slave


@pytest.mark.parametrize("status", [0, 2], ids=["fmi3OK", "fmi3Discard"])
def test_terminate_simulation_ends_the_run_at_last_successful_time(status: int) -> None:
    slave = _slave(_StepResult(status, terminate=True, last=0.05))
    slave.do_step(0.0, 0.1)
    assert [str(t) for t in slave.terminations] == ["terminated by G at t=0.05"]


@pytest.mark.parametrize("result, why", [
    (_StepResult(2), "fmi3Discard without a termination request"),
    (_StepResult(0, early=True), "returned early at lastSuccessfulTime = 0.05 although earlyReturnAllowed = false"),
    (_StepResult(3), "fmi3DoStep failed with status 3 (error)"),
], ids=["discard", "early return", "error"])
def test_fmi3_step_failures_fail_the_run_with_the_reason(result: _StepResult, why: str) -> None:
    from orchestrator.execution import FmuCallError

    slave = _slave(result)
    with pytest.raises(FmuCallError) as info:
        slave.do_step(0.0, 0.1)
    assert info.value.call == "fmi3DoStep" and why in str(info.value.cause)
    assert slave.terminations == []
