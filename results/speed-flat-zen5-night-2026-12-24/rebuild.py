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
for n in map(int, sys.argv[1:]):
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(500)
    b0 = sim.nlist.builds; sim.run(2000 if n < 100000 else 600); builds = sim.nlist.builds - b0
    steps = 2000 if n < 100000 else 600
    t = []
    for _ in range(5):
        t0 = time.perf_counter(); sim._rebuild(); t.append(time.perf_counter() - t0)
    t1 = time.perf_counter()
    for _ in range(20): sim._step()
    step = (time.perf_counter() - t1) / 20
    print(n, "rebuild ms", round(np.median(t) * 1e3, 2), "builds per 1000 steps", round(builds / steps * 1000, 2), "step ms", round(step * 1e3, 3),
          "rebuild share", round(builds / steps * np.median(t) / step, 4), flush=True)
