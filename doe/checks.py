"""Design checks that say what is wrong and where: levels out of range, column balance,
orthogonality, duplicated runs, and runs missing from (or foreign to) the standard layout.

Each check returns Findings with the row label (the table's index, e.g. the printed run
number), the column, and a message a reader can act on.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass
from itertools import combinations

import numpy as np
import pandas as pd

from doe.box_behnken import box_behnken_matrix
from doe.factorial import full_factorial_matrix
from doe.plackett_burman import GENERATOR_ROWS, plackett_burman_matrix

DESIGN_KINDS = ("pb", "bbd", "factorial", "ccd")
_TOL = 1e-9


@dataclass(frozen=True)
class Finding:
    check: str            # range | levels | balance | orthogonality | duplicate | missing | extra | size | layout
    message: str
    row: object = None    # table index label of the run (None: the whole design)
    column: str | None = None
    severity: str = "error"  # error | info


def findings_table(findings: list[Finding]) -> pd.DataFrame:
    return pd.DataFrame([asdict(f) for f in findings], columns=["check", "severity", "row", "column", "message"])


def format_point(values) -> str:
    return "(" + ", ".join(_fmt_level(v) for v in values) + ")"


def _fmt_level(v: float) -> str:
    v = float(v)
    if abs(v) < _TOL:
        return "0"
    if abs(abs(v) - 1) < _TOL:
        return "+1" if v > 0 else "-1"
    return f"{v:+.4g}"


def check_design(table: pd.DataFrame, kind: str, factor_columns: list[str] | None = None,
                 alpha: float | None = None) -> list[Finding]:
    """All checks for a coded design table.

    kind: "pb" (Plackett–Burman), "bbd" (Box–Behnken), "factorial" (two-level, centre runs
        allowed) or "ccd" (central composite; `alpha` bounds the axial levels).
    factor_columns: the coded factor columns (default: all columns).
    """
    if kind not in DESIGN_KINDS:
        raise ValueError(f"design kind must be one of {DESIGN_KINDS}, got {kind!r}")
    cols = list(table.columns) if factor_columns is None else list(factor_columns)
    missing_cols = [c for c in cols if c not in table.columns]
    if missing_cols:
        raise ValueError(f"factor columns {missing_cols} not in the table; it has {list(table.columns)}")
    if not cols:
        raise ValueError("no factor columns to check")
    x = table[cols].apply(pd.to_numeric, errors="coerce")
    bad = [(r, c) for c in cols for r in x.index[x[c].isna()]]
    if bad:
        return [Finding("levels", f"row {r}, column {c}: not a number ({table.loc[r, c]!r})", r, c) for r, c in bad]
    findings = check_levels(x, kind, alpha)
    findings += check_balance(x, kind)
    findings += check_orthogonality(x)
    findings += check_duplicates(x, kind)
    findings += check_standard_points(x, kind, layout_ok=not any(f.check in ("balance", "orthogonality") for f in findings))
    return findings


def check_levels(x: pd.DataFrame, kind: str, alpha: float | None = None) -> list[Finding]:
    allowed = {"pb": (-1.0, 1.0), "bbd": (-1.0, 0.0, 1.0), "factorial": (-1.0, 0.0, 1.0)}.get(kind)
    out = []
    limit = 1.0 if kind != "ccd" else (np.inf if alpha is None else float(alpha))
    for c in x.columns:
        for r, v in x[c].items():
            if abs(v) > limit + _TOL:
                out.append(Finding("range", f"row {r}, column {c}: coded level {v:g} lies outside "
                                   f"[-{limit:g}, +{limit:g}]; was an actual value entered in a coded column?", r, c))
            elif allowed is not None and not any(abs(v - a) < _TOL for a in allowed):
                out.append(Finding("levels", f"row {r}, column {c}: level {v:g} is not one of the "
                                   f"{kind} levels {', '.join(_fmt_level(a) for a in allowed)}", r, c))
    if kind == "factorial":
        for r, row in x.iterrows():
            if (row.abs() < _TOL).any() and not (row.abs() < _TOL).all():
                out.append(Finding("levels", f"row {r}: a two-level factorial run mixes 0 with +-1 "
                                   f"{format_point(row)}; only centre runs (all 0) may hold 0", r))
    return out


def check_balance(x: pd.DataFrame, kind: str) -> list[Finding]:
    out = []
    for c in x.columns:
        plus, minus = int((x[c] > _TOL).sum()), int((x[c] < -_TOL).sum())
        if plus != minus:
            out.append(Finding("balance", f"column {c} is unbalanced: {plus} runs at + and {minus} at -; "
                               "a standard design has as many of each", None, c))
    return out


def check_orthogonality(x: pd.DataFrame) -> list[Finding]:
    out = []
    for a, b in combinations(x.columns, 2):
        dot = float(np.dot(x[a], x[b]))
        if abs(dot) > _TOL:
            out.append(Finding("orthogonality", f"columns {a} and {b} are not orthogonal: the sum of "
                               f"their products is {dot:g} (0 in a standard design), so their effects are "
                               "partly confounded", None, f"{a},{b}"))
    return out


def check_duplicates(x: pd.DataFrame, kind: str) -> list[Finding]:
    out = []
    groups: dict[tuple, list] = {}
    for r, row in x.iterrows():
        groups.setdefault(tuple(np.round(row.to_numpy(), 9)), []).append(r)
    for point, rows in groups.items():
        is_centre = all(abs(v) < _TOL for v in point)
        if len(rows) > 1 and not (is_centre and kind in ("bbd", "ccd", "factorial")):
            out.append(Finding("duplicate", f"rows {', '.join(map(str, rows))} are the same run "
                               f"{format_point(point)}; a standard design has it once", rows[-1]))
    return out


def standard_points(kind: str, n_rows: int, n_factors: int) -> np.ndarray | None:
    """Non-centre points of the standard design of this size, or None when there is none."""
    if kind == "pb":
        if n_rows not in GENERATOR_ROWS or n_factors > n_rows - 1:
            return None
        return plackett_burman_matrix(n_rows)[:, :n_factors]
    if kind == "bbd":
        if not 3 <= n_factors <= 7:
            return None
        return box_behnken_matrix(n_factors, 0)
    if kind == "factorial":
        return full_factorial_matrix(n_factors)
    return None


def check_standard_points(x: pd.DataFrame, kind: str, layout_ok: bool = False) -> list[Finding]:
    k = len(x.columns)
    ref = standard_points(kind, len(x), k)
    if ref is None:
        if kind == "pb":
            return [Finding("size", f"{len(x)} runs with {k} factors is not a standard Plackett–Burman "
                            f"size ({sorted(GENERATOR_ROWS)} runs, at most N-1 factors)")]
        return []
    centre = (x.abs() < _TOL).all(axis=1)
    rows = x[~centre] if kind != "pb" else x
    if kind == "factorial" and len(rows) != len(ref):
        return []  # a fraction: its layout follows the generators, not the full table
    have = Counter(tuple(np.round(r, 9)) for r in rows.to_numpy())
    want = Counter(tuple(np.round(r, 9)) for r in ref)
    extra = have - want
    missing = want - have
    if not extra and not missing:
        return []
    if layout_ok and kind == "pb":
        return [Finding("layout", f"the runs differ from the Plackett–Burman (1946) generator layout in "
                        f"{sum(extra.values())} rows but the columns are balanced and orthogonal", severity="info")]
    out = []
    missing_points = list(missing)
    for point in missing_points:
        out.append(Finding("missing", f"standard point {format_point(point)} is missing "
                           f"({missing[point]} time(s))"))
    for point, surplus in extra.items():
        where = [r for r, row in rows.iterrows() if tuple(np.round(row.to_numpy(), 9)) == point]
        near = [m for m in missing_points if sum(abs(a - b) > _TOL for a, b in zip(point, m)) == 1]
        if not near:
            for r in where:
                out.append(Finding("extra", f"row {r}: {format_point(point)} is not a point of the standard "
                                   "design and no single-cell change makes it one", r))
            continue
        for m in near:
            j = next(i for i, (a, b) in enumerate(zip(point, m)) if abs(a - b) > _TOL)
            col = x.columns[j]
            which = f"row {where[0]}" if len(where) == 1 else f"one of rows {', '.join(map(str, where))}"
            for r in where:
                out.append(Finding("extra", f"row {r}: {format_point(point)} is surplus ({which}); changing "
                                   f"{col} from {_fmt_level(point[j])} to {_fmt_level(m[j])} gives the missing "
                                   f"standard point {format_point(m)}", r, col))
    return out
