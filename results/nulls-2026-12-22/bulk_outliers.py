"""The null twins' bulk densities against their seed-seed rolling friction: the outliers sit
among the lowest. usage: python bulk_outliers.py STORE.sqlite"""
import json, sqlite3, sys
import numpy as np
from scipy import stats

rows = sqlite3.connect(sys.argv[1]).execute("select seed, inputs, outputs from runs where stage like 'twin/%'").fetchall()
mu = np.array([json.loads(i)["seed-seed.rolling_friction"] for _, i, _ in rows])
rho = np.array([json.loads(o)["bulk_density.density_kg_m3"] for _, _, o in rows])
dense = rho > 640.0
low = mu < 0.0222
print(f"{len(rows)} twins; bulk density of the rest {rho[~dense].min():.1f}-{rho[~dense].max():.1f} kg/m^3; dense "
      f"{np.round(np.sort(rho[dense]), 1).tolist()} at seed-seed mu_r {np.round(mu[dense], 4).tolist()}")
print(f"seed-seed mu_r < 0.0222: {dense[low].sum()} dense of {low.sum()}; above: {dense[~low].sum()} of {(~low).sum()}; "
      f"Fisher exact p {stats.fisher_exact([[dense[low].sum(), low.sum() - dense[low].sum()], [dense[~low].sum(), (~low).sum() - dense[~low].sum()]])[1]:.4f}")
