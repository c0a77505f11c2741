"""The planners' NLP solvers: fatrop (default) and IPOPT agree, and compiled NLP functions are
cached on disk and give the virtual machine's plans.

Cost: one C compile of a 1 s-horizon NLP (~2-4 s) plus a few solves; the berline's 3 s NLP is
shared with the other planner tests.
"""

from __future__ import annotations

import numpy as np
import pytest

from nearlimits.core import ParameterError
from nearlimits.core.planners import PlannerState, codegen, make_planner
from nearlimits.core.vehicle import berline
from nearlimits.storage import load_track

UNTIMED = {"max_solve_time_s": 30.0}


@pytest.fixture(scope="module")
def spielberg():
    return load_track(None)


def test_fatrop_and_ipopt_reach_the_same_plan(spielberg):
    """A straight-line start into T1 (braking then cornering), the berline's planner (the NLP the
    closed-loop drives use): both solvers find the same optimum, so the solver is an implementation
    detail, not a change of model. (With IPOPT's acceptable exit after 3 iterates, IPOPT stopped at
    its constant-speed guess, 12 m of progress short.)"""
    state = PlannerState(300.0, 0.5, 0.0, 25.0, 0.0, 0.0)
    plans = {name: make_planner("2di", spielberg, berline(), solver=name, **UNTIMED).plan(state)
             for name in ("fatrop", "ipopt")}
    fat, ipo = plans["fatrop"], plans["ipopt"]
    assert fat.success and ipo.success
    assert fat.status == ipo.status == "Solve_Succeeded"
    # both stop at a KKT tolerance of 1e-4 on an objective worth 1/150 per metre of progress, so
    # their end points may differ by about a metre of the 85 m planned
    assert fat.s_m[-1] == pytest.approx(ipo.s_m[-1], abs=1.0)
    assert np.max(np.abs(fat.vx_mps - ipo.vx_mps)) < 0.55
    # on the straight the lateral offset is nearly free (0.2 m over 85 m is worth under 1 mm of
    # progress), so the lines agree to a few tenths of a metre, not to the solver tolerance
    assert np.max(np.abs(fat.n_m - ipo.n_m)) < 0.3


def test_unknown_solver_is_rejected_with_the_allowed_names(spielberg):
    with pytest.raises(ParameterError, match="fatrop, ipopt"):
        make_planner("2di", spielberg, solver="snopt")


@pytest.mark.skipif(codegen.compiler() is None, reason="no C compiler on this machine")
def test_compiled_nlp_is_cached_and_matches_the_virtual_machine(spielberg, tmp_path, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("NEARLIMITS_CODEGEN", "1")
    short = {"horizon_s": 1.0, **UNTIMED}
    before = codegen.compiles
    compiled = make_planner("2di", spielberg, **short)
    assert compiled.compiled and codegen.compiles > before
    libraries = sorted(p.name for p in (tmp_path / "casadi").glob("*.so"))
    assert libraries
    # a second planner with the same NLP (another circuit would do as well) loads the cache
    again = make_planner("2di", spielberg, **short)
    assert again.compiled and codegen.compiles == before + len(libraries)
    virtual = make_planner("2di", spielberg, codegen=False, **short)
    assert not virtual.compiled
    state = PlannerState(1300.0, 0.0, 0.0, 20.0, 0.0, 0.0)
    a, b = compiled.plan(state), virtual.plan(state)
    assert a.success and b.success
    assert np.allclose(a.s_m, b.s_m, atol=1e-4) and np.allclose(a.n_m, b.n_m, atol=1e-4)


@pytest.mark.parametrize("name", ["2di", "kinematic"])
def test_a_wet_planner_reuses_the_dry_nlp_and_plans_within_the_wet_grip(spielberg, name):
    """The bounds that depend on mu are NLP parameters, so a planner for another road compiles
    nothing; its plan through Spielberg's hairpin (from 12 m/s) still brakes and turns within the grip
    of that road and uses it: the 2DI inside the approximation at mu times its margin and its
    straight-line braking at mu, the kinematic bicycle inside 0.5 mu g laterally and its braking."""
    car, state = berline(), PlannerState(1360.0, 0.0, 0.0, 12.0, 0.0, 0.0)
    make_planner(name, spielberg, car, mu=1.0, **UNTIMED).prepare(())
    before = codegen.compiles
    for mu in (0.6, 0.45):
        wet = make_planner(name, spielberg, car, mu=mu, **UNTIMED)
        plan = wet.plan(state)
        assert plan.success, plan.status
        if name == "2di":
            a, m = wet.approximation, wet.approximation_margin
            assert a.mu == mu and a.beta_mps2 == pytest.approx(mu * 9.0)
            ellipse = np.hypot(plan.ax_mps2 / (m * a.alpha_mps2), plan.ay_mps2 / (m * a.beta_mps2))
            use = np.maximum(ellipse, -plan.ax_mps2 / wet.straight_braking_mps2)
        else:
            use = np.maximum(np.abs(plan.ay_mps2) / (0.5 * mu * 9.81), plan.ax_mps2 / wet.a_min_mps2)
        assert 0.9 <= use.max() <= 1.0 + 1e-3, (mu, use.max())  # at the wet limit, not the dry one (1.7-2.2)
    assert codegen.compiles == before


def test_codegen_can_be_switched_off_by_environment(spielberg, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CODEGEN", "0")
    assert not codegen.enabled()
    assert not make_planner("2di", spielberg, horizon_s=1.0).compiled


def _velocity_rk4(v, u, h):
    """One RK4 step of the 2DI's (v_x, v_y, psi_dot) under the body-frame CoM accelerations u =
    (a_x, a_y, a_psi): v_x' = a_x + r v_y, v_y' = a_y - r v_x, r' = a_psi (no track in it)."""
    def f(z):
        vx, vy, r = z
        return np.array([u[0] + r * vy, u[1] - r * vx, u[2]])
    k1 = f(v)
    k2 = f(v + 0.5 * h * k1)
    k3 = f(v + 0.5 * h * k2)
    k4 = f(v + h * k3)
    return v + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_a_truncated_solve_is_kept_only_when_its_plan_follows_the_dynamics(spielberg):
    """IPOPT starved to 4 iterations a replan (braking into Spielberg T1): some replans stop at the
    limit (with 3, every replan after the first stopped undrivable, leaving no kept iterate to
    check). Such an iterate is used (counted as truncated) only when it is a drivable plan: at every
    node the velocities follow from the previous node under the planned accelerations (the NLP's
    own RK4 step) within the 1e-3 consistency tolerance; otherwise the replan is a failure."""
    planner = make_planner("2di", spielberg, solver="ipopt", max_iter=4, **UNTIMED)
    plan = planner.plan(PlannerState(380.0, 0.0, 0.0, 30.0, 0.0, 0.0))
    h = planner.options.step_s
    kept = 0
    for _ in range(6):
        arrays = (plan.s_m, plan.n_m, plan.xi_rad, plan.vx_mps, plan.vy_mps, plan.yaw_rate_radps)
        state = PlannerState(*(float(np.interp(0.1, plan.t_s, a)) for a in arrays))  # the plan followed
        plan = planner.plan(state)
        if not (plan.success and plan.status == "Maximum_Iterations_Exceeded"):
            continue
        kept += 1
        v = np.column_stack([plan.vx_mps, plan.vy_mps, plan.yaw_rate_radps])
        u = np.column_stack([plan.ax_mps2, plan.ay_mps2, plan.apsi_radps2])
        gaps = [np.max(np.abs(v[k + 1] - _velocity_rk4(v[k], u[k], h))) for k in range(len(u))]
        assert max(gaps) <= 1e-3 + 1e-9
    assert kept >= 1 and planner.stats["truncated"] == kept
    assert planner.stats["failures"] >= 1  # and some iterates were not drivable: the fallback plan
