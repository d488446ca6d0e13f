"""The cluster pile's sensitivities three ways, in degrees per unit of each parameter:
the diagnosis' design fit (--design-runs 12: a 12-run Plackett-Burman design over the measured
ranges plus the three centre piles, from `--surrogate-csv`), the earlier one-step finite
differences (results/diagnose-paper-cluster-2026-12-22/surrogate.csv), and the cluster
calibration's own Plackett-Burman screening (results/cluster/tables/screening_effects.csv: the
same design points and chord reading, without the battery's early ends). Each with its
standard error where it has one: the screening's is its coefficient over its t.

usage: python design_vs_screening.py SURROGATE_DESIGN.csv"""
import sys

import pandas as pd

KEY = "angle_of_repose.paper_angle_deg"
NAMES = ["cluster-cluster.static_friction", "cluster-cluster.rolling_friction", "cluster-cluster.restitution",
         "cluster-steel.static_friction", "cluster-steel.rolling_friction", "cluster-steel.restitution"]

design = pd.read_csv(sys.argv[1]).set_index("key").loc[KEY]
steps = pd.read_csv("results/diagnose-paper-cluster-2026-12-22/surrogate.csv").set_index("key").loc[KEY]
screening = pd.read_csv("results/cluster/tables/screening_effects.csv").set_index("term")
factors = pd.read_csv("results/cluster/tables/factors.csv").set_index("name")
print(f"centre: design fit {design['centre']:.2f} deg (three centre piles {steps['centre']:.2f}), "
      f"lack of fit {design['discrepancy_sd']:.2f} deg, centre piles' sd {design['dem_sd']:.2f} deg")
print("parameter | design fit (se) | one step | screening (se) | (design - screening) / combined se")
for letter, name in zip("ABCDEF", NAMES):
    half = 0.5 * (factors.loc[letter, "high"] - factors.loc[letter, "low"])
    coef, t = float(screening.loc[letter, "coefficient"]), float(screening.loc[letter, "t"])
    scr, scr_se = coef / half, abs(coef / t) / half
    j, se = float(design[f"d/d {name}"]), float(design[f"se d/d {name}"])
    print(f"{name} | {j:.1f} ({se:.1f}) | {float(steps[f'd/d {name}']):.1f} | {scr:.1f} ({scr_se:.1f}) | "
          f"{(j - scr) / (se**2 + scr_se**2) ** 0.5:+.2f}")
