import sys, time
import numpy as np
sys.path.insert(0, ".")
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
set_threads(1)
mats = load_material_card()
n = int(sys.argv[1]); k = int(sys.argv[2])
state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
sim = Simulation(state, mats, ContactModel(), walls=walls)
sim.run(300)
a, b, c = [], [], []
for _ in range(8):
    t0 = time.perf_counter(); sim.run(k); a.append((time.perf_counter() - t0) / k)
    t0 = time.perf_counter()
    for _ in range(k):
        sim._step()
    b.append((time.perf_counter() - t0) / k)
    t0 = time.perf_counter(); sim._snapshot(); sim._divergence(); c.append(time.perf_counter() - t0)
print(n, k, "run(k) per step ms", round(np.median(a) * 1e3, 2), "bare _step ms", round(np.median(b) * 1e3, 2), "snapshot+check ms", round(np.median(c) * 1e3, 2))
