"""Summary of paired_fill.py's output: the per-pair differences (fill ended at rest minus the
full 0.4 s fill) of the flank and chord readings and of the simulated time.

usage: python paired_table.py FILE.jsonl [FILE.jsonl ...]
"""
import json
import sys

import numpy as np

rows = [json.loads(line) for path in sys.argv[1:] for line in open(path)]
flank = np.array([r["flank_after"] - r["flank_before"] for r in rows])
chord = np.array([r["chord_after"] - r["chord_before"] for r in rows])
sim = np.array([r["sim_after_s"] / r["sim_before_s"] for r in rows])
fill = np.array([r["fill_end_s"] for r in rows])
se = lambda d: d.std(ddof=1) / np.sqrt(len(d))
print(f"{len(rows)} pairs")
print(f"flank after - before: {flank.mean():+.2f} +- {se(flank):.2f} deg (mean +- SE); sd of a pair {flank.std(ddof=1):.2f}")
print(f"chord after - before: {chord.mean():+.2f} +- {se(chord):.2f} deg; sd of a pair {chord.std(ddof=1):.2f}")
print(f"simulated time after / before: {sim.mean():.3f} ({sim.min():.3f}-{sim.max():.3f}); fill ends at "
      f"{fill.min():.3f}-{fill.max():.3f} s")
