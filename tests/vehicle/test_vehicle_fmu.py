"""Vehicle.fmu as a black box: modelDescription, physics through fmpy's FMU2Slave (rocket equation,
conservation in vacuum coast), rejected inputs, ground impact, and the plain C host (clean env).

The mission starts at rest on the pad; the parameters ``initial_altitude``, ``initial_speed`` and
``initial_flight_path_angle`` start the FMU in flight. Kepler orbits over a full period are tested on
the plain model that the FMU wraps
(tests/vehicle/test_vehicle_physics.py::test_kepler_orbit_one_period_with_fmu_step_size); here the FMU
is shown to step bit-identically to that model.
"""
from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from boostsim.build import validate
from support.chost import extract, run_host, table

ROOT = Path(__file__).resolve().parents[2]
ADAPTER = ROOT / "fmus" / "vehicle" / "vehicle_fmu.py"
DT = 0.1


@pytest.fixture(scope="session")
def vehicle_fmu(build_dir: Path) -> Path:
    return build_dir / "Vehicle.fmu"


@pytest.fixture(scope="session")
def md(vehicle_fmu):
    from fmpy import read_model_description

    return read_model_description(str(vehicle_fmu))


@pytest.fixture(scope="session")
def unzipped(vehicle_fmu, tmp_path_factory) -> Path:
    return extract(vehicle_fmu, tmp_path_factory.mktemp("vehicle_unzipped"))


class Slave:
    """FMU2Slave of Vehicle.fmu with a logger that records (status, message)."""

    def __init__(self, md, unzipped: Path, name: str = "vehicle"):
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

        self.messages: list[tuple[int, str]] = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.real_outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.flags = [v.name for v in md.modelVariables if v.type == "Boolean"]

        def logger(env, instance, status, category, message):
            self.messages.append((status, message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb  # keep the ctypes callbacks alive
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Vehicle",
                             instanceName=name)
        self.fmu.instantiate(callbacks=cb)
        self.fmu.setupExperiment(startTime=0.0)
        self.t = 0.0

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.vr[k] for k in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def flag(self, name: str) -> bool:
        return bool(self.fmu.getBoolean([self.vr[name]])[0])

    def init(self, **params: float) -> None:
        if params:
            self.set(**params)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=DT)
            self.t += DT

    def outputs(self) -> dict[str, float]:
        return dict(zip(self.real_outputs, self.get(*self.real_outputs)))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def slave(md, unzipped):
    made: list[Slave] = []

    def make(name: str = "vehicle") -> Slave:
        made.append(Slave(md, unzipped, name))
        return made[-1]

    yield make
    for s in made:
        try:
            s.close()
        except Exception:  # noqa: BLE001 - an instance after fmi2Error may refuse fmi2Terminate
            s.fmu.freeInstance()


def assert_all_finite(s: Slave) -> None:
    out = s.outputs()
    bad = {k: v for k, v in out.items() if not math.isfinite(v)}
    assert not bad, bad


# -- modelDescription ---------------------------------------------------------------------------
def test_model_description(vehicle_fmu, md):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(vehicle_fmu)) == []
    assert validate(vehicle_fmu) == []
    assert md.fmiVersion == "2.0" and md.coSimulation.modelIdentifier == "Vehicle"
    de = md.defaultExperiment
    assert de is not None and (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 400.0, 0.1)
    by_name = {v.name: v for v in md.modelVariables}
    assert all(v.description for v in md.modelVariables), [v.name for v in md.modelVariables if not v.description]
    assert [v.name for v in md.modelVariables if v.type == "Real" and not v.unit] == []
    expected_display = {"h": "ft", "perigee": "ft", "apogee": "ft", "V_i": "ft/s", "V_e": "ft/s", "h_dot": "ft/s",
                        "T": "lbf", "L": "lbf", "D": "lbf", "F_xb": "lbf", "thrust": "lbf", "q": "psf",
                        "theta_T": "deg", "alpha": "deg", "gamma_i": "deg", "gamma_e": "deg", "m": "slug",
                        "m0": "slug", "wing_area": "ft2"}
    assert {n: by_name[n].displayUnit for n in expected_display} == expected_display
    units = {u.name: u for u in md.unitDefinitions}
    # FMI 2.0: display value = factor * value + offset (fmi2Unit.xsd), so deg is 57.29... for rad
    factors = {d.name: d.factor for u in units.values() for d in u.displayUnits}
    assert factors["ft"] == pytest.approx(1 / 0.3048, rel=1e-15) and factors["deg"] == pytest.approx(180 / math.pi)
    assert factors["lbf"] == pytest.approx(1 / 4.4482216152605) and factors["psf"] == pytest.approx(1 / 47.880258980)
    assert {"theta_T", "throttle"} == {v.name for v in md.modelVariables if v.causality == "input"}
    assert {"impact", "burnout", "lifted_off"} <= {v.name for v in md.modelVariables if v.type == "Boolean"}
    assert (by_name["throttle"].min, by_name["throttle"].max) == ("0", "1") or \
        (float(by_name["throttle"].min), float(by_name["throttle"].max)) == (0.0, 1.0)
    assert by_name["alpha"].variability == "tunable"
    root = ElementTree.fromstring(zipfile.ZipFile(vehicle_fmu).read("modelDescription.xml"))
    assert root.find("DefaultExperiment") is not None
    outputs = root.find("ModelStructure/Outputs")
    assert len(outputs) == sum(1 for v in md.modelVariables if v.causality == "output")


# -- the FMU is the plain model ------------------------------------------------------------------
def test_fmu_steps_like_plain_model(slave):
    from fmus.vehicle.dynamics import Vehicle

    s = slave()
    s.init()
    s.set(theta_T=1.3, throttle=1.0)
    ref = Vehicle()
    for k in range(150):
        s.step()
        ref.step(DT, 1.3, 1.0)
    o = ref.observe()
    h, v, m, q, mach = s.get("h", "V_i", "m", "q", "Mach")
    assert (h, v, m, q, mach) == (o.altitude, o.v_inertial, o.mass, o.dynamic_pressure, o.mach)
    assert s.flag("lifted_off") and not s.flag("impact") and not s.flag("burnout")


def test_outputs_in_initialization_mode_follow_the_parameters(slave):
    """A host reads the launch state in initialization mode (the orchestrator passes it to the guidance,
    which plans its t = 0 profile from m): it is that of the parameters set so far, not of the defaults."""
    s = slave()
    s.fmu.enterInitializationMode()
    m_default = s.get("m")[0]
    s.set(m0=20_000.0 * 14.59390293720636, latitude0=0.5)
    m, lat = s.get("m", "latitude")
    assert m == 20_000.0 * 14.59390293720636 != m_default and lat == 0.5
    s.fmu.exitInitializationMode()
    assert s.get("m", "latitude") == [m, lat]


# -- physics through the FMU ----------------------------------------------------------------------
def test_vertical_burn_rocket_equation_through_fmu(slave):
    """omega = 0, rho0 = 0 (no air), theta_T = 90 deg: V = Isp g0 ln(m0/m) - integral g(r) dt.

    The gravity integral is the trapezoid rule over the FMU's h output at 0.1 s; its error is
    ~ t dt^2/12 * d2g/dt2 ~ 1e-5 m/s here (d2g/dt2 ~ 2 g a / R), far below the 1e-3 m/s tolerance.
    """
    s = slave()
    s.init(omega=0.0, rho0=0.0)
    thrust, m0, isp, g0, mu, re = s.get("thrust", "m0", "isp", "g0", "mu", "r_earth")
    s.set(theta_T=0.5 * math.pi, throttle=1.0)
    g_int = h_int = 0.0
    g_prev, v_prev = mu / re**2, 0.0
    n = 600
    for _ in range(n):
        s.step()
        h, v = s.get("h", "V_i")
        g = mu / (re + h) ** 2
        g_int += 0.5 * DT * (g_prev + g)
        h_int += 0.5 * DT * (v_prev + v)
        g_prev, v_prev = g, v
    m, gamma_i, t_out, q = s.get("m", "gamma_i", "T", "q")
    assert m == pytest.approx(m0 - thrust / (isp * g0) * n * DT, rel=1e-12)
    ideal = isp * g0 * math.log(m0 / m)
    assert v == pytest.approx(ideal - g_int, abs=1e-3)
    assert h == pytest.approx(h_int, abs=0.1)
    assert gamma_i == pytest.approx(0.5 * math.pi, abs=1e-6) and q == 0.0 and t_out == thrust
    # for the record, after 60 s, by hand (T = 4,448,221.6 N, c = Isp g0 = 405 x 9.80665 = 3,971.69 m/s,
    # m0 = 22,000 slug = 321,065.9 kg):
    #   k = T / c = 1,119.98 kg/s, m = m0 - 60 k = 253,867.0 kg, ln(m0 / m) = ln(1.264701) = 0.234836;
    #   ideal = c ln(m0 / m) = 3,971.69 x 0.234836 = 932.70 m/s;
    #   gravity loss 60 s x 9.79829 m/s^2 (mu / R^2) = 587.90 m/s, less the decrease of g with height
    #   (2 g h / R at a mean h ~ 2.3 km: 0.007 m/s^2, 0.4 m/s): V = 932.70 - 587.5 = 345.2 m/s;
    #   h = c (t - (m / k) ln(m0 / m)) - g t^2 / 2 = 3,971.69 x (60 - 226.671 x 0.234836) - 17,636.9 = 9,249.8 m
    #   (+ a few m from the same decrease of g)
    assert ideal == pytest.approx(932.70, abs=0.01)
    assert v == pytest.approx(345.2, abs=0.2)
    assert h == pytest.approx(9_255.0, abs=15.0)
    assert_all_finite(s)


def test_vacuum_coast_conserves_energy_and_angular_momentum(slave):
    """No air: after the engine is cut, the FMU's energy and angular_momentum outputs are constant."""
    s = slave()
    # the 20,000 slug vehicle (T/W 1.55; the default since the calibration is 22,000 slug, T/W 1.41): the burn
    # below then ends where the comment says
    s.init(rho0=0.0, m0=20_000.0 * 14.59390293720636)
    s.set(theta_T=1.0, throttle=1.0)
    s.step(1500)  # 150 s: 2.7 km/s at 76 km, apogee 198 km
    s.set(throttle=0.0)
    s.step()
    e0, h0 = s.get("energy", "angular_momentum")
    worst_e = worst_h = 0.0
    for _ in range(1500):
        s.step()
        if s.flag("impact"):
            break
        e, h = s.get("energy", "angular_momentum")
        worst_e, worst_h = max(worst_e, abs(e / e0 - 1)), max(worst_h, abs(h / h0 - 1))
    assert not s.flag("impact") and s.get("h")[0] > 190e3  # still coasting after 150 s, near apogee
    assert worst_e < 1e-10 and worst_h < 1e-10, (worst_e, worst_h)
    assert s.get("T", "L", "D") == [0.0, 0.0, 0.0]


def test_kepler_orbit_one_period_through_fmu(slave):
    """Issue evidence: thrust off above the atmosphere (no air), started in orbit through the
    initial_* parameters, one full period at a 0.1 s communication step: relative drift of the
    specific energy and angular momentum below 1e-8; the orbit closes."""
    s = slave()
    mu, r = 3.986004418e14, 6378137.0 + 400_000 * 0.3048
    v = math.sqrt(mu / r) * 1.02  # slightly elliptic: perigee at the start
    s.init(initial_altitude=400_000 * 0.3048, initial_speed=v, initial_flight_path_angle=0.0, rho0=0.0,
           omega=0.0)
    s.set(throttle=0.0, theta_T=0.0)
    e0, h0 = s.get("energy", "angular_momentum")
    period = 2 * math.pi * math.sqrt((-mu / (2 * e0)) ** 3 / mu)
    s.step(int(round(period / DT)))
    e, h = s.get("energy", "angular_momentum")
    assert abs(e / e0 - 1) < 1e-8 and abs(h / h0 - 1) < 1e-8, (e / e0 - 1, h / h0 - 1)
    assert abs(s.get("h")[0] - 400_000 * 0.3048) < 50.0  # back at perigee (within the 0.1 s rounding)
    assert not s.flag("impact")


def test_start_in_flight_needs_a_speed(slave):
    s = slave()
    s.set(initial_altitude=1000.0)
    with pytest.raises(Exception):
        s.init()
    assert any("initial_speed" in m for _, m in s.messages)


def test_alpha_set_after_initialization_takes_effect(slave):
    """alpha is tunable: set at t = 0 after fmi2ExitInitializationMode it must act like a start value
    (it was silently ignored until the first step, fixed in vehicle_fmu._set_alpha)."""
    alpha = math.radians(10.0)
    before, after = slave("before"), slave("after")
    before.set(alpha=alpha)
    before.init()
    after.init()
    after.set(alpha=alpha)
    for s in (before, after):
        s.set(theta_T=1.3)
        s.step(300)
    assert after.get("L", "h", "V_i") == before.get("L", "h", "V_i")
    lift, q = before.get("L", "q")
    assert lift == pytest.approx(q * before.get("wing_area")[0] * 0.035 * 10.0, rel=1e-12)  # Mach < 1 at 30 s


# -- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize("name, value, text", [
    ("m0", -1.0, "m0 = -1.0 is outside [0, inf] kg"), ("isp", -300.0, "isp = -300.0 is outside [0, inf] s"),
    ("wing_area", -5.0, "wing_area = -5.0 is outside [0, inf] m2"), ("thrust", -1.0, "thrust = -1.0 is outside"),
    ("beta", 1e-4, "beta = 0.0001 is outside [-inf, 0] 1/m"), ("alpha", 15.0, "alpha = 15.0 is outside [-1.57"),
    ("burnout_mass_ratio", -0.5, "burnout_mass_ratio = -0.5 is outside [0, 1]"),
    ("latitude0", 2.0, "latitude0 = 2.0 is outside [-1.5707963267948966, 1.5707963267948966] rad"),
])
def test_parameter_outside_declared_range_is_rejected_by_set(slave, name, value, text):
    from fmpy.fmi1 import FMICallException

    s = slave()
    with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
        s.set(**{name: value})
    assert any(status == 3 and text in msg for status, msg in s.messages), s.messages
    assert s.get(name)[0] != value  # not stored


@pytest.mark.parametrize("name, value", [("m0", 0.0), ("isp", 0.0), ("wing_area", 0.0),
                                         ("burnout_mass_ratio", 1.0), ("burnout_mass_ratio", 0.0)])
def test_bad_parameter_fails_initialization(slave, name, value):
    from fmpy.fmi1 import FMICallException

    s = slave()
    s.set(**{name: value})  # finite: accepted by fmi2SetReal, checked with the whole parameter set
    s.fmu.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed with status 3"):
        s.fmu.exitInitializationMode()
    errors = [text for status, text in s.messages if status == 3]
    assert any(f"{name} = {value!r}" in text for text in errors), s.messages
    assert_all_finite(s)


@pytest.mark.parametrize("name, value", [("m0", math.nan), ("isp", math.inf), ("rho0", -math.inf)])
def test_non_finite_parameter_is_rejected_by_set(slave, name, value):
    from fmpy.fmi1 import FMICallException

    s = slave()
    with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
        s.set(**{name: value})
    assert any(status == 3 and f"{name} = {value!r} is not a finite number" in text for status, text in s.messages)
    assert math.isfinite(s.get(name)[0])
    s.init()  # the rejected value was not stored: initialisation succeeds with the default
    s.step(5)
    assert_all_finite(s)


@pytest.mark.parametrize("name, value, text", [
    ("throttle", 1.5, "throttle = 1.5 is outside [0, 1]"),
    ("throttle", -0.1, "throttle = -0.1 is outside [0, 1]"),
    ("throttle", math.nan, "throttle = nan is not a finite number"),
    ("theta_T", math.nan, "theta_T = nan is not a finite number"),
    ("theta_T", math.inf, "theta_T = inf is not a finite number"),
    ("theta_T", -math.inf, "theta_T = -inf is not a finite number"),
])
def test_bad_input_is_fmi2error_and_state_unchanged(slave, name, value, text):
    from fmpy.fmi1 import FMICallException

    bad, good = slave("bad"), slave("good")
    for s in (bad, good):
        s.init()
        s.set(theta_T=1.3, throttle=1.0)
        s.step(50)
    with pytest.raises(FMICallException, match="fmi2SetReal failed with status 3"):
        bad.set(**{name: value})
    assert any(status == 3 and text in msg for status, msg in bad.messages), bad.messages
    assert bad.get("theta_T", "throttle") == [1.3, 1.0]  # the rejected value was not stored
    assert_all_finite(bad)
    # the instance keeps working and is unaffected by the rejected call
    for s in (bad, good):
        s.step(20)
    assert bad.outputs() == good.outputs()
    assert_all_finite(bad)


# -- ground impact ------------------------------------------------------------------------------
@pytest.mark.parametrize("after_cut", [{"throttle": 0.0}, {"theta_T": -0.5 * math.pi, "throttle": 1.0}])
def test_ground_impact_is_flagged_and_outputs_stay_finite(slave, after_cut):
    s = slave()
    s.init()
    s.set(theta_T=1.3, throttle=1.0)
    s.step(100)  # 10 s of powered flight: h = 187 m (test_c_host_bit_identical_to_fmpy)
    assert s.flag("lifted_off") and s.get("h")[0] > 100.0
    s.set(**after_cut)
    for _ in range(2000):
        s.step()
        assert_all_finite(s)
        if s.flag("impact"):
            break
    assert s.flag("impact")
    h_impact, v_impact = s.get("h", "V_e")
    assert -0.1 * v_impact - 1.0 < h_impact <= 0.0  # within one step below the surface
    s.step(30)  # stepping on after impact: no error, state frozen, outputs finite
    assert s.get("h") == [h_impact] and s.flag("impact")
    assert not [m for m in s.messages if m[0] >= 3]
    assert_all_finite(s)


# -- C host ---------------------------------------------------------------------------------------
def test_c_host_bit_identical_to_fmpy(unzipped, md, host, slave):  # noqa: F811 (host fixture)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    proc = run_host(host, "--fmu", "V", str(unzipped), "-", "-",
                    "--set", f"V.{vr['throttle']}=1", "--set", f"V.{vr['theta_T']}=1.3",
                    "--get", f"V.{vr['h']}", "--get", f"V.{vr['V_i']}", "--get", f"V.b{vr['lifted_off']}",
                    "--step", "0.1", "--steps", "100")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = table(proc.stdout)
    assert len(rows) == 101 and rows[-1][0] == pytest.approx(10.0)
    s = slave()
    s.set(throttle=1.0, theta_T=1.3)
    s.init()
    ref = [s.get("h", "V_i")]
    for _ in range(100):
        s.step()
        ref.append(s.get("h", "V_i"))
    assert [r[1:3] for r in rows] == ref  # %.17g round-trips: bit-identical
    # h after 10 s at theta_T = 1.3 rad, by hand: T/W = 1e6 lbf / (22,000 slug x 32.174 ft/s^2) = 1.4128 at
    # lift-off, 1e6 / ((22,000 - 767.4) slug x 32.174) = 1.4638 after 10 s (11,200 kg burnt); vertical
    # acceleration a = (T/W sin 1.3 - 1) g0 = (1.4128 x 0.96356 - 1) x 9.80665 = 3.5430 m/s^2, rising by
    # 0.0483 m/s^3 to 4.0255: h = a t^2 / 2 + a' t^3 / 6 = 177.2 + 8.0 m, + 1.7 m of centrifugal relief from the
    # pad's eastward 465 m/s (v^2 / R = 0.0339 m/s^2): 186.9 m (drag at under 40 m/s is negligible)
    assert rows[-1][3] == 1.0 and rows[-1][1] == pytest.approx(186.9, abs=1.0)
