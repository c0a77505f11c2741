"""The convex approximation as a drop-in constraint for other planners: h(v_x, a_x, a_y, a_psi) <= 0.

One constraint vector, the same in every form (numpy here, a CasADi ``Function``, generated C, JSON):

    h[0]          = (a_x / alpha)^2 + (a_y / beta)^2 - 1             ellipse, dimensionless
    h[1]          = a_X^min(v_x) - a_x                               m/s^2
    h[2]          = a_x - a_X^max(v_x)                               m/s^2
    h[3 + i]      = A[i] . (a_x, a_y, a_psi) - b[i]                  units of row i

with v_x in m/s, a_x and a_y in m/s^2 (body frame), a_psi in rad/s^2. Every row is <= 0 exactly
when ``ConvexApproximation.contains`` accepts the point (tol = 0): the a_X polynomials are evaluated
as they are, also outside ``v_range_mps`` (clip v_x yourself to hold them at their ends).

Pure numerics: the file writers are in ``nearlimits.storage.exports``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ._errors import ParameterError
from .approximation import ConvexApproximation

INPUT_NAMES = ("v_x", "a_x", "a_y", "a_psi")
"""Inputs of the exported function, in order: m/s, m/s^2, m/s^2, rad/s^2."""

SCHEMA_ID = "urn:nearlimits:schema:convex-approximation:1"
"""$id of the JSON Schema of :func:`constraint_json` (shipped as data/schemas/convex-approximation-1.json)."""


def row_names(approx: ConvexApproximation) -> list[str]:
    """Names of the rows of h, in order: 'ellipse', 'ax_min', 'ax_max', 'polytope_0', ..."""
    return ["ellipse", "ax_min", "ax_max"] + [f"polytope_{i}" for i in range(len(approx.b))]


def constraint_values(approx: ConvexApproximation, v_x, a_x, a_y, a_psi) -> np.ndarray:
    """h at points (broadcast arrays), shape (..., 3 + len(b)); numpy float64."""
    v, ax, ay, ap = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (v_x, a_x, a_y, a_psi)))
    return np.stack(_rows(approx, v, ax, ay, ap), axis=-1)


def _rows(approx: ConvexApproximation, v, ax, ay, ap) -> list:
    """The rows of h as expressions of numpy arrays or CasADi symbols (one formula for both)."""
    rows = [
        (ax / approx.alpha_mps2) ** 2 + (ay / approx.beta_mps2) ** 2 - 1.0,
        approx.ax_min(v) - ax,
        ax - approx.ax_max(v),
    ]
    rows += [a0 * ax + a1 * ay + a2 * ap - bi for (a0, a1, a2), bi in zip(approx.A, approx.b, strict=True)]
    return rows


def constraint_function(approx: ConvexApproximation, name: str = "nearlimits_h") -> ca.Function:
    """CasADi ``Function`` name(v_x, a_x, a_y, a_psi) -> h (a column of 3 + len(b) rows), SX-based,
    so it inlines in a user's NLP and can be differentiated, serialized and code-generated."""
    if not name.isidentifier() or not name.isascii():
        raise ParameterError("name", f"must be a C identifier, got {name!r}")
    syms = [ca.SX.sym(n) for n in INPUT_NAMES]
    h = ca.vertcat(*_rows(approx, *syms))
    return ca.Function(name, syms, [h], list(INPUT_NAMES), ["h"])


def c_sources(approx: ConvexApproximation, name: str = "nearlimits_h") -> tuple[str, str]:
    """(C source, header) of the constraint.

    The source is CasADi's generated code of :func:`constraint_function` (its usual entry points
    ``name``, ``name_work``, ...) plus one plain wrapper declared in the small header:
    ``int name_eval(double v_x, double a_x, double a_y, double a_psi, double *h)`` writes the
    ``NAME_N_ROWS`` rows of h and returns 0 on success.
    """
    f = constraint_function(approx, name)
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_real": "double"})
    cg.add(f)
    upper = name.upper()
    n = f.size1_out(0)
    wrapper = f"""
/* nearlimits: plain wrapper, see {name}.h */
int {name}_eval(double v_x, double a_x, double a_y, double a_psi, double *h) {{
  const casadi_real in[4] = {{v_x, a_x, a_y, a_psi}};
  const casadi_real *arg[{max(f.sz_arg(), 4)}] = {{in, in + 1, in + 2, in + 3}};
  casadi_real *res[{max(f.sz_res(), 1)}] = {{h}};
  casadi_int iw[{max(f.sz_iw(), 1)}];
  casadi_real w[{max(f.sz_w(), 1)}];
  return {name}(arg, res, iw, w, 0);
}}
"""
    rows = "\n".join(f" *   h[{i}]: {r}" for i, r in enumerate(row_names(approx)))
    source = " ".join(approx.source.replace("*/", "* /").split())  # safe inside a C comment
    header = f"""/* {name}.h: nearlimits convex approximation as h(v_x, a_x, a_y, a_psi) <= 0.
 * Source: {source}; road friction mu = {approx.mu:g}; a_X bounds fitted over
 * v_x in [{approx.v_range_mps[0]:g}, {approx.v_range_mps[1]:g}] m/s.
 * Inputs: v_x m/s, a_x m/s^2, a_y m/s^2 (body frame), a_psi rad/s^2. Rows:
{rows}
 */
#ifndef {upper}_H
#define {upper}_H
#ifdef __cplusplus
extern "C" {{
#endif

#define {upper}_N_ROWS {n}

/* Writes the {n} rows of h (every one <= 0 when feasible); returns 0 on success. */
int {name}_eval(double v_x, double a_x, double a_y, double a_psi, double *h);

#ifdef __cplusplus
}}
#endif
#endif
"""
    return cg.dump() + wrapper, header


def constraint_json(approx: ConvexApproximation) -> dict[str, Any]:
    """The halfspace and ellipse data, self-describing, valid against the shipped JSON Schema."""
    return {
        "$schema": SCHEMA_ID,
        "format": "nearlimits-convex-approximation",
        "version": 1,
        "inputs": [
            {"name": "v_x", "unit": "m/s"},
            {"name": "a_x", "unit": "m/s^2"},
            {"name": "a_y", "unit": "m/s^2"},
            {"name": "a_psi", "unit": "rad/s^2"},
        ],
        "rows": row_names(approx),
        "ellipse": {"alpha_mps2": approx.alpha_mps2, "beta_mps2": approx.beta_mps2},
        "ax_bounds": {
            "min_coeffs": list(approx.ax_min_coeffs),
            "max_coeffs": list(approx.ax_max_coeffs),
            "order": "lowest first, a_X(v) = c0 + c1 v + ...",
            "v_range_mps": list(approx.v_range_mps),
        },
        "polytope": {"columns": ["a_x", "a_y", "a_psi"], "A": [list(r) for r in approx.A], "b": list(approx.b)},
        "mu": approx.mu,
        "source": approx.source,
    }


def approximation_from_constraint_json(data: dict[str, Any]) -> ConvexApproximation:
    """Inverse of :func:`constraint_json` (validated by ``ConvexApproximation``)."""
    try:
        return ConvexApproximation(
            alpha_mps2=data["ellipse"]["alpha_mps2"],
            beta_mps2=data["ellipse"]["beta_mps2"],
            A=data["polytope"]["A"],
            b=data["polytope"]["b"],
            ax_min_coeffs=data["ax_bounds"]["min_coeffs"],
            ax_max_coeffs=data["ax_bounds"]["max_coeffs"],
            v_range_mps=tuple(data["ax_bounds"]["v_range_mps"]),
            mu=data["mu"],
            source=data["source"],
        )
    except (KeyError, TypeError) as exc:
        raise ParameterError("approximation", f"not a nearlimits constraint JSON: missing or malformed {exc}") from None


__all__ = [
    "INPUT_NAMES",
    "SCHEMA_ID",
    "row_names",
    "constraint_values",
    "constraint_function",
    "c_sources",
    "constraint_json",
    "approximation_from_constraint_json",
]
