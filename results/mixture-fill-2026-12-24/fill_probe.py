"""One whole pile of the default mixture rig at the material card's own values of its nine
cross-component factors, with the rig's [geometry] changed as named on the command line: what a
random fill that ends once the bed is at rest, and a lift that ends once the cylinder clears the
bed, do to a pile's cost and to its reading.

usage: NUMBA_NUM_THREADS=1 python fill_probe.py OUT.jsonl SEED key=value [key=value ...]
       (geometry fields, e.g. fill_packing=random cylinder_inner_diameter_m=0.06)
Appends one JSON line: the geometry, the phase end times, wall time and the readings."""
import json
import sys
import time

import pandas as pd

from dem.materials import load_material_card
from dem.rigs.calibration import load_calibration_config, pile_responses


def value(text: str):
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


out_path, seed = sys.argv[1], int(sys.argv[2])
geometry = {k: value(v) for k, v in (a.split("=", 1) for a in sys.argv[3:])}
cfg = load_calibration_config("mixture", overrides={
    "calibration": {"target": {"value": 27.0, "source": "unused: these piles only read the card"}, "threads": 1},
    "geometry": geometry})
card = load_material_card(cfg.simulator.card_path, cfg.simulator.contact_set)
values = {r.name: float(getattr(card.pair(*r.pair.split("-")), r.parameter)) for r in cfg.factors.itertuples()}
start = time.perf_counter()
result = cfg.simulator.pile(values, seed)
wall = time.perf_counter() - start
with open(out_path, "a") as out:
    out.write(json.dumps({"seed": seed, "geometry_changed": geometry, "dt_s": result.dt_s,
                          "sim_time_s": result.sim_time_s, "phase_end_times_s": result.phase_end_times_s,
                          "wall_s": wall, "pile_height_m": result.pile_height_m, "toe_radius_m": result.toe_radius_m,
                          "angles_by_side_deg": result.angles_by_side_deg, **pile_responses(result.pile)}) + "\n")
