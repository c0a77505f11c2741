"""The exported acceleration constraint in your own CasADi problem: a point mass brakes into a corner.

nearlimits exports its fitted convex approximation as a serialized CasADi function
h(v_x, a_x, a_y, a_psi) <= 0 (``nearlimits export --format casadi``). This example writes it for the
shipped berline fit, then builds an optimal control problem that knows nothing of nearlimits: a
point mass on a path (a straight, then a corner of radius R) starts fast and covers as much distance
as it can in a fixed time. Along the path a_y = kappa(s) v^2 and a_psi = d/dt (kappa v); the loaded
function is the only vehicle model. The solution brakes on the straight and enters the corner at the
speed its yaw acceleration (a_psi = v^3 d kappa / ds on the entry) allows, then settles at the speed
where a_y reaches the approximation's limit.

    .venv/bin/python examples/05_exported_constraint_in_casadi.py [--out DIR]
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np


def export_function(out_dir: Path) -> Path:
    """What ``nearlimits export --approximation ... --format casadi`` writes, for the berline fit."""
    from nearlimits.storage import data_path, load_approximation
    from nearlimits.storage.exports import write_casadi

    approx = load_approximation(data_path("berline-approximation.json"))
    return write_casadi(approx, Path(out_dir) / "berline_h.casadi")


def solve_braking_into_corner(function_path: Path, v0_mps: float = 30.0, straight_m: float = 120.0,
                              radius_m: float = 40.0, horizon_s: float = 8.0, steps: int = 80) -> dict:
    """Maximise the distance covered in ``horizon_s`` under h <= 0 at every node; returns the
    trajectory (s m, v m/s, a_x m/s^2, a_y m/s^2) and the largest h found on it."""
    h = ca.Function.load(str(function_path))
    dt = horizon_s / steps
    blend_m = 10.0  # the curvature rises from 0 to 1/R over about 20 m (a smooth, clothoid-like entry)

    def curvature(s):
        """kappa(s) in 1/m and d kappa / ds in 1/m^2."""
        t = ca.tanh((s - straight_m) / blend_m)
        return 0.5 * (1.0 + t) / radius_m, 0.5 * (1.0 - t * t) / (blend_m * radius_m)

    opti = ca.Opti()
    s, v, ax = opti.variable(steps + 1), opti.variable(steps + 1), opti.variable(steps)
    opti.subject_to([s[0] == 0.0, v[0] == v0_mps, v >= 1.0])
    for k in range(steps + 1):
        a_x = ax[k] if k < steps else 0.0  # the final state must be holdable at constant speed
        kappa, dkappa = curvature(s[k])
        a_y = kappa * v[k] ** 2
        a_psi = dkappa * v[k] ** 3 + kappa * a_x  # d/dt (kappa v) with ds/dt = v
        opti.subject_to(h(v[k], a_x, a_y, a_psi) <= 0.0)
        if k < steps:
            opti.subject_to(s[k + 1] == s[k] + dt * v[k] + 0.5 * dt * dt * ax[k])
            opti.subject_to(v[k + 1] == v[k] + dt * ax[k])
    opti.minimize(-s[steps] + 1e-3 * ca.sumsqr(ca.diff(ax)))  # far, with a little smoothing of a_x
    opti.set_initial(v, v0_mps * 0.6)
    opti.set_initial(s, np.linspace(0.0, 0.6 * v0_mps * horizon_s, steps + 1))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "max_iter": 500})
    sol = opti.solve()
    s_v, v_v, ax_v = (np.asarray(sol.value(x)).ravel() for x in (s, v, ax))
    kappa_v = np.array([float(curvature(x)[0]) for x in s_v])
    ax_all = np.append(ax_v, 0.0)
    dkappa_v = np.array([float(curvature(x)[1]) for x in s_v])
    a_y = kappa_v * v_v**2
    a_psi = dkappa_v * v_v**3 + kappa_v * ax_all
    h_max = max(float(ca.mmax(h(v_v[k], ax_all[k], a_y[k], a_psi[k]))) for k in range(steps + 1))
    return {"s_m": s_v, "v_mps": v_v, "ax_mps2": ax_v, "ay_mps2": a_y, "h_max": h_max, "radius_m": radius_m,
            "straight_m": straight_m, "function": h}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for the exported function (default: a temp dir)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = export_function(args.out or Path(tmp))
        r = solve_braking_into_corner(path)
    entry = int(np.argmin(np.abs(r["s_m"] - r["straight_m"])))
    print(f"exported constraint: {path.name} ({r['function'].size1_out(0)} rows)")
    print(f"distance in 8 s: {r['s_m'][-1]:.1f} m; hardest braking {-r['ax_mps2'].min():.2f} m/s^2")
    print(f"speed at the corner entry {r['v_mps'][entry]:.2f} m/s; steady corner speed {r['v_mps'][-1]:.2f} m/s "
          f"at a_y {r['ay_mps2'][-1]:.2f} m/s^2 (R = {r['radius_m']:g} m); largest h on the solution {r['h_max']:.1e}")
    assert math.isfinite(r["h_max"])


if __name__ == "__main__":
    main()
