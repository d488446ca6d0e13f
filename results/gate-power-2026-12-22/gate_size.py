"""Why the gap gate is conservative under protocol 3: its false-positive rate predicted by the
surrogate's own model (doe.power.GatePower), taken apart.

    python gate_size.py STORE

STORE: a copy of results/nulls-p3-2026-12-22/bench-diagnose-p3.sqlite (the protocol-3 surrogate).
Measured table: every battery response once with its real sd, plus the measured ranges.
"""
import sys

import numpy as np
import pandas as pd

from app.gap import GapLab
from doe.power import GatePower

lab = GapLab(store=sys.argv[1], effects=())
sur = lab.surrogate()
rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".", 1)[1], "value": 0.0, "sd": sd}
        for k, sd in lab.sim.real_sd().items()]
measured, calibration = lab._prepared(pd.DataFrame(rows))
N = 20000
print(f"alpha {lab.alpha}; {N} draws each (binomial sd at 0.01: {np.sqrt(0.01 * 0.99 / N):.4f})")

lab_only = measured[measured["test"] != "measured_range"]
g0 = GatePower(sur, lab_only, calibration, n_draws=N)
print(f"1. every row a fresh draw, no measured ranges: false-positive rate {g0({})['power']:.4f}")
g = GatePower(sur, measured, calibration, n_draws=N)
print(f"2. with the measured ranges as fixed data, material at the centre: {g({})['power']:.4f}")
r_cal, r_held = g.maps.residuals(g.deviations({}))
chi_h = np.einsum("...i,ij,...j->...", r_held, g.maps.V_inv, r_held)
print(f"   held-out chi-square: mean {chi_h.mean():.2f} against its {g.maps.n_held} degrees of freedom")
print(f"   calibration chi-square: mean {(r_cal ** 2).sum(1).mean():.3f} against its {g.maps.dof_cal:.3f} "
      "(n less the hat trace; the weak prior makes the expectation smaller)")

rng = np.random.default_rng(0)
gs = GatePower(sur, measured, calibration, n_draws=2000)
for label, frac in [("3. the blind benchmark's parameters (nominal +- 0.3 half-width, as draw_cases)", 0.3),
                    ("4. parameters uniform over the whole measured ranges", None)]:
    p = []
    for _ in range(200):
        theta = {}
        for q in lab.parameters():
            lo, hi = q.measured_range if q.measured_range else (q.nominal - q.step, q.nominal + q.step)
            half = 0.5 * (hi - lo)
            theta[q.name] = (float(np.clip(q.nominal + rng.uniform(-frac, frac) * half, lo, hi)) if frac
                             else float(rng.uniform(lo, hi)))
        p.append(gs({}, theta)["power"])
    print(f"{label}: mean {np.mean(p):.4f} over 200 parameter sets x 2000 draws (sets {min(p):.4f}-{max(p):.4f})")
