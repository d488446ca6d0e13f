"""The two nulls the steps flagged (cases 6072, 6139), their held-out chi2 under the steps, the steps
with the design's one-pile correlation, and the three design variants of variants.py.
usage: PYTHONPATH=. python results/nulls-design-2026-12-24/two_flags.py STORE (output: two_flags.txt)"""
import dataclasses, sys, numpy as np, pandas as pd
from app.gap import GapLab, _TwinJob, draw_cases
from dem.rigs.twin import twin_measurement
from doe.diagnosis import Problem, _gate, read_measured
from doe.runstore import RunStore, run_key
store = sys.argv[1]
steps = GapLab(store=store, effects=(), design_runs=0); design = GapLab(store=store, effects=(), design_runs=12)
full = design.surrogate(); st = steps.surrogate()
variants = {"steps": st, "steps + design's one-pile correlation": dataclasses.replace(st, design_cov=full.design_cov, piles=full.piles),
            "design, neither": dataclasses.replace(full, design_map=None, design_cov=None),
            "design, fit error": dataclasses.replace(full, piles=list(full.keys)), "design, both": full}
with RunStore(store) as rs:
    for case in draw_cases(steps, 170, 6, kinds=("null",)):
        if case["seed"] not in (6072, 6139): continue
        job = _TwinJob(steps.sim, case["effects"], case["theta"], 1000 + case["seed"])
        clean = rs.get(run_key("twin/" + steps.stage, job.inputs(), job.dem_seed))
        twin = twin_measurement(steps.sim, case["effects"], case["seed"], case["theta"], clean=clean)
        m = steps.with_ranges(read_measured(pd.DataFrame(twin.measured), steps.component))
        for name, sur in variants.items():
            prob = Problem(sur, m, steps.calibration_tests); g = _gate(prob, prob.fit(prob.is_cal), 0.01)
            print(case["seed"], name, f"held-out chi2 {g['held_out_chi2']:.1f} p {g['held_out_p']:.2g}")
