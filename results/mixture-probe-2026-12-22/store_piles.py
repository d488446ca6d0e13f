"""The piles a (possibly unfinished) calibration has stored so far: stage, factor values, seed,
chord and flank readings, sides read, height, simulated and wall time.

usage: python store_piles.py STORE.sqlite [STAGE_PREFIX]
"""
import sys

import pandas as pd

from doe.runstore import RunStore

with RunStore(sys.argv[1]) as store:
    runs = store.runs(sys.argv[2] if len(sys.argv) > 2 else None)
cols = [c for c in runs.columns if c in ("stage", "seed", "chord_angle_deg", "angle_of_repose_deg", "sides_read",
                                         "pile_height_mm", "sim_time_s", "wall_time_s")]
pd.set_option("display.width", 200)
print(runs[cols].round(3).to_string(index=False))
print(f"{len(runs)} piles; chord {runs.chord_angle_deg.mean():.2f} ± {runs.chord_angle_deg.std():.2f} deg; "
      f"wall {runs.wall_time_s.sum():.0f} s summed")
