"""The 170 protocol-3 null twins' gate under four surrogates built from one store (no DEM run):
the steps (the seed's default), and a 12-run design without its fit error and one-pile noise,
with its fit error only, and with both (as shipped). Per variant: flags at alpha 0.01, the
held-out p-values' deciles, share below 0.05, and a KS test against uniform.

usage: PYTHONPATH=. python results/nulls-design-2026-12-24/variants.py STORE [CASES] (output: variants.txt)"""
import dataclasses
import sys

import numpy as np
import pandas as pd
from scipy import stats

from app.gap import GapLab, _TwinJob, draw_cases
from dem.rigs.twin import twin_measurement
from doe.diagnosis import Problem, _gate, read_measured
from doe.runstore import RunStore, run_key

store, n_cases = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 170
steps = GapLab(store=store, effects=(), design_runs=0)
design = GapLab(store=store, effects=(), design_runs=12)
full = design.surrogate()
variants = {"steps": steps.surrogate(),
            "design, neither": dataclasses.replace(full, design_map=None, design_cov=None),
            "design, fit error": dataclasses.replace(full, piles=list(full.keys)),
            "design, fit error and one pile's noise": full}
p = {k: [] for k in variants}
with RunStore(store) as rs:
    for case in draw_cases(steps, n_cases, 6, kinds=("null",)):
        job = _TwinJob(steps.sim, case["effects"], case["theta"], 1000 + case["seed"])
        clean = rs.get(run_key("twin/" + steps.stage, job.inputs(), job.dem_seed))
        twin = twin_measurement(steps.sim, case["effects"], case["seed"], case["theta"], clean=clean)
        measured = steps.with_ranges(read_measured(pd.DataFrame(twin.measured), steps.component))
        for name, sur in variants.items():
            prob = Problem(sur, measured, steps.calibration_tests)
            g = _gate(prob, prob.fit(prob.is_cal), 0.01)
            p[name].append((g["held_out_p"], g["calibration_p"], g["gap_detected"]))
for name, rows in p.items():
    held = np.array([r[0] for r in rows])
    flags = sum(r[2] for r in rows)
    ks = stats.kstest(held, "uniform")
    print(f"{name}: {flags} of {len(rows)} flagged; held-out p deciles 10/30/50/70/90% "
          f"{np.quantile(held, [0.1, 0.3, 0.5, 0.7, 0.9]).round(2).tolist()}, below 0.05 {np.mean(held < 0.05):.1%}, "
          f"KS D {ks.statistic:.3f} p {ks.pvalue:.3g}")
