"""The figures of this folder's README.txt, from its raw outputs (run from this folder)."""
import json
import re
import numpy as np

print("LIGGGHTS, dense pile, one rank (flat_liggghts.txt): rates in run order, M particle-steps/s")
rows = [re.match(r"liggghts n (\d+) steps \d+ loop \S+ s rate (\S+) M", line).groups()
        for line in open("flat_liggghts.txt") if line.strip()]
rate = {}
for n, r in rows:
    rate.setdefault(int(n), []).append(float(r))
for n, rs in rate.items():
    print(f"  {n:>7}: {rs}, median {np.median(rs):.2f}")
# each pass times the three sizes in turn (forward, backward, forward, backward): the ratio within a pass
sizes = sorted(rate)
passes = len(rate[sizes[0]])
for n in sizes[1:]:
    small = np.array(rate[sizes[0]])
    ratio = small / np.array(rate[n])  # cost per particle-step over the smallest's
    print(f"  cost at {n} over {sizes[0]} within each pass: {np.round(ratio, 3).tolist()}, median {np.median(ratio):.3f}")
print("reposelab bench flat, one thread: M particle-steps/s (median of rounds), cost ratio (quartiles)")
ours = {}
for name in ("flat-1thread-1.json", "flat-1thread-2.json", "flat-1thread-beside-1.json", "flat-1thread-beside-2.json"):
    d = json.load(open(name))
    print(f"  {name}: " + "; ".join(f"{p['n']}: {p['particle_steps_per_s_median'] / 1e6:.2f} M, {p['cost_ratio_median']:.3f} "
                                    f"({p['cost_ratio_quartiles'][0]:.3f}-{p['cost_ratio_quartiles'][1]:.3f})" for p in d["per_size"]))
    if "beside" in name:
        for p in d["per_size"]:
            ours.setdefault(p["n"], []).append(p["particle_steps_per_s_median"] / 1e6)
print("beside LIGGGHTS (the two bench flat runs between its rounds): reposelab's median over LIGGGHTS's median")
for (n, r), ln in zip(sorted(ours.items()), sizes):
    print(f"  {n} against {ln}: {np.median(r):.2f} / {np.median(rate[ln]):.2f} = {np.median(r) / np.median(rate[ln]):.2f}x")
print("the 4,000-seed lifting-cylinder test (table.sh)")
loops = [float(re.search(r"Loop time of (\S+) on (\d) procs for (\d+) steps with (\d+)", l).group(1))
         for l in open("liggghts_loop_times.txt")]
ranks = [int(re.search(r"on (\d) procs", l).group(1)) for l in open("liggghts_loop_times.txt")]
atoms = [int(re.search(r"with (\d+) atoms", l).group(1)) for l in open("liggghts_loop_times.txt")]
steps = [int(re.search(r"for (\d+) steps", l).group(1)) for l in open("liggghts_loop_times.txt")]
for k, rj in ((1, "r1.json"), (2, "r2.json")):
    t = sum(x for x, p in zip(loops, ranks) if p == k)
    ps = sum(s * a for s, a, p in zip(steps, atoms, ranks) if p == k)
    d = json.load(open(rj))
    print(f"  {k} rank(s)/thread(s): LIGGGHTS loop {t:.1f} s, {ps / t / 1e6:.2f} M; reposelab {d['wall_time_s']:.1f} s, "
          f"{d['particle_steps_per_s'] / 1e6:.2f} M: {d['particle_steps_per_s'] / (ps / t):.2f}x; angle {d['angle_of_repose_deg']:.2f} deg")
