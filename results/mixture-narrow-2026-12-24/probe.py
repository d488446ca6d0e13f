"""One pile of the default mixture rig at the material card's own values of its nine
cross-component factors, with the rig's [geometry] and [calibration] n_particles changed as named
on the command line; records the bed's height at the lift and the toe in cylinder radii, which
results/mixture-fill-2026-12-24/fill_probe.py (the same pile otherwise) did not.

usage: NUMBA_NUM_THREADS=1 python probe.py OUT.jsonl SEED [n_particles=N] key=value [key=value ...]"""
import json
import sys
import time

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
changed = {k: value(v) for k, v in (a.split("=", 1) for a in sys.argv[3:])}
calibration = {"target": {"value": 27.0, "source": "unused: these piles only read the card"}, "threads": 1}
if "n_particles" in changed:
    calibration["n_particles"] = int(changed.pop("n_particles"))
cfg = load_calibration_config("mixture", overrides={"calibration": calibration, "geometry": changed})
card = load_material_card(cfg.simulator.card_path, cfg.simulator.contact_set)
values = {r.name: float(getattr(card.pair(*r.pair.split("-")), r.parameter)) for r in cfg.factors.itertuples()}
start = time.perf_counter()
result = cfg.simulator.pile(values, seed)
wall = time.perf_counter() - start
with open(out_path, "a") as out:
    out.write(json.dumps({"seed": seed, "changed": changed, "n_particles": calibration.get("n_particles"),
                          "dt_s": result.dt_s, "sim_time_s": result.sim_time_s,
                          "phase_end_times_s": result.phase_end_times_s, "wall_s": wall,
                          "bed_height_m": result.bed_height_m, "toe_spread": result.toe_spread,
                          "pile_height_m": result.pile_height_m, "toe_radius_m": result.toe_radius_m,
                          "angles_by_side_deg": result.angles_by_side_deg, **pile_responses(result.pile)}) + "\n")
