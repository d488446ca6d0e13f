"""The staged calibration as plain data flow: screening -> ascent -> response surface -> optimum ->
verification. Each stage takes tables (factor table: name, unit, low, high; effects; coefficients)
and an injected `simulate(runs) -> responses`, and returns tables. With a RunStore every run is
committed as it completes and every stage table is written, so rerunning the same call resumes.

This is the paper's procedure (Plackett–Burman screening, steepest ascent, Box–Behnken surface,
inverse solution for the measured angle), stated so a DEM rig can be dropped in for `simulate`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from doe.anova import fit_model
from doe.ascent import steepest_ascent_path
from doe.box_behnken import box_behnken
from doe.central_composite import central_composite
from doe.design import Design
from doe.effects import standardized_effects
from doe.elimination import backward_eliminate
from doe.executors import Executor
from doe.factors import Factor, as_factors, factors_table, to_coded
from doe.inverse import Inversion, invert
from doe.plackett_burman import GENERATOR_ROWS, plackett_burman
from doe.runner import Simulate, run_seed, run_table
from doe.runstore import RunStore
from doe.terms import main_effect_terms, model_matrix, quadratic_terms


@dataclass(frozen=True)
class Screening:
    runs: pd.DataFrame         # std_order, replicate, seed, factors (actual), responses
    anova: pd.DataFrame
    statistics: pd.DataFrame
    effects: pd.DataFrame      # Pareto table: term, coefficient, effect, t, p, significant, ...


@dataclass(frozen=True)
class Ascent:
    runs: pd.DataFrame         # step, replicate, seed, factors, responses
    path: pd.DataFrame         # step, factors, mean, sd, n, error, relative_error_percent
    best: pd.DataFrame         # the path row closest to the target
    region: pd.DataFrame       # factor table for the response surface: best +- one step
    held: pd.DataFrame         # name, value: factors held through the later stages


@dataclass(frozen=True)
class ResponseSurface:
    runs: pd.DataFrame
    anova: pd.DataFrame              # full quadratic, Type III
    statistics: pd.DataFrame
    coefficients: pd.DataFrame       # coded
    actual_coefficients: pd.DataFrame
    reduced_anova: pd.DataFrame      # after hierarchical backward elimination (== full if none)
    reduced_statistics: pd.DataFrame
    reduced_coefficients: pd.DataFrame
    reduced_actual_coefficients: pd.DataFrame
    elimination: pd.DataFrame        # step, removed, p, alpha


@dataclass(frozen=True)
class Verification:
    runs: pd.DataFrame
    summary: pd.DataFrame  # predicted, mean, sd, n, band_low, band_high, target, error, relative_error_percent


@dataclass(frozen=True)
class Calibration:
    screening: Screening
    ascent: Ascent
    surface: ResponseSurface
    optimum: Inversion             # the solution whose point was verified last (`RefinedVerification.final_solution`)
    verification: Verification     # the last verification round
    refinement: RefinedVerification


def _held_mapping(held) -> dict[str, float]:
    if held is None:
        return {}
    if isinstance(held, pd.DataFrame):
        if not {"name", "value"} <= set(held.columns):
            raise ValueError("a held-factor table needs columns name and value")
        return {str(n): float(v) for n, v in zip(held["name"], held["value"])}
    return {str(k): float(v) for k, v in held.items()}


def _pick_response(table: pd.DataFrame, known: list[str], response: str | None) -> str:
    outputs = [c for c in table.columns if c not in known]
    if response is None:
        if not outputs:
            raise ValueError("simulate returned no responses")
        return outputs[0]
    if response not in outputs:
        raise ValueError(f"response {response!r} not among simulate's outputs {outputs}")
    return response


def _replicated_runs(design: Design, replicates: int, seed: int, stage: str, held: Mapping[str, float],
                     run_order_seed: int) -> pd.DataFrame:
    if replicates < 1:
        raise ValueError(f"replicates must be at least 1, got {replicates}")
    actual = design.randomized(run_order_seed).actual()
    parts = []
    for r in range(1, replicates + 1):
        part = actual.copy()
        for name, value in held.items():
            part[name] = value
        part.insert(0, "seed", [run_seed(seed, stage, int(i), r) for i in part.index])
        part.insert(0, "replicate", r)
        parts.append(part.reset_index())
    return pd.concat(parts, ignore_index=True)


def _stage(calibration: str, name: str) -> str:
    return f"{calibration}/{name}"


def _store_tables(store: RunStore | None, calibration: str, tables: Mapping[str, pd.DataFrame]) -> None:
    if store is not None:
        for name, table in tables.items():
            store.put_table(calibration, name, table)


MIN_ERROR_DF = 4  # residual df for a usable t-test of the effects with one replicate


def screening_run_count(n_factors: int) -> int:
    for n in sorted(GENERATOR_ROWS):
        if n - 1 - n_factors >= MIN_ERROR_DF:
            return n
    raise ValueError(f"{n_factors} factors leave too few error degrees of freedom in {max(GENERATOR_ROWS)} runs; "
                     "screen fewer factors at a time")


def screening(factors, simulate: Simulate, n_runs: int | None = None, replicates: int = 1,
              alpha: float = 0.05, response: str | None = None, seed: int = 0,
              calibration: str = "calibration", store: RunStore | None = None,
              executor: Executor | None = None) -> Screening:
    """Plackett–Burman screening of all `factors` (factor table or Factor sequence).

    n_runs: default the smallest design leaving at least MIN_ERROR_DF dummy columns (12 runs for 6
    factors, as in the paper). The main-effects model leaves the dummy columns out, so they pool
    into the residual and the effects can be tested."""
    fs = as_factors(factors)
    names = [f.name for f in fs]
    if n_runs is None:
        n_runs = screening_run_count(len(fs))
    design = plackett_burman(fs, n_runs)
    runs = _replicated_runs(design, replicates, seed, "screening", {}, seed)
    done = run_table(runs, simulate, _stage(calibration, "screening"), names, store, executor)
    y = _pick_response(done, list(runs.columns), response)
    coded = to_coded(done, fs)
    fit = fit_model(coded, y, main_effect_terms(names), factors=fs, replicate_columns=names)
    effects = standardized_effects(fit, alpha)
    out = Screening(runs=done, anova=fit.anova, statistics=fit.statistics, effects=effects)
    _store_tables(store, calibration, {"screening_runs": done, "screening_anova": fit.anova,
                                       "screening_statistics": fit.statistics, "screening_effects": effects})
    return out


def screening_effects_without(screening: Screening, factors, leave_out: pd.Series, response: str,
                              alpha: float = 0.05) -> pd.DataFrame | None:
    """The screening's effects refitted with the runs flagged in `leave_out` left out (a pile too
    low to read, recorded as a placeholder): how much of a factor's significance rests on them.
    None when nothing is left out, or the runs that remain cannot test every main effect (too few
    of them, or two factors alias in them)."""
    keep = ~leave_out.reindex(screening.runs.index, fill_value=False).astype(bool)
    if keep.all():
        return None
    fs = as_factors(factors)
    names = [f.name for f in fs]
    coded = to_coded(screening.runs[keep], fs)
    terms = main_effect_terms(names)
    X = model_matrix(coded, terms).to_numpy(float)
    if len(X) - X.shape[1] < 1 or np.linalg.matrix_rank(X) < X.shape[1]:
        return None  # fit_model would refuse it; here that is an answer, not an error
    fit = fit_model(coded, response, terms, factors=fs, replicate_columns=names)
    return standardized_effects(fit, alpha)


def ascent(factors, effects: pd.DataFrame, simulate: Simulate, target: float,
           held: Mapping[str, float] | pd.DataFrame | None = None,
           step_sizes: Mapping[str, float] | None = None, base: Mapping[str, float] | None = None,
           n_steps: int = 5, direction: str = "ascent", moving: list[str] | None = None,
           limits: Mapping[str, tuple[float, float]] | None = None,
           replicates: int = 1, response: str | None = None, seed: int = 0,
           calibration: str = "calibration", store: RunStore | None = None,
           executor: Executor | None = None, stage: str = "ascent") -> Ascent:
    """Steepest ascent along the significant screening effects, toward `target`.

    effects: the screening effects table (term, coefficient, significant).
    moving: factors to move (default: the significant ones); the rest are held at `held`
        (default: the centre of their range).
    limits: physical bounds per factor (e.g. friction >= 0, restitution <= 1): a path that leaves
        them is refused, and the response-surface region is clipped to them.
    The response-surface region is the path step closest to the target +- one step.
    stage: the name of this path in seeds, run keys and stored tables ("ascent"; a second leg
        from the first one's closest step gets another name, so their piles never share a seed).
    """
    fs = as_factors(factors)
    eff = effects.set_index("term")
    if moving is None:
        moving = [t for t in eff.index if bool(eff.loc[t, "significant"])]
    if not moving:
        raise ValueError("no factor was significant in the screening; raise alpha, add replicates or widen ranges")
    unknown = [m for m in moving if m not in eff.index]
    if unknown:
        raise ValueError(f"moving factors {unknown} have no screening effect; the effects are {list(eff.index)}")
    held_values = _held_mapping(held)
    for f in fs:
        if f.name not in moving and f.name not in held_values:
            held_values[f.name] = f.centre
    coefficients = {m: float(eff.loc[m, "coefficient"]) for m in moving}
    # keep factor order in the path and region
    coefficients = {f.name: coefficients[f.name] for f in fs if f.name in coefficients}
    path = steepest_ascent_path(fs, coefficients, {k: v for k, v in held_values.items() if k not in coefficients},
                                n_steps=n_steps, step_sizes=step_sizes, base=base, direction=direction)
    names = [f.name for f in fs]
    limits = dict(limits or {})
    unknown_limits = sorted(set(limits) - set(names))
    if unknown_limits:
        raise ValueError(f"limits for unknown factors {unknown_limits}; the factors are {names}")
    for n, (lo, hi) in limits.items():
        outside = path[(path[n] < lo - 1e-12) | (path[n] > hi + 1e-12)]
        if not outside.empty:
            raise ValueError(f"the path takes {n} outside its limits {lo:g}..{hi:g} at steps "
                             f"{outside['step'].tolist()}; shorten the steps, move the base or use fewer steps")
    parts = []
    for r in range(1, replicates + 1):
        part = path.copy()
        part.insert(1, "replicate", r)
        part.insert(2, "seed", [run_seed(seed, stage, int(s), r) for s in path["step"]])
        parts.append(part)
    runs = pd.concat(parts, ignore_index=True)
    done = run_table(runs, simulate, _stage(calibration, stage), names, store, executor)
    y = _pick_response(done, list(runs.columns), response)
    summary = path.copy()
    grouped = done.groupby("step")[y]
    summary["mean"] = grouped.mean().to_numpy()
    summary["sd"] = grouped.std(ddof=1).to_numpy() if replicates > 1 else np.nan
    summary["n"] = grouped.size().to_numpy()
    summary["error"] = summary["mean"] - target
    summary["relative_error_percent"] = 100 * summary["error"].abs() / abs(target)
    best_i = int(summary["error"].abs().idxmin())
    best = summary.loc[[best_i]].reset_index(drop=True)
    step = {m: abs(float(path[m].iloc[1] - path[m].iloc[0])) for m in coefficients}
    by_name = {f.name: f for f in fs}
    region_factors = []
    for m in coefficients:
        lo, hi = limits.get(m, (-np.inf, np.inf))
        low = max(float(np.round(best[m].iloc[0] - step[m], 12)), lo)
        high = min(float(np.round(best[m].iloc[0] + step[m], 12)), hi)
        region_factors.append(Factor(name=m, low=low, high=high, unit=by_name[m].unit))
    region = factors_table(region_factors)
    held_table = pd.DataFrame({"name": [n for n in names if n not in coefficients],
                               "value": [held_values[n] for n in names if n not in coefficients]})
    out = Ascent(runs=done, path=summary, best=best, region=region, held=held_table)
    region_names = ("surface_region", "held") if stage == "ascent" else (f"{stage}_region", f"{stage}_held")
    _store_tables(store, calibration, {f"{stage}_runs": done, f"{stage}_path": summary, f"{stage}_best": best,
                                       region_names[0]: region, region_names[1]: held_table})
    return out


def surface_design(region_factors) -> Design:
    """Box–Behnken for 3–7 factors; face-centred central composite for 2 (stays inside the region)."""
    k = len(region_factors)
    if 3 <= k <= 7:
        return box_behnken(region_factors)
    if k == 2:
        return central_composite(region_factors, alpha="face-centred", center_points=5)
    raise ValueError(f"a response surface here takes 2 to 7 factors, got {k}")


def response_surface(region: pd.DataFrame, simulate: Simulate,
                     held: Mapping[str, float] | pd.DataFrame | None = None, replicates: int = 1,
                     alpha: float = 0.05, eliminate: bool = True, response: str | None = None,
                     seed: int = 0, calibration: str = "calibration", store: RunStore | None = None,
                     executor: Executor | None = None) -> ResponseSurface:
    """Fit a full quadratic over `region` (factor table) and its hierarchical backward reduction."""
    fs = as_factors(region)
    names = [f.name for f in fs]
    held_values = _held_mapping(held)
    clash = sorted(set(held_values) & set(names))
    if clash:
        raise ValueError(f"factors {clash} are both in the region and held")
    design = surface_design(fs)
    runs = _replicated_runs(design, replicates, seed, "surface", held_values, seed)
    done = run_table(runs, simulate, _stage(calibration, "surface"), names + list(held_values), store, executor)
    y = _pick_response(done, list(runs.columns), response)
    out = fit_surface(done, region, y, alpha=alpha, eliminate=eliminate)
    _store_tables(store, calibration, {
        "surface_runs": done, "surface_anova": out.anova, "surface_statistics": out.statistics,
        "surface_coefficients": out.coefficients, "surface_actual_coefficients": out.actual_coefficients,
        "surface_reduced_anova": out.reduced_anova, "surface_reduced_coefficients": out.reduced_coefficients,
        "surface_reduced_actual_coefficients": out.reduced_actual_coefficients,
        "surface_elimination": out.elimination})
    return out


def fit_surface(runs: pd.DataFrame, region: pd.DataFrame, response: str, alpha: float = 0.05,
                eliminate: bool = True) -> ResponseSurface:
    """The full quadratic over `region` fitted to `runs` (actual factor values and `response`), and
    its hierarchical backward reduction. Replicates are the runs that share every factor value."""
    fs = as_factors(region)
    names = [f.name for f in fs]
    coded = to_coded(runs, fs)
    full = fit_model(coded, response, quadratic_terms(names), factors=fs, replicate_columns=names)
    if eliminate:
        reduced, steps = backward_eliminate(coded, response, quadratic_terms(names), alpha, factors=fs,
                                            replicate_columns=names)
    else:
        reduced, steps = full, pd.DataFrame(columns=["step", "removed", "p", "alpha"])
    return ResponseSurface(runs=runs, anova=full.anova, statistics=full.statistics,
                           coefficients=full.coefficients, actual_coefficients=full.actual_coefficients,
                           reduced_anova=reduced.anova, reduced_statistics=reduced.statistics,
                           reduced_coefficients=reduced.coefficients,
                           reduced_actual_coefficients=reduced.actual_coefficients, elimination=steps)


def optimum(coefficients: pd.DataFrame, region: pd.DataFrame, target: float, rule: str = "nearest_centre",
            factor_targets: Mapping[str, float] | None = None,
            response_limits: tuple[float, float] | None = None, calibration: str = "calibration",
            store: RunStore | None = None, unreachable: str = "raise") -> Inversion:
    """Solve the coded surface (term, coefficient) for `target` over `region`: level set, extent, choice.
    unreachable="closest": a target no point of the region predicts gives the closest prediction
    (`Inversion.reached` False, the reason in `rule`) instead of an error."""
    inv = invert(coefficients, region, target, rule=rule, factor_targets=factor_targets,
                 response_limits=response_limits, unreachable=unreachable)
    _store_tables(store, calibration, {"optimum_level_set": inv.level_set, "optimum_extent": inv.extent,
                                       "optimum_chosen": inv.chosen})
    return inv


def surface_solver(region: pd.DataFrame, target: float, rule: str = "nearest_centre",
                   unreachable: str = "raise") -> Callable[[ResponseSurface], Inversion]:
    """`solve` for `refine_verification`: a refitted surface's reduced model solved as `optimum`
    solves it (nothing stored here; the refinement stores what it uses)."""
    return lambda surface: optimum(surface.reduced_coefficients, region, target, rule=rule,
                                   unreachable=unreachable)


def verification(region: pd.DataFrame, point: pd.DataFrame, simulate: Simulate, target: float,
                 held: Mapping[str, float] | pd.DataFrame | None = None, replicates: int = 3,
                 response: str | None = None, seed: int = 0, calibration: str = "calibration",
                 store: RunStore | None = None, executor: Executor | None = None,
                 round_number: int = 1) -> Verification:
    """Rerun the chosen point with `replicates` seeds; the band is mean +- 2 sd. Each round of a
    refined verification (`refine_verification`) draws its own seeds and has its own store stage."""
    fs = as_factors(region)
    names = [f.name for f in fs]
    missing = [n for n in names if n not in point.columns]
    if missing or len(point) != 1:
        raise ValueError(f"point must be a one-row table with the region's factors {names}; missing {missing}")
    held_values = _held_mapping(held)
    if replicates < 1:
        raise ValueError(f"replicates must be at least 1, got {replicates}")
    if round_number < 1:
        raise ValueError(f"round_number must be at least 1, got {round_number}")
    base = {n: float(point[n].iloc[0]) for n in names} | held_values
    runs = pd.DataFrame([{"replicate": r, "seed": run_seed(seed, "verification", round_number, r), **base}
                         for r in range(1, replicates + 1)])
    stage = "verification" if round_number == 1 else f"verification{round_number}"
    done = run_table(runs, simulate, _stage(calibration, stage), list(base), store, executor)
    y = _pick_response(done, list(runs.columns), response)
    mean = float(done[y].mean())
    sd = float(done[y].std(ddof=1)) if replicates > 1 else np.nan
    summary = pd.DataFrame([{
        "predicted": float(point["predicted"].iloc[0]) if "predicted" in point.columns else np.nan,
        "mean": mean, "sd": sd, "n": replicates,
        "band_low": mean - 2 * sd, "band_high": mean + 2 * sd,
        "target": float(target), "error": mean - target,
        "relative_error_percent": 100 * abs(mean - target) / abs(target),
    }])
    suffix = "" if round_number == 1 else str(round_number)
    _store_tables(store, calibration, {f"verification{suffix}_runs": done,
                                       f"verification{suffix}_summary": summary})
    return Verification(runs=done, summary=summary)


@dataclass(frozen=True)
class RefinedVerification:
    rounds: list[Verification]     # every round in order; the last one is the calibration's verification
    points: list[pd.DataFrame]     # the point each round verified (one-row tables, with "predicted")
    table: pd.DataFrame            # round, factor values, predicted, mean, sd, n, error, within_tolerance
    notes: list[str]
    refits: list[ResponseSurface]  # the pooled refit that chose each later round's point (rounds 2, 3, ...)
    solutions: list[Inversion]     # each refit's solution (level set, extent, chosen point), rounds 2, 3, ...

    def final_solution(self, first: Inversion) -> Inversion:
        """The solution whose chosen point the last round verified: `first` (the surface's own)
        unless a refit chose it. A calibration's values and their level-set extent come from here."""
        return self.solutions[-1] if self.solutions else first


def refine_verification(surface: ResponseSurface, region: pd.DataFrame, point: pd.DataFrame, simulate: Simulate,
                        target: float, solve, held: Mapping[str, float] | pd.DataFrame | None = None,
                        replicates: int = 3, tolerance: float = 1.0, max_rounds: int = 1, alpha: float = 0.05,
                        response: str | None = None, seed: int = 0, calibration: str = "calibration",
                        store: RunStore | None = None, executor: Executor | None = None) -> RefinedVerification:
    """Verify `point`; while the verification mean misses `target` by more than `tolerance`, pool
    every verification pile so far with the surface's runs, refit the surface, solve it again with
    `solve(surface) -> Inversion` (`surface_solver`) and verify its chosen point with fresh seeds, for at most
    `max_rounds` rounds after the first.

    Why pooling and not a Newton step on the miss: a verification mean carries its seeds' noise
    (sd / sqrt(replicates)); stepping by the whole miss chases that noise, while a refit weighs the
    verification piles against the surface's own, as data. Each round's seeds are new, so a round
    never reuses the piles it is judged by. The rounds stop early at a pass, which favours a pass;
    every round is reported so the reader can see it.
    """
    if max_rounds < 0:
        raise ValueError(f"max_rounds must be >= 0, got {max_rounds}")
    if not tolerance > 0:
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    names = [f.name for f in as_factors(region)]
    common = dict(held=held, replicates=replicates, response=response, seed=seed, calibration=calibration,
                  store=store, executor=executor)
    rounds, points, notes, refits, solutions = [], [point], [], [], []
    v = verification(region, point, simulate, target, round_number=1, **common)
    rounds.append(v)
    while abs(float(v.summary["error"].iloc[0])) > tolerance and len(rounds) <= max_rounds:
        y = _pick_response(surface.runs, ["std_order", "replicate", "seed"] + names + list(_held_mapping(held)),
                           response)
        pooled = pd.concat([surface.runs] + [r.runs for r in rounds], ignore_index=True)
        refit = fit_surface(pooled, region, y, alpha=alpha)
        solution = solve(refit)
        new_point = solution.chosen
        moved = max(abs(float(new_point[n].iloc[0]) - float(points[-1][n].iloc[0])) for n in names)
        notes.append(f"verification round {len(rounds)} missed {target:g} by "
                     f"{float(v.summary['error'].iloc[0]):+.2f} (tolerance {tolerance:g}): refit the surface with "
                     f"its {sum(len(r.runs) for r in rounds)} verification piles pooled, new point "
                     + ", ".join(f"{n} {float(new_point[n].iloc[0]):.4g}" for n in names)
                     + f" (predicted {float(new_point['predicted'].iloc[0]):.2f})")
        if moved == 0.0:
            notes.append("the refit surface chose the same point: verification stops there")
            break
        points.append(new_point)
        refits.append(refit)
        solutions.append(solution)
        k = len(rounds) + 1
        _store_tables(store, calibration, {
            f"surface_refit{k}_reduced_actual_coefficients": refit.reduced_actual_coefficients,
            f"optimum_refit{k}_level_set": solution.level_set, f"optimum_refit{k}_extent": solution.extent})
        v = verification(region, new_point, simulate, target, round_number=len(rounds) + 1, **common)
        rounds.append(v)
    rows = []
    for k, (pt, r) in enumerate(zip(points, rounds), start=1):
        vs = r.summary.iloc[0]
        rows.append({"round": k, **{n: float(pt[n].iloc[0]) for n in names}, "predicted": float(vs["predicted"]),
                     "mean": float(vs["mean"]), "sd": float(vs["sd"]), "n": int(vs["n"]),
                     "error": float(vs["error"]), "within_tolerance": bool(abs(vs["error"]) <= tolerance)})
    table = pd.DataFrame(rows)
    _store_tables(store, calibration, {"verification_rounds": table})
    return RefinedVerification(rounds=rounds, points=points, table=table, notes=notes, refits=refits,
                               solutions=solutions)


def calibrate(factors, simulate: Simulate, target: float,
              step_sizes: Mapping[str, float] | None = None,
              held: Mapping[str, float] | None = None, n_steps: int = 5, pb_runs: int | None = None,
              limits: Mapping[str, tuple[float, float]] | None = None,
              replicates: int = 1, verification_replicates: int = 3, alpha: float = 0.05,
              rule: str = "nearest_centre", response: str | None = None, seed: int = 0,
              calibration: str = "calibration", store: RunStore | None = None,
              executor: Executor | None = None, verification_tolerance: float = 1.0,
              refine_rounds: int = 0, unreachable: str = "raise") -> Calibration:
    """All five stages in order. Rerun with the same arguments and store to resume after a crash.
    With `refine_rounds` > 0 a verification that misses by more than `verification_tolerance`
    is refined (`refine_verification`); the last round is the calibration's verification.
    unreachable="closest" verifies the closest prediction when the surface does not reach the
    target (see `optimum`); "raise" stops there.

    The ascent climbs if the screening mean is below the target and descends otherwise; the optimum
    uses the reduced (backward-eliminated) surface.
    """
    common = dict(response=response, seed=seed, calibration=calibration, store=store, executor=executor)
    s = screening(factors, simulate, n_runs=pb_runs, replicates=replicates, alpha=alpha, **common)
    y = _pick_response(s.runs, ["std_order", "replicate", "seed"] + [f.name for f in as_factors(factors)], response)
    direction = "ascent" if float(s.runs[y].mean()) < target else "descent"
    a = ascent(factors, s.effects, simulate, target, held=held, step_sizes=step_sizes, n_steps=n_steps,
               direction=direction, limits=limits, replicates=replicates, **common)
    rs = response_surface(a.region, simulate, held=a.held, replicates=replicates, alpha=alpha, **common)
    opt = optimum(rs.reduced_coefficients, a.region, target, rule=rule, calibration=calibration, store=store,
                  unreachable=unreachable)
    refined = refine_verification(
        rs, a.region, opt.chosen, simulate, target, surface_solver(a.region, target, rule, unreachable),
        held=a.held, replicates=verification_replicates, tolerance=verification_tolerance,
        max_rounds=refine_rounds, alpha=alpha, **common)
    return Calibration(screening=s, ascent=a, surface=rs, optimum=refined.final_solution(opt),
                       verification=refined.rounds[-1], refinement=refined)
