"""The gap diagnosis end to end: the test battery (dem.rigs.twin / battery) joined to the
statistics (doe.diagnosis). Used by `reposelab twin`, `reposelab diagnose`,
`reposelab bench diagnose` and the GUI's Gap tab.

    lab = GapLab(component="seed", size="small", store="runs/diagnosis.sqlite")
    surrogate = lab.surrogate()                      # DEM runs, each stored and reused
    result = lab.diagnose(read_measured("measured.csv"))
    lab.confirm(result, measured)                    # real DEM battery at the refit point
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from dem.effects import EFFECTS
from dem.materials import DEFAULT_MATERIAL_CARD, load_card_table
from dem.rigs import battery
from dem.rigs.calibration import PHYSICAL_LIMITS
from dem.rigs.twin import (DEFAULT_STRENGTHS, TWIN_RANGES, BatterySimulator, candidate_effects,
                           component_parameters, twin_measurement)
from doe.diagnosis import (Candidate, Diagnosis, Parameter, Surrogate, build_surrogate, check_design, check_step_seeds,
                           diagnose, evaluate, key_test, point, range_rows, read_measured, surrogate_points)
from doe.power import GatePower, calibration_of_power, detectability
from doe.runstore import RunStore, run_key, utc_now


# the surrogate's sensitivities from a Plackett-Burman design over the measured ranges, where one
# battery run's DEM noise swamps a parameter step: the cluster pile scatters by 2.1 deg between
# seeds, and one-step sensitivities came out 5-18x the cluster calibration's screening; the
# 12-run design's agree with it within one standard error (README, "The paper's cluster data").
# Elsewhere 0: one step a parameter, which the seed battery's protocol-3 results were made with.
DEFAULT_DESIGN_RUNS = {"cluster": 12}


def default_design_runs(component: str) -> int:
    return DEFAULT_DESIGN_RUNS.get(component, 0)


def parameters(component: str, card=DEFAULT_MATERIAL_CARD) -> list[Parameter]:
    return [Parameter(p.name, p.nominal, p.step, p.measured_range) for p in component_parameters(component, card)]


def candidates(component: str, names: Sequence[str] | None = None,
               strengths: dict[str, tuple[float, ...]] | None = None) -> list[Candidate]:
    allowed = candidate_effects(component)
    names = list(allowed if names is None else names)
    bad = sorted(set(names) - set(EFFECTS))
    if bad:
        raise ValueError(f"unknown effects {bad}; the library has {', '.join(EFFECTS)}")
    unknown = sorted(set(strengths or {}) - set(names))
    if unknown:
        raise ValueError(f"strengths given for {unknown}, which are not among the candidates {names}")
    given = {n: tuple(EFFECTS[n].check(float(v)) for v in values) for n, values in (strengths or {}).items()}
    strengths = DEFAULT_STRENGTHS | given
    return [Candidate(n, EFFECTS[n].off, tuple(strengths[n]), discrete=(n == "rolling_type_c"), bounds=EFFECTS[n].bounds)
            for n in names]



def angle_of_repose_key(keys: Sequence[str]) -> str:
    """The battery response that is the pile's angle of repose (the paper's one measurement)."""
    for pattern in ("angle_of_repose", "repose", "pile.angle"):
        hits = [k for k in keys if pattern in k]
        if hits:
            return hits[0]
    raise ValueError(f"the battery has no angle-of-repose response (its responses: {', '.join(list(keys)[:8])}…)")


def paper_measured(component: str, parameters: Sequence[Parameter], keys: Sequence[str],
                   real_sd: dict[str, float], card_path: str | Path = DEFAULT_MATERIAL_CARD) -> pd.DataFrame:
    """The paper's data as a measured table: the measured angle of repose of `component` (the card's
    [angle_of_repose_deg], average of ten tests) with the battery's replicate sd of that response,
    plus the measured ranges of Tables 2-5 (as doe.diagnosis reads them: midpoint, half width / 2)."""
    card = load_card_table(card_path)
    angle = card.get("angle_of_repose_deg", {}).get("measured", {}).get(component)
    if angle is None:
        raise ValueError(f"the material card {Path(card_path).name} has no measured angle of repose of {component}")
    key = angle_of_repose_key(keys)
    sd = real_sd.get(key)
    if not sd or not sd > 0:
        raise ValueError(f"the battery gives no replicate sd for {key}; upload the paper's data as a CSV with its sd")
    test, response = key.split(".", 1)
    rows = pd.DataFrame([{"test": test, "component": component, "response": response, "value": float(angle),
                          "sd": float(sd)}])
    return pd.concat([rows, range_rows(parameters, component)], ignore_index=True)


@dataclass
class GapLab:
    component: str = "seed"
    size: str = "small"
    tests: tuple[str, ...] | None = None
    calibration_tests: tuple[str, ...] | None = None
    card: str = str(DEFAULT_MATERIAL_CARD)
    store: str | Path | None = None
    seeds: tuple[int, ...] = (0, 1, 2)
    # battery runs spread over the parameters' region that measure the linear part's discrepancy
    # (doe.diagnosis.validation_thetas). Off by default: under battery protocol 3, 12 of them made
    # the null gate far too conservative (median held-out p 0.93 over 84 nulls; README, "Null twins
    # under protocol 3"). Under protocol 2 one of six had packed to 694 kg/m3 (most likely the
    # lattice fill toppling) and widened every bulk response's variance until polydispersity and
    # type C went unseen.
    validation: int = 0
    # seeds each parameter step is run at (doe.diagnosis.surrogate_points): 1 for the seed battery,
    # whose runs move more with a step than between seeds; more for a cluster pile, which does not
    step_seeds: int = 1
    # a Plackett-Burman design over the measured ranges in place of the steps (0: the steps;
    # doe.diagnosis.design_thetas): every run then informs every sensitivity. None: the
    # component's default (DEFAULT_DESIGN_RUNS)
    design_runs: int | None = None
    effects: tuple[str, ...] | None = None      # the candidate library (default: all for the component)
    # strengths at which a candidate's signature is simulated, where not the library's
    # (dem.rigs.twin.DEFAULT_STRENGTHS): fewer for a battery whose runs are dear (a cluster pile)
    strengths: Mapping[str, tuple[float, ...]] | None = None
    executor: object = None
    progress: Callable[[str], None] | None = None
    alpha: float = 0.01
    force_velocity: str = BatterySimulator.force_velocity  # dem.contact.FORCE_VELOCITIES
    _surrogate: Surrogate | None = field(default=None, repr=False)

    def __post_init__(self):
        self.sim = BatterySimulator(self.component, self.tests, self.size, str(self.card),
                                    force_velocity=self.force_velocity)
        if self.calibration_tests is None:
            self.calibration_tests = tuple(t for t in battery.CALIBRATION_TESTS
                                           if self.tests is None or key_test(t) in self.tests)
        self.candidates()  # refuses an unknown effect or strength before any battery run
        check_step_seeds(self.seeds, self.step_seeds)
        if self.design_runs is None:
            self.design_runs = default_design_runs(self.component) if self.step_seeds == 1 else 0
        check_design(self.parameters(), self.design_runs, self.step_seeds)

    @property
    def stage(self) -> str:
        tests = ",".join(self.tests) if self.tests else "all"
        return f"diagnosis/{self.component}/{self.size}/{tests}/protocol{battery.PROTOCOL}/{self.force_velocity}"

    def _store(self):
        return RunStore(self.store) if self.store is not None else None

    def parameters(self) -> list[Parameter]:
        return parameters(self.component, self.card)

    def candidates(self) -> list[Candidate]:
        return candidates(self.component, self.effects, self.strengths)

    def surrogate(self) -> Surrogate:
        """Built once from DEM battery runs (centre replicates, one step per parameter, the
        effects' strengths at every centre seed, any validation runs), every run read from /
        committed to the run store."""
        if self._surrogate is None:
            params, cands = self.parameters(), self.candidates()
            pts = surrogate_points(params, cands, self.seeds, self.validation, self.step_seeds, self.design_runs)
            store = self._store()
            try:
                results = evaluate(pts, self.sim, store, self.stage, self.executor, self.progress)
            finally:
                if store is not None:
                    store.close()
            self._surrogate = build_surrogate(self.sim.keys(), params, cands, results, self.seeds, step_seeds=self.step_seeds,
                                              bounds=self.sim.bounds(), validation=self.validation,
                                              design_runs=self.design_runs, piles=self.sim.piles())
        return self._surrogate

    def with_ranges(self, measured: pd.DataFrame) -> pd.DataFrame:
        """The measured table plus the measured ranges of Tables 2-5 as data, unless it has them."""
        if (measured["test"] == "measured_range").any():
            return measured
        extra = read_measured(range_rows(self.parameters(), self.component))
        return pd.concat([measured, extra], ignore_index=True)

    def _prepared(self, measured: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
        """The measured table with the measured ranges, and the calibration tests it has."""
        measured = self.with_ranges(read_measured(measured, self.component))
        present = set(measured["test"]) | set(measured["key"])
        calibration = [c for c in self.calibration_tests if c in present]
        if not calibration:
            raise ValueError(f"the measured table has none of the calibration tests {list(self.calibration_tests)}; "
                             "measure one of them or name others with --calibration-tests")
        return measured, calibration

    def diagnose(self, measured: pd.DataFrame, candidates: Sequence[str] | None = None) -> Diagnosis:
        measured, calibration = self._prepared(measured)
        return diagnose(self.surrogate(), measured, calibration, candidates, self.alpha, real_sd=self.sim.real_sd())

    def gate_power(self, measured: pd.DataFrame, n_draws: int = 4000) -> GatePower:
        """The gate's power on this measured table's rows and sds (doe.power.GatePower)."""
        measured, calibration = self._prepared(measured)
        return GatePower(self.surrogate(), measured, calibration, self.alpha, n_draws)

    def detectability(self, measured: pd.DataFrame, candidates: Sequence[str] | None = None,
                      replicates: int = 10) -> pd.DataFrame:
        """What this measured table could see (doe.power.detectability): the gate's false-positive
        rate, then per candidate its power at the farthest simulated strength, with `replicates`
        lab replicates of every test, and the strengths at which the power reaches 50% and 80%; for
        a material at the surrogate's centre."""
        measured, calibration = self._prepared(measured)
        names = candidates if candidates is not None else [c.name for c in self.candidates()]
        return detectability(self.surrogate(), measured, calibration, names, alpha=self.alpha, replicates=replicates)

    def paper_measured(self) -> pd.DataFrame:
        """What the paper measured, as a measured table: the angle of repose and (added by
        diagnose) the ranges of Tables 2-5."""
        return paper_measured(self.component, self.parameters(), self.sim.keys(), self.sim.real_sd(), self.card)

    def refit_point(self, result: Diagnosis) -> tuple[dict, dict]:
        """(theta, effects) of the diagnosis' answer: the baseline calibration, or the chosen
        effect's calibration with its strength."""
        col = "with_effect" if result.best else "baseline"
        theta = dict(zip(result.parameters["parameter"], result.parameters[col]))
        effects = {}
        if result.best:
            effects = {result.best: float(result.ranking.set_index("effect").loc[result.best, "strength"])}
        return theta, effects

    def confirm(self, result: Diagnosis, measured: pd.DataFrame, seed: int = 500, replicates: int = 1) -> dict:
        """Real DEM batteries at the refit point, at seeds seed, seed + 1, ...: per measured row,
        z of their mean against the measurement (held-out RMS z: how far the gap shrank, by DEM)
        and against the surrogate's own prediction there (z_surrogate, on the same scale: the
        measurement's sd and the DEM noise of the mean, with the prediction's own sd there,
        surrogate_sd: a design's fit error at that point and the plane's lack of fit, the
        uncertainty the diagnosis gave it). The surrogate holds where no DEM row's
        |z_surrogate| reaches 3 (the 0.3% two-sided level of one response); the measured-range
        rows are the parameters themselves, the same in both, so they do not judge it. One run
        of a response whose DEM noise is as large as the gap (a cluster pile: 2 deg between
        seeds) cannot refute the surrogate; `replicates` runs divide that noise's variance by
        their number. The runs go side by side on the lab's executor and into its run store,
        which a repeated check reads them from."""
        if replicates < 1:
            raise ValueError(f"replicates = {replicates}: confirm needs at least one DEM run")
        theta, effects = self.refit_point(result)
        for name, value in list(theta.items()):  # keep the engine's validity bounds
            lo, hi = PHYSICAL_LIMITS[name.split(".")[1]]
            theta[name] = min(max(value, lo), hi)
        seeds = [seed + k for k in range(replicates)]
        effect, strength = next(iter(effects.items()), (None, None))
        store = self._store()
        try:
            runs = evaluate([point(theta, s, effect, strength) for s in seeds], self.sim, store, self.stage,
                            self.executor, self.progress)
        finally:
            if store is not None:
                store.close()
        y = {k: float(np.mean([run[k] for run in runs])) for k in runs[0]}
        m = self.with_ranges(read_measured(measured, self.component))
        sur = self.surrogate()
        noise = dict(zip(sur.keys, sur.noise_sd))  # the baseline's, as the diagnosis' shrink uses
        x = np.array([theta[p.name] for p in sur.parameters])
        predicted = dict(zip(sur.keys, sur.predict(x, effect, strength)))
        own_sd = dict(zip(sur.keys, np.sqrt(sur.fit_var(x) + sur.discrepancy_sd**2)))
        rows = []
        for r in m.itertuples():
            if r.test == "measured_range":
                value, pred, pred_sd = theta[r.response], math.nan, math.nan
                sd = r.sd
            else:
                value, pred, pred_sd = y[r.key], predicted[r.key], own_sd[r.key]
                sd = math.sqrt(r.sd**2 + noise.get(r.key, 0.0) ** 2 / replicates)
            role = "calibration" if r.test in self.calibration_tests or r.key in self.calibration_tests else "held-out"
            rows.append({"key": r.key, "role": role, "measured": r.value, "dem": value, "z": (r.value - value) / sd,
                         "predicted": pred, "surrogate_sd": pred_sd,
                         "z_surrogate": (value - pred) / math.sqrt(sd**2 + np.nan_to_num(pred_sd) ** 2)})
        df = pd.DataFrame(rows)
        held = df[df["role"] == "held-out"]
        # the surrogate is linear about its centre: far from it DEM may disagree, and then the
        # diagnosis' answer does not stand
        off = float(df["z_surrogate"].abs().max()) if df["z_surrogate"].notna().any() else 0.0
        return {"theta": theta, "effects": effects, "seed": seed, "seeds": seeds,
                "runs": [{k: run[k] for k in run} for run in runs],
                "held_out_rms_z": float(np.sqrt(np.mean(held["z"] ** 2))), "max_abs_z": float(df["z"].abs().max()),
                "surrogate_max_abs_z": off, "surrogate_holds": bool(off < 3.0), "rows": df.to_dict(orient="records")}

    def twin(self, effects: dict[str, float], seed: int, theta: dict | None = None):
        return twin_measurement(self.sim, effects, seed, theta)


# ------------------------------------------------------------------------------------------
# the blind benchmark
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _TwinJob:
    """One twin's noise-free battery run (picklable for worker processes)."""

    sim: BatterySimulator
    effects: dict
    theta: dict
    dem_seed: int

    def inputs(self) -> dict:
        return dict(self.theta) | {f"effect:{k}": v for k, v in sorted(self.effects.items())}

    def __call__(self):
        try:
            return self.sim.run(self.theta, self.effects, self.dem_seed)
        except Exception as err:  # one failed twin must not lose the others
            return {"error": f"{type(err).__name__}: {err}"}


CASE_KINDS = ("effect", "null", "out")
# the blind draw's cycle: 3 in 5 in-library, 1 in 5 null, 1 in 5 out-of-library
_CASE_CYCLE = ("effect", "effect", "effect", "null", "out")


def draw_cases(lab: GapLab, n_cases: int, seed: int = 0, kinds: Sequence[str] = CASE_KINDS) -> list[dict]:
    """Cases over every candidate effect (strength drawn uniformly in its TWIN_RANGES, a switch
    at its simulated value), null cases and out-of-library cases (an effect withheld from the
    library, or two effects at once), each with true parameters drawn inside the measured ranges.
    `kinds` keeps only some of them, in the same cycle: ("null",) draws null twins alone, whose
    verdict rests on the baseline's gate and so needs no effect in the library."""
    bad = sorted(set(kinds) - set(CASE_KINDS))
    if bad or not kinds:
        raise ValueError(f"unknown case kinds {bad or list(kinds)}; choose among {', '.join(CASE_KINDS)}")
    rng = np.random.default_rng(seed)
    names = [c.name for c in lab.candidates()]
    need = max(("effect" in kinds) * 1, ("out" in kinds) * 2)
    if len(names) < need:
        raise ValueError(f"{' and '.join(k for k in kinds if k != 'null')} cases need {need} or more effects in "
                         f"the library, it has {len(names)}: draw null cases alone, or name more effects")
    cands = {c.name: c for c in lab.candidates()}
    params = lab.parameters()
    cycle = [k for k in _CASE_CYCLE if k in kinds]
    cases = []
    n_effect = n_out = 0
    for i in range(n_cases):
        kind = cycle[i % len(cycle)]
        theta = {}
        for p in params:
            lo, hi = p.measured_range if p.measured_range else (p.nominal - p.step, p.nominal + p.step)
            half = 0.5 * (hi - lo)
            theta[p.name] = float(np.clip(p.nominal + rng.uniform(-0.3, 0.3) * half, lo, hi))

        def strength(name):
            c = cands[name]
            if c.discrete:
                return c.strengths[0]
            if name not in TWIN_RANGES:
                raise ValueError(f"effect {name} has no twin strength range in dem.rigs.twin.TWIN_RANGES")
            return float(rng.uniform(*TWIN_RANGES[name]))

        if kind == "effect":
            name = names[n_effect % len(names)]
            n_effect += 1
            cases.append({"kind": kind, "truth": name, "effects": {name: strength(name)}, "library": names,
                          "theta": theta, "seed": seed * 1000 + i})
        elif kind == "null":
            cases.append({"kind": kind, "truth": "none", "effects": {}, "library": names, "theta": theta,
                          "seed": seed * 1000 + i})
        else:
            a, b = rng.choice(len(names), 2, replace=False)
            withheld = n_out % 2 == 0
            n_out += 1
            if withheld:  # the true effect is not in the library the diagnosis gets
                name = names[a]
                cases.append({"kind": "withheld", "truth": "out-of-library", "effects": {name: strength(name)},
                              "library": [n for n in names if n != name], "theta": theta, "seed": seed * 1000 + i})
            else:  # two at once
                effects = {names[a]: strength(names[a]), names[b]: strength(names[b])}
                cases.append({"kind": "two effects", "truth": "out-of-library", "effects": effects, "library": names,
                              "theta": theta, "seed": seed * 1000 + i})
    return cases


def blind_benchmark(lab: GapLab, n_cases: int, seed: int = 0, executor=None, progress=None,
                    kinds: Sequence[str] = CASE_KINDS) -> dict:
    """Draw cases (of `kinds`, draw_cases), simulate each twin (DEM), diagnose it blind, and score
    the answers."""
    import time

    from doe.diagnosis import called_label, confusion
    from doe.executors import SerialExecutor

    cases = draw_cases(lab, n_cases, seed, kinds)  # first: a draw that cannot be made costs no DEM run
    t0 = time.perf_counter()
    sur = lab.surrogate()
    t_sur = time.perf_counter() - t0
    jobs = [_TwinJob(lab.sim, c["effects"], c["theta"], 1000 + c["seed"]) for c in cases]
    clean: list[dict | None] = [None] * len(jobs)
    store = lab._store()
    stage = "twin/" + lab.stage
    try:  # twins go through the run store too: a rerun reuses every finished one
        todo = []
        for i, job in enumerate(jobs):
            cached = store.get(run_key(stage, job.inputs(), job.dem_seed)) if store is not None else None
            if cached is not None:
                clean[i] = cached
            else:
                todo.append(i)
        if progress:
            progress(f"{len(jobs) - len(todo)} of {len(jobs)} twins found in the store, {len(todo)} to simulate")
        ex = executor or SerialExecutor()
        for j, out in ex.map_unordered(_run_job, [jobs[i] for i in todo]):
            i = todo[j]
            clean[i] = out
            if store is not None and "error" not in out:
                store.commit_run(run_key(stage, jobs[i].inputs(), jobs[i].dem_seed), stage, jobs[i].inputs(),
                                 jobs[i].dem_seed, out, utc_now(), utc_now())
            if progress:
                progress(f"twin {sum(c is not None for c in clean)}/{len(jobs)} done")
    finally:
        if store is not None:
            store.close()
    t_twins = time.perf_counter() - t0 - t_sur
    twins = [None if "error" in c else twin_measurement(lab.sim, case["effects"], case["seed"], case["theta"],
                                                         clean=c) for case, c in zip(cases, clean)]
    index = {k: i for i, k in enumerate(sur.keys)}
    real_sd = lab.sim.real_sd()
    rows, failed = [], []
    for case, twin, c in zip(cases, twins, clean):
        if twin is None:
            failed.append({"case": case, "error": c["error"]})
            continue
        measured = pd.DataFrame(twin.measured)
        result = lab.diagnose(measured, candidates=case["library"])
        called = called_label(result)
        # what the surrogate's own model expects of this twin: the gate's power at its true
        # effects and parameters, to be set beside how often the gate fired
        power = lab.gate_power(measured)(case["effects"], case["theta"])["power"]
        # the size of the gap the effects open: their signatures (the surrogate's DEM runs) on
        # the held-out responses, in sd of a measurement (real replicate and DEM noise together)
        held = [k for k in real_sd if not (key_test(k) in lab.calibration_tests or k in lab.calibration_tests)]
        def size_sd(signature):
            return max((abs(signature[index[k]]) / math.hypot(real_sd[k], sur.noise_sd[index[k]]) for k in held),
                       default=0.0)

        each = {name: sur.effects[name](value) for name, value in case["effects"].items()}
        gap_sd = size_sd(sum(each.values(), np.zeros(len(sur.keys))))
        # what makes a case out of library: the withheld effect, or the weaker of two; below
        # 4 sd the battery cannot see it, and calling the visible effect is what the data allow
        hidden = [n for n in each if n not in case["library"]] or \
            ([min(each, key=lambda n: size_sd(each[n]))] if len(each) > 1 else [])
        hidden_sd = size_sd(each[hidden[0]]) if hidden else None
        truth = case["truth"]
        held_map = result.residual_map[result.residual_map["role"] == "held-out"]
        worst = held_map.loc[held_map["z"].abs().idxmax()] if len(held_map) else None
        rows.append({"kind": case["kind"], "truth": truth, "called": called, "effects": case["effects"],
                     "gap_sd": float(gap_sd), "out_of_library_sd": hidden_sd, "gap_detected": result.gap_detected,
                     "gate_power": power,
                     "gate_held_out_p": result.gate["held_out_p"], "gate_calibration_p": result.gate["calibration_p"],
                     "worst_held_out": None if worst is None else str(worst["key"]),
                     "worst_held_out_z": None if worst is None else float(worst["z"]),
                     "correct": (called == truth) if case["kind"] == "effect" else
                     (called == "none") if truth == "none" else (called == "unexplained"),
                     "shrink": result.shrink.get("shrink"),
                     "strength_estimate": (float(result.ranking.set_index("effect").loc[called, "strength"])
                                           if called in set(result.ranking.get("effect", [])) else None),
                     "seed": case["seed"]})
    df = pd.DataFrame(rows)
    eff = df[df["kind"] == "effect"]
    big = eff[eff["gap_sd"] >= 4.0]
    seen = eff[eff["gate_power"] >= 0.8]  # visible by the gate's own power rather than by one response
    null = df[df["truth"] == "none"]
    ool = df[df["truth"] == "out-of-library"]
    ool_seen = ool[ool["out_of_library_sd"] >= 4.0]
    right = eff[eff["called"] == eff["truth"]]
    shr = right["shrink"].dropna()
    conf = confusion(df)
    return {
        "cases": int(len(df)), "component": lab.component, "size": lab.size,
        "gap_sd_definition": "largest held-out signature of the twin's effects over sqrt(real sd^2 + DEM sd^2)",
        "top1_rate_gap_ge_4sd": float(big["correct"].mean()) if len(big) else None, "n_gap_ge_4sd": int(len(big)),
        "top1_rate_power_ge_0.8": float(seen["correct"].mean()) if len(seen) else None,
        "n_power_ge_0.8": int(len(seen)),
        "top1_rate_all_effect_cases": float(eff["correct"].mean()) if len(eff) else None,
        "null_false_positive_rate": float(null["gap_detected"].mean()) if len(null) else None, "n_null": int(len(null)),
        "median_shrink_when_right": float(shr.median()) if len(shr) else None,
        "out_of_library_unexplained_rate": float((ool["called"] == "unexplained").mean()) if len(ool) else None,
        "n_out_of_library": int(len(ool)),
        "out_of_library_unexplained_rate_visible": (float((ool_seen["called"] == "unexplained").mean())
                                                    if len(ool_seen) else None),
        "n_out_of_library_visible": int(len(ool_seen)),
        "out_of_library_sd_definition": "the withheld effect's (or the weaker of two effects') held-out signature, "
                                        "as gap_sd",
        "confusion": {str(r): {str(c): int(conf.loc[r, c]) for c in conf.columns} for r in conf.index},
        # the gate's power predicted by the surrogate's own model against how often it fired, in
        # bins of predicted power; over all cases, the expected and the observed count of flags
        "gate_power_calibration": calibration_of_power(df["gate_power"], df["gap_detected"]),
        "gate_flags_expected": float(df["gate_power"].sum()), "gate_flags_observed": int(df["gap_detected"].sum()),
        "surrogate_battery_runs": len(surrogate_points(sur.parameters, list(sur.candidates.values()), lab.seeds,
                                                       lab.validation, lab.step_seeds, lab.design_runs)),
        "wall_time_surrogate_s": t_sur, "wall_time_twins_s": t_twins,
        "wall_time_total_s": time.perf_counter() - t0,
        "failed_cases": failed,
        "case_rows": df.to_dict(orient="records"),
    }


def _run_job(job):
    return job()

