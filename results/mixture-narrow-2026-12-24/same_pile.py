"""Rerun one pile of the closure's store on the 0.51 m rig (fill top 0.50 m) and compare every
output with the one stored from the 0.44 m rig (fill top 0.43 m): the check behind carry_piles.py.

usage: NUMBA_NUM_THREADS=1 PYTHONPATH=results/mixture-narrow-2026-12-24 .venv/bin/python \
  results/mixture-narrow-2026-12-24/same_pile.py OLD.sqlite STAGE   (the last pile of STAGE)"""
import json, sys
sys.path.insert(0, ".")
import pandas as pd
from carry_piles import CLOSURE, names
from dem.rigs.calibration import load_calibration_config
from doe.runstore import RunStore

old_name, new_name, factors = names()
with RunStore(sys.argv[1]) as store:
    stored = store.runs(f"{old_name}/{sys.argv[2]}").iloc[-1]
cfg = load_calibration_config("mixture", CLOSURE)
row = pd.DataFrame([{**{f: float(stored[f]) for f in factors}, "seed": int(stored["seed"])}])
again = cfg.simulator(row)
again = again.iloc[0].to_dict() if isinstance(again, pd.DataFrame) else again.to_dict()
report = {}
for k, v in again.items():
    if k in stored.index and k != "wall_time_s":
        report[k] = {"stored": float(stored[k]), "rerun": float(v), "identical": float(stored[k]) == float(v)}
print(json.dumps({"stage": stored["stage"], "seed": int(stored["seed"]), "rig": new_name,
                  "all_identical": all(r["identical"] for r in report.values()), "outputs": report}, indent=1))
