"""Box–Behnken response-surface designs for 3–7 factors.

Box, G. E. P. & Behnken, D. W. (1960) "Some new three level designs for the study of quantitative
variables", Technometrics 2(4), 455–475. Each block names the factors that run a two-level
factorial while the others sit at 0; centre runs are appended. For 3–5 factors the blocks are all
pairs (the classic 2^2 blocks); for 6 and 7 factors they are the published 3-factor blocks
(a partially balanced and a balanced incomplete block design: every row of their tables).
"""
from __future__ import annotations

from itertools import combinations, product

import numpy as np

from doe.design import Design, factors_for, make_design

# Factor indices (0-based) of each block, in the order Box & Behnken (1960) print the rows.
_BLOCKS_6 = ((0, 1, 3), (1, 2, 4), (2, 3, 5), (0, 3, 4), (1, 4, 5), (0, 2, 5))
_BLOCKS_7 = ((3, 4, 5), (0, 5, 6), (1, 4, 6), (0, 1, 3), (2, 3, 6), (0, 2, 4), (1, 2, 5))

# Design-Expert's default centre-run counts.
DEFAULT_CENTER_POINTS = {3: 5, 4: 5, 5: 6, 6: 6, 7: 6}


def box_behnken_blocks(n_factors: int) -> tuple[tuple[int, ...], ...]:
    if n_factors in (3, 4, 5):
        return tuple(combinations(range(n_factors), 2))
    if n_factors == 6:
        return _BLOCKS_6
    if n_factors == 7:
        return _BLOCKS_7
    raise ValueError(f"Box–Behnken designs here take 3 to 7 factors, got {n_factors}; "
                     "use a central composite design for 2 factors")


def box_behnken_matrix(n_factors: int, center_points: int) -> np.ndarray:
    """Coded matrix: each block's factorial (first factor slowest, as printed), then the centres."""
    if center_points < 0:
        raise ValueError(f"center_points must be >= 0, got {center_points}")
    rows = []
    for block in box_behnken_blocks(n_factors):
        for signs in product((-1.0, 1.0), repeat=len(block)):
            row = np.zeros(n_factors)
            row[list(block)] = signs
            rows.append(row)
    rows.extend(np.zeros(n_factors) for _ in range(center_points))
    return np.array(rows)


def box_behnken(factors, center_points: int | None = None) -> Design:
    """A Box–Behnken design for `factors` (sequence, factor table or count, 3 to 7 factors)."""
    factors = factors_for(factors)
    k = len(factors)
    blocks = box_behnken_blocks(k)
    n0 = DEFAULT_CENTER_POINTS[k] if center_points is None else int(center_points)
    return make_design(box_behnken_matrix(k, n0), factors, kind="box-behnken", center_points=n0,
                       notes={"blocks": [[factors[i].name for i in b] for b in blocks]})
