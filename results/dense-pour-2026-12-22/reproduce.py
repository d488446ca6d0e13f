"""Rerun the poured bulk density of the dense null twins (their stored parameters) at their own DEM
seed and at other seeds: is the dense pour a property of the parameters or of the seed?
usage: NUMBA_NUM_THREADS=1 python reproduce.py STORE.sqlite TWIN_SEED [SEEDS...]"""
import json, sqlite3, sys, time
from dem.rigs import battery
from dem.rigs.discharge import bulk_density
from dem.rigs.twin import BatterySimulator

store, twin = sys.argv[1], int(sys.argv[2])
seeds = [int(s) for s in sys.argv[3:]] or [twin]
row = sqlite3.connect(store).execute("select inputs, outputs from runs where stage like 'twin/%' and seed=?", (twin,)).fetchone()
theta, stored = json.loads(row[0]), json.loads(row[1])["bulk_density.density_kg_m3"]
spec = BatterySimulator().spec(theta)
print(f"twin {twin}: stored {stored:.1f} kg/m^3", flush=True)
for s in seeds:
    t0 = time.perf_counter()
    rho = bulk_density(spec, seed=s, dt_fraction=spec.dt_fraction(battery.BULK_DT_FRACTION), **battery.DENSITY_RUN["small"])
    print(f"  seed {s}: {rho:.1f} kg/m^3 ({time.perf_counter() - t0:.0f} s)", flush=True)
