"""The stalk calibration's three verification piles (A 0.715, B 0.085; 2026-12-21, at the old
0.2 T_R step), rerun with their stored seeds at today's step (0.2 of the clumps' critical time,
`dem.timestep.clump_step_ratio`): does the calibrated stalk angle, 21.57 +- 1.88 deg, hold at a
step where a pressed long stalk is stable?

usage: NUMBA_NUM_THREADS=1 python verification_piles.py OUT.jsonl
Reads results/stalk-800-2026-12-21/store.sqlite (old-step piles) for the seeds and values and
the shipped stalk rig (`load_calibration_config("stalk")`); appends one JSON line per pile as it
completes, old and new readings side by side, so an interrupted run resumes."""
import json, sys, time
from doe.runstore import RunStore
from dem.rigs.calibration import load_calibration_config, pile_responses

STORE = "results/stalk-800-2026-12-21/store.sqlite"
FACTORS = list("ABCDEF")

with RunStore(STORE) as store:
    runs = store.runs()
verification = runs[runs.stage.str.endswith("/verification")]
assert len(verification) == 3, verification
sim = load_calibration_config("stalk").simulator
done = set()
try:
    done = {json.loads(line)["seed"] for line in open(sys.argv[1])}
except FileNotFoundError:
    pass
for _, row in verification.iterrows():
    seed = int(row.seed)
    if seed in done:
        continue
    values = {f: float(row[f]) for f in FACTORS}
    start = time.perf_counter()
    result = sim.pile(values, seed)
    new = pile_responses(result.pile)
    with open(sys.argv[1], "a") as out:
        out.write(json.dumps({"seed": seed, "values": values,
                              "old_chord_deg": float(row.chord_angle_deg), "new_chord_deg": new["chord_angle_deg"],
                              "old_height_mm": float(row.pile_height_mm), "new_height_mm": new.get("pile_height_mm"),
                              "old_dt_fraction": float(row.dt_fraction), "new_dt_s": result.dt_s,
                              "new_sim_time_s": result.sim_time_s, "new_wall_s": time.perf_counter() - start,
                              "old_wall_s": float(row.wall_time_s)}) + "\n")
