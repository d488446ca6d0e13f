"""Two-level full and fractional factorial designs.

Standard (Yates) order: the first factor alternates fastest. A fractional factorial 2^(k-p)
writes the p generated factors as products of base-factor columns, e.g. {"D": "A*B*C"} or
{"E": "-A*B"} (Box, Hunter & Hunter, Statistics for Experimenters, ch. 6).
"""
from __future__ import annotations

from itertools import combinations, product
from typing import Mapping

import numpy as np

from doe.design import Design, factors_for, make_design


def full_factorial_matrix(n_factors: int) -> np.ndarray:
    if n_factors < 1:
        raise ValueError(f"need at least one factor, got {n_factors}")
    # product() varies the last position fastest; reverse so the first factor is fastest (Yates).
    return np.array([row[::-1] for row in product((-1.0, 1.0), repeat=n_factors)])


def full_factorial(factors, center_points: int = 0) -> Design:
    factors = factors_for(factors)
    m = full_factorial_matrix(len(factors))
    m = np.vstack([m, np.zeros((center_points, len(factors)))])
    return make_design(m, factors, kind="factorial", center_points=center_points)


def _parse_generator(expression: str, base: list[str]) -> tuple[float, list[int]]:
    text = expression.replace(" ", "")
    sign = 1.0
    if text.startswith("-"):
        sign, text = -1.0, text[1:]
    elif text.startswith("+"):
        text = text[1:]
    words = [w for w in text.split("*") if w]
    unknown = [w for w in words if w not in base]
    if not words or unknown:
        raise ValueError(
            f"generator {expression!r}: write it as a product of base factors {base} joined by '*', "
            f"e.g. '{'*'.join(base[:3])}'; unknown: {unknown}"
        )
    if len(set(words)) != len(words):
        raise ValueError(f"generator {expression!r} repeats a factor")
    return sign, [base.index(w) for w in words]


def fractional_factorial(factors, generators: Mapping[str, str], center_points: int = 0) -> Design:
    """A 2^(k-p) design: base factors are those not named in `generators`, in factor order."""
    factors = factors_for(factors)
    names = [f.name for f in factors]
    unknown = [g for g in generators if g not in names]
    if unknown:
        raise ValueError(f"generated factors {unknown} are not among the factors {names}")
    base = [n for n in names if n not in generators]
    if not base:
        raise ValueError("at least one factor must be a base factor (not generated)")
    base_m = full_factorial_matrix(len(base))
    columns, words = {}, []
    for i, n in enumerate(base):
        columns[n] = base_m[:, i]
    for g, expression in generators.items():
        sign, idx = _parse_generator(expression, base)
        columns[g] = sign * np.prod(base_m[:, idx], axis=1)
        words.append(frozenset([g] + [base[i] for i in idx]))
    m = np.column_stack([columns[n] for n in names])
    if len({tuple(r) for r in m}) < len(m):
        raise ValueError("the generators repeat runs (a generator equals another column); choose independent ones")
    m = np.vstack([m, np.zeros((center_points, len(names)))])
    relation = _defining_relation(words)
    resolution = min(len(w) for w in relation)
    notes = {"generators": dict(generators),
             "defining_relation": sorted("".join(sorted(w)) for w in relation),
             "resolution": resolution}
    return make_design(m, factors, kind="fractional-factorial", center_points=center_points, notes=notes)


def _defining_relation(words: list[frozenset]) -> list[frozenset]:
    # all products of the generator words (symmetric differences), identity excluded
    out = set()
    for r in range(1, len(words) + 1):
        for combo in combinations(words, r):
            w = frozenset()
            for c in combo:
                w = w ^ c
            if w:
                out.add(w)
    return list(out)
