"""Factors of a designed experiment and the coded <-> actual conversion.

Coded level x and actual value a are related by a = centre + x * half_range, so -1 is the low
and +1 the high level (Design-Expert's convention; axial points of a CCD go beyond +-1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

FACTOR_TABLE_COLUMNS = ("name", "unit", "low", "high")


@dataclass(frozen=True)
class Factor:
    """One factor: `low`/`high` are the actual values at coded -1/+1, in `unit`."""

    name: str
    low: float
    high: float
    unit: str = "1"  # "1": dimensionless (friction and restitution coefficients)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"a factor needs a non-empty name, got {self.name!r}")
        low, high = float(self.low), float(self.high)
        if not (np.isfinite(low) and np.isfinite(high)):
            raise ValueError(f"factor {self.name!r}: low and high must be finite, got {low}, {high}")
        if not low < high:
            raise ValueError(
                f"factor {self.name!r}: low level ({low}) must be below the high level ({high}); "
                "swap them if they were entered the other way round"
            )
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    @property
    def centre(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def half_range(self) -> float:
        return 0.5 * (self.high - self.low)

    def to_coded(self, actual):
        return (np.asarray(actual, dtype=float) - self.centre) / self.half_range

    def to_actual(self, coded):
        return self.centre + np.asarray(coded, dtype=float) * self.half_range


def factors_from_table(table: pd.DataFrame) -> tuple[Factor, ...]:
    """Factors from a table with columns name, low, high and optionally unit."""
    missing = [c for c in ("name", "low", "high") if c not in table.columns]
    if missing:
        raise ValueError(
            f"a factor table needs columns name, low, high (and optionally unit); missing {missing}"
        )
    units = table["unit"] if "unit" in table.columns else ["1"] * len(table)
    factors = tuple(
        Factor(name=str(n), low=float(lo), high=float(hi), unit=str(u))
        for n, lo, hi, u in zip(table["name"], table["low"], table["high"], units)
    )
    check_unique_names(factors)
    return factors


def factors_table(factors: Iterable[Factor]) -> pd.DataFrame:
    """The factor table (name, unit, low, high) for `factors`; the inverse of factors_from_table."""
    rows = [(f.name, f.unit, f.low, f.high) for f in factors]
    return pd.DataFrame(rows, columns=list(FACTOR_TABLE_COLUMNS))


def as_factors(factors) -> tuple[Factor, ...]:
    """Accept a factor table or a sequence of Factor and return a tuple of Factor."""
    if isinstance(factors, pd.DataFrame):
        return factors_from_table(factors)
    out = tuple(factors)
    bad = [f for f in out if not isinstance(f, Factor)]
    if bad:
        raise ValueError(f"expected Factor objects or a factor table, got {bad[:3]}")
    check_unique_names(out)
    return out


def check_unique_names(factors: Sequence[Factor]) -> None:
    names = [f.name for f in factors]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"factor names must be unique; repeated: {dupes}")


def to_coded(actual: pd.DataFrame, factors) -> pd.DataFrame:
    """Copy of `actual` with each factor's column converted to coded levels (others untouched)."""
    out = actual.copy()
    for f in as_factors(factors):
        if f.name not in out.columns:
            raise ValueError(f"column {f.name!r} missing; the table has {list(out.columns)}")
        out[f.name] = f.to_coded(out[f.name].to_numpy(dtype=float))
    return out


def to_actual(coded: pd.DataFrame, factors) -> pd.DataFrame:
    """Copy of `coded` with each factor's column converted to actual units (others untouched)."""
    out = coded.copy()
    for f in as_factors(factors):
        if f.name not in out.columns:
            raise ValueError(f"column {f.name!r} missing; the table has {list(out.columns)}")
        out[f.name] = f.to_actual(out[f.name].to_numpy(dtype=float))
    return out
