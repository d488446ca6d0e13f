"""From the design fit (--surrogate-csv of the 12-run design): the highest pile the plane reaches
inside the measured ranges (every parameter at its favourable end), and the plane at the
diagnosis' calibrated point, each with the fit's own standard error x' (A'A)^-1 x s^2 (A: the
three centre piles and the twelve design piles; s^2 recovered from the slopes' standard errors).

usage: python corner_and_refit.py SURROGATE_DESIGN.csv DIAGNOSIS.json"""
import json
import sys

import numpy as np
import pandas as pd

from app.gap import parameters
from doe.diagnosis import design_thetas

KEY = "angle_of_repose.paper_angle_deg"
row = pd.read_csv(sys.argv[1]).set_index("key").loc[KEY]
refit = pd.DataFrame(json.load(open(sys.argv[2]))["parameters"]).set_index("parameter")["baseline"]
params = parameters("cluster")
theta0 = np.array([p.nominal for p in params])
J = np.array([row[f"d/d {p.name}"] for p in params])
X = np.vstack([np.zeros((3, len(params))),
               np.array([[t[p.name] for p in params] for t in design_thetas(params, 12)]) - theta0])
A = np.hstack([np.ones((len(X), 1)), X])
inv = np.linalg.inv(A.T @ A)
s2 = float(row[f"se d/d {params[1].name}"]) ** 2 / inv[2, 2]


def plane(theta):
    x = np.r_[1.0, theta - theta0]
    return float(row["centre"] + J @ (theta - theta0)), float(np.sqrt(x @ inv @ x * s2))


corner = np.array([p.measured_range[1] if j > 0 else p.measured_range[0] for p, j in zip(params, J)])
print(f"residual sd of the fit: {np.sqrt(s2):.2f} deg on {len(A) - A.shape[1]} dof")
print("favourable corner: " + ", ".join(f"{p.name} {v:g}" for p, v in zip(params, corner)))
y, se = plane(corner)
print(f"  plane there: {y:.2f} +- {se:.2f} deg (measured 30.93)")
th = np.array([refit[p.name] for p in params])
y, se = plane(th)
print("calibrated point: " + ", ".join(f"{p.name} {v:.4f}" for p, v in zip(params, th)))
print(f"  plane there: {y:.2f} +- {se:.2f} deg")
