"""Hierarchical backward elimination of insignificant model terms (Design-Expert's "backward"
selection with "maintain hierarchy").

Each step refits and removes the term with the largest p-value above `alpha`, but never a term
that a remaining higher-order term contains (A stays while A:B or A^2 stays), so the reduced model
can be written in actual units without changing its predictions.
"""
from __future__ import annotations

import pandas as pd

from doe.anova import Fit, fit_model
from doe.terms import as_terms


def backward_eliminate(table: pd.DataFrame, response: str, terms, alpha: float = 0.05,
                       factors=None, hierarchical: bool = True,
                       replicate_columns: list[str] | None = None) -> tuple[Fit, pd.DataFrame]:
    """Return the reduced fit and the steps taken (step, removed, p, alpha)."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be between 0 and 1, got {alpha}")
    terms = as_terms(terms)
    if replicate_columns is None:
        replicate_columns = list(dict.fromkeys(f for t in terms for f in t.factors))
    steps = []
    while True:
        fit = fit_model(table, response, terms, factors=factors, replicate_columns=replicate_columns)
        p = fit.anova.set_index("source")["p"]
        candidates = [t for t in terms
                      if not (hierarchical and any(o.contains(t) for o in terms))
                      and pd.notna(p[t.name]) and p[t.name] > alpha]
        if not candidates or len(terms) == 1:
            break
        worst = max(candidates, key=lambda t: p[t.name])
        steps.append({"step": len(steps) + 1, "removed": worst.name, "p": float(p[worst.name]), "alpha": alpha})
        terms = [t for t in terms if t != worst]
    return fit, pd.DataFrame(steps, columns=["step", "removed", "p", "alpha"])
