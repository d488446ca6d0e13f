"""How far the bulk-density pour's seeds move from the lattice they start on: the cup's bed
after settling, seed by seed, against its start (pack_cylinder). usage:
NUMBA_NUM_THREADS=1 python lattice_memory.py STORE.sqlite TWIN_SEED SEED [fill]   (fill: lattice|random)"""
import json, math, sqlite3, sys
import numpy as np
import dem.rigs.discharge as bulk
from dem.rigs import battery
from dem.rigs.lifting_cylinder import random_pack_cylinder
from dem.rigs.twin import BatterySimulator

store, twin, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
fill = sys.argv[4] if len(sys.argv) > 4 else "lattice"
theta = json.loads(sqlite3.connect(store).execute(
    "select inputs from runs where stage like 'twin/%' and seed=?", (twin,)).fetchone()[0])
spec = BatterySimulator().spec(theta)
run = battery.DENSITY_RUN["small"]
start = {}
orig_pack = bulk.pack_cylinder

def recording_pack(radii, r_in, z0, z1, rng):
    c = orig_pack(radii, r_in, z0, z1, rng) if fill == "lattice" else random_pack_cylinder(radii, r_in, z0, 0.2, rng)
    start["x"] = c.copy()
    return c

bulk.pack_cylinder = recording_pack
orig_settle = bulk.pour_settle
def recording_settle(*a, **k):
    sim = orig_settle(*a, **k)
    start["sim"] = sim
    return sim
bulk.pour_settle = recording_settle
rho = bulk.bulk_density(spec, seed=seed, dt_fraction=spec.dt_fraction(battery.BULK_DT_FRACTION), **run)
sim = start["sim"]
x0, x = start["x"], sim.state.x[np.argsort(sim.state.ids)]
d = 2.0 * float(sim.state.radius.max())
horiz = np.hypot(*(x - x0)[:, :2].T) / d
print(f"twin {twin} seed {seed} fill {fill}: {rho:.1f} kg/m^3 (solid fraction {rho / 1200:.3f}); settled at t = "
      f"{sim.time:.3f} s; horizontal move from the start: median {np.median(horiz):.3f} d, 90% {np.quantile(horiz, 0.9):.3f} d; "
      f"bed top {x[:, 2].max() * 1e3:.1f} mm (start {x0[:, 2].max() * 1e3:.1f} mm)")
