"""Poured bulk density and discharge rates from the lattice fill (protocol 2) and the random fill,
at the calibrated card and at null twins' parameters spread over the draw's seed-seed rolling
friction (the three dense twins among them), two DEM seeds each.
usage: NUMBA_NUM_THREADS=1 python compare_fills.py STORE.sqlite > compare_fills.txt"""
import json, sqlite3, sys, time
import numpy as np
from dem.rigs import battery
from dem.rigs.discharge import bulk_density, discharge_rates
from dem.rigs.twin import BatterySimulator

rows = sqlite3.connect(sys.argv[1]).execute("select seed, inputs from runs where stage like 'twin/%'").fetchall()
rows.sort(key=lambda r: json.loads(r[1])["seed-seed.rolling_friction"])
picks = [("card", {})] + [(f"twin {s}", json.loads(i)) for s, i in
                          [rows[k] for k in (0, 4, 9, 15, 45, 90, 135, 182)] + [r for r in rows if r[0] in (6097, 6167, 6179)]]
seen, sim = set(), BatterySimulator()
print("point | seed-seed mu_r | seed-steel mu_s | fill | DEM seed | bulk density kg/m^3 | 6d g/s | 9d g/s | s")
for name, theta in picks:
    if name in seen:
        continue
    seen.add(name)
    spec = sim.spec(theta)
    mu_r = theta.get("seed-seed.rolling_friction", float("nan"))
    mu_w = theta.get("seed-steel.static_friction", float("nan"))
    dtf = spec.dt_fraction(battery.BULK_DT_FRACTION)
    for fill in ("lattice", "random"):
        for seed in (1, 2):
            t0 = time.perf_counter()
            rho = bulk_density(spec, seed=seed, dt_fraction=dtf, fill=fill, **battery.DENSITY_RUN["small"])
            w6, w9 = discharge_rates(spec, battery.ORIFICES_D, seed=seed, dt_fraction=dtf, fill=fill,
                                     **battery.DISCHARGE_RUN["small"])
            print(f"{name} | {mu_r:.4f} | {mu_w:.4f} | {fill} | {seed} | {rho:.1f} | {w6:.2f} | {w9:.2f} | "
                  f"{time.perf_counter() - t0:.0f}", flush=True)
