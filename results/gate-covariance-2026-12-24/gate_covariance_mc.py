"""The synthetic check of tests/test_doe_diagnosis.py::test_the_gate_counts_a_designs_fit_error_and_one_piles_shared_noise
at more draws: the held-out residuals' empirical covariance against the gate's (held_out_covariance) and
the mean held-out chi2, for the full model, each pile read alone, and the steps' bookkeeping.
usage: PYTHONPATH=. python results/gate-covariance-2026-12-24/gate_covariance_mc.py DRAWS (output: mc-8000.txt)"""
import numpy as np, pandas as pd, dataclasses, sys
from doe.diagnosis import Parameter, Problem, build_surrogate, surrogate_points, read_measured, held_out_covariance
params = [Parameter("mu_s", 0.55, 0.05), Parameter("mu_r", 0.03, 0.02)]
keys = ["aor.angle", "incline.slide", "aor.slow", "discharge.rate"]
seeds, sd, rho, lab_sd = tuple(range(8)), 0.5, 0.8, 0.5
true = {"mu_s": 0.60, "mu_r": 0.11}
def mean(t):
    return np.array([8 + 20 * t["mu_s"] + 150 * t["mu_r"], 30 * t["mu_s"], 14 + 25 * t["mu_s"] + 200 * t["mu_r"], 30 - 10 * t["mu_s"] - 60 * t["mu_r"]])
def run(t, rng):
    n = rng.normal(0, 1, 4)
    return dict(zip(keys, mean(t) + sd * np.array([n[0], n[1], rho * n[0] + np.sqrt(1 - rho**2) * n[2], n[3]])))
pts = surrogate_points(params, [], seeds=seeds, design_runs=12)
N=int(sys.argv[1]); out={k:([],[]) for k in ("full","own piles","steps")}
for draw in range(N):
    rng = np.random.default_rng(draw)
    sur = build_surrogate(keys, params, [], [run(p["theta"], rng) for p in pts], seeds=seeds, design_runs=12)
    sur = dataclasses.replace(sur, discrepancy_sd=np.zeros(len(keys)))
    lab = np.array(list(run(true, rng).values())) + rng.normal(0, lab_sd, 4)
    m = read_measured(pd.DataFrame([{"test": k.split(".")[0], "component": "seed", "response": k.split(".")[1], "value": v, "sd": lab_sd} for k, v in zip(keys, lab)]))
    for name, s in (("full", sur), ("own piles", dataclasses.replace(sur, piles=list(keys))), ("steps", dataclasses.replace(sur, design_map=None, design_cov=None))):
        prob = Problem(s, m, ["aor.angle", "incline"]); fit = prob.fit(prob.is_cal); held = ~prob.is_cal
        out[name][0].append(prob.y[held] - s.predict(fit.theta)[prob.rows][held]); out[name][1].append(held_out_covariance(prob, fit))
for name,(r,V) in out.items():
    emp=np.cov(np.array(r).T); chi=[x @ np.linalg.solve(c, x) for x, c in zip(r, V)]
    print(name, "emp diag", np.diag(emp).round(3), "V diag", np.diag(np.mean(V,0)).round(3), "emp off", emp[0,1].round(3), "V off", np.mean(V,0)[0,1].round(3), "chi2 mean", round(np.mean(chi),3))
