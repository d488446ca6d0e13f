"""Cohesion twins of the protocol-2 benchmark's strengths, but with the central parameters: does
the refit pass the gate when the twin's parameters are the surrogate's centre?
Usage: python results/bench-diagnose-seed2-cohesion-nominal.py STRENGTH SEED (one DEM battery run; the
store runs/bench-diagnose-v4.sqlite holds the surrogate). Outputs for 61178.57 2010 and 55685.77 2020
are in results/bench-diagnose-seed2-cohesion-nominal.txt."""
import sys
import pandas as pd
from app.gap import GapLab
from dem.rigs.twin import twin_measurement
lab = GapLab(store="runs/bench-diagnose-v4.sqlite")
lab.surrogate()
strength, seed = float(sys.argv[1]), int(sys.argv[2])
twin = twin_measurement(lab.sim, {"cohesion": strength}, seed, None)  # theta None: the nominal set
r = lab.diagnose(pd.DataFrame(twin.measured), candidates=None)
cols = ["effect", "score", "strength", "refit_chi2", "gate_chi2", "refit_dof"]
print(strength, seed, "verdict:", r.verdict, "held-out chi2", round(r.gate["held_out_chi2"], 1))
print(r.ranking[cols].head(2).to_string(), flush=True)
