"""How well one DEM pile per finite-difference step measures the cluster pile's sensitivities:
the diagnosis' steps (each one pile at seed 0, against the seed-0 centre pile: common random
numbers) against the cluster calibration's Plackett-Burman screening (12 piles over the whole
measured ranges, results/cluster/tables/screening_effects.csv: the same chord reading of the
same 1,000-cluster rig, without the early ends), in degrees per unit of each parameter.

usage: python jacobian_vs_screening.py STORE.sqlite (a store with replicated steps, `--step-seeds`,
also gives each step's mean over the seeds it has)"""
import sys

import numpy as np
import pandas as pd

from doe.runstore import RunStore
from dem.rigs.twin import component_parameters

KEY = "angle_of_repose.paper_angle_deg"
LETTERS = dict(zip("ABCDEF", ["cluster-cluster.static_friction", "cluster-cluster.rolling_friction",
                              "cluster-cluster.restitution", "cluster-steel.static_friction",
                              "cluster-steel.rolling_friction", "cluster-steel.restitution"]))

with RunStore(sys.argv[1]) as store:
    runs = store.runs()
params = component_parameters("cluster")
nominal = {p.name: p.nominal for p in params}
clean = runs[[c for c in runs.columns if c.startswith("effect:")]].isna().all(axis=1) if any(
    c.startswith("effect:") for c in runs.columns) else pd.Series(True, index=runs.index)
at_centre = clean & np.all([np.isclose(runs[k], v) for k, v in nominal.items()], axis=0)
centre = runs[at_centre].set_index("seed")[KEY]
sd = float(centre.std(ddof=1))
print(f"centre piles (seeds {list(centre.index)}): {', '.join(f'{v:.2f}' for v in centre)} deg; "
      f"mean {centre.mean():.2f}, sd {sd:.2f} deg")
screening = pd.read_csv("results/cluster/tables/screening_effects.csv").set_index("term")
factors = pd.read_csv("results/cluster/tables/factors.csv").set_index("name")
print("parameter | step | pile at the step (seed 0) | FD vs seed-0 centre, deg/unit | FD vs centre mean | "
      "FD over the step seeds stored (--step-seeds), deg/unit | screening, deg/unit (t) | one-step noise sd, deg/unit")
for letter, name in LETTERS.items():
    p = next(q for q in params if q.name == name)
    moved = runs[clean & np.isclose(runs[name], p.nominal + p.step) & (runs.seed == 0)]
    y = float(moved[KEY].iloc[0])
    coef = float(screening.loc[letter, "coefficient"])  # per coded unit: half the range
    per_unit = coef / (0.5 * (factors.loc[letter, "high"] - factors.loc[letter, "low"]))
    noise = sd * np.sqrt(2.0) / p.step  # one pile against one pile, each with the centre's sd
    steps = runs[clean & np.isclose(runs[name], p.nominal + p.step)].set_index("seed")[KEY]
    diffs = [(steps.loc[k] - centre.loc[k]) / p.step for k in steps.index if k in centre.index]
    replicated = f"{np.mean(diffs):.1f} (seeds {sorted(int(k) for k in steps.index)})"
    print(f"{name} | {p.step:g} | {y:.2f} | {(y - centre.loc[0]) / p.step:.1f} | {(y - centre.mean()) / p.step:.1f} | "
          f"{replicated} | {per_unit:.1f} ({screening.loc[letter, 't']:.2f}) | {noise:.1f}")
