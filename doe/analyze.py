"""Analyse one design table, published or measured: design checks, the fit and its ANOVA, and
(given a printed ANOVA) the cell-by-cell comparison and the single-cell repairs that reconcile them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from doe.anova import fit_model
from doe.checks import check_design, findings_table
from doe.effects import standardized_effects
from doe.published import compare_anova, read_printed_anova
from doe.repair import find_repairs
from doe.report import json_safe, records, text_table
from doe.terms import main_effect_terms, quadratic_terms

DESIGNS = {"pb": "Plackett–Burman (main effects)", "bbd": "Box–Behnken (full quadratic)"}


@dataclass(frozen=True)
class TableAnalysis:
    design: str
    response: str
    factor_columns: list[str]
    findings: pd.DataFrame
    anova: pd.DataFrame | None
    statistics: pd.DataFrame | None
    coefficients: pd.DataFrame | None
    effects: pd.DataFrame | None
    fit_error: str | None
    comparison: pd.DataFrame | None     # with a printed ANOVA
    repairs: pd.DataFrame | None        # consistent single-cell edits, with a printed ANOVA

    def to_dict(self) -> dict:
        out = {"design": self.design, "response": self.response, "factor_columns": self.factor_columns,
               "findings": records(self.findings), "fit_error": self.fit_error}
        for name in ("anova", "statistics", "coefficients", "effects"):
            t = getattr(self, name)
            out[name] = None if t is None else records(t)
        if self.comparison is not None:
            out["comparison"] = records(self.comparison)
            out["printed_cells_agreeing"] = int(self.comparison["agrees"].sum())
            out["printed_cells"] = int(len(self.comparison))
        if self.repairs is not None:
            out["repairs"] = records(self.repairs.drop(columns=["changes"]))
        return json_safe(out)


def model_terms(design: str, factor_columns: list[str]):
    if design == "pb":
        return main_effect_terms(factor_columns)
    if design == "bbd":
        return quadratic_terms(factor_columns)
    raise ValueError(f"design must be one of {sorted(DESIGNS)}, got {design!r}")


def coded_columns(table: pd.DataFrame, response: str) -> list[str]:
    """Columns other than the response whose values are all coded levels -1, 0 or +1."""
    out = []
    for c in table.columns:
        if c == response:
            continue
        v = pd.to_numeric(table[c], errors="coerce")
        if v.notna().all() and np.isin(np.round(v.to_numpy(), 9), (-1.0, 0.0, 1.0)).all():
            out.append(c)
    return out


def resolve_response(table: pd.DataFrame, response: str) -> str:
    """The column named `response`, or the one column whose name contains it (case-insensitive)."""
    if response in table.columns:
        return response
    hits = [c for c in table.columns if response.lower() in str(c).lower()]
    if len(hits) == 1:
        return hits[0]
    raise ValueError(f"response column {response!r} not found{' (ambiguous: ' + str(hits) + ')' if hits else ''}; "
                     f"the table has {list(table.columns)}")


def analyze_table(table: pd.DataFrame, design: str, response: str, factor_columns: list[str] | None = None,
                  printed_anova: pd.DataFrame | None = None, alpha: float = 0.05) -> TableAnalysis:
    """Checks, fit and ANOVA of a coded design table (index = run labels)."""
    response = resolve_response(table, response)
    cols = coded_columns(table, response) if factor_columns is None else list(factor_columns)
    if not cols:
        raise ValueError("no coded factor columns (values -1, 0, +1) found; name them with factor_columns")
    kind = {"pb": "pb", "bbd": "bbd"}.get(design)
    if kind is None:
        raise ValueError(f"design must be one of {sorted(DESIGNS)}, got {design!r}")
    data = table[cols + [response]].apply(pd.to_numeric, errors="raise")
    findings = findings_table(check_design(data, kind, cols))
    terms = model_terms(design, cols)
    anova = statistics = coefficients = effects = comparison = repairs = None
    fit_error = None
    try:
        fit = fit_model(data, response, terms, replicate_columns=cols)
        anova, statistics, coefficients = fit.anova, fit.statistics, fit.coefficients
        if design == "pb" and fit.results.df_resid > 0:
            effects = standardized_effects(fit, alpha)
    except ValueError as err:
        fit_error = str(err)
    if printed_anova is not None:
        printed = read_printed_anova(printed_anova, cols)
        if anova is not None:
            comparison = compare_anova(anova, printed)
        found = find_repairs(data, cols, response, terms, printed)
        repairs = found[found["consistent"] & (found["kind"] != "as printed")].reset_index(drop=True)
    return TableAnalysis(design=design, response=response, factor_columns=cols, findings=findings, anova=anova,
                         statistics=statistics, coefficients=coefficients, effects=effects, fit_error=fit_error,
                         comparison=comparison, repairs=repairs)


def format_analysis(a: TableAnalysis) -> str:
    parts = [f"Design: {DESIGNS[a.design]}; response: {a.response}; factors: {', '.join(a.factor_columns)}", ""]
    if a.findings.empty:
        parts.append("Design checks: no anomalies.")
    else:
        parts.append(f"Design checks: {len(a.findings)} finding(s)")
        parts += [f"  [{r.check}] {r.message}" for r in a.findings.itertuples()]
    parts.append("")
    if a.fit_error:
        parts.append(f"Fit: not possible: {a.fit_error}")
    else:
        parts += ["ANOVA (Type III sums of squares)", text_table(a.anova), "", text_table(a.statistics), ""]
        parts += ["Coefficients (coded)", text_table(a.coefficients[["term", "coefficient", "std_error", "t", "p"]])]
        if a.effects is not None:
            parts += ["", "Pareto of standardized effects", text_table(a.effects[["rank", "term", "effect", "t", "p", "significant"]])]
    if a.comparison is not None:
        bad = a.comparison[~a.comparison["agrees"]]
        parts += ["", f"Printed ANOVA: {int(a.comparison['agrees'].sum())} of {len(a.comparison)} printed numbers reproduced"]
        if not bad.empty:
            parts.append(text_table(bad))
    if a.repairs is not None:
        if a.repairs.empty:
            parts.append("No single-cell edit makes the table consistent with the printed ANOVA.")
        else:
            parts.append("Edits that make the table consistent with the printed ANOVA:")
            parts += [f"  {r.kind}: {r.description}" for r in a.repairs.itertuples()]
    return "\n".join(parts)
