"""The creep-free seed calibration with and without the early end of the lift, stage by stage:
piles, simulated and wall time per pile, and the readings of the piles both runs share (the
same design point and seed).

    python results/seed-3000-hold02-clear/compare_runs.py results/seed-3000-hold02 results/seed-3000-hold02-clear
"""
import sys
from pathlib import Path

import pandas as pd

FACTORS = list("ABCDEF")
before, after = (Path(a) / "tables" for a in sys.argv[1:3])
print(f"{'stage':<14}{'piles':>7}{'sim s/pile':>22}{'wall s/pile':>22}{'shared':>8}{'flank diff':>22}{'chord diff':>22}")
for stage in ("screening", "ascent", "surface", "verification"):
    b, a = pd.read_csv(before / f"{stage}_runs.csv"), pd.read_csv(after / f"{stage}_runs.csv")
    key = FACTORS + ["seed"]
    both = b.round({f: 9 for f in FACTORS}).merge(a.round({f: 9 for f in FACTORS}), on=key, suffixes=("_b", "_a"))
    d_flank = both["angle_of_repose_deg_a"] - both["angle_of_repose_deg_b"]
    d_chord = both["chord_angle_deg_a"] - both["chord_angle_deg_b"]
    fmt = lambda s: f"{s.mean():+.2f} ± {s.std():.2f}" if len(s) > 1 else "-"
    print(f"{stage:<14}{len(b):>3} {len(a):>3}{b.sim_time_s.mean():>11.3f} {a.sim_time_s.mean():>9.3f}"
          f"{b.wall_time_s.mean():>11.1f} {a.wall_time_s.mean():>9.1f}{len(both):>8}{fmt(d_flank):>22}{fmt(d_chord):>22}")
    if stage == "verification":
        for name, t in (("without", b), ("with", a)):
            print(f"  verification {name} the early end: {t.angle_of_repose_deg.mean():.2f} ± "
                  f"{t.angle_of_repose_deg.std():.2f} deg over {len(t)} piles")
