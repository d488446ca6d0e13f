"""The null false-positive rate of the gap diagnosis: this draw of null twins, and the earlier
draws' nulls beside it, with exact (Clopper-Pearson) 95% intervals; and whether the gate's
held-out p-values of the nulls look uniform, as they would if the gate were calibrated.

usage: python null_rate.py NEW.json [EARLIER.json ...]
"""
import json
import sys

import numpy as np
from scipy import stats


def interval(k, n, level=0.95):
    a = 1 - level
    lo = stats.beta.ppf(a / 2, k, n - k + 1) if k else 0.0
    hi = stats.beta.ppf(1 - a / 2, k + 1, n - k) if k < n else 1.0
    return lo, hi


def upper(k, n, level=0.95):
    """One-sided upper bound: the rate above which k or fewer false positives in n has < 5%."""
    return stats.beta.ppf(level, k + 1, n - k) if k < n else 1.0


total_k = total_n = 0
for i, path in enumerate(sys.argv[1:]):
    rows = [r for r in json.load(open(path))["case_rows"] if r["truth"] == "none"]
    k, n = sum(bool(r["gap_detected"]) for r in rows), len(rows)
    total_k, total_n = total_k + k, total_n + n
    lo, hi = interval(k, n)
    print(f"{path}: {k} / {n} nulls flagged = {k / n:.1%} (95% interval {lo:.1%}-{hi:.1%}; one-sided 95% "
          f"upper bound {upper(k, n):.1%})")
    for r in rows:
        if r["gap_detected"]:
            print(f"  flagged: seed {r['seed']}, called {r['called']}, held-out p {r.get('gate_held_out_p')}, "
                  f"calibration p {r.get('gate_calibration_p')}, worst {r.get('worst_held_out')} "
                  f"z {r.get('worst_held_out_z')}")
    p = np.array([r["gate_held_out_p"] for r in rows if r.get("gate_held_out_p") is not None])
    if i == 0 and len(p):
        ks = stats.kstest(p, "uniform")
        q = np.quantile(p, [0.1, 0.25, 0.5, 0.75, 0.9])
        print(f"  held-out gate p of the nulls: deciles 10/25/50/75/90% = {np.round(q, 3).tolist()}; "
              f"below 0.05: {np.mean(p < 0.05):.1%}; KS against uniform: D {ks.statistic:.3f}, p {ks.pvalue:.3f}")
        worst = {}
        for r in rows:
            worst[r["worst_held_out"]] = worst.get(r["worst_held_out"], 0) + 1
        print(f"  worst held-out response of each null: {dict(sorted(worst.items(), key=lambda kv: -kv[1]))}")
if len(sys.argv) > 2:
    lo, hi = interval(total_k, total_n)
    print(f"all draws: {total_k} / {total_n} = {total_k / total_n:.1%} (95% interval {lo:.1%}-{hi:.1%}; "
          f"one-sided upper bound {upper(total_k, total_n):.1%})")
