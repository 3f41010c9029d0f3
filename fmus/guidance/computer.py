"""The two-phase adaptive guidance computer ("Guidance": initial and terminal phases).

Initial phase (fully adaptive): fly the current optimal two-segment profile with Eq. (17);
whenever |h_a - h_des| > epsilon h_des, re-plan a new optimal profile from the current state
and discard the old one; fly the q boundary between A and B (Eqs. 19-25). From h* on (terminal
phase): one spline segment to the target with its slope h*' optimised, flown with the PD
feedback of Eq. (26). Cutoff when V_i >= V_f.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable, Optional

from ..common.units import DEG, FT, PSF
from . import control, payload
from .flight_model import OnboardModel
from .spline import Profile


#: V_i_dot (m/s^2) below which the measured slope h' = h_dot / V_i_dot is taken as 0: on the pad and
#: at burnout V_i barely changes and the ratio is noise over noise
MIN_VDOT_FOR_SLOPE = 1e-6
#: the q boundary is re-armed only once q has fallen this fraction of q_max below the limit
#: (hysteresis: q hovering at q_max after leaving the boundary must not re-enter it every step)
Q_REARM_FRACTION = 0.98


class Phase(IntEnum):
    INITIAL = 1
    Q_BOUNDARY = 2
    TERMINAL = 3
    CUTOFF = 4


class Event(IntEnum):
    """Diagnostic codes of abnormal guidance events (the last one is an FMU output)."""

    NONE = 0
    INFEASIBLE_PROFILE = 1
    ARCSINE_OUT_OF_RANGE = 2
    OPTIMISER_NOT_CONVERGED = 3
    NUMERICAL_FAILURE = 4
    NO_VALID_NAVIGATION = 5  # inputs not (yet) a vehicle state, e.g. a host's first step before any exchange


@dataclass(frozen=True)
class GuidanceSettings:
    """Targets, limits and gains (SI). Defaults are the paper's values (Application)."""

    v_final: float = 26_000.0 * FT
    h_final: float = 400_000.0 * FT
    hp_final: float = 0.0
    v_junction: float = 5_500.0 * FT  # V_1
    h1_max: float = 200_000.0 * FT
    q_max: float = 575.0 * PSF
    epsilon: float = 0.01
    h_star: float = 200_000.0 * FT
    k1: float = -5e-5 / FT  # rad/m (paper: -5e-5 rad/ft)
    k2: float = -0.175  # rad/s: per unit of h' = dh/dV_i, which is in s
    step_h1: float = 5_000.0 * FT
    step_h1p: float = 5.0
    tolerance: float = 1e-4
    max_iterations: int = 60
    theta_min: float = -11.5 * DEG
    theta_max: float = 74.5 * DEG
    throttle_min: float = 0.3
    mode: str = "paper"  # "paper": SIGNUM steps (B3); "scipy": bounded L-BFGS-B (docs/guidance.md)
    h1_guess: float = 160_000.0 * FT
    h1p_guess: float = 5.0
    deviation_floor: float = 1_000.0 * FT  # m: |h_a - h_des| below this never re-plans
    replan_interval: float = 1.0  # s, minimum time between re-plans
    grid_points: int = 101
    gimbal_penalty: float = 0.5  # cost per rad of mean infeasible gimbal demand (docs/guidance.md)
    gimbal_margin: float = 4.0 * DEG  # authority kept in reserve for the feedback
    signum_refinements: int = 2  # paper mode: SIGNUM step halvings after the paper's stop rule (0 = the paper)
    centrifugal: bool = True  # on-board model with V^2/r in Eq. (14) (docs/guidance.md)
    slope_from_model: bool = True  # h' of Eq. (26) = h_dot / on-board V_dot (False: measured V_i_dot, the paper)
    theta_rate_max: float = 10.0 * DEG  # rad/s, bound on the command's rate (0 = unbounded, the paper)

    def validate(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{name} = {value!r} is not finite")
        if self.mode not in ("paper", "scipy"):
            raise ValueError(f"mode = {self.mode!r} must be 'paper' or 'scipy'")
        if not self.v_final > self.v_junction > 0:
            raise ValueError(f"need v_final > v_junction > 0, got {self.v_final!r}, {self.v_junction!r}")
        if not self.theta_max > self.theta_min:
            raise ValueError(f"theta_max = {self.theta_max!r} must exceed theta_min = {self.theta_min!r}")
        if not 0 <= self.signum_refinements <= 10:
            raise ValueError(f"signum_refinements = {self.signum_refinements!r} must be in 0..10")
        if self.theta_rate_max < 0.0:
            raise ValueError(f"theta_rate_max = {self.theta_rate_max!r} must be >= 0 (0 = unbounded)")
        if not 0.0 < self.throttle_min <= 1.0:
            raise ValueError(f"throttle_min = {self.throttle_min!r} must be in (0, 1]")
        for name in ("q_max", "epsilon", "h_final", "step_h1", "step_h1p", "tolerance"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be > 0")

    def targets(self) -> payload.Targets:
        return payload.Targets(v1=self.v_junction, vf=self.v_final, hf=self.h_final, hpf=self.hp_final,
                               q_max=self.q_max, h1_max=self.h1_max, step_h1=self.step_h1, step_h1p=self.step_h1p,
                               tolerance=self.tolerance, max_iterations=self.max_iterations,
                               grid_points=self.grid_points, theta_max=self.theta_max, theta_min=self.theta_min,
                               gimbal_penalty=self.gimbal_penalty, gimbal_margin=self.gimbal_margin,
                               signum_refinements=self.signum_refinements)


@dataclass(frozen=True)
class Navigation:
    """What the guidance reads each step (SI, rad)."""

    t: float
    h: float
    v_i: float
    gamma_i: float
    v_e: float
    gamma_e: float
    mass: float
    q: float
    h_dot: float
    v_dot: float


@dataclass
class Commands:
    theta_t: float = 0.0
    throttle: float = 1.0
    phase: Phase = Phase.INITIAL
    cutoff: bool = False
    h_des: float = 0.0
    hp_des: float = 0.0
    h1: float = 0.0
    h1p: float = 0.0
    hstar_p: float = 0.0
    replans: int = 0
    J_predicted: float = 0.0
    J_initial: float = 0.0
    J_terminal: float = 0.0
    events: int = 0
    last_event: Event = Event.NONE


@dataclass
class GuidanceComputer:
    """State machine of the guidance; :meth:`step` maps navigation to commands."""

    model: OnboardModel
    settings: GuidanceSettings = field(default_factory=GuidanceSettings)
    log: Callable[[str], None] = lambda message: None

    def __post_init__(self) -> None:
        self.settings.validate()
        self.profile: Optional[Profile] = None
        self.cmd = Commands(theta_t=self.settings.theta_max)
        self._v_b = math.nan
        self._gamma_c = 0.0
        self._last_plan_t = -math.inf
        self._q_armed = True
        self._holding = False
        self._waiting = False  # inside an episode of invalid navigation (one event per episode)
        self._command_t = math.nan  # time of the last command, for the rate bound
        self.profiles: list[Profile] = []  # every profile generated, for the figures

    # -- planning ---------------------------------------------------------------------
    def _event(self, event: Event, message: str) -> None:
        self.cmd.events += 1
        self.cmd.last_event = event
        self.log(f"guidance event {event.name}: {message}")

    def plan(self, nav: Navigation, hp_now: float) -> bool:
        """New optimal two-segment profile from the current state (initial phase)."""
        s = self.settings
        start = (nav.v_i, max(nav.h, 0.0), max(hp_now, 0.0))
        optimise = payload.optimise_signum if s.mode == "paper" else payload.optimise_scipy
        targets = s.targets()
        self._last_plan_t = nav.t  # also after a failure: retry no sooner than replan_interval
        candidates = [(s.h1_guess, s.h1p_guess), (0.5 * (start[1] + s.h1_max), start[2])]
        if self.profile is not None:
            candidates.insert(0, (self.cmd.h1, self.cmd.h1p))
            v_junction = payload.junction_velocity(start[0], targets)
            if v_junction != self.profile.knots[1]:
                # the junction moved ahead: the profile being flown, continued to the new junction, is the
                # likeliest start (the last optimum's (h_1, h_1') are its values at the old junction, behind)
                candidates.insert(0, (float(self.profile.h(v_junction)), float(self.profile.dh(v_junction))))
        try:
            replan = payload.Replan()  # shared by the start choice and the optimiser
            h1_0, h1p_0 = payload.best_start(start, nav.mass, self.model, targets, candidates, replan,
                                             for_signum=s.mode == "paper")
            res = optimise(start, nav.mass, self.model, targets, h1_0, h1p_0, replan)
        except (ValueError, ArithmeticError, FloatingPointError) as exc:
            self._event(Event.NUMERICAL_FAILURE, f"re-plan at t={nav.t:.2f} s failed: {exc}")
            return False
        if not res.evaluation.feasible:
            self._event(Event.INFEASIBLE_PROFILE, f"no feasible profile from V={nav.v_i:.1f} m/s, h={nav.h:.1f} m")
            return False
        if not res.converged:
            self._event(Event.OPTIMISER_NOT_CONVERGED, f"optimiser stopped after {res.iterations} iterations")
        self.profile = res.profile
        self.profiles.append(self.profile)
        self._v_b = res.evaluation.v_b
        self.cmd.h1, self.cmd.h1p, self.cmd.J_predicted = res.h1, res.h1p, res.J
        self._last_plan_t = nav.t
        return True

    def plan_terminal(self, nav: Navigation, hp_now: float) -> bool:
        s = self.settings
        try:
            hp, ev = payload.optimise_terminal_slope((nav.v_i, nav.h), nav.mass, self.model, s.targets(), hp_now)
        except (ValueError, ArithmeticError, FloatingPointError) as exc:
            self._event(Event.NUMERICAL_FAILURE, f"terminal plan failed: {exc}")
            return False
        self.profile = Profile.single(nav.v_i, nav.h, hp, s.v_final, s.h_final, s.hp_final)
        self.profiles.append(self.profile)
        self.cmd.hstar_p, self.cmd.J_predicted, self.cmd.J_terminal = hp, ev.J, ev.J
        return True

    # -- one step ------------------------------------------------------------------------
    def step(self, nav: Navigation) -> Commands:
        c = self.cmd
        if c.phase == Phase.CUTOFF:
            return c
        if not nav.mass > 0.0:  # FMI start values (all 0) before the host's first exchange: nothing to plan from
            if not self._waiting:
                self._event(Event.NO_VALID_NAVIGATION, f"mass = {nav.mass!r} kg at t={nav.t:.2f} s is not a vehicle "
                            "state (inputs not set yet?); holding the command, planning at the first valid input")
            self._waiting = True
            return c  # no plan and no command time: the first valid step plans at once, rate unbounded
        self._waiting = False
        previous = c.theta_t
        self._command(nav)
        s = self.settings
        dt = nav.t - self._command_t
        if s.theta_rate_max > 0.0 and dt >= 0.0:  # NaN (first command) is not >= 0
            bound = s.theta_rate_max * dt
            c.theta_t = min(previous + bound, max(previous - bound, c.theta_t))
        self._command_t = nav.t
        return c

    def _slope(self, h_dot: float, v_dot: float) -> float:
        return h_dot / v_dot if v_dot > MIN_VDOT_FOR_SLOPE else 0.0

    def _command(self, nav: Navigation) -> None:
        """The unbounded command of this step (the paper's law) into ``self.cmd``."""
        s = self.settings
        c = self.cmd
        hp_now = self._slope(nav.h_dot, nav.v_dot)  # measured: for re-plans and the terminal plan
        if nav.v_i >= s.v_final:
            c.phase, c.cutoff, c.throttle = Phase.CUTOFF, True, 0.0
            return
        if self.profile is None:
            if nav.t - self._last_plan_t < s.replan_interval or not self.plan(nav, 0.0):
                return  # no profile yet: hold the initial command, retry after replan_interval
            c.J_initial = c.J_predicted
        if c.phase in (Phase.INITIAL, Phase.Q_BOUNDARY) and nav.h >= s.h_star:
            c.phase = Phase.TERMINAL
            c.throttle = 1.0
            self.plan_terminal(nav, hp_now)
        if nav.q < Q_REARM_FRACTION * s.q_max:
            self._q_armed = True  # hysteresis: the boundary is entered once per crossing
        if c.phase == Phase.INITIAL and nav.q >= s.q_max and self._q_armed:
            c.phase = Phase.Q_BOUNDARY
            self._q_armed = False
            self._gamma_c = nav.gamma_i
        thrust_max = self.model.thrust
        if c.phase == Phase.Q_BOUNDARY:
            cmd = control.q_boundary_command(self.model, nav.v_i, nav.mass, self._gamma_c, s.q_max, thrust_max)
            leave = (not cmd.ok) or (nav.v_i >= self._v_b if math.isfinite(self._v_b) else nav.q < s.q_max)
            if leave:
                c.phase = Phase.INITIAL
                c.throttle = 1.0
                if self.plan(nav, hp_now):
                    c.replans += 1
            else:
                c.throttle = min(1.0, max(s.throttle_min, cmd.thrust / thrust_max))
                c.theta_t = min(s.theta_max, max(s.theta_min, cmd.theta_t))
        if c.phase == Phase.INITIAL:
            h_des = float(self.profile.h(nav.v_i))
            if (abs(nav.h - h_des) > max(s.epsilon * h_des, s.deviation_floor)
                    and nav.t - self._last_plan_t >= s.replan_interval):
                if self.plan(nav, hp_now):
                    c.replans += 1
        if c.phase in (Phase.INITIAL, Phase.TERMINAL):
            prof = self.profile
            v = min(max(nav.v_i, prof.v_start), prof.v_end)
            hp, hpp = float(prof.dh(v)), float(prof.d2h(v))
            c.h_des, c.hp_des = float(prof.h(v)), hp
            cmd = control.profile_command(self.model, nav.v_i, nav.h, hp, hpp, nav.mass, thrust_max * c.throttle)
            if not cmd.ok or not math.isfinite(cmd.theta_t):
                if not self._holding:  # one event per episode, not per step
                    self._event(Event.ARCSINE_OUT_OF_RANGE,
                                f"Eq. (17) has no solution at t={nav.t:.2f} s; holding the last command")
                self._holding = True
            else:
                self._holding = False
                theta = cmd.theta_t
                if c.phase == Phase.TERMINAL:
                    # h' from the on-board V_dot along the profile: no loop through the last command
                    hp_fb = self._slope(nav.h_dot, cmd.vdot) if s.slope_from_model else hp_now
                    theta += control.pd_correction(s.k1, s.k2, nav.h, c.h_des, hp_fb, hp)
                c.theta_t = min(s.theta_max, max(s.theta_min, theta))
            c.throttle = 1.0
