"""Inverse calibration: every point of the coded cube where the fitted response equals a target.

A response surface calibrated against one measured angle has a level set, not a point: its
extent per factor is the calibration's non-uniqueness. The set is sampled exactly along lines
parallel to each axis (a quadratic model is at most quadratic in each factor, so each line's
crossings are the roots of a quadratic), then one point is chosen by a stated rule:
  "nearest_centre": the level-set point closest to the design centre in coded units;
  "desirability": Derringer & Suich (1980) overall desirability, the geometric mean of a
      target-is-best response desirability and optional target-is-best factor desirabilities.
When no point of the cube predicts the target, `invert` raises, or with unreachable="closest"
returns the point whose prediction comes closest (an empty level set, `reached` False): a
calibration whose surface falls short still has a best point to verify, and says so.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd
from scipy import optimize

from doe.anova import predict
from doe.factors import as_factors
from doe.terms import INTERCEPT, parse_term

RULES = ("nearest_centre", "desirability")
UNREACHABLE = ("raise", "closest")


@dataclass(frozen=True)
class Inversion:
    level_set: pd.DataFrame   # actual values per factor, <name>_coded, predicted
    extent: pd.DataFrame      # factor, unit, coded_min, coded_max, actual_min, actual_max, share_of_range
    chosen: pd.DataFrame      # one row: actual values, <name>_coded, predicted, rule
    rule: str
    reached: bool = True      # False: no point predicts the target; `chosen` comes closest


def _check_degree(coefficients: pd.DataFrame, names: list[str]) -> None:
    for t in coefficients["term"]:
        if t == INTERCEPT:
            continue
        for f, p in parse_term(t).powers:
            if f not in names:
                raise ValueError(f"term {t!r} uses {f!r}, not among the factors {names}")
            if p > 2:
                raise ValueError(f"term {t!r}: the level-set solver handles models up to quadratic per factor")


def _cube_points(k: int, per_axis: int) -> np.ndarray:
    """The (per_axis^k, k) grid of coded points spanning [-1, 1]^k; one empty point for k = 0."""
    if k == 0:
        return np.zeros((1, 0))
    g = np.linspace(-1, 1, per_axis)
    return np.array(np.meshgrid(*[g] * k, indexing="ij")).reshape(k, -1).T


def level_set_points(coefficients: pd.DataFrame, factor_names, target: float,
                     grid_points: int | None = None) -> pd.DataFrame:
    """Coded points in [-1, 1]^k with predicted == target, columns = factor names."""
    names = list(factor_names)
    _check_degree(coefficients, names)
    k = len(names)
    if grid_points is None:
        grid_points = 1 if k == 1 else int(min(101, max(3, np.floor(20000 ** (1 / (k - 1))))))
    found = []
    for j, axis in enumerate(names):
        others = [n for n in names if n != axis]
        base = pd.DataFrame(_cube_points(len(others), grid_points), columns=others)
        values = {}
        for t in (-1.0, 0.0, 1.0):
            pts = base.copy()
            pts[axis] = t
            values[t] = predict(coefficients, pts)
        c = values[0.0] - target
        b = 0.5 * (values[1.0] - values[-1.0])
        a = 0.5 * (values[1.0] + values[-1.0]) - values[0.0]
        roots = _quadratic_roots(a, b, c)
        for r in roots:
            ok = np.isfinite(r) & (np.abs(r) <= 1 + 1e-12)
            if ok.any():
                pts = base[ok].copy()
                pts[axis] = np.clip(r[ok], -1, 1)
                found.append(pts[names])
    if not found:
        return pd.DataFrame(columns=names, dtype=float)
    out = pd.concat(found, ignore_index=True)
    return out.drop_duplicates().reset_index(drop=True)


def _quadratic_roots(a, b, c):
    lin = np.abs(a) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        r_lin = np.where(lin & (np.abs(b) > 1e-15), -c / b, np.nan)
        disc = b * b - 4 * a * c
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        # the numerically stable pair of roots
        q = -0.5 * (b + np.where(b >= 0, sq, -sq))
        r1 = np.where(lin, r_lin, q / a)
        r2 = np.where(lin, np.nan, c / q)
    return [r1, r2]


def prediction_range(coefficients: pd.DataFrame, factor_names, grid_points: int = 11) -> tuple[float, float]:
    names = list(factor_names)
    y = predict(coefficients, pd.DataFrame(_cube_points(len(names), grid_points), columns=names))
    return float(y.min()), float(y.max())


def invert(coefficients: pd.DataFrame, factors, target: float, rule: str = "nearest_centre",
           grid_points: int | None = None, response_limits: tuple[float, float] | None = None,
           factor_targets: Mapping[str, float] | None = None, unreachable: str = "raise") -> Inversion:
    """Level set of a coded model (term, coefficient) at `target`, its extent and a chosen point.

    factors: the model's factors (actual ranges; their order is the column order).
    response_limits: (low, high) where the response desirability falls to 0 (rule "desirability";
        default the model's range over the region).
    factor_targets: preferred actual values of some factors (rule "desirability"), e.g. a measured
        friction coefficient; without them all level-set points are equally desirable and the
        nearest-centre tie-break decides.
    unreachable: "raise" (default) when no point of the region predicts the target, or "closest":
        return `closest_prediction` instead.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    if unreachable not in UNREACHABLE:
        raise ValueError(f"unreachable must be one of {UNREACHABLE}, got {unreachable!r}")
    fs = as_factors(factors)
    names = [f.name for f in fs]
    pts = level_set_points(coefficients, names, target, grid_points)
    if pts.empty:
        if unreachable == "closest":
            return closest_prediction(coefficients, fs, target)
        lo, hi = prediction_range(coefficients, names)
        raise ValueError(f"no point of the design region predicts {target:g}: the model spans about "
                         f"{lo:.4g} to {hi:.4g} there; widen the factor ranges or check the target")
    if rule == "nearest_centre":
        x = _nearest_centre(coefficients, names, target, pts)
        rule_text = "nearest the design centre (minimum coded distance) on the level set"
    else:
        x = _most_desirable(coefficients, fs, target, pts, response_limits, factor_targets or {})
        rule_text = ("Derringer–Suich desirability (target-is-best response"
                     + (", factor targets " + ", ".join(f"{k}={v:g}" for k, v in (factor_targets or {}).items())
                        if factor_targets else "; ties broken by nearest centre") + ")")
    level = _with_actual(pts, fs)
    level["predicted"] = predict(coefficients, pts)
    chosen_coded = pd.DataFrame([x], columns=names)
    chosen = _with_actual(chosen_coded, fs)
    chosen["predicted"] = predict(coefficients, chosen_coded)
    chosen["rule"] = rule
    extent = pd.DataFrame({
        "factor": names,
        "unit": [f.unit for f in fs],
        "coded_min": [float(pts[n].min()) for n in names],
        "coded_max": [float(pts[n].max()) for n in names],
    })
    extent["actual_min"] = [f.to_actual(v) for f, v in zip(fs, extent["coded_min"])]
    extent["actual_max"] = [f.to_actual(v) for f, v in zip(fs, extent["coded_max"])]
    extent["share_of_range"] = (extent["coded_max"] - extent["coded_min"]) / 2.0
    return Inversion(level_set=level, extent=extent, chosen=chosen, rule=rule_text)


def closest_prediction(coefficients: pd.DataFrame, factors, target: float) -> Inversion:
    """The point of the coded cube whose prediction comes closest to `target` (nearest the centre
    among ties), for a target the model does not reach there. The level set is empty and the
    extent undefined (NaN): the non-uniqueness of a missed target is not a level set."""
    fs = as_factors(factors)
    names = [f.name for f in fs]
    k = len(names)
    grid = _cube_points(k, 41 if k <= 2 else 21 if k == 3 else 9)
    y = predict(coefficients, pd.DataFrame(grid, columns=names))
    gap = np.abs(y - target)
    ties = np.flatnonzero(gap <= gap.min() + 1e-9)
    x0 = grid[ties[np.argmin((grid[ties] ** 2).sum(axis=1))]]
    # The grid is coarse; polish on the cube (the squared miss is smooth, its minimum on a face or corner).
    miss = lambda x: float((predict(coefficients, pd.DataFrame([x], columns=names))[0] - target) ** 2)
    res = optimize.minimize(miss, x0, method="L-BFGS-B", bounds=[(-1, 1)] * k)
    x = np.clip(res.x, -1, 1) if res.success and miss(res.x) < miss(x0) - 1e-12 else x0
    chosen_coded = pd.DataFrame([x], columns=names)
    chosen = _with_actual(chosen_coded, fs)
    predicted = float(predict(coefficients, chosen_coded)[0])
    chosen["predicted"] = predicted
    chosen["rule"] = "closest prediction"
    nan = [np.nan] * k
    extent = pd.DataFrame({"factor": names, "unit": [f.unit for f in fs], "coded_min": nan, "coded_max": nan,
                           "actual_min": nan, "actual_max": nan, "share_of_range": nan})
    level = pd.DataFrame(columns=names + [f"{n}_coded" for n in names] + ["predicted"])
    text = (f"no point of the region predicts {target:g} (the model spans {y.min():.4g} to {y.max():.4g} "
            f"there): the chosen point is the one whose prediction comes closest, {predicted:.4g}")
    return Inversion(level_set=level, extent=extent, chosen=chosen, rule=text, reached=False)


def _with_actual(coded: pd.DataFrame, fs) -> pd.DataFrame:
    out = pd.DataFrame(index=coded.index)
    for f in fs:
        out[f.name] = f.to_actual(coded[f.name].to_numpy())
    for f in fs:
        out[f"{f.name}_coded"] = coded[f.name].to_numpy()
    return out


def _nearest_centre(coefficients, names, target, pts: pd.DataFrame) -> np.ndarray:
    arr = pts[names].to_numpy()
    x0 = arr[np.argmin((arr ** 2).sum(axis=1))]
    f = lambda x: float(predict(coefficients, pd.DataFrame([x], columns=names))[0]) - target
    res = optimize.minimize(lambda x: float(x @ x), x0, method="SLSQP", bounds=[(-1, 1)] * len(names),
                            constraints=[{"type": "eq", "fun": f}], options={"ftol": 1e-12, "maxiter": 200})
    if res.success and abs(f(res.x)) < 1e-8 and res.x @ res.x <= x0 @ x0 + 1e-12:
        return np.clip(res.x, -1, 1)
    return x0


def _most_desirable(coefficients, fs, target, pts, response_limits, factor_targets) -> np.ndarray:
    names = [f.name for f in fs]
    unknown = sorted(set(factor_targets) - set(names))
    if unknown:
        raise ValueError(f"factor targets for unknown factors {unknown}; the factors are {names}")
    lo, hi = response_limits if response_limits is not None else prediction_range(coefficients, names)
    if not lo < target < hi:
        raise ValueError(f"response limits ({lo:g}, {hi:g}) must bracket the target {target:g}")
    if not factor_targets:
        return _nearest_centre(coefficients, names, target, pts)
    coded_targets = {n: next(f for f in fs if f.name == n).to_coded(v) for n, v in factor_targets.items()}

    def desirability(x):
        y = float(predict(coefficients, pd.DataFrame([x], columns=names))[0])
        d = [max(0.0, (y - lo) / (target - lo)) if y <= target else max(0.0, (hi - y) / (hi - target))]
        for n, t in coded_targets.items():
            x_n = x[names.index(n)]
            span = (1 + t) if x_n <= t else (1 - t)
            d.append(max(0.0, 1 - abs(x_n - t) / span) if span > 0 else float(abs(x_n - t) < 1e-12))
        d = np.clip(d, 0, 1)
        return float(np.prod(d) ** (1 / len(d)))

    arr = pts[names].to_numpy()
    scores = np.array([desirability(x) for x in arr[:: max(1, len(arr) // 2000)]])
    x0 = arr[:: max(1, len(arr) // 2000)][int(np.argmax(scores))]
    res = optimize.minimize(lambda x: -desirability(x), x0, method="Powell", bounds=[(-1, 1)] * len(names),
                            options={"xtol": 1e-8, "ftol": 1e-12})
    return np.clip(res.x, -1, 1) if -res.fun >= desirability(x0) else x0
