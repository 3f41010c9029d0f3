"""GuidanceC.fmu: the C guidance computer (fmus/guidance_c) -- build, validation, FMI behaviour, table
generator, and a closed-loop flight with the Python Vehicle.fmu.

Closed-loop tolerances (stated from what it achieves with ssp/guidance_c_table.ssv made from the
nominal's out/nominal/results.csv, m0 = 22,000 slug, S_W = 2,000 ft^2, Isp = 405 s, 61 knots; 0.1 s
Gauss-Seidel, guidance first): cutoff at t = 273.1 s with h = 398,866 ft, gamma_i = 0.390 deg, V_i = 26,010 ft/s,
q_max reached 586 psf (limit 575 psf, only in the tabulated throttle) -- the nominal itself ends at
398,875 ft / 0.390 deg. In the C host (Jacobi): 398,881 ft / 0.370 deg.
Asserted: cutoff before 400 s, |h - 400,000 ft| <= 5,000 ft, |gamma_i| <= 1 deg, q <= 650 psf.
"""
from __future__ import annotations

import ctypes
import math
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from fmpy import calloc, extract, free, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)
from fmpy.validation import validate_fmu

from fmus.guidance_c import make_table as mt
from boostsim.build_c import TABLE_SIZE, build_c_fmu

REPO = Path(__file__).resolve().parents[2]
SSV = REPO / "ssp" / "guidance_c_table.ssv"
FT = 0.3048
SLUG = 14.59390293720636
PSF = 4.4482216152605 / FT**2
DEG = math.pi / 180.0
NAV = ("h", "V_i", "gamma_i", "V_e", "gamma_e", "m", "q", "h_dot", "V_i_dot")
SSV_NS = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
          "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon"}


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmu(build_dir: Path) -> Path:
    return build_dir / "GuidanceC.fmu"


@pytest.fixture(scope="module")
def vehicle_fmu(build_dir: Path) -> Path:
    return build_dir / "Vehicle.fmu"


def ssv_parameters(path: Path) -> dict[str, float | int]:
    """Parameter name -> SI value, parsed with lxml (Real values converted with the file's ssv:Units)."""
    root = etree.parse(str(path)).getroot()
    units = {}
    for u in root.findall("ssv:Units/ssc:Unit", SSV_NS):
        base = u.find("ssc:BaseUnit", SSV_NS)
        units[u.get("name")] = (float(base.get("factor", "1")), float(base.get("offset", "0")))
    values: dict[str, float | int] = {}
    for p in root.findall("ssv:Parameters/ssv:Parameter", SSV_NS):
        typed = p[0]
        if etree.QName(typed).localname == "Integer":
            values[p.get("name")] = int(typed.get("value"))
        else:
            factor, offset = units[typed.get("unit")] if typed.get("unit") else (1.0, 0.0)
            values[p.get("name")] = float(typed.get("value")) * factor + offset
    return values


class Slave:
    """An fmpy FMU2Slave with captured log messages and value references by name."""

    def __init__(self, path: Path, name: str, logging_on: bool = False):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def logger(env, instance, status, category, message):
            self.messages.append((status, message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.dir = extract(str(path))
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=self.callbacks, loggingOn=logging_on)

    def init(self, reals: dict[str, float] = (), integers: dict[str, int] = ()) -> None:
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        reals, integers = dict(reals), dict(integers)
        if reals:
            self.s.setReal([self.vr[k] for k in reals], list(reals.values()))
        if integers:
            self.s.setInteger([self.vr[k] for k in integers], list(integers.values()))

    def real(self, *names: str) -> list[float]:
        return self.s.getReal([self.vr[n] for n in names])

    def set_real(self, **values: float) -> None:
        self.s.setReal([self.vr[k] for k in values], list(values.values()))

    def close(self) -> None:
        self.s.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def table_arrays(params: dict[str, float | int]):
    n = int(params["table_n"])
    return [np.array([params[f"{prefix}_{k}"] for k in range(n)])
            for prefix in ("table_x", "table_theta", "table_throttle", "table_h", "table_hp", "table_vdot")]


# ---------------------------------------------------------------------------------------------
# build and model description
# ---------------------------------------------------------------------------------------------
def test_validates(fmu):
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as zf:
        assert sorted(zf.namelist()) == ["binaries/linux64/GuidanceC.so", "modelDescription.xml"]


def test_build_is_deterministic(fmu, tmp_path, monkeypatch):
    monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    again = build_c_fmu(tmp_path)
    assert again.read_bytes() == fmu.read_bytes()


def test_model_description_contract(fmu):
    """Same names/units/types as the Python guidance; every variable described; units declared."""
    from fmus.common.units import UNITS
    from fmus.guidance.guidance_fmu import INPUTS, OUTPUTS

    md = read_model_description(str(fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None and md.modelExchange is None
    d = md.defaultExperiment
    assert (float(d.startTime), float(d.stopTime), float(d.stepSize)) == (0.0, 400.0, 0.1)
    by_name = {v.name: v for v in md.modelVariables}
    units = {u.name: {d.name for d in u.displayUnits} for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.unit:
            assert v.unit in UNITS and v.unit in units, v.name
            if v.displayUnit:
                assert v.displayUnit in units[v.unit], v.name
    for name, (_, unit, disp, _) in INPUTS.items():
        v = by_name[name]
        assert (v.causality, v.type, v.unit, v.displayUnit) == ("input", "Real", unit, disp), name
    for name in ("theta_T", "throttle", "cutoff", "phase", "h_des", "hp_des"):
        _, type_, unit, disp, _ = OUTPUTS[name]
        v = by_name[name]
        assert (v.causality, v.type, v.unit, v.displayUnit) == ("output", type_, unit, disp), name
    outputs = {u.variable.name for u in md.outputs}
    assert {"theta_T", "throttle", "cutoff", "phase", "h_des", "hp_des"} <= outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    assert int(by_name["table_n"].start) == ssv_parameters(SSV)["table_n"] <= TABLE_SIZE
    assert f"table_x_{TABLE_SIZE - 1}" in by_name and f"table_x_{TABLE_SIZE}" not in by_name


def test_table_defaults_are_the_ssv(fmu):
    md = read_model_description(str(fmu))
    params = ssv_parameters(SSV)
    for v in md.modelVariables:
        if v.name in params:
            assert float(v.start) == pytest.approx(params[v.name], rel=1e-14, abs=1e-12), v.name


def test_all_fmi2_functions_exported(fmu, tmp_path):
    """Every function declared in fmpy's fmi2Functions.h (CS and ME) is exported; ME ones refuse."""
    import fmpy

    header = (Path(fmpy.__file__).parent / "c-code" / "fmi2Functions.h").read_text()
    names = sorted(set(re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", header)))
    assert len(names) >= 40
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
    lib = ctypes.CDLL(str(tmp_path / "binaries" / "linux64" / "GuidanceC.so"))
    missing = [n for n in names if not hasattr(lib, n)]
    assert missing == []
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0" and lib.fmi2GetTypesPlatform() == b"default"


# ---------------------------------------------------------------------------------------------
# behaviour
# ---------------------------------------------------------------------------------------------
def test_simulate_standalone_constant_inputs(fmu):
    params = ssv_parameters(SSV)
    x, theta, throttle, h_tab, hp_tab, vdot_tab = table_arrays(params)
    out = ["theta_T", "throttle", "cutoff", "phase", "h_des", "hp_des", "hp", "delta_theta"]

    # initial phase: the open-loop table
    v = 900.0
    res = simulate_fmu(str(fmu), stop_time=2.0, output_interval=0.1, output=out,
                       start_values={"V_i": v, "h": 15_000.0, "h_dot": 400.0, "V_i_dot": 12.0})
    assert np.allclose(res["theta_T"], np.interp(v, x, theta), rtol=0, atol=1e-12)
    assert np.allclose(res["throttle"], np.interp(v, x, throttle), rtol=0, atol=1e-12)
    assert np.all(res["phase"] == 1) and not res["cutoff"].any()
    assert np.allclose(res["h_des"], np.interp(v, x, h_tab)) and np.allclose(res["hp_des"], np.interp(v, x, hp_tab))

    # terminal phase: Eq. (26) about the table, clamped, full throttle; the slope h' = h_dot / V_dot with
    # V_dot the table's (default) or the measured V_i_dot (slope_from_model = false, the paper)
    v, h, h_dot, v_dot = 4000.0, 97_000.0, 900.0, 60.0
    k1, k2 = -5e-5 / FT, -0.175
    for from_model, divisor in ((True, np.interp(v, x, vdot_tab)), (False, v_dot)):
        res = simulate_fmu(str(fmu), stop_time=2.0, output_interval=0.1, output=out,
                           start_values={"V_i": v, "h": h, "h_dot": h_dot, "V_i_dot": v_dot,
                                         "slope_from_model": from_model})
        dtheta = k1 * (h - np.interp(v, x, h_tab)) + k2 * (h_dot / divisor - np.interp(v, x, hp_tab))
        expect = min(74.5 * DEG, max(-11.5 * DEG, np.interp(v, x, theta) + dtheta))
        assert np.all(res["phase"] == 3) and np.all(res["throttle"] == 1.0)
        assert np.allclose(res["hp"], h_dot / divisor, rtol=1e-15, atol=0), from_model
        assert np.allclose(res["theta_T"], expect, rtol=0, atol=1e-12), from_model
        assert np.allclose(res["delta_theta"], dtheta, rtol=0, atol=1e-12), from_model
    assert 20.0 < np.interp(v, x, vdot_tab) < 200.0  # the nominal's acceleration there, m/s^2 (not the 60 input)

    # cutoff: V_i >= V_f = 26,000 ft/s
    res = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.1, output=out,
                       start_values={"V_i": 26_000.0 * FT + 0.01, "h": 121_000.0})
    assert res["cutoff"].all() and np.all(res["throttle"] == 0.0) and np.all(res["phase"] == 4)


def test_command_rate_is_bounded(fmu):
    """theta_T moves from its last value by at most theta_rate_max x (t - t_last); the first command
    after initialisation is free; theta_rate_max = 0 is the paper's unbounded law."""
    params = ssv_parameters(SSV)
    x, theta, *_ = table_arrays(params)
    rate = 10.0 * DEG  # the default, the Vehicle's thrust-vector actuator limit
    v0, v1 = 1000.0, 2600.0  # two table points where the open-loop command differs by more than 1 deg
    th0, th1 = np.interp(v0, x, theta), np.interp(v1, x, theta)
    assert abs(th1 - th0) > 1.0 * DEG
    for bound in (rate, 0.0):
        g = Slave(fmu, "rate")
        try:
            g.init({"V_i": v0, "h": 15_000.0, "theta_rate_max": bound})
            g.s.exitInitializationMode()
            first = g.real("theta_T")[0]
            assert first == pytest.approx(th0, rel=0, abs=1e-15)  # first command: the table value at once
            g.s.doStep(0.0, 0.1)
            assert g.real("theta_T") == [first]  # same time, same input
            g.set_real(V_i=v1)
            got = []
            for k in range(1, int(abs(th1 - th0) / (rate * 0.1)) + 10):
                g.s.doStep(round(0.1 * k, 10), 0.1)
                got.append(g.real("theta_T")[0])
            if bound == 0.0:
                assert got == pytest.approx([th1] * len(got), rel=0, abs=1e-15)
            else:
                step = np.diff(np.concatenate([[first], got]))
                assert np.all(np.abs(step) <= rate * 0.1 * (1 + 1e-12))
                n = int(abs(th1 - th0) // (rate * 0.1))
                assert np.allclose(step[:n], np.sign(th1 - th0) * rate * 0.1, rtol=1e-9, atol=0)
                assert got[-5:] == pytest.approx([th1] * 5, rel=0, abs=1e-15)  # reached and held
        finally:
            g.close()


def test_nan_input_is_an_error_naming_it(fmu):
    g = Slave(fmu, "nan")
    try:
        g.init({"V_i": 1000.0})
        g.s.exitInitializationMode()
        with pytest.raises(FMICallException) as err:
            g.set_real(V_i_dot=float("nan"))
        assert err.value.status == fmi2Error
        assert any(status == fmi2Error and "V_i_dot" in msg for status, msg in g.messages), g.messages
        g.messages.clear()
        with pytest.raises(FMICallException):
            g.set_real(h=float("inf"))
        assert any(msg.startswith("fmi2SetReal: h = inf is not finite") for _, msg in g.messages), g.messages
        # the value was rejected and the instance still works
        assert g.real("V_i_dot", "h") == [0.0, 0.0]
        g.s.doStep(0.0, 0.1)
        assert math.isfinite(g.real("theta_T")[0])
    finally:
        g.close()


def test_value_outside_its_declared_range_is_an_error_naming_it(fmu):
    """Inputs and parameters that physics bounds declare min/max (as the Python guidance) and the FMU
    rejects a value outside with fmi2Error naming variable, value and range; the old value stays."""
    md = read_model_description(str(fmu))
    declared = {v.name: (v.min, v.max) for v in md.modelVariables if v.min is not None or v.max is not None}
    assert tuple(float(x) for x in declared["gamma_i"]) == (-math.pi / 2, math.pi / 2)
    assert {"V_i", "V_e", "m", "q", "gamma_e", "v_final", "h_star", "theta_min", "theta_max"} <= set(declared)
    g = Slave(fmu, "range")
    try:
        g.init({"V_i": 1000.0})
        g.s.exitInitializationMode()
        with pytest.raises(FMICallException) as err:
            g.set_real(gamma_i=3.0)
        assert err.value.status == fmi2Error
        assert any(msg.startswith("fmi2SetReal: gamma_i = 3 is outside [-1.5707963267948966, "
                                  "1.5707963267948966] rad") for _, msg in g.messages), g.messages
        with pytest.raises(FMICallException):
            g.set_real(m=-1.0)
        assert g.real("gamma_i", "m") == [0.0, 0.0]
        g.set_real(gamma_i=0.5)  # in range: taken
        assert g.real("gamma_i") == [0.5]
    finally:
        g.close()


def test_call_errors_are_reported(fmu):
    g = Slave(fmu, "errors")
    try:
        g.init()
        with pytest.raises(FMICallException):
            g.set_real(theta_T=0.1)  # an output
        assert "theta_T is an output" in g.messages[-1][1]
        g.set_real(table_x_5=g.real("table_x_3")[0])  # not strictly increasing
        with pytest.raises(FMICallException):
            g.s.exitInitializationMode()
        assert g.messages[-1][1].startswith("table_x_5 = ") and "table_x_4" in g.messages[-1][1]
        g.set_real(table_x_5=ssv_parameters(SSV)["table_x_5"])
        g.s.exitInitializationMode()
        with pytest.raises(FMICallException):
            g.set_real(k1=0.0)  # fixed parameter after initialisation
        assert "k1 is a fixed parameter" in g.messages[-1][1]
        with pytest.raises(FMICallException):
            g.s.getDirectionalDerivative([g.vr["theta_T"]], [g.vr["h"]], [1.0])
        assert "not supported" in g.messages[-1][1]
        with pytest.raises(FMICallException):
            g.s.doStep(0.0, -0.1)
    finally:
        g.close()


def test_fmu_state_round_trip(fmu):
    g = Slave(fmu, "state")
    try:
        g.init({"V_i": 2000.0, "h": 40_000.0})
        g.s.exitInitializationMode()
        g.s.doStep(0.0, 0.1)
        state = g.s.getFMUstate()
        blob = g.s.serializeFMUstate(state)
        g.set_real(V_i=8000.0)
        g.s.doStep(0.1, 0.1)
        assert g.s.getBoolean([g.vr["cutoff"]]) == [True]
        g.s.setFMUstate(g.s.deSerializeFMUstate(blob))
        assert g.s.getBoolean([g.vr["cutoff"]]) == [False] and g.real("V_i") == [2000.0]
        g.s.freeFMUstate(state)
        g.s.reset()  # back to the start values
        assert g.real("V_i") == [0.0] and g.s.getInteger([g.vr["phase"]]) == [1]
        g.init({"V_i": 3000.0})
        g.s.exitInitializationMode()
        g.s.doStep(0.0, 0.1)
        assert g.s.getRealStatus(2) == pytest.approx(0.1)  # fmi2LastSuccessfulTime
    finally:
        g.close()


# ---------------------------------------------------------------------------------------------
# table generator
# ---------------------------------------------------------------------------------------------
def _synthetic_run(path: Path, orchestrator: bool) -> None:
    """A nominal-like run: pad plateau and dip in V_i, a throttle bucket, a terminal jump, cutoff;
    in the orchestrator's format the command columns trail the state by one row."""
    t = np.round(np.arange(0.0, 240.0, 0.1), 1)
    v = 463.8 + 0.5 * 33.0 * np.clip(t - 1.0, 0.0, None) ** 1.0 * (1 + t / 60.0)
    v[3:8] = v[3] - 0.01  # on the pad: constant/dipping
    h = 0.5 * t**2 * 4.0
    theta = np.where(t < 165.0, (74.5 - 0.3 * t) * DEG, -5.0 * DEG + 0.0 * t)
    throttle = np.where((t >= 40.0) & (t < 90.0), 0.78, 1.0)
    phase = np.where(t < 165.0, np.where(throttle < 1.0, 2, 1), 3)
    throttle[-1], phase[-1] = 0.0, 4
    cols = {"time": t, "V_i": v, "h": h, "theta_T": theta, "throttle": throttle, "phase": phase}
    if orchestrator:  # the recording at t + h holds the commands computed at t
        for k in ("theta_T", "throttle", "phase"):
            cols[k] = np.concatenate([cols[k][:1], cols[k][:-1]])
        header = ["time [s]", "Vehicle.V_i [m/s]", "Vehicle.h [m]", "Guidance.theta_T [rad]",
                  "Guidance.throttle [1]", "Guidance.phase"]
    else:
        header = ["t_s", "V_i_mps", "h_m", "theta_T_rad", "throttle", "phase"]
    data = np.column_stack(list(cols.values()))
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(c)) for c in row) for row in data) + "\n")


def test_make_table_accepts_both_formats(tmp_path):
    _synthetic_run(tmp_path / "py.csv", orchestrator=False)
    _synthetic_run(tmp_path / "results.csv", orchestrator=True)
    a = mt.make_table(tmp_path / "py.csv")
    b = mt.make_table(tmp_path / "results.csv")
    assert a.n == b.n == TABLE_SIZE
    for name in ("x", "theta", "throttle", "h", "hp", "vdot"):  # the same once the orchestrator's lag is undone
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.stats["command_lag"], b.stats["command_lag"]) == (0, 1)
    c = mt.make_table(tmp_path / "results.csv", command_lag=0)
    assert not np.array_equal(c.theta, b.theta)
    assert np.all(np.diff(a.x) > 0)
    # knots on both sides of the throttle jumps (q boundary) and the phase change
    assert np.isclose(a.throttle, 0.78, atol=1e-6).sum() >= 2 and np.isclose(a.throttle, 1.0).sum() >= 2
    out = tmp_path / "t.ssv"
    out.write_text(mt.ssv_text(b))
    assert mt.schema_problems(out) == []
    back = ssv_parameters(out)
    for k, value in b.parameters().items():
        assert back[k] == pytest.approx(value, rel=1e-14, abs=1e-12), k


def test_make_table_rejects_wrong_units(tmp_path):
    _synthetic_run(tmp_path / "results.csv", orchestrator=True)
    text = (tmp_path / "results.csv").read_text().replace("Vehicle.h [m]", "Vehicle.h [ft]", 1)
    (tmp_path / "results.csv").write_text(text)
    with pytest.raises(mt.TableError, match="expected"):
        mt.make_table(tmp_path / "results.csv")


def test_committed_table_is_schema_valid():
    assert mt.schema_problems(SSV) == []
    params = ssv_parameters(SSV)
    x, theta, throttle, *_ = table_arrays(params)
    assert np.all(np.diff(x) > 0) and np.all((throttle >= 0) & (throttle <= 1))
    assert np.all((theta >= -11.5 * DEG - 1e-12) & (theta <= 74.5 * DEG + 1e-12))


# ---------------------------------------------------------------------------------------------
# closed loop with the Python vehicle
# ---------------------------------------------------------------------------------------------
def fly(guidance_fmu: Path, vehicle_fmu: Path, params: dict[str, float | int], dt: float = 0.1,
        t_end: float = 400.0) -> dict[str, float]:
    g = Slave(guidance_fmu, "Guidance", logging_on=True)
    veh = Slave(vehicle_fmu, "Vehicle")
    try:
        veh.init()
        g.init({k: v for k, v in params.items() if k != "table_n"}, {"table_n": int(params["table_n"])})
        veh.s.exitInitializationMode()
        nav_v = [veh.vr[n] for n in NAV]
        nav_g = [g.vr[n] for n in NAV]
        cmd = [g.vr["theta_T"], g.vr["throttle"]]
        g.s.setReal(nav_g, veh.s.getReal(nav_v))
        g.s.exitInitializationMode()
        t, q_max, cutoff, phases = 0.0, 0.0, False, set()
        while t < t_end - 1e-9:
            nav = veh.s.getReal(nav_v)
            q_max = max(q_max, nav[6])
            g.s.setReal(nav_g, nav)  # guidance first (Gauss-Seidel): commands for the state at t
            g.s.doStep(t, dt)
            cutoff = g.s.getBoolean([g.vr["cutoff"]])[0]
            phases.add(g.s.getInteger([g.vr["phase"]])[0])
            if cutoff:
                break
            veh.s.setReal([veh.vr["theta_T"], veh.vr["throttle"]], g.s.getReal(cmd))
            veh.s.doStep(t, dt)
            t = round(t + dt, 10)
        nav = dict(zip(NAV, veh.s.getReal(nav_v)))
        h_des = g.real("h_des")[0]
        assert not any(status >= fmi2Error for status, _ in g.messages + veh.messages), g.messages + veh.messages
        return {"t": t, "cutoff": bool(cutoff), "h_ft": nav["h"] / FT, "gamma_deg": nav["gamma_i"] / DEG,
                "V_fps": nav["V_i"] / FT, "m_slug": nav["m"] / SLUG, "q_max_psf": q_max / PSF,
                "h_err_ft": (nav["h"] - h_des) / FT, "phases": phases, "log": [m for _, m in g.messages]}
    finally:
        g.close()
        veh.close()


def test_closed_loop_reaches_orbit(fmu, vehicle_fmu):
    params = ssv_parameters(SSV)
    r = fly(fmu, vehicle_fmu, params)
    print(f"\nGuidanceC + Vehicle: cutoff={r['cutoff']} t={r['t']:.1f} s h={r['h_ft']:.0f} ft "
          f"gamma_i={r['gamma_deg']:.3f} deg V_i={r['V_fps']:.0f} ft/s m={r['m_slug']:.0f} slug "
          f"q_max={r['q_max_psf']:.0f} psf h-h_des={r['h_err_ft']:.0f} ft")
    assert r["cutoff"] and r["t"] < 400.0
    assert r["V_fps"] >= 26_000.0
    assert abs(r["h_ft"] - 400_000.0) <= 5_000.0
    assert abs(r["gamma_deg"]) <= 1.0
    assert r["q_max_psf"] <= 650.0
    assert abs(r["h_err_ft"]) <= 2_000.0
    assert r["phases"] == {1, 3, 4}
    assert any(m.startswith("terminal phase at t = ") for m in r["log"]), r["log"]
    assert any(m.startswith("cutoff at t = ") for m in r["log"]), r["log"]


def test_c_host_without_python(fmu, vehicle_fmu, tmp_path):
    """GuidanceC + Vehicle in the project's plain C host (tests/support/hosts/host.c, clean environment,
    Jacobi coupling: one more step of delay than the Gauss-Seidel loop above)."""
    import subprocess
    import sys

    import fmpy

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    host = tmp_path / "host"
    subprocess.run([cc, "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-o", str(host),
                    str(REPO / "tests" / "support" / "hosts" / "host.c"), "-ldl"], check=True)
    dirs = {}
    for name, path in (("G", fmu), ("V", vehicle_fmu)):
        dirs[name] = tmp_path / name
        with zipfile.ZipFile(path) as zf:
            zf.extractall(dirs[name])
    gvr = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    vvr = {v.name: v.valueReference for v in read_model_description(str(vehicle_fmu)).modelVariables}
    conn = [f"V.{vvr[n]} G.{gvr[n]}" for n in NAV] + [f"G.{gvr[n]} V.{vvr[n]}" for n in ("theta_T", "throttle")]
    (tmp_path / "conn.txt").write_text("\n".join(conn) + "\n")
    proc = subprocess.run([str(host), "--fmu", "V", str(dirs["V"]), "-", "-", "--fmu", "G", str(dirs["G"]), "-", "-",
                           "--connections", str(tmp_path / "conn.txt"), "--get", f"V.{vvr['h']}",
                           "--get", f"V.{vvr['gamma_i']}", "--get", f"G.b{gvr['cutoff']}", "--steps", "2900"],  # 290 s: cutoff near 273 s
                          env={"PATH": str(Path(sys.executable).parent)},  # Vehicle.fmu: python3 on PATH
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr
    rows = []
    for line in proc.stdout.splitlines():
        try:
            rows.append([float(c) for c in line.split()])
        except ValueError:
            continue
    first = next(r for r in rows if len(r) == 4 and r[3] == 1.0)
    t, h, gamma = first[:3]
    print(f"\nC host (Jacobi): cutoff at t={t:.1f} s h={h / FT:.0f} ft gamma_i={gamma / DEG:.3f} deg")
    assert t < 400.0 and abs(h / FT - 400_000.0) <= 5_000.0 and abs(gamma / DEG) <= 1.0
