"""How one replan solves its NLP within a wall-clock budget: :func:`solve` (one replan) and
:class:`SolveCounters` (what happened over a run).

The policy, in order of precedence after each solver call:
1. no previous plan (nothing to fall back on) and stopped by a limit: continue from the iterate
   (on IPOPT, the rescue solver of a fatrop NLP) while ``first_solve_time_s`` lasts;
2. a failed fatrop solve is handed once to IPOPT from the same guess, warm from the last
   solution's multipliers, while (1 - RELIN_SHARE) of ``max_solve_time_s`` is left (the rescue);
3. stopped by a limit, but the iterate satisfies the dynamics and hard bounds within 1e-3 (the
   slacks absorb the soft constraints): a drivable if suboptimal plan (truncated);
4. converged: the track models were fitted around the guess's s; when the solution's s moved more
   than half an interval from it, re-fit around the solution and solve again (at most 4 passes),
   a pass starting only while RELIN_SHARE of the budget is left, so that a replan ends in time.
Why these numbers: docs/planners.md.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from .nlp import StagedNLP
from .solvers import RELIN_SHARE, solver_outcome

MAX_PASSES = 4
"""Most linearisation passes (solves around successive guesses of s) of one replan."""
CONSISTENCY_TOL = 1e-3
"""Largest violation of a hard constraint (dynamics, bounds) a truncated iterate may have."""


@dataclasses.dataclass(frozen=True)
class SolveRequest:
    """What one replan hands the policy."""

    args: dict
    """Solver arguments x0, lbx, ubx, lbg, ubg (``StagedNLP.start``)."""
    s_guess: np.ndarray
    """The guess's s at each node (NLP lap), m: the track models are fitted around it."""
    params: Callable[[np.ndarray], np.ndarray]
    """The NLP's parameter vector for track models fitted around a given s per node."""
    lam_g: np.ndarray | None
    lam_x: np.ndarray | None
    """The last solution's multipliers on this NLP, or None."""
    warm: bool
    """The guess is the shifted previous plan."""
    first_plan: bool
    """No previous plan to fall back on (the first solve, or after a reset)."""
    max_solve_time_s: float
    first_solve_time_s: float
    t_start: float
    """``time.perf_counter()`` when the replan's clock started, s."""


@dataclasses.dataclass(frozen=True)
class SolveOutcome:
    """What one replan's solve gave."""

    ok: bool
    """A usable solution (converged, or truncated but consistent)."""
    truncated: bool
    rescued: bool
    """IPOPT ran after a failed fatrop solve."""
    status: str
    iterations: int
    w: np.ndarray | None
    lam_g: np.ndarray | None
    lam_x: np.ndarray | None


def _ravel(x) -> np.ndarray:
    return np.asarray(x).ravel()


def consistent(sol: dict, args: dict, tol: float = CONSISTENCY_TOL) -> bool:
    """True when an iterate satisfies the hard constraints (dynamics, bounds) within ``tol``:
    the slacks absorb the soft ones, so such an iterate is a drivable (if suboptimal) plan."""
    g, x = _ravel(sol["g"]), _ravel(sol["x"])
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(x))):
        return False
    viol_g = np.maximum(args["lbg"] - g, g - args["ubg"])
    viol_x = np.maximum(args["lbx"] - x, x - args["ubx"])
    return float(max(viol_g.max(initial=0.0), viol_x.max(initial=0.0))) <= tol


def _settled(s_sol: np.ndarray, s_guess: np.ndarray) -> bool:
    """The solution's s lies within half an interval (+ 0.5 m) of the guess the models were fitted on."""
    span = np.maximum(np.diff(s_guess, append=s_guess[-1] + 1.0), 0.5)
    return bool(np.all(np.abs(s_sol - s_guess) <= 0.5 * span + 0.5))


def solve(nlp: StagedNLP, req: SolveRequest) -> SolveOutcome:
    """Solve one replan's NLP by the policy of the module doc (the loop's branches are its numbered
    steps); never raises on a solver error (a crash is a failed outcome whose status says why)."""
    def elapsed() -> float:
        return time.perf_counter() - req.t_start

    relin_start_s = req.first_solve_time_s if req.first_plan else (1.0 - RELIN_SHARE) * req.max_solve_time_s
    args = dict(req.args)
    solver = nlp.solver_cold
    if req.warm and req.lam_g is not None:
        args.update(lam_g0=req.lam_g, lam_x0=req.lam_x)
        solver = nlp.solver_warm
    elif req.warm and nlp.solver_rescue is not None:
        solver = nlp.solver_warm  # fatrop: warm from the primal guess alone
    retried = ok = truncated = False
    status, iters, s_guess, sol, w = "exception", 0, req.s_guess, None, None
    try:
        attempt = 0
        while attempt < MAX_PASSES:
            if attempt > 0 and elapsed() > relin_start_s:
                break  # keep the last solution (its track model is a little off) rather than run late
            args["p"] = req.params(s_guess)
            sol = solver(**args)
            stats = solver.stats()
            status, converged, limited = solver_outcome(stats)
            iters += int(stats.get("iter_count", 0))
            w = _ravel(sol["x"])
            ok = converged and bool(np.all(np.isfinite(w)))
            if not ok and req.first_plan and limited and elapsed() < req.first_solve_time_s:
                # 1. no plan yet, so nothing to fall back on: continue from the iterate
                args.update(x0=w, lam_g0=_ravel(sol["lam_g"]), lam_x0=_ravel(sol["lam_x"]))
                solver = nlp.solver_rescue or nlp.solver_warm
                retried = True
                continue
            if (not ok and nlp.solver_rescue is not None and not retried
                    and elapsed() < (1.0 - RELIN_SHARE) * req.max_solve_time_s):
                # 2. fatrop failed: IPOPT from the same guess, once, within what is left of the budget
                retried = True
                args = dict(req.args)
                if req.lam_g is not None:
                    args.update(lam_g0=req.lam_g, lam_x0=req.lam_x)
                solver = nlp.solver_rescue
                continue
            if not ok and limited and iters > 0 and consistent(sol, args):
                ok = truncated = True  # 3. out of time or iterations, but a drivable iterate
            if not ok or truncated:
                break
            attempt += 1
            s_sol = w[nlp.s_index]
            if _settled(s_sol, s_guess):
                break
            # 4. re-linearise around the solution and solve again
            s_guess = s_sol
            args.update(x0=w, lam_g0=_ravel(sol["lam_g"]), lam_x0=_ravel(sol["lam_x"]))
            solver = nlp.solver_warm if req.first_plan else nlp.solver_relin
    except Exception as exc:  # noqa: BLE001 -- a solver crash must never end the run
        status = f"exception: {exc}"[:200]
        ok = False
    return SolveOutcome(
        ok=ok, truncated=truncated, rescued=retried and nlp.solver_rescue is not None, status=status,
        iterations=iters, w=w if ok else None,
        lam_g=_ravel(sol["lam_g"]) if ok else None, lam_x=_ravel(sol["lam_x"]) if ok else None,
    )


@dataclasses.dataclass
class SolveCounters:
    """Counts over a planner's run: solves, failures (the fallback plan was returned), truncated
    solves, rescued solves, iterations."""

    solves: int = 0
    failures: int = 0
    truncated: int = 0
    rescued: int = 0
    total_iterations: int = 0
    last_iterations: int = 0
    last_status: str = ""

    def record(self, outcome: SolveOutcome) -> None:
        """Count one replan's outcome."""
        self.solves += 1
        self.failures += int(not outcome.ok)
        self.truncated += int(outcome.truncated)
        self.rescued += int(outcome.rescued)
        self.total_iterations += outcome.iterations
        self.last_iterations = outcome.iterations
        self.last_status = outcome.status
