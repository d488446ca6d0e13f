"""Central composite designs: a two-level factorial cube, 2k axial points at +-alpha, centre runs.

Alpha (Myers, Montgomery & Anderson-Cook, Response Surface Methodology, ch. 7):
"rotatable" alpha = F^(1/4) with F factorial runs; "orthogonal" alpha = (F (sqrt(N) - sqrt(F))^2 / 4)^(1/4)
with N all runs; "face-centred" alpha = 1; or a number.
"""
from __future__ import annotations

import numpy as np

from doe.design import Design, factors_for, make_design
from doe.factorial import full_factorial_matrix

ALPHA_RULES = ("rotatable", "orthogonal", "face-centred")


def ccd_alpha(n_factors: int, alpha, n_factorial: int, n_total: int) -> float:
    if isinstance(alpha, str):
        if alpha == "rotatable":
            return n_factorial ** 0.25
        if alpha == "orthogonal":
            return (n_factorial * (np.sqrt(n_total) - np.sqrt(n_factorial)) ** 2 / 4.0) ** 0.25
        if alpha in ("face-centred", "face-centered"):
            return 1.0
        raise ValueError(f"alpha must be one of {ALPHA_RULES} or a positive number, got {alpha!r}")
    value = float(alpha)
    if not value > 0:
        raise ValueError(f"alpha must be positive, got {value}")
    return value


def central_composite(factors, alpha="rotatable", center_points: int = 6) -> Design:
    factors = factors_for(factors)
    k = len(factors)
    if k < 2:
        raise ValueError("a central composite design needs at least 2 factors")
    if center_points < 0:
        raise ValueError(f"center_points must be >= 0, got {center_points}")
    cube = full_factorial_matrix(k)
    n_total = len(cube) + 2 * k + center_points
    a = ccd_alpha(k, alpha, len(cube), n_total)
    axial = np.zeros((2 * k, k))
    for i in range(k):
        axial[2 * i, i], axial[2 * i + 1, i] = -a, a
    m = np.vstack([cube, axial, np.zeros((center_points, k))])
    return make_design(m, factors, kind="central-composite", center_points=center_points,
                       notes={"alpha": a, "alpha_rule": alpha})
