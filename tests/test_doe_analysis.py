"""ANOVA identities and Design-Expert statistics, elimination, effects, steepest ascent, inverse calibration."""
import numpy as np
import pandas as pd
import pytest

from doe.anova import fit_model, fit_quadratic, predict
from doe.ascent import steepest_ascent_path
from doe.box_behnken import box_behnken
from doe.effects import standardized_effects
from doe.elimination import backward_eliminate
from doe.factors import Factor
from doe.inverse import invert, level_set_points
from doe.plackett_burman import plackett_burman
from doe.terms import quadratic_terms


def _noisy_bbd(seed=3):
    d = box_behnken(3, center_points=5).coded.reset_index(drop=True)
    rng = np.random.default_rng(seed)
    x = d
    y = 30 + 1.2 * x.A + 1.8 * x.B + 0.9 * x.C + 1.0 * x.A * x.B - 0.9 * x.A ** 2 - 0.8 * x.B ** 2 + rng.normal(0, 0.3, len(x))
    return x.assign(y=y)


def test_anova_identities_and_design_expert_statistics():
    t = _noisy_bbd()
    fit = fit_quadratic(t, "y", "ABC")
    a = fit.anova.set_index("source")
    sst = ((t.y - t.y.mean()) ** 2).sum()
    assert a.loc["Model", "sum_sq"] + a.loc["Residual", "sum_sq"] == pytest.approx(sst)
    assert a.loc["Lack of Fit", "sum_sq"] + a.loc["Pure Error", "sum_sq"] == pytest.approx(a.loc["Residual", "sum_sq"])
    assert (a.loc["Lack of Fit", "df"], a.loc["Pure Error", "df"], a.loc["Cor Total", "df"]) == (3, 4, 16)
    # Type III SS of a term = rise in residual SS when that term alone is dropped
    for term in ["A", "A:B", "C^2"]:
        reduced = fit_model(t, "y", [q for q in quadratic_terms("ABC") if q.name != term])
        assert a.loc[term, "sum_sq"] == pytest.approx(reduced.results.ssr - fit.results.ssr)
    # predicted R^2 from an explicit leave-one-out refit
    press = 0.0
    for i in range(len(t)):
        loo = fit_quadratic(t.drop(index=i), "y", "ABC")
        press += (t.y[i] - loo.predict(t.iloc[[i]])[0]) ** 2
    assert fit.statistic("pred_r_squared") == pytest.approx(1 - press / sst)
    mse = a.loc["Residual", "mean_sq"]
    yhat = fit.results.fittedvalues
    assert fit.statistic("adeq_precision") == pytest.approx(np.ptp(yhat) / np.sqrt(10 * mse / 17))
    assert fit.statistic("cv_percent") == pytest.approx(100 * np.sqrt(mse) / t.y.mean())
    assert fit.statistic("adj_r_squared") == pytest.approx(1 - mse / (sst / 16))


def test_actual_coefficients_predict_what_coded_ones_do():
    t = _noisy_bbd()
    fs = [Factor("A", 0.03, 0.07), Factor("B", 0.02, 0.04), Factor("C", 0.37, 0.41)]
    fit = fit_quadratic(t, "y", "ABC", factors=fs)
    rng = np.random.default_rng(0)
    coded = pd.DataFrame(rng.uniform(-1, 1, (20, 3)), columns=list("ABC"))
    actual = pd.DataFrame({f.name: f.to_actual(coded[f.name]) for f in fs})
    np.testing.assert_allclose(predict(fit.actual_coefficients, actual), predict(fit.coefficients, coded), rtol=1e-10)


def test_backward_elimination_keeps_hierarchy_and_drops_planted_zeros():
    t = _noisy_bbd()
    fit, steps = backward_eliminate(t, "y", quadratic_terms("ABC"), alpha=0.05)
    kept = set(fit.term_names)
    assert {"A", "B", "C", "A:B", "A^2", "B^2"} <= kept
    assert set(steps["removed"]) <= {"A:C", "B:C", "C^2"}  # only planted zeros go
    assert len(steps) >= 2
    p = fit.anova.set_index("source")["p"]
    for name in kept:  # kept: significant, or needed by a kept higher-order term (hierarchy)
        needed = any(name != o and set(name.replace("^2", "").split(":")) <= set(o.replace("^2", "").split(":"))
                     for o in kept)
        assert p[name] <= 0.05 or needed
    assert (steps["p"] > 0.05).all()


def test_pareto_ranks_by_t_and_flags_planted_effects():
    d = plackett_burman(5, 12).coded
    rng = np.random.default_rng(1)
    y = 20 + 2.0 * d.B - 1.0 * d.D + rng.normal(0, 0.2, 12)
    fit = fit_model(d.assign(y=y.to_numpy()), "y", list("ABCDE"))
    e = standardized_effects(fit)
    assert e["term"].tolist()[:2] == ["B", "D"]
    assert e.loc[e.significant, "term"].tolist() == ["B", "D"]
    assert e.loc[0, "effect"] == pytest.approx(2 * fit.coefficients.set_index("term").loc["B", "coefficient"])
    assert (e["abs_t"].diff().dropna() <= 0).all()


def test_steepest_ascent_rebuilds_table10_from_the_texts_steps():
    fs = [Factor("C", 0.01, 0.09), Factor("D", 0.01, 0.05), Factor("E", 0.35, 0.43), Factor("A", 0.45, 0.75)]
    path = steepest_ascent_path(fs, {"C": 1.0, "D": 2.0, "E": 1.0}, {"A": 0.6}, n_steps=5,
                                step_sizes={"C": 0.02, "D": 0.01, "E": 0.02})
    assert path["C"].tolist() == [0.01, 0.03, 0.05, 0.07, 0.09]
    assert path["D"].tolist() == [0.01, 0.02, 0.03, 0.04, 0.05]
    assert path["E"].tolist() == [0.35, 0.37, 0.39, 0.41, 0.43]
    assert set(path["A"]) == {0.6}
    with pytest.raises(ValueError, match="outside its screened range"):
        steepest_ascent_path(fs, {"C": 1.0}, {"D": 0.03, "E": 0.39, "A": 0.95})


def test_box_wilson_steps_are_proportional_to_coefficients():
    fs = [Factor("x", 0.0, 1.0), Factor("y", 0.0, 2.0)]
    path = steepest_ascent_path(fs, {"x": 2.0, "y": -1.0}, {}, n_steps=3)
    # x (key) crosses its range; y moves down at half the coded rate
    assert path["x"].tolist() == [0.0, 0.5, 1.0]
    assert path["y"].tolist() == [2.0, 1.5, 1.0]


def test_level_set_of_a_sphere_and_the_nearest_centre_point():
    coef = pd.DataFrame({"term": ["A^2", "B^2", "C^2"], "coefficient": [1.0, 1.0, 1.0]})
    fs = [Factor(n, -1, 1) for n in "ABC"]
    pts = level_set_points(coef, "ABC", 0.5)
    np.testing.assert_allclose((pts ** 2).sum(axis=1), 0.5, atol=1e-12)
    inv = invert(coef, fs, 0.5)
    assert np.linalg.norm(inv.chosen[["A_coded", "B_coded", "C_coded"]].to_numpy()) == pytest.approx(0.5 ** 0.5, abs=1e-6)
    np.testing.assert_allclose(inv.extent["coded_max"], 0.5 ** 0.5, atol=1e-6)
    np.testing.assert_allclose(inv.extent["coded_min"], -(0.5 ** 0.5), atol=1e-6)
    with pytest.raises(ValueError, match="no point of the design region"):
        invert(coef, fs, 5.0)


def test_an_unreached_target_gives_the_closest_prediction_nearest_the_centre():
    # y = 20 - 4 (A - 0.37)^2 in coded A, B absent: the maximum 20 lies inside the cube at A = 0.37,
    # off the search grid (step 0.05), and every B ties, so the rule takes B = 0.
    coef = pd.DataFrame({"term": ["Intercept", "A", "A^2"], "coefficient": [20 - 4 * 0.37 ** 2, 8 * 0.37, -4.0]})
    fs = [Factor("A", 0.0, 1.0), Factor("B", 10.0, 30.0)]
    with pytest.raises(ValueError, match="no point of the design region"):
        invert(coef, fs, 25.0)
    inv = invert(coef, fs, 25.0, unreachable="closest")
    assert not inv.reached and inv.level_set.empty and inv.extent["coded_min"].isna().all()
    assert inv.chosen["A_coded"].iloc[0] == pytest.approx(0.37, abs=1e-4)
    assert inv.chosen["B"].iloc[0] == pytest.approx(20.0, abs=1e-9)
    assert inv.chosen["predicted"].iloc[0] == pytest.approx(20.0, abs=1e-7)
    assert "comes closest" in inv.rule
    # below the range the closest point is the minimum, on the face A = -1
    low = invert(coef, fs, 0.0, unreachable="closest")
    assert low.chosen["A_coded"].iloc[0] == pytest.approx(-1.0) and low.chosen["predicted"].iloc[0] < 15
    assert invert(coef, fs, 18.0, unreachable="closest").reached
    with pytest.raises(ValueError, match="unreachable must be one of"):
        invert(coef, fs, 18.0, unreachable="nearest")


def test_desirability_honours_a_factor_preference_on_the_level_set():
    coef = pd.DataFrame({"term": ["Intercept", "A", "B"], "coefficient": [0.0, 1.0, 1.0]})
    fs = [Factor("A", 0, 10), Factor("B", 0, 10)]
    inv = invert(coef, fs, 0.0, rule="desirability", factor_targets={"A": 7.5})
    assert inv.chosen["A"].iloc[0] == pytest.approx(7.5, abs=1e-3)
    assert inv.chosen["predicted"].iloc[0] == pytest.approx(0.0, abs=1e-4)
    near = invert(coef, fs, 0.0)
    assert near.chosen["A"].iloc[0] == pytest.approx(5.0, abs=1e-6)
