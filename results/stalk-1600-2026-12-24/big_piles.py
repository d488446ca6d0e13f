"""Piles of the stalk rig at the point the clump-step stalk calibration chose
(results/stalk-clump-step-moving-2026-12-24/summary.json: A 0.78, B 0.07, C 0.4875, D 0.91,
E 0.025, F 0.495), with N stalks instead of the calibration's 800: is the -3.39 deg miss
against 24.17 deg the small pile's?

usage: NUMBA_NUM_THREADS=1 python big_piles.py OUT.jsonl N SEED [SEED ...]
(one process a seed, side by side; one JSON line a pile as it completes)"""
import json
import sys
import time
from dataclasses import replace
from concurrent.futures import ProcessPoolExecutor

from dem.rigs.calibration import load_calibration_config, pile_responses

SUMMARY = "results/stalk-clump-step-moving-2026-12-24/summary.json"
FILL_HEIGHT_M = {1600: 0.470}  # the lattice needs 466 mm for 1,600 (the rig's error message)


def one(args):
    n, seed = args
    values = json.load(open(SUMMARY))["values"]
    cfg = load_calibration_config("stalk", overrides={"calibration": {"n_particles": n, "threads": 1}})
    sim = cfg.simulator
    # the rig's fill region holds 800 stalks laid flat; more are laid higher, the cylinder and the
    # fill time raised with them (LiftingCylinderGeometry.holding), all else the same
    sim = replace(sim, geometry=sim.geometry.holding(FILL_HEIGHT_M[n])) if n in FILL_HEIGHT_M else sim
    start = time.perf_counter()
    result = sim.pile(values, seed)
    return {"n_stalks": n, "seed": seed, "values": values, "wall_s": time.perf_counter() - start,
            "dt_s": result.dt_s, "sim_time_s": result.sim_time_s, "phase_end_times_s": result.phase_end_times_s,
            "geometry": result.geometry, **pile_responses(result.pile)}


if __name__ == "__main__":
    out, n, seeds = sys.argv[1], int(sys.argv[2]), [int(s) for s in sys.argv[3:]]
    with ProcessPoolExecutor(len(seeds)) as pool:
        for row in pool.map(one, [(n, s) for s in seeds]):
            with open(out, "a") as f:
                f.write(json.dumps(row) + "\n")
