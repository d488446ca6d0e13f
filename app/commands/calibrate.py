"""`reposelab calibrate`: the paper's calibration procedure on the real DEM angle-of-repose rig.

screening (Plackett–Burman) -> steepest ascent, followed past the screening region as far as
it must go to reach the measured angle (within physical limits) -> response surface
(Box–Behnken; face-centred CCD for two factors) over the best step +- one step -> inverse
solution for the target (level set, its extent, one point by a stated rule) -> verification
with several random seeds; a verification that misses the tolerance is pooled into the surface,
solved again and verified with new seeds (doe.pipeline.refine_verification). Every pile is
committed to the run store as it completes, so rerunning the same command resumes, and
`import_results` puts a run folder's piles back into a store. The run folder gets a material card (readable by
`reposelab pile --material CARD`), the stage tables as CSV, summary.json and report.html with
SVG plots.

The doe stages (doe.pipeline) and the rig bridge (dem.rigs.calibration) are joined here:
`run_calibration(config, store, executor)` is the API, `write_outputs` the report.
"""
from __future__ import annotations

import html
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from dem.rigs.calibration import (COMPONENTS, PHYSICAL_LIMITS, CalibrationConfig, calibrated_card, calibrated_pairs,
                                  card_toml, load_calibration_config, parse_pair_parameter, range_flags, reread_snapshot,
                                  runs_toe_spread, table_record, unread_piles)
from dem.rigs.lifting_cylinder import SPREAD_FLOOR, LiftingCylinderGeometry
from doe.anova import predict
from doe.ascent import path_trend, steepest_ascent_path, step_signs
from doe.executors import DaskExecutor, ProcessExecutor, SerialExecutor
from doe.factors import as_factors
from doe.inverse import Inversion
from doe.paper import printed_anova
from doe.pipeline import Ascent, RefinedVerification, ResponseSurface, Screening, Verification, ascent, optimum, \
    refine_verification, response_surface, screening, screening_effects_without, surface_solver
from doe.report import json_safe, records, text_table
from doe.runstore import RunStore, code_version, run_key, utc_now

NAME = "calibrate"
HELP = ("calibrate contact parameters against the measured angle of repose on the DEM rig "
        "(screening -> steepest ascent -> response surface -> optimum -> verification)")

Log = Callable[[str], None]
# Steps past the best one before the path counts as having turned away from the target: one
# noisy pile must not end the climb (Box–Wilson practice: stop after repeated failures to improve).
PATIENCE = 2


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


@dataclass
class CalibrationOutcome:
    name: str
    config: CalibrationConfig
    screening: Screening
    ascent: Ascent
    surface: ResponseSurface
    optimum: Inversion                # the solution the last round verified: its values, level set, extent
    surface_optimum: Inversion        # the response surface's own solution (verification round 1)
    verification: Verification        # the last verification round: the calibration's verdict
    refinement: RefinedVerification   # every verification round (one unless the first missed)
    values: dict[str, float]          # every factor: its calibrated (moving) or held value
    roles: dict[str, str]             # factor -> "calibrated" | "held"
    flags: pd.DataFrame               # dem.rigs.calibration.range_flags
    comparison: pd.DataFrame          # ours vs the base card (the paper's final values) vs measured
    significance: pd.DataFrame        # our screening vs the paper's Table 9 (seed defaults)
    screening_read_effects: pd.DataFrame | None  # the screening refitted on its read piles (None: all read)
    direction: str
    moving: list[str]                 # the factors the (first) path moved
    second_leg: Ascent | None         # the leg from the first path's closest step, where that fell short
    surface_region: pd.DataFrame      # the response surface's factor table (path factors, widened to two)
    surface_held: pd.DataFrame        # name, value of the factors held through surface and verification
    notes: list[str]
    wall_time_s: float                # this invocation
    run_wall_time_s: float            # sum of the piles' own wall times (all sessions)
    new_runs: int                     # piles computed by this invocation (0 on a replay)
    store_path: str


# --------------------------------------------------------------------------------------------
# stages
# --------------------------------------------------------------------------------------------
def choose_moving(effects: pd.DataFrame, max_moving: int, moving: list[str] | None = None) -> list[str]:
    """The factors carried into the ascent: `moving` if given, else the significant ones with the
    largest |t| (at most max_moving, as the paper carried three)."""
    terms = list(effects["term"])
    if moving:
        unknown = [m for m in moving if m not in terms]
        if unknown:
            raise ValueError(f"--moving names {unknown}, not among the screened factors {terms}")
        return list(moving)
    sig = effects[effects["significant"]].sort_values("abs_t", ascending=False)
    if sig.empty:
        table = ", ".join(f"{t} (t = {v:.2f}, p = {p:.3g})" for t, v, p in zip(effects["term"], effects["t"], effects["p"]))
        raise ValueError("no factor was significant in the screening (" + table + "); name the factors to move "
                         "with --moving, raise --alpha, add --replicates or widen the factor ranges")
    return list(sig["term"])[:max_moving]


def moving_note(effects: pd.DataFrame, moving: list[str], named: list[str] | None) -> str | None:
    """A note where the moving factors were named (--moving) and some of them are not significant
    in the screening: the path then follows the named signs, not a demonstrated effect."""
    if not named:
        return None
    eff = effects.set_index("term")
    weak = [m for m in moving if not bool(eff.loc[m, "significant"])]
    if not weak:
        return None
    return ("moving factors named, not found: " + ", ".join(f"{m} (t = {float(eff.loc[m, 't']):.2f}, p = "
                                                            f"{float(eff.loc[m, 'p']):.3g})" for m in weak)
            + " are not significant in the screening, so the path follows their estimated signs")


def spread_note(config: CalibrationConfig, runs: pd.DataFrame) -> str | None:
    """A note where the piles hardly flowed out of the cylinder (median toe under SPREAD_FLOOR
    cylinder radii): then the rig, not the contact parameters, sets what the chord reads."""
    geometry = getattr(config.simulator, "geometry", None)
    spread = runs_toe_spread(runs, geometry) if geometry is not None else pd.Series(dtype=float)
    if spread.empty or float(spread.median()) >= SPREAD_FLOOR:
        return None
    return (f"the piles hardly flowed out of the cylinder: their toes lie at {spread.median():.2f} of its radius "
            f"(median of {len(spread)}; {spread.min():.2f}-{spread.max():.2f}), under {SPREAD_FLOOR:g}. Such a pile "
            "is the bed with slumped edges: its chord reads the bed's height over the cylinder's radius more "
            "than the contact parameters. Pour more particles or use a narrower cylinder")


def widen_region(config: CalibrationConfig, region: pd.DataFrame, held: pd.DataFrame,
                 effects: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """A response surface needs two factors. Where the path moved one, add the held factor with
    the next largest screening |t|, over its held value +- one step (inside its physical limits).
    Returns the region, the held table and a note ('' when nothing was added)."""
    if len(region) >= 2:
        return region, held, ""
    candidates = effects[effects["term"].isin(set(held["name"]))].sort_values("abs_t", ascending=False)
    if candidates.empty:
        raise ValueError("a response surface needs two factors, and no other factor was screened; "
                         "add one with --factor or move two with --moving")
    extra = candidates.iloc[0]
    name = str(extra["term"])
    value = float(held.loc[held["name"] == name, "value"].iloc[0])
    step = float(config.steps[name])
    lo, hi = _limits_for(config).get(name, (-np.inf, np.inf))
    unit = config.factors.set_index("name").loc[name, "unit"]
    row = pd.DataFrame([{"name": name, "unit": unit, "low": max(value - step, lo), "high": min(value + step, hi)}])
    region = pd.concat([region, row[region.columns]], ignore_index=True)
    held = held[held["name"] != name].reset_index(drop=True)
    note = (f"only {', '.join(region['name'].iloc[:-1])} moved along the path; the response surface adds {name}, "
            f"the next largest screening effect (t = {extra['t']:.2f}, p = {extra['p']:.3g}), over {value:g} +- {step:g}")
    return region, held, note


def _limits_for(config: CalibrationConfig) -> dict[str, tuple[float, float]]:
    return {r.name: PHYSICAL_LIMITS[r.parameter] for r in config.factors.itertuples(index=False)}


def steps_within_limits(factors, coefficients: dict[str, float], held: dict[str, float], step_sizes: dict[str, float],
                        direction: str, max_steps: int, limits: dict[str, tuple[float, float]],
                        base: dict[str, float] | None = None) -> tuple[int, str]:
    """How many path steps stay inside the physical limits, and which factor stops it (or '')."""
    path = steepest_ascent_path(factors, coefficients, held, n_steps=max_steps, step_sizes=step_sizes,
                                base=base, direction=direction)
    for i, row in path.iterrows():
        for name in coefficients:
            lo, hi = limits.get(name, (-np.inf, np.inf))
            if not lo - 1e-12 <= row[name] <= hi + 1e-12:
                return int(i), f"{name} would reach {row[name]:g}, outside its physical limits {lo:g}..{hi:g}"
    return max_steps, ""


def brackets(path: pd.DataFrame) -> bool:
    """Whether a path's mean reaches or crosses the target between two steps."""
    err = path["error"].to_numpy(dtype=float)
    return bool(np.any(err == 0) or np.any(np.sign(err[:-1]) != np.sign(err[1:])))


def follow_path(config: CalibrationConfig, effects: pd.DataFrame, moving: list[str], direction: str, target: float,
                common: dict, log: Log, factor_table: pd.DataFrame | None = None,
                held: dict[str, float] | None = None, base: dict[str, float] | None = None,
                stage: str = "ascent") -> tuple[Ascent, list[str]]:
    """The steepest-ascent stage, extended past the screening region until the path brackets the
    target (the mean crosses it between two steps), turns away from it, or meets max_steps or a
    physical limit. Runs of earlier lengths are reused from the store, so each extension costs
    only its new steps.

    factor_table / held / base: the factors' ranges (default: the config's), the held values
    (default: the centres) and the moving factors' start (default: the end of their range the path
    leaves), for a second leg that starts where the first one came closest; `stage` names it."""
    opts = config.options
    fs = as_factors(config.factor_table() if factor_table is None else factor_table)
    eff = effects.set_index("term")
    coefficients = {f.name: float(eff.loc[f.name, "coefficient"]) for f in fs if f.name in moving}
    held = {f.name: f.centre for f in fs if f.name not in moving} if held is None else dict(held)
    step_sizes = {m: config.steps[m] for m in coefficients}
    limits = _limits_for(config)
    cap, stopper = steps_within_limits(fs, coefficients, held, step_sizes, direction, opts["max_steps"], limits,
                                       base)
    if cap < 2:
        raise ValueError(f"the {direction} path leaves the physical limits at once ({stopper}); shorten the steps")
    n = min(opts["n_steps"], cap)
    what = "the path" if stage == "ascent" else "the second leg"
    notes = []
    while True:
        signs = step_signs(coefficients, direction)
        log(f"{direction} ({stage}): {n} steps along "
            + ", ".join(f"{m} {signs[m] * step_sizes[m]:+g}" for m in coefficients))
        a = ascent(fs, effects, config.simulator, target, held=held, step_sizes=step_sizes, n_steps=n, base=base,
                   direction=direction, moving=moving, limits=limits, replicates=opts["replicates"], stage=stage,
                   **common)
        best = int(a.best["step"].iloc[0])
        if brackets(a.path):
            break
        if best <= n - PATIENCE:
            notes.append(f"{what} turned away from the target {target:g} deg before reaching it (closest at step "
                         f"{best}, {float(a.best['mean'].iloc[0]):.2f} deg): the moving factors cannot reach it")
            break
        if n >= cap:
            why = stopper or f"max_steps = {opts['max_steps']}"
            notes.append(f"{what} stopped at step {n} without reaching the target {target:g} deg ({why}); "
                         f"closest {float(a.best['mean'].iloc[0]):.2f} deg at step {best}")
            break
        n = min(n + opts["extend_by"], cap)
    if n > opts["n_steps"]:
        notes.append(f"{what} was extended from {opts['n_steps']} to {n} steps (the target was not bracketed "
                     "in fewer)")
    trend = path_trend(a.runs, opts["response"])
    if trend["p"] > opts["alpha"]:
        notes.append(f"along {what} the response changes by {trend['slope']:+.2f} +- {trend['slope_se']:.2f} deg a "
                     f"step (p {trend['p']:.2g}, {trend['n']} piles): no trend above the piles' noise, so the "
                     "step closest to the target is the noise's choice")
    screened = {f.name: f for f in as_factors(config.factor_table())}
    best_row = a.best.iloc[0]
    outside = [f"{m} = {best_row[m]:g} (screened {screened[m].low:g}-{screened[m].high:g})" for m in coefficients
               if not screened[m].low - 1e-12 <= best_row[m] <= screened[m].high + 1e-12]
    if outside:
        notes.append(f"the best step of {what} lies outside the screening region: " + ", ".join(outside))
    return a, notes


def second_leg_factors(effects: pd.DataFrame, first: Ascent, direction: str, max_moving: int) -> list[str]:
    """The held factors whose screening effect points toward the target, largest |t| first (at
    most max_moving): what is left to move once the first path cannot reach the target."""
    sign = 1.0 if direction == "ascent" else -1.0
    held = set(first.held["name"])
    toward = effects[effects["term"].isin(held) & (np.sign(effects["coefficient"].astype(float)) == sign)]
    return list(toward.sort_values("abs_t", ascending=False)["term"])[:max_moving]


def follow_second_leg(config: CalibrationConfig, effects: pd.DataFrame, first: Ascent, direction: str,
                      target: float, common: dict, log: Log) -> tuple[Ascent | None, list[str]]:
    """Where the first path neither reached nor crossed the target, a second steepest-ascent leg from
    its closest step: the first path's factors stay at that step's values, and the held factors whose
    screening effects point toward the target move, each by its own step (the screening's signs; a
    factor's effect there is small, which is why it was held, but once the first factors saturate it
    is what is left). Returns the leg (None when no factor is left to move) and its notes."""
    more = second_leg_factors(effects, first, direction, config.options["max_moving"])
    best = first.best.iloc[0]
    if not more:
        return None, [f"the path did not reach the target and no held factor's screening effect points toward "
                      f"it: no second leg (closest {float(best['mean']):.2f} deg)"]
    eff = effects.set_index("term")
    first_moving = list(first.region["name"])
    # the first path's factors are held at its closest step, inside the region around it
    table = config.factor_table().set_index("name")
    for r in first.region.itertuples(index=False):
        table.loc[r.name, ["low", "high"]] = [r.low, r.high]
    table = table.reset_index()
    held_now = dict(zip(first.held["name"], first.held["value"].astype(float)))
    held = {m: float(best[m]) for m in first_moving} | {n: v for n, v in held_now.items() if n not in more}
    base = {m: held_now[m] for m in more}
    why = ", ".join(f"{m} (t = {float(eff.loc[m, 't']):.2f}, p = {float(eff.loc[m, 'p']):.3g})" for m in more)
    notes = [f"the path along {', '.join(first_moving)} did not reach the target {target:g} deg (closest "
             f"{float(best['mean']):.2f} deg at step {int(best['step'])}): a second leg from that step moves {why}, "
             f"the held factors whose screening effects point toward the target, with "
             f"{', '.join(f'{m} = {float(best[m]):g}' for m in first_moving)} kept"]
    log(notes[0])
    leg, leg_notes = follow_path(config, effects, more, direction, target, common, log, factor_table=table,
                                 held=held, base=base, stage="ascent2")
    return leg, notes + leg_notes


def unread_notes(config: CalibrationConfig, s: Screening, stages: dict[str, pd.DataFrame], response: str
                 ) -> tuple[list[str], pd.DataFrame | None]:
    """Notes on the piles too low to read, whose 0 deg placeholder the fits take as a measurement,
    and the screening's effects refitted without them (None where every screening pile was read).
    The placeholder keeps the procedure going; the notes say how much a result leans on it."""
    notes = []
    unread = unread_piles(s.runs, response)
    refit = screening_effects_without(s, config.factor_table(), unread, response, config.options["alpha"])
    if unread.any():
        k = int(unread.sum())
        note = (f"{k} of {len(unread)} screening piles {'was' if k == 1 else 'were'} too low to read and count "
                f"as 0 deg in the screening fit")
        if refit is None:
            note += "; the read piles cannot test every main effect without them (too few, or factors alias)"
        else:
            significant = refit.loc[refit["significant"], "term"].tolist()
            largest = ", ".join(f"{r.term} {r.effect:+.1f} deg (p {r.p:.2g})" for r in refit.head(3).itertuples())
            note += (f"; refitted on the {len(unread) - k} read piles, significant at "
                     f"{config.options['alpha']:g}: {', '.join(significant) or 'none'} (largest: {largest})")
        notes.append(note)
    for stage, runs in stages.items():
        n = int(unread_piles(runs, response).sum()) if len(runs) else 0
        if n:
            notes.append(f"{n} of {len(runs)} {stage} piles {'was' if n == 1 else 'were'} too low to read and "
                         "count as 0 deg")
    return notes, refit


def _paper_significance(config: CalibrationConfig, effects: pd.DataFrame) -> pd.DataFrame:
    """Our screening beside the paper's Table 9 (only for the paper's Table 7 factors)."""
    ours = effects.set_index("term")
    rows = []
    from_table7 = config.factors["level_source"].str.startswith("Table 7").all()
    printed = {}
    if from_table7:
        t9 = printed_anova(9)
        printed = {r["Source"]: float(str(r["P-value"]).replace("<", "")) for _, r in t9.iterrows()}
    paper_moved = set(config.paper_moved) if from_table7 else set()  # Tables 10-13's C, D, E in Table 7 letters
    for r in config.factors.itertuples(index=False):
        row = {"name": r.name, "pair": r.pair, "parameter": r.parameter,
               "effect_deg": float(ours.loc[r.name, "effect"]), "t": float(ours.loc[r.name, "t"]),
               "p": float(ours.loc[r.name, "p"]), "significant": bool(ours.loc[r.name, "significant"])}
        if from_table7:
            row["paper_p_table9"] = printed.get(r.name, np.nan)
            row["paper_significant_table9"] = bool(printed.get(r.name, 1.0) < 0.05)
            row["paper_moved_tables10_13"] = r.name in paper_moved
        rows.append(row)
    return pd.DataFrame(rows)


DESIGN_COLUMNS = {"seed", "std_order", "step", "replicate"}  # a run table's other columns are responses
RUN_TABLE = re.compile(r"^(screening|ascent2?|surface|verification\d*)_runs\.csv$")


def import_results(store: RunStore, results_dir: str | Path, calibration: str) -> int:
    """Commit into `store` every pile that a calibration's output folder lists (its
    `tables/*_runs.csv` keep each pile's factor values, seed and responses), under the stage it
    ran in and the code version that ran it (summary.json), so a calibration whose store is gone
    is resumed from its committed results instead of recomputed. Refuses a folder written for
    another calibration name: its rig settings differ, and its piles would answer another question.
    Returns the number of piles committed (piles already in the store are kept as they are)."""
    folder = Path(results_dir)
    try:
        summary_ = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        names = pd.read_csv(folder / "tables" / "factors.csv")["name"].astype(str).tolist()
    except (OSError, ValueError, KeyError) as err:
        raise ValueError(f"{folder} is not a calibration output folder (summary.json and tables/factors.csv): "
                         f"{err}") from err
    if summary_.get("calibration") != calibration:
        raise ValueError(f"{folder} holds calibration {summary_.get('calibration')!r}, this one is {calibration!r}: "
                         "the rig settings differ (component, particles, geometry, rolling model or timestep), "
                         "so its piles cannot be reused; run with the folder's settings or without --import-results")
    version = str(summary_.get("code_version", "unknown"))
    now = utc_now()
    before = store.count()
    for path in sorted((folder / "tables").glob("*_runs.csv")):
        m = RUN_TABLE.match(path.name)
        if m is None:
            continue
        table = pd.read_csv(path)
        missing = [c for c in names + ["seed"] if c not in table.columns]
        if missing:
            raise ValueError(f"{path} lacks the columns {missing}")
        outputs = [c for c in table.columns if c not in set(names) | DESIGN_COLUMNS]
        stage = f"{calibration}/{m.group(1)}"
        for row in table.itertuples(index=False):
            r = row._asdict()
            inputs = {n: float(r[n]) for n in names}
            seed = int(r["seed"])
            store.commit_run(run_key(stage, inputs, seed), stage, inputs, seed, {c: r[c] for c in outputs},
                             now, now, code_version=version)
    return store.count() - before


def reread_piles(store: RunStore, calibration: str, piles_dir: str | Path) -> pd.DataFrame:
    """Re-read every stored pile of `calibration` that has a snapshot in `piles_dir` with the
    current reader and amend its outputs in the store, so the stages computed from them next
    use the corrected readings without simulating again. Returns one row per pile whose
    angle reading changed (seed, stage, before, after). A seed shared by two stored runs is
    skipped: its one snapshot cannot say which run it belongs to."""
    runs = store.runs(f"{calibration}/")
    counts = runs["seed"].value_counts() if len(runs) else pd.Series(dtype=int)
    by_seed = {int(seed): (key, stage) for seed, key, stage in zip(runs.get("seed", []), runs.get("key", []),
                                                                    runs.get("stage", []))}
    changed = []
    for path in sorted(Path(piles_dir).glob("pile_*.npz")):
        seed, responses = reread_snapshot(path)
        if seed not in by_seed or counts[seed] > 1:
            continue
        key, stage = by_seed[seed]
        before = store.amend_outputs(key, responses)
        old = before.get("angle_of_repose_deg")
        if old is None or not math.isclose(old, responses["angle_of_repose_deg"], abs_tol=1e-9):
            changed.append({"seed": seed, "stage": stage, "angle_before_deg": old,
                            "angle_after_deg": responses["angle_of_repose_deg"],
                            "sides_read_after": responses["sides_read"]})
    return pd.DataFrame(changed, columns=["seed", "stage", "angle_before_deg", "angle_after_deg", "sides_read_after"])


def run_calibration(config: CalibrationConfig, store: RunStore, executor=None, calibration: str | None = None,
                    log: Log = _stderr) -> CalibrationOutcome:
    """All stages on the DEM rig; rerun with the same config and store to resume (piles already in
    the store are not recomputed). `calibration` names it in the store (default: component and a
    fingerprint of the rig settings, so a changed rig never reuses another rig's piles)."""
    if config.target_deg is None:
        raise ValueError(f"no target angle for the {config.component} calibration ({config.target_source}); "
                         "pass --target DEG (a measured angle of repose)")
    target = float(config.target_deg)
    sim = config.simulator
    name = calibration or f"{config.component}-{sim.fingerprint()}"
    opts = config.options
    common = dict(response=opts["response"], seed=opts["seed"], calibration=name, store=store, executor=executor)
    before = store.count()
    start = time.perf_counter()
    notes = list(config.notes)

    log(f"[{name}] screening: Plackett–Burman of {len(config.factors)} factors, "
        f"{getattr(sim, 'n_particles', '?')} particles per pile")
    s = screening(config.factor_table(), sim, n_runs=opts["pb_runs"], replicates=opts["replicates"],
                  alpha=opts["alpha"], **common)
    y = opts["response"]
    spread = spread_note(config, s.runs)
    if spread:
        log(f"[{name}] {spread}")
        notes.append(spread)
    try:
        moving = choose_moving(s.effects, opts["max_moving"], opts["moving"])
    except ValueError as e:  # a quiet screening on a rig whose piles did not flow: say so with it
        if not spread:
            raise
        raise ValueError(f"{e}. Note: {spread}") from e
    named = moving_note(s.effects, moving, opts["moving"])
    if named:
        notes.append(named)
    mean = float(s.runs[y].mean())
    direction = "ascent" if mean < target else "descent"
    notes.append(f"screening mean {mean:.2f} deg vs target {target:g} deg: {direction} along {', '.join(moving)}")
    a, path_notes = follow_path(config, s.effects, moving, direction, target, common, log)
    notes += path_notes
    leg, closest = None, a
    if not brackets(a.path) and opts["second_leg"]:
        leg, leg_notes = follow_second_leg(config, s.effects, a, direction, target, common, log)
        notes += leg_notes
        if leg is not None:
            if abs(float(leg.best["error"].iloc[0])) < abs(float(a.best["error"].iloc[0])):
                closest = leg
            else:
                notes.append("the second leg came no closer to the target than the first path: the response "
                             "surface is built around the first path's closest step")

    region, held, widen_note = widen_region(config, closest.region, closest.held, s.effects)
    if widen_note:
        notes.append(widen_note)
        log(widen_note)
    log(f"[{name}] response surface over {', '.join(region['name'])}")
    rs = response_surface(region, sim, held=held, replicates=opts["replicates"], alpha=opts["alpha"], **common)
    opt = optimum(rs.reduced_coefficients, region, target, rule=opts["rule"], calibration=name, store=store,
                  unreachable="closest")
    if not opt.reached:
        notes.append(opt.rule)

    log(f"[{name}] verification: {opts['verification_replicates']} piles at the chosen point")
    refined = refine_verification(
        rs, region, opt.chosen, sim, target, surface_solver(region, target, opts["rule"], "closest"),
        held=held, replicates=opts["verification_replicates"], tolerance=opts["verification_tolerance"],
        max_rounds=opts["refine_rounds"], alpha=opts["alpha"], **common)
    for note in refined.notes:
        log(f"[{name}] {note}")
    notes += refined.notes
    v, point = refined.rounds[-1], refined.points[-1]
    values = {n: float(point[n].iloc[0]) for n in region["name"]}
    values |= {str(n): float(x) for n, x in zip(held["name"], held["value"])}
    roles = {n: ("calibrated" if n in set(region["name"]) else "held") for n in values}
    flags = range_flags(values, config.factors, config.measured_ranges, roles)
    for r in flags[flags["flag"]].itertuples(index=False):
        notes.append(f"{r.name} = {r.pair}.{r.parameter} = {r.value:.4g} is {r.status} the measured range "
                     f"{r.measured_low:g}-{r.measured_high:g} (Tables 2-5): it compensates for something the model lacks")
    comparison = flags[["name", "pair", "parameter", "role", "value", "measured_low", "measured_high", "status"]].copy()
    comparison["base_card_value"] = [config.paper_values.get(p, {}).get(q, np.nan)
                                     for p, q in zip(comparison["pair"], comparison["parameter"])]
    stages = {"path": a.runs, "second-leg": leg.runs if leg is not None else pd.DataFrame(),
              "response-surface": rs.runs,
              "verification": pd.concat([r.runs for r in refined.rounds], ignore_index=True)}
    low_notes, read_only_effects = unread_notes(config, s, stages, opts["response"])
    for note in low_notes:
        log(f"[{name}] {note}")
    notes += low_notes
    significance = _paper_significance(config, s.effects)
    store_runs = store.runs(name + "/")
    run_wall = float(store_runs["wall_time_s"].sum()) if "wall_time_s" in store_runs.columns else float("nan")
    out = CalibrationOutcome(
        name=name, config=config, screening=s, ascent=a, surface=rs, optimum=refined.final_solution(opt),
        surface_optimum=opt, verification=v,
        refinement=refined, values=values,
        roles=roles, flags=flags, comparison=comparison, significance=significance,
        screening_read_effects=read_only_effects, direction=direction,
        moving=list(a.region["name"]), second_leg=leg, surface_region=region, surface_held=held, notes=notes,
        wall_time_s=time.perf_counter() - start, run_wall_time_s=run_wall, new_runs=store.count() - before,
        store_path=str(store.path))
    tables = {"flags": flags, "comparison": comparison, "significance": significance,
              "surface_region": region, "held": held, "notes": pd.DataFrame({"note": notes})}
    if read_only_effects is not None:
        tables["screening_effects_read_piles"] = read_only_effects
    for n_, t in tables.items():
        store.put_table(name, n_, t)
    return out


# --------------------------------------------------------------------------------------------
# outputs: card, CSV, JSON, HTML with SVG plots
# --------------------------------------------------------------------------------------------
def summary(outcome: CalibrationOutcome) -> dict:
    c, v = outcome.config, outcome.verification.summary.iloc[0]
    return json_safe({
        "calibration": outcome.name, "component": c.component, "target_deg": c.target_deg,
        "target_source": c.target_source, "n_particles": c.simulator.n_particles, "rolling": c.simulator.rolling,
        "geometry": c.simulator.settings()["geometry"],
        "values": outcome.values, "roles": outcome.roles, "moving": outcome.moving, "direction": outcome.direction,
        "predicted_deg": float(v["predicted"]),
        "verification": {k: v[k] for k in ("mean", "sd", "n", "band_low", "band_high", "target", "error",
                                           "relative_error_percent")},
        "verification_angles_deg": outcome.verification.runs[c.options["response"]].tolist(),
        "within_1_deg": bool(abs(v["error"]) <= 1.0),
        "verification_rounds": records(outcome.refinement.table),
        "out_of_measured_range": records(outcome.flags[outcome.flags["flag"]]),
        "flags": records(outcome.flags), "extent": records(outcome.optimum.extent),
        "extent_source": _solution_source(outcome),
        "significance": records(outcome.significance), "comparison": records(outcome.comparison),
        "second_leg": outcome.second_leg is not None,
        "second_leg_moving": [] if outcome.second_leg is None else list(outcome.second_leg.region["name"]),
        "piles": int(len(outcome.screening.runs) + len(outcome.ascent.runs) + len(outcome.surface.runs)
                     + int(outcome.refinement.table["n"].sum())
                     + (0 if outcome.second_leg is None else len(outcome.second_leg.runs))),
        "new_piles_this_run": outcome.new_runs, "wall_time_s": outcome.wall_time_s,
        "run_wall_time_s": outcome.run_wall_time_s, "notes": outcome.notes, "store": outcome.store_path,
        "config_sources": c.sources, "code_version": code_version(),
    })


def _solution_source(outcome: CalibrationOutcome) -> str:
    """Which surface's solution gave the calibrated values: the response surface's, or the refit
    that pooled the missed rounds' piles (whose point the last round verified)."""
    k = len(outcome.refinement.solutions)
    if not k:
        return "the response surface"
    rounds = "round 1" if k == 1 else f"rounds 1-{k}"
    return (f"the response surface refitted with the verification piles of {rounds} pooled "
            f"(surface_refit{k + 1}), whose point round {k + 1} verified")


def _stage_tables(outcome: CalibrationOutcome) -> dict[str, pd.DataFrame]:
    s, a, rs, o, v = outcome.screening, outcome.ascent, outcome.surface, outcome.surface_optimum, outcome.verification
    factors = outcome.config.factors.copy()
    factors["step"] = [outcome.config.steps[n] for n in factors["name"]]
    factors["step_source"] = [outcome.config.step_sources[n] for n in factors["name"]]
    second = {} if outcome.second_leg is None else {"ascent2_runs": outcome.second_leg.runs,
                                                     "ascent2_path": outcome.second_leg.path}
    # each round under its store stage's name, so import_results puts every pile back where it ran
    refinement = {f"verification{'' if k == 1 else k}_runs": r.runs
                  for k, r in enumerate(outcome.refinement.rounds, start=1)}
    refinement |= {f"surface_refit{k}_reduced_actual_coefficients": refit.reduced_actual_coefficients
                   for k, refit in enumerate(outcome.refinement.refits, start=2)}
    refinement |= {f"optimum_refit{k}_extent": solution.extent
                   for k, solution in enumerate(outcome.refinement.solutions, start=2)}
    read = {} if outcome.screening_read_effects is None else {
        "screening_effects_read_piles": outcome.screening_read_effects}
    return {"factors": factors, "screening_runs": s.runs, "screening_anova": s.anova,
            "screening_statistics": s.statistics, "screening_effects": s.effects, **read, "ascent_runs": a.runs,
            "ascent_path": a.path, **second, "surface_region": outcome.surface_region, "held": outcome.surface_held,
            "surface_runs": rs.runs,
            "surface_anova": rs.anova, "surface_statistics": rs.statistics,
            "surface_reduced_anova": rs.reduced_anova, "surface_reduced_coefficients": rs.reduced_coefficients,
            "surface_reduced_actual_coefficients": rs.reduced_actual_coefficients,
            "surface_elimination": rs.elimination, "optimum_extent": o.extent, "optimum_chosen": o.chosen,
            **refinement, "verification_summary": v.summary, "verification_rounds": outcome.refinement.table,
            "flags": outcome.flags,
            "comparison": outcome.comparison, "significance": outcome.significance}


def card_for(outcome: CalibrationOutcome) -> dict:
    c = outcome.config
    sim = c.simulator
    pairs = calibrated_pairs(sim.materials(outcome.values))
    tables = _stage_tables(outcome)
    keep = ["factors", "screening_runs", "screening_anova", "screening_effects", "ascent_path", "surface_region",
            "held", "surface_runs", "surface_reduced_anova", "surface_reduced_actual_coefficients", "optimum_extent",
            "verification_runs", "verification_rounds", "flags", "significance"]
    later_rounds = [f"{table}{k}{suffix}" for k in range(2, len(outcome.refinement.rounds) + 1)
                    for table, suffix in (("verification", "_runs"), ("optimum_refit", "_extent"))]
    vs = outcome.verification.summary.iloc[0]
    calibration = {
        "component": c.component, "name": outcome.name,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"), "code_version": code_version(),
        "target_deg": float(c.target_deg), "target_source": c.target_source, "response": c.options["response"],
        "n_particles": int(sim.n_particles), "rolling": sim.rolling, "geometry": sim.settings()["geometry"],
        "dt_fraction": float(sim.dt_fraction),  # the values hold at this timestep (EDEM's rolling torque creeps)
        "force_velocity": sim.force_velocity,   # ... and with this integrator
        "values": dict(outcome.values), "roles": dict(outcome.roles),
        "calibrated_pairs": sorted(set(c.factors["pair"])),
        "predicted_deg": float(vs["predicted"]), "optimum_rule": outcome.optimum.rule,
        "optimum_source": _solution_source(outcome),
        "verification": {k: float(vs[k]) for k in ("mean", "sd", "n", "band_low", "band_high", "error",
                                                   "relative_error_percent")},
        "out_of_measured_range": [f"{r.pair}.{r.parameter} = {r.value:.4g} ({r.status} {r.measured_low:g}-"
                                  f"{r.measured_high:g})" for r in outcome.flags[outcome.flags["flag"]].itertuples()],
        "notes": list(outcome.notes), "options": {k: v for k, v in c.options.items() if v is not None},
        "tables": {k: table_record(tables[k]) for k in keep + later_rounds + ["ascent2_path"] if k in tables},
    }
    source = (f"reposelab calibrate --component {c.component} ({outcome.name}, {calibration['created']}): "
              f"verified {vs['mean']:.2f} +- {vs['sd']:.2f} deg over {int(vs['n'])} piles vs {c.target_deg:g} deg")
    return calibrated_card(sim.card_path, pairs, calibration, contact_set=sim.contact_set, source=source)


def write_outputs(outcome: CalibrationOutcome, out_dir: str | Path) -> dict[str, str]:
    """Card, CSV tables, summary.json, SVG plots and report.html into out_dir; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    card_path = out / f"{outcome.config.component}_calibrated.toml"
    card_path.write_text(card_toml(card_for(outcome), header=(
        f"Material card written by `reposelab calibrate` ({outcome.name}).\n"
        "[calibrated] holds the calibrated pair parameters; [base_calibrated] the base card's; "
        "[calibration] what was run and how it verified.")), encoding="utf-8")
    files["card"] = str(card_path)
    tables_dir = out / "tables"
    tables_dir.mkdir(exist_ok=True)
    for n, t in _stage_tables(outcome).items():
        t.to_csv(tables_dir / f"{n}.csv", index=False)
    files["tables"] = str(tables_dir)
    s = summary(outcome)
    (out / "summary.json").write_text(json.dumps(s, indent=2, ensure_ascii=False), encoding="utf-8")
    files["summary"] = str(out / "summary.json")
    plots = _plots(outcome, out / "piles")
    for n, svg in plots.items():
        (out / f"{n}.svg").write_text(svg, encoding="utf-8")
    (out / "report.html").write_text(_html(outcome, s, plots), encoding="utf-8")
    files["report"] = str(out / "report.html")
    return files


class _Plot:
    """A minimal SVG chart: linear axes, ticks, and marks added in data coordinates."""

    def __init__(self, x_range, y_range, width=560, height=320, title="", x_label="", y_label="", y_ticks=True):
        self.w, self.h, self.m = width, height, (48, 16, 34, 58)  # top, right, bottom, left
        self.x0, self.x1 = x_range
        self.y0, self.y1 = y_range
        if self.x1 <= self.x0:
            self.x1 = self.x0 + 1.0
        if self.y1 <= self.y0:
            self.y1 = self.y0 + 1.0
        self.title, self.x_label, self.y_label, self.y_ticks = title, x_label, y_label, y_ticks
        self.parts: list[str] = []

    def px(self, x):
        t, r, b, l = self.m
        return l + (x - self.x0) / (self.x1 - self.x0) * (self.w - l - r)

    def py(self, y):
        t, r, b, l = self.m
        return self.h - b - (y - self.y0) / (self.y1 - self.y0) * (self.h - t - b)

    def add(self, text: str) -> None:
        self.parts.append(text)

    def line(self, xs, ys, color="#1f77b4", width=1.5, dash=""):
        pts = " ".join(f"{self.px(x):.1f},{self.py(y):.1f}" for x, y in zip(xs, ys) if np.isfinite(x) and np.isfinite(y))
        d = f' stroke-dasharray="{dash}"' if dash else ""
        self.add(f'<polyline fill="none" stroke="{color}" stroke-width="{width}"{d} points="{pts}"/>')

    def dots(self, xs, ys, color="#1f77b4", r=3.0, title=None):
        for i, (x, y) in enumerate(zip(xs, ys)):
            if np.isfinite(x) and np.isfinite(y):
                tip = f"<title>{html.escape(title[i])}</title>" if title else ""
                self.add(f'<circle cx="{self.px(x):.1f}" cy="{self.py(y):.1f}" r="{r}" fill="{color}">{tip}</circle>')

    def hband(self, y_lo, y_hi, color="#2ca02c", opacity=0.12):
        y_top, y_bot = self.py(min(max(y_hi, self.y0), self.y1)), self.py(min(max(y_lo, self.y0), self.y1))
        self.add(f'<rect x="{self.px(self.x0):.1f}" y="{y_top:.1f}" width="{self.px(self.x1) - self.px(self.x0):.1f}" '
                 f'height="{max(0.0, y_bot - y_top):.1f}" fill="{color}" opacity="{opacity}"/>')

    def text(self, x, y, s, anchor="start", size=11, color="#333"):
        self.add(f'<text x="{self.px(x):.1f}" y="{self.py(y):.1f}" font-size="{size}" fill="{color}" '
                 f'text-anchor="{anchor}">{html.escape(s)}</text>')

    def svg(self) -> str:
        t, r, b, l = self.m
        ticks = []
        for v in _ticks(self.x0, self.x1):
            ticks.append(f'<line x1="{self.px(v):.1f}" y1="{self.h - b}" x2="{self.px(v):.1f}" y2="{self.h - b + 4}" stroke="#555"/>'
                         f'<text x="{self.px(v):.1f}" y="{self.h - b + 16}" font-size="10" text-anchor="middle">{v:g}</text>')
        for v in (_ticks(self.y0, self.y1) if self.y_ticks else []):
            ticks.append(f'<line x1="{l - 4}" y1="{self.py(v):.1f}" x2="{self.w - r}" y2="{self.py(v):.1f}" stroke="#eee"/>'
                         f'<text x="{l - 6}" y="{self.py(v) + 3:.1f}" font-size="10" text-anchor="end">{v:g}</text>')
        head = (f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.w}" height="{self.h}" '
                f'viewBox="0 0 {self.w} {self.h}" font-family="sans-serif">'
                f'<rect width="100%" height="100%" fill="white"/>'
                f'<text x="{l}" y="18" font-size="13" font-weight="bold">{html.escape(self.title)}</text>')
        axes = (f'<line x1="{l}" y1="{self.h - b}" x2="{self.w - r}" y2="{self.h - b}" stroke="#555"/>'
                f'<line x1="{l}" y1="{t}" x2="{l}" y2="{self.h - b}" stroke="#555"/>'
                f'<text x="{(l + self.w - r) / 2:.0f}" y="{self.h - 4}" font-size="11" text-anchor="middle">'
                f'{html.escape(self.x_label)}</text>'
                f'<text x="12" y="{(t + self.h - b) / 2:.0f}" font-size="11" text-anchor="middle" '
                f'transform="rotate(-90 12 {(t + self.h - b) / 2:.0f})">{html.escape(self.y_label)}</text>')
        return head + "".join(ticks) + axes + "".join(self.parts) + "</svg>"


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    span = hi - lo
    if not np.isfinite(span) or span <= 0:
        return [lo]
    raw = span / n
    mag = 10 ** math.floor(math.log10(raw))
    step = min((s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw), default=raw)
    first = math.ceil(lo / step) * step
    return [float(np.round(first + i * step, 10)) for i in range(int((hi - first) / step + 1e-9) + 1)]


def _colour(value: float, lo: float, hi: float) -> str:
    t = 0.0 if hi <= lo else min(1.0, max(0.0, (value - lo) / (hi - lo)))
    r, g, b = int(40 + 215 * t), int(70 + 120 * (1 - abs(2 * t - 1))), int(255 - 215 * t)
    return f"rgb({r},{g},{b})"


def _path_plot(path: pd.DataFrame, moving: list[str], factors: pd.DataFrame, target: float, y: str,
               title: str) -> str:
    """A path's mean angle by step, the target band, and 'out' under steps outside the screening ranges."""
    ys = path["mean"].to_numpy(float)
    lo_y, hi_y = min(ys.min(), target) - 2, max(ys.max(), target) + 2
    p = _Plot((0.5, len(path) + 0.5), (lo_y, hi_y), title=title, x_label="step", y_label=f"{y}")
    p.hband(target - 1, target + 1)
    p.line([0.5, len(path) + 0.5], [target, target], color="#2ca02c", dash="5 3")
    p.line(path["step"], ys)
    moving = [m for m in moving if m in path.columns]
    p.dots(path["step"], ys, title=[", ".join(f"{m}={r[m]:g}" for m in moving) + f": {r['mean']:.2f} deg"
                                    for _, r in path.iterrows()])
    fs = {r.name: r for r in factors.itertuples()}
    for _, r in path.iterrows():
        if not all(fs[m].low - 1e-12 <= r[m] <= fs[m].high + 1e-12 for m in moving):
            p.text(r["step"], lo_y + 0.5, "out", anchor="middle", size=9, color="#d62728")
    p.text(0.6, target + 1.2, f"target {target:g} +- 1 deg", size=10, color="#2ca02c")
    return p.svg()


def _plots(outcome: CalibrationOutcome, pile_dir: Path) -> dict[str, str]:
    c = outcome.config
    y = c.options["response"]
    target = float(c.target_deg)
    plots = {}
    # Pareto of standardized effects
    e = outcome.screening.effects.iloc[::-1].reset_index(drop=True)
    lim = float(e["t_limit"].iloc[0])
    bon = float(e["bonferroni_limit"].iloc[0])
    xmax = max(float(e["abs_t"].max()), bon) * 1.7  # room for the labels right of the bars
    p = _Plot((0, xmax), (-0.5, len(e) - 0.5), width=640, height=110 + 30 * len(e),
              title="Screening: Pareto of |t| (standardized effects; red: significant)", x_label="|t|", y_label="",
              y_ticks=False)
    labels = {r.name: f"{r.name} {r.pair}.{r.parameter}" for r in c.factors.itertuples()}
    for i, r in e.iterrows():
        colour = "#d62728" if r["significant"] else "#999"
        y_top, y_bot = p.py(i + 0.35), p.py(i - 0.35)
        p.add(f'<rect x="{p.px(0):.1f}" y="{y_top:.1f}" width="{p.px(r["abs_t"]) - p.px(0):.1f}" '
              f'height="{y_bot - y_top:.1f}" fill="{colour}"><title>effect {r["effect"]:.3g} deg, p {r["p"]:.3g}</title></rect>')
        p.text(r["abs_t"] + 0.02 * xmax, i - 0.1, f"{labels.get(r['term'], r['term'])} ({'+' if r['effect'] > 0 else '-'})", size=10)
    for v, dash in ((lim, "4 3"), (bon, "1 3")):
        p.line([v, v], [-0.5, len(e) - 0.5], color="#333", width=1, dash=dash)
    p.text(lim, len(e) - 0.55, f"t limit {lim:.2f}", size=9)
    plots["pareto"] = p.svg()
    # ascent path (and the second leg)
    plots["ascent"] = _path_plot(outcome.ascent.path, outcome.moving, c.factors, target, y,
                                 f"Steepest {outcome.direction}: pile angle along the path")
    if outcome.second_leg is not None:
        plots["ascent2"] = _path_plot(outcome.second_leg.path, list(outcome.second_leg.region["name"]), c.factors,
                                      target, y, "Second leg from the path's closest step")
    # response surface: predicted angle over the two factors of largest effect
    region = as_factors(outcome.surface_region)
    coef = outcome.surface.reduced_coefficients
    if len(region) >= 2:
        lin = coef.set_index("term")["coefficient"]
        order = sorted(region, key=lambda f: -abs(float(lin.get(f.name, 0.0))))
        fx, fy = order[0], order[1]
        n = 40
        g = np.linspace(-1, 1, n)
        X, Y = np.meshgrid(g, g)
        pts = pd.DataFrame({f.name: 0.0 for f in region}, index=range(n * n))
        pts[fx.name], pts[fy.name] = X.ravel(), Y.ravel()
        Z = predict(coef, pts).reshape(n, n)
        p = _Plot((fx.low, fx.high), (fy.low, fy.high), width=520, height=420,
                  title=f"Fitted surface, others at the centre ({y})", x_label=labels[fx.name], y_label=labels[fy.name])
        dx, dy = (fx.high - fx.low) / n, (fy.high - fy.low) / n
        zlo, zhi = float(Z.min()), float(Z.max())
        for i in range(n):
            for j in range(n):
                x0, y0 = fx.low + j * dx, fy.low + i * dy
                p.add(f'<rect x="{p.px(x0):.1f}" y="{p.py(y0 + dy):.1f}" width="{p.px(x0 + dx) - p.px(x0) + 0.5:.1f}" '
                      f'height="{p.py(y0) - p.py(y0 + dy) + 0.5:.1f}" fill="{_colour(Z[i, j], zlo, zhi)}"/>')
        cross = np.sign(Z - target)
        xs, ys_ = [], []
        for i in range(n - 1):
            for j in range(n - 1):
                if len({cross[i, j], cross[i + 1, j], cross[i, j + 1], cross[i + 1, j + 1]}) > 1:
                    xs.append(fx.low + (j + 1) * dx)
                    ys_.append(fy.low + (i + 1) * dy)
        p.dots(xs, ys_, color="white", r=1.6)
        runs = outcome.surface.runs
        p.dots(runs[fx.name], runs[fy.name], color="black", r=2.5,
               title=[f"{v:.2f} deg" for v in runs[y]])
        for r in outcome.refinement.table.itertuples(index=False):
            p.dots([getattr(r, fx.name)], [getattr(r, fy.name)], color="#ff0", r=5,
                   title=[f"verified in round {r.round}: predicted {r.predicted:.2f}, piles {r.mean:.2f} deg"])
        p.text(fx.low, fy.high, f" {zlo:.1f} (blue) .. {zhi:.1f} (red) deg; white: predicted = {target:g}", size=9,
               color="#fff")
        plots["surface"] = p.svg()
    # verification
    vr = outcome.verification.runs[y].to_numpy(float)
    vs = outcome.verification.summary.iloc[0]
    lo_y, hi_y = min(vr.min(), target) - 2, max(vr.max(), target) + 2
    p = _Plot((0.5, len(vr) + 0.5), (lo_y, hi_y), width=420, title="Verification piles", x_label="replicate",
              y_label=y)
    p.hband(target - 1, target + 1)
    p.line([0.5, len(vr) + 0.5], [target, target], color="#2ca02c", dash="5 3")
    p.line([0.5, len(vr) + 0.5], [vs["mean"], vs["mean"]], color="#1f77b4", dash="2 2")
    p.dots(np.arange(1, len(vr) + 1), vr, r=4, title=[f"{v:.2f} deg" for v in vr])
    p.text(0.6, hi_y - 1, f"mean {vs['mean']:.2f} +- {vs['sd']:.2f} deg, target {target:g}", size=10)
    plots["verification"] = p.svg()
    # verification pile profiles from the snapshots, if this run saved them
    profiles = []
    for seed in outcome.verification.runs["seed"]:
        f = pile_dir / f"pile_{int(seed)}.npz"
        if f.is_file():
            profiles.append(np.load(f))
    if profiles:
        rmax = max(float(np.hypot(d["positions_m"][:, 0], d["positions_m"][:, 1]).max()) for d in profiles) * 1e3
        zmax = max(float((d["positions_m"][:, 2] + d["radii_m"]).max()) for d in profiles) * 1e3
        p = _Plot((0, rmax), (0, zmax * 1.1), width=560, height=300, title="Verification piles: side view (all azimuths)",
                  x_label="radius (mm)", y_label="height (mm)")
        colours = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b"]
        for k, d in enumerate(profiles):
            x = d["positions_m"]
            r = np.hypot(x[:, 0], x[:, 1]) * 1e3
            z = (x[:, 2] + d["radii_m"]) * 1e3
            pick = np.random.default_rng(k).permutation(len(r))[:1200]
            p.dots(r[pick], z[pick], color=colours[k % len(colours)], r=1.2)
        plots["piles"] = p.svg()
    return plots


def _table_html(df: pd.DataFrame, digits: int = 4) -> str:
    def cell(v):
        if isinstance(v, (float, np.floating)):
            return "" if not np.isfinite(v) else f"{v:.{digits}g}"
        return html.escape(str(v))
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in row) + "</tr>" for row in df.itertuples(index=False))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _html(outcome: CalibrationOutcome, s: dict, plots: dict[str, str]) -> str:
    c = outcome.config
    v = s["verification"]
    flagged = outcome.flags[outcome.flags["flag"]]
    sections = [
        f"<h1>Calibration {html.escape(outcome.name)}: {html.escape(c.component)}</h1>",
        f"<p>Target {c.target_deg:g} deg ({html.escape(c.target_source)}); {c.simulator.n_particles} particles per "
        f"pile, rolling model {html.escape(c.simulator.rolling)}, {s['piles']} piles "
        f"({s['new_piles_this_run']} computed in this run, {outcome.wall_time_s:.0f} s; piles' own wall time "
        f"{'n/a' if not np.isfinite(outcome.run_wall_time_s) else f'{outcome.run_wall_time_s:.0f} s'} in all).</p>",
        f"<p><b>Verification:</b> {v['mean']:.2f} &plusmn; {v['sd']:.2f} deg over {int(v['n'])} piles vs "
        f"{c.target_deg:g} deg (error {v['error']:+.2f} deg, {v['relative_error_percent']:.1f}%); surface predicted "
        f"{s['predicted_deg']:.2f} deg.</p>",
        "<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in outcome.notes) + "</ul>",
        "<h2>Calibrated values and the measured ranges (Tables 2-5)</h2>",
        (f"<p style='color:#b00'><b>{len(flagged)} value(s) outside the measured ranges</b>: they compensate for "
         "something the model lacks.</p>" if len(flagged) else "<p>All values inside the measured ranges.</p>"),
        _table_html(outcome.comparison),
        "<h2>Screening</h2>", plots.get("pareto", ""), _table_html(outcome.significance),
        _table_html(outcome.screening.anova), _table_html(outcome.screening.runs),
        f"<h2>Steepest {outcome.direction}</h2>", plots.get("ascent", ""), _table_html(outcome.ascent.path),
        *([] if outcome.second_leg is None else [
            "<h3>Second leg (the held factors whose screening effects point toward the target)</h3>",
            plots.get("ascent2", ""), _table_html(outcome.second_leg.path)]),
        "<h2>Response surface</h2>", plots.get("surface", ""), "<h3>Reduced model (ANOVA, Type III)</h3>",
        _table_html(outcome.surface.reduced_anova), _table_html(outcome.surface.reduced_statistics),
        _table_html(outcome.surface.reduced_actual_coefficients), "<h3>Runs</h3>", _table_html(outcome.surface.runs),
        f"<h2>Optimum ({html.escape(outcome.optimum.rule)})</h2>",
        f"<p>Solved on {html.escape(_solution_source(outcome))}.</p>", _table_html(outcome.optimum.chosen),
        "<h3>Extent of the target's level set (non-uniqueness)</h3>", _table_html(outcome.optimum.extent),
        "<h2>Verification</h2>", plots.get("verification", ""), plots.get("piles", ""),
        _table_html(outcome.verification.runs),
        *([] if len(outcome.refinement.rounds) < 2 else [
            "<h3>Rounds (each missed round pooled into the surface, solved again, verified with new seeds)</h3>",
            _table_html(outcome.refinement.table)]),
        "<h2>Factors</h2>", _table_html(_stage_tables(outcome)["factors"]),
    ]
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:0.6em 0;font-size:12px}td,th{border:1px solid #ccc;"
             "padding:2px 6px;text-align:right}th{background:#f3f3f3}svg{display:block;margin:0.6em 0}")
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(outcome.name)}</title>"
            f"<style>{style}</style></head><body>" + "\n".join(sections) + "</body></html>\n")


# --------------------------------------------------------------------------------------------
# the command
# --------------------------------------------------------------------------------------------
def add_arguments(parser) -> None:
    parser.add_argument("--component", choices=COMPONENTS, required=True, help="what is calibrated")
    parser.add_argument("--config", help="TOML laid over assets/calibration/<component>.toml (same layout)")
    parser.add_argument("--n", type=int, help="particles per pile (seed default 3000)")
    parser.add_argument("--target", type=float, help="measured angle of repose, deg (default: the material card's)")
    parser.add_argument("--material", help="base material card (default: the config's, Longgu 31)")
    parser.add_argument("--base-card", action="append", default=[], metavar="CARD",
                        help="take the pairs another calibration calibrated from its card (repeatable; later "
                             "cards win), e.g. the seed, cluster and stalk cards before a mixture calibration")
    parser.add_argument("--store", default="runs/calib.sqlite", help="SQLite run store; rerunning resumes from it")
    parser.add_argument("--import-results", metavar="DIR",
                        help="first commit the piles of an earlier run's output folder (its tables/*_runs.csv) "
                             "to the store, so that run resumes without its store")
    parser.add_argument("--name", help="calibration name in the store (default: component + rig fingerprint)")
    parser.add_argument("--executor", choices=["local", "dask", "serial"], default="local",
                        help="local worker processes (default), a Dask cluster, or this process")
    parser.add_argument("--workers", type=int, help="piles run side by side (default: cores / threads)")
    parser.add_argument("--scheduler", help="Dask scheduler address (default: a LocalCluster)")
    parser.add_argument("--threads", type=int, default=1, help="numba threads per pile (default 1)")
    parser.add_argument("--replicates", type=int, help="replicates of every design run (different random seeds)")
    parser.add_argument("--verification-replicates", type=int,
                        help="piles at the chosen point, per round (default: the config's; seed 5, others 3)")
    parser.add_argument("--verification-tolerance", type=float,
                        help="degrees the verification mean may miss the target by before a refinement round (default 1)")
    parser.add_argument("--refine-rounds", type=int,
                        help="most refinement rounds after a missed verification: pool, refit, solve, verify with "
                             "new seeds (default 1; 0 turns it off)")
    parser.add_argument("--dt-fraction", type=float,
                        help="timestep as a fraction of the critical time (the Rayleigh time, shortened for clumps)")
    parser.add_argument("--n-steps", type=int, help="initial steps of the ascent (paper: 5)")
    parser.add_argument("--max-steps", type=int, help="longest ascent path")
    parser.add_argument("--extend-by", type=int, help="steps added per extension of the path")
    parser.add_argument("--max-moving", type=int, help="most factors carried into the ascent (paper: 3)")
    parser.add_argument("--moving", help="comma-separated factors to move (default: the significant ones)")
    parser.add_argument("--no-second-leg", dest="second_leg", action="store_false", default=None,
                        help="where the path cannot reach the target, stop there instead of moving the held "
                             "factors whose effects point toward it from its closest step")
    parser.add_argument("--factors", help="comma-separated subset of the config's factors to screen, e.g. B,E")
    parser.add_argument("--factor", action="append", default=[], metavar="NAME=PAIR.PARAM:LOW:HIGH",
                        help="add or replace a factor, e.g. B=seed-seed.rolling_friction:0.05:0.3 (repeatable)")
    parser.add_argument("--step", action="append", default=[], metavar="NAME=VALUE", help="ascent step of a factor")
    parser.add_argument("--set", dest="assignments", action="append", default=[], metavar="PAIR.PARAM=VALUE",
                        help="fix a pair parameter that is not a factor (repeatable)")
    parser.add_argument("--geometry", action="append", default=[], metavar="FIELD=VALUE",
                        help="rig geometry in SI, e.g. cylinder_inner_diameter_m=0.02 (LiftingCylinderGeometry fields)")
    parser.add_argument("--rolling", help="rolling-resistance model (edem, edem-hold, relative, epsd, off)")
    parser.add_argument("--force-velocity", help="the velocity the damping and rolling terms see: predicted "
                                                 "(default) or half-step (dem/contact.py)")
    parser.add_argument("--alpha", type=float, help="significance level (default 0.05)")
    parser.add_argument("--pb-runs", type=int, help="Plackett–Burman runs (default: smallest leaving 4 error df)")
    parser.add_argument("--rule", choices=["nearest_centre", "desirability"], help="how the optimum is picked")
    parser.add_argument("--seed", type=int, help="base random seed of the whole calibration")
    parser.add_argument("--out", help="run folder (default: runs/<name>)")
    parser.add_argument("--reread", action="store_true",
                        help="first re-read the stored piles from the run folder's snapshots with the current reader")
    parser.add_argument("--dry-run", action="store_true", help="print the set-up and exit without simulating")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def _pairs(items: list[str], what: str) -> list[tuple[str, str]]:
    out = []
    for item in items:
        if "=" not in item:
            raise ValueError(f"cannot read {what} {item!r}: write NAME=VALUE")
        k, v = item.split("=", 1)
        out.append((k.strip(), v.strip()))
    return out


def geometry_value(field: str, text: str):
    """A `--geometry FIELD=VALUE` value as the field's type: a switch (lay_flat) from true/false,
    a choice (fill_packing) as written, every other field a number in SI units."""
    if field not in LiftingCylinderGeometry.__dataclass_fields__:
        known = ", ".join(sorted(LiftingCylinderGeometry.__dataclass_fields__))
        raise ValueError(f"--geometry {field}: unknown field; known: {known}")
    default = getattr(LiftingCylinderGeometry(), field)
    if isinstance(default, bool):
        if text.lower() not in ("true", "false"):
            raise ValueError(f"--geometry {field}={text}: write true or false")
        return text.lower() == "true"
    if isinstance(default, str):
        return text
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--geometry {field}={text}: not a number (SI units, e.g. {field}={default})") from None


def overrides_from_args(args) -> dict:
    cal: dict = {}
    for key in ("replicates", "verification_replicates", "n_steps", "max_steps", "extend_by", "max_moving", "alpha",
                "pb_runs", "rule", "seed", "rolling", "second_leg", "verification_tolerance", "refine_rounds",
                "dt_fraction", "force_velocity"):
        value = getattr(args, key, None)
        if value is not None:
            cal[key] = value
    if args.n is not None:
        cal["n_particles"] = args.n
    if args.target is not None:
        cal["target"] = {"value": float(args.target), "source": "--target"}
    if args.material:
        cal["material_card"] = str(Path(args.material).resolve())
    if args.base_card:
        cal["base_cards"] = [str(Path(c).resolve()) for c in args.base_card]
    if args.moving:
        cal["moving"] = [m.strip() for m in args.moving.split(",") if m.strip()]
    cal["threads"] = int(args.threads)
    out: dict = {"calibration": cal}
    factors: dict = {}
    for name, spec in _pairs(args.factor, "--factor"):
        try:
            target, low, high = spec.split(":")
            a, b, parameter = parse_pair_parameter(target)
            factors[name] = {"pair": f"{a}-{b}", "parameter": parameter, "low": float(low), "high": float(high),
                             "source": "--factor"}
        except ValueError:
            raise ValueError(f"cannot read --factor {name}={spec}: write NAME=PAIR.PARAM:LOW:HIGH, "
                             "e.g. B=seed-seed.rolling_friction:0.05:0.3") from None
    if args.factors:
        factors["only"] = [f.strip() for f in args.factors.split(",") if f.strip()]
    if factors:
        out["factors"] = factors
    if args.step:
        out["steps"] = {"values": {k: float(v) for k, v in _pairs(args.step, "--step")}}
    if args.assignments:
        out["fixed"] = {k: float(v) for k, v in _pairs(args.assignments, "--set")}
    if args.geometry:
        out["geometry"] = {k: geometry_value(k, v) for k, v in _pairs(args.geometry, "--geometry")}
    return out


def make_executor(kind: str, workers: int | None, threads: int, scheduler: str | None, log: Log):
    progress = lambda done, total: log(f"  pile {done}/{total} done")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")
    if kind == "serial":
        return SerialExecutor(progress=progress), None
    n = workers or max(1, (os.cpu_count() or 1) // max(1, threads))
    if kind == "local":
        return ProcessExecutor(max_workers=n, progress=progress), None
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError("--executor dask needs the dask extra: pip install -e '.[dask]'") from None
    if scheduler:
        client = Client(scheduler)
    else:
        client = Client(LocalCluster(n_workers=n, threads_per_worker=1, processes=True))
    return DaskExecutor(client, progress=progress), client


def describe_setup(config: CalibrationConfig, name: str) -> dict:
    f = config.factors.copy()
    f["step"] = [config.steps[n] for n in f["name"]]
    f["step_source"] = [config.step_sources[n] for n in f["name"]]
    return json_safe({"calibration": name, "component": config.component, "target_deg": config.target_deg,
                      "target_source": config.target_source, "simulator": config.simulator.settings(),
                      "options": config.options, "factors": records(f), "notes": config.notes,
                      "config_sources": config.sources})


def run(args) -> int:
    config = load_calibration_config(args.component, args.config, overrides_from_args(args))
    name = args.name or f"{config.component}-{config.simulator.fingerprint()}"
    if args.dry_run:
        d = describe_setup(config, name)
        if args.json:
            print(json.dumps(d, indent=2, ensure_ascii=False))
        else:
            f = config.factors.copy()
            f["step"] = [config.steps[n] for n in f["name"]]
            print(f"{name}: target {config.target_deg} deg ({config.target_source})")
            print(text_table(f[["name", "pair", "parameter", "low", "high", "step", "level_source"]]))
            for n in config.notes:
                print(f"- {n}")
        return 0
    store_path = Path(args.store)
    store_path.parent.mkdir(parents=True, exist_ok=True)
    out_dir = Path(args.out) if args.out else store_path.parent / name
    (out_dir / "piles").mkdir(parents=True, exist_ok=True)  # fails now, not after a pile has run
    config.simulator = replace(config.simulator, snapshot_dir=str(out_dir / "piles"))
    executor, client = make_executor(args.executor, args.workers, args.threads, args.scheduler, _stderr)
    try:
        with RunStore(store_path) as store:
            if args.import_results:
                n = import_results(store, args.import_results, name)
                _stderr(f"imported {n} piles from {args.import_results} into {store_path}")
            if args.reread:
                changed = reread_piles(store, name, out_dir / "piles")
                _stderr(f"re-read the stored piles: {len(changed)} readings changed")
                for r in changed.itertuples():
                    _stderr(f"  {r.stage} seed {r.seed}: {r.angle_before_deg:.2f} -> {r.angle_after_deg:.2f} deg "
                            f"({int(r.sides_read_after)} sides read)")
            outcome = run_calibration(config, store, executor, calibration=name)
    finally:
        if client is not None:
            client.close()
    files = write_outputs(outcome, out_dir)
    s = summary(outcome) | {"files": files}
    if args.json:
        print(json.dumps(s, indent=2, ensure_ascii=False))
    else:
        v = s["verification"]
        print(f"{name}: {config.component} calibrated in {outcome.wall_time_s:.0f} s ({outcome.new_runs} new piles)")
        for n, x in outcome.values.items():
            r = outcome.flags.set_index("name").loc[n]
            mark = f"  <- {r['status']} measured {r['measured_low']:g}-{r['measured_high']:g}" if r["flag"] else ""
            print(f"  {n} {r['pair']}.{r['parameter']} = {x:.4g} ({outcome.roles[n]}){mark}")
        print(f"verification {v['mean']:.2f} +- {v['sd']:.2f} deg over {int(v['n'])} piles vs target {config.target_deg:g} "
              f"(error {v['error']:+.2f} deg)")
        for n in outcome.notes:
            print(f"- {n}")
        print(f"card {files['card']}; report {files['report']}")
    return 0
