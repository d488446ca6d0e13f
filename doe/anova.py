"""OLS fits of polynomial models on coded factors and the ANOVA table Design-Expert prints.

Rows: Model, each term (Type III "partial" sum of squares: the rise in residual SS when that term
alone is dropped, b^2 / [(X'X)^-1]_jj; equal to the sequential SS for an orthogonal design),
Residual, Lack of Fit and Pure Error (when runs are replicated), Cor Total.
Fit statistics follow Design-Expert's definitions:
  CV% = 100 sqrt(MSE) / mean(y);  R^2 = 1 - SSE/SST;  adj R^2 = 1 - MSE / (SST/(n-1));
  pred R^2 = 1 - PRESS/SST with PRESS = sum (e_i / (1 - h_ii))^2;
  adequate precision = (max yhat - min yhat) / sqrt(p MSE / n), p model parameters (the mean
  prediction variance over the design points is p MSE / n).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from math import comb

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats

from doe.factors import Factor, as_factors
from doe.terms import INTERCEPT, Term, as_terms, main_effect_terms, model_matrix, parse_term, quadratic_terms

ANOVA_COLUMNS = ["source", "sum_sq", "df", "mean_sq", "F", "p"]


@dataclass(frozen=True)
class Fit:
    """One fitted model. `coefficients` are in coded units; `actual_coefficients` in the factors'
    units (present when factors were given)."""

    response: str
    terms: tuple[Term, ...]
    data: pd.DataFrame              # the coded factor columns and the response that were fitted
    results: object                 # statsmodels RegressionResults
    anova: pd.DataFrame
    statistics: pd.DataFrame        # statistic, value
    coefficients: pd.DataFrame      # term, coefficient, std_error, t, p, ci_low_95, ci_high_95
    actual_coefficients: pd.DataFrame | None
    factors: tuple[Factor, ...] | None

    @property
    def term_names(self) -> list[str]:
        return [t.name for t in self.terms]

    def statistic(self, name: str) -> float:
        s = self.statistics.set_index("statistic")["value"]
        if name not in s.index:
            raise ValueError(f"no statistic {name!r}; have {list(s.index)}")
        return float(s[name])

    def predict(self, coded_points: pd.DataFrame) -> np.ndarray:
        return predict(self.coefficients, coded_points)


def fit_model(table: pd.DataFrame, response: str, terms, factors=None,
              replicate_columns: list[str] | None = None) -> Fit:
    """OLS fit of `response` on the model `terms` (coded columns of `table`).

    factors: Factor objects (or a factor table) of the coded columns, for actual-unit coefficients.
    replicate_columns: the columns whose identical settings mark replicated runs for pure error
        (default: the factors the terms use).
    """
    terms = as_terms(terms)
    if not terms:
        raise ValueError("the model needs at least one term")
    if response not in table.columns:
        raise ValueError(f"response column {response!r} not in the table; it has {list(table.columns)}")
    y = pd.to_numeric(table[response], errors="coerce").to_numpy(dtype=float)
    if not np.isfinite(y).all():
        bad = list(table.index[~np.isfinite(y)])
        raise ValueError(f"response {response!r} is missing or not a number in rows {bad}")
    used = list(dict.fromkeys(f for t in terms for f in t.factors))
    X = model_matrix(table[used].apply(pd.to_numeric, errors="raise"), terms)
    n, p = X.shape
    if n <= p - 1:
        raise ValueError(f"{n} runs cannot estimate {p} coefficients; drop terms or add runs")
    if np.linalg.matrix_rank(X.to_numpy()) < p:
        raise ValueError(f"the model terms are aliased in this design (rank {np.linalg.matrix_rank(X.to_numpy())} "
                         f"< {p}); drop terms such as {_aliased_terms(X)}")
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore")
        res = sm.OLS(y, X).fit()
    reps = used if replicate_columns is None else list(replicate_columns)
    anova = _anova_table(X, y, res, table[reps], terms)
    stats_table = _statistics(X, y, res)
    coef = _coefficient_table(res, X)
    fs = None if factors is None else as_factors(factors)
    actual = None
    if fs is not None:
        actual = actual_coefficients(coef, fs)
    data = table[used + [response]].copy()
    return Fit(response=response, terms=tuple(terms), data=data, results=res, anova=anova,
               statistics=stats_table, coefficients=coef, actual_coefficients=actual, factors=fs)


def fit_main_effects(table: pd.DataFrame, response: str, factor_names, factors=None) -> Fit:
    """First-order (screening) model: intercept and main effects."""
    return fit_model(table, response, main_effect_terms(factor_names), factors=factors)


def fit_quadratic(table: pd.DataFrame, response: str, factor_names, factors=None) -> Fit:
    """Full quadratic (response-surface) model."""
    return fit_model(table, response, quadratic_terms(factor_names), factors=factors)


def _aliased_terms(X: pd.DataFrame) -> list[str]:
    out, kept = [], []
    for c in X.columns:
        trial = kept + [c]
        if np.linalg.matrix_rank(X[trial].to_numpy()) < len(trial):
            out.append(c)
        else:
            kept.append(c)
    return out


def _row(source, ss, df, mse=np.nan, df_err=np.nan):
    ms = ss / df if df > 0 else np.nan
    F = ms / mse if (np.isfinite(mse) and mse > 0) else np.nan
    p = float(stats.f.sf(F, df, df_err)) if np.isfinite(F) else np.nan
    return {"source": source, "sum_sq": float(ss), "df": int(df), "mean_sq": float(ms), "F": float(F), "p": p}


def _anova_table(X: pd.DataFrame, y: np.ndarray, res, reps: pd.DataFrame, terms) -> pd.DataFrame:
    n, p = X.shape
    sst = float(((y - y.mean()) ** 2).sum())
    sse = float(res.ssr)
    df_res = n - p
    mse = sse / df_res if df_res > 0 else np.nan
    xtx_inv = np.linalg.inv(X.to_numpy().T @ X.to_numpy())
    b = res.params.to_numpy()
    rows = [_row("Model", sst - sse, p - 1, mse, df_res)]
    for j, t in enumerate(terms, start=1):
        rows.append(_row(t.name, b[j] ** 2 / xtx_inv[j, j], 1, mse, df_res))
    rows.append(_row("Residual", sse, df_res))
    ss_pe, df_pe = pure_error(reps, y)
    df_lof = df_res - df_pe
    if df_pe > 0 and df_lof > 0:
        mse_pe = ss_pe / df_pe
        rows.append(_row("Lack of Fit", sse - ss_pe, df_lof, mse_pe, df_pe))
        rows.append(_row("Pure Error", ss_pe, df_pe))
    total = _row("Cor Total", sst, n - 1)
    total["mean_sq"] = np.nan  # Design-Expert leaves it blank
    rows.append(total)
    return pd.DataFrame(rows, columns=ANOVA_COLUMNS)


def pure_error(settings: pd.DataFrame, y: np.ndarray) -> tuple[float, int]:
    """Sum of squares and df of replicated runs (rows with identical `settings`)."""
    keys = [tuple(r) for r in np.round(settings.to_numpy(dtype=float), 9)]
    groups: dict[tuple, list[float]] = {}
    for k, v in zip(keys, y):
        groups.setdefault(k, []).append(v)
    ss = sum(float(((np.array(v) - np.mean(v)) ** 2).sum()) for v in groups.values())
    df = sum(len(v) - 1 for v in groups.values())
    return ss, df


def _statistics(X: pd.DataFrame, y: np.ndarray, res) -> pd.DataFrame:
    n, p = X.shape
    sse, sst = float(res.ssr), float(((y - y.mean()) ** 2).sum())
    df_res = n - p
    mse = sse / df_res if df_res > 0 else np.nan
    Xa = X.to_numpy()
    h = np.einsum("ij,jk,ik->i", Xa, np.linalg.inv(Xa.T @ Xa), Xa)
    e = y - res.fittedvalues.to_numpy()
    press = float(((e / (1 - h)) ** 2).sum()) if np.all(h < 1 - 1e-9) else np.nan
    yhat = res.fittedvalues.to_numpy()
    values = {
        "std_dev": np.sqrt(mse),
        "mean": float(y.mean()),
        "cv_percent": 100 * np.sqrt(mse) / float(y.mean()) if y.mean() != 0 else np.nan,
        "r_squared": 1 - sse / sst if sst > 0 else np.nan,
        "adj_r_squared": 1 - mse / (sst / (n - 1)) if sst > 0 else np.nan,
        "pred_r_squared": 1 - press / sst if sst > 0 else np.nan,
        "press": press,
        "adeq_precision": (yhat.max() - yhat.min()) / np.sqrt(p * mse / n) if mse > 0 else np.nan,
        "n_runs": n,
        "n_parameters": p,
    }
    return pd.DataFrame({"statistic": list(values), "value": [float(v) for v in values.values()]})


def _coefficient_table(res, X: pd.DataFrame) -> pd.DataFrame:
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore")
        ci = res.conf_int(0.05) if res.df_resid > 0 else pd.DataFrame(np.nan, index=X.columns, columns=[0, 1])
        out = pd.DataFrame({
            "term": list(X.columns),
            "coefficient": res.params.to_numpy(),
            "std_error": np.asarray(res.bse) if res.df_resid > 0 else np.nan,
            "t": np.asarray(res.tvalues) if res.df_resid > 0 else np.nan,
            "p": np.asarray(res.pvalues) if res.df_resid > 0 else np.nan,
            "ci_low_95": np.asarray(ci.iloc[:, 0]),
            "ci_high_95": np.asarray(ci.iloc[:, 1]),
        })
    return out


def actual_coefficients(coefficients: pd.DataFrame, factors) -> pd.DataFrame:
    """Expand a coded polynomial (term, coefficient) into actual units, x = (a - centre)/half_range.

    The result holds every monomial the expansion produces (a model with A:B but no A still
    yields an A term in actual units).
    """
    fs = {f.name: f for f in as_factors(factors)}
    order = list(fs)
    poly: dict[tuple, float] = {}
    for name, b in zip(coefficients["term"], coefficients["coefficient"]):
        term_poly = {(): float(b)}
        if name != INTERCEPT:
            for f, power in parse_term(name).powers:
                if f not in fs:
                    raise ValueError(f"term {name!r} uses {f!r}, which is not among the factors {order}")
                m, h = fs[f].centre, fs[f].half_range
                factor_poly = {((f, i),) if i else (): comb(power, i) * (-m) ** (power - i) / h ** power
                               for i in range(power + 1)}
                term_poly = _multiply(term_poly, factor_poly, order)
        for mono, c in term_poly.items():
            poly[mono] = poly.get(mono, 0.0) + c
    rows = sorted(poly.items(), key=lambda kv: (sum(p for _, p in kv[0]), -len(kv[0]), _mono_rank(kv[0], order)))
    names = [INTERCEPT if not mono else Term(mono).name for mono, _ in rows]
    return pd.DataFrame({"term": names, "coefficient": [c for _, c in rows]})


def _mono_rank(mono, order):
    return [order.index(f) for f, _ in mono] + [-p for _, p in mono]


def _multiply(a: dict, b: dict, order: list[str]) -> dict:
    out: dict = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            powers = dict(ma)
            for f, p in mb:
                powers[f] = powers.get(f, 0) + p
            mono = tuple(sorted(powers.items(), key=lambda fp: order.index(fp[0])))
            out[mono] = out.get(mono, 0.0) + ca * cb
    return out


def predict(coefficients: pd.DataFrame, points: pd.DataFrame) -> np.ndarray:
    """Evaluate a polynomial table (term, coefficient) at `points` (columns named by factor)."""
    out = np.zeros(len(points))
    for name, b in zip(coefficients["term"], coefficients["coefficient"]):
        if name == INTERCEPT:
            out = out + b
        else:
            out = out + b * parse_term(name).values(points)
    return out
