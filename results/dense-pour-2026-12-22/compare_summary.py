"""Summary of compare_fills.txt: per fill, the spread of each bulk response over the points and seeds.
usage: python compare_summary.py compare_fills.txt"""
import sys
import numpy as np

rows = [line.split(" | ") for line in open(sys.argv[1]).read().splitlines()[1:]]
for fill in ("lattice", "random"):
    r = np.array([[float(x) for x in row[5:8]] for row in rows if row[3] == fill])
    dense = r[:, 0] > 640
    print(f"{fill}: {len(r)} runs; bulk density {r[:, 0].min():.1f}-{r[:, 0].max():.1f} kg/m^3 "
          f"(above 640: {dense.sum()}); 6 d {r[:, 1].min():.2f}-{r[:, 1].max():.2f} g/s; "
          f"9 d {r[:, 2].min():.2f}-{r[:, 2].max():.2f} g/s")
    for seed in ("1", "2"):
        s = np.array([[float(x) for x in row[5:8]] for row in rows if row[3] == fill and row[4] == seed])
        print(f"  DEM seed {seed}: bulk density mean {s[:, 0].mean():.1f} sd {s[:, 0].std(ddof=1):.1f}; "
              f"9 d mean {s[:, 2].mean():.2f} sd {s[:, 2].std(ddof=1):.2f}")
    pair = np.array([[float(x) for x in row[5:8]] for row in rows if row[3] == fill]).reshape(-1, 2, 3)
    print(f"  within-point seed difference (sd of one run, from pairs): bulk density "
          f"{np.sqrt(np.mean(np.diff(pair[:, :, 0], axis=1) ** 2 / 2)):.1f} kg/m^3, 6 d "
          f"{np.sqrt(np.mean(np.diff(pair[:, :, 1], axis=1) ** 2 / 2)):.2f} g/s, 9 d "
          f"{np.sqrt(np.mean(np.diff(pair[:, :, 2], axis=1) ** 2 / 2)):.2f} g/s")
