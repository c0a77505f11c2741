"""The receding-horizon Frenet MPC shared by the double-integrator and kinematic planners.

Every replan: a guess (the previous plan shifted to the current state, else a cold guess that
already slows for the corners ahead), the obstacles in reach and their passing sides, the NLP with
that many obstacle slots (:mod:`.nlp`, one immutable value per slot count, built on first need),
solved by the budgeted policy of :mod:`.solve_policy`, and the solution turned into a
:class:`~.base.Plan`. A failed solve returns the shifted previous plan with success=False; the
planner never raises on a solver failure. The NLP's s starts at s_0 mod L (the track's length) and
the plan is shifted back to the caller's (possibly multi-lap) s. Design notes: docs/planners.md.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import ClassVar

import casadi as ca
import numpy as np

from .._errors import ParameterError
from ..track import Track
from .base import Obstacle, Plan, PlannerState
from .nlp import StagedNLP, build_staged_nlp
from .options import HorizonOptions
from .parameters import obstacle_params, obstacle_slots, track_params
from .solve_policy import SolveCounters, SolveRequest, solve
from .viability import OffsetField, periodic_speed, profile_from, viability_speed_profile


class FrenetMPC:
    """Base class: guesses, parameters and plans around the staged NLP; a subclass supplies the model.

    Model hooks (CasADi SX, see ``nlp.FrenetModel``): ``nx``, ``nu``, ``rate_weights``,
    ``rhs(x, u, kappa)``, ``state_bounds()``, ``control_bounds()``, ``speed(x)``,
    ``n_limits``, ``limit_values()`` (the bounds that depend on mu, NLP parameters),
    ``stage_constraints(x, u, limits)``, ``soft_state_constraints(x)``, ``rate_constraints(du)``
    (lists of (expr, lb, ub)). Planner hooks: ``_x0(state)``, ``_guess_controls``, ``_cold_state_fill(X, v)``,
    ``_plan_from(X, U, solve_time_s, ok, status)``.
    """

    name = "frenet"
    nx: int
    nu: int
    rate_weights: tuple[float, ...]
    progress_scale_mps = 50.0
    """Speed that scales the progress term of the objective, m/s."""
    default_solver = "fatrop"
    """Used when HorizonOptions.solver is None."""
    ipopt_overrides: ClassVar[dict] = {}
    """Extra IPOPT options (class-level; for experiments)."""
    fatrop_overrides: ClassVar[dict] = {}
    """Extra fatrop options (class-level; for experiments)."""
    _guess_controls: tuple[float, ...]

    def __init__(self, track: Track, options: HorizonOptions, lateral_mps2: float, braking_mps2: float,
                 accel_mps2: Callable[[float], float] | float, viability="centreline",
                 drive_lateral_mps2: float = math.inf):
        if not isinstance(track, Track):
            raise ParameterError("track", f"must be a nearlimits.core.track.Track, got {type(track).__name__}")
        self.track = track
        if options.solver is None:
            options = dataclasses.replace(options, solver=self.default_solver)
        self.options = options
        self.n_steps = options.n_steps
        self.viability_limits = {"lateral_mps2": float(lateral_mps2), "braking_mps2": float(braking_mps2)}
        """Lateral and braking limits (m/s^2) of the viability profile."""
        self._v_viable, self.viability_line = profile_from(
            track, viability, self._raceline,
            lambda: viability_speed_profile(track, lateral_mps2, braking_mps2, accel_mps2, options.v_max_mps,
                                            drive_lateral_mps2))
        """v_max per track sample (m/s), and the race line it came from (None: centreline or an array)."""
        self.viability_field = None if self.viability_line is None else OffsetField(
            track, self.viability_line, self._v_viable, lateral_mps2, braking_mps2, accel_mps2, options.v_max_mps,
            drive_lateral_mps2)
        """v_max(s, n) beside the race line (:class:`.viability.OffsetField`); None for the centreline or an array."""
        self.viability_source = viability if isinstance(viability, str) else type(viability).__name__
        """"raceline", "centreline", "RaceLine" or "ndarray"."""
        self.counters = SolveCounters()
        self.last_controls: np.ndarray | None = None
        """Controls of the last returned plan, (N, nu): (a_x, a_y, a_psi) or (a, delta)."""
        self._prev: tuple[np.ndarray, np.ndarray] | None = None  # (X (N+1, nx) absolute s, U (N, nu))
        self._lam_g: np.ndarray | None = None  # the last solution's multipliers, on self._nlp
        self._lam_x: np.ndarray | None = None
        # one NLP without obstacle slots (no obstacle in reach) and one with a slot per given
        # obstacle (up to max_obstacles), each built on first need; a slot-free NLP needs about 3x
        # fewer iterations than one full of unused slots
        self._nlps: dict[int, StagedNLP] = {}
        self._build_time_s = 0.0  # NLP builds (and compiles), s: not charged to a solve's budget
        self._sides: dict[tuple, float] = {}
        self._nlp = self._staged(0)

    # --- NLPs ------------------------------------------------------------------------------------
    def _staged(self, n_slots: int) -> StagedNLP:
        """The NLP with ``n_slots`` obstacle slots, built on first need."""
        if n_slots not in self._nlps:
            nlp = build_staged_nlp(self, self.options, n_slots, self.ipopt_overrides, self.fatrop_overrides)
            self._build_time_s += nlp.build_time_s
            self._nlps[n_slots] = nlp
        return self._nlps[n_slots]

    def _use(self, n_slots: int) -> StagedNLP:
        nlp = self._staged(n_slots)
        if nlp is not self._nlp:
            self._nlp = nlp
            self._lam_g = None  # multipliers do not carry over between NLPs of different sizes
            self._lam_x = None
        return nlp

    @property
    def compiled(self) -> bool:
        """Whether the NLP in use (with or without obstacle slots) evaluates compiled C."""
        return self._nlp.compiled

    # --- guesses ---------------------------------------------------------------------------------
    def _shifted(self, state: PlannerState) -> tuple[np.ndarray, np.ndarray] | None:
        """The previous plan advanced to the current state's s (absolute s), or None. The planner
        is told no clock: the time elapsed is found by locating the state's s on the previous plan,
        and the tail is extended at the last planned speed."""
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
        """A guess with no previous plan: s advances at min(current speed, v_max(s)), braking down
        to the profile at the viability braking rate (a guess that slows for the corner ahead keeps
        the local track models near the solution; one that jumps onto the profile is far from
        dynamically consistent and led both solvers to poor local optima)."""
        N, h = self.n_steps, self.options.step_s
        v = max(self._speed_np(x0), 1.0)
        X = np.tile(x0, (N + 1, 1)).astype(float)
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

    def _raceline(self):
        """Hook: the minimum-curvature race line with this planner's speed profile (a RaceLine)."""
        raise ParameterError("viability", f"the {self.name} planner has no race-line profile; use 'centreline'")

    def _cold_state_fill(self, X: np.ndarray, v: np.ndarray) -> None:
        """Hook: set model-specific states of a cold guess (e.g. velocities; ``v`` per node, m/s)."""

    def _speed_np(self, x: np.ndarray) -> float:
        return float(np.asarray(ca.DM(self.speed(ca.DM(x)))).ravel()[0])

    def viable_speed(self, s_m):
        """The viability profile v_max(s), m/s (periodic in s): the highest speed from which the
        corners ahead can still be taken (see :func:`.viability.viability_speed_profile`)."""
        return periodic_speed(self.track, self._v_viable, s_m)

    # --- public API ------------------------------------------------------------------------------
    def prepare(self, obstacles: tuple[Obstacle, ...] = ()) -> None:
        """Build now the NLP that these obstacles may need (each ~0.2-0.5 s), so that no replan
        inside a real-time loop pays a build. Optional: plan() builds it on first need."""
        self._staged(min(len(obstacles), self.options.max_obstacles))

    def reset(self) -> None:
        """Forget the warm start and the obstacle passing sides."""
        self._sides.clear()
        self._prev = None
        self._lam_g = None
        self._lam_x = None

    def plan(self, state: PlannerState, obstacles: tuple[Obstacle, ...] = ()) -> Plan:
        """Solve from this state; on a solver failure return the shifted previous plan (success=False)."""
        t_start = time.perf_counter()
        x0 = self._x0(state)
        if not np.all(np.isfinite(x0)):
            raise ParameterError("state", f"must be finite, got {state}")
        offset = float(np.floor(state.s_m / self.track.length_m) * self.track.length_m)
        shifted = self._shifted(state)
        warm = shifted is not None
        Xg, Ug = shifted if warm else self._cold_guess(x0)
        fallback = (Xg.copy(), Ug.copy())
        Xg = Xg.copy()
        Xg[:, 0] -= offset
        x0_local = x0.copy()
        x0_local[0] -= offset
        Xg[0] = x0_local
        built = self._build_time_s
        n_slots, chosen = obstacle_slots(self.track, self.options, x0_local[0], Xg, tuple(obstacles))
        nlp = self._use(n_slots)
        P_obs = obstacle_params(self.track, self.options, n_slots, chosen, Xg, self._sides)
        t_start += self._build_time_s - built  # a first-need build (see prepare()) is not solve time
        u_prev = Ug[0] if warm else np.asarray(self._guess_controls, dtype=float)
        p_obs = P_obs.ravel(order="F")
        n_guess = Xg[:, 1].copy()
        request = SolveRequest(
            args=nlp.start(x0_local, u_prev, Xg, Ug, warm), s_guess=Xg[:, 0],
            params=lambda s: np.concatenate([track_params(self.track, self.viable_speed, s, n_guess,
                                                          self.viability_field).ravel(order="F"), p_obs,
                                             self.limit_values()]),
            lam_g=self._lam_g, lam_x=self._lam_x, warm=warm, first_plan=self._prev is None,
            max_solve_time_s=self.options.max_solve_time_s, first_solve_time_s=self.options.first_solve_time_s,
            t_start=t_start,
        )
        outcome = solve(nlp, request)
        self.counters.record(outcome)
        if outcome.ok:
            X, U = nlp.states(outcome.w), nlp.controls(outcome.w)
            X[:, 0] += offset
        else:
            X, U = fallback
        self._prev = (X, U)
        self._lam_g, self._lam_x = outcome.lam_g, outcome.lam_x
        self.last_controls = U.copy()
        return self._plan_from(X, U, time.perf_counter() - t_start, outcome.ok, outcome.status)

    # --- counters (read by the closed loop, benchmarks and tests) ---------------------------------
    n_solves = property(lambda self: self.counters.solves, doc="Replans solved (or attempted).")
    n_failures = property(lambda self: self.counters.failures, doc="Replans that returned the fallback plan.")
    n_truncated = property(lambda self: self.counters.truncated, doc="Replans that used a truncated iterate.")
    n_rescued = property(lambda self: self.counters.rescued,
                         doc="Replans where fatrop failed and IPOPT was run from the same guess.")
    total_iterations = property(lambda self: self.counters.total_iterations, doc="Solver iterations, all replans.")
    last_iterations = property(lambda self: self.counters.last_iterations, doc="Solver iterations, last replan.")
    last_status = property(lambda self: self.counters.last_status, doc="Solver status of the last replan.")

    @property
    def stats(self) -> dict:
        """Counters: solves, failures, iterations (total and last), last solver status, NLP size."""
        c = self.counters
        return {
            "solves": c.solves,
            "failures": c.failures,
            "truncated": c.truncated,
            "rescued": c.rescued,
            "total_iterations": c.total_iterations,
            "last_iterations": c.last_iterations,
            "last_status": c.last_status,
            "nlp_variables": self._nlp.sizes[0],
            "nlp_constraints": self._nlp.sizes[1],
        }

    # --- model hooks with defaults ----------------------------------------------------------------
    def soft_state_constraints(self, x) -> list:
        """Soft state bounds [(expr, lb, ub)] (they share the track slack)."""
        return []

    def rate_constraints(self, du) -> list:
        """Bounds [(expr, lb, ub)] on control changes du = u_k - u_{k-1}."""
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
