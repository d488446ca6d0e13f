"""The cluster battery runs of the paper-data diagnosis, one line each: the point (parameters
away from the paper's cluster set, the effect and its strength), the seed, and the pile's
readings and the single-particle readings that moved.

usage: python store_runs.py STORE.sqlite"""
import sys

from doe.runstore import RunStore
from dem.rigs.twin import component_parameters

with RunStore(sys.argv[1]) as store:
    runs = store.runs()
nominal = {p.name: p.nominal for p in component_parameters("cluster")}
print("point | seed | chord deg | cone deg | toe mm | layer sliding deg | rebound 200 mm | free fall s | finished")
for _, r in runs.sort_values("finished_at").iterrows():
    moved = [f"{k} {r[k]:g}" for k in nominal if abs(float(r[k]) - nominal[k]) > 1e-12]
    effect = [f"{c.removeprefix('effect:')} {r[c]:g}" for c in runs.columns
              if c.startswith("effect:") and r[c] == r[c]]
    point = ", ".join(moved + effect) or "centre"

    print(f"{point} | {int(r.seed)} | {r['angle_of_repose.paper_angle_deg']:.2f} | {r['angle_of_repose.paper_cone_deg']:.2f} | "
          f"{r['angle_of_repose.paper_toe_mm']:.1f} | {r['incline_layer.sliding_angle_deg']:.2f} | "
          f"{r['rebound.ratio_200mm']:.4f} | {r['free_fall.time_1m_s']:.4f} | {r.finished_at}")
