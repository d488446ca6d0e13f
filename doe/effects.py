"""Standardized effects of a screening fit, ranked for a Pareto chart.

Effect = 2 x coded coefficient (the change from the low to the high level); the standardized
effect is its t-value. The chart's reference lines are the two-sided t limit at `alpha` and the
Bonferroni limit at alpha / (number of effects), as Design-Expert draws them.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from doe.anova import Fit
from doe.terms import INTERCEPT


def standardized_effects(fit: Fit, alpha: float = 0.05) -> pd.DataFrame:
    """Columns: term, coefficient, effect, t, abs_t, p, significant, rank, t_limit, bonferroni_limit;
    sorted by |t|, largest first."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be between 0 and 1, got {alpha}")
    c = fit.coefficients[fit.coefficients["term"] != INTERCEPT].copy()
    df_res = float(fit.results.df_resid)
    if df_res <= 0:
        raise ValueError("the screening fit has no residual degrees of freedom; keep dummy columns "
                         "out of the model or add runs so that effects can be tested")
    m = len(c)
    out = pd.DataFrame({
        "term": c["term"].to_numpy(),
        "coefficient": c["coefficient"].to_numpy(),
        "effect": 2 * c["coefficient"].to_numpy(),
        "t": c["t"].to_numpy(),
        "abs_t": np.abs(c["t"].to_numpy()),
        "p": c["p"].to_numpy(),
    })
    out["significant"] = out["p"] < alpha
    out = out.sort_values("abs_t", ascending=False, kind="mergesort").reset_index(drop=True)
    out["rank"] = np.arange(1, m + 1)
    out["t_limit"] = stats.t.ppf(1 - alpha / 2, df_res)
    out["bonferroni_limit"] = stats.t.ppf(1 - alpha / (2 * m), df_res)
    return out
