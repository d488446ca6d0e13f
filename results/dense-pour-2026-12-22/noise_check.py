"""Does the surrogate's DEM noise (the sd of its three centre replicates) match the scatter the null
twins show? Per response: the twins' clean DEM value minus the linear surrogate at their true
parameters, over the plug-in sd the gate uses for that part (the centre sd times sqrt(1 + 1/3): one
run's noise and the centre mean's). A calibrated noise model gives a ratio near 1.
usage: python noise_check.py STORE.sqlite [PROTOCOL]"""
import json, sqlite3, sys
import numpy as np

store = sqlite3.connect(sys.argv[1])
protocol = sys.argv[2] if len(sys.argv) > 2 else "2"
stage = f"diagnosis/seed/small/all/protocol{protocol}/half-step"
# the baseline's centre and steps: no effect, not a validation run (seeds from 100, doe.diagnosis)
runs = [(s, json.loads(i), json.loads(o)) for s, i, o in
        store.execute("select seed, inputs, outputs from runs where stage=? and seed < 100", (stage,))
        if not any(k.startswith("effect:") for k in json.loads(i))]
twins = [(json.loads(i), json.loads(o)) for i, o in
         store.execute("select inputs, outputs from runs where stage=?", ("twin/" + stage,))]
names = sorted(runs[0][1])
keys = sorted(k for k in runs[0][2] if np.isfinite(runs[0][2][k]))
centre_theta = {n: min(r[1][n] for r in runs) for n in names}
is_centre = lambda th: all(abs(th[n] - centre_theta[n]) < 1e-12 for n in names)
centre = [r for r in runs if is_centre(r[1])]
base = next(r for r in centre if r[0] == 0)
Y = np.array([[r[2][k] for k in keys] for r in centre])
y0, sd = Y.mean(0), Y.std(0, ddof=1)
J, steps = np.zeros((len(keys), len(names))), {}
for s, th, out in runs:
    if is_centre(th):
        continue
    (n,) = [n for n in names if abs(th[n] - centre_theta[n]) > 1e-12]
    J[:, names.index(n)] = (np.array([out[k] for k in keys]) - np.array([base[2][k] for k in keys])) / (th[n] - centre_theta[n])
T = np.array([[th[n] - centre_theta[n] for n in names] for th, _ in twins])
R = np.array([[o.get(k, np.nan) for k in keys] for _, o in twins]) - (y0 + T @ J.T)
print(f"{len(centre)} centre replicates, {len(twins)} twins ({stage})")
print(f"{'response':45s} {'centre sd':>10s} {'twin resid sd':>13s} {'ratio':>6s}")
for k, key in enumerate(keys):
    r = R[:, k][np.isfinite(R[:, k])]
    plug = sd[k] * np.sqrt(1 + 1 / len(centre))
    ratio = np.std(r, ddof=1) / plug if plug > 0 else np.inf
    print(f"{key:45s} {sd[k]:10.4g} {np.std(r, ddof=1):13.4g} {ratio:6.2f}")
