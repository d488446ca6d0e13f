"""Re-diagnose the four cohesion twins of the protocol-2 blind benchmark from its run store (no DEM
runs): verdict, gate and the top of the ranking. Usage: python results/bench-diagnose-seed2-cohesion.py
(needs runs/bench-diagnose-v4.sqlite from `reposelab bench diagnose --cases 40 --workers 2
--store runs/bench-diagnose-v4.sqlite --seed 2`)."""
import json, pandas as pd
from app.gap import GapLab, draw_cases, _TwinJob
from dem.rigs.twin import twin_measurement
from doe.runstore import RunStore, run_key
lab = GapLab(store="runs/bench-diagnose-v4.sqlite")
sur = lab.surrogate()
cases = draw_cases(lab, 40, seed=2)
store = RunStore(lab.store)
for case in cases:
    if case["truth"] != "cohesion":
        continue
    job = _TwinJob(lab.sim, case["effects"], case["theta"], 1000 + case["seed"])
    clean = store.get(run_key("twin/" + lab.stage, job.inputs(), job.dem_seed))
    twin = twin_measurement(lab.sim, case["effects"], case["seed"], case["theta"], clean=clean)
    r = lab.diagnose(pd.DataFrame(twin.measured), candidates=case["library"])
    cols = [c for c in ("effect", "score", "strength", "refit_chi2", "gate_chi2", "refit_dof", "refit_p") if c in r.ranking]
    print(case["seed"], case["effects"], "verdict:", r.verdict, "gate:", {k: round(v, 3) if isinstance(v, float) else v for k, v in r.gate.items()})
    print(r.ranking[cols].head(3).to_string())
