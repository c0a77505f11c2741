"""Receding-horizon planners in Frenet coordinates (CasADi): the paper's constrained double
integrator ("2di") and the kinematic bicycle baseline ("kinematic").

Both implement :class:`nearlimits.core.planners.base.Planner`; build one with :func:`make_planner`.
The shared machinery: ``frenet_mpc`` (the MPC), ``nlp`` (the staged NLP), ``solve_policy`` (the
budgeted solve), ``viability`` (the speed bound); design notes in docs/planners.md.
"""

from __future__ import annotations

from .._errors import ParameterError
from ..vehicle import berline
from .base import Obstacle, Plan, Planner, PlannerState
from .double_integrator import DoubleIntegratorPlanner
from .kinematic import KinematicBicyclePlanner
from .viability import VIABILITY_SOURCES

PLANNER_NAMES = ("2di", "kinematic")


def make_planner(name: str, track, vehicle=None, approximation=None, **options) -> Planner:
    """A planner by name: "2di" (constrained double integrator, uses ``approximation``, the
    paper's constants when None) or "kinematic" (kinematic bicycle, uses ``vehicle``, the berline
    when None). ``options`` go to the planner's constructor (horizon_s, step_s, max_iter, ...),
    among them ``mu`` (road friction: approximation, braking and speed bound) and ``viability``
    ("centreline" (default), "raceline", a RaceLine or an array of m/s per track sample; why the
    default: docs/near-limit-laps.md)."""
    if name == "2di":
        return DoubleIntegratorPlanner(track, approximation=approximation, vehicle=vehicle, **options)
    if name == "kinematic":
        if vehicle is None:
            vehicle = berline()
        return KinematicBicyclePlanner(track, vehicle, **options)
    raise ParameterError("planner", f"unknown planner {name!r}; allowed values: {', '.join(PLANNER_NAMES)}")


__all__ = [
    "PLANNER_NAMES",
    "VIABILITY_SOURCES",
    "DoubleIntegratorPlanner",
    "KinematicBicyclePlanner",
    "Obstacle",
    "Plan",
    "Planner",
    "PlannerState",
    "make_planner",
]
