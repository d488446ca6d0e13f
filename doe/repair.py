"""Which cell of a published design table makes it consistent with the published ANOVA?

Candidates, each tried against every printed ANOVA number (to printed precision):
  one design cell set to another allowed level; two cells of one column swapped (a row-pair
  transposition, which keeps the column balanced); one response cell re-solved (the value that best
  matches the printed sums of squares). A candidate is "consistent" when all printed numbers agree.
The fits here are plain least squares (the same algebra as doe.anova, without statsmodels, so that
hundreds of candidates take well under a second); the report refits the winners with doe.anova.
"""
from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd
from scipy import optimize, special

from doe.terms import as_terms


def _fast_anova(X: np.ndarray, y: np.ndarray, groups: np.ndarray, names: list[str]) -> dict | None:
    n, p = X.shape
    try:
        xtx_inv = np.linalg.inv(X.T @ X)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(xtx_inv)) or np.linalg.matrix_rank(X) < p:
        return None
    b = xtx_inv @ X.T @ y
    r = y - X @ b
    sse = float(r @ r)
    sst = float(((y - y.mean()) ** 2).sum())
    df_res = n - p
    mse = sse / df_res if df_res > 0 else np.nan
    out = {}

    def put(src, ss, df, err_ms=mse, err_df=df_res):
        ms = ss / df if df > 0 else np.nan
        F = ms / err_ms if err_ms and np.isfinite(err_ms) and err_ms > 0 else np.nan
        pv = float(special.fdtrc(df, err_df, F)) if np.isfinite(F) else np.nan  # = stats.f.sf, faster
        out[src] = {"sum_sq": ss, "df": df, "mean_sq": ms, "F": F, "p": pv}

    put("Model", sst - sse, p - 1)
    for j, name in enumerate(names, start=1):
        put(name, b[j] ** 2 / xtx_inv[j, j], 1)
    put("Residual", sse, df_res, np.nan)
    ss_pe, df_pe = _pure_error(groups, y)
    if df_pe > 0 and df_res - df_pe > 0:
        put("Lack of Fit", sse - ss_pe, df_res - df_pe, ss_pe / df_pe, df_pe)
        put("Pure Error", ss_pe, df_pe, np.nan)
    put("Cor Total", sst, n - 1, np.nan)
    out["Cor Total"]["mean_sq"] = np.nan
    return out


def _pure_error(settings: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    _, label = np.unique(np.round(settings, 9), axis=0, return_inverse=True)
    label = label.ravel()
    counts = np.bincount(label)
    means = np.bincount(label, weights=y) / counts
    return float(((y - means[label]) ** 2).sum()), int((counts - 1).sum())


def _matrix(x: np.ndarray, powers: list[list[tuple[int, int]]]) -> np.ndarray:
    cols = [np.ones(len(x))]
    for term in powers:
        c = np.ones(len(x))
        for j, p in term:
            c = c * x[:, j] ** p
        cols.append(c)
    return np.column_stack(cols)


def _score(anova: dict | None, printed: pd.DataFrame) -> tuple[int, float]:
    """(number of printed cells that disagree, worst deviation in half-units)."""
    if anova is None:
        return len(printed), np.inf
    bad, worst = 0, 0.0
    for src, q, pn in zip(printed["source"], printed["quantity"], printed["printed"]):
        v = anova.get(src, {}).get(q, np.nan)
        if not pn.agrees(v):
            bad += 1
        if np.isfinite(v) and not pn.upper_bound:
            worst = max(worst, abs(v - pn.value) / pn.half_unit)
        elif not np.isfinite(v):
            worst = np.inf
    return bad, worst


def find_repairs(table: pd.DataFrame, factor_columns: list[str], response: str, terms,
                 printed: pd.DataFrame, levels=(-1.0, 0.0, 1.0), include_swaps: bool = True,
                 response_decimals: int = 2) -> pd.DataFrame:
    """All single-cell (and same-column two-cell swap) edits, best first.

    printed: doe.published.read_printed_anova's long table. A re-solved response is rounded to
    `response_decimals` (the table's printed precision). Columns of the result: kind, changes
    (list of (row, column, old, new)), description, disagreeing (printed cells that still disagree),
    worst_half_units, consistent.
    """
    terms = as_terms(terms)
    names = [t.name for t in terms]
    x0 = table[factor_columns].astype(float)
    y0 = table[response].astype(float).to_numpy()
    rows = list(table.index)
    unknown = sorted({f for t in terms for f in t.factors} - set(factor_columns))
    if unknown:
        raise ValueError(f"model terms use {unknown}, which are not among the factor columns {factor_columns}")
    powers = [[(factor_columns.index(f), p) for f, p in t.powers] for t in terms]

    def evaluate(x: pd.DataFrame, y: np.ndarray):
        xa = x.to_numpy()
        return _score(_fast_anova(_matrix(xa, powers), y, xa, names), printed)

    results = []

    def add(kind, changes, x, y):
        bad, worst = evaluate(x, y)
        desc = "; ".join(f"row {r}, {c}: {_fmt(o)} -> {_fmt(n)}" for r, c, o, n in changes)
        results.append({"kind": kind, "changes": changes, "description": desc, "disagreeing": bad,
                        "worst_half_units": worst, "consistent": bad == 0})

    add("as printed", [], x0, y0)
    for r in rows:
        for c in factor_columns:
            old = float(x0.loc[r, c])
            for new in levels:
                if abs(new - old) > 1e-12:
                    x = x0.copy()
                    x.loc[r, c] = new
                    add("design cell", [(r, c, old, new)], x, y0)
    if include_swaps:
        for c in factor_columns:
            for r1, r2 in combinations(rows, 2):
                a, b = float(x0.loc[r1, c]), float(x0.loc[r2, c])
                if abs(a - b) > 1e-12:
                    x = x0.copy()
                    x.loc[r1, c], x.loc[r2, c] = b, a
                    add("swap", [(r1, c, a, b), (r2, c, b, a)], x, y0)
    ss_rows = printed[printed["quantity"] == "sum_sq"]
    span = float(np.ptp(y0)) or 1.0
    X0 = _matrix(x0.to_numpy(), powers)
    for pos, r in enumerate(rows):
        def loss(v, pos=pos):
            y = y0.copy()
            y[pos] = v
            a = _fast_anova(X0, y, x0.to_numpy(), names)
            if a is None:
                return np.inf
            return sum(((a.get(s, {}).get("sum_sq", np.nan) - pn.value) / pn.half_unit) ** 2
                       for s, pn in zip(ss_rows["source"], ss_rows["printed"]))
        grid = np.linspace(y0.min() - span, y0.max() + span, 61)
        g = grid[int(np.argmin([loss(v) for v in grid]))]
        step = grid[1] - grid[0]
        res = optimize.minimize_scalar(loss, bounds=(g - step, g + step), method="bounded",
                                       options={"xatol": 1e-7})
        v = float(np.round(res.x, response_decimals))
        y = y0.copy()
        y[pos] = v
        add("response cell", [(r, response, float(y0[pos]), v)], x0, y)
    out = pd.DataFrame(results)
    return out.sort_values(["disagreeing", "worst_half_units"], kind="mergesort").reset_index(drop=True)


def _fmt(v: float) -> str:
    v = float(v)
    if v == 0:
        return "0"
    if abs(abs(v) - 1) < 1e-12:
        return "+1" if v > 0 else "-1"
    return f"{v:g}"
