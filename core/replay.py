"""The replay of a closed-loop run (``DriveResult.replay``): a JSON-able dict the viewer and the API read.

Keys: ``track``, ``planner``, ``dt_s`` (sample spacing, s), the plant's trajectory sampled every
``dt_s`` (``t_s``; ``X``, ``Y``, ``psi``, ``vx``, ``vy``, ``yaw_rate``, ``roll``; the controls
``steer_rad``, ``torque_front_nm``, ``torque_rear_nm``; units in ``units``), ``plans`` (every usable
plan: ``t0_s`` it was planned from, ``active_from_s`` it took over, its nodes' ``X``, ``Y`` and
``vx``, ``success``) and ``obstacles`` (each obstacle's fields plus its ground ``X``, ``Y``).
"""

from __future__ import annotations

import dataclasses

from .drive_loop import DT_S, DriveConfig, LoopState, PlanRecord, Recording
from .model import IPSI, IROLL, IVX, IVY, IX, IY, IYAW

UNITS = {
    "t_s": "s",
    "X": "m",
    "Y": "m",
    "psi": "rad",
    "vx": "m/s",
    "vy": "m/s",
    "yaw_rate": "rad/s",
    "roll": "rad",
    "steer_rad": "rad",
    "torque_front_nm": "N m per front wheel",
    "torque_rear_nm": "N m per rear wheel",
}
"""Units of the replay's arrays."""


def plan_entry(record: PlanRecord) -> dict:
    """One element of ``replay['plans']``."""
    return {
        "t0_s": round(record.t0_s, 6),
        "active_from_s": round(record.active_from_s, 6),
        "X": record.x_m.tolist(),
        "Y": record.y_m.tolist(),
        "vx": record.vx_mps.tolist(),
        "success": record.success,
    }


def obstacle_entries(config: DriveConfig) -> list[dict]:
    """``replay['obstacles']``: each obstacle's fields plus its ground position X, Y (m)."""
    out = []
    for ob in config.obstacles:
        x, y = config.track.from_frenet(ob.s_m, ob.n_m)
        out.append(dict(dataclasses.asdict(ob), X=float(x), Y=float(y)))
    return out


def replay_dict(config: DriveConfig, state: LoopState, rec: Recording) -> dict:
    """The replay of a finished run."""
    S, U = rec.states, rec.controls
    return {
        "track": config.track.name,
        "planner": config.planner_name,
        "dt_s": DT_S * config.replay_every,
        "t_s": rec.t_s.tolist(),
        "X": S[:, IX].tolist(),
        "Y": S[:, IY].tolist(),
        "psi": S[:, IPSI].tolist(),
        "vx": S[:, IVX].tolist(),
        "vy": S[:, IVY].tolist(),
        "yaw_rate": S[:, IYAW].tolist(),
        "roll": S[:, IROLL].tolist(),
        "steer_rad": U[:, 2].tolist(),
        "torque_front_nm": U[:, 0].tolist(),
        "torque_rear_nm": U[:, 1].tolist(),
        "plans": [plan_entry(p) for p in state.plans],
        "obstacles": obstacle_entries(config),
        "units": dict(UNITS),
    }


__all__ = ["UNITS", "obstacle_entries", "plan_entry", "replay_dict"]
