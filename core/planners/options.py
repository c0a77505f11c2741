"""Options common to both Frenet MPC planners: horizon, car footprint, obstacles, solver, budget.

Why the defaults are what they are (solver choice, budgets, margins): ``docs/planners.md``.
"""

from __future__ import annotations

import dataclasses

from .._errors import ParameterError, check_number

SOLVERS = ("fatrop", "ipopt")
"""NLP solvers a planner can use (``HorizonOptions.solver``)."""
TRACK_MARGIN_M = 0.15
"""Added to the footprint's half-width (tire outer edges) by planners built with a vehicle, m:
the track limits hold at the nodes only, and between nodes (up to 12 m apart) the path bulges
past them (0.05 m was too little, see docs/planners.md)."""


@dataclasses.dataclass(frozen=True)
class HorizonOptions:
    """Options common to both planners (all SI)."""

    horizon_s: float = 3.0
    """Horizon length, s (a whole number of steps)."""
    step_s: float = 0.2
    """Interval between nodes, s."""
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
    edge_tightening_mps: float = 0.2
    edge_tightening_max_m: float = 0.3
    """Track-limit tightening with prediction time: node k keeps min(rate t_k, cap) m more than
    ``half_width_m`` from each edge (m/s, m; 0 at the start node, so the car may still use the
    full width it is already at). A prediction's lateral error grows with its time ahead, and a
    plan that grazes an edge 1-2 s ahead leaves no room for it: each replan then starts a few cm
    further out than the last one predicted, at saturated lateral grip, and the car touches the
    edge (measured on wet corner exits: ~0.13 m/s of outward drift per replan). A margin that
    shrinks as the node comes closer absorbs that error one replan at a time, the constraint
    tightening of robust MPC. 0 and 0: the plain constraint (docs/near-limit-laps.md)."""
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
    """Iteration limit per fatrop call, standing in for the wall-clock limit fatrop lacks (40
    iterations of the compiled 2DI NLP take ~8-10 ms); a solve that needs more is handed to IPOPT
    (the rescue, see ``solve_policy``)."""
    max_solve_time_s: float = 0.08
    """Wall-clock budget of one replan, s, below the 0.1 s replanning period (how it is shared
    between the first solve, the rescue and re-linearisation: ``solve_policy``). A solve that runs
    out of time or iterations returns its last iterate if that is dynamically consistent and inside
    its hard bounds (counted in ``stats['truncated']``), else the shifted previous plan (a failure)."""
    first_solve_time_s: float = 2.0
    """Wall-clock limit of a solve with no previous plan to fall back on (the first, or after
    reset()), s: the solver is restarted from its iterate and re-linearised while this lasts."""
    viability_every_node: bool = True
    """Bound v <= v_max(s) (the viability profile) at every node, softly; False: last node only.
    (Where v_max(s) comes from is the planners' ``viability`` argument.)"""
    v_max_mps: float = 90.0
    """Upper bound on the planned speed, m/s (also caps the viability profile)."""
    solver: str | None = None
    """NLP solver: "fatrop" (structure-exploiting interior point) or "ipopt"; None: the planner's
    ``default_solver`` (fatrop for the 2DI, IPOPT for the kinematic bicycle, on whose NLP fatrop's
    restoration phase ran away; see docs/planners.md)."""
    codegen: bool = True
    """Compile the NLP's functions to C (cached on disk, see ``codegen``); False, no C compiler or
    ``NEARLIMITS_CODEGEN=0``: CasADi's virtual machine (same results, ~2x slower solves)."""

    def __post_init__(self) -> None:
        check_number("horizon_s", self.horizon_s, 0.4, 20.0, "s")
        check_number("step_s", self.step_s, 0.01, 1.0, "s")
        n = self.horizon_s / self.step_s
        if abs(n - round(n)) > 1e-6 or round(n) < 2 or round(n) > 200:
            raise ParameterError("horizon_s",
                                 f"must be 2 to 200 whole steps of step_s ({self.step_s} s), got {self.horizon_s} s")
        check_number("half_width_m", self.half_width_m, 0.0, 3.0, "m")
        check_number("edge_tightening_mps", self.edge_tightening_mps, 0.0, 5.0, "m/s")
        check_number("edge_tightening_max_m", self.edge_tightening_max_m, 0.0, 2.0, "m")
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
        """Number of intervals N = horizon_s / step_s."""
        return round(self.horizon_s / self.step_s)
