"""The staged pipeline on an analytic law with planted effects: screening finds the planted factors,
the response surface recovers the planted quadratic coefficients, the calibration lands on the target;
the executors agree."""
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from doe.anova import actual_coefficients
from doe.ascent import path_trend
from doe.executors import DaskExecutor, ProcessExecutor, SerialExecutor
from doe.factors import Factor, factors_table
from doe.pipeline import calibrate, optimum, refine_verification, response_surface, screening, screening_effects_without
from doe.synthetic import PolynomialLaw

FACTORS = [Factor("mu_s", 0.4, 0.8), Factor("mu_r", 0.01, 0.09), Factor("e_pp", 0.3, 0.5),
           Factor("mu_s_wall", 0.4, 0.7), Factor("mu_r_wall", 0.01, 0.05), Factor("e_pw", 0.35, 0.5)]


def screening_law(noise_sd=0.3):
    # planted: mu_s, e_pp and mu_r_wall matter; curvature in PB aliases only with the mean
    return PolynomialLaw.from_mapping(FACTORS, {"Intercept": 30.0, "mu_s": 3.0, "e_pp": -1.5, "mu_r_wall": 2.0,
                                                "mu_s^2": -1.0}, noise_sd=noise_sd, response="angle_deg")


def test_screening_finds_the_planted_factors():
    s = screening(FACTORS, screening_law(), n_runs=12, seed=4, executor=SerialExecutor())
    assert set(s.effects.loc[s.effects.significant, "term"]) == {"mu_s", "e_pp", "mu_r_wall"}
    assert s.effects["term"].tolist()[:3] == ["mu_s", "mu_r_wall", "e_pp"]
    coef = s.effects.set_index("term")["coefficient"]
    assert coef["mu_s"] == pytest.approx(3.0, abs=0.3) and coef["e_pp"] == pytest.approx(-1.5, abs=0.3)
    assert len(s.runs) == 12 and s.runs["seed"].nunique() == 12


REGION = [Factor("a", 0.2, 0.6, "1"), Factor("b", 0.01, 0.05, "1"), Factor("c", 0.3, 0.4, "1")]
PLANTED = {"Intercept": 28.0, "a": 2.0, "b": 1.5, "c": 0.8, "a:b": 1.0, "a^2": -1.2, "b^2": -0.7, "c^2": 0.5}


def test_response_surface_recovers_planted_quadratic_coefficients_exactly_without_noise():
    law = PolynomialLaw.from_mapping(REGION, PLANTED)
    rs = response_surface(factors_table(REGION), law, executor=SerialExecutor(), eliminate=False)
    fitted = rs.actual_coefficients.set_index("term")["coefficient"]
    planted = actual_coefficients(law.coefficient_table(), REGION).set_index("term")["coefficient"]
    for term in planted.index:
        assert fitted[term] == pytest.approx(planted[term], rel=1e-9, abs=1e-9)
    for term in ["a:c", "b:c"]:
        assert fitted[term] == pytest.approx(0.0, abs=1e-8)


def test_response_surface_with_noise_brackets_planted_coefficients_and_drops_absent_terms():
    law = PolynomialLaw.from_mapping(REGION, PLANTED, noise_sd=0.15)
    rs = response_surface(factors_table(REGION), law, replicates=2, seed=11, executor=SerialExecutor())
    c = rs.coefficients.set_index("term")
    for term, value in PLANTED.items():
        assert c.loc[term, "ci_low_95"] <= value <= c.loc[term, "ci_high_95"], term
    assert set(rs.elimination["removed"]) <= {"a:c", "b:c"}
    pe = rs.anova.set_index("source").loc["Pure Error"]
    assert pe["df"] == 17 + 4  # 17 design points twice, plus the 4 extra centre replicates
    assert np.sqrt(pe["mean_sq"]) == pytest.approx(0.15, rel=0.35)  # the noise band


def full_law(noise_sd=0.1):
    return PolynomialLaw.from_mapping(
        FACTORS, {"Intercept": 30.0, "mu_s": 3.0, "e_pp": -1.5, "mu_r_wall": 2.0, "mu_s^2": -0.8,
                  "mu_r_wall^2": -0.5, "mu_s:mu_r_wall": 0.3}, noise_sd=noise_sd, response="angle_deg")


def test_calibration_reaches_the_target_and_verifies_within_the_noise_band():
    law = full_law()
    cal = calibrate(FACTORS, law, target=31.5, seed=2, executor=SerialExecutor())
    assert set(cal.ascent.region["name"]) == {"mu_s", "e_pp", "mu_r_wall"}
    chosen = cal.optimum.chosen
    assert chosen["predicted"].iloc[0] == pytest.approx(31.5, abs=1e-6)
    point = chosen[["mu_s", "e_pp", "mu_r_wall"]].assign(**dict(zip(cal.ascent.held["name"], cal.ascent.held["value"])))
    assert law.mean(point)[0] == pytest.approx(31.5, abs=0.15)  # the true law agrees at the chosen point
    v = cal.verification.summary.iloc[0]
    assert v["relative_error_percent"] < 1.0
    assert abs(v["mean"] - law.mean(point)[0]) < 3 * 0.1 / np.sqrt(3)  # replicates scatter by the planted noise
    assert v["band_high"] - v["band_low"] == pytest.approx(4 * v["sd"])
    assert cal.optimum.extent["share_of_range"].max() > 0.5  # one angle does not pin three parameters


def test_process_and_dask_executors_give_the_serial_results():
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    law = screening_law()
    serial = screening(FACTORS, law, seed=1, executor=SerialExecutor()).runs
    calls = []
    procs = screening(FACTORS, law, seed=1, executor=ProcessExecutor(max_workers=2, progress=lambda d, t: calls.append((d, t)))).runs
    pd.testing.assert_frame_equal(procs, serial)
    assert calls[-1] == (12, 12) and len(calls) == 12
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        dask = screening(FACTORS, law, seed=1, executor=DaskExecutor(client)).runs
    pd.testing.assert_frame_equal(dask, serial)


def test_simulate_output_is_checked():
    bad = lambda runs: pd.Series([np.nan], name="angle")
    with pytest.raises(ValueError, match="non-finite"):
        screening(FACTORS, bad, executor=SerialExecutor())


def test_ascent_respects_physical_limits():
    from doe.pipeline import ascent

    fs = [Factor("mu_r", 0.0, 0.08), Factor("e", 0.3, 0.5)]
    law = PolynomialLaw.from_mapping(fs, {"Intercept": 25.0, "mu_r": 4.0}, response="angle_deg")
    effects = pd.DataFrame({"term": ["mu_r", "e"], "coefficient": [4.0, 0.0], "significant": [True, False]})
    a = ascent(fs, effects, law, target=21.5, step_sizes={"mu_r": 0.02}, limits={"mu_r": (0.0, 1.0)},
               executor=SerialExecutor())
    # the path starts at the low end (0.0 -> 21.0 deg, then 23.0 deg): the first step is the best, so the
    # region best +- one step is clipped at mu_r = 0
    assert a.best["mu_r"].iloc[0] == pytest.approx(0.0)
    assert a.region.set_index("name").loc["mu_r", ["low", "high"]].tolist() == pytest.approx([0.0, 0.02])
    with pytest.raises(ValueError, match="outside its limits"):
        ascent(fs, effects, law, target=30.0, step_sizes={"mu_r": 0.05}, limits={"mu_r": (0.0, 0.1)},
               executor=SerialExecutor())


# A law the quadratic surface cannot see: on a face-centred design (coded levels -1, 0, 1) the cubic
# term a^3 equals a, so the fit reads it as linear and its inverse solution misses between the points.
CUBIC_REGION = [Factor("a", 0.0, 1.0, "1"), Factor("b", 0.0, 1.0, "1")]


def cubic_law(runs: pd.DataFrame) -> pd.Series:
    a = 2.0 * runs["a"].to_numpy(float) - 1.0
    b = 2.0 * runs["b"].to_numpy(float) - 1.0
    return pd.Series(20.0 + 6.0 * a**3 + 1.0 * b, index=runs.index, name="angle_deg")


def _solve(region, target):
    return lambda surface: optimum(surface.reduced_coefficients, region, target)


def test_a_missed_verification_is_refined_by_pooling_its_piles_into_the_surface():
    region = factors_table(CUBIC_REGION)
    rs = response_surface(region, cubic_law, executor=SerialExecutor())
    target = 23.0
    first_solution = optimum(rs.reduced_coefficients, region, target)
    first = first_solution.chosen
    out = refine_verification(rs, region, first, cubic_law, target, _solve(region, target), replicates=2,
                              tolerance=0.1, max_rounds=3, executor=SerialExecutor())
    errors = out.table["error"].abs().tolist()
    # the linear reading of 6 a^3 predicts 23 at a coded 0.5, where the law gives 20.75 + b
    assert errors[0] > 1.0
    # each round pools its piles as data beside the surface's 13, so it corrects part of the bias
    # each time: the miss shrinks round on round, it never jumps past the target
    assert len(out.rounds) == 4 and all(later < earlier for earlier, later in zip(errors, errors[1:]))
    assert (out.table["error"] < 0).all()
    seeds = [set(r.runs["seed"]) for r in out.rounds]
    assert all(not (seeds[i] & seeds[j]) for i in range(len(seeds)) for j in range(i))  # fresh seeds each round
    assert out.table["round"].tolist() == list(range(1, len(out.rounds) + 1))
    assert len(out.notes) >= len(out.rounds) - 1 and "pooled" in out.notes[0]
    # each later round verified its refit's chosen point, so the values' level set is that refit's:
    # the final solution is the last refit's, whose level set the first surface's misses entirely
    assert len(out.solutions) == len(out.rounds) - 1
    assert all(sol.chosen is pt for sol, pt in zip(out.solutions, out.points[1:]))
    final = out.final_solution(first_solution)
    assert final is out.solutions[-1]
    a_first, a_final = (sol.extent.set_index("factor").loc["a"] for sol in (first_solution, final))
    assert a_final["actual_min"] > a_first["actual_max"]  # the law needs a larger a than the linear reading
    assert a_final["actual_min"] <= float(final.chosen["a"].iloc[0]) <= a_final["actual_max"]


def test_a_verification_within_tolerance_is_not_refined():
    region = factors_table(REGION)
    law = PolynomialLaw.from_mapping(REGION, PLANTED)
    rs = response_surface(region, law, executor=SerialExecutor())
    first_solution = optimum(rs.reduced_coefficients, region, 28.5)
    first = first_solution.chosen
    out = refine_verification(rs, region, first, law, 28.5, _solve(region, 28.5), replicates=3,
                              tolerance=0.01, max_rounds=2, executor=SerialExecutor())
    assert len(out.rounds) == 1 and out.notes == [] and bool(out.table["within_tolerance"].iloc[0])
    assert out.solutions == [] and out.final_solution(first_solution) is first_solution
    with pytest.raises(ValueError, match="max_rounds"):
        refine_verification(rs, region, first, law, 28.5, _solve(region, 28.5), max_rounds=-1)


def test_a_refit_without_placeholder_runs_recovers_the_planted_effects_they_distort():
    # a noiseless linear law: the 12-run design's fit is exact, so any change is the placeholders'
    law = PolynomialLaw.from_mapping(FACTORS, {"Intercept": 20.0, "mu_s": 3.0, "e_pp": -1.5}, noise_sd=0.0,
                                     response="angle_deg")
    s = screening(FACTORS, law, n_runs=12, seed=4, executor=SerialExecutor())
    low_runs = s.runs.index[s.runs["mu_s"] == s.runs["mu_s"].min()]
    # three low-mu_s piles "too low to read"; in this design the first three of them would alias e_pw
    low = s.runs.index.isin([low_runs[0], low_runs[1], low_runs[3]])
    by_seed = dict(zip(s.runs["seed"], np.where(low, 0.0, s.runs["angle_deg"])))

    def placeholders(runs):  # the same piles, the low ones recorded as 0 deg
        return pd.DataFrame({"angle_deg": [by_seed[k] for k in runs["seed"]]}, index=runs.index)

    distorted = screening(FACTORS, placeholders, n_runs=12, seed=4, executor=SerialExecutor())
    # three of the six low-level piles drop by about 17 deg: the coefficient (half the high-low
    # difference of means) rises by about 3 x 17 / 12 = 4.3 deg
    assert distorted.effects.set_index("term").loc["mu_s", "coefficient"] > 3.0 + 3.0
    refit = screening_effects_without(distorted, FACTORS, pd.Series(low, index=s.runs.index), "angle_deg")
    coef = refit.set_index("term")["coefficient"]
    assert coef["mu_s"] == pytest.approx(3.0, abs=1e-9) and coef["e_pp"] == pytest.approx(-1.5, abs=1e-9)
    assert coef.drop(["mu_s", "e_pp"]).abs().max() < 1e-9
    # nothing to leave out, or too few runs left for six main effects: no refit
    assert screening_effects_without(distorted, FACTORS, pd.Series(False, index=s.runs.index), "angle_deg") is None
    most = pd.Series(np.arange(12) < 6, index=s.runs.index)
    assert screening_effects_without(distorted, FACTORS, most, "angle_deg") is None
    aliased = pd.Series(s.runs.index.isin(low_runs[:3]), index=s.runs.index)
    assert screening_effects_without(distorted, FACTORS, aliased, "angle_deg") is None


def test_a_paths_trend_is_told_apart_from_its_piles_noise():
    # seven steps, one pile a step, sd 3.7 deg (the mixture rig's): a planted 2 deg a step is
    # found, a flat path is not. Over 4,000 flat paths the p-value is uniform, so the note fires
    # where it should (p > 0.05) in 95% of them: binomial sd 0.0034
    steps = np.arange(1, 8)
    rng = np.random.default_rng(11)
    trend = path_trend(pd.DataFrame({"step": steps, "y": 20 + 2.0 * steps + rng.normal(0, 3.7, 7)}), "y")
    assert trend["p"] < 0.05 and trend["slope"] == pytest.approx(2.0, abs=3 * trend["slope_se"])
    # the slopes of flat paths spread by sigma / sqrt(sum (step - mean)^2), 3.7 / sqrt(28) here (5%: 4.5
    # sd of an rms over 4,000)
    flat = [path_trend(pd.DataFrame({"step": steps, "y": 24 + rng.normal(0, 3.7, 7)}), "y") for _ in range(4000)]
    assert np.mean([t["p"] > 0.05 for t in flat]) == pytest.approx(0.95, abs=3 * 0.0034)
    assert np.sqrt(np.mean([t["slope"] ** 2 for t in flat])) == pytest.approx(3.7 / np.sqrt(28), rel=0.05)
    assert stats.kstest([t["p"] for t in flat], "uniform").pvalue > 0.01
    # two steps cannot tell a trend from the noise at all
    assert np.isnan(path_trend(pd.DataFrame({"step": [1, 1, 2], "y": [1.0, 2.0, 3.0]}), "y")["p"])
    with pytest.raises(ValueError, match="step"):
        path_trend(pd.DataFrame({"y": [1.0]}), "y")
