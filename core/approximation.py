"""The paper's convex approximation of the feasible accelerations (Section IV, eqs. (8)-(10)).

    (a_X / alpha)^2 + (a_Y / beta)^2 <= 1
    a_X^min(v_x0) <= a_X <= a_X^max(v_x0)
    A [a_X, a_Y, a_psi]^T <= b

a_X, a_Y in m/s^2 (CoM acceleration in the body frame at the current instant, i.e. the ground
frame with psi0 = 0), a_psi in rad/s^2, v in m/s. Polynomials are stored lowest order first:
a_X^min(v) = c0 + c1 v + c2 v^2.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ._errors import ParameterError, check_mu


def _poly(coeffs, v):
    out = 0.0
    for k, c in enumerate(coeffs):
        out = out + c * v**k
    return out


@dataclasses.dataclass(frozen=True)
class ConvexApproximation:
    """Ellipse, speed-dependent a_X bounds and (a_X, a_Y, a_psi) polytope."""

    alpha_mps2: float
    """Ellipse semi-axis along a_X, m/s^2."""
    beta_mps2: float
    """Ellipse semi-axis along a_Y, m/s^2."""
    A: tuple[tuple[float, float, float], ...]
    """Polytope rows over (a_X m/s^2, a_Y m/s^2, a_psi rad/s^2); mixed units, as in the paper."""
    b: tuple[float, ...]
    """Polytope right-hand sides (units of the rows)."""
    ax_min_coeffs: tuple[float, ...]
    """a_X^min(v) polynomial, lowest order first, m/s^2 with v in m/s."""
    ax_max_coeffs: tuple[float, ...]
    """a_X^max(v) polynomial, lowest order first, m/s^2 with v in m/s."""
    v_range_mps: tuple[float, float] = (5.0, 40.0)
    """Speeds (v_x0, m/s) over which the a_X polynomials were fitted."""
    mu: float = 1.0
    """Road friction the approximation was fitted for."""
    source: str = "custom"
    """Where the numbers come from (e.g. 'paper', or the fit's vehicle and settings)."""

    def __post_init__(self) -> None:
        for name in ("alpha_mps2", "beta_mps2"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v <= 100.0):
                raise ParameterError(name, f"must be in (0, 100] m/s^2, got {v!r}")
        A = np.asarray(self.A, dtype=float)
        b = np.asarray(self.b, dtype=float)
        if A.ndim != 2 or A.shape[1] != 3 or A.shape[0] < 1 or A.shape[0] > 64:
            raise ParameterError("A", f"must be a list of 1 to 64 rows of 3 numbers, got shape {A.shape}")
        if b.shape != (A.shape[0],):
            raise ParameterError("b", f"must have one entry per row of A ({A.shape[0]}), got shape {b.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ParameterError("A", "A and b must be finite")
        if np.any(b <= 0.0):
            raise ParameterError("b", "every entry must be positive (the zero acceleration must be feasible)")
        for name in ("ax_min_coeffs", "ax_max_coeffs"):
            c = getattr(self, name)
            if not 1 <= len(c) <= 6 or not all(math.isfinite(x) for x in c):
                raise ParameterError(name, "must be 1 to 6 finite polynomial coefficients, lowest order first")
        lo, hi = self.v_range_mps
        if not (0.0 <= lo < hi <= 150.0):
            raise ParameterError("v_range_mps", f"must satisfy 0 <= low < high <= 150 m/s, got {self.v_range_mps}")
        check_mu(self.mu)
        object.__setattr__(self, "A", tuple(tuple(float(x) for x in row) for row in A))
        object.__setattr__(self, "b", tuple(float(x) for x in b))
        object.__setattr__(self, "ax_min_coeffs", tuple(float(x) for x in self.ax_min_coeffs))
        object.__setattr__(self, "ax_max_coeffs", tuple(float(x) for x in self.ax_max_coeffs))
        if self.ax_min(lo) >= self.ax_max(lo) or self.ax_min(hi) >= self.ax_max(hi):
            raise ParameterError("ax_min_coeffs", "a_X^min(v) must stay below a_X^max(v) over v_range_mps")

    def ax_min(self, v_mps):
        """a_X^min at speed v (m/s), m/s^2; works on floats, numpy and CasADi symbols."""
        return _poly(self.ax_min_coeffs, v_mps)

    def ax_max(self, v_mps):
        """a_X^max at speed v (m/s), m/s^2; works on floats, numpy and CasADi symbols."""
        return _poly(self.ax_max_coeffs, v_mps)

    def contains(self, accel, v_mps, tol: float = 0.0) -> np.ndarray:
        """Boolean mask: which rows of accel (N, 3: a_X, a_Y, a_psi) satisfy every constraint."""
        a = np.asarray(accel, dtype=float).reshape(-1, 3)
        v = np.broadcast_to(np.asarray(v_mps, dtype=float), a.shape[:1])
        ok = (a[:, 0] / self.alpha_mps2) ** 2 + (a[:, 1] / self.beta_mps2) ** 2 <= 1.0 + tol
        ok &= a[:, 0] >= self.ax_min(v) - tol
        ok &= a[:, 0] <= self.ax_max(v) + tol
        ok &= np.all(a @ np.asarray(self.A).T <= np.asarray(self.b) + tol, axis=1)
        return ok

    def at_friction(self, mu: float) -> ConvexApproximation:
        """The approximation for road friction ``mu``: every acceleration bound scaled by mu / self.mu.

        The one friction rule of nearlimits (viewer, planners, race lines, checks). Scaling rather
        than refitting: the sampled envelope shrinks almost in proportion to mu (max |a_Y| at
        20 m/s: 0.34, 0.54, 0.82 of its mu = 1 value at mu = 0.3, 0.5, 0.8, the paper's Fig. 4), and
        a scaled set needs no new sampling. It is conservative for the drive limit a_X^max, which at
        mu = 1 is the engine's, not the tires': at low mu the car can accelerate a little more than
        the scaled bound allows. docs/reproduction.md measures the coverage this rule gives.
        """
        mu = check_mu(mu)
        k = mu / self.mu
        return dataclasses.replace(
            self,
            alpha_mps2=self.alpha_mps2 * k,
            beta_mps2=self.beta_mps2 * k,
            b=tuple(x * k for x in self.b),
            ax_min_coeffs=tuple(c * k for c in self.ax_min_coeffs),
            ax_max_coeffs=tuple(c * k for c in self.ax_max_coeffs),
            mu=mu,
            source=self.source if k == 1.0 else f"{self.source}, scaled to mu = {mu:g}",
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping with the paper's field names."""
        return {
            "alpha": self.alpha_mps2,
            "beta": self.beta_mps2,
            "A": [list(r) for r in self.A],
            "b": list(self.b),
            "ax_min": list(self.ax_min_coeffs),
            "ax_max": list(self.ax_max_coeffs),
            "v_range_mps": list(self.v_range_mps),
            "mu": self.mu,
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ConvexApproximation:
        """Inverse of :meth:`to_dict`; a missing or malformed field is an error naming it."""
        if not isinstance(data, Mapping):
            raise ParameterError("approximation", "must be a JSON object")
        required = ("alpha", "beta", "A", "b", "ax_min", "ax_max")
        for key in required:
            if key not in data:
                raise ParameterError(key, f"missing from the approximation (required: {', '.join(required)})")
        try:
            return cls(
                alpha_mps2=float(data["alpha"]),
                beta_mps2=float(data["beta"]),
                A=tuple(tuple(float(x) for x in row) for row in data["A"]),
                b=tuple(float(x) for x in data["b"]),
                ax_min_coeffs=tuple(float(x) for x in data["ax_min"]),
                ax_max_coeffs=tuple(float(x) for x in data["ax_max"]),
                v_range_mps=tuple(float(x) for x in data.get("v_range_mps", (5.0, 40.0))),
                mu=float(data.get("mu", 1.0)),
                source=str(data.get("source", "file")),
            )
        except (TypeError, ValueError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError("approximation", f"malformed numbers: {exc}") from None


def paper_approximation() -> ConvexApproximation:
    """The constants the paper publishes for its berline (Section IV)."""
    return ConvexApproximation(
        alpha_mps2=9.4,
        beta_mps2=9.0,
        A=((2.6, 1.0, 0.0), (2.6, -1.0, 0.0), (0.0, 1.1, 1.0), (0.0, -1.1, -1.0), (0.0, -0.57, 1.0), (0.0, 0.57, -1.0)),
        b=(15.3, 15.3, 9.9, 9.9, 5.1, 5.1),
        ax_min_coeffs=(-9.3, -0.013, 0.00072),
        ax_max_coeffs=(4.3, -0.009),
        v_range_mps=(5.0, 40.0),
        mu=1.0,
        source="paper (Altche et al. 2017, Section IV)",
    )
