"""Payload cost J = m_p/m0 along a profile and its optimisation, Appendix B.

J (Eq. B2) is integrated along a velocity grid under the quasi-steady assumption
(gamma_i_dot = 0); between the points A and B where the profile violates q <= q_max the
vehicle is taken along the q boundary, Eqs. (20)-(25), with its throttled thrust, so that A and
B (which move with h_1, h_1') enter J as the paper's step 5 says. The sensitivities of Eq. (B4)
use dVdot/dp from implicit differentiation of the balance B6-B7 (what Eqs. B5-B24 write out
term by term) with the spline derivatives of Eqs. (B25)-(B32).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from .flight_model import (OnboardModel, _Air, _air, balance_partials, dynamic_pressure_and_gamma, flight_condition,
                           q_boundary_flight, solve_flat)
from .scalar_search import minimise_bounded
from .spline import Profile, ProfileBasis

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy < 2 names it trapz (same rule)

# Numerical settings of the profile evaluation and the optimisers (not the paper's; their reasons):
#: grid points a spline segment gets at least, so that a short segment is still resolved
MIN_SEGMENT_POINTS = 8
#: m/s^2: floor of V_dot in the mass march dm/dV = -mdot / V_dot, which keeps the rate finite where the
#: vehicle barely accelerates (a NaN V_dot stays NaN: an infeasible point)
MIN_MARCH_ACCELERATION = 1e-3
#: lowest mass the mass levels cover, as a fraction of m0: below any burnout mass of the vehicle
MASS_FLOOR_FRACTION = 0.03
#: geometric mass levels of the first (coarse) solve, from the floor to the start mass
COARSE_MASS_LEVELS = 5
#: the coarse levels solved are those the last evaluation's mass path, times these factors, lies between
#: (its neighbours' paths differ by less; the march adds any level it reads that is not solved)
COARSE_PATH_MARGIN = (0.85, 1.15)
#: the refined levels bracket the marched mass by +-6%: close enough that interpolating V_dot between
#: them costs < 1e-4 in J (tests), wide enough to hold the re-marched mass
MASS_BRACKET = (0.94, 1.0, 1.06)
#: warm without a q segment, one refinement pass is the evaluation when its path stays within this fraction of the
#: last evaluation's path it bracketed (J moves by ~3e-5 times that change: <= 5e-8, docs/replan-evaluation.md)
SINGLE_PASS_PATH_CHANGE = 1e-3
#: warm (``Replan.path``), the coarse march runs this many grid points past the end of the last evaluation's
#: q boundary segment, where the first refinement brackets it (J depends on it there: docs/replan-evaluation.md)
COARSE_SEGMENT_MARGIN = 3
#: a re-plan past V_1 (late in the initial phase) is made when V_0 is within this fraction of
#: (V_f - V_1) below V_1: the junction then moves ahead, JUNCTION_AHEAD_FRACTION of the way to V_f
JUNCTION_LATE_FRACTION = 0.05
JUNCTION_AHEAD_FRACTION = 0.3
#: forward-difference steps of the feasibility penalty, as a fraction of the SIGNUM steps Delta h_1, Delta h_1'
PENALTY_DIFFERENCE_FRACTION = 0.02
#: a SIGNUM step landing this close (m, s) to a visited point has returned to it (the paper's stop rule;
#: exact equality would miss a return that rounding moved by an ulp)
VISITED_H1_M, VISITED_H1P_S = 1e-6, 1e-9


@dataclass(frozen=True, kw_only=True)
class Targets:
    """Profile end conditions and optimisation settings (SI), built by keyword."""

    v1: float  # junction velocity V_1
    vf: float  # V_f
    hf: float  # h_f
    hpf: float  # h_f'
    q_max: float
    h1_max: float
    step_h1: float  # Delta h_1 of Eq. (B3)
    step_h1p: float  # Delta h_1'
    tolerance: float = 1e-4  # stop when J falls by more than this (Results)
    max_iterations: int = 60
    grid_points: int = 121
    theta_max: float = math.radians(74.5)
    theta_min: float = math.radians(-11.5)
    gimbal_penalty: float = 0.5  # cost per rad of mean gimbal demand outside the limits
    gimbal_margin: float = 0.0  # rad kept in reserve inside each limit for the feedback
    h1p_max: float = 100.0  # s, search bound of the modern optimiser
    signum_refinements: int = 0  # SIGNUM step halvings after the paper's stop (0 = the paper)


@dataclass
class Evaluation:
    """J and what it was computed from."""

    J: float  # payload ratio m_p/m0 of Eq. (B2)
    penalty: float  # gimbal-feasibility penalty (0 when every point is flyable)
    feasible: bool
    v: np.ndarray
    h: np.ndarray
    vdot: np.ndarray
    mass: np.ndarray
    thrust: np.ndarray
    q: np.ndarray
    on_boundary: np.ndarray
    v_a: float = math.nan  # point A (q boundary entry), nan if none
    v_b: float = math.nan
    gamma_c: float = math.nan
    hp: np.ndarray | None = None  # h' at v (None: from the profile)
    #: dh/dh_1, dh/dh_1', dh'/dh_1, dh'/dh_1' at v (the same for every two-segment profile on the grid; None:
    #: from the profile)
    junction_sensitivities: tuple | None = None

    @property
    def cost(self) -> float:
        """What the optimisers maximise: J less the feasibility penalty."""
        return self.J - self.penalty


def velocity_grid(profile: Profile, n: int) -> np.ndarray:
    """Grid from the profile start to V_f, containing the segment knots."""
    knots = [profile.v_start] + [s.vf for s in profile.segments]
    parts = []
    total = knots[-1] - knots[0]
    for a, b in zip(knots[:-1], knots[1:]):
        k = max(MIN_SEGMENT_POINTS, int(round(n * (b - a) / total)))
        parts.append(np.linspace(a, b, k, endpoint=False))
    parts.append(np.array([knots[-1]]))
    return np.concatenate(parts)


def _march_mass(v: np.ndarray, levels: np.ndarray, m_vdot: np.ndarray, thrust: np.ndarray,
                model: OnboardModel, m_start: float, m_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Integrate dm/dV = -T/(Isp g0 Vdot(V, m)) along the grid (Heun): mass and Vdot at the grid points.

    ``levels[k, j]`` are three trial masses at grid point j (increasing in k) and ``m_vdot[k, j]``
    the solved m*Vdot there, which is nearly linear in m between close levels: Vdot = A/m + B
    in each interval (the end ones extended). A recurrence along V: plain floats, the interval
    found by comparison with the middle level; the points' values zipped (no indexing).
    """
    slope = (m_vdot[1:] - m_vdot[:-1]) / (levels[1:] - levels[:-1])  # B per interval and grid point
    intercept = m_vdot[:-1] - slope * levels[:-1]  # A
    flow = (thrust / (model.isp * model.g0)).tolist()
    dv = np.diff(v).tolist()
    floor_a = MIN_MARCH_ACCELERATION
    inner = levels[1].tolist()
    a_lo, a_hi = intercept.tolist()
    b_lo, b_hi = slope.tolist()
    m = m_start
    a = a_hi[0] / m + b_hi[0] if m >= inner[0] else a_lo[0] / m + b_lo[0]
    mass, vdot = [m], [a]
    put_mass, put_vdot = mass.append, vdot.append
    f0 = flow[0]  # the flow at the point the step starts from
    for d, f1, mi, ah, bh, al, bl in zip(dv, flow[1:], inner[1:], a_hi[1:], b_hi[1:], a_lo[1:], b_lo[1:]):
        rate = f0 / (floor_a if floor_a > a else a)  # max(), NaN kept
        m_pred = m - rate * d
        if m_floor > m_pred:
            m_pred = m_floor
        a2 = ah / m_pred + bh if m_pred >= mi else al / m_pred + bl
        rate2 = f1 / (floor_a if floor_a > a2 else a2)
        m = m - 0.5 * (rate + rate2) * d
        if m_floor > m:
            m = m_floor
        a = ah / m + bh if m >= mi else al / m + bl
        put_mass(m)
        put_vdot(a)
        f0 = f1
    return np.array(mass), np.array(vdot)


def _coarse_path(v: np.ndarray, levels: np.ndarray, m_vdot: np.ndarray, thrust: np.ndarray, model: OnboardModel,
                 m_start: float, m_floor: float) -> tuple[np.ndarray, int, int]:
    """The Heun mass march of :func:`_march_mass` between any number of levels shared by every point
    (1-D ``levels``, the coarse ones): the mass path, and where it first read an interval with a level
    not solved (NaN in ``m_vdot``): (mass, that point or -1, that interval).

    The mass only falls along the march (and each predictor mass lies below the mass it starts
    from), so the interval of each read is found by walking down from the last one."""
    slope = (m_vdot[1:] - m_vdot[:-1]) / (levels[1:] - levels[:-1])[:, None]
    intercept = m_vdot[:-1] - slope * levels[:-1, None]
    lv = levels.tolist()
    last = len(lv) - 1
    flow = (thrust / (model.isp * model.g0)).tolist()
    dv = np.diff(v).tolist()
    floor_a = MIN_MARCH_ACCELERATION
    a_col, b_col = intercept.T.tolist(), slope.T.tolist()
    mass: list[float] = [m_start]
    put_mass = mass.append
    m = m_start
    k = bisect.bisect_right(lv, m, 1, last) - 1  # the interval [l_k, l_k+1] holding m (end ones beyond)
    a = a_col[0][k] / m + b_col[0][k]
    first, first_k = (0, k) if a != a else (-1, -1)  # NaN: a level not solved (or without a root)
    f0 = flow[0]
    j = 0
    for d, f1, ac, bc in zip(dv, flow[1:], a_col[1:], b_col[1:]):
        j += 1
        rate = f0 / (floor_a if floor_a > a else a)  # max(), NaN kept
        m_pred = m - rate * d
        if m_floor > m_pred:
            m_pred = m_floor
        kp = k
        while kp > 0 and lv[kp] > m_pred:
            kp -= 1
        a2 = ac[kp] / m_pred + bc[kp]
        if a2 != a2 and m_pred == m_pred and first < 0:
            first, first_k = j, kp
        rate2 = f1 / (floor_a if floor_a > a2 else a2)
        m = m - 0.5 * (rate + rate2) * d
        if m_floor > m:
            m = m_floor
        while k > 0 and lv[k] > m:
            k -= 1
        a = ac[k] / m + bc[k]
        if a != a and m == m and first < 0:
            first, first_k = j, k
        put_mass(m)
        f0 = f1
    return np.array(mass), first, first_k


@dataclass(frozen=True)
class _Grid:
    """The velocity grid of the profiles of one re-plan (their knots do not change) and the index that
    repeats it for several mass levels (level-major, as ``levels.ravel()``)."""

    v: np.ndarray
    thrust: np.ndarray  # full thrust at every grid point
    basis: ProfileBasis  # h, h', h'' of the profiles on it

    #: the B4 spline sensitivities of the grid's two-segment profiles (None for a single segment)
    junction: tuple | None = None

    def rows(self, k: int) -> np.ndarray:
        return np.tile(np.arange(self.v.size), k)


def _grid(profile: Profile, model: OnboardModel, n: int, replan: "Replan | None") -> _Grid:
    knots = profile.knots
    if replan is not None and knots in replan.grids:
        return replan.grids[knots]
    v = velocity_grid(profile, n)
    basis = ProfileBasis(knots, v)
    grid = _Grid(v, np.full(v.shape, model.thrust), basis, basis.junction_sensitivities() if len(knots) == 3 else None)
    if replan is not None:
        replan.grids[knots] = grid
    return grid


def _coarse_levels(m_floor: float, m_start: float, replan: "Replan | None") -> np.ndarray:
    """Geometric mass levels of the first (coarse) solve, from the floor to the start mass."""
    key = ("coarse levels", m_floor, m_start)
    if replan is not None and key in replan.grids:
        return replan.grids[key]
    levels = np.geomspace(m_floor, max(m_start, 1.01 * m_floor), COARSE_MASS_LEVELS)
    if replan is not None:
        replan.grids[key] = levels
    return levels


def _rows(air: _Air, idx: np.ndarray) -> _Air:
    return _Air(air.half_rho[idx], air.sound[idx], air.g[idx], air.g_n[idx], air.r[idx])


def _vdot_between_levels(levels: np.ndarray, m_vdot: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """Vdot at ``masses`` (profile, row, point) from m*Vdot solved at ``levels`` (profile, level, point; or
    1-D: the same levels everywhere): linear in m between the two levels around each mass (extended beyond
    the end levels), a Newton start."""
    if levels.ndim == 1:  # the coarse levels: one interval index per mass, the level values by it
        k = np.clip(np.searchsorted(levels[1:-1], masses, "right"), 0, levels.size - 2)
        m_lo, m_hi = levels[k], levels[k + 1]
        f_lo, f_hi = np.take_along_axis(m_vdot, k, 1), np.take_along_axis(m_vdot, k + 1, 1)
    else:  # three refined levels per point: the interval is a comparison with the middle one
        upper = masses >= levels[:, 1:2, :]
        m_lo = np.where(upper, levels[:, 1:2, :], levels[:, 0:1, :])
        m_hi = np.where(upper, levels[:, 2:3, :], levels[:, 1:2, :])
        f_lo = np.where(upper, m_vdot[:, 1:2, :], m_vdot[:, 0:1, :])
        f_hi = np.where(upper, m_vdot[:, 2:3, :], m_vdot[:, 1:2, :])
    return (f_lo + (f_hi - f_lo) * (masses - m_lo) / (m_hi - m_lo)) / masses


def _first_centre(model: OnboardModel, grid: _Grid, hp: np.ndarray, air: _Air, m_start: float, m_floor: float,
                  replan: "Replan | None", last: tuple | None, end: int) -> tuple[np.ndarray, list]:
    """The mass paths the first refinement brackets, and the solves that start its Newton iterations
    as [(levels, m*Vdot on them, the grid points they are for)]: the coarse march on the first ``end``
    points of the grid, the last evaluation's refined path and solves (``last``, from
    ``Replan.path``) on the rest."""
    n_prof, n = hp.shape
    levels = _coarse_levels(m_floor, m_start, replan)
    if end == 0:
        return np.broadcast_to(last[1], (n_prof, n)), [(last[2], last[3], slice(None))]
    coarse = np.broadcast_to(levels[:, None], (COARSE_MASS_LEVELS, n))
    saved = replan.coarse if replan is not None and _same_grid(replan.coarse, grid.v, coarse) else None
    part = grid if end == n else _Grid(grid.v[:end], grid.thrust[:end], grid.basis)
    rows = (np.arange(n_prof)[:, None] * n + np.arange(end)[None, :]).ravel()
    masses, solved = _coarse_march(model, part, hp[:, :end], air if end == n else _rows(air, rows), levels, m_start,
                                   m_floor, None if saved is None else (saved[2][:, :end], saved[3][:end]))
    if replan is not None:  # the levels the march reads next time, and its Newton starts
        vdot_all, path = (np.full(coarse.shape, np.nan), np.full(n, np.nan)) if saved is None else (saved[2].copy(), saved[3].copy())
        vdot_all[:, :end], path[:end] = solved[0] / levels[:, None], masses[0]
        replan.coarse = (grid.v, coarse, vdot_all, path)
    mass = np.stack(masses)
    if end == n:
        return mass, [(levels, solved, slice(None))]
    return (np.concatenate([mass, np.broadcast_to(last[1][end:], (n_prof, n - end))], axis=1),
            [(levels, solved, slice(0, end)), (last[2][:, :, end:], last[3][:, :, end:], slice(end, n))])


def _coarse_march(model: OnboardModel, grid: _Grid, hp: np.ndarray, air: _Air, levels: np.ndarray, m_start: float,
                  m_floor: float, last: tuple | None) -> tuple[list[np.ndarray], np.ndarray]:
    """The first mass march of each profile (rows of ``hp``; ``air`` for their points, profile-major),
    between the five coarse levels: their m*Vdot solved where the march reads it (each point's
    level interval and the next ones either side), not on every level.

    ``last`` = (Vdot, mass path) of the previous evaluation on the same grid: its path says
    which intervals this march will read, its Vdot starts the Newton iterations. Each point is
    solved independently, so this gives the march of a solve on every level (the levels an
    interval needs are added, and the march repeated, when it reads one not solved).
    Returns the mass paths and m*Vdot on the levels, (profile, level, point) (NaN where not solved)."""
    n_prof, n = hp.shape
    k_max = levels.size - 2
    rows = np.arange(levels.size)[:, None]
    if last is None:
        need = np.ones((n_prof, levels.size, n), dtype=bool)
        guess = None
    else:
        vdot_last, path = last
        lo = np.clip(np.searchsorted(levels, COARSE_PATH_MARGIN[0] * path, "right") - 1, 0, k_max)
        hi = np.clip(np.searchsorted(levels, COARSE_PATH_MARGIN[1] * path, "right") - 1, 0, k_max)
        need = np.broadcast_to((rows >= lo) & (rows <= hi + 1), (n_prof, levels.size, n))
        guess = np.broadcast_to(vdot_last, need.shape).ravel()
    solved = np.full((n_prof, levels.size, n), np.nan)
    masses: list[np.ndarray] = [np.empty(0)] * n_prof
    todo = need
    pending = list(range(n_prof))  # profiles whose march is not final yet
    for attempt in range(4):  # the third attempt solves every level left
        flat = np.flatnonzero(todo.ravel())
        j = flat % n
        point = (flat // (levels.size * n)) * n + j  # the profile's grid point, profile-major
        m = levels[(flat // n) % levels.size]
        start = None
        if guess is not None:
            start = guess[flat]
            start = np.where(np.isnan(start), grid.thrust[j] / m, start)  # not solved last time: cold
        solved.ravel()[flat] = m * solve_flat(model, _rows(air, point), grid.v[j], hp.ravel()[point], m,
                                              grid.thrust[j], guess=start)
        todo = np.zeros(solved.shape, dtype=bool)
        for p in pending:
            masses[p], first, k = _coarse_path(grid.v, levels, solved[p], grid.thrust, model, m_start, m_floor)
            if first >= 0:
                # the mass only falls along the march: from the first point that read a level not
                # solved on, solve every level up to that interval's upper one
                todo[p] = ((rows <= k + 1) & (np.arange(n) >= first)) if attempt < 2 else True
        todo &= np.isnan(solved)  # (a level solved as NaN has nothing more to solve)
        pending = [p for p in pending if todo[p].any()]
        if not pending:
            return masses, solved
    raise AssertionError("unreachable: the last attempt solved every level")


@dataclass
class Replan:
    """What one re-plan's evaluations share: the profiles evaluated (the optimisers revisit
    some, e.g. their start), what does not change within a re-plan (the velocity grid and the
    spline basis on it, the coarse mass levels) and the last solutions on the grid, which start
    the Newton iterations of the next evaluation (nearby profiles) and, for the coarse march, say
    which levels it will read; the last evaluation's refined mass path, which the next one's first
    refinement brackets past its q boundary segment (:func:`evaluate`).

    Warm Newton starts change a solution only within the solver's tolerance (1e-9 relative); the
    bracket of the last path changes J by < 1e-7 (tests)."""

    evaluations: dict = field(default_factory=dict)
    coarse: tuple | None = None  # (grid, levels, Vdot or NaN, mass path) of the last five-level march
    #: (grid, mass path, refined levels, m*Vdot on them, last point over q_max or -1) of the last
    #: evaluation's first profile
    path: tuple | None = None
    dynamic: tuple | None = None  # (grid, Vdot with V gamma_dot less Vdot without) of the last profile
    grids: dict = field(default_factory=dict)  # velocity grids by profile knots, the coarse mass levels


def _same_grid(saved: tuple | None, v: np.ndarray, levels: np.ndarray | None = None) -> bool:
    return (saved is not None and saved[0].shape == v.shape and np.array_equal(saved[0], v)
            and (levels is None or np.array_equal(saved[1], levels)))


def evaluate(profile: Profile, model: OnboardModel, m_start: float, targets: Targets,
             replan: Replan | None = None) -> Evaluation:
    """J of Eq. (B2) for flying ``profile`` from its start with mass ``m_start``.

    Mass and acceleration depend on each other along the path. A first march interpolates
    the solved m*Vdot between five mass levels spanning the whole flight; two more between
    three levels bracketing the last path closely (+-6%), which makes the interpolation
    error negligible (< 1e-4 in J, tests); the q boundary's A-B is found at the bracketed path.
    With ``replan`` a profile already evaluated in it is not evaluated again, the solves start
    from the last solutions, and the first march covers only the grid points up to a few past
    the last evaluation's q > q_max segment (none if it had none): beyond them the first
    bracket is centred on the last evaluation's path (on the segment J depends on the first
    march's path, so a profile whose segment reaches further is marched everywhere). Without
    a segment one bracketed march is the evaluation if its path stays within
    SINGLE_PASS_PATH_CHANGE of the bracketed one. Both move J by < 1e-7 (tests).
    """
    if replan is not None:
        key = (profile, m_start, targets)
        if key not in replan.evaluations:
            replan.evaluations[key] = _evaluate(profile, model, m_start, targets, replan)
        return replan.evaluations[key]
    return _evaluate(profile, model, m_start, targets, None)


def evaluate_many(profiles: list[Profile], model: OnboardModel, m_start: float, targets: Targets,
                  replan: Replan) -> list[Evaluation]:
    """:func:`evaluate` of each of ``profiles`` (the same knots), those not yet in ``replan`` in one
    batch of solves."""
    keys = [(p, m_start, targets) for p in profiles]
    todo = list(dict.fromkeys(k for k in keys if k not in replan.evaluations))
    if todo:
        for key, ev in zip(todo, _evaluate_many([k[0] for k in todo], model, m_start, targets, replan)):
            replan.evaluations[key] = ev
    return [replan.evaluations[k] for k in keys]


def _evaluate(profile: Profile, model: OnboardModel, m_start: float, targets: Targets,
              replan: Replan | None) -> Evaluation:
    return _evaluate_many([profile], model, m_start, targets, replan)[0]


def _evaluate_many(profiles: list[Profile], model: OnboardModel, m_start: float, targets: Targets,
                   replan: Replan | None) -> list[Evaluation]:
    """:func:`evaluate` of several profiles with the same knots, their solves done together
    (each point is solved independently: the same values as one at a time)."""
    q_max = targets.q_max
    grid = _grid(profiles[0], model, targets.grid_points, replan)
    v, n, n_prof = grid.v, grid.v.size, len(profiles)
    values = np.stack([grid.basis.values(p) for p in profiles], axis=1)  # (h, h', h''), profile, point
    h, hp, hpp = values
    air = _air(model, np.tile(v, n_prof), h.ravel())  # the altitude terms, shared by every solve
    m_lo = MASS_FLOOR_FRACTION * model.m0
    last = replan.path if replan is not None and _same_grid(replan.path, v) and replan.path[1][0] == m_start else None
    # the coarse march runs up to the point after which its path no longer enters J: everywhere when cold;
    # warm, a few points past the end of the last evaluation's q boundary segment (none without one)
    end = n if last is None else min(n, last[4] + 1 + COARSE_SEGMENT_MARGIN) if last[4] >= 0 else 0
    mass, levels = _first_centre(model, grid, hp, air, m_start, m_lo, replan, last, end)
    n_lev = len(MASS_BRACKET)
    point = (np.arange(n_prof)[:, None, None] * n + np.arange(n)[None, None, :]
             + np.zeros((1, n_lev, 1), dtype=np.intp)).ravel()  # (profile, level, point) -> profile's point
    j_fine = point % n
    air_fine, v_fine, hp_fine, t_fine = _rows(air, point), v[j_fine], hp.ravel()[point], grid.thrust[j_fine]
    middle = (np.arange(n_prof)[:, None] * n_lev * n + n + np.arange(n)[None, :]).ravel()  # the middle level's entries
    v_all, t_all = np.tile(v, n_prof), np.tile(grid.thrust, n_prof)
    bracket = np.array(MASS_BRACKET)[None, :, None]
    floor = m_lo * np.array([1.0, 1.01, 1.02])[None, :, None]
    on_ab = np.zeros((n_prof, n), dtype=bool)
    ab = [(math.nan, math.nan, math.nan)] * n_prof  # (V_A, V_B, gamma_c) per profile
    passes = 0
    while passes < 2:  # the second pass re-marches with A-B found at the refined mass
        first = passes == 0
        # warm without a q segment: one pass, if the path it marches stays close to the last one bracketed
        last_pass = not first or end == 0
        fine = np.maximum(mass[:, None, :] * bracket, floor)
        guess = np.concatenate([_vdot_between_levels(lv, sv, fine[:, :, cols]) for lv, sv, cols in levels], axis=2)
        guess = np.where(np.isnan(guess), t_fine.reshape(fine.shape) / fine, guess).ravel()  # not solved: cold
        vdot = solve_flat(model, air_fine, v_fine, hp_fine, fine.ravel(), t_fine, guess=guess)
        solved = fine * vdot.reshape(fine.shape)
        levels = [(fine, solved, slice(None))]
        if last_pass:  # its feasibility is the evaluation's; before, only q and gamma_i are read
            fc = flight_condition(model, v_all, h.ravel(), hp.ravel(), fine[:, 1].ravel(), t_all, vdot[middle], air=air)
            exact_q, gamma_i = fc.q, fc.gamma_i
        else:
            exact_q, gamma_i = dynamic_pressure_and_gamma(model, air, v_all, hp.ravel(), vdot[middle])
        exact_q, gamma_i = exact_q.reshape(n_prof, n), gamma_i.reshape(n_prof, n)
        if first and end < n:
            over = exact_q > q_max
            if over[:, max(end - 1, 0):].any():
                # a q boundary segment (or its next point) where the first refinement did not bracket the
                # coarse path, on which J depends there: the coarse march everywhere, and this pass again
                end = n
                mass, levels = _first_centre(model, grid, hp, air, m_start, m_lo, replan, last, end)
                continue
        m_vdot = solved.copy()
        thrust = np.tile(grid.thrust, (n_prof, 1))
        on_ab = np.zeros((n_prof, n), dtype=bool)
        next_mass, vdots = [], []
        for p in range(n_prof):
            over = exact_q[p] > q_max
            ab[p] = (math.nan, math.nan, math.nan)
            if over.any():
                ia = int(np.argmax(over))
                ib = n - 1 - int(np.argmax(over[::-1]))
                g_c = float(gamma_i[p, ia])
                seg = slice(ia, ib + 1)
                _, hp_q, vdot_q, _, _, t_q = q_boundary_flight(model, v[seg], fine[p, :, seg], g_c, q_max)
                ok = np.all((hp_q > 0) & (vdot_q > 0) & (t_q <= model.thrust), axis=0)
                m_vdot[p, :, seg] = np.where(ok, fine[p, :, seg] * vdot_q, m_vdot[p, :, seg])
                thrust[p, seg] = np.where(ok, t_q[1], model.thrust)  # the throttled thrust of Eq. (25)
                on_ab[p, seg] = ok
                ab[p] = (float(v[ia]), float(v[ib]), g_c)
            m_p, vdot_p = _march_mass(v, fine[p], m_vdot[p], thrust[p], model, m_start, m_lo)
            next_mass.append(m_p)
            vdots.append(vdot_p)
        mass, vdot = np.stack(next_mass), np.stack(vdots)
        passes = 2 if last_pass else 1
        if first and end == 0 and float(np.abs(mass / fine[:, 1] - 1.0).max()) > SINGLE_PASS_PATH_CHANGE:
            passes = 1  # the path moved from the one bracketed: the second pass too
    if replan is not None:
        over = np.flatnonzero(exact_q[0] > q_max)
        replan.path = (v, mass[0], fine[0:1], solved[0:1], int(over[-1]) if over.size else -1)
    feasible_pt = fc.feasible.reshape(n_prof, n)
    q = np.where(on_ab, q_max, exact_q)
    penalty = np.zeros(n_prof)
    if targets.gimbal_penalty > 0.0:
        # the quasi-steady J ignores V gamma_dot (Appendix B); a profile whose Eq. (17) gimbal
        # demand, with gamma_dot, leaves [theta_min, theta_max] cannot be flown: penalise it
        # Newton start: this profile's quasi-steady Vdot plus the V gamma_dot correction the last
        # profile needed (nearby profiles, the same grid)
        warm = replan is not None and _same_grid(replan.dynamic, v)
        start = vdot + replan.dynamic[1] if warm else vdot
        a_dyn = solve_flat(model, air, v_all, hp.ravel(), mass.ravel(), thrust.ravel(), hpp.ravel(), guess=start.ravel())
        dyn = flight_condition(model, v_all, h.ravel(), hp.ravel(), mass.ravel(), thrust.ravel(), a_dyn, hpp.ravel(), air)
        if replan is not None:
            replan.dynamic = (v, a_dyn[:n] - vdot[0])
        top, bottom = targets.theta_max - targets.gimbal_margin, targets.theta_min + targets.gimbal_margin
        theta, dyn_ok = dyn.theta_t.reshape(n_prof, n), dyn.feasible.reshape(n_prof, n)
        excess = np.maximum(theta - top, 0.0) + np.maximum(bottom - theta, 0.0)
        excess = np.where(on_ab, 0.0, np.where(dyn_ok, excess, 1.0))
        penalty = targets.gimbal_penalty * (_trapezoid(excess, v, axis=1) / (v[-1] - v[0]))
    # points with no quasi-steady solution at all (e.g. a profile that would need gamma_i > 90
    # deg): a graded cost, so that an optimiser started there finds its way out
    penalty = penalty + np.count_nonzero(~(feasible_pt | on_ab), axis=1) / n
    out = []
    for p in range(n_prof):
        feasible = bool(np.all(feasible_pt[p] | on_ab[p]) and mass[p, -1] > m_lo)
        out.append(Evaluation(float(mass[p, -1] / model.m0), float(penalty[p]), feasible, v, h[p], vdot[p], mass[p],
                              thrust[p], q[p], on_ab[p], *ab[p], hp=hp[p], junction_sensitivities=grid.junction))
    return out


def sensitivities(profile: Profile, model: OnboardModel, ev: Evaluation) -> tuple[float, float]:
    """dJ/dh_1 and dJ/dh_1' by Eq. (B4) (mass along the path frozen, segment AB excluded)."""
    v, h = ev.v, ev.h
    hp = profile.dh(v) if ev.hp is None else ev.hp
    fa, fh, fp = balance_partials(model, v, h, hp, ev.mass, model.thrust, ev.vdot)
    dh1, dh1p, dhp1, dhp1p = profile.sensitivities(v) if ev.junction_sensitivities is None else ev.junction_sensitivities
    xi = 1.0 - fa  # the xi_1 of Eq. (B23)
    k = model.thrust / (model.isp * model.m0 * model.g0)
    out = []
    for dh_dp, dhp_dp in ((dh1, dhp1), (dh1p, dhp1p)):
        dvdot = (fh * dh_dp + fp * dhp_dp) / xi  # Eqs. (B18), (B24)
        integrand = np.where(ev.on_boundary, 0.0, dvdot / ev.vdot**2)  # step 5: AB excluded
        out.append(float(k * _trapezoid(integrand, v)))
    return out[0], out[1]


@dataclass
class OptimisationResult:
    h1: float
    h1p: float
    J: float
    iterations: int
    converged: bool
    evaluation: Evaluation
    profile: Profile
    history: list[tuple[float, float, float]] = field(default_factory=list)


Start = tuple[float, float, float]  # (V_i, h, h') where the new profile begins


def junction_velocity(v0: float, targets: Targets) -> float:
    """V_1, or past it (a re-plan late in the initial phase) 30% of the way from V_0 to V_f."""
    if v0 < targets.v1 - JUNCTION_LATE_FRACTION * (targets.vf - targets.v1):
        return targets.v1
    return v0 + JUNCTION_AHEAD_FRACTION * (targets.vf - v0)


def build_profile(start: Start, targets: Targets, h1: float, h1p: float) -> Profile:
    """The two-segment profile of Eqs. (8)-(12) from ``start`` through (V_1, h_1, h_1')."""
    v0, h0, hp0 = start
    return Profile.two_segment(v0, h0, hp0, junction_velocity(v0, targets), h1, h1p,
                               targets.vf, targets.hf, targets.hpf)


def h1_bounds(start: Start, targets: Targets) -> tuple[float, float]:
    """h_1 in [h_0, h_1max]; past V_1 (the junction moved ahead) h_1 may rise to h_f."""
    if junction_velocity(start[0], targets) != targets.v1:
        return start[1], max(targets.hf, start[1])
    return start[1], max(targets.h1_max, start[1])


def _clip(start: Start, targets: Targets, h1: float, h1p: float) -> tuple[float, float]:
    lo, hi = h1_bounds(start, targets)
    return min(max(h1, lo), hi), max(h1p, 0.0)  # h_1' >= 0 (Application)


def _penalty_gradient(start, m_start, model, targets, h1, h1p, base: Evaluation,
                      replan: Replan | None = None) -> tuple[float, float]:
    """Forward differences of the feasibility penalty (zero when the profile is flyable)."""
    if targets.gimbal_penalty <= 0.0:
        return 0.0, 0.0
    d1, d2 = PENALTY_DIFFERENCE_FRACTION * targets.step_h1, PENALTY_DIFFERENCE_FRACTION * targets.step_h1p
    e1, e2 = evaluate_many(_difference_profiles(start, targets, h1, h1p), model, m_start, targets,
                           replan if replan is not None else Replan())
    return (e1.penalty - base.penalty) / d1, (e2.penalty - base.penalty) / d2


def _difference_profiles(start: Start, targets: Targets, h1: float, h1p: float) -> list[Profile]:
    """The profiles of the penalty's forward differences at (h_1, h_1')."""
    d1, d2 = PENALTY_DIFFERENCE_FRACTION * targets.step_h1, PENALTY_DIFFERENCE_FRACTION * targets.step_h1p
    return [build_profile(start, targets, h1 + d1, h1p), build_profile(start, targets, h1, h1p + d2)]


def best_start(start: Start, m_start: float, model: OnboardModel, targets: Targets,
               candidates: list[tuple[float, float]], replan: Replan | None = None,
               for_signum: bool = True) -> tuple[float, float]:
    """The candidate (h_1, h_1') with the highest cost: warm starts can be infeasible.

    The first candidate is the likeliest start (the caller orders them): ``for_signum``, the
    penalty's differences there, which SIGNUM's first step needs if it is taken, are in the same
    batch of solves (L-BFGS-B does not use them)."""
    points = [_clip(start, targets, h1, h1p) for h1, h1p in candidates]
    profiles = [build_profile(start, targets, h1, h1p) for h1, h1p in points]
    # (the differences of every candidate would cost more than they save)
    differences = (_difference_profiles(start, targets, *points[0])
                   if for_signum and targets.gimbal_penalty > 0.0 else [])
    evaluations = evaluate_many(profiles + differences, model, m_start, targets,
                                replan if replan is not None else Replan())[:len(profiles)]
    _, h1, h1p = max((ev.cost, h1, h1p) for ev, (h1, h1p) in zip(evaluations, points))
    return h1, h1p


def optimise_signum(start: Start, m_start: float, model: OnboardModel, targets: Targets,
                    h1: float, h1p: float, replan: Replan | None = None) -> OptimisationResult:
    """The paper's SIGNUM gradient steps, Eq. (B3), with h_1' >= 0 and h_1 <= h_1max.

    The sign is that of dJ/dp (Eq. B4) less the gradient of the feasibility penalty; the
    search stops when the cost falls by more than the tolerance, or returns to a visited point
    (the paper's rule). With ``targets.signum_refinements`` = k > 0 (not the paper's), it then
    halves both steps and goes on from the best point, k times.
    """
    replan = replan if replan is not None else Replan()
    h1, h1p = _clip(start, targets, h1, h1p)
    prof = build_profile(start, targets, h1, h1p)
    ev = evaluate(prof, model, m_start, targets, replan)
    best = _Point(h1, h1p, ev, prof)
    history = [(h1, h1p, ev.cost)]
    converged = False
    it = 0
    scale = 1.0
    for level in range(targets.signum_refinements + 1):
        visited = [(best.h1, best.h1p)]
        walking = False  # the last step was taken
        converged = False
        while it < targets.max_iterations:
            it += 1
            b1, b2 = best.h1, best.h1p
            g1, g2 = sensitivities(best.profile, model, best.evaluation)
            p1, p2 = _penalty_gradient(start, m_start, model, targets, b1, b2, best.evaluation, replan)
            n1, n2 = _clip(start, targets, b1 + scale * targets.step_h1 * np.sign(g1 - p1),
                           b2 + scale * targets.step_h1p * np.sign(g2 - p2))
            if (n1, n2) == (b1, b2) or any(abs(n1 - a) < VISITED_H1_M and abs(n2 - b) < VISITED_H1P_S for a, b in visited):
                converged = True  # pinned on the constraints, or oscillating about the optimum
                break
            prof = build_profile(start, targets, n1, n2)
            # with the penalty's differences there, which the next iteration needs if this point is
            # taken, in one batch of solves (each profile's values as if evaluated alone); not after a
            # rejected step or at a level's first step, which the search mostly rejects (a re-plan
            # near the last optimum: every level's first step): those differences are solved only
            # if the point is taken (by _penalty_gradient, the next iteration)
            eager = walking and targets.gimbal_penalty > 0.0
            batch = [prof] + (_difference_profiles(start, targets, n1, n2) if eager else [])
            ev = evaluate_many(batch, model, m_start, targets, replan)[0]
            history.append((n1, n2, ev.cost))
            visited.append((n1, n2))
            if ev.cost < best.evaluation.cost - targets.tolerance:
                converged = True
                break
            walking = ev.cost >= best.evaluation.cost or not best.evaluation.feasible
            if walking:
                best = _Point(n1, n2, ev, prof)
        scale *= 0.5
    return OptimisationResult(best.h1, best.h1p, best.evaluation.J, it, converged and best.evaluation.feasible,
                              best.evaluation, best.profile, history)


@dataclass(frozen=True)
class _Point:
    """A point of the SIGNUM search: the junction altitude and slope, their evaluation and profile."""

    h1: float
    h1p: float
    evaluation: Evaluation
    profile: Profile


def optimise_scipy(start: Start, m_start: float, model: OnboardModel, targets: Targets,
                   h1: float, h1p: float, replan: Replan | None = None) -> OptimisationResult:
    """Bounded quasi-Newton (L-BFGS-B) on the same cost: the 'modern' mode (needs scipy).

    The gradient is L-BFGS-B's own 2-point forward differences (absolute step
    :data:`LBFGSB_DIFFERENCE_STEP` in the scaled variables, reversed at a bound), computed
    here so that the cost and its two differences are one batch of solves: the same points
    and values as scipy's differences, so the same iterates (tests), in a third of the batches.
    It stops at its evaluation budget (its tolerances are not reached first; a stop at the SIGNUM
    tolerance was measured and not kept: docs/replan-search.md).
    """
    try:
        from scipy import optimize
    except ImportError as exc:  # the FMUs need only numpy; this non-default setting needs scipy too
        raise ImportError(f"Guidance optimizer = 1 (mode 'scipy', bounded L-BFGS-B) needs scipy, which is not "
                          f"importable here ({exc}); install scipy or use optimizer = 0 (the paper's SIGNUM "
                          f"search, the default)") from exc
    replan = replan if replan is not None else Replan()
    scale = np.array([10_000.0, 1.0])
    lo1, hi1 = h1_bounds(start, targets)
    bounds = [(lo1 / scale[0], hi1 / scale[0]), (0.0, targets.h1p_max)]
    cache: dict[tuple[float, float], Evaluation] = {}

    def costs(points: list[np.ndarray]) -> list[float]:
        params = [(float(p[0] * scale[0]), float(p[1] * scale[1])) for p in points]
        evs = evaluate_many([build_profile(start, targets, a, b) for a, b in params], model, m_start, targets, replan)
        cache.update(zip(params, evs))
        return [-ev.cost for ev in evs]

    x0 = np.array(_clip(start, targets, h1, h1p)) / scale
    x0 = np.array([min(max(x0[i], bounds[i][0]), bounds[i][1]) for i in range(2)])
    res = lbfgsb_minimise(costs, x0, bounds, optimize, maxiter=min(targets.max_iterations, 15))
    a, b = float(res.x[0] * scale[0]), float(res.x[1] * scale[1])
    prof = build_profile(start, targets, a, b)
    ev = cache.get((a, b)) or evaluate(prof, model, m_start, targets, replan)
    return OptimisationResult(a, b, ev.J, int(res.nit), bool(res.success) and ev.feasible, ev, prof)


#: L-BFGS-B's forward-difference step in its scaled variables (h_1 / 10,000 m, h_1' / s)
LBFGSB_DIFFERENCE_STEP = 1e-3
#: L-BFGS-B's budget of cost-and-gradient evaluations: 15, i.e. the 45 function evaluations it was
#: given when scipy made the differences itself (it counts each of them)
LBFGSB_MAX_EVALUATIONS = 15
#: L-BFGS-B's stop tolerances: never reached before the budget. A stop at the SIGNUM tolerance was
#: measured (docs/replan-search.md, session 5, item 3): with this cost scipy's first step (x - gradient,
#: ~1e-3 of the distance to the optimum) gains too little and any ftol that saves calls stops there; with
#: the cost in units of the tolerance the bench cases stopped well, but a re-plan of the L-BFGS-B nominal
#: flight ended 1.2e-3 lower in cost than the budget's end (the past-V_1 cost is rough), m/m0 fell 1e-4
LBFGSB_FTOL, LBFGSB_GTOL = 1e-9, 1e-7


def lbfgsb_minimise(costs, x0: np.ndarray, bounds: list[tuple[float, float]], optimize, maxiter: int):
    """scipy's L-BFGS-B on the cost ``costs`` gives for a list of points, its gradient by 2-point
    forward differences that ``costs`` gets together with the point (one batch): what
    ``optimize.minimize(..., jac=None)`` with ``eps`` = :data:`LBFGSB_DIFFERENCE_STEP` and
    3 x :data:`LBFGSB_MAX_EVALUATIONS` function evaluations and :data:`LBFGSB_FTOL`, :data:`LBFGSB_GTOL`
    computes, one call per point."""
    lower, upper = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])

    def cost_and_gradient(x):
        steps = lbfgsb_forward_steps(x, LBFGSB_DIFFERENCE_STEP, lower, upper)
        shifted = []
        for i in range(x.size):  # as scipy makes them: a copy of x with one coordinate moved
            x1 = np.copy(x)
            x1[i] = x[i] + steps[i]
            shifted.append(x1)
        f0, *f = costs([x] + shifted)
        return f0, np.array([(fi - f0) / ((x[i] + steps[i]) - x[i]) for i, fi in enumerate(f)])

    return optimize.minimize(cost_and_gradient, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                             options={"maxiter": maxiter, "maxfun": LBFGSB_MAX_EVALUATIONS,
                                      "ftol": LBFGSB_FTOL, "gtol": LBFGSB_GTOL})


def lbfgsb_forward_steps(x: np.ndarray, step: float, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The steps of scipy's 2-point differences with an absolute ``step`` inside bounds
    (scipy.optimize._numdiff.approx_derivative with ``abs_step`` and _adjust_scheme_to_bounds):
    forward, backward where the forward step leaves the bounds, else to the farther bound."""
    h = np.full(x.shape, step)
    lower_dist, upper_dist = x - lower, upper - x
    violated = (x + h < lower) | (x + h > upper)
    fitting = h <= np.maximum(lower_dist, upper_dist)
    h[violated & fitting] *= -1
    forward = (upper_dist >= lower_dist) & ~fitting
    h[forward] = upper_dist[forward]
    backward = (upper_dist < lower_dist) & ~fitting
    h[backward] = -lower_dist[backward]
    return h


def optimise_terminal_slope(start: tuple[float, float], m_start: float, model: OnboardModel, targets: Targets,
                            hp_guess: float) -> tuple[float, Evaluation]:
    """Free slope h*' of the single terminal segment maximising the cost (bounded scalar search)."""
    v0, h0 = start
    replan = Replan()

    def ev_for(hp):
        return evaluate(Profile.single(v0, h0, hp, targets.vf, targets.hf, targets.hpf), model, m_start, targets, replan)

    hp_hi = max(4.0 * abs(targets.hf - h0) / max(targets.vf - v0, 1.0), 2.0 * abs(hp_guess), 1.0)
    hp = float(minimise_bounded(lambda hp: -ev_for(hp).cost, 0.0, hp_hi, xatol=1e-2).x)
    return hp, ev_for(hp)
