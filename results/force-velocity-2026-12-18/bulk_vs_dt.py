"""The small battery's bulk density (kg/m^3) and discharge rates through 6 d and 9 d (g/s) at the
central parameter set, seeds 0 and 1, for one force velocity at the given dt fractions.
Usage: NUMBA_NUM_THREADS=1 python bulk_vs_dt.py predicted|half-step 0.3 0.2 0.1"""
import sys

from dem.rigs import battery, discharge
from dem.rigs.twin import BatterySimulator

force_velocity = sys.argv[1]
spec = BatterySimulator(force_velocity=force_velocity).spec({})
for frac in [float(f) for f in sys.argv[2:]]:
    row = []
    for seed in (0, 1):
        d = discharge.bulk_density(spec, seed=seed, dt_fraction=frac, **battery.DENSITY_RUN["small"])
        q = discharge.discharge_rates(spec, battery.ORIFICES_D, seed=seed, dt_fraction=frac, **battery.DISCHARGE_RUN["small"])
        row.append(f"seed {seed}: {d:.1f} kg/m3, {q[0]:.2f} / {q[1]:.2f} g/s")
    print(force_velocity, frac, " | ".join(row), flush=True)
