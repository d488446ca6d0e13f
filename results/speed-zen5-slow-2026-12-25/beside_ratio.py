"""Pairs the runs of beside_interleaved.txt: reposelab's rate over LIGGGHTS's in each pair (run in this folder)."""
import re
import numpy as np

runs = {}
for line in open("beside_interleaved.txt"):
    m = re.match(r"pair (\d+) threads (\d+) (\w+) \w+ (\S+) s rate (\S+) M", line)
    if m:
        runs.setdefault((int(m.group(1)), int(m.group(2))), {})[m.group(3)] = float(m.group(5))
for threads in (1, 2):
    ratios = []
    for (pair, t), r in sorted(runs.items()):
        if t == threads and len(r) == 2:
            ratios.append(r["reposelab"] / r["liggghts"])
            print(f"{threads} thread(s), pair {pair}: LIGGGHTS {r['liggghts']:.2f} M, reposelab {r['reposelab']:.2f} M, "
                  f"ratio {ratios[-1]:.2f}")
    if ratios:
        print(f"{threads} thread(s): ratios {np.round(ratios, 2).tolist()}, median {np.median(ratios):.2f}, "
              f"lowest {min(ratios):.2f}")
