"""Shared Frenet MPC scaffolding of the double-integrator and kinematic planners (CasADi NLP).

Both planners solve, every replan, the same kind of direct multiple-shooting NLP on the grid
t_k = k * step_s, k = 0..N (N = horizon_s / step_s):

    minimise   -(s_N - s_0) / (v_ref T)                   progress along the track, no reference speed
               + sum_k  w_rate |u_k - u_{k-1}|^2            small regularisation of control rates
               + rho_1 sum e_k + rho_2 sum e_k^2            exact penalty on the soft constraints
    subject to x_{k+1} = RK4(f, x_k, u_k, step_s)           the planner's own model in Frenet coordinates
               -w_right(s_k) - e_k <= corner_j(n_k, xi_k) <= w_left(s_k) + e_k   track limits, 4 footprint corners
               obstacle clearance (see below), slack eo_k
               v_k <= v_max(s_k) + ev_k, k = 1..N            viability bound (see below)
               model constraints (accelerations, steering...)

Frames: s is the arc length of the track centreline, n the left offset, xi = psi - theta_track(s).
The track's curvature, widths and viable speed enter as local linear models in s around the
guess (parameters of the NLP, see ``_track_params``; the bounds' lines are shifted to lie below
every sample near the node): s stays a free variable and the models are
re-fitted and the NLP solved again when the solution's s moves more than half an interval from the
guess. Global CasADi interpolants over the whole lap were tried first: they made every function
evaluation 2x slower and the generated C 6 MB. The NLP's s starts at s_0 mod L and the plan is
shifted back to the caller's (possibly multi-lap) s.

Obstacles: a side choice, then a smooth one-sided clearance. For a disc (s_o, n_o, r) the planner
first decides once whether to pass left or right (side = +1 / -1: the side the previous plan
already passes on, else the side with more free width; kept for the rest of the run), then
requires side (n - n_o) >= a_n (1 - x^4), x = (s - s_o) / (1.4 a_s), with semi-axes
a_n = r + w_half + margin and a_s = (r + l_half + margin) / m_o, m_o = 1 - n_o kappa(s_o) the local
metric (a step ds at offset n_o is m_o ds metres on the ground). Where |x| < 1 the car's centre
must be beyond a flat-topped bump that covers the rounded rectangle the car's footprint sweeps
around the disc; far away the bound is inactive. A Euclidean (elliptic) clearance was tried first:
from a guess through the obstacle its lateral gradient vanishes and IPOPT often chose to brake to a
stop in front of it; the side-constrained form always has a lateral gradient. It is enforced at the
nodes and at ``obstacle_substeps`` points between them (nodes are 12 m apart at 60 m/s).

Viability bound (every node, not only the last). Maximising s_N alone lets the plan reach a
speed from which the next corner cannot be taken: at 45-50 m/s a 3 s horizon sees a hairpin only
~40 m ahead. With a speed bound at the last node only, plans ended inside Spielberg T1 too fast
and pointed outward (from s = 387.5 m, n = -4.27 m, 32 m/s the plan's footprint ended 0.6 m past
the edge), and the car left the track 3-6 times a lap by 11-16 m. A maximum-speed profile
v_max(s) is precomputed once per track and per planner (:func:`viability_speed_profile`: the
classic forward-backward pass on the centreline with the friction ellipse, lateral limit
sqrt(a_lat / |kappa|), braking and drive limits scaled by the grip the cornering leaves) and
bounds the speed at every node, softly (own slack ev_k, same heavy weight as the track slack).
It is a feasibility (viability) bound, not a reference: the objective stays progress and the
planner picks any speed below it. The centreline is a conservative choice (a racing line has a
larger radius than the centreline in a hairpin); the braking value is the car's straight-line
capability (the planner's own straight-line bound, see the planners), never the envelope's
a_X^min, which the car only reaches while steering.

Footprint. The track limits bound the four corners of the footprint rectangle (``footprint_front_m``,
``footprint_rear_m``, ``half_width_m``) in the plan's heading xi, not the CoM with a disc: at
xi = 0.3 rad the front corner is l_f sin(0.3) = 0.35 m further out than the CoM-disc model saw
(the closed loop counts a violation on these corners). ``TRACK_MARGIN_M`` (5 cm) covers the path
between nodes.

Solvers and stage structure. The NLP is laid out stage by stage, as fatrop (Vanroye et al.,
a structure-exploiting interior-point method with a Riccati linear solver) requires: stage k holds
the state z_k = (x_k, u_{k-1}) (the previous control is a state, so that the rate terms stay in one
stage) and the controls (u_k, e_k, eo_k, ev_k); the rows of stage k are the gap-closing
z_{k+1} - F(z_k, .) = 0 and then constraints on stage k's variables only (obstacle points lie on
the segment from x_k to the model's prediction of x_{k+1}). The NLP's functions are compiled C,
cached on disk (``_codegen``). fatrop takes no multipliers: warm replans start from the shifted
plan with a small initial barrier. A fatrop solve that fails (about 1 % of replans over a lap) is
handed once to IPOPT, warm-started from the last solution's multipliers (the rescue,
``stats['rescued']``). ``solver="ipopt"`` gives the previous IPOPT-only planner on the same NLP.
Measured on Spielberg, closed loop (bench/bench_drive.py): median 4.0-4.4 ms a replan with fatrop
(IPOPT before: 8.3 ms), 5-9 of 1361 replans over 20 ms (the rescued ones). The kinematic planner
defaults to IPOPT (see ``HorizonOptions.solver``).

Solve-time budget. Each replan has ``max_solve_time_s`` (0.08 s, below the 0.1 s period): an
IPOPT call stops there (``max_wall_time``), fatrop after ``fatrop_max_iter`` iterations, the
rescue after 60 % of the budget; a re-linearisation pass starts only while 40 % is left. A call
stopped by the time or iteration limit returns its iterate when that satisfies the dynamics and
hard bounds within 1e-3 (soft constraints have slacks): a drivable if suboptimal plan, counted in
``stats['truncated']``; otherwise the shifted previous plan (a failure). A solve with no previous
plan (first, or after reset()) has nothing to fall back on and continues for up to
``first_solve_time_s``. Before the budget 1-2 % of the replans took 0.1-2.5 s in laps without
any obstacle, so the clearance term is not their cause; they came with plans that had run into
unviable corner entries (IPOPT iterating on a problem with no track-feasible point), which the
viability bound removes. An NLP built on first need inside plan() (see prepare()) is not charged
to that replan's budget.

Slack weights. Track and obstacle slacks cost ``track_penalty`` (e + e^2); the viability slack
10 % of that: from a state already above the profile, equal weights made the solver trade 0.5 m
of track for 0.5 m/s of excess speed.

Warm start: the previous solution is shifted by the time elapsed, found by locating the current s
on the previous plan (the planner is told no clock), and the tail is extended at constant speed.
A solver failure returns that shifted plan with success=False; it never raises.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import casadi as ca
import numpy as np

from .._errors import ParameterError, check_number
from ..track import Track
from . import _codegen
from .base import Obstacle, Plan, PlannerState

SIDE_BUMP_WIDTH = 1.4
"""Along-s scale of the side constraint's quartic bump, in obstacle semi-axes (see module doc)."""
SOLVERS = ("fatrop", "ipopt")
FATROP_WARM_OPTIONS = {"mu_init": 1e-4, "bound_push": 1e-6}
"""fatrop takes no multipliers: from the shifted previous plan a small initial barrier and bound
push keep the iterates near that guess (21 -> 15 iterations a replan over a Spielberg lap); from a
cold guess they stall (fatrop's defaults are used there)."""
FATROP_STATUSES = {0: "Solve_Succeeded", 1: "Maximum_Iterations_Exceeded"}
"""fatrop's return flags in IPOPT's words (0 and 1 checked: 1 is what max_iter returns)."""
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
RESCUE_SHARE = 0.6
"""Share of ``max_solve_time_s`` the IPOPT rescue of a failed fatrop solve may use (48 ms of 80;
with 20 ms IPOPT ran out at Monza's first chicane: 20 failed replans, a 0.34 m excursion)."""
VIABILITY_WEIGHT = 0.1
"""Weight of the viability (speed) slack relative to ``track_penalty``."""
RELIN_SHARE = 0.4
"""Share of ``max_solve_time_s`` a re-linearisation pass may use (see FrenetMPC.plan)."""
TRACK_MARGIN_M = 0.15
"""Added to the footprint's half-width (tire outer edges) by planners built with a vehicle, m:
the limits hold at the nodes only, and between nodes (up to 12 m apart) the path bulges past
them: with 0.05 m the car's footprint still crossed an edge by up to 0.08 m, 4-6 times a lap at
Monza and Silverstone (bench/bench_drive.py, 2026-12-13)."""
LIMIT_STATUSES = ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")


def _solver_outcome(stats: dict) -> tuple[str, bool, bool]:
    """(status text, converged, stopped by an iteration or time limit) from a CasADi solver's stats."""
    raw = stats.get("return_status", "unknown")
    unified = str(stats.get("unified_return_status", ""))
    if isinstance(raw, str):
        status = raw
    else:  # fatrop reports an integer flag
        status = FATROP_STATUSES.get(int(raw), f"fatrop_flag_{raw}")
    converged = status in SUCCESS_STATUSES or (bool(stats.get("success")) and unified == "SOLVER_RET_SUCCESS")
    limited = status in LIMIT_STATUSES or unified == "SOLVER_RET_LIMITED"
    return status, converged, limited




@dataclasses.dataclass(frozen=True)
class HorizonOptions:
    """Options common to both planners (all SI)."""

    horizon_s: float = 3.0
    step_s: float = 0.2
    half_width_m: float = 0.91
    """Car half-width used against the track limits and obstacles, m."""
    half_length_m: float = 2.4
    """Car half-length used against obstacles (along s), m."""
    footprint_front_m: float = 0.0
    footprint_rear_m: float = 0.0
    """Distances from the CoM to the front and rear edges of the footprint checked against the
    track limits, m. With both 0 the car is a disc of radius half_width_m; otherwise each of the
    4 corners (x in {front, -rear}, y = +-half_width) must stay inside: n + x sin(xi) +- y cos(xi)
    (a car 0.3 rad off the track heading puts a front corner l_f sin(0.3) = 0.35 m further out)."""
    obstacle_margin_m: float = 0.3
    """Extra clearance kept from obstacles, m."""
    max_obstacles: int = 6
    """Obstacle slots in the NLP (the nearest ones ahead are used)."""
    obstacle_substeps: int = 4
    """Points per interval (linear between nodes) where obstacle clearance is enforced."""
    track_penalty: float = 1.0e3
    """Weight of the soft-constraint slacks (linear and quadratic), per m."""
    max_iter: int = 100
    """Iteration limit per IPOPT call (its wall-clock limit usually stops it first)."""
    fatrop_max_iter: int = 40
    """Iteration limit per fatrop call, standing in for the wall-clock limit fatrop lacks: compiled,
    an iteration of the 2DI NLP takes ~0.2 ms here, so 40 stop it after ~8-10 ms; a solve that
    needs more is handed to IPOPT (the rescue, see FrenetMPC._make_solvers)."""
    max_solve_time_s: float = 0.08
    """Wall-clock budget of one replan, s, below the 0.1 s replanning period: the first IPOPT call
    stops there (``max_wall_time``), a re-linearisation pass may use 40 % of it and starts only
    while that much is left. A solve that runs out of time or iterations returns its last iterate if that
    is dynamically consistent and inside its hard bounds (counted in ``stats['truncated']``), else
    the shifted previous plan (a failure)."""
    first_solve_time_s: float = 2.0
    """Wall-clock limit of a solve with no previous plan to fall back on (the first, or after
    reset()), s: IPOPT is restarted from its iterate and re-linearised while this lasts."""
    viability: bool = True
    """Bound v <= v_max(s) (the viability profile) at every node, softly; False: last node only."""
    v_max_mps: float = 90.0
    solver: str | None = None
    """NLP solver: "fatrop" (structure-exploiting interior point) or "ipopt"; None: the planner's
    ``default_solver`` (fatrop for the 2DI; IPOPT for the kinematic bicycle, where fatrop's
    restoration phase, which ignores the iteration limit, ran up to 1000 iterations (0.2 s) on
    7 % of a Spielberg lap's replans; compiled IPOPT: median 5.5 ms, max 37 ms)."""
    codegen: bool = True
    """Compile the NLP's functions to C (cached on disk, see ``_codegen``); False, no C compiler or
    ``NEARLIMITS_CODEGEN=0``: CasADi's virtual machine (same results, ~2x slower solves)."""

    def __post_init__(self) -> None:
        check_number("horizon_s", self.horizon_s, 0.4, 20.0, "s")
        check_number("step_s", self.step_s, 0.01, 1.0, "s")
        n = self.horizon_s / self.step_s
        if abs(n - round(n)) > 1e-6 or round(n) < 2 or round(n) > 200:
            raise ParameterError("horizon_s", f"must be 2 to 200 whole steps of step_s ({self.step_s} s), got {self.horizon_s} s")
        check_number("half_width_m", self.half_width_m, 0.0, 3.0, "m")
        check_number("half_length_m", self.half_length_m, 0.0, 10.0, "m")
        check_number("footprint_front_m", self.footprint_front_m, 0.0, 10.0, "m")
        check_number("footprint_rear_m", self.footprint_rear_m, 0.0, 10.0, "m")
        check_number("obstacle_margin_m", self.obstacle_margin_m, 0.0, 5.0, "m")
        if not isinstance(self.max_obstacles, int) or not 0 <= self.max_obstacles <= 32:
            raise ParameterError("max_obstacles", f"must be an integer in [0, 32], got {self.max_obstacles!r}")
        check_number("track_penalty", self.track_penalty, 1.0, 1e8)
        if not isinstance(self.obstacle_substeps, int) or not 1 <= self.obstacle_substeps <= 20:
            raise ParameterError("obstacle_substeps", f"must be an integer in [1, 20], got {self.obstacle_substeps!r}")
        for field in ("max_iter", "fatrop_max_iter"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 10000:
                raise ParameterError(field, f"must be an integer in [0, 10000], got {value!r}")
        check_number("v_max_mps", self.v_max_mps, 1.0, 150.0, "m/s")
        check_number("max_solve_time_s", self.max_solve_time_s, 1e-3, 60.0, "s")
        check_number("first_solve_time_s", self.first_solve_time_s, 1e-3, 600.0, "s")
        if self.solver is not None and self.solver not in SOLVERS:
            raise ParameterError("solver", f"must be one of {', '.join(SOLVERS)}, got {self.solver!r}")

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon_s / self.step_s))


def viability_speed_profile(track: Track, lateral_mps2: float, braking_mps2: float,
                            accel_mps2: Callable[[float], float] | float, v_max_mps: float) -> np.ndarray:
    """Maximum-speed profile v_max(s) of the centreline (m/s at each track sample, periodic).

    The classic forward-backward pass on a friction ellipse with semi-axes (a_lon, a_lat):
    1. curvature limit v <= sqrt(a_lat / |kappa|) (and ``v_max_mps``);
    2. backward pass (braking into each corner), run twice round the lap so that it is periodic:
       v_i^2 <= v_{i+1}^2 + 2 ds a_brake sqrt(1 - (v_{i+1}^2 |kappa_i| / a_lat)^2), i.e. only the
       longitudinal grip left over by the cornering at that point brakes the car;
    3. forward pass (accelerating out of them) likewise with a_accel(v) (drive-limited).
    From any speed at or below this profile the corners ahead can still be taken with these limits
    (straight-line braking ``braking_mps2`` is the most the car can do); above it they cannot.
    """
    kappa = np.abs(np.asarray(track.kappa_1pm, float))
    v = np.minimum(np.sqrt(lateral_mps2 / np.maximum(kappa, 1e-9)), v_max_mps)
    ds = track.step_m
    k = len(v)
    accel = accel_mps2 if callable(accel_mps2) else (lambda _v, a=float(accel_mps2): a)

    def share(vv, kap):  # fraction of the longitudinal grip left while cornering
        return math.sqrt(max(0.0, 1.0 - (vv * vv * kap / lateral_mps2) ** 2))

    for _ in range(2):
        for i in range(k - 1, -1, -1):
            vn = v[(i + 1) % k]
            v[i] = min(v[i], math.sqrt(vn * vn + 2.0 * braking_mps2 * share(vn, kappa[i]) * ds))
    for _ in range(2):
        for i in range(k):
            vp = v[i - 1]
            a = max(float(accel(vp)), 0.0) * share(vp, kappa[i])
            v[i] = min(v[i], math.sqrt(vp * vp + 2.0 * a * ds))
    return v


def rk4(f: Callable, x, u, p, h: float):
    k1 = f(x, u, p)
    k2 = f(x + 0.5 * h * k1, u, p)
    k3 = f(x + 0.5 * h * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


class FrenetMPC:
    """Base class: builds and solves the NLP; a subclass supplies the model.

    Subclass hooks (all CasADi SX expressions): ``nx``, ``nu``, ``_rhs(x, u, kappa)``,
    ``_stage_constraints(x, u) -> [(expr, lb, ub)]``, ``_rate_constraints(du) -> [(expr, lb, ub)]``,
    ``_rate_weights``, ``_state_bounds()``, ``_control_bounds()``, ``_speed(x)``, ``_x0(state)``,
    ``_guess_controls``, ``_plan_from(X, U)``.

    ``compiled``: whether the NLP in use (with or without obstacle slots) evaluates compiled C.
    """

    name = "frenet"
    nx: int
    nu: int
    _rate_weights: tuple[float, ...]
    _progress_scale_mps = 50.0
    default_solver = "fatrop"
    """Used when HorizonOptions.solver is None."""
    ipopt_overrides: dict = {}
    """Extra IPOPT options (class-level; for experiments)."""
    fatrop_overrides: dict = {}
    """Extra fatrop options (class-level; for experiments)."""

    def __init__(self, track: Track, options: HorizonOptions, lateral_mps2: float, braking_mps2: float,
                 accel_mps2: Callable[[float], float] | float):
        if not isinstance(track, Track):
            raise ParameterError("track", f"must be a nearlimits.core.track.Track, got {type(track).__name__}")
        self.track = track
        if options.solver is None:
            options = dataclasses.replace(options, solver=self.default_solver)
        self.options = options
        self.n_steps = options.n_steps
        self.viability_limits = {"lateral_mps2": float(lateral_mps2), "braking_mps2": float(braking_mps2)}
        self._v_viable = viability_speed_profile(track, lateral_mps2, braking_mps2, accel_mps2, options.v_max_mps)
        self.n_solves = 0
        self.n_failures = 0
        self.n_truncated = 0
        self.n_rescued = 0
        """Replans where fatrop failed and IPOPT was run from the same guess."""
        self.total_iterations = 0
        self.last_iterations = 0
        self.last_status = ""
        self.last_controls: np.ndarray | None = None
        """Controls of the last returned plan, (N, nu): (a_x, a_y, a_psi) or (a, delta)."""
        self._prev: tuple[np.ndarray, np.ndarray] | None = None  # (X (N+1, nx) absolute s, U (N, nu))
        # one NLP without obstacle slots (no obstacle in reach) and one with a slot per given
        # obstacle (up to max_obstacles), each built on first need; a slot-free NLP needs about 3x
        # fewer IPOPT iterations than one full of unused slots
        self._variants: dict[int, dict] = {}
        self._build_time_s = 0.0  # NLP builds (and compiles), s: not charged to a solve's budget
        self._sides: dict[tuple, float] = {}
        self._M = -1
        self._select(0)

    _VARIANT_FIELDS = ("_nlp_sizes", "_lbw", "_ubw", "_lbg", "_ubg", "_ix", "_iu", "_iup0", "_g_rate0", "_solver", "_solver_cold",
                       "_solver_relin", "_solver_rescue", "compiled")

    def _select(self, M: int) -> None:
        if M == self._M:
            return
        if M not in self._variants:
            self._M_building = M
            t0 = time.perf_counter()
            self._build(M)
            self._build_time_s += time.perf_counter() - t0
            self._variants[M] = {k: getattr(self, k) for k in self._VARIANT_FIELDS}
        for k, v in self._variants[M].items():
            setattr(self, k, v)
        self._M = M
        self._lam_g = None  # multipliers do not carry over between NLPs of different sizes
        self._lam_x = None

    # --- NLP construction ----------------------------------------------------------------------
    def _build(self, M: int) -> None:
        """Build the NLP for M obstacle slots, in the staged form fatrop needs (see module doc).

        Stage k (k < N) holds the state z_k = (x_k, u_{k-1}) (the previous control is a state so
        that the control-rate terms stay inside one stage) and the controls (u_k, e_k, eo_k, ev_k)
        (control and the three slacks); stage N holds x_N and its slacks. Constraint rows come in
        stage order: the gap-closing rows z_{k+1} - F(z_k, controls_k) = 0, then the constraints of
        stage k, which depend on stage k's variables only.
        """
        N, nx, nu, o = self.n_steps, self.nx, self.nu, self.options
        h = o.step_s
        X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
        UP = [ca.SX.sym(f"up{k}", nu) for k in range(N)]  # the previous stage's control
        U = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
        E = [ca.SX.sym(f"e{k}") for k in range(N + 1)]  # track / soft-state slack
        EO = [ca.SX.sym(f"eo{k}") for k in range(N + 1)]  # obstacle slack
        EV = [ca.SX.sym(f"ev{k}") for k in range(N + 1)]  # viability (speed) slack, m/s
        # local track model per node k (see _track_params): rows s_ref, kappa0, kappa1, wl0, wl1,
        # wr0, wr1, vmax0, vmax1; each quantity is q0 + q1 (s - s_ref) around the guess
        P_trk = ca.SX.sym("trk", 9, N + 1)

        def lin(k, row, s):
            return P_trk[row, k] + P_trk[row + 1, k] * (s - P_trk[0, k])
        P_obs = ca.SX.sym("obs", 6, M)  # rows: s_o, n_o, semi-axis along s (scaled), semi-axis n, active, side

        f = lambda x, u, k: self._rhs(x, u, lin(k, 1, x[0]))  # noqa: E731

        w, lbw, ubw = [], [], []
        g, lbg, ubg = [], [], []
        ng_stage = []
        self._g_rate0 = None
        xlb, xub = self._state_bounds()
        ulb, uub = self._control_bounds()
        pen = o.track_penalty
        J = -(X[N][0] - X[0][0]) / (self._progress_scale_mps * o.horizon_s)
        ix, iu, iup = [], [], []

        def add_var(sym, lo, hi, index_list=None):
            start = len(lbw)  # one bound per scalar variable so far
            w.append(sym)
            lbw.extend(lo)
            ubw.extend(hi)
            if index_list is not None:
                index_list.append(np.arange(start, start + int(sym.numel())))

        def add_con(expr, lo, hi):
            g.append(expr)
            m = int(ca.SX(expr).numel())
            lbg.extend([lo] * m if np.isscalar(lo) else lo)
            ubg.extend([hi] * m if np.isscalar(hi) else hi)
            return m

        for k in range(N + 1):
            add_var(X[k], xlb, xub, ix)
            if k < N:
                add_var(UP[k], ulb, uub, iup)
                add_var(U[k], ulb, uub, iu)
            add_var(ca.vertcat(E[k], EO[k], EV[k]), [0.0] * 3, [ca.inf] * 3)
            # the viability slack is 10x cheaper than the track's: from a state already above the
            # profile, an equal weight made the solver trade 0.5 m of track for 0.5 m/s of excess speed
            J += pen * (E[k] + E[k] ** 2) + pen * (EO[k] + EO[k] ** 2) + VIABILITY_WEIGHT * pen * (EV[k] + EV[k] ** 2)
            x_next = rk4(f, X[k], U[k], k, h) if k < N else None
            if k < N:  # gap-closing rows first
                nxt = ca.vertcat(X[k + 1], UP[k + 1]) - ca.vertcat(x_next, U[k]) if k + 1 < N else X[k + 1] - x_next
                add_con(nxt, 0.0, 0.0)
            rows = 0
            if k > 0:
                s_k, n_k, xi_k = X[k][0], X[k][1], X[k][2]
                if o.footprint_front_m == 0.0 and o.footprint_rear_m == 0.0:
                    corners = [(n_k + o.half_width_m, n_k - o.half_width_m)]
                else:
                    y = o.half_width_m * ca.cos(xi_k)
                    corners = [(n_k + x * ca.sin(xi_k) + y, n_k + x * ca.sin(xi_k) - y)
                               for x in (o.footprint_front_m, -o.footprint_rear_m)]
                for left_edge, right_edge in corners:
                    rows += add_con(left_edge - lin(k, 3, s_k) - E[k], -ca.inf, 0.0)
                    rows += add_con(-lin(k, 5, s_k) - right_edge - E[k], -ca.inf, 0.0)
                for expr, lo, hi in self._soft_state_constraints(X[k]):
                    rows += add_con(expr - E[k], lo, hi)
                if o.viability or k == N:
                    # viability: from here the corners ahead can still be taken (soft, own slack)
                    rows += add_con(self._speed(X[k]) - lin(k, 7, s_k) - EV[k], -ca.inf, 0.0)
            if k < N and M > 0:
                # obstacles: at points from this node to the next (nodes are up to 15 m apart at
                # speed), on the line towards the model's prediction of the next node (which is the
                # next node once the gap-closing rows hold)
                for frac in np.arange(1, o.obstacle_substeps + 1) / o.obstacle_substeps:
                    s_q = X[k][0] + frac * (x_next[0] - X[k][0])
                    n_q = X[k][1] + frac * (x_next[1] - X[k][1])
                    for j in range(M):
                        xq = (s_q - P_obs[0, j]) / (SIDE_BUMP_WIDTH * P_obs[2, j])
                        clearance = P_obs[5, j] * (n_q - P_obs[1, j]) - P_obs[3, j] * (1.0 - xq**4)
                        # an unused slot (active = 0) reads 1 + eo >= 0: never active, not degenerate
                        rows += add_con(P_obs[4, j] * (clearance - 1.0) + 1.0 + EO[k], 0.0, ca.inf)
            if k < N:
                for expr, lo, hi in self._stage_constraints(X[k], U[k]):
                    rows += add_con(expr, lo, hi)
                du = U[k] - UP[k]
                J += sum(wt * du[i] ** 2 for i, wt in enumerate(self._rate_weights))
                rate = self._rate_constraints(du)
                if k == 0 and rate:
                    self._g_rate0 = (len(lbg), len(rate))
                for expr, lo, hi in rate:
                    rows += add_con(expr, lo, hi)
            ng_stage.append(rows)
        wv = ca.vertcat(*w)
        gv = ca.vertcat(*g)
        pv = ca.vertcat(ca.vec(P_trk), ca.vec(P_obs))
        self._nlp_sizes = (int(wv.numel()), int(gv.numel()), int(pv.numel()))
        self._lbw = np.array(lbw, dtype=float)
        self._ubw = np.array(ubw, dtype=float)
        self._lbg = np.array(lbg, dtype=float)
        self._ubg = np.array(ubg, dtype=float)
        self._ix, self._iu, self._iup0 = ix, iu, iup[0]
        structure = {"N": N, "nx": [nx + nu] * N + [nx], "nu": [nu + 3] * N + [3], "ng": ng_stage}
        nlp = {"x": wv, "p": pv, "f": J, "g": gv}
        self._solver, self._solver_cold, self._solver_relin, self._solver_rescue = self._make_solvers(nlp, structure)

    def _ipopt_options(self) -> dict:
        return {
            "print_time": False,
            "error_on_fail": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": self.options.max_iter,
                "max_wall_time": self.options.max_solve_time_s,
                # measured on 40 Spielberg replans: no gradient scaling and tol 1e-4 halve the
                # iterations (295 -> 162) and reach the same progress as tighter settings
                "nlp_scaling_method": "none",
                "tol": 1e-4,
                "acceptable_tol": 1e-3,
                "acceptable_iter": 3,
                "mu_strategy": "adaptive",
                "warm_start_init_point": "yes",
                "warm_start_bound_push": 1e-6,
                "warm_start_mult_bound_push": 1e-6,
                "linear_solver": "mumps",
                **self.ipopt_overrides,
            },
        }

    def _make_solvers(self, nlp: dict, structure: dict):
        """(warm, cold, re-linearisation, rescue) solvers of one NLP; compiled C when possible.

        fatrop: warm = re-linearisation = small initial barrier (the guess is the shifted previous
        plan), cold = fatrop's defaults, rescue = IPOPT from the guess (fatrop, which takes no
        multipliers, fails on ~1 % of replans where IPOPT converges). IPOPT: warm starts from the
        previous multipliers; no rescue.
        """
        name = f"mpc_{self.name}_{self._M_building}"
        ipopt = self._ipopt_options()
        # a cold start (no multipliers) needs IPOPT's usual interior initialisation; a
        # re-linearisation pass (warm, usually a few iterations) gets what is left of the budget
        ipopt_cold = {**ipopt, "ipopt": {k: v for k, v in ipopt["ipopt"].items() if not k.startswith("warm_start")}}
        ipopt_relin = {**ipopt, "ipopt": {**ipopt["ipopt"], "max_wall_time": RELIN_SHARE * self.options.max_solve_time_s}}
        if self.options.solver == "fatrop":
            base = {"print_time": False, "error_on_fail": False, "structure_detection": "manual", **structure}
            fat = {"print_level": 0, "tolerance": 1e-4, "tol_acceptable": 1e-3, "acceptable_iter": 2,
                   "max_iter": self.options.fatrop_max_iter}
            warm = {**base, "fatrop": {**fat, **FATROP_WARM_OPTIONS, **self.fatrop_overrides}}
            cold = {**base, "fatrop": {**fat, **self.fatrop_overrides}}
            rescue = {**ipopt, "ipopt": {**ipopt["ipopt"], "max_wall_time": RESCUE_SHARE * self.options.max_solve_time_s}}
            variants = [("fatrop", warm), ("fatrop", cold), ("ipopt", rescue)]
            layout = (0, 1, 0, 2)
        else:
            variants = [("ipopt", ipopt), ("ipopt", ipopt_cold), ("ipopt", ipopt_relin)]
            layout = (0, 1, 2, None)
        solvers = None
        if self.options.codegen and _codegen.enabled():
            # one library per plugin: the generated functions do not depend on the options
            libraries = {}
            for plugin, v in variants:
                if plugin not in libraries:
                    symbolic = ca.nlpsol(f"{name}_{plugin}_sym", plugin, nlp, {**v, "expand": True})
                    libraries[plugin] = _codegen.shared_library(symbolic, name)
            if all(libraries.values()):
                solvers = [ca.nlpsol(f"{name}_{i}_c", plugin, str(libraries[plugin]), v)
                           for i, (plugin, v) in enumerate(variants)]
        self.compiled = solvers is not None
        if solvers is None:
            solvers = [ca.nlpsol(f"{name}_{i}", plugin, nlp, {**v, "expand": True}) for i, (plugin, v) in enumerate(variants)]
        return tuple(None if i is None else solvers[i] for i in layout)

    # --- per-solve data ------------------------------------------------------------------------
    def _obstacle_params(self, s_local0: float, x_guess: np.ndarray, obstacles: tuple[Obstacle, ...]) -> np.ndarray:
        """Select the NLP variant and fill its obstacle slots with the obstacles near the horizon."""
        o = self.options
        L = self.track.length_m
        reach = o.v_max_mps * o.horizon_s * 0.5 + 50.0
        near = []
        for index, ob in enumerate(obstacles):
            ds = (ob.s_m - s_local0 + 0.5 * L) % L - 0.5 * L
            if -20.0 <= ds <= max(reach, x_guess[-1, 0] - s_local0 + 20.0):
                near.append((abs(ds), index, s_local0 + ds, ob))
        M = min(len(obstacles), o.max_obstacles)
        if not near:
            M = 0
        if len(obstacles) <= M:
            # one slot per given obstacle, in the given order: the same obstacle keeps its slot (and
            # its multipliers carry over) while obstacles enter and leave the horizon
            chosen = [(index, s_o, ob) for _, index, s_o, ob in near]
        else:
            near.sort(key=lambda t: t[0])
            chosen = [(j, s_o, ob) for j, (_, _, s_o, ob) in enumerate(near[:M])]
        self._select(M)
        P = np.zeros((6, M))
        P[2:4, :] = 1.0
        for j, s_o, ob in chosen:
            metric = max(0.1, 1.0 - ob.n_m * float(self.track.curvature(ob.s_m)))
            a_s = (ob.radius_m + o.half_length_m + o.obstacle_margin_m) / metric
            a_n = ob.radius_m + o.half_width_m + o.obstacle_margin_m
            side = self._pass_side(ob, s_o, a_s, a_n, x_guess)
            P[:, j] = (s_o, ob.n_m, a_s, a_n, 1.0, side)
            self._push_guess_aside(x_guess, P[:, j], s_o)
        return P

    def _pass_side(self, ob: Obstacle, s_o: float, a_s: float, a_n: float, x_guess: np.ndarray) -> float:
        """+1 to pass on the left, -1 on the right; decided once per obstacle and then kept.

        First decision: the side the guess (the previous plan, shifted) already passes on, if it
        clears the obstacle; otherwise the side with more free width beside it.
        """
        key = (round(ob.s_m, 3), round(ob.n_m, 3), round(ob.radius_m, 3))
        if key in self._sides:
            return self._sides[key]
        near = np.abs(x_guess[1:, 0] - s_o) < a_s
        offsets = x_guess[1:, 1][near] - ob.n_m
        if near.any() and np.all(np.abs(offsets) >= a_n) and (np.all(offsets > 0) or np.all(offsets < 0)):
            side = 1.0 if offsets[0] > 0 else -1.0
        else:
            room_left = float(self.track.width_left(ob.s_m)) - (ob.n_m + a_n)
            room_right = float(self.track.width_right(ob.s_m)) + (ob.n_m - a_n)
            side = 1.0 if room_left >= room_right else -1.0
        self._sides[key] = side
        return side

    def _track_params(self, s_guess: np.ndarray) -> np.ndarray:
        """Local linear models of curvature, widths and viable speed around the guess's s.

        Curvature on interval k is the least-squares line through 9 samples over the guessed
        interval widened by a quarter on each side (it averages, rather than misses, a peak between
        nodes); widths and the viable speed v_max(s) are bounds, so they get the least-squares
        slope through 9 samples within half an interval either side of the node, shifted down to
        lie below every sample (a tangent where a width or the profile bends, e.g. where braking
        for a corner starts or at the V of v_max at an apex, would extrapolate a slope that holds
        for a few metres only: tangent widths let plans end 0.1 m past a widening edge at
        Spielberg T1, and a mean line let plans run 1.7 m/s above v_max at its apex).
        """
        tr = self.track
        N = self.n_steps
        P = np.zeros((9, N + 1))
        P[0] = s_guess
        s_next = np.append(s_guess[1:], s_guess[-1] + max(s_guess[-1] - s_guess[-2], 0.5))
        span = np.maximum(s_next - s_guess, 0.5)
        frac = np.linspace(-0.25, 1.25, 9)
        ss = s_guess[:, None] + span[:, None] * frac[None, :]  # (N+1, 9)
        kap = tr.curvature(ss)
        dx = ss - s_guess[:, None]
        mx, mk = dx.mean(axis=1), kap.mean(axis=1)
        slope = ((dx - mx[:, None]) * (kap - mk[:, None])).sum(axis=1) / ((dx - mx[:, None]) ** 2).sum(axis=1)
        P[1] = mk - slope * mx
        P[2] = slope
        half = 0.5 * np.maximum(span, 2.0)
        dv = half[:, None] * np.linspace(-1.0, 1.0, 9)[None, :]
        for row, fn in ((3, tr.width_left), (5, tr.width_right), (7, self.viable_speed)):
            q = fn(s_guess[:, None] + dv)
            slope = (dv * (q - q.mean(axis=1)[:, None])).sum(axis=1) / (dv**2).sum(axis=1)
            P[row + 1] = slope
            P[row] = (q - slope[:, None] * dv).min(axis=1)  # shifted down onto the lowest sample
        return P

    def viable_speed(self, s_m):
        """The viability profile v_max(s), m/s (periodic in s): the highest speed from which the
        corners ahead can still be taken (see :func:`viability_speed_profile`)."""
        L = self.track.length_m
        return np.interp(np.mod(s_m, L), np.append(self.track.s_m, L), np.append(self._v_viable, self._v_viable[0]))

    def _push_guess_aside(self, x_guess: np.ndarray, p: np.ndarray, s_o: float) -> None:
        """Bend the guess round an obstacle, to the side with more free width.

        A guess through the obstacle's centre sits where the clearance constraint's lateral
        gradient vanishes, and the solver then prefers braking to a stop in front of it. Points
        within 1.2 semi-axes of the obstacle (along s) are moved just outside it, with a linear
        taper over the next 1.3 semi-axes; the solver then refines the pass on that side.
        """
        s_c, n_c, a_s, a_n, _, side = p[:6]
        ds = np.abs(x_guess[:, 0] - s_c)
        weight = np.clip((2.5 * a_s - ds) / (1.3 * a_s), 0.0, 1.0)
        weight[0] = 0.0
        if not np.any(weight > 0.0):
            return
        target = n_c + side * (a_n + 0.2)
        n = x_guess[:, 1]
        needs = side * (n - target) < 0.0  # only move points that are not already past the target
        x_guess[:, 1] = np.where(needs, (1.0 - weight) * n + weight * target, n)

    def _shifted(self, state: PlannerState) -> tuple[np.ndarray, np.ndarray] | None:
        """The previous plan advanced to the current state's s (absolute s), or None."""
        if self._prev is None:
            return None
        Xp, Up = self._prev
        h = self.options.step_s
        N = self.n_steps
        t = np.arange(N + 1) * h
        sp = Xp[:, 0]
        if not (sp[0] - 5.0 <= state.s_m <= sp[-1]) or np.any(np.diff(sp) <= 0):
            return None
        tau = float(np.interp(state.s_m, sp, t))
        tq = t + tau
        Xs = np.empty_like(Xp)
        for i in range(self.nx):
            Xs[:, i] = np.interp(tq, t, Xp[:, i])
        beyond = tq > t[-1]
        # the tail is extended at the last planned speed, capped by the viability profile
        v_tail = min(self._speed_np(Xp[-1]), float(self.viable_speed(Xp[-1, 0])))
        Xs[beyond, 0] = Xp[-1, 0] + max(v_tail, 0.5) * (tq[beyond] - t[-1])
        idx = np.minimum((tq[:-1] / h).astype(int), N - 1)
        Us = Up[idx].copy()
        return Xs, Us

    def _cold_guess(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N, h = self.n_steps, self.options.step_s
        v = max(self._speed_np(x0), 1.0)
        X = np.tile(x0, (N + 1, 1)).astype(float)
        # s advances at min(current speed, v_max(s)): a guess that already slows for the corner
        # ahead keeps the local track models (fitted around the guess) near the solution
        # (above the profile, the guess brakes down to it at the viability braking rate: a guess that
        # jumps onto the profile is far from dynamically consistent, and from such a guess both
        # solvers have ended in poor local optima, sliding sideways on the soft |v_y| bound)
        speeds = np.full(N + 1, v)
        braking = self.viability_limits["braking_mps2"]
        for k in range(1, N + 1):
            floor = max(1.0, float(self.viable_speed(X[k - 1, 0])))
            speeds[k] = min(speeds[k - 1], max(floor, speeds[k - 1] - braking * h))
            X[k, 0] = X[k - 1, 0] + 0.5 * (speeds[k - 1] + speeds[k]) * h
        X[:, 2] = 0.0
        X[0] = x0
        self._cold_state_fill(X, speeds)
        U = np.tile(np.asarray(self._guess_controls, dtype=float), (N, 1))
        return X, U

    def _cold_state_fill(self, X: np.ndarray, v: np.ndarray) -> None:
        """Hook: set model-specific states of a cold guess (e.g. velocities; ``v`` per node, m/s)."""

    # --- public API ----------------------------------------------------------------------------
    def prepare(self, obstacles: tuple[Obstacle, ...] = ()) -> None:
        """Build now the NLPs that these obstacles may need (each ~0.2-0.5 s), so that no replan
        inside a real-time loop pays a build. Optional: plan() builds them on first need."""
        M = self._M
        self._select(min(len(obstacles), self.options.max_obstacles))
        self._select(max(M, 0))

    def reset(self) -> None:
        """Forget the warm start and the obstacle passing sides."""
        self._sides.clear()
        self._prev = None
        self._lam_g = None
        self._lam_x = None

    @property
    def stats(self) -> dict:
        """Counters: solves, failures, iterations (total and last), last solver status."""
        return {
            "solves": self.n_solves,
            "failures": self.n_failures,
            "truncated": self.n_truncated,
            "rescued": self.n_rescued,
            "total_iterations": self.total_iterations,
            "last_iterations": self.last_iterations,
            "last_status": self.last_status,
            "nlp_variables": self._nlp_sizes[0],
            "nlp_constraints": self._nlp_sizes[1],
        }

    def plan(self, state: PlannerState, obstacles: tuple[Obstacle, ...] = ()) -> Plan:
        """Solve from this state; on a solver failure return the shifted previous plan (success=False)."""
        t_start = time.perf_counter()
        L = self.track.length_m
        x0 = self._x0(state)
        if not np.all(np.isfinite(x0)):
            raise ParameterError("state", f"must be finite, got {state}")
        offset = float(np.floor(state.s_m / L) * L)
        shifted = self._shifted(state)
        warm = shifted is not None
        if warm:
            Xg, Ug = shifted
            fallback = (Xg.copy(), Ug.copy())
        else:
            Xg, Ug = self._cold_guess(x0)
            fallback = (Xg.copy(), Ug.copy())
        Xg = Xg.copy()
        Xg[:, 0] -= offset
        x0_local = x0.copy()
        x0_local[0] -= offset
        Xg[0] = x0_local
        built = self._build_time_s
        P_obs = self._obstacle_params(x0_local[0], Xg, tuple(obstacles))
        t_start += self._build_time_s - built  # a first-need build (see prepare()) is not solve time
        u_prev = Ug[0] if warm else np.asarray(self._guess_controls, dtype=float)

        w0 = np.zeros(self._nlp_sizes[0])
        for k in range(self.n_steps + 1):
            w0[self._ix[k]] = Xg[k]
        for k in range(self.n_steps):
            w0[self._iu[k]] = Ug[k]
            w0[self._iu[k] - self.nu] = Ug[k - 1] if k > 0 else u_prev  # the stage's previous control
        lbw, ubw = self._lbw.copy(), self._ubw.copy()
        lbw[self._ix[0]] = x0_local
        ubw[self._ix[0]] = x0_local
        u_prev = np.clip(u_prev, lbw[self._iup0], ubw[self._iup0])
        w0[self._iup0] = u_prev
        lbw[self._iup0] = u_prev
        ubw[self._iup0] = u_prev
        w0 = np.clip(w0, lbw, ubw)
        lbg, ubg = self._lbg, self._ubg
        if self._g_rate0 is not None and not warm:
            lbg, ubg = lbg.copy(), ubg.copy()
            i0, m = self._g_rate0
            lbg[i0:i0 + m] = -np.inf
            ubg[i0:i0 + m] = np.inf
        args = dict(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        args_guess = dict(args)
        solver = self._solver_cold
        if warm and self._lam_g is not None:
            args.update(lam_g0=self._lam_g, lam_x0=self._lam_x)
            solver = self._solver
        elif warm and self._solver_rescue is not None:
            solver = self._solver  # fatrop: warm from the primal guess alone
        rescued = False
        ok = False
        truncated = False
        status = "exception"
        iters = 0
        s_guess = Xg[:, 0]
        ix0 = np.array([i[0] for i in self._ix])
        try:
            # the track model is linearised around the guess's s: when the solution moved further
            # than half an interval, re-linearise around it and solve again (while time is left)
            first_plan = self._prev is None
            attempt = 0
            while attempt < 4:
                # the first IPOPT call stops at max_solve_time_s (max_wall_time); a re-linearisation
                # pass (limited to RELIN_SHARE of it) starts only while that much is left, so a replan
                # ends within the budget
                elapsed = time.perf_counter() - t_start
                if attempt > 0 and elapsed > (self.options.first_solve_time_s if first_plan
                                              else (1.0 - RELIN_SHARE) * self.options.max_solve_time_s):
                    break  # keep the last solution (its track model is a little off) rather than run late
                args["p"] = np.concatenate([self._track_params(s_guess).ravel(order="F"), P_obs.ravel(order="F")])
                sol = solver(**args)
                st = solver.stats()
                status, converged, limited = _solver_outcome(st)
                iters += int(st.get("iter_count", 0))
                wopt = np.asarray(sol["x"]).ravel()
                ok = converged and bool(np.all(np.isfinite(wopt)))
                if (not ok and first_plan and limited
                        and time.perf_counter() - t_start < self.options.first_solve_time_s):
                    # no plan yet, so nothing to fall back on: continue from the iterate
                    args.update(x0=wopt, lam_g0=np.asarray(sol["lam_g"]).ravel(), lam_x0=np.asarray(sol["lam_x"]).ravel())
                    if self._solver_rescue is not None and not rescued:
                        self.n_rescued += 1
                    solver = self._solver_rescue or self._solver
                    rescued = True
                    continue
                if (not ok and self._solver_rescue is not None and not rescued
                        and time.perf_counter() - t_start < (1.0 - RELIN_SHARE) * self.options.max_solve_time_s):
                    # fatrop failed: IPOPT from the same guess, once, within what is left of the budget
                    rescued = True
                    self.n_rescued += 1
                    args = {**args_guess}
                    if self._lam_g is not None:  # the last solution's multipliers: IPOPT warm-starts from them
                        args.update(lam_g0=self._lam_g, lam_x0=self._lam_x)
                    solver = self._solver_rescue
                    continue
                if not ok and limited and iters > 0 and self._consistent(sol, args):
                    ok = truncated = True  # out of time or iterations, but a drivable iterate
                if not ok or truncated:
                    break
                attempt += 1
                s_sol = wopt[ix0]
                span = np.maximum(np.diff(s_guess, append=s_guess[-1] + 1.0), 0.5)
                if np.all(np.abs(s_sol - s_guess) <= 0.5 * span + 0.5):
                    break
                s_guess = s_sol
                args.update(x0=wopt, lam_g0=np.asarray(sol["lam_g"]).ravel(), lam_x0=np.asarray(sol["lam_x"]).ravel())
                solver = self._solver if first_plan else self._solver_relin
        except Exception as exc:  # a solver crash must never end the run
            status = f"exception: {exc}"[:200]
            ok = False
        self.n_truncated += int(truncated)
        self.n_solves += 1
        self.last_iterations = iters
        self.total_iterations += iters
        self.last_status = status
        if ok:
            X = np.array([wopt[self._ix[k]] for k in range(self.n_steps + 1)])
            U = np.array([wopt[self._iu[k]] for k in range(self.n_steps)])
            X[:, 0] += offset
            self._prev = (X, U)
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
            self._lam_x = np.asarray(sol["lam_x"]).ravel()
        else:
            self.n_failures += 1
            X, U = fallback
            self._prev = (X, U)
            self._lam_g = None
            self._lam_x = None
        self.last_controls = U.copy()
        return self._plan_from(X, U, time.perf_counter() - t_start, ok, status)

    def _consistent(self, sol, args, tol: float = 1e-3) -> bool:
        """True when an iterate satisfies the hard constraints (dynamics, bounds) within ``tol``:
        the slacks absorb the soft ones, so such an iterate is a drivable (if suboptimal) plan."""
        g = np.asarray(sol["g"]).ravel()
        x = np.asarray(sol["x"]).ravel()
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(x))):
            return False
        viol_g = np.maximum(args["lbg"] - g, g - args["ubg"])
        viol_x = np.maximum(args["lbx"] - x, x - args["ubx"])
        return float(max(viol_g.max(initial=0.0), viol_x.max(initial=0.0))) <= tol

    def _speed_np(self, x: np.ndarray) -> float:
        return float(np.asarray(ca.DM(self._speed(ca.DM(x)))).ravel()[0])

    def _soft_state_constraints(self, x) -> list:
        return []

    def _rate_constraints(self, du) -> list:
        return []

    def _make_plan(self, X, U, ax, ay, apsi, vx, vy, r, solve_time_s, ok, status) -> Plan:
        N = self.n_steps
        return Plan(
            t_s=np.arange(N + 1) * self.options.step_s,
            s_m=X[:, 0].copy(),
            n_m=X[:, 1].copy(),
            xi_rad=X[:, 2].copy(),
            vx_mps=np.asarray(vx, dtype=float),
            vy_mps=np.asarray(vy, dtype=float),
            yaw_rate_radps=np.asarray(r, dtype=float),
            ax_mps2=np.asarray(ax, dtype=float),
            ay_mps2=np.asarray(ay, dtype=float),
            apsi_radps2=np.asarray(apsi, dtype=float),
            solve_time_s=float(solve_time_s),
            success=bool(ok),
            status=status,
        )
