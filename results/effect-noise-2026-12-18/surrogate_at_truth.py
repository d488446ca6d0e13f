"""How well the surrogate predicts each twin at the twin's true parameters and effect strength
(no diagnosis): z = (clean DEM twin - surrogate) / sqrt(real sd^2 + DEM sd^2), per response, over
the single-effect and null twins of a blind benchmark. A calibrated model gives median |z| about
0.67 (less where the real sd dominates a deterministic response). No DEM runs: everything is
read from the run store.

Usage: python results/effect-noise-2026-12-18/surrogate_at_truth.py SEED
(needs runs/bench-diagnose-v4.sqlite with `reposelab bench diagnose --cases 40 --workers 2
--store runs/bench-diagnose-v4.sqlite --seed SEED` done)."""
import sys

import numpy as np
import pandas as pd

from app.gap import GapLab, _TwinJob, draw_cases
from doe.runstore import RunStore, run_key

pd.set_option("display.width", 250)
seed = int(sys.argv[1]) if len(sys.argv) > 1 else 2
lab = GapLab(store="runs/bench-diagnose-v4.sqlite")
sur = lab.surrogate()
real = lab.sim.real_sd()
store = RunStore(lab.store)
names = [p.name for p in sur.parameters]
rows = []
for case in draw_cases(lab, 40, seed=seed):
    if len(case["effects"]) > 1:
        continue
    job = _TwinJob(lab.sim, case["effects"], case["theta"], 1000 + case["seed"])
    clean = store.get(run_key("twin/" + lab.stage, job.inputs(), job.dem_seed))
    theta = np.array([case["theta"][n] for n in names])
    (effect, strength), = case["effects"].items() if case["effects"] else ((None, None),)
    pred = sur.predict(theta, effect, strength)
    sd = sur.dem_sd(effect, strength)
    rows.append({"case": case["seed"], "effect": effect or "none",
                 **{k: (clean[k] - pred[i]) / np.hypot(real[k], sd[i]) for i, k in enumerate(sur.keys)}})
z = pd.DataFrame(rows).set_index(["case", "effect"])
print(f"{len(z)} twins (single effect or null), --seed {seed}")
print(pd.DataFrame({"median |z|": z.abs().median(), "cases |z| > 3": (z.abs() > 3).sum()}).round(2)
      .sort_values("median |z|").to_string())
print(z[["discharge.rate_6d_g_s", "discharge.rate_9d_g_s"]].round(1).T.to_string())
