"""Turning result tables into JSON-safe records and plain-text tables for the CLI and reports."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd


def json_safe(v):
    """numpy scalars -> Python, NaN/inf -> None, containers recursively, DataFrames -> records."""
    if isinstance(v, pd.DataFrame):
        return records(v)
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(float(v)) else float(v)
    return v


def records(df: pd.DataFrame) -> list[dict]:
    return [json_safe(r) for r in df.to_dict(orient="records")]


def text_table(df: pd.DataFrame, digits: int = 4) -> str:
    """Fixed-width text; floats to `digits` significant digits, NaN blank (as Design-Expert prints)."""
    def cell(v):
        if isinstance(v, (float, np.floating)):
            if not np.isfinite(v):
                return ""
            if v != 0 and (abs(v) < 1e-4 or abs(v) >= 1e7):
                return f"{v:.{digits - 1}e}"
            return f"{v:.{digits}g}" if abs(v) < 10 ** digits else f"{v:.1f}"
        return str(v)
    cols = [str(c) for c in df.columns]
    body = [[cell(v) for v in row] for row in df.itertuples(index=False)]
    widths = [max([len(c)] + [len(r[i]) for r in body]) for i, c in enumerate(cols)]
    line = lambda cells: "  ".join(s.rjust(w) if i else s.ljust(w) for i, (s, w) in enumerate(zip(cells, widths)))
    return "\n".join([line(cols), line(["-" * w for w in widths])] + [line(r) for r in body])
