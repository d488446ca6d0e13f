"""The gap-diagnosis statistics (doe/diagnosis.py) on a synthetic battery whose truth is known:
linear-plus-quadratic responses with replicate noise, so each check is exact bookkeeping of the
method, not of DEM. (The DEM battery is tested in tests/test_gap_dem.py.)

Bounds: with the gate at alpha = 0.01 a correctly specified null case is flagged with
probability about 0.01, so 2 or more false positives in 20 null cases has probability < 2%
(binomial); identification counts are asserted where the effect moves some held-out response
by >= 4 measurement sd, the issue's regime.
"""
import dataclasses
import time

import numpy as np
import pandas as pd
import pytest

from scipy import stats

from doe.diagnosis import (Candidate, EffectCurve, Parameter, build_surrogate, called_label, diagnose, evaluate,
                           noisy_measurement, point, range_rows, read_measured, surrogate_points)
from doe.executors import ProcessExecutor, SerialExecutor
from doe.runstore import RunStore

KEYS = ["incline.slide", "incline.roll", "aor.angle", "aor.slow", "rebound.h1", "rebound.h2", "rebound.h3",
        "free_fall.time", "discharge.rate", "density.rho"]
REAL_SD = dict(zip(KEYS, [0.5, 0.5, 1.0, 1.0, 0.01, 0.01, 0.01, 0.003, 0.5, 10.0]))
PARAMS = [Parameter("mu_s", 0.55, 0.05, (0.48, 0.72)), Parameter("mu_r", 0.03, 0.01, (0.01, 0.07)),
          Parameter("e", 0.45, 0.02, (0.38, 0.48))]
CANDS = [Candidate("cohesion", 0.0, (1.0, 2.0)), Candidate("visco", 0.0, (1.0, 2.0)),
         Candidate("drag", 0.0, (1.0,)), Candidate("typec", 0.0, (1.0,), discrete=True)]
CAL = ["incline", "aor", "rebound.h1"]
TRUE_THETA = {"mu_s": 0.60, "mu_r": 0.035, "e": 0.44}


def truth(theta, effect=None, s=0.0, seed=0):
    ms, mr, e = theta["mu_s"], theta["mu_r"], theta["e"]
    c, v, d, t = [s if effect == n else 0.0 for n in ("cohesion", "visco", "drag", "typec")]
    rng = np.random.default_rng(seed)
    return {"incline.slide": np.degrees(np.arctan(ms)) + 0.3 * c, "incline.roll": np.degrees(np.arctan(mr)),
            "aor.angle": 8 + 20 * ms + 150 * mr + 4 * c * c + 2 * t + rng.normal(0, 0.7),
            "aor.slow": 14 + 25 * ms + 200 * mr + 3 * c + 0.5 * t + rng.normal(0, 0.7),
            "rebound.h1": e**2 - 0.02 * v, "rebound.h2": e**2 - 0.06 * v, "rebound.h3": e**2 - 0.10 * v - 0.02 * c,
            "free_fall.time": 0.4515 + 0.02 * d, "discharge.rate": 30 - 10 * ms - 4 * c - t + rng.normal(0, 0.3),
            "density.rho": 700 - 50 * ms + 20 * c + rng.normal(0, 3)}


@pytest.fixture(scope="module")
def surrogate():
    pts = surrogate_points(PARAMS, CANDS, seeds=(0, 1, 2))
    results = [truth(p["theta"], p["effect"] or None, p["strength"], p["seed"]) for p in pts]
    return build_surrogate(KEYS, PARAMS, CANDS, results, seeds=(0, 1, 2))


def measured(effect, strength, seed):
    y = noisy_measurement(truth(TRUE_THETA, effect, strength, 1000 + seed), REAL_SD, np.random.default_rng(seed))
    rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v, "sd": REAL_SD[k]}
            for k, v in y.items()]
    return read_measured(pd.concat([pd.DataFrame(rows), range_rows(PARAMS, "seed")], ignore_index=True))


def test_surrogate_recovers_the_linear_sensitivities(surrogate):
    j = {k: surrogate.J[i] for i, k in enumerate(surrogate.keys)}
    assert j["aor.angle"][1] == pytest.approx(150.0, rel=0.05)  # noise 0.7 deg over a 0.01 step, common seed
    assert j["rebound.h1"][2] == pytest.approx(2 * 0.45 + 0.02, rel=1e-9)  # one-sided difference of e^2
    assert surrogate.noise_sd[KEYS.index("incline.slide")] == 0.0
    assert surrogate.noise_sd[KEYS.index("aor.angle")] > 0.0


def test_null_cases_are_not_flagged(surrogate):
    flagged = [diagnose(surrogate, measured(None, 0.0, s), CAL).gap_detected for s in range(20)]
    assert sum(flagged) <= 1


@pytest.mark.parametrize("effect,strength", [("cohesion", 1.5), ("visco", 1.5), ("drag", 0.8)])
def test_withheld_effect_is_identified_with_its_strength(surrogate, effect, strength):
    calls, covered, shrink = [], 0, []
    for s in range(10):
        d = diagnose(surrogate, measured(effect, strength, s), CAL)
        calls.append(called_label(d))
        if d.best == effect:
            r = d.ranking.set_index("effect").loc[effect]
            covered += r.strength_low <= strength <= r.strength_high
            shrink.append(d.shrink["shrink"])
    assert calls.count(effect) >= 8, calls
    assert covered >= 7  # a 95% profile interval should cover the truth in most cases
    # the gap mostly goes once the effect is added (the target: median >= 60%); single
    # cases can shrink less when a noise excursion of another response joins the gap set
    assert np.median(shrink) >= 0.6, shrink


def test_out_of_library_case_is_unexplained(surrogate):
    calls = [called_label(diagnose(surrogate, measured("visco", 1.5, s), CAL, candidates=["cohesion", "drag", "typec"]))
             for s in range(10)]
    assert calls.count("unexplained") >= 8, calls


def test_indistinguishable_candidates_are_reported_as_a_tie(surrogate):
    twin = Candidate("drag_copy", 0.0, (1.0,))
    sur = build_surrogate(KEYS, PARAMS, CANDS + [twin],
                          [truth(p["theta"], p["effect"].replace("_copy", "") or None, p["strength"], p["seed"])
                           for p in surrogate_points(PARAMS, CANDS + [twin], seeds=(0, 1, 2))], seeds=(0, 1, 2))
    d = diagnose(sur, measured("drag", 0.8, 0), CAL)
    assert d.best in ("drag", "drag_copy")
    assert [t["effect"] for t in d.ties] == [({"drag", "drag_copy"} - {d.best}).pop()]


def test_ranges_as_data_show_a_parameter_pushed_out(surrogate):
    # calibrated on the angles alone, a strong cohesion is mimicked by a static friction far
    # above its measured range; with cohesion added every parameter is back inside
    d = diagnose(surrogate, measured("cohesion", 2.0, 0), ["aor"], candidates=["cohesion"])
    p = d.parameters.set_index("parameter")
    assert not p.loc["mu_s", "baseline_inside"]
    assert d.best == "cohesion" and p["with_effect_inside"].all()


def test_bad_measured_tables_say_what_to_change():
    with pytest.raises(ValueError, match="lacks columns"):
        read_measured(pd.DataFrame({"test": ["a"], "value": [1.0]}))
    with pytest.raises(ValueError, match="sd > 0"):
        read_measured(pd.DataFrame({"test": ["a"], "component": ["seed"], "response": ["r"], "value": [1.0], "sd": [0.0]}))


def test_a_response_at_its_rigs_limit_is_not_predicted_past_it():
    # an incline that stops at 90 deg: the effect's curve through the baseline 30, (1, 60) and
    # (2, 90) would carry it to 120 deg at strength 3; the rig cannot read that
    keys, cands, params = ["incline.slide", "rebound.h1"], [Candidate("cohesion", 0.0, (1.0, 2.0))], PARAMS[:1]
    pts = surrogate_points(params, cands, seeds=(0, 1))
    values = {None: (30.0, 0.2), 1.0: (60.0, 0.2), 2.0: (90.0, 0.2)}
    results = [dict(zip(keys, values[p["strength"] if p["effect"] else None])) for p in pts]
    bounded = build_surrogate(keys, params, cands, results, seeds=(0, 1), bounds={"incline.slide": (0.0, 90.0)})
    free = build_surrogate(keys, params, cands, results, seeds=(0, 1))
    theta = bounded.theta0
    assert free.predict(theta, "cohesion", 3.0)[0] == pytest.approx(120.0)
    assert bounded.predict(theta, "cohesion", 3.0)[0] == 90.0
    assert bounded.predict(theta, "cohesion", 1.5)[0] == pytest.approx(free.predict(theta, "cohesion", 1.5)[0])
    ranged = bounded.with_ranges()  # the measured range of mu_s appended as a pseudo-response, unbounded
    assert ranged.keys[-1] == "measured_range.mu_s" and ranged.bounds.shape == (3, 2)
    assert ranged.predict(theta, "cohesion", 3.0)[0] == 90.0


# --------------------------------------------------------------------------------------------
# the surrogate's interpolation error along an effect's curve (leave-one-out on its strengths)
# --------------------------------------------------------------------------------------------
def curve(nodes, f):
    s = np.array(nodes, dtype=float)
    return EffectCurve(s[0], s, np.array([f(x) for x in s]))


def test_leave_one_out_is_exact_on_a_quadratic_curve():
    # three responses quadratic in phi (one flat): every node left out is predicted exactly by
    # the quadratic through three of the others, so only rounding is left (values O(10): 1e-9 is
    # six orders above double precision and far below any response's sd)
    c = curve([0.0, 1.0, 2.0, 3.5, 5.0], lambda x: [2 * x - 0.3 * x * x, 0.0, 1.5 * x * x])
    assert c.loo_available
    for phi in (0.5, 1.7, 4.2, 6.0):  # inside the span and beyond it
        assert np.all(c.interpolation_sd(phi) < 1e-9)
    for phi in c.strengths:
        assert np.all(c.interpolation_sd(phi) == 0.0)
    # with one strength less than the quadratic needs (off + two), the node left out is
    # interpolated linearly: for phi^2 at 0, 1, 2 node 1 reads (0 + 4) / 2 = 2 (error 1) and
    # node 2 reads 2 x 1 = 2 (error -2), the conservative bound of a smooth curve
    c3 = curve([0.0, 1.0, 2.0], lambda x: [x * x])
    assert c3.interpolation_sd(1.5) == pytest.approx([1.0], abs=1e-12)
    assert c3.interpolation_sd(2.5) == pytest.approx([2.0], abs=1e-12)


def test_leave_one_out_keeps_a_jump_between_two_strengths_visible():
    # a unit step between the nodes 1 and 2 (nodes 0..3). Left out, each node is read from the
    # quadratic through the other three (Lagrange):
    #   node 1 from (0, 0), (2, 1), (3, 1): weights 1/3, 1, -1/3 -> 2/3, error +2/3
    #   node 2 from (0, 0), (1, 0), (3, 1): weight of node 3 is 1/3 -> 1/3, error -2/3
    #   node 3 from (0, 0), (1, 0), (2, 1): weight of node 2 is 3 -> 3, error +2
    # so inside the span the sd is the RMS of the interior errors, 2/3 of the jump, and beyond
    # the farthest node its own extrapolation error, 2 (exact fractions: 1e-12 is rounding only)
    c = curve([0.0, 1.0, 2.0, 3.0], lambda x: [float(x >= 1.5), 0.0])
    assert c.loo_error[:, 0] == pytest.approx([0.0, 2 / 3, -2 / 3, 2.0], abs=1e-12)
    for phi in (0.4, 1.5, 2.9):
        assert c.interpolation_sd(phi) == pytest.approx([2 / 3, 0.0], abs=1e-12)
    assert c.interpolation_sd(3.0) == pytest.approx([0.0, 0.0])  # a simulated strength is exact
    # beyond the farthest node: the extrapolation error, estimated by an extrapolation
    assert c.interpolation_sd(3.75) == pytest.approx([2.0, 0.0], abs=1e-12)


def test_no_leave_one_out_with_one_strength_nor_for_a_switch_nor_a_measured_range():
    one = curve([0.0, 1.0], lambda x: [3 * x])
    assert not one.loo_available and np.all(one.interpolation_sd(0.5) == 0.0)
    keys, params = ["incline.slide", "rebound.h1"], PARAMS[:1]
    cands = [Candidate("jumpy", 0.0, (1.0, 2.0, 3.0)), Candidate("switch", 0.0, (1.0, 2.0), discrete=True)]
    pts = surrogate_points(params, cands, seeds=(0, 1))
    results = [{"incline.slide": 30.0 + 10.0 * (p["strength"] >= 1.5), "rebound.h1": 0.2} for p in pts]
    sur = build_surrogate(keys, params, cands, results, seeds=(0, 1))
    assert sur.interpolation_sd("jumpy", 1.2)[0] > 0 and np.all(sur.interpolation_sd("switch", 1.5) == 0.0)
    ranged = sur.with_ranges()  # the range pseudo-response has no curve to interpolate
    assert ranged.keys[-1] == "measured_range.mu_s"
    assert ranged.interpolation_sd("jumpy", 1.2)[-1] == 0.0
    assert ranged.interpolation_sd("jumpy", 1.2)[0] == sur.interpolation_sd("jumpy", 1.2)[0]


# A library with an effect whose curve jumps between two simulated strengths: "bridges" adds
# 10 deg / unit to the angle and 1500 kg/m3 / unit to the density (150 sd per unit: the smooth
# responses pin its strength) and drops the discharge by JUMP g/s once the strength passes 1.25
# (a pile turning into a column). The surrogate, simulated at 1, 2, 3, reads the twin at 1.375
# from the quadratic through 0, 1, 2: 0.26 JUMP where the truth is JUMP, a 6 sd miss its refit
# cannot remove. "clumping" has the same smooth part, its jump in the highest rebound instead.
JUMP = 5.0
JUMPY = [Candidate("bridges", 0.0, (1.0, 2.0, 3.0)), Candidate("clumping", 0.0, (1.0, 2.0, 3.0))]


def truth_jumpy(theta, effect=None, s=0.0, seed=0):
    y = truth(theta, effect, s, seed)
    if effect in ("bridges", "clumping"):
        y["aor.angle"] += 10.0 * s
        y["density.rho"] += 1500.0 * s
    if effect == "bridges":
        y["discharge.rate"] -= JUMP * (s >= 1.25)
    if effect == "clumping":
        y["rebound.h3"] -= 0.1 * (s >= 1.25)
    return y


def test_a_jump_in_the_true_effects_curve_is_explained_and_a_wrong_effect_still_is_not():
    cands = CANDS + JUMPY
    pts = surrogate_points(PARAMS, cands, seeds=(0, 1, 2))
    sur = build_surrogate(KEYS, PARAMS, cands, [truth_jumpy(p["theta"], p["effect"] or None, p["strength"], p["seed"])
                                                for p in pts], seeds=(0, 1, 2))
    # the twin's strength lies on the profile grid (0 to 3.75 in steps of 1/16), so the refit
    # can sit at the truth and what is left is the surrogate's own miss
    assert 1.375 in sur.candidates["bridges"].grid()
    alpha, explained, withheld = 0.01, [], []
    for s in range(10):
        y = truth_jumpy(TRUE_THETA, "bridges", 1.375, 1000 + s)
        rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v,
                 "sd": REAL_SD[k]} for k, v in noisy_measurement(y, REAL_SD, np.random.default_rng(s)).items()]
        m = read_measured(pd.concat([pd.DataFrame(rows), range_rows(PARAMS, "seed")], ignore_index=True))
        d = diagnose(sur, m, CAL, alpha=alpha)
        top = d.ranking.iloc[0]
        assert top.effect == "bridges"
        # without the interpolation term the refit fails the gate in every case (the 6 sd miss
        # alone adds ~40 to a chi-square on 9 dof: p below 1e-4)
        assert stats.chi2.sf(top.refit_chi2, top.refit_dof) < alpha / 2
        # the term: the RMS of the interior leave-one-out errors, 2/3 JUMP on the discharge
        # (test above), over the 13 measured rows
        assert top.interpolation_rms_sd == pytest.approx(2 / 3 * JUMP / np.sqrt(13), rel=1e-6)
        assert top.gate_chi2 < top.refit_chi2
        explained.append(d.verdict)
        # withheld: "clumping" mimics the smooth part and ranks first, but its own interpolation
        # error is in the rebound, not in the discharge it misses: the gate keeps its teeth
        w = diagnose(sur, m, CAL, candidates=["cohesion", "visco", "drag", "typec", "clumping"], alpha=alpha)
        assert w.ranking.iloc[0].effect == "clumping" and w.ranking.iloc[0].score > 0
        withheld.append(w.verdict)
    # with the term (conservative) the gate fails a right answer at most about alpha / 2 of the
    # time: 2 or more in 10 then has probability < 0.2% (binomial)
    assert explained.count("explained by bridges") >= 9, explained
    assert withheld.count("unexplained") == 10, withheld


def test_twins_are_drawn_inside_the_simulated_strengths():
    # a drawn twin is interpolated, never extrapolated, and its range starts off the baseline
    from dem.effects import EFFECTS
    from dem.rigs.twin import DEFAULT_STRENGTHS, TWIN_RANGES

    for name, strengths in DEFAULT_STRENGTHS.items():
        if name == "rolling_type_c":  # a switch, drawn at its one value
            assert name not in TWIN_RANGES
            continue
        lo, hi = TWIN_RANGES[name]
        span = sorted([EFFECTS[name].off, *strengths])
        assert lo < hi and span[0] <= lo and hi <= span[-1] and EFFECTS[name].off not in (lo, hi), name


# --------------------------------------------------------------------------------------------
# the DEM noise along an effect's curve (a cohesive column stands in one seed, falls in the next)
# --------------------------------------------------------------------------------------------
def test_an_effect_curve_carries_its_own_dem_noise():
    # nodes 0 (off: the centre's sd 1), 1, 2, 3 with sds 2, 0.5, 3. Between two nodes the larger
    # of theirs, at a node the largest of it and its neighbours, beyond the last its interval's,
    # at off the centre's
    c = EffectCurve(0.0, np.array([0.0, 1.0, 2.0, 3.0]), np.zeros((4, 1)), np.array([[1.0], [2.0], [0.5], [3.0]]))
    assert [float(c.dem_sd(phi)[0]) for phi in (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)] == \
        [1.0, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0]
    # a node quieter than the centre is read as the centre (three seeds cannot tell 0.2 from 1)
    quiet = EffectCurve(0.0, np.array([0.0, 1.0, 2.0]), np.zeros((3, 1)), np.array([[1.0], [0.2], [0.3]]))
    assert [float(quiet.dem_sd(phi)[0]) for phi in (0.5, 1.0, 1.5, 2.5)] == [1.0] * 4
    assert EffectCurve(0.0, np.array([0.0, 1.0]), np.zeros((2, 1))).dem_sd(0.5) is None
    with pytest.raises(ValueError, match="noise_sd has shape"):
        EffectCurve(0.0, np.array([0.0, 1.0]), np.zeros((2, 1)), np.ones((2, 2)))
    # built from replicates: the centre reads 10, 11, 12 at seeds 0, 1, 2 and the effect 20, 25,
    # 30, so the node's change is the mean of the seeds' differences, (10 + 14 + 18) / 3 = 14,
    # and its sd the replicate sd of 20, 25, 30, 5 (exact arithmetic)
    keys, cands = ["aor.angle"], [Candidate("cohesion", 0.0, (1.0,))]
    pts = surrogate_points([], cands, seeds=(0, 1, 2))
    assert [(p["effect"], p["seed"]) for p in pts] == [("", 0), ("", 1), ("", 2)] + [("cohesion", s) for s in (0, 1, 2)]
    sur = build_surrogate(keys, [], cands, [{"aor.angle": v} for v in (10, 11, 12, 20, 25, 30)], seeds=(0, 1, 2))
    assert sur.effects["cohesion"].delta[1, 0] == pytest.approx(14.0)
    assert sur.dem_sd("cohesion", 1.0)[0] == pytest.approx(5.0) and sur.dem_sd()[0] == pytest.approx(1.0)
    assert sur.dem_sd("cohesion", 0.0)[0] == pytest.approx(1.0)
    # a seed the rig could not read is left out of its node: the mean of the others, and the
    # centre's sd where one reading is left
    gap = build_surrogate(keys, [], cands, [{"aor.angle": v} for v in (10, 11, 12, 20, np.nan, 30)], seeds=(0, 1, 2))
    assert gap.effects["cohesion"].delta[1, 0] == pytest.approx(14.0)  # (10 + 18) / 2
    assert gap.dem_sd("cohesion", 1.0)[0] == pytest.approx(np.std([20, 30], ddof=1))
    one = build_surrogate(keys, [], cands, [{"aor.angle": v} for v in (10, 11, 12, np.nan, 25, np.nan)], seeds=(0, 1, 2))
    assert one.effects["cohesion"].delta[1, 0] == pytest.approx(14.0) and one.dem_sd("cohesion", 1.0)[0] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="could not read aor.angle with cohesion at 1 in any seed"):
        build_surrogate(keys, [], cands, [{"aor.angle": v} for v in (10, 11, 12, np.nan, np.nan, np.nan)], seeds=(0, 1, 2))
    table = sur.to_frame().set_index("key")  # what `reposelab diagnose --surrogate-csv` writes
    assert table.loc["aor.angle", "cohesion=1"] == pytest.approx(14.0)
    assert table.loc["aor.angle", "cohesion=1 dem_sd"] == pytest.approx(5.0)
    assert table.loc["aor.angle", "dem_sd"] == pytest.approx(1.0)


# "column": a smooth signature that pins its strength (2 deg / unit on the incline, 30 kg/m3 /
# unit on the density, 3 deg / unit on the slow pile), and from strength 1.5 on a 40 deg jump of
# the angle of repose in every other seed: the pile stands as a column or falls into a heap.
COLUMN = Candidate("column", 0.0, (1.0, 2.0, 3.0))


def truth_column(theta, effect=None, s=0.0, seed=0):
    y = truth(theta, effect, s, seed)
    if effect == "column":
        y["incline.slide"] += 2.0 * s
        y["density.rho"] += 30.0 * s
        y["aor.slow"] += 3.0 * s
        y["aor.angle"] += 40.0 * (s >= 1.5 and seed % 2 == 0)
    return y


def test_a_bistable_response_is_read_with_the_effects_own_noise():
    cands = CANDS + [COLUMN]
    pts = surrogate_points(PARAMS, cands, seeds=(0, 1, 2))
    sur = build_surrogate(KEYS, PARAMS, cands, [truth_column(p["theta"], p["effect"] or None, p["strength"], p["seed"])
                                                for p in pts], seeds=(0, 1, 2))
    # seeds 0 and 2 stand at 2 and 3: the node's mean is +26.7 deg and its sd 40 / sqrt(3)
    i = KEYS.index("aor.angle")
    assert sur.dem_sd("column", 2.25)[i] == pytest.approx(40 / np.sqrt(3), rel=0.05)  # plus the heap's noise 0.7
    c = sur.effects["column"]
    deaf = dataclasses.replace(sur, effects={**sur.effects, "column": EffectCurve(c.off, c.strengths, c.delta)})
    calls, covered, deaf_calls = [], 0, []
    for s in range(10):  # twin seeds 1000..1009: half the twins' piles stand
        y = truth_column(TRUE_THETA, "column", 2.25, 1000 + s)
        rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v,
                 "sd": REAL_SD[k]} for k, v in noisy_measurement(y, REAL_SD, np.random.default_rng(s)).items()]
        m = read_measured(pd.concat([pd.DataFrame(rows), range_rows(PARAMS, "seed")], ignore_index=True))
        d = diagnose(sur, m, CAL)
        calls.append(called_label(d))
        if d.best == "column":
            r = d.ranking.set_index("effect").loc["column"]
            covered += r.strength_low <= 2.25 <= r.strength_high
        deaf_calls.append(called_label(diagnose(deaf, m, CAL)))
    assert calls.count("column") >= 9, calls
    assert covered >= 7, covered
    # read with the centre's noise (0.7 deg) every standing twin's 13 deg miss fails the refit
    # (a falling twin can hide its miss below strength 1.5, where the quadratic is still low)
    assert [c for s, c in enumerate(deaf_calls) if (1000 + s) % 2 == 0] == ["unexplained"] * 5, deaf_calls


# --------------------------------------------------------------------------------------------
# the linear part's own error, measured by validation runs over the calibration's region
# --------------------------------------------------------------------------------------------
def truth_switch(theta, effect=None, s=0.0, seed=0):
    """The silo flow switches from intermittent to steady as mu_s falls through 0.54: +-3 g/s
    over +-0.003, just below the centre 0.55 and its step to 0.60, where the switch is flat."""
    y = truth(theta, effect, s, seed)
    y["discharge.rate"] -= 3.0 * np.tanh((theta["mu_s"] - 0.54) / 0.003)
    return y


def test_validation_runs_measure_what_the_linear_part_misses():
    from doe.diagnosis import validation_thetas

    thetas = validation_thetas(PARAMS, 6)
    assert len(thetas) == 6 and validation_thetas(PARAMS, 6) == thetas  # fixed random numbers
    mu_r = sorted(t["mu_r"] for t in thetas)  # one per sixth of 0.03 +- 0.015 (Latin hypercube)
    assert all(0.015 + k * 0.005 <= m <= 0.015 + (k + 1) * 0.005 for k, m in enumerate(mu_r))
    pts = surrogate_points(PARAMS, CANDS, seeds=(0, 1, 2), validation=6)
    assert [p["seed"] for p in pts[-6:]] == [100, 101, 102, 103, 104, 105]
    results = [truth_switch(p["theta"], p["effect"] or None, p["strength"], p["seed"]) for p in pts]
    sur = build_surrogate(KEYS, PARAMS, CANDS, results, seeds=(0, 1, 2), validation=6)
    plain = build_surrogate(KEYS, PARAMS, CANDS, results[:-6], seeds=(0, 1, 2))
    # the switch's own departure from the line through the centre and its step, RMS over the
    # validation sets: what the discrepancy should read, up to the 0.3 g/s DEM noise the runs
    # carry (three centre seeds, so 10% covers it at a departure of several g/s)
    def switch(m):
        return -3.0 * np.tanh((m - 0.54) / 0.003)

    slope = (switch(0.60) - switch(0.55)) / 0.05
    departure = [switch(t["mu_s"]) - switch(0.55) - slope * (t["mu_s"] - 0.55) for t in thetas]
    assert sur.discrepancy_sd[KEYS.index("discharge.rate")] == pytest.approx(np.sqrt(np.mean(np.square(departure))),
                                                                            rel=0.1)
    assert sur.discrepancy_sd[KEYS.index("free_fall.time")] == 0.0  # no parameter moves it
    # atan(mu_s) bends by a few hundredths of a degree over the box: a tenth of its sd bounds it
    assert 0.0 < sur.discrepancy_sd[KEYS.index("incline.slide")] < 0.1 * REAL_SD["incline.slide"]
    assert np.all(plain.discrepancy_sd == 0.0)
    # null twins past the switch (mu_s 0.50-0.53: steady flow, 6 g/s above the line, where the
    # incline pins mu_s to about 0.01), the other parameters drawn as the blind benchmark draws them
    flagged = {"plain": 0, "validated": 0}
    rng = np.random.default_rng(7)
    for s in range(20):
        theta = {p.name: p.nominal + rng.uniform(-0.3, 0.3) * 0.5 * (p.measured_range[1] - p.measured_range[0])
                 for p in PARAMS} | {"mu_s": rng.uniform(0.50, 0.53)}
        y = noisy_measurement(truth_switch(theta, None, 0.0, 1000 + s), REAL_SD, np.random.default_rng(s))
        rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v,
                 "sd": REAL_SD[k]} for k, v in y.items()]
        m = read_measured(pd.concat([pd.DataFrame(rows), range_rows(PARAMS, "seed")], ignore_index=True))
        flagged["plain"] += diagnose(plain, m, CAL).gap_detected
        flagged["validated"] += diagnose(sur, m, CAL).gap_detected
    assert flagged["validated"] <= 1, flagged  # as the null test above: < 2% to fail by chance
    assert flagged["plain"] >= 15, flagged
    # and the wider variance does not hide an effect: air drag and the speed-dependent
    # restitution are still named in every one of 10 twins each
    for effect, strength in (("drag", 0.8), ("visco", 1.5)):
        calls = []
        for s in range(10):
            y = noisy_measurement(truth_switch(TRUE_THETA, effect, strength, 1000 + s), REAL_SD, np.random.default_rng(s))
            rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v,
                     "sd": REAL_SD[k]} for k, v in y.items()]
            m = read_measured(pd.concat([pd.DataFrame(rows), range_rows(PARAMS, "seed")], ignore_index=True))
            calls.append(called_label(diagnose(sur, m, CAL)))
        assert calls == [effect] * 10, calls


def test_noise_alone_does_not_buy_a_better_fit():
    # "jitter" changes no response's mean (seeds 0, 1, 2 read +10 s, -10 s, 0 on the pile angle)
    # and only widens its spread. Without the log-variance term in the deviance, widening the
    # variance of the angle rows always lowers their chi-square, so the profile would pick a
    # strength > 0; with it, a null twin's refit stays at the off value
    jitter = Candidate("jitter", 0.0, (1.0, 2.0))

    def truth_jitter(theta, effect=None, s=0.0, seed=0):
        y = truth(theta, effect, s, seed)
        if effect == "jitter":
            y["aor.angle"] += 10.0 * s * (1, -1, 0)[seed]
        return y

    pts = surrogate_points(PARAMS, CANDS + [jitter], seeds=(0, 1, 2))
    sur = build_surrogate(KEYS, PARAMS, CANDS + [jitter],
                          [truth_jitter(p["theta"], p["effect"] or None, p["strength"], p["seed"]) for p in pts],
                          seeds=(0, 1, 2))
    assert sur.effects["jitter"].delta[1:, KEYS.index("aor.angle")] == pytest.approx([0.0, 0.0], abs=1e-9)
    for s in range(10):
        d = diagnose(sur, measured(None, 0.0, s), CAL, candidates=["jitter"])
        row = d.ranking.set_index("effect").loc["jitter"]
        assert row.strength == 0.0 and row.score < 0, row


def test_the_gap_gate_rests_on_the_baseline_alone_so_null_cases_need_no_library(surrogate):
    """`reposelab bench diagnose --kinds null --effects none` measures the false-positive rate on
    a surrogate without effect signatures; that is the same rate only if the gate never reads them."""
    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2))
    bare = build_surrogate(KEYS, PARAMS, [], [truth(p["theta"], None, 0.0, p["seed"]) for p in pts], seeds=(0, 1, 2))
    assert len(pts) == 3 + len(PARAMS)  # centre replicates and one step a parameter: no effect run
    flagged = 0
    for effect, strength, seed in [(None, 0.0, s) for s in range(6)] + [("cohesion", 2.0, 0), ("visco", 1.5, 1)]:
        m = measured(effect, strength, seed)
        full, alone = diagnose(surrogate, m, CAL), diagnose(bare, m, CAL)
        assert alone.gate == pytest.approx(full.gate)
        if alone.gap_detected:  # a gap with nothing to explain it
            flagged += 1
            assert called_label(alone) == "unexplained"
    assert flagged >= 2  # the two effect cases open a gap: the comparison covered a flagged gate


def test_a_candidates_profile_stops_at_what_its_parameter_can_take():
    # a cluster modulus factor simulated down to 0.1 from 1: 1.25 x that reach would be -0.125
    soft = Candidate("soft", 1.0, (0.3, 0.1), bounds=(1e-3, 1.0))
    assert soft.grid()[0] == 1.0 and soft.grid()[-1] == 1e-3
    assert Candidate("soft", 1.0, (0.3, 0.1)).grid()[-1] == pytest.approx(-0.125)  # unbounded: the old reach
    assert Candidate("cohesion", 0.0, (1.0, 2.0), bounds=(0.0, 10.0)).grid()[-1] == 2.5  # inside: unchanged


def test_replicated_steps_average_each_seeds_difference_into_the_sensitivity():
    # a chaotic pile: every run has its own noise, whatever its seed shares with the centre's
    def run(p):
        rng = np.random.default_rng([p["seed"], int(1e6 * sum(p["theta"].values()))])
        return {"aor.angle": 8 + 150 * p["theta"]["mu_r"] + rng.normal(0, 2.0)}

    params = PARAMS[1:2]  # mu_r, stepped by 0.01: 1.5 deg, less than one run's noise
    one = surrogate_points(params, [], seeds=(0, 1, 2))
    three = surrogate_points(params, [], seeds=(0, 1, 2), step_seeds=3)
    assert len(three) == len(one) + 2 and [p["seed"] for p in three[3:]] == [0, 1, 2]
    y = [run(p)["aor.angle"] for p in three]
    sur = build_surrogate(["aor.angle"], params, [], [run(p) for p in three], seeds=(0, 1, 2), step_seeds=3)
    assert sur.J[0, 0] == pytest.approx(np.mean([y[3 + k] - y[k] for k in range(3)]) / 0.01)
    assert build_surrogate(["aor.angle"], params, [], [run(p) for p in one], seeds=(0, 1, 2)).J[0, 0] == \
        pytest.approx((y[3] - y[0]) / 0.01)  # one step: the seed-0 pair alone, as before
    with pytest.raises(ValueError, match="step_seeds = 4"):
        surrogate_points(params, [], seeds=(0, 1, 2), step_seeds=4)


# --------------------------------------------------------------------------------------------
# sensitivities from a design (design_runs): for a rig whose one-run noise swamps a step
# --------------------------------------------------------------------------------------------
def linear_pile(p, sd=2.0):
    """A chaotic pile: linear in every parameter, each run with noise of its own whatever its seed."""
    t = p["theta"]
    rng = np.random.default_rng([p["seed"], int(1e6 * sum(t.values()))])
    return {"aor.angle": 8 + 20 * t["mu_s"] + 150 * t["mu_r"] - 30 * t["e"] + rng.normal(0, sd),
            "incline.slide": 2.0 * t["mu_s"], "aor.bent": 40 * (t["mu_s"] - 0.6) * (t["e"] - 0.43) / 0.0024}


def test_a_design_puts_each_parameter_at_the_ends_of_its_measured_range():
    from doe.diagnosis import DESIGN_SEED, design_thetas

    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=8)
    assert len(pts) == 3 + 8 and [p["seed"] for p in pts[3:]] == [DESIGN_SEED + i for i in range(8)]
    thetas = design_thetas(PARAMS, 8)
    for p in PARAMS:
        values = sorted(t[p.name] for t in thetas)
        assert values == [p.measured_range[0]] * 4 + [p.measured_range[1]] * 4  # balanced, exact ends
    no_range = [Parameter("k", 2.0, 0.5)]
    assert sorted(t["k"] for t in design_thetas(no_range, 8)) == [1.5] * 4 + [2.5] * 4  # nominal +- step


def test_a_design_recovers_a_plane_exactly_and_reads_what_a_plane_misses():
    keys = ["aor.angle", "incline.slide", "aor.bent"]
    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=12)
    sur = build_surrogate(keys, PARAMS, [], [linear_pile(p, sd=0.0) for p in pts], seeds=(0, 1, 2), design_runs=12)
    assert sur.J[0] == pytest.approx([20.0, 150.0, -30.0], rel=1e-9)
    assert sur.J[1] == pytest.approx([2.0, 0.0, 0.0], abs=1e-9)
    assert sur.y0[0] == pytest.approx(8 + 20 * 0.55 + 150 * 0.03 - 30 * 0.45, rel=1e-12)  # the centre itself
    assert sur.discrepancy_sd[:2] == pytest.approx([0.0, 0.0], abs=1e-9) and sur.J_se[:2].max() < 1e-9
    assert np.abs(sur.fit_cov(np.array([0.9, 0.2, 0.3]))[:2, :2]).max() < 1e-12  # nothing to err: no fit error
    # an interaction of mu_s and e: no plane follows it over the box, and the lack of fit says so
    assert sur.discrepancy_sd[2] > 1.0 and sur.J_se[2].min() > 0.0
    assert {"se d/d mu_r"} <= set(sur.to_frame().columns)


def test_a_designs_sensitivities_carry_the_noise_of_all_its_runs_not_of_one_step():
    # 300 draws of a 2-deg-noise pile: the spread of d angle / d mu_r against least-squares
    # theory, sigma^2 [(A'A)^-1]_jj with A the centre's and the design's runs; the spread of a
    # sample sd of 300 draws is 4% (1/sqrt(2 n)), so 12% is three of them
    from doe.diagnosis import design_thetas

    sd = 2.0
    X = np.array([[p.nominal for p in PARAMS]] * 3 + [[t[p.name] for p in PARAMS] for t in design_thetas(PARAMS, 12)])
    A = np.hstack([np.ones((len(X), 1)), X - X[0]])
    theory = sd * np.sqrt(np.linalg.inv(A.T @ A)[2, 2])
    design, steps, se = [], [], []
    for draw in range(300):
        def run(p):
            return linear_pile({**p, "seed": p["seed"] + 1000 * draw}, sd)

        pd_ = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=12)
        sur = build_surrogate(["aor.angle"], PARAMS, [], [run(p) for p in pd_], seeds=(0, 1, 2), design_runs=12)
        design.append(sur.J[0, 1])
        se.append(sur.J_se[0, 1])
        ps = surrogate_points(PARAMS, [], seeds=(0, 1, 2))
        steps.append(build_surrogate(["aor.angle"], PARAMS, [], [run(p) for p in ps], seeds=(0, 1, 2)).J[0, 1])
    assert np.mean(design) == pytest.approx(150.0, abs=3 * theory / np.sqrt(300))  # unbiased
    assert np.std(design, ddof=1) == pytest.approx(theory, rel=0.12)
    assert np.sqrt(np.mean(np.square(se))) == pytest.approx(theory, rel=0.12)  # its own error says so
    # one step of 0.01 against its centre seed, independent noise: sd sqrt(2) sigma / 0.01 = 283
    assert np.std(steps, ddof=1) == pytest.approx(np.sqrt(2) * sd / 0.01, rel=0.12)
    assert np.std(steps, ddof=1) > 10 * theory


def test_a_design_refuses_what_it_cannot_fit_and_fits_around_a_missed_reading():
    with pytest.raises(ValueError, match=r"design_runs = 10: .*\[8, 12, 16, 20, 24\]"):
        surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=10)
    with pytest.raises(ValueError, match="step_seeds = 2 has nothing to replicate"):
        surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=8, step_seeds=2)
    many = [Parameter(f"p{i}", 1.0, 0.1, (0.5, 1.5)) for i in range(8)]
    with pytest.raises(ValueError, match=r"holds 8 parameters: \[12, 16, 20, 24\]"):
        surrogate_points(many, [], seeds=(0, 1), design_runs=8)
    keys = ["aor.angle", "incline.slide", "aor.bent"]
    pts = surrogate_points(PARAMS, [], seeds=(0, 1, 2), design_runs=12)
    results = [linear_pile(p, sd=0.0) for p in pts]
    results[5] = {**results[5], "incline.slide": float("nan")}  # one run's incline missed its onset
    sur = build_surrogate(keys, PARAMS, [], results, seeds=(0, 1, 2), design_runs=12)
    assert sur.J[1] == pytest.approx([2.0, 0.0, 0.0], abs=1e-9)
    for r in results[3:14]:
        r["incline.slide"] = float("nan")  # 4 of 15 read: 4 coefficients leave no error
    with pytest.raises(ValueError, match="read incline.slide in 4 of 15"):
        build_surrogate(keys, PARAMS, [], results, seeds=(0, 1, 2), design_runs=12)


def test_the_gate_counts_a_designs_fit_error_and_one_piles_shared_noise():
    # A plane read by a 12-run design with 8 centre replicates, 0.5 sd of DEM noise a response,
    # and a material 4 steps of mu_r beyond the design's box: there the fitted centre and slopes
    # err by about as much as the noise itself (the leverage of an extrapolation). The calibration
    # reads the angle and the slide; the gate holds out a second reading of the angle's pile
    # (correlation 0.8 in every run and in the lab's pile: its noise and its fit error partly
    # cancel the error the angle puts into theta) and a response with noise of its own. Over
    # 2,000 draws of design and measurement the gate's covariance must be the held-out residuals'
    # own. The truth is a plane, so the discrepancy is set to its true 0 (its floor at 0 biases it
    # up, a separate and conservative matter). Tolerance 12%: three standard errors of a
    # 2,000-draw variance (9.5%) and the plug-in estimates' own bias, +2 to +4% at 8,000 draws
    # (results/gate-covariance-2026-12-24/gate_covariance_mc.py, the figures quoted below).
    from doe.diagnosis import Problem, held_out_covariance

    params = [Parameter("mu_s", 0.55, 0.05), Parameter("mu_r", 0.03, 0.02)]
    keys = ["aor.angle", "incline.slide", "aor.slow", "discharge.rate"]
    seeds, sd, rho, lab_sd = tuple(range(8)), 0.5, 0.8, 0.5
    true = {"mu_s": 0.60, "mu_r": 0.11}

    def mean(t):
        return np.array([8 + 20 * t["mu_s"] + 150 * t["mu_r"], 30 * t["mu_s"],
                         14 + 25 * t["mu_s"] + 200 * t["mu_r"], 30 - 10 * t["mu_s"] - 60 * t["mu_r"]])

    def run(t, rng):
        n = rng.normal(0, 1, 4)
        return dict(zip(keys, mean(t) + sd * np.array([n[0], n[1], rho * n[0] + np.sqrt(1 - rho**2) * n[2], n[3]])))

    pts = surrogate_points(params, [], seeds=seeds, design_runs=12)
    variants = {"full": ([], []), "own piles": ([], []), "steps": ([], [])}
    for draw in range(2000):
        rng = np.random.default_rng(draw)
        sur = build_surrogate(keys, params, [], [run(p["theta"], rng) for p in pts], seeds=seeds, design_runs=12)
        sur = dataclasses.replace(sur, discrepancy_sd=np.zeros(len(keys)))
        assert sur.piles == ["aor", "incline", "aor", "discharge"]  # by default a test is one pile
        lab = np.array(list(run(true, rng).values())) + rng.normal(0, lab_sd, 4)  # a pile's readings, by hand
        m = read_measured(pd.DataFrame([{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1],
                                         "value": v, "sd": lab_sd} for k, v in zip(keys, lab)]))
        for name, s in (("full", sur), ("own piles", dataclasses.replace(sur, piles=list(keys))),
                        ("steps", dataclasses.replace(sur, design_map=None, design_cov=None))):
            prob = Problem(s, m, ["aor.angle", "incline"])
            fit = prob.fit(prob.is_cal)
            held = ~prob.is_cal
            variants[name][0].append(prob.y[held] - s.predict(fit.theta)[prob.rows][held])
            variants[name][1].append(held_out_covariance(prob, fit))

    def emp_model_chi2(name):
        r, V = variants[name]
        return (np.cov(np.array(r).T), np.mean(V, axis=0), np.mean([x @ np.linalg.solve(c, x) for x, c in zip(r, V)]))

    emp, model, chi2 = emp_model_chi2("full")
    assert np.diag(model) == pytest.approx(np.diag(emp), rel=0.12)
    # 2 held-out dof: three standard errors of a 2,000-draw mean of chi2(2), and the plug-in's
    # bias (the mean was 2.02 at 8,000 draws)
    assert chi2 == pytest.approx(2.0, abs=3 * np.sqrt(2 * 2 / 2000) + 0.05)
    # each pile read alone: the shared noise that cancels is not counted, and the second reading's
    # variance is overstated by half (8,000 draws: 1.66 against 1.10): a conservative gate
    emp, model, chi2 = emp_model_chi2("own piles")
    assert model[0, 0] > 1.3 * emp[0, 0] and chi2 < 1.85
    # without the fit error (steps' bookkeeping on a design's surrogate) the gate is overconfident:
    # the independent response's variance is 41% short, and the statistic's mean 2.66, not 2
    emp, model, chi2 = emp_model_chi2("steps")
    assert model[1, 1] < 0.75 * emp[1, 1] and chi2 > 2.4


class BatteryFailingAtSeed:
    """The synthetic battery, except that the run with `seed` is refused as a rig refuses bad input;
    counts its calls (in this process)."""

    def __init__(self, seed):
        self.seed, self.calls = seed, 0

    def __call__(self, p):
        self.calls += 1
        if p["seed"] == self.seed:
            raise ValueError("the particles need 440 mm above 2 mm but the fill region ends at 430 mm")
        return truth(p["theta"], p["effect"] or None, p["strength"], p["seed"])


@pytest.mark.parametrize("executor", [SerialExecutor, lambda: ProcessExecutor(max_workers=2)],
                         ids=["serial", "processes"])
def test_a_failed_battery_run_keeps_the_others_and_says_so(tmp_path, executor):
    points = [point(TRUE_THETA, s) for s in range(1, 7)]
    with RunStore(tmp_path / "store.sqlite") as store:
        with pytest.raises(ValueError, match="440 mm") as raised:
            evaluate(points, BatteryFailingAtSeed(3), store, "battery", executor())
        # the runs that finished before and after the failed one (in any order) are all stored
        assert store.count() == 5
        assert raised.value.__notes__ == ["battery: run 3 of 6 failed; 5 finished and are stored in the run "
                                          "store: a rerun reuses them"]
        again = BatteryFailingAtSeed(None)
        out = evaluate(points, again, store, "battery", SerialExecutor())
        assert again.calls == 1 and store.count() == 6
        assert out[0] == truth(TRUE_THETA, seed=1)


class SlowBattery:
    """The synthetic battery, each run taking a few milliseconds."""

    def __call__(self, p):
        time.sleep(0.005)
        return truth(p["theta"], p["effect"] or None, p["strength"], p["seed"])


def test_each_stored_battery_run_carries_its_own_start_and_finish(tmp_path):
    # (they were stamped with the batch's start, so every run of a batch seemed to start at once)
    points = [point(TRUE_THETA, s) for s in range(1, 5)]
    with RunStore(tmp_path / "store.sqlite") as store:
        evaluate(points, SlowBattery(), store, "battery", SerialExecutor())
        runs = store.runs("battery").sort_values("started_at")
    started, finished = list(runs["started_at"]), list(runs["finished_at"])
    assert len(set(started)) == 4
    assert all(s < f for s, f in zip(started, finished))
    assert all(f <= s for f, s in zip(finished[:-1], started[1:]))  # one after another, serially
