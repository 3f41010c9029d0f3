"""Vehicle.fmu: FMI 2.0 co-simulation adapter over :mod:`fmus.vehicle.dynamics`.

Inputs theta_T and throttle are held over each communication step (zero-order hold); the
model integrates with RK4 sub-steps of at most ``max_substep``. Bad values (non-physical
parameters, throttle outside [0, 1], NaN/inf) fail the call with fmi2Error and a log message
naming the variable; outputs are never NaN. Ground impact is the Boolean output ``impact``.
"""
from __future__ import annotations

import math
from dataclasses import fields

from pythonfmu import DefaultExperiment

from fmus.common.adapter import FmuAdapter, FmuInputError
from fmus.vehicle.dynamics import OBSERVATION_VALUES, PARAMETER_RANGES, Vehicle as VehicleModel, VehicleParams

# parameter name -> (unit, display unit, description)
PARAMETERS = {
    "thrust": ("N", "lbf", "Full (unthrottled) thrust T; the paper: 1,000,000 lb"),
    "m0": ("kg", "slug", "Initial mass m0 at t = 0"),
    "isp": ("s", None, "Specific impulse Isp; mass flow = T throttle / (Isp g0)"),
    "burnout_mass_ratio": ("1", None, "Engine stops when mass <= burnout_mass_ratio * m0"),
    "wing_area": ("m2", "ft2", "Wing reference area S_W for lift"),
    "body_diameter": ("m", "ft", "Body diameter (hypersonic nose and aft-body lift)"),
    "body_length": ("m", "ft", "Length of the cylindrical aft body"),
    "nose_semivertex": ("rad", "deg", "Semivertex angle delta of the conical nose"),
    "newtonian_cp_max": ("1", None, "Stagnation pressure coefficient of the Newtonian lift build-up (M > 5)"),
    "drag_c1": ("m2", "ft2", "Drag constant C1 of Appendix C (542.61 ft^2)"),
    "drag_c2": ("kg", "slug", "Drag constant C2 of Appendix C (57,772 slug)"),
    "rho0": ("kg/m3", "slug/ft3", "Sea-level density of the exponential atmosphere"),
    "beta": ("1/m", "1/ft", "Density exponent beta (paper: -0.0000347 per ft)"),
    "omega": ("rad/s", None, "Earth rotation rate Omega (paper: 0.7272e-4 rad/s)"),
    "r_earth": ("m", "ft", "Radius of the spherical Earth"),
    "mu": ("m3/s2", None, "Gravitational parameter of the inverse-square field"),
    "g0": ("m/s2", None, "Standard gravity in the mass-flow relation"),
    "latitude0": ("rad", "deg", "Geocentric latitude of the launch site"),
    "longitude0": ("rad", "deg", "Longitude of the launch site"),
    "max_substep": ("s", None, "Largest RK4 sub-step inside one communication step"),
    "initial_altitude": ("m", "ft", "Start altitude; 0 = at rest on the pad (the mission), > 0 = in flight"),
    "initial_speed": ("m/s", "ft/s", "Start inertial speed, heading east (only with initial_altitude > 0)"),
    "initial_flight_path_angle": ("rad", "deg", "Start inertial flight-path angle (only with initial_altitude > 0)"),
    "tvc_rate_limit": ("rad/s", "deg/s", "Thrust-vector actuator: largest rate of the achieved theta_T"),
    "tvc_time_constant": ("s", None, "Thrust-vector actuator: first-order lag time constant (0 = rate limit only)"),
    # truth-model dispersions (docs/montecarlo.md); the defaults are the nominal model
    "lift_scale": ("1", None, "Multiplier of the lift coefficient C_L (truth only)"),
    "drag_scale": ("1", None, "Multiplier of the drag area, i.e. of C_D (truth only)"),
    "density_scale": ("1", None, "True / model density ratio at every altitude"),
    "density_wave1": ("1", None, "Amplitude of the density perturbation sin^2(pi h/top)"),
    "density_wave2": ("1", None, "Amplitude of the density perturbation sin(pi h/top) sin(2 pi h/top)"),
    "density_wave_top": ("m", "ft", "Altitude above which the density perturbation shapes vanish"),
    "wind_speed": ("m/s", "ft/s", "Peak horizontal wind, positive towards east (a tail wind)"),
    "wind_altitude": ("m", "ft", "Altitude of the wind peak"),
    "wind_width": ("m", "ft", "Half-width of the Gaussian wind jet"),
}

# output name -> (Observation attribute, unit, display unit, description)
OUTPUTS = {
    "h": ("altitude", "m", "ft", "Altitude above the spherical Earth"),
    "latitude": ("latitude", "rad", "deg", "Geocentric latitude of the sub-vehicle point"),
    "longitude": ("longitude", "rad", "deg", "Longitude of the sub-vehicle point (Earth-fixed)"),
    "V_i": ("v_inertial", "m/s", "ft/s", "Inertial speed V_i"),
    "V_e": ("v_earth", "m/s", "ft/s", "Earth-relative speed V_e"),
    "gamma_i": ("gamma_inertial", "rad", "deg", "Inertial flight-path angle above the local horizontal"),
    "gamma_e": ("gamma_earth", "rad", "deg", "Earth-relative flight-path angle"),
    "heading": ("heading", "rad", "deg", "Heading of the Earth-relative velocity from north (navigational frame)"),
    "h_dot": ("h_dot", "m/s", "ft/s", "Rate of climb dh/dt"),
    "V_i_dot": ("v_inertial_dot", "m/s2", "ft/s2", "Acceleration along the inertial flight path dV_i/dt"),
    "q": ("dynamic_pressure", "Pa", "psf", "Dynamic pressure q = rho V_e^2 / 2"),
    "Mach": ("mach", "1", None, "Mach number V_e / a (US-76 speed of sound)"),
    "m": ("mass", "kg", "slug", "Vehicle mass"),
    "T": ("thrust", "N", "lbf", "Thrust delivered (throttled; 0 after burnout)"),
    "L": ("lift", "N", "lbf", "Aerodynamic lift (Appendix C)"),
    "D": ("drag", "N", "lbf", "Aerodynamic drag (Appendix C)"),
    "F_xb": ("force_body_x", "N", "lbf", "Total force along x_b, Eq. (3)"),
    "F_zb": ("force_body_z", "N", "lbf", "Total force along z_b, Eq. (5)"),
    "a_sensed_x": ("sensed_accel_x", "m/s2", "g", "Sensed (non-gravitational) acceleration along x_b"),
    "a_sensed_z": ("sensed_accel_z", "m/s2", "g", "Sensed acceleration along z_b"),
    "a_sensed": ("sensed_accel", "m/s2", "g", "Magnitude of the sensed acceleration"),
    "apogee": ("apogee_altitude", "m", "ft", "Apogee altitude of the osculating orbit (1e12 m when unbound)"),
    "perigee": ("perigee_altitude", "m", "ft", "Perigee altitude of the osculating orbit"),
    "eccentricity": ("eccentricity", "1", None, "Eccentricity of the osculating orbit"),
    "energy": ("specific_energy", "m2/s2", None, "Specific orbital energy V^2/2 - mu/r"),
    "angular_momentum": ("angular_momentum", "m2/s", None, "Specific angular momentum |r x v|"),
    "x_i": (("position", 0), "m", None, "Inertial position x_i"),
    "y_i": (("position", 1), "m", None, "Inertial position y_i"),
    "z_i": (("position", 2), "m", None, "Inertial position z_i"),
    "vx_i": (("velocity", 0), "m/s", None, "Inertial velocity along x_i"),
    "vy_i": (("velocity", 1), "m/s", None, "Inertial velocity along y_i"),
    "vz_i": (("velocity", 2), "m/s", None, "Inertial velocity along z_i"),
}

UNBOUND_APOGEE = 1e12  # m, stands for "no apogee" so that outputs stay finite
_APOGEE = OBSERVATION_VALUES.index("apogee_altitude")
#: the outputs of the actuator, after the Observation's values in ``real_slots``
_ACTUATOR_OUTPUTS = ("theta_T_achieved", "theta_T_rate")


def _slot(attr) -> int:
    """The slot of an Observation attribute (or ``(vector, component)``) in ``Vehicle.real_slots``."""
    if isinstance(attr, tuple):
        vec, i = attr
        return OBSERVATION_VALUES.index({"position": "x_i", "velocity": "vx_i"}[vec]) + i
    return OBSERVATION_VALUES.index(attr)


class Vehicle(FmuAdapter):
    """Boost vehicle truth model: 3-DOF ascent over a rotating spherical Earth."""

    author = "boostsim"
    description = "Aero-assisted boost vehicle: 3-DOF inertial dynamics, Eqs. (1)-(6) and Appendices A, C"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=400.0, step_size=0.1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = VehicleParams()
        for name, (unit, disp, desc) in PARAMETERS.items():
            setattr(self, name, getattr(defaults, name))
            lo, hi = PARAMETER_RANGES.get(name, (None, None))
            self.declare(name, "parameter", desc, unit=unit, display_unit=disp, minimum=lo, maximum=hi,
                         setter=self._param_setter(name))
        self.alpha = defaults.alpha
        lo, hi = PARAMETER_RANGES["alpha"]
        self.declare("alpha", "parameter", "Angle of attack, held constant (paper baseline 2 deg)",
                     variability="tunable", unit="rad", display_unit="deg", minimum=lo, maximum=hi,
                     setter=self._set_alpha)
        self.tvc_ideal = defaults.tvc_ideal
        self.declare("tvc_ideal", "parameter", "True: theta_T is achieved instantly (no thrust-vector actuator)",
                     type_="Boolean")
        self.theta_T = 0.0
        self.throttle = 1.0
        self.declare("theta_T", "input", "Thrust gimbal angle above the local horizontal (Eq. 3)",
                     unit="rad", display_unit="deg", minimum=-math.pi / 2, maximum=math.pi / 2,
                     setter=self._set_theta)
        self.declare("throttle", "input", "Throttle command, fraction of full thrust", unit="1",
                     minimum=0.0, maximum=1.0, setter=self._set_throttle)
        self.model = VehicleModel(defaults)
        self._initialized = False  # set by exit_initialization_mode: alpha then goes to the model
        self._observe()
        # every Real output is a slot: the Observation's values, then the actuator's (_observe, _observe_actuator)
        for name, (attr, unit, disp, desc) in OUTPUTS.items():
            self.declare(name, "output", desc, unit=unit, display_unit=disp, initial="calculated", slot=_slot(attr))
        for i, (name, desc) in enumerate(zip(_ACTUATOR_OUTPUTS, (
                "Thrust angle above the local horizontal reached by the actuator (the command if tvc_ideal)",
                "Rate of the achieved thrust angle (0 if tvc_ideal)"))):
            self.declare(name, "output", desc, unit="rad" if i == 0 else "rad/s", display_unit="deg" if i == 0 else "deg/s",
                         initial="calculated", slot=len(OBSERVATION_VALUES) + i)
        self.impact = False
        self.burnout = False
        self.lifted_off = False
        for name, desc in (("impact", "True once the vehicle has hit the ground (terminal event)"),
                           ("burnout", "True once the propellant is exhausted"),
                           ("lifted_off", "True once the vehicle has left the pad")):
            self.declare(name, "output", desc, type_="Boolean", initial="calculated",
                         getter=self._flag_getter(name))

    # -- setters with checks -------------------------------------------------------------
    def _param_setter(self, name):
        def setter(value):
            setattr(self, name, self.check_finite(name, value))
            self._follow_parameters()
        return setter

    def _follow_parameters(self) -> None:
        """Before exit_initialization_mode the outputs are the launch state of the parameters set so far:
        a host reads them in initialization mode (the guidance plans its t = 0 profile from m = m0)."""
        if getattr(self, "_initialized", True):
            return
        values = {f.name: getattr(self, f.name) for f in fields(VehicleParams) if hasattr(self, f.name)}
        try:
            params = VehicleParams(**values)
            params.validate()
        except ValueError:
            return  # reported, naming the parameter, by exit_initialization_mode
        self.model.set_params(params)
        self._observe()

    def _set_alpha(self, value):
        self.alpha = self.check_finite("alpha", value)
        if self._initialized:  # (before: exit_initialization_mode passes it with the parameters)
            self.model.set_alpha(self.alpha)
        else:
            self._follow_parameters()

    def _set_theta(self, value):
        self.theta_T = self.check_finite("theta_T", value)
        if self.model.t == 0.0:  # before the first step the actuator's output is the command
            self._observe_actuator()

    def _set_throttle(self, value):
        self.throttle = self.check_finite("throttle", value)  # [0, 1]: declared range, checked on set

    # -- outputs ---------------------------------------------------------------------------
    def _observe(self) -> None:
        """The outputs of the model's current state (``real_slots``)."""
        values = self.model.observe_values()
        if not math.isfinite(values[_APOGEE]):
            values = (*values[:_APOGEE], UNBOUND_APOGEE, *values[_APOGEE + 1:])
        self._observation = values
        self._observe_actuator()

    def _observe_actuator(self) -> None:
        model = self.model  # before the first step the actuator sits at the command
        self.real_slots = (*self._observation, self.theta_T if model.t == 0.0 else model.theta_achieved,
                           model.theta_rate)

    def _flag_getter(self, name):
        return lambda: getattr(self.model, {"impact": "impacted", "burnout": "burned_out",
                                            "lifted_off": "lifted_off"}[name])

    # -- FMI calls ---------------------------------------------------------------------------
    def exit_initialization_mode(self):
        values = {f.name: getattr(self, f.name) for f in fields(VehicleParams) if hasattr(self, f.name)}
        try:
            params = VehicleParams(**values)
            params.validate()
        except ValueError as exc:
            self.log_error(f"Vehicle parameter rejected: {exc}")
            raise FmuInputError(str(exc)) from exc  # already logged: once, naming the parameter
        self.model.set_params(params)
        self._observe()
        self._initialized = True

    def do_step(self, current_time, step_size):
        self.model.step(step_size, self.theta_T, self.throttle)
        self._observe()
        return True
