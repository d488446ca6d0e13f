"""Model terms of polynomial response models and their model matrix.

A term is a product of coded factors with powers: "A" (main effect), "A:B" (two-factor
interaction), "A^2" (pure quadratic). Names follow the order the factors were given in.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
import pandas as pd

INTERCEPT = "Intercept"


@dataclass(frozen=True)
class Term:
    powers: tuple[tuple[str, int], ...]  # ((factor, power), ...), each factor once, power >= 1

    @property
    def name(self) -> str:
        return ":".join(f if p == 1 else f"{f}^{p}" for f, p in self.powers)

    @property
    def order(self) -> int:
        return sum(p for _, p in self.powers)

    @property
    def factors(self) -> tuple[str, ...]:
        return tuple(f for f, _ in self.powers)

    def contains(self, other: "Term") -> bool:
        """True when `other` is a lower-order part of this term (hierarchy: A and B in A:B, A in A^2)."""
        mine = dict(self.powers)
        return other != self and all(f in mine and p <= mine[f] for f, p in other.powers)

    def values(self, coded: pd.DataFrame) -> np.ndarray:
        out = np.ones(len(coded))
        for f, p in self.powers:
            out = out * coded[f].to_numpy(dtype=float) ** p
        return out

    def __str__(self):
        return self.name


def parse_term(name: str) -> Term:
    """Term from its name ("A", "A:B", "A^2")."""
    powers = []
    for part in str(name).split(":"):
        f, _, p = part.partition("^")
        if not f:
            raise ValueError(f"term {name!r}: write terms as A, A:B or A^2")
        try:
            power = int(p) if p else 1
        except ValueError:
            raise ValueError(f"term {name!r}: the power after ^ must be an integer") from None
        powers.append((f, power))
    if len({f for f, _ in powers}) != len(powers):
        raise ValueError(f"term {name!r} repeats a factor; write A^2, not A:A")
    return Term(tuple(powers))


def main_effect_terms(factor_names) -> list[Term]:
    return [Term(((f, 1),)) for f in factor_names]


def interaction_terms(factor_names) -> list[Term]:
    return [Term(((a, 1), (b, 1))) for a, b in combinations(factor_names, 2)]


def quadratic_terms(factor_names) -> list[Term]:
    """The full quadratic model: main effects, two-factor interactions, pure quadratics."""
    names = list(factor_names)
    return main_effect_terms(names) + interaction_terms(names) + [Term(((f, 2),)) for f in names]


def as_terms(terms) -> list[Term]:
    return [t if isinstance(t, Term) else parse_term(t) for t in terms]


def model_matrix(coded: pd.DataFrame, terms) -> pd.DataFrame:
    """Intercept column then one column per term, named by the term."""
    terms = as_terms(terms)
    missing = sorted({f for t in terms for f in t.factors} - set(coded.columns))
    if missing:
        raise ValueError(f"factor columns {missing} needed by the model are not in the table")
    data = {INTERCEPT: np.ones(len(coded))}
    for t in terms:
        data[t.name] = t.values(coded)
    return pd.DataFrame(data, index=coded.index)
