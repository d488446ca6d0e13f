"""The mixture closure run's five response-surface centre piles (C 0.285, G 0.69), rerun at
today's step (the clumps' critical time) with their stored seeds: is the 6.5 deg scatter of
their chord readings the rig's, or the old step's numerical kicks?

usage: NUMBA_NUM_THREADS=1 python centre_piles.py OUT.jsonl
Reads results/mixture-probe-2026-12-22/calib-mixture.sqlite (old-step piles) for the seeds and
values; appends one JSON line per pile as it completes (old and new readings side by side)."""
import json, sys, time
import numpy as np
from doe.runstore import RunStore
from dem.rigs.calibration import load_calibration_config, pile_responses

STORE = "results/mixture-probe-2026-12-22/calib-mixture.sqlite"
CONFIG = "results/mixture-probe-2026-12-22/mixture-closure.toml"
FACTORS = list("ABCDEFGHI")

with RunStore(STORE) as store:
    runs = store.runs()
surface = runs[runs.stage.str.endswith("/surface")]
centre = surface[np.isclose(surface.C, 0.285) & np.isclose(surface.G, 0.69)]
assert len(centre) == 5, centre
sim = load_calibration_config("mixture", CONFIG).simulator
done = set()
try:
    done = {json.loads(line)["seed"] for line in open(sys.argv[1])}
except FileNotFoundError:
    pass
for _, row in centre.iterrows():
    seed = int(row.seed)
    if seed in done:
        continue
    values = {f: float(row[f]) for f in FACTORS}
    start = time.perf_counter()
    result = sim.pile(values, seed)
    new = pile_responses(result.pile)
    with open(sys.argv[1], "a") as out:
        out.write(json.dumps({"seed": seed, "values": values, "old_chord_deg": float(row.chord_angle_deg),
                              "new_chord_deg": new["chord_angle_deg"], "old_flank_deg": float(row.angle_of_repose_deg),
                              "new_flank_deg": new["angle_of_repose_deg"], "new_sides_read": new.get("sides_read"),
                              "old_dt_fraction": float(row.get("dt_fraction", 0.2)), "new_dt_s": result.dt_s,
                              "new_sim_time_s": result.sim_time_s, "new_wall_s": time.perf_counter() - start,
                              "old_wall_s": float(row.wall_time_s)}) + "\n")
