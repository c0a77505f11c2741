"""``nearlimits simulate``: one constant-control manoeuvre of the 9-DoF model, written as JSON."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from .options import TIRE_HELP, VEHICLE_HELP


def simulate_manoeuvre(
    vehicle,
    vx: float,
    vy: float,
    mu: float,
    tf: float,
    tr: float,
    steer_deg: float,
    duration_s: float,
    dt_s: float = 1e-3,
    double: bool = True,
) -> dict:
    """Run the manoeuvre and return the JSON-ready result (lists, SI units, radians)."""
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import STATE_NAMES, V_STOP_MPS, WHEEL_NAMES, StateError, check_control, initial_state
    from nearlimits.core.program_cache import cached_rollout

    if not (math.isfinite(mu) and 0.05 <= mu <= 1.5):
        raise StateError(f"mu: must be in [0.05, 1.5], got {mu}")
    if not (math.isfinite(duration_s) and 0.0 < duration_s <= 60.0):
        raise StateError(f"duration: must be in (0, 60] s, got {duration_s}")
    if not (math.isfinite(dt_s) and 1e-5 <= dt_s <= 1e-2):
        raise StateError(f"dt: must be in [1e-5, 1e-2] s, got {dt_s}")
    steer = math.radians(steer_deg)
    check_control(vehicle, tf, tr, steer)
    dtype = jnp.float64 if double else jnp.float32
    s0 = initial_state(vehicle, vx, vy, dtype)
    n = int(round(duration_s / dt_s))
    # The compiled program comes from the cache folder when an earlier process wrote it (no tracing).
    traj = np.asarray(cached_rollout(vehicle, s0, jnp.asarray([tf, tr, steer], dtype), mu, n, dt_s))
    if not np.all(np.isfinite(traj)):
        raise RuntimeError("non-finite state in a rollout: please report this as a bug")
    t = np.arange(n + 1) * dt_s
    stopped = np.nonzero(traj[:, 3] < V_STOP_MPS)[0]
    note = None
    if stopped.size:
        k = int(stopped[0])
        traj, t = traj[: k + 1], t[: k + 1]
        note = (
            f"the car slowed below {V_STOP_MPS} m/s at t = {t[-1]:.3f} s; standstill is outside the model, "
            "so the run ends there"
        )
    out = {"t": t.tolist()}
    keys = {
        "X": "X",
        "Y": "Y",
        "psi": "psi",
        "vx": "vx",
        "vy": "vy",
        "yaw_rate": "yaw_rate",
        "roll": "roll",
        "pitch": "pitch",
        "roll_rate": "roll_rate",
        "pitch_rate": "pitch_rate",
    }
    for key, name in keys.items():
        out[key] = traj[:, STATE_NAMES.index(name)].tolist()
    out["omega"] = {w: traj[:, 10 + i].tolist() for i, w in enumerate(WHEEL_NAMES)}
    out["inputs"] = {
        "vx_mps": vx,
        "vy_mps": vy,
        "mu": mu,
        "torque_front_nm": tf,
        "torque_rear_nm": tr,
        "steer_rad": steer,
        "duration_s": duration_s,
        "dt_s": dt_s,
        "vehicle": vehicle.name,
    }
    out["units"] = {
        "t": "s",
        "X": "m",
        "Y": "m",
        "psi": "rad",
        "vx": "m/s",
        "vy": "m/s",
        "yaw_rate": "rad/s",
        "roll": "rad",
        "pitch": "rad",
        "omega": "rad/s per wheel (FL, FR, RL, RR)",
    }
    if note:
        out["note"] = note
    return out


def register(app: typer.Typer) -> None:
    @app.command()
    def simulate(
        vx: float = typer.Option(..., help="Initial longitudinal speed v_x0, m/s (0.5 to 100)."),
        vy: float = typer.Option(0.0, help="Initial lateral speed v_y0, m/s (|vy| <= vx)."),
        mu: float = typer.Option(1.0, help="Road friction coefficient (0.05 to 1.5)."),
        tf: float = typer.Option(..., help="Torque on each front wheel, N m (vehicle's [T_min, T_max])."),
        tr: float = typer.Option(0.0, help="Torque on each rear wheel, N m (brakes: [T_min, 0] for the berline)."),
        steer: float = typer.Option(0.0, help="Front steering angle, degrees (positive left)."),
        duration: float = typer.Option(..., help="Manoeuvre length, s (up to 60)."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        out: Path = typer.Option(..., help="Output JSON file."),
        single: bool = typer.Option(False, "--float32", help="Integrate in float32 instead of float64."),
    ) -> None:
        """Run one constant-control manoeuvre from the paper's initial state and write the trajectory."""
        from nearlimits.storage import load_vehicle, write_json

        car = load_vehicle(vehicle, tire)
        result = simulate_manoeuvre(car, vx, vy, mu, tf, tr, steer, duration, double=not single)
        write_json(out, result)
        last = -1
        typer.echo(
            f"wrote {out}: {len(result['t'])} samples, final vx {result['vx'][last]:.3f} m/s, "
            f"yaw rate {result['yaw_rate'][last]:.4f} rad/s" + (f" ({result['note']})" if "note" in result else "")
        )
