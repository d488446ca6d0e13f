"""What the whole battery (every test, one lab measurement each, as a twin is measured) can see
under protocol 3, for a material at the surrogate's centre: doe.power.detectability.

    python battery_detectability.py STORE [EFFECTS]

STORE: a run store holding the protocol-3 surrogate (results/nulls-p3-2026-12-22/
bench-diagnose-p3.sqlite, copied: a run on it would add nothing, but keep the record intact).
"""
import sys

import pandas as pd

from app.gap import GapLab

store = sys.argv[1]
effects = tuple(sys.argv[2].split(",")) if len(sys.argv) > 2 else \
    ("cohesion", "polydispersity", "rolling_type_c", "viscoelastic", "air_drag")
lab = GapLab(store=store, effects=effects)
rows = [{"test": k.split(".")[0], "component": "seed", "response": k.split(".", 1)[1], "value": 0.0, "sd": sd}
        for k, sd in lab.sim.real_sd().items()]
pd.set_option("display.width", 250)
pd.set_option("display.max_columns", 20)
pd.set_option("display.float_format", "{:.4g}".format)
for replicates in (10, 100):
    seen = lab.detectability(pd.DataFrame(rows), replicates=replicates)
    print(f"every battery test measured once (and as the mean of {replicates} replicates):")
    print(seen.to_string(index=False))
    print()
