"""Why a null twin fails the held-out gate with no large marginal z: the held-out chi-square
r' V^-1 r split over the eigenvectors of V (V = J cov J' + diag(variance)), largest share first.
usage: python gate_anatomy.py STORE.sqlite DRAW_SEED CASE_SEED [CASES]"""
import sys
import numpy as np
import pandas as pd
from app.gap import GapLab, draw_cases
from dem.rigs.twin import twin_measurement
from doe.diagnosis import Problem, read_measured
from doe.runstore import RunStore, run_key

store, draw, case_seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
n_cases = int(sys.argv[4]) if len(sys.argv) > 4 else 200
lab = GapLab(store=store, effects=())
sur = lab.surrogate()
case = next(c for c in draw_cases(lab, n_cases, draw, kinds=("null",)) if c["seed"] == case_seed)
from app.gap import _TwinJob
job = _TwinJob(lab.sim, case["effects"], case["theta"], 1000 + case["seed"])
with RunStore(store) as rs:
    clean = rs.get(run_key("twin/" + lab.stage, job.inputs(), job.dem_seed))
twin = twin_measurement(lab.sim, case["effects"], case["seed"], case["theta"], clean=clean)
measured = lab.with_ranges(read_measured(pd.DataFrame(twin.measured), lab.component))
prob = Problem(sur, measured, lab.calibration_tests)
fit = prob.fit(prob.is_cal)
held = ~prob.is_cal
J, offset = prob._design(fit.effect, fit.strength)
r = prob.y[held] - offset[held] - J[held] @ (fit.theta - sur.theta0)
V = J[held] @ fit.cov @ J[held].T + np.diag(prob.var[held])
w, U = np.linalg.eigh(V)
c = (U.T @ r) ** 2 / w
keys = np.array(measured["key"])[held]
print(f"case {case_seed}: held-out chi2 {c.sum():.1f} on {held.sum()} rows; marginal z max "
      f"{np.max(np.abs(r / np.sqrt(np.diag(V)))):.2f}")
for i in np.argsort(-c)[:4]:
    top = np.argsort(-np.abs(U[:, i]))[:4]
    print(f"  eigenvalue {w[i]:.3g} (sd {np.sqrt(w[i]):.3g}), chi2 share {c[i]:.1f}: "
          + ", ".join(f"{keys[j]} {U[j, i]:+.2f} (r {r[j]:+.3g}, sd {np.sqrt(V[j, j]):.3g})" for j in top))
