"""The reference paper's tables as transcribed in assets/paper (see its README for the source).

Loaders return the printed values: coded levels as floats, the printed response column, and the
printed ANOVA as text (for doe.published). Nothing here corrects the tables.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd

from doe.factors import Factor

RESPONSE = "Angle of repose θ1 (°)"
PB_TABLE = "table08_pb_runs.csv"
BBD_TABLE = "table12_bbd_runs.csv"


def paper_dir() -> Path:
    d = Path(__file__).resolve().parents[1] / "assets" / "paper"
    if not d.is_dir():
        raise ValueError(f"the paper tables are expected in {d}; run from a reposelab checkout")
    return d


def read_printed(name: str) -> pd.DataFrame:
    """A paper table with every cell as printed text."""
    path = paper_dir() / name
    if not path.is_file():
        raise ValueError(f"no paper table {name!r} in {paper_dir()}")
    return pd.read_csv(path, dtype=str, keep_default_na=False, encoding="utf-8")


def _numeric_runs(name: str) -> pd.DataFrame:
    t = read_printed(name).set_index("Number")
    t.index = t.index.astype(int)
    return t.apply(lambda c: c.str.replace("−", "-").astype(float))


def pb_runs() -> pd.DataFrame:
    """Table 8: index Number, coded A–F, the response column RESPONSE."""
    return _numeric_runs(PB_TABLE)


def bbd_runs() -> pd.DataFrame:
    """Table 12: index Number, coded C, D, E, the response column RESPONSE."""
    return _numeric_runs(BBD_TABLE)


def ascent_runs() -> pd.DataFrame:
    """Table 10: index Number, actual C, D, E, response, printed relative error (%)."""
    return _numeric_runs("table10_steepest_ascent.csv")


def pb_factors() -> tuple[tuple[Factor, ...], dict[str, str]]:
    """Table 7 factors (A–F) and their printed names."""
    t = read_printed("table07_pb_factor_levels.csv")
    factors, names = [], {}
    for text, lo, hi in zip(t["Parameters"], t["Low level(-1)"], t["High level(+1)"]):
        m = re.match(r"\s*(.*?)\s*\(([A-Z])\)\s*$", text)
        if m is None:
            raise ValueError(f"Table 7 row {text!r}: expected a name ending in '(letter)'")
        names[m.group(2)] = m.group(1)
        factors.append(Factor(name=m.group(2), low=float(lo), high=float(hi)))
    return tuple(factors), names


def bbd_factors() -> tuple[Factor, ...]:
    """Table 11 factors (C, D, E) with their printed low and high levels."""
    t = read_printed("table11_bbd_factor_levels.csv")
    return tuple(Factor(name=n, low=float(lo), high=float(hi))
                 for n, lo, hi in zip(t["Factor"], t["Low level (-1)"], t["High level (+1)"]))


def bbd_middle_levels() -> dict[str, float]:
    t = read_printed("table11_bbd_factor_levels.csv")
    return {n: float(m) for n, m in zip(t["Factor"], t["Middle level (0)"])}


def printed_anova(number: int) -> pd.DataFrame:
    """Table 9 or 13 as printed text."""
    files = {9: "table09_pb_anova_published.csv", 13: "table13_bbd_anova_published.csv"}
    if number not in files:
        raise ValueError(f"the paper prints ANOVA tables 9 and 13, not {number}")
    return read_printed(files[number])


def printed_equation_8() -> pd.DataFrame:
    return read_printed("eq08_regression.csv")


def text_claims() -> dict:
    return json.loads((paper_dir() / "text_claims.json").read_text(encoding="utf-8"))
