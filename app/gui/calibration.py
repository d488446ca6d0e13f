"""Calibration and Teaching state: the staged calibration as views of doe's tables.

Two sources fill the same five stages (screening, steepest ascent, response surface, optimum,
verification):

  PaperStages        the paper's own tables and their reproduction (doe.reproduce): nothing is
                     simulated; the Teaching tab and the Calibration tab's default.
  PipelineSession    doe.pipeline's stages run one at a time with an injected
                     `simulate(runs) -> responses`, each run's row appearing as it finishes, every
                     table written to an optional run store (so a stage can be resumed, re-run with
                     other settings, or loaded back). The GUI's default simulate is
                     `paper_surrogate()`: the paper's screening fit (Table 8, corrected) with its
                     residual noise, instant. `dem_piles()` is the other: real lifting-cylinder
                     piles (dem.rigs.calibration.PileSimulator over Table 7's six factors) at
                     classroom size, on the Contacts tab's card and rolling model.

The GUI shows these tables; it computes none of them. Nothing here imports viser.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from doe import pipeline
from doe.anova import predict
from doe.executors import SerialExecutor
from doe.factors import Factor, as_factors, factors_table
from doe.paper import RESPONSE, ascent_runs, bbd_factors, bbd_runs, pb_factors, pb_runs
from doe.runstore import RunStore
from doe.synthetic import PolynomialLaw

STAGE_KEYS = ("screening", "ascent", "surface", "optimum", "verification")
STAGE_TITLES = {"screening": "1 · Screening (Plackett–Burman)", "ascent": "2 · Steepest ascent",
                "surface": "3 · Response surface (Box–Behnken)", "optimum": "4 · Optimum (inverse solution)",
                "verification": "5 · Verification"}
ANGLE = "angle_deg"


@dataclass
class SurfaceSpec:
    """A fitted quadratic in coded units over `factors`, for the contour and 3D surface."""

    coefficients: pd.DataFrame   # term, coefficient (coded)
    factors: tuple[Factor, ...]
    target: float
    points: pd.DataFrame | None = None   # design points (coded) with their responses

    def grid(self, x: str, y: str, fixed_coded: dict[str, float] | None = None, n: int = 61):
        """(xs_coded, ys_coded, Z) with Z[i, j] the prediction at (xs[j], ys[i])."""
        names = [f.name for f in self.factors]
        if x not in names or y not in names or x == y:
            raise ValueError(f"choose two different surface factors among {names}")
        xs = np.linspace(-1, 1, n)
        ys = np.linspace(-1, 1, n)
        gx, gy = np.meshgrid(xs, ys)
        pts = pd.DataFrame({x: gx.ravel(), y: gy.ravel()})
        for name in names:
            if name not in (x, y):
                pts[name] = float((fixed_coded or {}).get(name, 0.0))
        z = np.asarray(predict(self.coefficients, pts[names]), dtype=float).reshape(gx.shape)
        return xs, ys, z


@dataclass
class StageView:
    key: str
    title: str
    status: str = "pending"            # pending | running | done | error
    tables: list = field(default_factory=list)   # [(caption, DataFrame)]
    effects: pd.DataFrame | None = None          # for the Pareto chart
    surface: SurfaceSpec | None = None
    notes: list = field(default_factory=list)
    progress: tuple[int, int] = (0, 0)

    def table(self, caption_start: str) -> pd.DataFrame | None:
        for caption, t in self.tables:
            if caption.startswith(caption_start):
                return t
        return None


def _records(rows) -> pd.DataFrame:
    return pd.DataFrame(rows) if rows is not None else pd.DataFrame()


# --------------------------------------------------------------------------------------------
# The paper's own stages
# --------------------------------------------------------------------------------------------
class PaperStages:
    """The five stages from the paper's tables and their reproduction (computed once, lazily)."""

    def __init__(self, report: dict | None = None, measured_deg: float | None = None,
                 simulated_by_paper_deg: float | None = None):
        self._report = report
        self._lock = threading.Lock()
        self.measured_deg = measured_deg
        self.simulated_by_paper_deg = simulated_by_paper_deg

    @property
    def report(self) -> dict:
        with self._lock:
            if self._report is None:
                from doe.reproduce import reproduce_paper
                self._report = reproduce_paper()
            return self._report

    def target(self) -> float:
        return float(self.report["optimum"]["target_deg"])

    def views(self) -> dict[str, StageView]:
        r = self.report
        _, names = pb_factors()
        out = {}
        # 1 screening
        pb = r["table8_vs_table9"]
        c = pb.get("corrected", {})
        design = pb_runs().reset_index()
        edit = pb["consistent_edits"][0]["description"] if pb["consistent_edits"] else ""
        factors = pd.DataFrame([{"factor": k, "meaning": v, "low (−1)": f.low, "high (+1)": f.high}
                                for (k, v), f in zip(names.items(), pb_factors()[0])])
        v = StageView("screening", STAGE_TITLES["screening"], "done")
        v.tables = [("Factors and levels (Table 7)", factors),
                    ("Design and runs (Table 8, coded levels, as printed)", design),
                    ("ANOVA (Table 9 recomputed from the corrected Table 8)", _records(c.get("anova"))),
                    ("Standardized effects", _records(c.get("effects")))]
        v.effects = _records(c.get("effects"))
        v.notes = [f"Table 8 as printed reproduces {pb['as_printed']['printed_cells_reproduced']} of "
                   f"{pb['as_printed']['printed_cells']} numbers of Table 9; with the edit '{edit}' it reproduces "
                   f"{c.get('printed_cells_reproduced')} of {c.get('printed_cells')}."]
        out["screening"] = v
        # 2 ascent
        a = r["steepest_ascent"]
        v = StageView("ascent", STAGE_TITLES["ascent"], "done")
        v.tables = [("Steepest-ascent path (Table 10)", ascent_runs().reset_index()),
                    ("Factor labels of Tables 10–13 against Table 7", _records(r["factor_labels"]["labels"])[
                        ["label", "table7_meaning", "table10_range", "text_name", "table7_factor_by_text_name"]])]
        ref = a["implied_reference"]
        v.notes = [f"Best step: row {a['best_row']} (closest to the target); the surface region is that row ± one step.",
                   f"The printed relative errors imply a reference angle of {ref['reference_low_deg']:.2f}–"
                   f"{ref['reference_high_deg']:.2f}°, not the measured {a['target_deg']:g}°."] + a["held_value_findings"]
        out["ascent"] = v
        # 3 surface
        b = r["table12_vs_table13"]
        cb = b.get("corrected", {})
        v = StageView("surface", STAGE_TITLES["surface"], "done")
        bf = bbd_factors()
        v.tables = [("Region (Table 11)", factors_table(bf)),
                    ("Design and runs (Table 12, coded levels, as printed)", bbd_runs().reset_index()),
                    ("ANOVA (Table 13 recomputed from the corrected Table 12)", _records(cb.get("anova"))),
                    ("Coefficients (coded)", _records(cb.get("coefficients"))),
                    ("Eq. (8) against the full fit (actual units)", _records(r["equation_8"]["coefficients"]))]
        coefs = _records(cb.get("coefficients"))[["term", "coefficient"]]
        pts = bbd_runs().rename(columns={RESPONSE: ANGLE})
        v.surface = SurfaceSpec(coefs, bf, self.target(), pts)
        v.notes = [r["equation_8"]["interaction_naming"]]
        out["surface"] = v
        # 4 optimum
        o = r["optimum"]
        v = StageView("optimum", STAGE_TITLES["optimum"], "done")
        nc = o["nearest_centre"]
        v.tables = [("Extent of the target's level set (the calibration's non-uniqueness)", _records(o["extent"])),
                    ("Chosen points", pd.DataFrame([
                        {"point": "level-set point nearest the centre", **{k: nc[k] for k in ("C", "D", "E")},
                         "predicted": nc["predicted"]},
                        {"point": "the paper's optimum", **o["paper_point"], "predicted": o["paper_point_predicted_deg"]}]))]
        v.surface = out["surface"].surface
        v.notes = [f"{o['level_set_points']} level-set points of {o['target_deg']:g}° inside the region."]
        out["optimum"] = v
        # 5 verification
        v = StageView("verification", STAGE_TITLES["verification"], "done")
        rows = [{"quantity": "measured angle of repose (10 tests)", "deg": self.measured_deg},
                {"quantity": "paper's EDEM run at its calibrated parameters", "deg": self.simulated_by_paper_deg},
                {"quantity": "surface prediction at the paper's optimum", "deg": o["paper_point_predicted_deg"]}]
        v.tables = [("Verification", pd.DataFrame([x for x in rows if x["deg"] is not None]))]
        if self.measured_deg and self.simulated_by_paper_deg:
            v.notes = [f"Relative error of the paper's run: "
                       f"{100 * abs(self.simulated_by_paper_deg - self.measured_deg) / self.measured_deg:.2f} %."]
        out["verification"] = v
        return out


# --------------------------------------------------------------------------------------------
# Running the pipeline with an injected simulate
# --------------------------------------------------------------------------------------------
def paper_factors() -> tuple[Factor, ...]:
    """Table 7's six factors A–F (actual levels)."""
    return pb_factors()[0]


def physical_limits(factors) -> dict[str, tuple[float, float]]:
    """Friction >= 0, restitution in (0, 1]: from Table 7's names."""
    _, names = pb_factors()
    out = {}
    for f in as_factors(factors):
        meaning = names.get(f.name, f.name).lower()
        if "restitution" in meaning or "recovery" in meaning:
            out[f.name] = (1e-3, 1.0)
        else:
            out[f.name] = (0.0, 10.0)
    return out


def paper_surrogate(report: dict | None = None) -> PolynomialLaw:
    """The paper's screening fit (Table 8 corrected, main effects, coded) with its residual sd as
    noise: a stand-in `simulate` over Table 7's factors until a DEM rig is injected."""
    if report is None:
        from doe.reproduce import reproduce_paper
        report = reproduce_paper()
    c = report["table8_vs_table9"]["corrected"]
    coefs = {row["term"]: float(row["coefficient"]) for row in c["coefficients"]}
    sd = next(float(s["value"]) for s in c["statistics"] if s["statistic"] == "std_dev")
    return PolynomialLaw.from_mapping(paper_factors(), coefs, noise_sd=sd, response=ANGLE)


# A lifting-cylinder rig small enough to watch a calibration fill in: 600 seeds in a 12 mm
# cylinder on a short schedule (the CI calibration's rig, tests/test_calibrate_dem.py), 2.5-4.7 s
# a pile on one core of this project's machines. Its angles are not the 3,000-seed rig's.
CLASSROOM_SEEDS = 600
CLASSROOM_GEOMETRY = {"cylinder_inner_diameter_m": 0.012, "cylinder_height_m": 0.046, "fill_top_m": 0.045,
                      "fill_time_s": 0.2, "lift_speed_m_s": 0.1, "lift_height_m": 0.005, "rest_max_s": 0.2}
# 0.2 T_R, not the seed default 0.1: with less rolling creep at 0.1 and a lift of only 5 mm, a
# 600-seed column at high rolling friction stays standing (25 mm high, 5 mm toe), which no side
# reads as a heap (measured 2026-12-18: B 0.25, E 0.18, seed 1 reads 39.0 deg at 0.2, no side at 0.1).
CLASSROOM_DT_FRACTION = 0.2


@dataclass
class DemPiles:
    """A PileSimulator whose flank reading is also given as the stages' response column."""
    simulator: object  # dem.rigs.calibration.PileSimulator

    def __call__(self, runs: pd.DataFrame) -> pd.DataFrame:
        out = self.simulator(runs)
        out.insert(0, ANGLE, out["angle_of_repose_deg"])
        return out


def dem_piles(contacts, n_particles: int = CLASSROOM_SEEDS, snapshot_dir: str | Path | None = None) -> DemPiles:
    """simulate(runs) on real DEM piles: the seed calibration's simulator (Table 7's factors A-F,
    which are every seed-seed and seed-steel pair parameter) at classroom size, on the material
    card and with the rolling model of `contacts` (an app.gui.contacts.ContactsModel) as they
    are now."""
    from dataclasses import replace

    from dem.rigs.calibration import load_calibration_config
    if not Path(contacts.card_path).is_file():
        raise ValueError(f"the material card {contacts.card_path} was uploaded, not read from a file: DEM piles "
                         "read the card's material properties from disk; save it and load it by path")
    cfg = load_calibration_config("seed", overrides={
        "calibration": {"n_particles": int(n_particles), "material_card": str(Path(contacts.card_path).resolve()),
                        "contact_set": contacts.contact_set, "dt_fraction": CLASSROOM_DT_FRACTION},
        "geometry": CLASSROOM_GEOMETRY})
    return DemPiles(replace(cfg.simulator, rolling=contacts.rolling, force_velocity=contacts.force_velocity, threads=1,
                            snapshot_dir=None if snapshot_dir is None else str(snapshot_dir)))


def stage_pile_seeds(view: StageView | None, folder: str | Path | None) -> list[int]:
    """Random seeds of the piles of a stage's tables (their `seed` column) that have a snapshot
    (`pile_<seed>.npz`) in `folder`, in the tables' order."""
    if view is None or not folder or not Path(folder).is_dir():
        return []
    seen: list[int] = []
    for _, table in view.tables:
        if isinstance(table, pd.DataFrame) and "seed" in table.columns:
            for seed in table["seed"].dropna():
                seed = int(seed)
                if seed not in seen and (Path(folder) / f"pile_{seed}.npz").is_file():
                    seen.append(seed)
    return seen


def pile_summary(snapshot) -> str:
    """One line on a calibration pile (a dem.rigs.calibration.PileSnapshot) as read now."""
    p = snapshot.pile
    sides = ", ".join("–" if not np.isfinite(a) else f"{a:.1f}" for a in p.angles_by_side_deg)
    values = ", ".join(f"{k} {v:.4g}" for k, v in snapshot.values.items())
    chord = "not read (pile too low)" if not np.isfinite(p.chord_angle_deg) else f"{p.chord_angle_deg:.2f}°"
    flank = "not read" if not np.isfinite(p.angle_deg) else f"{p.angle_deg:.2f}°"
    return (f"**pile seed {snapshot.seed}** ({values}): flank {flank} (sides {sides}) · chord {chord} · "
            f"{p.height_m * 1e3:.1f} mm high ({p.height_m / p.bin_m:.1f} particle sizes), toe radius "
            f"{p.toe_radius_m * 1e3:.1f} mm · {len(snapshot.radii_m)} spheres")


@dataclass
class PipelineSettings:
    target_deg: float = 27.34
    alpha: float = 0.05
    n_steps: int = 5
    replicates: int = 1
    verification_replicates: int = 3
    verification_tolerance: float = 1.0  # degrees; a verification that misses by more is refined
    refine_rounds: int = 1               # rounds after the first (doe.pipeline.refine_verification)
    seed: int = 0
    calibration: str = "gui-calibration"


class PipelineSession:
    """doe.pipeline stage by stage; `run_next()` runs the next pending stage (call it from a worker
    thread: it blocks while `simulate` runs). `on_change` is called after every finished run."""

    def __init__(self, simulate: Callable[[pd.DataFrame], object], factors=None,
                 settings: PipelineSettings | None = None, store_path: str | Path | None = None,
                 on_change: Callable[[], None] | None = None):
        self.simulate = simulate
        self.factors = as_factors(factors if factors is not None else paper_factors())
        self.settings = settings or PipelineSettings()
        self.store_path = Path(store_path) if store_path else None
        self.on_change = on_change or (lambda: None)
        self.results: dict[str, object] = {}
        self.views: dict[str, StageView] = {k: StageView(k, STAGE_TITLES[k]) for k in STAGE_KEYS}
        self._live: list[dict] = []
        self._lock = threading.Lock()
        self.running: str | None = None

    # ---- what runs next ------------------------------------------------------------------
    def next_stage(self) -> str | None:
        for k in STAGE_KEYS:
            if k not in self.results:
                return k
        return None

    def reset_from(self, stage: str) -> None:
        """Forget `stage` and every later one (to re-run with changed settings)."""
        if stage not in STAGE_KEYS:
            raise ValueError(f"unknown stage {stage!r}; the stages are {list(STAGE_KEYS)}")
        if self.running:
            raise ValueError(f"stage {self.running!r} is running; wait for it to finish")
        for k in STAGE_KEYS[STAGE_KEYS.index(stage):]:
            self.results.pop(k, None)
            self.views[k] = StageView(k, STAGE_TITLES[k])
        self.on_change()

    def _store(self) -> RunStore | None:
        return RunStore(self.store_path) if self.store_path else None

    def _wrapped_simulate(self, stage: str):
        def simulate(row: pd.DataFrame):
            out = self.simulate(row)
            values = out.iloc[0].to_dict() if isinstance(out, pd.DataFrame) else (
                {out.name or "response": float(out.iloc[0])} if isinstance(out, pd.Series) else {"response": out})
            with self._lock:
                self._live.append({**row.iloc[0].to_dict(), **values})
                self.views[stage].tables = [("Runs so far", pd.DataFrame(self._live))]
            return out
        return simulate

    def _progress(self, stage: str):
        def progress(done: int, total: int) -> None:
            self.views[stage].progress = (done, total)
            self.on_change()
        return progress

    def run_next(self) -> StageView:
        stage = self.next_stage()
        if stage is None:
            raise ValueError("every stage has run; re-run one with changed settings (it resets the later ones)")
        return self.run_stage(stage)

    def run_stage(self, stage: str) -> StageView:
        if self.running:
            raise ValueError(f"stage {self.running!r} is running; wait for it to finish")
        missing = [k for k in STAGE_KEYS[:STAGE_KEYS.index(stage)] if k not in self.results]
        if missing:
            raise ValueError(f"run {missing[0]!r} first: {stage!r} needs its tables")
        self.reset_from(stage)
        s = self.settings
        view = self.views[stage]
        view.status = "running"
        self.running = stage
        self._live = []
        self.on_change()
        store = self._store()
        ex = SerialExecutor(progress=self._progress(stage))
        sim = self._wrapped_simulate(stage)
        common = dict(seed=s.seed, calibration=s.calibration, store=store)
        try:
            if stage == "screening":
                res = pipeline.screening(self.factors, sim, alpha=s.alpha, replicates=s.replicates, executor=ex,
                                         response=ANGLE, **common)
            elif stage == "ascent":
                scr = self.results["screening"]
                direction = "ascent" if float(scr.runs[ANGLE].mean()) < s.target_deg else "descent"
                res = pipeline.ascent(self.factors, scr.effects, sim, s.target_deg, n_steps=s.n_steps,
                                      direction=direction, limits=physical_limits(self.factors),
                                      replicates=s.replicates, executor=ex, response=ANGLE, **common)
            elif stage == "surface":
                a = self.results["ascent"]
                res = pipeline.response_surface(a.region, sim, held=a.held, replicates=s.replicates, alpha=s.alpha,
                                                executor=ex, response=ANGLE, **common)
            elif stage == "optimum":
                res = pipeline.optimum(self.results["surface"].reduced_coefficients, self.results["ascent"].region,
                                       s.target_deg, calibration=s.calibration, store=store, unreachable="closest")
            else:
                a = self.results["ascent"]
                res = pipeline.refine_verification(
                    self.results["surface"], a.region, self.results["optimum"].chosen, sim, s.target_deg,
                    pipeline.surface_solver(a.region, s.target_deg, unreachable="closest"),
                    held=a.held, replicates=s.verification_replicates, tolerance=s.verification_tolerance,
                    max_rounds=s.refine_rounds, alpha=s.alpha, executor=ex, response=ANGLE, **common)
        except Exception as err:
            view.status = "error"
            view.notes = [str(err)]
            self.running = None
            self.on_change()
            raise
        finally:
            if store is not None:
                store.close()
        self.results[stage] = res
        done = self._view(stage, res)
        done.progress = view.progress
        self.views[stage] = done
        self.running = None
        self.on_change()
        return self.views[stage]

    def _view(self, stage: str, res) -> StageView:
        v = StageView(stage, STAGE_TITLES[stage], "done")
        if stage == "screening":
            v.tables = [("Design and runs", res.runs), ("ANOVA", res.anova), ("Fit statistics", res.statistics),
                        ("Standardized effects", res.effects)]
            v.effects = res.effects
            sig = res.effects.loc[res.effects["significant"], "term"].tolist()
            v.notes = [f"Significant at alpha {self.settings.alpha}: {', '.join(sig) or 'none'}."]
        elif stage == "ascent":
            v.tables = [("Steepest-ascent path", res.path), ("Best step", res.best),
                        ("Region for the response surface", res.region), ("Held factors", res.held)]
        elif stage == "surface":
            v.tables = [("Design and runs", res.runs), ("ANOVA (full quadratic)", res.anova),
                        ("Coefficients (coded)", res.coefficients), ("Backward elimination", res.elimination),
                        ("Reduced model coefficients (coded)", res.reduced_coefficients)]
            region = as_factors(self.results["ascent"].region)
            v.surface = SurfaceSpec(res.reduced_coefficients[["term", "coefficient"]], region, self.settings.target_deg)
        elif stage == "optimum":
            v.tables = [("Extent of the level set", res.extent), ("Chosen point", res.chosen)]
            v.surface = self.views["surface"].surface
            v.notes = ([f"{len(res.level_set)} level-set points; rule {res.rule!r}."] if res.reached
                       else [res.rule + "; the verification tests it."])
        else:  # a RefinedVerification: the last round is the verdict
            last = res.rounds[-1]
            v.tables = [("Verification summary", last.summary), ("Verification runs", last.runs)]
            if len(res.rounds) > 1:
                v.tables.append(("Verification rounds", res.table))
            if res.solutions:  # the refit chose the verified values, so their non-uniqueness is its level set's
                v.tables.append(("Extent of the refitted surface's level set", res.solutions[-1].extent))
            v.notes = list(res.notes)
        return v

    # ---- run store -----------------------------------------------------------------------
    def load_from_store(self, path: str | Path, calibration: str | None = None) -> list[str]:
        """Show the stage tables a run store holds for `calibration` (read only; nothing re-runs)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"run store {path} does not exist")
        name = calibration or self.settings.calibration
        with RunStore(path) as store:
            names = store.table_names(name)
            if not names:
                known = store.calibrations()
                raise ValueError(f"run store {path} has no calibration {name!r}; it holds "
                                 f"{', '.join(map(str, known['calibration'])) if len(known) else 'none'}")
            tables = {n: store.table(name, n) for n in names}
        for stage in STAGE_KEYS:
            mine = [(n, t) for n, t in tables.items() if n.startswith(stage if stage != "optimum" else "optimum")]
            if stage == "ascent":
                mine += [(n, t) for n, t in tables.items() if n in ("surface_region", "held")]
            if mine:
                v = StageView(stage, STAGE_TITLES[stage], "done", tables=[(f"{n} (from the run store)", t) for n, t in mine])
                if stage == "screening" and "screening_effects" in tables:
                    v.effects = tables["screening_effects"]
                self.views[stage] = v
        self.store_path = path
        self.on_change()
        return names


def stage_text(view: StageView) -> str:
    """One stage as markdown (tables in order, then notes)."""
    from app.gui.tables import markdown_table

    parts = [f"### {view.title}"]
    if view.status == "running":
        done, total = view.progress
        parts.append(f"_running: {done} of {total or '?'} runs finished_")
    elif view.status == "pending":
        parts.append("_not run yet_")
    for caption, table in view.tables:
        parts.append(f"**{caption}**\n\n" + markdown_table(table))
    parts += [f"> {n}" for n in view.notes]
    return "\n\n".join(parts)


def paper_stages_for(card: dict) -> PaperStages:
    ar = card.get("angle_of_repose_deg", {})
    measured = ar.get("measured", {}).get("seed")
    simulated = ar.get("simulated_by_paper", {}).get("seed")
    return PaperStages(measured_deg=measured, simulated_by_paper_deg=simulated)
