"""The gap diagnosis on the real DEM battery, small and cheap: the single-particle tests
(incline on steel, rebound from three heights, collision) and the free fall, with the paper's
choice of calibration evidence (incline, one drop height, collision) and the rest held out.

Each case is a digital twin (`reposelab twin`): a "real" seed with or without an unmodelled
effect, its true contact parameters off the surrogate's centre, measured with each response's
real replicate noise. The diagnosis sees only the measured table.
"""
import dataclasses

import pandas as pd
import pytest

from app.gap import GapLab
from doe.executors import ProcessExecutor

TESTS = ("incline_steel", "rebound", "collision", "free_fall")
CALIBRATION = ("incline_steel", "rebound.ratio_200mm", "collision")
LIBRARY = ("viscoelastic", "air_drag", "cohesion")
TRUE = {"seed-steel.static_friction": 0.50, "seed-steel.restitution": 0.43, "seed-seed.restitution": 0.40}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    store = tmp_path_factory.mktemp("gap") / "runs.sqlite"
    # these tests have no random input: one centre seed, DEM noise 0
    lab = GapLab(tests=TESTS, calibration_tests=CALIBRATION, effects=LIBRARY, store=store, seeds=(0,),
                 executor=ProcessExecutor(2))  # the surrogate's battery runs, one per core
    lab.surrogate()
    return lab


def diagnose(lab, effects, seed, library=LIBRARY):
    case = lab.twin(effects, seed=seed, theta=TRUE)
    return lab.diagnose(pd.DataFrame(case.measured), candidates=list(library)), case


@pytest.mark.parametrize("effect,strength", [("viscoelastic", 1.0e-5), ("air_drag", 0.8)])
def test_a_withheld_effect_is_identified_from_measured_data_alone(lab, effect, strength):
    result, case = diagnose(lab, {effect: strength}, seed=11)
    assert "effects" in case.truth and not any("truth" in c for c in pd.DataFrame(case.measured).columns)
    assert result.verdict == f"explained by {effect}", result.ranking
    row = result.ranking.set_index("effect").loc[effect]
    assert row.strength_low <= strength <= row.strength_high
    assert result.shrink["shrink"] >= 0.6


def test_a_null_case_is_not_flagged(lab):
    result, _ = diagnose(lab, {}, seed=12)
    assert not result.gap_detected and result.verdict == "no detectable gap"


def test_an_out_of_library_case_is_reported_unexplained(lab):
    # the twin's restitution falls with impact speed, but the library lacks the viscoelastic part
    result, _ = diagnose(lab, {"viscoelastic": 1.0e-5}, seed=13, library=("air_drag", "cohesion"))
    assert result.gap_detected and result.verdict == "unexplained", result.ranking


def test_the_battery_runs_are_stored_and_reused(lab):
    from doe.runstore import RunStore

    with RunStore(lab.store) as store:
        n = store.count()
    fresh = GapLab(tests=TESTS, calibration_tests=CALIBRATION, effects=LIBRARY, store=lab.store, seeds=(0,))
    messages = []
    fresh.progress = messages.append
    fresh.surrogate()
    assert any(f"{n} of {n} battery runs found in the store" in m for m in messages)


def test_the_blind_benchmark_scores_its_cases_and_reuses_their_twins(lab):
    from app.gap import blind_benchmark, draw_cases

    messages = []
    out = blind_benchmark(lab, 5, seed=7, executor=lab.executor, progress=messages.append)
    rows = pd.DataFrame(out["case_rows"])
    assert sorted(rows["kind"]) == sorted(["effect"] * 3 + ["null", draw_cases(lab, 5, 7)[4]["kind"]])
    assert not out["failed_cases"]
    null = rows[rows["truth"] == "none"]
    assert out["n_null"] == 1 and out["null_false_positive_rate"] == float(null["gap_detected"].mean())
    # a case's gate and its worst held-out response come with it: what flagged a false positive
    held = set(rows["worst_held_out"])
    assert held and not held & {"collision.restitution", "rebound.ratio_200mm"}  # calibration rows
    assert ((rows["gate_held_out_p"] < 0.005) | (rows["gate_calibration_p"] < 0.005) == rows["gap_detected"]).all()
    again = blind_benchmark(lab, 5, seed=7, executor=lab.executor, progress=messages.append)
    assert "5 of 5 twins found in the store, 0 to simulate" in messages
    pd.testing.assert_frame_equal(pd.DataFrame(again["case_rows"]), rows)  # the same twins, the same verdicts


def test_the_dem_check_averages_its_replicate_runs_and_stores_them(lab, monkeypatch, tmp_path):
    # a response whose DEM noise is as large as the gap (a cluster pile) is judged on the mean of
    # several seeds; here each seed's run is the real one shifted by its seed's offset from 500,
    # in this process (no worker processes, which would not see the patch) and a store of its own
    result, case = diagnose(lab, {"air_drag": 0.8}, seed=14)
    lab = dataclasses.replace(lab, executor=None, store=tmp_path / "confirm.sqlite")
    real_run = type(lab.sim).run
    runs = []

    def shifted(sim, theta, effects, seed):
        out = {k: v + (seed - 500) for k, v in real_run(sim, theta, effects, seed).items()}
        runs.append(seed)
        return out
    monkeypatch.setattr(type(lab.sim), "run", shifted)
    c = lab.confirm(result, pd.DataFrame(case.measured), replicates=3)
    assert c["seeds"] == [500, 501, 502] == runs
    key = "free_fall.time_1m_s"
    dem = {r["key"]: r["dem"] for r in c["rows"]}[key]
    assert dem == pytest.approx(sum(run[key] for run in c["runs"]) / 3)
    assert [run[key] - c["runs"][0][key] for run in c["runs"]] == pytest.approx([0.0, 1.0, 2.0])
    again = lab.confirm(result, pd.DataFrame(case.measured), replicates=3)
    assert runs == [500, 501, 502] and again["runs"] == c["runs"]  # read from the store, not rerun
    # a run 1 s off everywhere is no longer what the surrogate predicts there: the check says so,
    # judged on the DEM rows (the measured-range rows are the parameters, the same on both sides)
    rows = pd.DataFrame(c["rows"])
    dem_rows = rows[~rows["key"].str.startswith("measured_range.")]
    assert rows.loc[rows["key"].str.startswith("measured_range."), "predicted"].isna().all()
    assert c["surrogate_max_abs_z"] == pytest.approx(dem_rows["z_surrogate"].abs().max())
    assert c["surrogate_max_abs_z"] > 3 and not c["surrogate_holds"]
    monkeypatch.setattr(type(lab.sim), "run", real_run)
    honest = dataclasses.replace(lab, store=tmp_path / "honest.sqlite").confirm(result, pd.DataFrame(case.measured))
    assert honest["surrogate_holds"], pd.DataFrame(honest["rows"])  # the real battery: the surrogate holds
    with pytest.raises(ValueError, match="at least one DEM run"):
        lab.confirm(result, pd.DataFrame(case.measured), replicates=0)


def test_a_design_fits_the_single_particle_tests_secants_over_the_measured_ranges(lab):
    # a Plackett-Burman design over the measured ranges (design_runs) in place of the steps; its
    # slopes are the secants of each test's own theory between the ends of its parameter's range:
    # collision restitution = e (1, within the engine's 2% restitution tolerance), rebound height
    # ratio = e^2 (e_lo + e_hi), onset angles atan(mu) in degrees (an onset reading lags the
    # threshold by about as much at both ends of a range, and a secant cancels a common lag: 2% of
    # the rolling angle's 2.3-deg span over mu_r 0.01-0.05 is 0.05 deg, 1% of the sliding angle's
    # 12.4-deg span over mu_s 0.40-0.68 is 0.12 deg)
    import math

    design = GapLab(tests=TESTS, calibration_tests=CALIBRATION, effects=(), store=lab.store, seeds=(0,),
                    design_runs=8)
    sur = design.surrogate()
    j = {(k, p.name): sur.J[i, m] for i, k in enumerate(sur.keys) for m, p in enumerate(sur.parameters)}
    ranges = {p.name: p.measured_range for p in sur.parameters}

    def secant(f, name):
        lo, hi = ranges[name]
        return (f(hi) - f(lo)) / (hi - lo)

    assert j["collision.restitution", "seed-seed.restitution"] == pytest.approx(1.0, rel=0.02)
    assert j["rebound.ratio_200mm", "seed-steel.restitution"] == pytest.approx(
        secant(lambda e: e * e, "seed-steel.restitution"), rel=0.04)  # e^2: twice e's tolerance
    assert j["incline_steel.rolling_angle_deg", "seed-steel.rolling_friction"] == pytest.approx(
        secant(lambda m: math.degrees(math.atan(m)), "seed-steel.rolling_friction"), rel=0.02)
    assert j["incline_steel.sliding_angle_deg", "seed-steel.static_friction"] == pytest.approx(
        secant(lambda m: math.degrees(math.atan(m)), "seed-steel.static_friction"), rel=0.01)
    # what a parameter cannot move stays still: the free fall knows no contact parameter
    assert abs(sur.J[sur.keys.index("free_fall.time_1m_s")]).max() < 1e-9
