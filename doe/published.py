"""Printed numbers and printed ANOVA tables, and their comparison with recomputed ones.

A printed number agrees with a computed one when they match to the printed precision: within half
a unit of its last printed digit ("117.00" holds 116.995..117.005); "<0.0001" holds any smaller value.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

# printed ANOVA columns -> ours
PRINTED_COLUMNS = {"Sum of Squares": "sum_sq", "Degrees of freedom": "df", "Mean square": "mean_sq",
                   "F-value": "F", "P-value": "p"}


@dataclass(frozen=True)
class PrintedNumber:
    text: str
    value: float
    half_unit: float        # half a unit of the last printed digit
    upper_bound: bool = False  # printed as "<x"

    def agrees(self, computed: float) -> bool:
        if not np.isfinite(computed):
            return False
        if self.upper_bound:
            return computed < self.value
        return abs(computed - self.value) <= self.half_unit * (1 + 1e-9) + 1e-12


def parse_printed(text) -> PrintedNumber | None:
    """'117.00' -> value 117, half unit 0.005; '<0.0001' -> bound; blank -> None."""
    if text is None or (isinstance(text, float) and np.isnan(text)):
        return None
    s = str(text).strip().replace("−", "-").replace("–", "-")
    if not s:
        return None
    bound = s.startswith("<")
    s = s.lstrip("<").strip()
    if not re.fullmatch(r"[+-]?\d+(\.\d+)?", s):
        raise ValueError(f"cannot read the printed number {text!r}")
    decimals = len(s.split(".")[1]) if "." in s else 0
    return PrintedNumber(text=str(text).strip(), value=float(s), half_unit=0.5 * 10.0 ** (-decimals), upper_bound=bound)


def source_name(printed: str, factor_names) -> str:
    """Printed ANOVA source -> our term name: 'CD' -> 'C:D', 'ED' -> 'D:E', 'C²' -> 'C^2', 'Total' -> 'Cor Total'."""
    s = re.sub(r"\s+", "", str(printed)).replace("<sup>2</sup>", "^2").replace("²", "^2")
    names = list(factor_names)
    if s in ("Total", "CorTotal", "Cor.Total"):
        return "Cor Total"
    if s in ("LackofFit",):
        return "Lack of Fit"
    if s in ("PureError",):
        return "Pure Error"
    if s in names or s in ("Model", "Residual"):
        return s
    if s.endswith("^2") and s[:-2] in names:
        return s
    if len(s) == 2 and all(c in names for c in s) and s[0] != s[1]:
        a, b = sorted(s, key=names.index)  # Design-Expert order; "ED" is the same term as "DE"
        return f"{a}:{b}"
    return str(printed).strip()


def read_printed_anova(table: pd.DataFrame, factor_names) -> pd.DataFrame:
    """Long table: source (ours), printed_source, quantity, printed (PrintedNumber)."""
    unknown = [c for c in table.columns[1:] if c not in PRINTED_COLUMNS]
    if unknown:
        raise ValueError(f"printed ANOVA columns {unknown} unknown; expected {list(PRINTED_COLUMNS)}")
    rows = []
    for _, r in table.iterrows():
        src = str(r.iloc[0])
        for col, q in PRINTED_COLUMNS.items():
            if col in table.columns:
                p = parse_printed(r[col])
                if p is not None:
                    rows.append({"source": source_name(src, factor_names), "printed_source": src,
                                 "quantity": q, "printed": p})
    return pd.DataFrame(rows, columns=["source", "printed_source", "quantity", "printed"])


def compare_anova(computed: pd.DataFrame, printed: pd.DataFrame) -> pd.DataFrame:
    """Cell by cell: source, quantity, printed text, computed value, agrees (bool).

    computed: an ANOVA table of doe.anova; printed: read_printed_anova's long table."""
    c = computed.set_index("source")
    rows = []
    for _, r in printed.iterrows():
        value = float(c.loc[r["source"], r["quantity"]]) if r["source"] in c.index else np.nan
        rows.append({"source": r["printed_source"], "quantity": r["quantity"], "printed": r["printed"].text,
                     "computed": value, "agrees": bool(r["printed"].agrees(value))})
    return pd.DataFrame(rows, columns=["source", "quantity", "printed", "computed", "agrees"])
