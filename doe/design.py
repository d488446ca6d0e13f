"""The Design object every generator returns: coded levels in standard order plus the factors.

The index of `coded` is the standard order (1-based) and survives randomisation, so a randomised
table still says which standard run each row is.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pandas as pd

from doe.factors import Factor, as_factors


@dataclass(frozen=True)
class Design:
    """A designed experiment.

    coded: one column per factor (then one per dummy), coded levels; index `std_order`.
    factors: the real factors, in column order; dummies have no actual units.
    kind: "plackett-burman", "box-behnken", "factorial", "fractional-factorial",
        "central-composite".
    center_points: how many centre runs the table holds.
    notes: what the generator used (generator row, blocks, alpha, defining relation).
    """

    coded: pd.DataFrame
    factors: tuple[Factor, ...]
    kind: str
    center_points: int = 0
    dummies: tuple[str, ...] = ()
    notes: dict = field(default_factory=dict)

    def __post_init__(self):
        names = [f.name for f in self.factors] + list(self.dummies)
        if list(self.coded.columns) != names:
            raise ValueError(
                f"design columns {list(self.coded.columns)} do not match the factors and dummies {names}"
            )

    @property
    def factor_names(self) -> list[str]:
        return [f.name for f in self.factors]

    @property
    def n_runs(self) -> int:
        return len(self.coded)

    def actual(self) -> pd.DataFrame:
        """The runs in actual units (dummy columns dropped), same index as `coded`."""
        out = pd.DataFrame(index=self.coded.index)
        for f in self.factors:
            out[f.name] = f.to_actual(self.coded[f.name].to_numpy(dtype=float))
        return out

    def randomized(self, seed: int) -> "Design":
        """The same runs in a random run order drawn from `seed` (index keeps the standard order)."""
        order = np.random.default_rng(seed).permutation(len(self.coded))
        coded = self.coded.iloc[order]
        notes = dict(self.notes, run_order_seed=int(seed))
        return replace(self, coded=coded, notes=notes)


def make_design(
    coded_levels: np.ndarray,
    factors,
    kind: str,
    center_points: int = 0,
    dummy_count: int = 0,
    notes: dict | None = None,
) -> Design:
    """Wrap a coded matrix (runs x columns) into a Design; the first columns are the factors."""
    factors = as_factors(factors)
    coded_levels = np.asarray(coded_levels, dtype=float)
    if coded_levels.ndim != 2 or coded_levels.shape[1] != len(factors) + dummy_count:
        raise ValueError(
            f"coded matrix has shape {coded_levels.shape}, expected (runs, {len(factors) + dummy_count})"
        )
    dummies = tuple(f"dummy{i + 1}" for i in range(dummy_count))
    clash = sorted(set(dummies) & {f.name for f in factors})
    if clash:
        raise ValueError(f"factor names {clash} are reserved for dummy columns; rename the factors")
    columns = [f.name for f in factors] + list(dummies)
    index = pd.RangeIndex(1, len(coded_levels) + 1, name="std_order")
    coded = pd.DataFrame(coded_levels + 0.0, columns=columns, index=index)  # +0.0: no -0.0 levels
    return Design(coded=coded, factors=factors, kind=kind, center_points=center_points,
                  dummies=dummies, notes=dict(notes or {}))


def factors_for(factors_or_count, prefix: str = "") -> tuple[Factor, ...]:
    """Factors given as a sequence/table, or as a count (then A, B, C, ... coded -1..+1)."""
    if isinstance(factors_or_count, (int, np.integer)):
        k = int(factors_or_count)
        if k < 1:
            raise ValueError(f"need at least one factor, got {k}")
        return tuple(Factor(name=prefix + _letter_name(i), low=-1.0, high=1.0) for i in range(k))
    return as_factors(factors_or_count)


def _letter_name(i: int) -> str:
    # Design-Expert skips I (it reads like 1): A..H, J..Z, then AA, AB, ...
    letters = [c for c in "ABCDEFGHJKLMNOPQRSTUVWXYZ"]
    if i < len(letters):
        return letters[i]
    return letters[i // len(letters) - 1] + letters[i % len(letters)]
