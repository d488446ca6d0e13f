"""More DEM seeds at the refit point of the paper-data cluster diagnosis: one battery run is one
pile, whose chord reading scatters by about 2 deg between seeds, so `--confirm`'s single run may
not decide whether the surrogate holds there.

usage: NUMBA_NUM_THREADS=1 python more_confirmations.py STORE.sqlite OUT.jsonl SEED [SEED ...]
(the same lab as `reposelab diagnose paper --component cluster --size real --effects
soft_clusters,air_drag --strength air_drag=1.25`; one JSON line a seed, as `confirm` returns it)"""
import json
import sys

from app.gap import GapLab

lab = GapLab(component="cluster", size="real", store=sys.argv[1], effects=("soft_clusters", "air_drag"),
             strengths={"air_drag": (1.25,)})
measured = lab.paper_measured()
result = lab.diagnose(measured)
for seed in map(int, sys.argv[3:]):
    c = lab.confirm(result, measured, seed=seed)
    pile = next(r for r in c["rows"] if r["key"] == "angle_of_repose.paper_angle_deg")
    with open(sys.argv[2], "a") as out:
        out.write(json.dumps({"seed": seed, "theta": c["theta"], "effects": c["effects"], "chord_deg": pile["dem"],
                              "z": pile["z"], "max_abs_z": c["max_abs_z"], "surrogate_holds": c["surrogate_holds"]})
                  + "\n")
