"""The gate's power predicted per case (doe.power, `gate_power` in `reposelab bench diagnose
--json`) against whether the gate fired on that DEM twin.

    python power_vs_observed.py BENCH.json [BENCH.json ...]
"""
import json
import sys

import numpy as np

from doe.power import binomial_interval, calibration_of_power

for path in sys.argv[1:]:
    d = json.load(open(path))
    rows = d["case_rows"]
    p = np.array([r["gate_power"] for r in rows])
    fired = np.array([bool(r["gap_detected"]) for r in rows])
    print(f"{path}: {len(rows)} cases; flags expected {p.sum():.2f}, observed {fired.sum()}")
    for b in calibration_of_power(p, fired):
        print(f"  predicted {b['predicted_from']:.1f}-{b['predicted_to']:.1f}: {b['cases']} cases, mean predicted "
              f"{b['mean_predicted']:.3f}, observed {b['observed']:.3f} "
              f"(95% {b['observed_low']:.3f}-{b['observed_high']:.3f}) {'consistent' if b['consistent'] else 'NOT consistent'}")
    by = {}
    for r in rows:
        by.setdefault(r["truth"] if r["kind"] != "two effects" else "two effects", []).append(r)
    for truth, rs in sorted(by.items()):
        pw = [r["gate_power"] for r in rs]
        k = sum(bool(r["gap_detected"]) for r in rs)
        lo, hi = binomial_interval(k, len(rs))
        print(f"  {truth:16s} {len(rs):3d} cases: predicted power {min(pw):.3f}-{max(pw):.3f} (mean {np.mean(pw):.3f}); "
              f"fired {k} ({lo:.3f}-{hi:.3f})")
