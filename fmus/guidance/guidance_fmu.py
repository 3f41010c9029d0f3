"""Guidance.fmu: FMI 2.0 co-simulation adapter over :mod:`fmus.guidance.computer`.

Implements the interface contract of docs/guidance-icd.md: navigation inputs sampled at the
start of each communication step t, commands computed from them available as outputs after
doStep(t, h) (zero latency under Gauss-Seidel with the guidance stepped first). Commands for
t = 0 are computed when initialisation mode is left (from the inputs set in initialisation mode; a
host that sets none steps the guidance on m = 0, which holds the initial command until a valid state
arrives, docs/guidance-icd.md "Start"). The computer never throws: numerical
trouble is counted in ``events``/``last_event`` and the last good command is held.
"""
from __future__ import annotations

import importlib.util
import math
import operator
from dataclasses import fields

from pythonfmu import DefaultExperiment

from fmus.common.adapter import FmuAdapter, FmuInputError
from fmus.guidance.computer import Commands, Event, GuidanceComputer, GuidanceSettings, Navigation, Phase
from fmus.guidance.flight_model import OnboardModel
from fmus.vehicle.dynamics import PARAMETER_RANGES, VehicleParams

#: navigation inputs: name -> (Navigation field, unit, display unit, description); all required
INPUTS = {
    "h": ("h", "m", "ft", "Altitude above the spherical Earth"),
    "V_i": ("v_i", "m/s", "ft/s", "Inertial speed"),
    "gamma_i": ("gamma_i", "rad", "deg", "Inertial flight-path angle"),
    "V_e": ("v_e", "m/s", "ft/s", "Earth-relative speed"),
    "gamma_e": ("gamma_e", "rad", "deg", "Earth-relative flight-path angle"),
    "m": ("mass", "kg", "slug", "Vehicle mass"),
    "q": ("q", "Pa", "psf", "Dynamic pressure"),
    "h_dot": ("h_dot", "m/s", "ft/s", "Rate of climb dh/dt"),
    "V_i_dot": ("v_dot", "m/s2", "ft/s2", "Acceleration along the inertial flight path dV_i/dt"),
}

#: on-board model parameters shared with the vehicle (same names as Vehicle.fmu)
MODEL_PARAMETERS = {
    "thrust": ("N", "lbf", "Full thrust assumed by the on-board model"),
    "m0": ("kg", "slug", "Initial mass m0 (the J = m_p/m0 reference)"),
    "isp": ("s", None, "Specific impulse assumed by the on-board model"),
    "g0": ("m/s2", None, "Standard gravity of the mass-flow relation"),
    "alpha": ("rad", "deg", "Angle of attack assumed by the on-board model"),
    "wing_area": ("m2", "ft2", "Wing area S_W of the on-board lift model"),
    "body_diameter": ("m", "ft", "Body diameter of the on-board lift model"),
    "body_length": ("m", "ft", "Aft-body length of the on-board lift model"),
    "nose_semivertex": ("rad", "deg", "Nose semivertex angle of the on-board lift model"),
    "newtonian_cp_max": ("1", None, "Newtonian Cp_max of the on-board lift model"),
    "drag_c1": ("m2", "ft2", "Drag constant C1 (Appendix C)"),
    "drag_c2": ("kg", "slug", "Drag constant C2 (Appendix C)"),
    "rho0": ("kg/m3", "slug/ft3", "Sea-level density of the on-board atmosphere"),
    "beta": ("1/m", "1/ft", "Density exponent beta of the on-board atmosphere"),
    "omega": ("rad/s", None, "Earth rotation rate"),
    "r_earth": ("m", "ft", "Earth radius"),
    "mu": ("m3/s2", None, "Gravitational parameter"),
    "latitude0": ("rad", "deg", "Launch latitude (for V_0 = Omega R_e cos(lambda))"),
}

#: guidance settings: name -> (unit, display unit, description); Integer/Boolean by default type
SETTINGS = {
    "v_final": ("m/s", "ft/s", "Target inertial speed V_f (cutoff when reached)"),
    "h_final": ("m", "ft", "Target altitude h_f"),
    "hp_final": ("s", None, "Target slope h_f' = dh/dV_i at V_f"),
    "v_junction": ("m/s", "ft/s", "Junction velocity V_1 of the two spline segments"),
    "h1_max": ("m", "ft", "Upper limit of the junction altitude h_1"),
    "q_max": ("Pa", "psf", "Dynamic pressure limit"),
    "epsilon": ("1", None, "Re-plan when |h_a - h_des| > epsilon h_des (initial phase)"),
    "h_star": ("m", "ft", "Altitude h* where the terminal phase begins"),
    "k1": ("rad/m", "rad/ft", "PD gain K1 on the altitude error, Eq. (26)"),
    "k2": ("rad/s", None, "PD gain K2 on the slope error h' (in s), Eq. (26)"),
    "step_h1": ("m", "ft", "SIGNUM step Delta h_1, Eq. (B3)"),
    "step_h1p": ("s", None, "SIGNUM step Delta h_1', Eq. (B3)"),
    "tolerance": ("1", None, "Optimisation stops when J falls by more than this"),
    "theta_min": ("rad", "deg", "Lower gimbal limit"),
    "theta_max": ("rad", "deg", "Upper gimbal limit"),
    "throttle_min": ("1", None, "Lowest throttle on the q boundary"),
    "h1_guess": ("m", "ft", "Starting h_1 of the first optimisation"),
    "h1p_guess": ("s", None, "Starting h_1' of the first optimisation"),
    "deviation_floor": ("m", "ft", "Altitude deviations below this never trigger a re-plan"),
    "replan_interval": ("s", None, "Minimum time between two re-plans"),
    "gimbal_penalty": ("1", None, "Cost per rad of mean gimbal demand outside the limits (0 = the paper's J)"),
    "gimbal_margin": ("rad", "deg", "Gimbal authority kept in reserve inside each limit when planning"),
    "theta_rate_max": ("rad/s", "deg/s", "Largest rate of the theta_T command (0 = unbounded, the paper)"),
}
#: the inputs' values in Navigation's field order, from the adapter's name -> value dict
_NAVIGATION_ORDER = operator.itemgetter(*INPUTS)
_ANGLE = (-math.pi / 2, math.pi / 2)
#: physical range [min, max] (SI, None: unbounded) of inputs and settings, declared in the
#: modelDescription and enforced when a value is set (the model parameters use the vehicle's)
RANGES: dict[str, tuple[float | None, float | None]] = {
    "V_i": (0.0, None), "V_e": (0.0, None), "gamma_i": _ANGLE, "gamma_e": _ANGLE, "m": (0.0, None),
    "q": (0.0, None), "v_final": (0.0, None), "h_final": (0.0, None), "v_junction": (0.0, None),
    "h1_max": (0.0, None), "q_max": (0.0, None), "epsilon": (0.0, None), "h_star": (0.0, None),
    "step_h1": (0.0, None), "step_h1p": (0.0, None), "tolerance": (0.0, None), "theta_min": _ANGLE,
    "theta_max": _ANGLE, "throttle_min": (0.0, 1.0), "deviation_floor": (0.0, None), "replan_interval": (0.0, None),
    "gimbal_penalty": (0.0, None), "gimbal_margin": (0.0, math.pi / 2), "max_iterations": (0, None),
    "grid_points": (2, None), "signum_refinements": (0, 10), "optimizer": (0, 1),
    **{name: PARAMETER_RANGES[name] for name in MODEL_PARAMETERS if name in PARAMETER_RANGES},
}

INTEGER_SETTINGS = {
    "max_iterations": "Iteration limit of the profile optimiser",
    "grid_points": "Velocity grid points of the J integral",
    "signum_refinements": "Paper mode: SIGNUM step halvings after the paper's stop rule (0 = exactly the paper)",
}

#: outputs: name -> (Commands field or callable name, type, unit, display unit, description)
OUTPUTS = {
    "theta_T": ("theta_t", "Real", "rad", "deg", "Thrust gimbal angle command above the local horizontal"),
    "throttle": ("throttle", "Real", "1", None, "Throttle command in [throttle_min, 1]; 0 after cutoff"),
    "phase": ("phase", "Integer", None, None, "1 initial, 2 q boundary, 3 terminal, 4 cutoff"),
    "cutoff": ("cutoff", "Boolean", None, None, "True once V_i >= V_f: the system stops"),
    "h_des": ("h_des", "Real", "m", "ft", "Desired altitude of the current profile at the current V_i"),
    "hp_des": ("hp_des", "Real", "s", None, "Desired slope h' = dh/dV_i of the current profile"),
    "h1": ("h1", "Real", "m", "ft", "Junction altitude h_1 of the current two-segment profile"),
    "h1p": ("h1p", "Real", "s", None, "Junction slope h_1' of the current profile"),
    "hstar_p": ("hstar_p", "Real", "s", None, "Optimised terminal slope h*'"),
    "replans": ("replans", "Integer", None, None, "Number of re-plans in the initial phase"),
    "J_predicted": ("J_predicted", "Real", "1", None, "Payload ratio m_p/m0 predicted by the current profile"),
    "J_initial": ("J_initial", "Real", "1", None, "J predicted by the profile generated at t = 0"),
    "J_terminal": ("J_terminal", "Real", "1", None, "J predicted by the terminal segment at h*"),
    "events": ("events", "Integer", None, None, "Count of abnormal guidance events (infeasible, no solution, ...)"),
    "last_event": ("last_event", "Integer", None, None, "Code of the last event: 0 none, 1 infeasible profile, "
                   "2 arcsine out of range, 3 optimiser not converged, 4 numerical failure, "
                   "5 no valid navigation (m <= 0: inputs not set yet)"),
    "profile_v0": ("profile_v0", "Real", "m/s", "ft/s", "Start velocity of the current profile"),
    "profile_h0": ("profile_h0", "Real", "m", "ft", "Start altitude of the current profile"),
    "profile_hp0": ("profile_hp0", "Real", "s", None, "Start slope of the current profile"),
    "profile_v1": ("profile_v1", "Real", "m/s", "ft/s", "Junction velocity of the current profile (V_f if one segment)"),
}


class Guidance(FmuAdapter):
    """Two-phase adaptive spline guidance with the dynamic-pressure constraint."""

    author = "boostsim"
    description = "Adaptive guidance for an aero-assisted boost vehicle: Eqs. (8)-(26), Appendix B"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=400.0, step_size=0.1)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        vp, gs = VehicleParams(), GuidanceSettings()
        self._nav = {name: 0.0 for name in INPUTS}
        for name, (_, unit, disp, desc) in INPUTS.items():
            self.declare(name, "input", desc + " (navigation, required)", unit=unit, display_unit=disp,
                         getter=self._nav_getter(name), setter=self._nav_setter(name), **self._range(name))
        for name, (unit, disp, desc) in MODEL_PARAMETERS.items():
            setattr(self, name, getattr(vp, name))
            self.declare(name, "parameter", desc, unit=unit, display_unit=disp, **self._range(name))
        for name, (unit, disp, desc) in SETTINGS.items():
            setattr(self, name, getattr(gs, name))
            self.declare(name, "parameter", desc, unit=unit, display_unit=disp, **self._range(name))
        for name, desc in INTEGER_SETTINGS.items():
            setattr(self, name, getattr(gs, name))
            self.declare(name, "parameter", desc, type_="Integer", **self._range(name))
        self.optimizer = 0 if gs.mode == "paper" else 1
        self.declare("optimizer", "parameter", "Profile optimiser: 0 the paper's SIGNUM steps (B3), "
                     "1 bounded L-BFGS-B (scipy)", type_="Integer", **self._range("optimizer"))
        self.centrifugal = gs.centrifugal
        self.declare("centrifugal", "parameter", "On-board Eq. (14) with g - V^2/r instead of g", type_="Boolean")
        self.slope_from_model = gs.slope_from_model
        self.declare("slope_from_model", "parameter", "Eq. (26) slope h' = h_dot / V_dot of the on-board model "
                     "along the profile (false: h_dot / measured V_i_dot, the paper)", type_="Boolean")
        self.computer: GuidanceComputer | None = None
        self.cmd = Commands(theta_t=gs.theta_max)
        self._profile = (0.0, 0.0, 0.0, 0.0)
        for name, (attr, type_, unit, disp, desc) in OUTPUTS.items():
            self.declare(name, "output", desc, type_=type_, unit=unit, display_unit=disp,
                         initial="calculated", getter=self._output_getter(attr, type_))

    @staticmethod
    def _range(name):
        lo, hi = RANGES.get(name, (None, None))
        return {"minimum": lo, "maximum": hi}

    def _nav_getter(self, name):
        return lambda: self._nav[name]

    def _nav_setter(self, name):
        nav = self._nav

        def setter(value):  # set_real has checked the value (finite, in range) before any setter runs
            nav[name] = float(value)
        return setter

    def _output_getter(self, attr, type_):
        if attr.startswith("profile_"):
            index = ("profile_v0", "profile_h0", "profile_hp0", "profile_v1").index(attr)
            return lambda: self._profile[index]
        if type_ == "Integer":
            return lambda: int(getattr(self.cmd, attr))
        if type_ == "Boolean":
            return lambda: bool(getattr(self.cmd, attr))
        return lambda: float(getattr(self.cmd, attr))

    def _navigation(self, t: float) -> Navigation:
        return Navigation(t, *_NAVIGATION_ORDER(self._nav))

    def _warn(self, message: str) -> None:
        from pythonfmu.enums import Fmi2Status

        self.log(message, Fmi2Status.warning)

    def exit_initialization_mode(self):
        values = {f.name: getattr(self, f.name) for f in fields(GuidanceSettings) if hasattr(self, f.name)}
        if self.optimizer not in (0, 1):
            raise ValueError(f"optimizer = {self.optimizer!r} must be 0 (paper) or 1 (scipy)")
        values["mode"] = "paper" if self.optimizer == 0 else "scipy"
        if self.optimizer == 1 and importlib.util.find_spec("scipy") is None:  # the FMU itself needs only numpy
            raise ValueError("optimizer = 1 (bounded L-BFGS-B) needs scipy, which this Python does not have; "
                             "install scipy or use optimizer = 0 (the paper's SIGNUM search, the default)")
        try:
            settings = GuidanceSettings(**values)
            settings.validate()
            vp = {f.name: getattr(self, f.name) for f in fields(VehicleParams) if f.name in MODEL_PARAMETERS}
            params = VehicleParams(**vp)
            params.validate()
        except ValueError as exc:
            self.log_error(f"Guidance parameter rejected: {exc}")
            raise FmuInputError(str(exc)) from exc
        model = OnboardModel.from_vehicle(params, centrifugal=bool(self.centrifugal))
        self.computer = GuidanceComputer(model, settings, log=self._warn)
        self._update(0.0)

    def _update(self, t: float) -> None:
        try:
            self.cmd = self.computer.step(self._navigation(t))
        except (ValueError, ArithmeticError, FloatingPointError) as exc:  # never throw, hold the command
            self.cmd.events += 1
            self.cmd.last_event = Event.NUMERICAL_FAILURE
            self._warn(f"guidance step at t={t:.3f} s failed, holding the last command: {exc}")
        prof = self.computer.profile
        if prof is not None:
            seg = prof.segments[0]
            self._profile = (seg.v0, seg.h0, seg.hp0, seg.vf)
        if not (math.isfinite(self.cmd.theta_t) and math.isfinite(self.cmd.throttle)):
            raise ArithmeticError("guidance produced a non-finite command")  # cannot happen: guarded above

    def do_step(self, current_time, step_size):
        if self.computer.cmd.phase != Phase.CUTOFF:
            self._update(current_time)
        return True
