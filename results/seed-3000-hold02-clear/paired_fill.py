"""The calibration's own piles again with the fill ended once the bed is at rest
(`fill_until_settled`), seed by seed: same design point, same random seed, same simulator
otherwise. Each pair starts from the same fill; the trajectories part when the lift starts
earlier, so a pair differs by the protocol plus the pile's own chaos.

usage: python paired_fill.py RUNS.csv WORKERS [ROWS]   (ROWS: how many of the table's rows; all by default)
       prints one JSON line per pile: seed, readings before (the table) and after, simulated time
"""
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import pandas as pd

from dem.rigs.calibration import load_calibration_config

OVERRIDES = {"calibration": {"rolling": "edem-hold", "force_velocity": "half-step", "dt_fraction": 0.2, "threads": 1},
             "geometry": {"fill_packing": "random", "lift_until_clear": True}}
FACTORS = list("ABCDEF")


def one(row: dict) -> dict:
    sim = load_calibration_config("seed", overrides=OVERRIDES).simulator
    sim = replace(sim, geometry=replace(sim.geometry, fill_until_settled=True))
    result = sim.pile({f: row[f] for f in FACTORS}, int(row["seed"]))
    return {"seed": int(row["seed"]), **{f: row[f] for f in FACTORS},
            "flank_before": row["angle_of_repose_deg"], "flank_after": result.angle_of_repose_deg,
            "chord_before": row["chord_angle_deg"], "chord_after": result.chord_angle_deg,
            "sim_before_s": row["sim_time_s"], "sim_after_s": result.sim_time_s,
            "fill_end_s": result.phase_end_times_s["fill"], "wall_after_s": result.wall_time_s}


if __name__ == "__main__":
    runs = pd.read_csv(sys.argv[1])
    rows = runs.head(int(sys.argv[3])) if len(sys.argv) > 3 else runs
    with ProcessPoolExecutor(int(sys.argv[2])) as pool:
        for out in pool.map(one, rows.to_dict("records")):
            print(json.dumps(out), flush=True)
