"""The CasADi solvers of one planner NLP (fatrop or IPOPT, compiled C when possible) and how to
read their outcome.

Each NLP gets four solvers: warm (from the shifted previous plan), cold (no previous plan),
re-linearisation (a second pass around the first solution) and rescue (IPOPT after a failed
fatrop solve; None with IPOPT). Option choices are measured ones; see docs/planners.md.
"""

from __future__ import annotations

import casadi as ca

from . import codegen
from .options import HorizonOptions

FATROP_WARM_OPTIONS = {"mu_init": 1e-4, "bound_push": 1e-6}
"""fatrop takes no multipliers: from the shifted previous plan a small initial barrier and bound
push keep the iterates near that guess; from a cold guess they stall (fatrop's defaults there)."""
FATROP_STATUSES = {0: "Solve_Succeeded", 1: "Maximum_Iterations_Exceeded"}
"""fatrop's return flags in IPOPT's words (0 and 1 checked: 1 is what max_iter returns)."""
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
LIMIT_STATUSES = ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded")
RESCUE_SHARE = 0.6
"""Share of ``max_solve_time_s`` the IPOPT rescue of a failed fatrop solve may use."""
RELIN_SHARE = 0.4
"""Share of ``max_solve_time_s`` a re-linearisation pass may use (see ``solve_policy``)."""


def solver_outcome(stats: dict) -> tuple[str, bool, bool]:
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


def ipopt_options(options: HorizonOptions, overrides: dict | None = None) -> dict:
    """IPOPT's options for a warm-started replan (``overrides``: extra IPOPT options)."""
    return {
        "print_time": False,
        "error_on_fail": False,
        "ipopt": {
            "print_level": 0,
            "sb": "yes",
            "max_iter": options.max_iter,
            "max_wall_time": options.max_solve_time_s,
            # no gradient scaling and tol 1e-4 halve the iterations at the same progress
            "nlp_scaling_method": "none",
            "tol": 1e-4,
            # IPOPT's default: with 3 acceptable iterates a cold solve could stop at its guess
            "acceptable_tol": 1e-3,
            "acceptable_iter": 15,
            "mu_strategy": "adaptive",
            "warm_start_init_point": "yes",
            "warm_start_bound_push": 1e-6,
            "warm_start_mult_bound_push": 1e-6,
            "linear_solver": "mumps",
            **(overrides or {}),
        },
    }


def solver_variants(options: HorizonOptions, structure: dict, ipopt_overrides: dict | None = None,
                    fatrop_overrides: dict | None = None) -> tuple[list[tuple[str, dict]], tuple]:
    """([(plugin, options)], layout): the distinct solvers to build and, for (warm, cold,
    re-linearisation, rescue), the index of the one each uses (None: no rescue).

    fatrop: warm = re-linearisation = small initial barrier, cold = fatrop's defaults, rescue =
    IPOPT from the guess (fatrop fails on ~1 % of replans where IPOPT converges). IPOPT: warm
    starts from the previous multipliers; a cold start needs IPOPT's usual interior
    initialisation; a re-linearisation pass gets what is left of the budget; no rescue.
    """
    ipopt = ipopt_options(options, ipopt_overrides)
    if options.solver == "fatrop":
        base = {"print_time": False, "error_on_fail": False, "structure_detection": "manual", **structure}
        fat = {"print_level": 0, "tolerance": 1e-4, "tol_acceptable": 1e-3, "acceptable_iter": 2,
               "max_iter": options.fatrop_max_iter}
        extra = fatrop_overrides or {}
        warm = {**base, "fatrop": {**fat, **FATROP_WARM_OPTIONS, **extra}}
        cold = {**base, "fatrop": {**fat, **extra}}
        rescue = {**ipopt, "ipopt": {**ipopt["ipopt"], "max_wall_time": RESCUE_SHARE * options.max_solve_time_s}}
        return [("fatrop", warm), ("fatrop", cold), ("ipopt", rescue)], (0, 1, 0, 2)
    ipopt_cold = {**ipopt, "ipopt": {k: v for k, v in ipopt["ipopt"].items() if not k.startswith("warm_start")}}
    ipopt_relin = {**ipopt, "ipopt": {**ipopt["ipopt"], "max_wall_time": RELIN_SHARE * options.max_solve_time_s}}
    return [("ipopt", ipopt), ("ipopt", ipopt_cold), ("ipopt", ipopt_relin)], (0, 1, 2, None)


def make_solvers(nlp: dict, structure: dict, options: HorizonOptions, name: str,
                 ipopt_overrides: dict | None = None, fatrop_overrides: dict | None = None) -> tuple[tuple, bool]:
    """((warm, cold, re-linearisation, rescue) solvers of one NLP, compiled): compiled C when
    ``options.codegen`` and a C compiler allow, else CasADi's virtual machine (same results)."""
    variants, layout = solver_variants(options, structure, ipopt_overrides, fatrop_overrides)
    solvers = None
    if options.codegen and codegen.enabled():
        # one library per plugin: the generated functions do not depend on the options
        libraries = {}
        for plugin, v in variants:
            if plugin not in libraries:
                symbolic = ca.nlpsol(f"{name}_{plugin}_sym", plugin, nlp, {**v, "expand": True})
                libraries[plugin] = codegen.shared_library(symbolic, name)
        if all(libraries.values()):
            solvers = [ca.nlpsol(f"{name}_{i}_c", plugin, str(libraries[plugin]), v)
                       for i, (plugin, v) in enumerate(variants)]
    compiled = solvers is not None
    if solvers is None:
        solvers = [ca.nlpsol(f"{name}_{i}", plugin, nlp, {**v, "expand": True})
                   for i, (plugin, v) in enumerate(variants)]
    return tuple(None if i is None else solvers[i] for i in layout), compiled
