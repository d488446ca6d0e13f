"""Plackett–Burman screening designs by cyclic construction.

Plackett, R. L. & Burman, J. P. (1946) "The design of optimum multifactorial experiments",
Biometrika 33(4), 305–325: for N = 8, 12, 16, 20, 24 the design is the generator row, its N-2
cyclic shifts (each row is the previous one shifted one place to the right), and a row of all
minus signs. Columns beyond the real factors are dummies (they estimate error).
"""
from __future__ import annotations

import numpy as np

from doe.design import Design, factors_for, make_design

# The first rows printed by Plackett & Burman (1946) for these N (also NIST/SEMATECH handbook 5.3.3.5).
GENERATOR_ROWS = {
    8: "+++-+--",
    12: "++-+++---+-",
    16: "++++-+-++--+---",
    20: "++--++++-+-+----++-",
    24: "+++++-+-++--++--+-+----",
}


def generator_row(n_runs: int) -> np.ndarray:
    if n_runs not in GENERATOR_ROWS:
        raise ValueError(
            f"Plackett–Burman designs here have {sorted(GENERATOR_ROWS)} runs, got {n_runs}"
        )
    return np.array([1.0 if s == "+" else -1.0 for s in GENERATOR_ROWS[n_runs]])


def plackett_burman_matrix(n_runs: int) -> np.ndarray:
    """The full N x (N-1) coded matrix in standard order."""
    g = generator_row(n_runs)
    rows = [np.roll(g, shift) for shift in range(n_runs - 1)]
    rows.append(-np.ones(n_runs - 1))
    return np.array(rows)


def smallest_run_count(n_factors: int) -> int:
    for n in sorted(GENERATOR_ROWS):
        if n - 1 >= n_factors:
            return n
    raise ValueError(
        f"{n_factors} factors need more than {max(GENERATOR_ROWS)} runs; "
        "screen fewer factors or split them into groups"
    )


def plackett_burman(factors, n_runs: int | None = None, keep_dummies: bool = True) -> Design:
    """A Plackett–Burman design for `factors` (a sequence, a factor table or a count).

    n_runs: 8, 12, 16, 20 or 24; default the smallest that holds the factors.
    keep_dummies: keep the unused columns as dummy factors (dummy1, ...) in `coded`.
    """
    factors = factors_for(factors)
    k = len(factors)
    n_runs = smallest_run_count(k) if n_runs is None else int(n_runs)
    if n_runs not in GENERATOR_ROWS:
        raise ValueError(f"Plackett–Burman run counts are {sorted(GENERATOR_ROWS)}, got {n_runs}")
    if k > n_runs - 1:
        raise ValueError(f"{k} factors do not fit a {n_runs}-run Plackett–Burman design (at most {n_runs - 1})")
    full = plackett_burman_matrix(n_runs)
    n_dummy = n_runs - 1 - k if keep_dummies else 0
    return make_design(full[:, : k + n_dummy], factors, kind="plackett-burman", dummy_count=n_dummy,
                       notes={"generator_row": GENERATOR_ROWS[n_runs], "n_runs": n_runs})
