"""The paper's 9-DoF vehicle body model (Section II), the one physics model of nearlimits.

The envelope sampler, the closed-loop plant and the dashboard all integrate these equations; the
planners' simplified models (``core.planners``) are separate on purpose.

State layout (a flat array, last axis of length 14, SI units, radians)::

    0 X          ground-frame CoM position, m
    1 Y          ground-frame CoM position, m
    2 psi        yaw angle, rad (CCW positive, seen from above)
    3 vx         body-frame longitudinal CoM velocity V_x, m/s
    4 vy         body-frame lateral CoM velocity V_y, m/s (positive to the left)
    5 yaw_rate   psi_dot, rad/s
    6 roll       theta, rad (positive: right side down, i.e. right-handed about x forward)
    7 roll_rate  theta_dot, rad/s
    8 pitch      phi, rad (positive: nose down, right-handed about y left)
    9 pitch_rate phi_dot, rad/s
    10-13 omega  wheel spin rates FL, FR, RL, RR, rad/s (positive rolling forward)

Control u = (T_f, T_r, delta): torque on each front wheel and on each rear wheel (N m, signed as
in the paper: positive drives, negative brakes) and the front steering angle (rad, positive left).

Modelling choices the paper leaves open (each documented where it is made):
- Brakes: a negative torque is a brake, a friction torque that opposes the wheel's rotation and
  saturates at |T| (regularised over |omega| < 1 rad/s); it stops a wheel but never spins it
  backwards, unlike the paper's literal signed torque.
- Slip ratio: the Magic Formula's kappa = (r_w omega - V_xw) / |V_xw| (the definition the
  coefficient set was identified with), not the paper's eq. (4) disjunction.
- Wheel-spin stiffness grows as 1/V: :func:`step` sub-divides the 1 ms step so that every RK4
  sub-step stays inside the stability region (see :func:`substeps_for_speed`).
- Below ``V_STOP_MPS`` the state is frozen (the model is singular at standstill) and flagged.

The body's equations live in ``_body``, their integration in ``_integration``; this module is the
public API of both.
"""

from ._body import (
    CONTROL_NAMES,
    IOMEGA,
    IPITCH,
    IPITCHD,
    IPSI,
    IROLL,
    IROLLD,
    IVX,
    IVY,
    IX,
    IY,
    IYAW,
    STATE_NAMES,
    STATE_SIZE,
    V_MIN_MPS,
    V_STOP_MPS,
    WHEEL_NAMES,
    check_control,
    check_speeds,
    derivatives,
    initial_state,
    wheel_forces,
)
from ._integration import MAX_SUBSTEPS, rk4_step, rollout, step, step_fields, substeps_for_speed
from .vehicle import GRAVITY_MPS2

__all__ = [
    "STATE_NAMES",
    "STATE_SIZE",
    "WHEEL_NAMES",
    "CONTROL_NAMES",
    "IX",
    "IY",
    "IPSI",
    "IVX",
    "IVY",
    "IYAW",
    "IROLL",
    "IROLLD",
    "IPITCH",
    "IPITCHD",
    "IOMEGA",
    "V_MIN_MPS",
    "V_STOP_MPS",
    "MAX_SUBSTEPS",
    "wheel_forces",
    "derivatives",
    "rk4_step",
    "step",
    "step_fields",
    "substeps_for_speed",
    "initial_state",
    "check_speeds",
    "check_control",
    "rollout",
    "GRAVITY_MPS2",
]
