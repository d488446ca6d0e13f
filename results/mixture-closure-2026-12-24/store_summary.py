"""Every pile of the mixture closure run, by stage, and the rig's pile noise from the piles that
share a point (the card's five target piles, the surface's five centre piles, each verification
round's piles): their pooled sd, against the screening's residual sd.

usage: python store_summary.py STORE CARD_PILES.jsonl"""
import json
import sys

import numpy as np
import pandas as pd

from doe.runstore import RunStore

FACTORS = list("ABCDEFGHI")
Y = "chord_angle_deg"

with RunStore(sys.argv[1]) as store:
    runs = store.runs()
runs["stage_name"] = runs["stage"].str.split("/").str[-1]
print(f"{len(runs)} piles; wall {runs.wall_time_s.min():.0f}-{runs.wall_time_s.max():.0f} s a pile on one thread "
      f"(mean {runs.wall_time_s.mean():.0f} s); simulated {runs.sim_time_s.min():.2f}-{runs.sim_time_s.max():.2f} s")
for stage, part in runs.groupby("stage_name", sort=False):
    print(f"\n{stage}: {len(part)} piles, chord {part[Y].mean():.2f} +- {part[Y].std(ddof=1):.2f} deg "
          f"({part[Y].min():.2f}-{part[Y].max():.2f})")
    moved = [f for f in FACTORS if part[f].nunique() > 1]
    print(part[moved + [Y, "pile_height_mm", "sides_read", "wall_time_s"]].round(3).to_string(index=False))

card = pd.DataFrame([json.loads(line) for line in open(sys.argv[2])])
groups = {"card's values (target piles)": card[Y].to_numpy()}
for (stage, point), part in runs.groupby(["stage_name", runs[FACTORS].round(9).astype(str).agg("|".join, axis=1)]):
    if len(part) >= 3:
        groups[f"{stage} point of {len(part)}"] = part[Y].to_numpy()
ss = sum(float(((g - g.mean()) ** 2).sum()) for g in groups.values())
df = sum(len(g) - 1 for g in groups.values())
print("\npiles at one point:")
for name, g in groups.items():
    print(f"  {name}: {g.mean():.2f} +- {g.std(ddof=1):.2f} deg (n = {len(g)})")
print(f"pooled sd of one pile: {np.sqrt(ss / df):.2f} deg on {df} df")
