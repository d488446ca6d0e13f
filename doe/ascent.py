"""The steepest-ascent (or descent) path from a first-order model (Box & Wilson, 1951).

Moving factors step along the sign of their first-order coefficients (reversed for descent);
the others are held at stated actual values. With user step sizes (actual units) each moving
factor takes that step; without them the steps are proportional to the coded coefficients
(Box–Wilson), the factor with the largest |coefficient| crossing its screened range in the path.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import pandas as pd
from scipy import stats

from doe.checks import Finding
from doe.factors import Factor, as_factors


def check_held_values(factors, fixed: Mapping[str, float]) -> list[Finding]:
    """Findings for held values outside the factor's screened range (the screening says nothing there)."""
    out = []
    for f in as_factors(factors):
        if f.name in fixed:
            v = float(fixed[f.name])
            if not f.low - 1e-12 <= v <= f.high + 1e-12:
                out.append(Finding("range", f"{f.name} is held at {v:g}, outside its screened range "
                                   f"{f.low:g} to {f.high:g}{'' if f.unit == '1' else ' ' + f.unit}; the centre would be {f.centre:g}",
                                   None, f.name))
    return out


def step_signs(coefficients: Mapping[str, float], direction: str) -> dict[str, float]:
    """+1 or -1 per moving factor: the way it steps to raise ("ascent") or lower ("descent") the
    response, by its coded first-order coefficient's sign (0 where that is 0)."""
    flip = 1.0 if direction == "ascent" else -1.0
    return {n: flip * float(np.sign(float(c))) for n, c in coefficients.items()}


def steepest_ascent_path(factors, coefficients: Mapping[str, float], fixed: Mapping[str, float],
                         n_steps: int = 5, step_sizes: Mapping[str, float] | None = None,
                         base: Mapping[str, float] | None = None, direction: str = "ascent") -> pd.DataFrame:
    """Rows step = 1..n_steps with every factor's actual value.

    coefficients: coded first-order coefficients of the moving factors (their signs set the way).
    fixed: actual values of every other factor (must lie in the factor's range).
    step_sizes: actual step magnitude per moving factor; default Box–Wilson proportional steps.
    base: actual start of each moving factor; default the end of its range the path moves away from.
    direction: "ascent" (raise the response) or "descent".
    """
    fs = as_factors(factors)
    names = [f.name for f in fs]
    by_name = {f.name: f for f in fs}
    moving = list(coefficients)
    if direction not in ("ascent", "descent"):
        raise ValueError(f"direction must be 'ascent' or 'descent', got {direction!r}")
    if n_steps < 2:
        raise ValueError(f"a path needs at least 2 steps, got {n_steps}")
    unknown = sorted((set(moving) | set(fixed)) - set(names))
    if unknown:
        raise ValueError(f"unknown factors {unknown}; the factors are {names}")
    both = sorted(set(moving) & set(fixed))
    if both:
        raise ValueError(f"factors {both} are both moving and held; give each one role")
    unset = [n for n in names if n not in moving and n not in fixed]
    if unset:
        raise ValueError(f"factors {unset} neither move nor have a held value; add them to `fixed`")
    if not moving:
        raise ValueError("no moving factors: pass the significant first-order coefficients")
    problems = check_held_values(fs, fixed)
    if problems:
        raise ValueError("; ".join(p.message for p in problems))
    signs = step_signs(coefficients, direction)
    zero = [n for n in moving if signs[n] == 0]
    if zero:
        raise ValueError(f"factors {zero} have a zero coefficient and no direction; hold them instead")
    if step_sizes is None:
        key = max(moving, key=lambda n: abs(float(coefficients[n])))
        key_step = 2.0 / (n_steps - 1)  # coded units: the key factor crosses -1..+1
        steps = {n: signs[n] * abs(float(coefficients[n])) / abs(float(coefficients[key])) * key_step
                 * by_name[n].half_range for n in moving}
    else:
        missing = [n for n in moving if n not in step_sizes]
        if missing:
            raise ValueError(f"step sizes missing for moving factors {missing}")
        bad = [n for n in moving if not float(step_sizes[n]) > 0]
        if bad:
            raise ValueError(f"step sizes must be positive magnitudes (the coefficients set the sign); check {bad}")
        steps = {n: signs[n] * float(step_sizes[n]) for n in moving}
    start = {}
    for n in moving:
        f: Factor = by_name[n]
        start[n] = float(base[n]) if base is not None and n in base else (f.low if steps[n] > 0 else f.high)
    rows = []
    for i in range(n_steps):
        row = {"step": i + 1}
        for n in names:
            v = start[n] + i * steps[n] if n in moving else float(fixed[n])
            row[n] = float(np.round(v, 12))  # no 0.030000000000000002 in tables and run keys
        rows.append(row)
    return pd.DataFrame(rows, columns=["step"] + names)


def path_trend(runs: pd.DataFrame, response: str) -> dict:
    """The response's straight-line trend along a path (least squares of every pile's `response`
    on its `step`): slope per step, its standard error, the two-sided p of no trend and the piles
    used. A path whose trend is not above its piles' own noise steps in a direction the piles do
    not show, and the step closest to the target is then the noise's choice. Needs piles at three
    steps or more (nan otherwise)."""
    if response not in runs.columns or "step" not in runs.columns:
        raise ValueError(f"path runs need columns 'step' and {response!r}")
    ok = runs[["step", response]].dropna()
    out = {"slope": float("nan"), "slope_se": float("nan"), "p": float("nan"), "n": int(len(ok))}
    if ok["step"].nunique() < 3:
        return out
    fit = stats.linregress(ok["step"].to_numpy(float), ok[response].to_numpy(float))
    out.update(slope=float(fit.slope), slope_se=float(fit.stderr), p=float(fit.pvalue))
    return out
