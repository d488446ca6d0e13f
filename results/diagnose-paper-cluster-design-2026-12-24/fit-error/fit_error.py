"""The design surrogate's own fit error (Surrogate.fit_cov) on the angle, at the centre, at the
favourable corner of the measured ranges and at the diagnosis' calibrated point, from the stored
runs (nothing is simulated).

usage: PYTHONPATH=. python results/diagnose-paper-cluster-design-2026-12-24/fit-error/fit_error.py STORE DIAGNOSIS.json
(STORE: a copy of ../store.sqlite; output: fit-error.txt)"""
import json
import sys

import numpy as np
import pandas as pd

from app.gap import GapLab

KEY = "angle_of_repose.paper_angle_deg"
lab = GapLab("cluster", size="real", effects=("soft_clusters", "air_drag"), strengths={"air_drag": (1.25,)},
             store=sys.argv[1])
sur = lab.surrogate()
i = sur.keys.index(KEY)
theta0 = sur.theta0
refit = pd.DataFrame(json.load(open(sys.argv[2]))["parameters"]).set_index("parameter")["baseline"]
corner = np.array([p.measured_range[1] if j > 0 else p.measured_range[0] for p, j in zip(sur.parameters, sur.J[i])])
for name, theta in (("centre", theta0), ("favourable corner", corner),
                    ("calibrated point", np.array([refit[p.name] for p in sur.parameters]))):
    y = sur.predict(theta)[i]
    print(f"{name}: plane {y:.2f} deg, fit error sd {np.sqrt(sur.fit_cov(theta)[i, i]):.2f} deg, "
          f"lack of fit sd {sur.discrepancy_sd[i]:.2f}, DEM sd {sur.noise_sd[i]:.2f}")
    print("   " + ", ".join(f"{p.name} {v:.4g} (nominal {p.nominal:g}, range {p.measured_range})"
                           for p, v in zip(sur.parameters, theta) if p.measured_range and v != p.nominal))
