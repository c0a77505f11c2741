"""What every planner consumes and produces (the closed loop depends only on this).

Planners use their own simplified models (constrained double integrator, kinematic bicycle); they
never call the 9-DoF model. All quantities SI; Frenet coordinates relative to the track centreline:
s (arc length along the centreline, m), n (lateral offset, positive to the left, m), and the
heading error xi = psi - theta_track(s) (rad).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np


@dataclasses.dataclass(frozen=True)
class Obstacle:
    """A static disc obstacle placed on the track."""

    s_m: float
    """Arc length of its centre along the centreline, m."""
    n_m: float
    """Lateral offset of its centre (left positive), m."""
    radius_m: float
    """Radius, m (the planner adds the car's half-width)."""


@dataclasses.dataclass(frozen=True)
class PlannerState:
    """The plant's state as a planner sees it (Frenet pose plus body-frame velocities)."""

    s_m: float
    """Arc length along the centreline, m (may exceed the lap length: laps accumulate)."""
    n_m: float
    """Lateral offset from the centreline, left positive, m."""
    xi_rad: float
    """Heading relative to the centreline tangent, rad."""
    vx_mps: float
    """Body-frame longitudinal velocity, m/s."""
    vy_mps: float
    """Body-frame lateral velocity, m/s."""
    yaw_rate_radps: float
    """Yaw rate, rad/s."""
    course_rate_radps: float | None = None
    """Turn rate of the velocity vector (yaw rate plus the side-slip's rate), rad/s; None: unknown."""


@dataclasses.dataclass(frozen=True)
class Plan:
    """A planned trajectory on the horizon's grid t_s[0] = 0 ... t_s[N] (arrays of length N+1).

    ``ax_mps2``/``ay_mps2`` are the planned physical CoM accelerations in the body frame
    (a_x = v_x_dot - psi_dot v_y, a_y = v_y_dot + psi_dot v_x) and ``apsi_radps2`` the yaw
    acceleration: length N (one per interval), what the tracking controller feeds forward.
    """

    t_s: np.ndarray
    s_m: np.ndarray
    n_m: np.ndarray
    xi_rad: np.ndarray
    vx_mps: np.ndarray
    vy_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    apsi_radps2: np.ndarray
    solve_time_s: float
    """Wall-clock time of the solve, s."""
    success: bool
    """False when the solver failed and this is the shifted previous plan (a fallback)."""
    status: str = ""
    """Solver's return status."""


class Planner(Protocol):
    """A receding-horizon planner over a track."""

    name: str

    def plan(self, state: PlannerState, obstacles: tuple[Obstacle, ...] = ()) -> Plan:
        """Solve from this state; never raises on a solver failure (returns success=False)."""
        ...

    def reset(self) -> None:
        """Forget the warm start."""
        ...
