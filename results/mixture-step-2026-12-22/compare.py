"""Old-step against new-step chord readings of the five centre piles (centre_piles.py output):
means, sds, and the variance ratio's F test (two-sided; the two sets are independent
realisations, as one pile is chaotic in its step).

usage: python compare.py centre-piles.jsonl"""
import json, sys
import numpy as np
from scipy import stats

rows = [json.loads(line) for line in open(sys.argv[1])]
old = np.array([r["old_chord_deg"] for r in rows])
new = np.array([r["new_chord_deg"] for r in rows])
for r in rows:
    print(f"seed {r['seed']:>10d}: chord {r['old_chord_deg']:6.2f} -> {r['new_chord_deg']:6.2f} deg, flank "
          f"{r['old_flank_deg']:6.2f} -> {r['new_flank_deg']:6.2f} deg ({r['new_sides_read']:.0f} sides), wall "
          f"{r['old_wall_s']:5.0f} -> {r['new_wall_s']:5.0f} s, dt {r['new_dt_s']:.3g} s")
n = len(rows)
f = old.var(ddof=1) / new.var(ddof=1)
p = 2 * min(stats.f.cdf(f, n - 1, n - 1), stats.f.sf(f, n - 1, n - 1))
print(f"old step: {old.mean():.2f} +- {old.std(ddof=1):.2f} deg; new step: {new.mean():.2f} +- {new.std(ddof=1):.2f} deg "
      f"(n = {n} each)")
print(f"variance ratio old/new {f:.2f}, F({n - 1},{n - 1}) two-sided p {p:.3f}; Welch t on the means p "
      f"{stats.ttest_ind(old, new, equal_var=False).pvalue:.3f}")
lo, hi = (np.sqrt((n - 1) * new.var(ddof=1) / stats.chi2.ppf(q, n - 1)) for q in (0.975, 0.025))
print(f"new-step sd 95% interval {lo:.2f}-{hi:.2f} deg")
