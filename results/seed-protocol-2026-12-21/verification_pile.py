"""Recompute verification piles of the half-step seed calibration (results/seed-3000-hs01,
tables/verification_runs.csv) with the checkout on PYTHONPATH, at its exact optimum, and print
each pile's readings to the last digit: to compare what two commits or two machines give.

usage: PYTHONPATH=CHECKOUT python verification_pile.py [SEED ...]   (default: replicate 1's seed)
"""
import json
import sys

from dem.rigs.calibration import load_calibration_config

SEEDS = (1301036819, 2176127927, 1108317089, 2933787270, 1886962246)  # the table's five, in order
config = load_calibration_config("seed", overrides={"calibration": {"force_velocity": "half-step"}})
values = dict(B=0.1708929822865485, E=0.09, A=0.6, C=0.39, D=0.55, F=0.425)
for seed in [int(s) for s in sys.argv[1:]] or SEEDS[:1]:
    pile = config.simulator.pile(values, seed)
    print(json.dumps({"seed": seed, "angle_of_repose_deg": pile.angle_of_repose_deg,
                      "chord_angle_deg": pile.chord_angle_deg, "pile_height_m": pile.pile_height_m}), flush=True)
