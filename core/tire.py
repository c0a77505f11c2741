"""Pacejka Magic Formula (2006 book, eqs. 4.E1-4.E67, forces only) with combined slip.

Sign conventions (ISO, as the coefficient set): wheel frame x forward along the wheel's heading,
y to the left, z up. The slip ratio is the Magic Formula's kappa = (r_w omega - V_x) / |V_x|
(positive when driving). The slip angle ``alpha_iso_rad`` is the ISO one, tan(alpha) = V_y / |V_x|
with V_y the wheel contact-point velocity along the wheel's y axis: a wheel sliding to the left has
a positive alpha and, since pDy1 and pKy1 are negative in this set, a negative (rightward) F_y.
The paper's slip angle alpha_f = delta - atan(...) is the opposite sign; the vehicle model converts
in one place (``core.model``).

Camber is zero (the paper models none), so every gamma term vanishes. Turn-slip is ignored.
The inflation-pressure terms of the 2006 book are absent from this coefficient set.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp

from . import _fastmath
from ._errors import ParameterError, check_number
from ._types import Array

# A small denominator guard: Pacejka's epsilon_x / epsilon_y (book 4.E14, 4.E25).
_EPS_STIFFNESS = 1e-6

# Friction-scaling degression for the vertical shifts (book 4.E8, A_mu = 10).
_A_MU = 10.0


_WIDE = 100.0
"""|coefficient| bound of the shape and combined-slip terms without a tighter physical range below
(published sets stay within +-40; the bound only keeps the arithmetic finite and the work bounded)."""
_SHIFT = 0.5
"""|bound| of the horizontal shifts (slip ratio, or rad of slip angle) and vertical shifts (per unit load)."""
# fmt: off
COEFFICIENT_RANGES: dict[str, tuple[float, float]] = {
    # Peaks: friction coefficients of a road tire (1.2 dry); shape factors C: (0, 2) is checked below.
    "pDx1": (0.0, 3.0), "pDx2": (-3.0, 3.0), "pDy1": (-3.0, 3.0), "pDy2": (-3.0, 3.0),
    "pCx1": (0.0, 2.0), "pCy1": (0.0, 2.0), "rCx1": (0.0, 2.0), "rCy1": (0.0, 2.0),
    # Curvatures: E <= 1 is clamped in the formula; very negative E only sharpens the peak.
    "pEx1": (-10.0, 10.0), "pEx2": (-10.0, 10.0), "pEx3": (-10.0, 10.0), "pEx4": (-1.0, 1.0),
    "pEy1": (-10.0, 10.0), "pEy2": (-10.0, 10.0), "pEy3": (-1.0, 1.0), "pEy4": (-10.0, 10.0),
    "pEy5": (-10.0, 10.0), "rEx1": (-10.0, 10.0), "rEx2": (-10.0, 10.0), "rEy1": (-10.0, 10.0),
    "rEy2": (-10.0, 10.0),
    # Slip stiffness K_x / F_z = pKx1 exp(pKx3 dfz) per unit slip: 10-40 for road tires (book 21.5);
    # it sets the wheel-spin mode's stiffness, hence the RK4 sub-steps (2.151e7 asked for minutes of
    # work). pKx3 is the exponent's load sensitivity: +-3 keeps exp() within e^3 over 0-2 FNOMIN.
    "pKx1": (0.0, 100.0), "pKx2": (-100.0, 100.0), "pKx3": (-3.0, 3.0),
    # Cornering stiffness pKy1 FNOMIN sin(pKy4 atan(F_z / (pKy2 FNOMIN))): pKy1 scales with pKy2
    # (CommonRoad's load-independent set is pKy1 = -2192 with pKy2 = 100).
    "pKy1": (-1e4, 0.0), "pKy2": (0.0, 1e3), "pKy4": (0.0, 10.0),
    "pHx1": (-_SHIFT, _SHIFT), "pHx2": (-_SHIFT, _SHIFT), "pVx1": (-_SHIFT, _SHIFT), "pVx2": (-_SHIFT, _SHIFT),
    "pHy1": (-_SHIFT, _SHIFT), "pHy2": (-_SHIFT, _SHIFT), "pVy1": (-_SHIFT, _SHIFT), "pVy2": (-_SHIFT, _SHIFT),
    "rHx1": (-_SHIFT, _SHIFT), "rHy1": (-_SHIFT, _SHIFT), "rHy2": (-_SHIFT, _SHIFT), "rBy3": (-_SHIFT, _SHIFT),
    "pVy3": (-10.0, 10.0), "pVy4": (-10.0, 10.0), "rVy1": (-10.0, 10.0), "rVy2": (-10.0, 10.0),
    "rVy3": (-10.0, 10.0), "rVy5": (-10.0, 10.0),
    # Combined-slip weighting stiffnesses: B > 0 (a weight that decays with the other slip).
    "rBx1": (0.0, _WIDE), "rBy1": (0.0, _WIDE), "rVy4": (0.0, 1e3),
    "qsy1": (0.0, 0.2),
    # Scaling factors: 1 = as identified; (0, 10] for those that divide or scale a peak (checked
    # below), [0, 10] for those that only switch a shift or curvature on and off.
    **{name: (0.0, 10.0) for name in (
        "lFzo", "lCx", "lMux", "lEx", "lKx", "lHx", "lVx", "lCy", "lMuy", "lEy", "lKy", "lHy", "lVy",
        "lXal", "lYka", "lVyka",
    )},
    "fz_nominal_n": (100.0, 1e5),
    "unloaded_radius_m": (0.1, 2.0),
}
# fmt: on
"""Physical range of every Magic Formula field (others: +-_WIDE); each value is checked against its
range, naming the field, before the consistency checks of :meth:`TireParams._check_physical`."""


@dataclasses.dataclass(frozen=True)
class TireParams:
    """Magic Formula 6.1 (2006 book) coefficients for one tire, pure and combined slip.

    All coefficients are dimensionless unless a unit is given. Names follow the book.
    """

    fz_nominal_n: float = 4000.0
    """FNOMIN: nominal (rated) wheel load, N."""
    unloaded_radius_m: float = 0.313
    """UNLOADED_RADIUS: free tire radius, m (informational; the vehicle sets r_w)."""
    # Longitudinal, pure slip.
    pCx1: float = 1.685
    pDx1: float = 1.210
    pDx2: float = -0.037
    pEx1: float = 0.344
    pEx2: float = 0.095
    pEx3: float = -0.020
    pEx4: float = 0.0
    pKx1: float = 21.51
    pKx2: float = -0.163
    pKx3: float = 0.245
    pHx1: float = -0.002
    pHx2: float = 0.002
    pVx1: float = 0.0
    pVx2: float = 0.0
    # Longitudinal, combined slip.
    rBx1: float = 12.35
    rBx2: float = -10.77
    rBx3: float = 0.0
    rCx1: float = 1.092
    rEx1: float = 0.0
    rEx2: float = 0.0
    rHx1: float = 0.007
    # Lateral, pure slip.
    pCy1: float = 1.193
    pDy1: float = -0.990
    pDy2: float = 0.145
    pDy3: float = -11.23
    pEy1: float = -1.003
    pEy2: float = -0.537
    pEy3: float = -0.083
    pEy4: float = -4.787
    pEy5: float = 0.0
    pKy1: float = -14.95
    pKy2: float = 2.130
    pKy3: float = -0.028
    pKy4: float = 2.0
    pKy5: float = 0.0
    pKy6: float = -0.92
    pKy7: float = -0.24
    pHy1: float = 0.003
    pHy2: float = -0.001
    pVy1: float = 0.045
    pVy2: float = -0.024
    pVy3: float = -0.532
    pVy4: float = 0.039
    # Lateral, combined slip.
    rBy1: float = 6.461
    rBy2: float = 4.196
    rBy3: float = -0.015
    rBy4: float = 0.0
    rCy1: float = 1.081
    rEy1: float = 0.0
    rEy2: float = 0.0
    rHy1: float = 0.009
    rHy2: float = 0.0
    rVy1: float = 0.053
    rVy2: float = -0.073
    rVy3: float = 0.517
    rVy4: float = 35.44
    rVy5: float = 1.9
    rVy6: float = -10.71
    # Rolling resistance moment coefficient (book qsy1): M_y = -qsy1 * F_z * R_0.
    qsy1: float = 0.01
    # Scaling factors (book section 4.3.2); 1 = as identified. Friction mu multiplies lmux, lmuy.
    lFzo: float = 1.0
    lCx: float = 1.0
    lMux: float = 1.0
    lEx: float = 1.0
    lKx: float = 1.0
    lHx: float = 1.0
    lVx: float = 1.0
    lCy: float = 1.0
    lMuy: float = 1.0
    lEy: float = 1.0
    lKy: float = 1.0
    lHy: float = 1.0
    lVy: float = 1.0
    lXal: float = 1.0
    lYka: float = 1.0
    lVyka: float = 1.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ParameterError(f"tire.{f.name}", f"must be a finite number, got {value!r}")
            lo, hi = COEFFICIENT_RANGES.get(f.name, (-_WIDE, _WIDE))
            unit = {"_n": "N", "_m": "m"}.get(f.name[-2:], "")
            check_number(f"tire.{f.name}", value, lo, hi, unit)
        self._check_physical()

    def _check_physical(self) -> None:
        """Refuse coefficient sets no real tire has: no friction peak, a force that reverses at large
        slip, a cornering or slip stiffness of the wrong sign, a zero or negative scaling factor.

        Loads are checked over 0 to 2 FNOMIN (dfz in [-1, 1]), the range the 9-DoF car visits.
        """
        check_number("tire.fz_nominal_n", self.fz_nominal_n, 100.0, 1e5, "N")
        check_number("tire.unloaded_radius_m", self.unloaded_radius_m, 0.1, 2.0, "m")
        if not 0.0 < self.pDx1 <= 3.0:
            raise ParameterError("tire.pDx1", f"peak longitudinal friction must be in (0, 3], got {self.pDx1}")
        if not 0.0 < abs(self.pDy1) <= 3.0:
            raise ParameterError("tire.pDy1", f"peak lateral friction |pDy1| must be in (0, 3], got {self.pDy1}")
        for name in ("pCx1", "pCy1"):
            # sin(C pi/2) is the force left at large slip: C >= 2 reverses it, C <= 0 has no peak.
            if not 0.0 < getattr(self, name) < 2.0:
                raise ParameterError(f"tire.{name}", f"shape factor must be in (0, 2), got {getattr(self, name)}")
        for dfz in (-1.0, 1.0):
            if self.pDx1 + self.pDx2 * dfz <= 0.0:
                raise ParameterError(
                    "tire.pDx2",
                    f"peak longitudinal friction pDx1 + pDx2 dfz must stay positive "
                    f"for loads 0 to 2 FNOMIN, got {self.pDx1 + self.pDx2 * dfz:g} at dfz = {dfz:g}",
                )
            if (self.pDy1 + self.pDy2 * dfz) * self.pDy1 <= 0.0:
                raise ParameterError(
                    "tire.pDy2",
                    f"peak lateral friction pDy1 + pDy2 dfz must keep the sign of pDy1 "
                    f"for loads 0 to 2 FNOMIN, got {self.pDy1 + self.pDy2 * dfz:g} at dfz = {dfz:g}",
                )
            if self.pKx1 + self.pKx2 * dfz <= 0.0:
                raise ParameterError(
                    "tire.pKx2",
                    "longitudinal slip stiffness pKx1 + pKx2 dfz must stay positive "
                    f"for loads 0 to 2 FNOMIN, got {self.pKx1 + self.pKx2 * dfz:g} at dfz = {dfz:g}",
                )
        if self.pKx1 <= 0.0:
            raise ParameterError("tire.pKx1", f"longitudinal slip stiffness must be positive, got {self.pKx1}")
        if self.pKy2 <= 0.0:
            raise ParameterError(
                "tire.pKy2",
                f"must be positive (pKy2 FNOMIN is the load of the largest cornering stiffness), got {self.pKy2}",
            )
        if not 0.0 < self.pKy4 * math.atan(2.0 / self.pKy2) < math.pi:
            raise ParameterError(
                "tire.pKy4",
                f"cornering stiffness changes sign below 2 FNOMIN: pKy4 atan(2 / pKy2) "
                f"must be in (0, pi), got pKy4 = {self.pKy4}",
            )
        if self.pKy1 * math.sin(self.pKy4 * math.atan(1.0 / self.pKy2)) >= 0.0:
            raise ParameterError(
                "tire.pKy1",
                "cornering stiffness must be negative in the ISO convention (the lateral "
                f"force opposes the slide): pKy1 < 0, got {self.pKy1}",
            )
        check_number("tire.qsy1", self.qsy1, 0.0, 0.2)
        for name in ("lFzo", "lCx", "lMux", "lKx", "lCy", "lMuy", "lKy", "lXal", "lYka"):
            if not 0.0 < getattr(self, name) <= 10.0:
                raise ParameterError(f"tire.{name}", f"scaling factor must be in (0, 10], got {getattr(self, name)}")

    # ---- (de)serialisation in the layout of shared/reference/pacejka-2006-205-60R15.json ----
    _GROUPS = (
        "longitudinal_pure",
        "longitudinal_combined",
        "lateral_pure",
        "lateral_combined",
        "rolling_resistance",
        "scaling",
    )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TireParams:
        """Build from a flat mapping or the grouped layout of the reference JSON (unknown keys are errors)."""
        if not isinstance(data, Mapping):
            raise ParameterError("tire", f"must be an object, got {type(data).__name__}")
        flat: dict[str, Any] = {}
        nominal = data.get("nominal", {})
        if "FNOMIN" in nominal:
            flat["fz_nominal_n"] = nominal["FNOMIN"]
        if "UNLOADED_RADIUS" in nominal:
            flat["unloaded_radius_m"] = nominal["UNLOADED_RADIUS"]
        for key, value in data.items():
            if key in ("source", "nominal"):
                continue
            if key in cls._GROUPS:
                if not isinstance(value, Mapping):
                    raise ParameterError(f"tire.{key}", "must be an object of coefficients")
                flat.update(value)
            else:
                flat[key] = value
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(flat) - names)
        if unknown:
            raise ParameterError(f"tire.{unknown[0]}", f"unknown tire coefficient (known: {', '.join(sorted(names))})")
        return cls(**flat)

    def to_dict(self) -> dict[str, float]:
        """Flat mapping of every coefficient (what :meth:`from_dict` reads back)."""
        return dataclasses.asdict(self)


def _mf_atan(m, bx, e):
    """atan(B x - E (B x - atan(B x))), the Magic Formula's inner term.

    E == 0 (a static coefficient, e.g. rEx1 = rEx2 = 0 in the book set) drops the inner atan: the
    result is bit-identical, since B x - 0 * (finite) == B x.
    """
    if isinstance(e, float) and e == 0.0:
        return m.atan(bx)
    return m.atan(bx - e * (bx - m.atan(bx)))


def magic_formula_forces(kappa, alpha_iso_rad, fz_n, mu, tire: TireParams):
    """Combined-slip Magic Formula: wheel-frame (F_x, F_y) in N.

    Args:
      kappa: slip ratio (r_w omega - V_x) / |V_x|, dimensionless; positive when driving.
      alpha_iso_rad: ISO slip angle, rad (positive when the contact point slides to the left).
      fz_n: normal load, N (clipped at 0: a lifted wheel has no force).
      mu: road friction coefficient, dimensionless; scales lambda_mux and lambda_muy.
      tire: coefficients.

    Returns:
      (F_x, F_y), N, in the wheel frame (x forward, y left). Elementwise: works under vmap and jit,
      broadcasting its array arguments.

    By default the transcendental functions are ``core._fastmath``'s vectorisable versions (float32
    error ~2e-7, float64 ~4e-16; forces change by far less than 1e-3 N per kN) and two exact
    identities replace trigonometric calls: cos(atan x) = 1/sqrt(1 + x^2) and, when pKy4 == 2,
    sin(2 atan t) = 2t / (1 + t^2). ``_fastmath.exact_math()`` selects jnp's functions instead.
    """
    # One screen longer than the house limit: the book's equations 4.E1-4.E67 in their own order,
    # so that each line can be checked against its equation; split, the numbering would scatter.
    p = tire
    m = _fastmath.ops()
    fast = m.fast
    fz = jnp.maximum(fz_n, 0.0)
    fz0 = p.fz_nominal_n * p.lFzo
    dfz = (fz - fz0) * (1.0 / fz0) if fast else (fz - fz0) / fz0
    lmux = p.lMux * mu
    lmuy = p.lMuy * mu
    # Vertical shifts degress with friction (book 4.E8).
    lmux_p = _A_MU * lmux / (1.0 + (_A_MU - 1.0) * lmux)
    lmuy_p = _A_MU * lmuy / (1.0 + (_A_MU - 1.0) * lmuy)
    alpha = alpha_iso_rad

    # --- pure longitudinal (4.E9-4.E18) ---
    shx = (p.pHx1 + p.pHx2 * dfz) * p.lHx
    kx = kappa + shx
    cx = p.pCx1 * p.lCx
    mux = (p.pDx1 + p.pDx2 * dfz) * lmux
    dx = mux * fz
    # pEx4 == 0 (static) makes the sign factor exactly 1.
    ex_sign = 1.0 if p.pEx4 == 0.0 else (1.0 - p.pEx4 * jnp.sign(kx))
    ex = jnp.minimum((p.pEx1 + p.pEx2 * dfz + p.pEx3 * dfz * dfz) * ex_sign * p.lEx, 1.0)
    kxk = fz * (p.pKx1 + p.pKx2 * dfz) * m.exp(p.pKx3 * dfz) * p.lKx
    bx = kxk / (cx * dx + _EPS_STIFFNESS)
    svx = fz * (p.pVx1 + p.pVx2 * dfz) * p.lVx * lmux_p
    fx0 = dx * m.sin(cx * _mf_atan(m, bx * kx, ex)) + svx

    # --- pure lateral (4.E19-4.E30), zero camber ---
    shy = (p.pHy1 + p.pHy2 * dfz) * p.lHy
    ay = alpha + shy
    cy = p.pCy1 * p.lCy
    muy = (p.pDy1 + p.pDy2 * dfz) * lmuy
    dy = muy * fz
    ey_sign = 1.0 if p.pEy3 == 0.0 else (1.0 - p.pEy3 * jnp.sign(ay))
    ey = jnp.minimum((p.pEy1 + p.pEy2 * dfz) * ey_sign * p.lEy, 1.0)
    t_ky = fz * (1.0 / (p.pKy2 * fz0))
    if fast and p.pKy4 == 2.0:
        sin_ky = 2.0 * t_ky / (1.0 + t_ky * t_ky)  # sin(2 atan t), exactly
    else:
        sin_ky = m.sin(p.pKy4 * m.atan(t_ky if fast else fz / (p.pKy2 * fz0)))
    kya = p.pKy1 * fz0 * sin_ky * p.lKy
    by = kya / (cy * dy + jnp.where(dy >= 0.0, _EPS_STIFFNESS, -_EPS_STIFFNESS))
    svy = fz * (p.pVy1 + p.pVy2 * dfz) * p.lVy * lmuy_p
    fy0 = dy * m.sin(cy * _mf_atan(m, by * ay, ey)) + svy

    # --- combined longitudinal (4.E50-4.E57) ---
    shxa = p.rHx1
    a_s = alpha + shxa
    bxa = (p.rBx1 + p.rBx3 * 0.0) * m.cos_atan(p.rBx2 * kappa) * p.lXal
    cxa = p.rCx1
    exa = 0.0 if (p.rEx1 == 0.0 and p.rEx2 == 0.0) else jnp.minimum(p.rEx1 + p.rEx2 * dfz, 1.0)
    gxa0 = m.cos(cxa * _mf_atan(m, bxa * shxa, exa))
    gxa = m.cos(cxa * _mf_atan(m, bxa * a_s, exa)) / gxa0
    fx = gxa * fx0

    # --- combined lateral (4.E58-4.E67) ---
    dvyk = muy * fz * (p.rVy1 + p.rVy2 * dfz) * m.cos_atan(p.rVy4 * alpha)
    svyk = dvyk * m.sin(p.rVy5 * m.atan(p.rVy6 * kappa)) * p.lVyka
    shyk = p.rHy1 + p.rHy2 * dfz
    k_s = kappa + shyk
    byk = p.rBy1 * m.cos_atan(p.rBy2 * (alpha - p.rBy3)) * p.lYka
    cyk = p.rCy1
    eyk = 0.0 if (p.rEy1 == 0.0 and p.rEy2 == 0.0) else jnp.minimum(p.rEy1 + p.rEy2 * dfz, 1.0)
    gyk0 = m.cos(cyk * _mf_atan(m, byk * shyk, eyk))
    gyk = m.cos(cyk * _mf_atan(m, byk * k_s, eyk)) / gyk0
    fy = gyk * fy0 + svyk
    return fx, fy


def peak_longitudinal_force_n(fz_n: float, mu: float, tire: TireParams) -> float:
    """The pure-slip peak |F_x| = (pDx1 + pDx2 dfz) lambda_mux F_z (book 4.E11-4.E12), N."""
    dfz = (fz_n - tire.fz_nominal_n * tire.lFzo) / (tire.fz_nominal_n * tire.lFzo)
    return (tire.pDx1 + tire.pDx2 * dfz) * tire.lMux * mu * fz_n


def peak_lateral_force_n(fz_n: float, mu: float, tire: TireParams) -> float:
    """The pure-slip peak |F_y| = |pDy1 + pDy2 dfz| lambda_muy F_z (book 4.E22-4.E23), N."""
    dfz = (fz_n - tire.fz_nominal_n * tire.lFzo) / (tire.fz_nominal_n * tire.lFzo)
    return abs(tire.pDy1 + tire.pDy2 * dfz) * tire.lMuy * mu * fz_n


__all__ = ["TireParams", "COEFFICIENT_RANGES", "magic_formula_forces", "peak_longitudinal_force_n"]
__all__ += ["peak_lateral_force_n", "Array"]
