"""The gap-diagnosis statistics (doe/diagnosis.py) on a synthetic battery whose truth is known:
linear-plus-quadratic responses with replicate noise, so each check is exact bookkeeping of the
method, not of DEM. (The DEM battery is tested in tests/test_gap_dem.py.)

Bounds: with the gate at alpha = 0.01 a correctly specified null case is flagged with
probability about 0.01, so 2 or more false positives in 20 null cases has probability < 2%
(binomial); identification counts are asserted where the effect moves some held-out response
by >= 4 measurement sd, the issue's regime.
"""
import numpy as np
import pandas as pd
import pytest

from doe.diagnosis import (Candidate, Parameter, build_surrogate, called_label, diagnose, noisy_measurement,
                           range_rows, read_measured, surrogate_points)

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
