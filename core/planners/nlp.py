"""The planners' NLP as a value: the staged direct multiple-shooting problem for one number of
obstacle slots, with its bounds, index arrays and solvers (:class:`StagedNLP`, built by
:func:`build_staged_nlp`).

On the grid t_k = k step_s, k = 0..N, with the planner's own model in Frenet coordinates:

    minimise   -(s_N - s_0) / (v_ref T)                   progress along the track, no reference speed
               + sum_k  w_rate |u_k - u_{k-1}|^2            small regularisation of control rates
               + rho (e_k + e_k^2) + rho (eo_k + eo_k^2) + 0.1 rho (ev_k + ev_k^2)   exact penalties
    subject to x_{k+1} = RK4(f, x_k, u_k, step_s)
               -w_right(s_k) - e_k <= corner_j(n_k, xi_k) <= w_left(s_k) + e_k   4 footprint corners
                   (half-width grown by min(rate t_k, cap), ``HorizonOptions.edge_tightening_*``)
               side_o (n - n_o) >= a_n (1 - x^4) - eo_k, x = (s - s_o) / (1.4 a_s)   obstacle clearance
               v_k <= v_max(s_k, n_k) + ev_k, k = 1..N       viability bound (linear in s and n near the guess)
               model constraints (accelerations, steering...)

The track (curvature, widths, viable speed) enters as parameters: a local linear model in s per
node (see ``parameters.track_params``), 11 rows x (N + 1); obstacles as 6 rows per slot; then the
model's limits (``limit_values``: the bounds that depend on the road's friction), so that a planner
for another mu reuses the compiled NLP. Stage k
holds the state z_k = (x_k, u_{k-1}) and the controls (u_k, e_k, eo_k, ev_k); its rows are the
gap-closing z_{k+1} - F(z_k, .) = 0 and then constraints on stage k's variables only, the layout
fatrop needs. Design history: docs/planners.md.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Protocol

import casadi as ca
import numpy as np

from .options import HorizonOptions
from .solvers import make_solvers

SIDE_BUMP_WIDTH = 1.4
"""Along-s scale of the obstacle side constraint's quartic bump, in obstacle semi-axes."""
VIABILITY_WEIGHT = 0.1
"""Weight of the viability (speed) slack relative to ``track_penalty``: from a state already above
the profile, an equal weight made the solver trade 0.5 m of track for 0.5 m/s of excess speed."""
TRACK_ROWS = 11
"""Parameter rows per node: s_ref, kappa0, kappa1, wl0, wl1, wr0, wr1, vmax0, vmax1 (q0 + q1 (s - s_ref)),
vmax_n, n_ref (the viable speed's slope across the track, 1/s, about the guess's offset n_ref, m)."""
OBSTACLE_ROWS = 6
"""Parameter rows per obstacle slot: s_o, n_o, semi-axis along s (scaled), semi-axis n, active, side."""


class FrenetModel(Protocol):
    """What the NLP needs from a planner's model (CasADi SX expressions; lists of (expr, lb, ub))."""

    name: str
    nx: int
    nu: int
    rate_weights: tuple[float, ...]
    progress_scale_mps: float

    def rhs(self, x, u, kappa): ...
    def state_bounds(self) -> tuple[list, list]: ...
    def control_bounds(self) -> tuple[list, list]: ...
    n_limits: int
    def limit_values(self) -> np.ndarray: ...
    def stage_constraints(self, x, u, limits) -> list: ...
    def soft_state_constraints(self, x) -> list: ...
    def rate_constraints(self, du) -> list: ...
    def speed(self, x): ...


@dataclasses.dataclass(frozen=True, eq=False)
class StagedNLP:
    """One built NLP (immutable; its bound arrays are read-only): sizes, bounds, where each node's
    state and each stage's control sit in the variable vector, and its solvers."""

    n_obstacle_slots: int
    n_steps: int
    nx: int
    nu: int
    sizes: tuple[int, int, int]
    """(variables, constraints, parameters)."""
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    ix: tuple[np.ndarray, ...]
    """Indices of x_k in the variable vector, k = 0..N."""
    iu: tuple[np.ndarray, ...]
    """Indices of u_k, k = 0..N-1."""
    iup: tuple[np.ndarray, ...]
    """Indices of stage k's copy of the previous control u_{k-1}, k = 0..N-1."""
    g_rate0: tuple[int, int] | None
    """(first row, count) of stage 0's control-rate constraints, or None."""
    solver_warm: ca.Function
    solver_cold: ca.Function
    solver_relin: ca.Function
    solver_rescue: ca.Function | None
    """IPOPT after a failed fatrop solve; None when the NLP's solver is IPOPT."""
    compiled: bool
    """Whether the solvers evaluate compiled C (else CasADi's virtual machine)."""
    build_time_s: float
    """Wall-clock time the build (and any compile) took, s."""

    @property
    def s_index(self) -> np.ndarray:
        """Index of s_k (the arc length of node k) in the variable vector."""
        return np.array([i[0] for i in self.ix])

    def start(self, x0: np.ndarray, u_prev: np.ndarray, X: np.ndarray, U: np.ndarray, warm: bool) -> dict:
        """The solver's arguments x0, lbx, ubx, lbg, ubg for a guess (X (N+1, nx), U (N, nu)) with
        the first state pinned at ``x0`` and the previous control at ``u_prev`` (clipped to its
        bounds). A cold start (``warm`` False) lifts stage 0's rate constraints: the previous
        control is then a guess, not what the car did."""
        w0 = np.zeros(self.sizes[0])
        for k in range(self.n_steps + 1):
            w0[self.ix[k]] = X[k]
        for k in range(self.n_steps):
            w0[self.iu[k]] = U[k]
            w0[self.iup[k]] = U[k - 1] if k > 0 else u_prev
        iup0 = self.iup[0]
        lbw, ubw = self.lbw.copy(), self.ubw.copy()
        lbw[self.ix[0]] = x0
        ubw[self.ix[0]] = x0
        u_prev = np.clip(u_prev, lbw[iup0], ubw[iup0])
        w0[iup0] = u_prev
        lbw[iup0] = u_prev
        ubw[iup0] = u_prev
        w0 = np.clip(w0, lbw, ubw)
        lbg, ubg = self.lbg, self.ubg
        if self.g_rate0 is not None and not warm:
            lbg, ubg = lbg.copy(), ubg.copy()
            i0, m = self.g_rate0
            lbg[i0:i0 + m] = -np.inf
            ubg[i0:i0 + m] = np.inf
        return {"x0": w0, "lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}

    def states(self, w: np.ndarray) -> np.ndarray:
        """X (N+1, nx) from a variable vector."""
        return np.array([w[self.ix[k]] for k in range(self.n_steps + 1)])

    def controls(self, w: np.ndarray) -> np.ndarray:
        """U (N, nu) from a variable vector."""
        return np.array([w[self.iu[k]] for k in range(self.n_steps)])


def rk4(f: Callable, x, u, p, h: float):
    """One classic Runge-Kutta step of x_dot = f(x, u, p) over h seconds."""
    k1 = f(x, u, p)
    k2 = f(x + 0.5 * h * k1, u, p)
    k3 = f(x + 0.5 * h * k2, u, p)
    k4 = f(x + h * k3, u, p)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


class _Layout:
    """The variables, constraints and their bounds, appended in stage order."""

    def __init__(self):
        self.w, self.lbw, self.ubw = [], [], []
        self.g, self.lbg, self.ubg = [], [], []

    def var(self, sym, lo, hi, index_list: list | None = None) -> None:
        start = len(self.lbw)  # one bound per scalar variable so far
        self.w.append(sym)
        self.lbw.extend(lo)
        self.ubw.extend(hi)
        if index_list is not None:
            index_list.append(np.arange(start, start + int(sym.numel())))

    def con(self, expr, lo, hi) -> int:
        self.g.append(expr)
        m = int(ca.SX(expr).numel())
        self.lbg.extend([lo] * m if np.isscalar(lo) else lo)
        self.ubg.extend([hi] * m if np.isscalar(hi) else hi)
        return m


def _track_rows(lay: _Layout, model: FrenetModel, o: HorizonOptions, x, e, ev, lin, last: bool, t_k: float) -> int:
    """Node rows at prediction time ``t_k`` (s): footprint corners inside the track, soft state
    bounds, viability bound."""
    rows = 0
    s_k, n_k, xi_k = x[0], x[1], x[2]
    hw = o.half_width_m + min(o.edge_tightening_mps * t_k, o.edge_tightening_max_m)
    if o.footprint_front_m == 0.0 and o.footprint_rear_m == 0.0:
        corners = [(n_k + hw, n_k - hw)]
    else:
        y = hw * ca.cos(xi_k)
        corners = [(n_k + c * ca.sin(xi_k) + y, n_k + c * ca.sin(xi_k) - y)
                   for c in (o.footprint_front_m, -o.footprint_rear_m)]
    for left_edge, right_edge in corners:
        rows += lay.con(left_edge - lin(3, s_k) - e, -ca.inf, 0.0)
        rows += lay.con(-lin(5, s_k) - right_edge - e, -ca.inf, 0.0)
    for expr, lo, hi in model.soft_state_constraints(x):
        rows += lay.con(expr - e, lo, hi)
    if o.viability_every_node or last:
        # viability: from here the corners ahead can still be taken (soft, own slack)
        rows += lay.con(model.speed(x) - lin(7, s_k) - lin(9, n_k) - ev, -ca.inf, 0.0)
    return rows


def _obstacle_rows(lay: _Layout, o: HorizonOptions, x, x_next, eo, P_obs, M: int) -> int:
    """Clearance rows at ``obstacle_substeps`` points from this node towards the model's prediction
    of the next one (nodes are up to 15 m apart at speed)."""
    rows = 0
    for frac in np.arange(1, o.obstacle_substeps + 1) / o.obstacle_substeps:
        s_q = x[0] + frac * (x_next[0] - x[0])
        n_q = x[1] + frac * (x_next[1] - x[1])
        for j in range(M):
            xq = (s_q - P_obs[0, j]) / (SIDE_BUMP_WIDTH * P_obs[2, j])
            clearance = P_obs[5, j] * (n_q - P_obs[1, j]) - P_obs[3, j] * (1.0 - xq**4)
            # an unused slot (active = 0) reads 1 + eo >= 0: never active, not degenerate
            rows += lay.con(P_obs[4, j] * (clearance - 1.0) + 1.0 + eo, 0.0, ca.inf)
    return rows


def build_staged_nlp(model: FrenetModel, options: HorizonOptions, n_obstacle_slots: int,
                     ipopt_overrides: dict | None = None, fatrop_overrides: dict | None = None) -> StagedNLP:
    """Build the NLP of ``model`` for ``n_obstacle_slots`` obstacle slots (see the module doc) and its
    solvers (``options.solver``; ``*_overrides``: extra solver options, for experiments)."""
    t0 = time.perf_counter()
    N, nx, nu, o, M = options.n_steps, model.nx, model.nu, options, n_obstacle_slots
    h = o.step_s
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    UP = [ca.SX.sym(f"up{k}", nu) for k in range(N)]  # the previous stage's control
    U = [ca.SX.sym(f"u{k}", nu) for k in range(N)]
    E = [ca.SX.sym(f"e{k}") for k in range(N + 1)]  # track / soft-state slack
    EO = [ca.SX.sym(f"eo{k}") for k in range(N + 1)]  # obstacle slack
    EV = [ca.SX.sym(f"ev{k}") for k in range(N + 1)]  # viability (speed) slack, m/s
    P_trk = ca.SX.sym("trk", TRACK_ROWS, N + 1)
    P_obs = ca.SX.sym("obs", OBSTACLE_ROWS, M)
    P_lim = ca.SX.sym("lim", model.n_limits)

    def lin(k, row, q):  # the local linear track model of node k (row 9: in n about n_ref, no offset)
        if row == 9:
            return P_trk[9, k] * (q - P_trk[10, k])
        return P_trk[row, k] + P_trk[row + 1, k] * (q - P_trk[0, k])

    def f(x, u, k):  # the model's right-hand side with node k's curvature model
        return model.rhs(x, u, lin(k, 1, x[0]))

    lay = _Layout()
    ng_stage = []
    g_rate0 = None
    xlb, xub = model.state_bounds()
    ulb, uub = model.control_bounds()
    pen = o.track_penalty
    J = -(X[N][0] - X[0][0]) / (model.progress_scale_mps * o.horizon_s)
    ix, iu, iup = [], [], []
    for k in range(N + 1):
        lay.var(X[k], xlb, xub, ix)
        if k < N:
            lay.var(UP[k], ulb, uub, iup)
            lay.var(U[k], ulb, uub, iu)
        lay.var(ca.vertcat(E[k], EO[k], EV[k]), [0.0] * 3, [ca.inf] * 3)
        J += pen * (E[k] + E[k] ** 2) + pen * (EO[k] + EO[k] ** 2) + VIABILITY_WEIGHT * pen * (EV[k] + EV[k] ** 2)
        x_next = rk4(f, X[k], U[k], k, h) if k < N else None
        if k < N:  # gap-closing rows first
            nxt = ca.vertcat(X[k + 1], UP[k + 1]) - ca.vertcat(x_next, U[k]) if k + 1 < N else X[k + 1] - x_next
            lay.con(nxt, 0.0, 0.0)
        rows = 0
        if k > 0:
            rows += _track_rows(lay, model, o, X[k], E[k], EV[k], lambda row, s, k=k: lin(k, row, s), k == N, k * h)
        if k < N and M > 0:
            rows += _obstacle_rows(lay, o, X[k], x_next, EO[k], P_obs, M)
        if k < N:
            for expr, lo, hi in model.stage_constraints(X[k], U[k], P_lim):
                rows += lay.con(expr, lo, hi)
            du = U[k] - UP[k]
            J += sum(wt * du[i] ** 2 for i, wt in enumerate(model.rate_weights))
            rate = model.rate_constraints(du)
            if k == 0 and rate:
                g_rate0 = (len(lay.lbg), len(rate))
            for expr, lo, hi in rate:
                rows += lay.con(expr, lo, hi)
        ng_stage.append(rows)
    wv, gv = ca.vertcat(*lay.w), ca.vertcat(*lay.g)
    pv = ca.vertcat(ca.vec(P_trk), ca.vec(P_obs), P_lim)
    structure = {"N": N, "nx": [nx + nu] * N + [nx], "nu": [nu + 3] * N + [3], "ng": ng_stage}
    solvers, compiled = make_solvers({"x": wv, "p": pv, "f": J, "g": gv}, structure, o, f"mpc_{model.name}_{M}",
                                     ipopt_overrides, fatrop_overrides)
    return StagedNLP(
        n_obstacle_slots=M, n_steps=N, nx=nx, nu=nu,
        sizes=(int(wv.numel()), int(gv.numel()), int(pv.numel())),
        lbw=_frozen(lay.lbw), ubw=_frozen(lay.ubw), lbg=_frozen(lay.lbg), ubg=_frozen(lay.ubg),
        ix=tuple(_frozen(i) for i in ix), iu=tuple(_frozen(i) for i in iu), iup=tuple(_frozen(i) for i in iup),
        g_rate0=g_rate0, solver_warm=solvers[0], solver_cold=solvers[1], solver_relin=solvers[2],
        solver_rescue=solvers[3], compiled=compiled, build_time_s=time.perf_counter() - t0,
    )


def _frozen(values) -> np.ndarray:
    a = np.array(values, dtype=float) if not isinstance(values, np.ndarray) else values.copy()
    a.flags.writeable = False
    return a
