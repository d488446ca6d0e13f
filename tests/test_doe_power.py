"""The gap gate's power (doe/power.py) on the synthetic battery of test_doe_diagnosis.py.

The power is the gate of `diagnose` applied to replicate experiments drawn from the surrogate's own
model, so two things must hold exactly: each drawn experiment, given to `diagnose`, fires the gate
exactly when the power's linear maps say it does; and without an effect the firing rate is the
gate's alpha (binomial bounds stated where used).
"""
import numpy as np
import pandas as pd
import pytest
from scipy import stats

from doe.diagnosis import build_surrogate, diagnose, surrogate_points
from doe.power import GatePower, binomial_interval, calibration_of_power, detectability, strength_for_power
from test_doe_diagnosis import CAL, CANDS, KEYS, PARAMS, TRUE_THETA, measured, truth


@pytest.fixture(scope="module")
def surrogate():
    pts = surrogate_points(PARAMS, CANDS, seeds=(0, 1, 2))
    return build_surrogate(KEYS, PARAMS, CANDS, [truth(p["theta"], p["effect"] or None, p["strength"], p["seed"])
                                                 for p in pts], seeds=(0, 1, 2))


@pytest.fixture(scope="module")
def table():
    return measured(None, 0.0, 0)  # the rows and sds of a measurement; its battery values are not used


def test_each_drawn_experiment_fires_the_gate_of_diagnose_exactly_when_the_power_says(surrogate, table):
    gate = GatePower(surrogate, table, CAL, n_draws=60, seed=3)
    effects = {"cohesion": 0.5}  # about half the experiments fire here: both outcomes are checked
    dev = gate.deviations(effects, TRUE_THETA)
    predicted = gate.maps.fires(dev, gate.alpha)
    centre = gate.prob.sur.y0[gate.prob.rows]
    fired = []
    for d in dev:
        m = table.copy()
        m["value"] = centre + d
        fired.append(diagnose(surrogate, m, CAL, candidates=[]).gap_detected)
    assert list(predicted) == fired
    assert 10 <= sum(fired) <= 50


def test_without_an_effect_the_gate_fires_at_its_alpha(surrogate, table):
    # every row a fresh measurement, as the gate's model has it: the size is alpha (the gate's
    # covariance keeps the weak prior's small share). 20,000 draws: binomial sd 0.0007 at 0.01
    lab_only = table[table["test"] != "measured_range"]
    assert GatePower(surrogate, lab_only, CAL, n_draws=20000)({})["power"] == pytest.approx(0.01, abs=3 * 0.0007)
    # the measured ranges are the same data in every experiment, not draws: for a material at the
    # centre the gate reads them as noise it never meets, and fires less often than alpha
    assert GatePower(surrogate, table, CAL, n_draws=20000)({})["power"] < 0.01 - 3 * 0.0007


def pile_truth(theta, seed):
    # the synthetic battery with one pile's noise in its angle and its slow angle (sd 2 deg,
    # correlation 0.9 in every run)
    y = truth(theta, None, 0.0, seed)
    n = np.random.default_rng([seed, 7, int(1e6 * sum(theta.values()))]).normal(0, 1, 2)
    y["aor.angle"] += 2.0 * n[0]
    y["aor.slow"] += 2.0 * (0.9 * n[0] + np.sqrt(1 - 0.9**2) * n[1])
    return y


def test_the_readings_of_one_pile_are_drawn_together_as_the_gate_has_them(table):
    # a design surrogate whose pile reads its angle and its slow angle with one noise (correlation
    # 0.9 in every run): the power's draws carry that correlation between the two rows (scaled by
    # the model's share of each row's variance), and with the fit error left out the gate's
    # covariance is the draws' own, so its size is alpha exactly. 20,000 draws: the correlation's
    # sd is under 0.007, the rate's 0.0007
    import dataclasses

    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=12)
    sur = build_surrogate(KEYS, PARAMS, [], [pile_truth(p["theta"], p["seed"]) for p in pts], seeds=(0, 1, 2),
                          design_runs=12)
    lab_only = table[table["test"] != "measured_range"]
    gate = GatePower(dataclasses.replace(sur, design_map=None), lab_only, CAL, n_draws=20000)
    rows = list(gate.prob.measured["key"])
    i, j = rows.index("aor.angle"), rows.index("aor.slow")
    rho = gate.prob.same_pile_corr[i, j]
    assert rho > 0.7  # the design's residuals see the shared noise
    dev = gate.deviations({})
    var = gate.prob.variance()
    model = gate.prob.sur.model_var()[gate.prob.rows]
    expected = rho * np.sqrt(model[i] * model[j] / (var[i] * var[j]))
    assert np.corrcoef(dev[:, i], dev[:, j])[0, 1] == pytest.approx(expected, abs=0.02)
    assert gate({})["power"] == pytest.approx(0.01, abs=3 * 0.0007)


def test_the_draws_carry_a_designs_fit_error_as_the_gate_counts_it(table):
    # with a design, the truth is not the surrogate but differs from it by the fit error of the
    # design's coefficients: the draws' covariance over the lab rows is the gate's own
    # (Problem.covariance at the material's point), fit error included. 20,000 draws: a
    # covariance entry's sd is sqrt((s_ii s_jj + s_ij^2) / n), at most 1% of the variances
    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=12)
    sur = build_surrogate(KEYS, PARAMS, [], [pile_truth(p["theta"], p["seed"]) for p in pts], seeds=(0, 1, 2),
                          design_runs=12)
    lab_only = table[table["test"] != "measured_range"]
    gate = GatePower(sur, lab_only, CAL, n_draws=20000)
    theta = {p.name: t + 0.5 * p.step for p, t in zip(sur.parameters, sur.theta0)}  # away from the centre
    theta_v = np.array([theta[p.name] for p in sur.parameters])
    expected = gate.prob.covariance(theta=theta_v)
    sd = np.sqrt(np.diag(expected))
    se = np.sqrt((np.outer(sd**2, sd**2) + expected**2) / 20000)
    drawn = np.cov(gate.deviations({}, theta).T)
    assert np.all(np.abs(drawn - expected) < 4 * se)
    # and the check can tell: without the fit error the gate's covariance is off the draws' somewhere
    without = expected - gate.prob.prediction_cov(theta_v)
    assert np.any(np.abs(drawn - without) > 4 * se)


@pytest.mark.parametrize("strength", [0.3, 0.6])
def test_the_held_out_test_is_noncentral_chi_square_where_the_effect_leaves_the_noise_alone(surrogate, table, strength):
    # drag moves only the deterministic free-fall time: the held-out statistic of the draws is
    # noncentral chi-square with the computed lambda (4 and 16 here); binomial sd < 0.0034
    lab_only = table[table["test"] != "measured_range"]
    gate = GatePower(surrogate, lab_only, CAL, n_draws=20000)
    lam = gate({"drag": strength})["lambda_held"]
    _, r_held = gate.maps.residuals(gate.deviations({"drag": strength}))
    chi = np.einsum("...i,ij,...j->...", r_held, gate.maps.V_inv, r_held)
    crit = stats.chi2.isf(gate.alpha / 2, gate.maps.n_held)
    theory = stats.ncx2.sf(crit, gate.maps.n_held, lam)
    assert np.mean(chi > crit) == pytest.approx(theory, abs=3 * np.sqrt(theory * (1 - theory) / 20000))
    k = gate.maps.n_held  # its mean k + lambda, variance 2 (k + 2 lambda): 4 sd of the mean of 20,000
    assert chi.mean() == pytest.approx(k + lam, abs=4 * np.sqrt(2 * (k + 2 * lam) / 20000))


def test_power_rises_with_strength_and_with_lab_replicates(surrogate, table):
    one, ten = GatePower(surrogate, table, CAL), GatePower(surrogate, table, CAL, replicates=10)
    p = [one({"cohesion": s})["power"] for s in (0.2, 0.4, 0.6, 0.8)]
    assert p == sorted(p) and p[-1] > 0.9
    # the type C switch shifts the noisy pile responses by about 2 sd of one measurement: rarely
    # seen in one, mostly in the mean of ten
    assert one({"typec": 1.0})["power"] < 0.2 < 0.8 < ten({"typec": 1.0})["power"]


def test_the_effects_own_noncentrality_is_what_the_calibration_cannot_absorb(surrogate, table):
    gate = GatePower(surrogate, table, CAL)
    drag = gate({"drag": 0.6})
    # drag moves only the held-out free-fall time (0.02 s per unit, sd 0.003 s): nothing for the
    # calibration to absorb, so lambda is (0.012 / 0.003)^2 exactly
    assert drag["lambda_held"] == pytest.approx((0.02 * 0.6 / 0.003) ** 2, rel=1e-9)
    assert drag["lambda_calibration"] == pytest.approx(0.0, abs=1e-12)
    assert drag["strongest_response"] == "free_fall.time"
    assert drag["strongest_family"] == "free_fall" and drag["strongest_family_lambda"] == pytest.approx(16.0, rel=1e-9)


def test_detectability_reads_the_strength_where_the_power_reaches_its_target(surrogate, table):
    d = detectability(surrogate, table, CAL, n_draws=2000).set_index("effect")
    assert list(d.index) == ["none"] + [c.name for c in CANDS]
    assert d.loc["none", "power"] < 0.01  # the false-positive rate at the centre (see the test above)
    gate = GatePower(surrogate, table, CAL, n_draws=2000)
    for name in ("cohesion", "visco", "drag"):
        s50, s80 = d.loc[name, "strength_for_power_0.5"], d.loc[name, "strength_for_power_0.8"]
        assert 0 < s50 < s80
        # linear between grid points 0.04 apart: within a few draws' binomial error of the target
        assert gate({name: s80})["power"] == pytest.approx(0.8, abs=0.05)
    assert pd.isna(d.loc["typec", "strength_for_power_0.5"])  # a switch: its one value does not reach it


def test_strength_for_power_interpolates_and_says_when_the_grid_never_reaches_it():
    grid = np.array([0.0, 1.0, 2.0, 3.0])
    assert strength_for_power(grid, np.array([0.01, 0.3, 0.7, 0.9]), 0.5) == pytest.approx(1.5)
    assert strength_for_power(grid, np.array([0.01, 0.1, 0.2, 0.3]), 0.5) is None


def test_predicted_power_against_observed_rates():
    k, n = 3, 10
    lo, hi = binomial_interval(k, n)
    assert lo < 0.3 < hi and binomial_interval(0, 10)[0] == 0.0 and binomial_interval(10, 10)[1] == 1.0
    rows = calibration_of_power([0.05, 0.1, 0.9, 0.95], [False, False, True, False])
    assert [r["cases"] for r in rows] == [2, 2]
    assert rows[0]["consistent"] and rows[1]["observed"] == 0.5


def test_bad_input_says_what_to_change(surrogate, table):
    with pytest.raises(ValueError, match="replicates"):
        GatePower(surrogate, table, CAL, replicates=0)
    with pytest.raises(ValueError, match="not the surrogate's"):
        GatePower(surrogate, table, CAL)({}, {"mu_x": 0.1})
    with pytest.raises(ValueError, match="no signature"):
        detectability(surrogate, table, CAL, effects=["moisture"])
