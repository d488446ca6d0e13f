"""Tables and small charts as text the viser panel shows: markdown tables, an HTML Pareto chart.

viser has no table widget; a stage's table (a pandas DataFrame from doe) becomes markdown here.
Nothing is computed: numbers are only formatted.
"""
from __future__ import annotations

import html
import math

import numpy as np
import pandas as pd


def format_cell(value, digits: int = 4) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "…" if digits >= 0 else ""
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(table: pd.DataFrame, digits: int = 4, max_rows: int = 40, index: bool = False,
                   pending: str = "…") -> str:
    """A DataFrame as a markdown table; NaN shows as `pending` (a run not finished yet)."""
    if table is None or len(table.columns) == 0:
        return "_(empty)_"
    df = table.reset_index() if index else table
    cols = [str(c) for c in df.columns]
    lines = ["| " + " | ".join(c.replace("|", "\\|") for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    head = df.head(max_rows)
    columns = [head[c].tolist() for c in head.columns]  # per column: ints stay ints
    for row in zip(*columns):
        cells = []
        for v in row:
            if isinstance(v, (float, np.floating)) and math.isnan(float(v)):
                cells.append(pending)
            else:
                cells.append(format_cell(v, digits))
        lines.append("| " + " | ".join(cells) + " |")
    if len(df) > max_rows:
        lines.append(f"\n_{len(df) - max_rows} more rows not shown_")
    return "\n".join(lines)


def pareto_html(effects: pd.DataFrame, title: str = "Pareto chart of standardized effects") -> str:
    """Horizontal bars of |t| per term (largest first) with the t limit and Bonferroni limit lines,
    as Design-Expert draws them; significant bars dark, others light. `effects` is the table of
    doe.effects.standardized_effects (term, t, abs_t, significant, t_limit, bonferroni_limit)."""
    if effects is None or effects.empty:
        return "<p><i>no effects yet</i></p>"
    e = effects.sort_values("abs_t", ascending=False)
    t_limit = float(e["t_limit"].iloc[0]) if "t_limit" in e else float("nan")
    b_limit = float(e["bonferroni_limit"].iloc[0]) if "bonferroni_limit" in e else float("nan")
    top = max(float(e["abs_t"].max()), t_limit if math.isfinite(t_limit) else 0.0,
              b_limit if math.isfinite(b_limit) else 0.0) * 1.08
    rows = []
    for _, r in e.iterrows():
        width = 100.0 * float(r["abs_t"]) / top
        colour = "#1c6dd0" if bool(r["significant"]) else "#9fc3ef"
        sign = "+" if float(r["t"]) >= 0 else "−"
        rows.append(
            f'<div style="display:flex;align-items:center;height:18px;margin:2px 0">'
            f'<div style="width:34px;font-size:12px">{html.escape(str(r["term"]))}</div>'
            f'<div style="flex:1;position:relative;height:14px;background:#f3f3f3">'
            f'<div style="position:absolute;left:0;top:0;bottom:0;width:{width:.1f}%;background:{colour}"></div>'
            f'</div><div style="width:54px;font-size:11px;text-align:right">{sign}{float(r["abs_t"]):.2f}</div></div>')
    marks = ""
    for value, label, colour in ((t_limit, "t limit", "#d62728"), (b_limit, "Bonferroni", "#555")):
        if math.isfinite(value):
            left = 100.0 * value / top
            marks += (f'<div style="position:absolute;left:{left:.1f}%;top:0;bottom:0;border-left:2px dashed {colour}" '
                      f'title="{label} {value:.3f}"></div>')
    legend = (f'<div style="font-size:11px;color:#444">dark: significant; dashed red: t limit '
              f'{t_limit:.3f}; dashed grey: Bonferroni limit {b_limit:.3f}</div>')
    return (f'<div><div style="font-weight:600;font-size:13px;margin-bottom:4px">{html.escape(title)}</div>'
            f'<div style="position:relative;margin-left:34px;margin-right:54px;height:0">'
            f'<div style="position:absolute;left:0;right:0;height:{22 * len(rows)}px">{marks}</div></div>'
            + "".join(rows) + legend + "</div>")
