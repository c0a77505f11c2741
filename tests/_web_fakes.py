"""Stand-ins for the web tests: a cheap envelope sampler, a synthetic circle replay, and a poll-until helper.

The sampler is NOT physics: it maps uniformly sampled controls to a cloud of roughly the right
shape and scale so the viewer can be exercised in milliseconds. The physics tests of the envelope
live in the envelope helper's tests; these only check drawing, timing plumbing and the browser.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np


@dataclasses.dataclass(frozen=True)
class FakeSamples:
    accel: np.ndarray
    controls: np.ndarray
    vx_mps: float
    vy_mps: float
    mu: float
    seed: int
    horizon_s: float = 0.1
    dt_s: float = 1e-3
    vehicle_name: str = "berline"


def fake_sampler(vehicle, vx_mps, vy_mps=0.0, mu=1.0, n_samples=1000, seed=0, first_sample=0, **_):
    """Samples [first_sample, first_sample + n_samples) of the seed's stream, as sample_envelope draws them."""
    unit = np.random.default_rng(seed).uniform(size=(first_sample + n_samples, 3))[first_sample:]  # row i: (seed, i)
    lo, hi = np.array([-1500.0, -1500.0, -math.radians(30)]), np.array([1250.0, 0.0, math.radians(30)])
    tf, tr, delta = (lo + unit * (hi - lo)).T
    ax = np.clip((2 * tf + 2 * tr) / (0.313 * 1820.0), -9.5 * mu, 4.3 - 0.01 * vx_mps)
    ay = 6.0 * mu * np.tanh(3.0 * delta) * (1.0 - 0.3 * (ax / 9.5) ** 2) + 0.5 * vy_mps
    apsi = 1.7 * ay * (1.0 + 0.05 * np.sign(delta))
    accel = np.column_stack([ax, ay, apsi])
    return FakeSamples(accel, np.column_stack([tf, tr, delta]), vx_mps, vy_mps, mu, seed)


def circle_replay(radius_m=50.0, speed_mps=15.0, duration_s=20.0, dt_s=0.05, planner="2di", phase_rad=0.0):
    """A car driving a circle counter-clockwise at constant speed, with horizons and one obstacle."""
    w = speed_mps / radius_m
    t = np.arange(0.0, duration_s + 1e-9, dt_s)
    ang = w * t + phase_rad
    X = radius_m * np.sin(ang)
    Y = radius_m * (1.0 - np.cos(ang))
    plans = []
    for t0 in np.arange(0.0, duration_s, 0.5):
        tt = t0 + np.linspace(0.0, 3.0, 16)
        a = w * tt + phase_rad
        plans.append(
            {
                "t0_s": float(t0),
                "X": list(radius_m * np.sin(a)),
                "Y": list(radius_m * (1 - np.cos(a))),
                "vx": [speed_mps] * 16,
            }
        )
    n = len(t)
    return {
        "t_s": list(t),
        "X": list(X),
        "Y": list(Y),
        "psi": list(ang),
        "vx": [speed_mps] * n,
        "vy": [0.0] * n,
        "yaw_rate": [w] * n,
        "roll": [0.0] * n,
        "steer_rad": [0.05] * n,
        "torque_front_nm": [100.0] * n,
        "torque_rear_nm": [0.0] * n,
        "plans": plans,
        "obstacles": [{"X": 0.0, "Y": 2 * radius_m, "radius_m": 1.5}],
        "track": None,
        "planner": planner,
    }


class CircleTrack:
    """Minimal object with the Track attributes the circuit view draws (edges, centreline)."""

    name = "circle"

    def __init__(self, radius_m=50.0, half_width_m=5.0, k=200):
        a = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
        cx, cy = np.sin(a), 1.0 - np.cos(a)
        self.x_m = radius_m * cx
        self.y_m = radius_m * cy
        self.left_edge = np.column_stack(
            [(radius_m - half_width_m) * np.sin(a), radius_m - (radius_m - half_width_m) * np.cos(a)]
        )
        self.right_edge = np.column_stack(
            [(radius_m + half_width_m) * np.sin(a), radius_m - (radius_m + half_width_m) * np.cos(a)]
        )


def wait_until(predicate, timeout_s: float = 10.0) -> bool:
    """Poll ``predicate`` every 20 ms until it is true (True) or ``timeout_s`` passed (False)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return False
