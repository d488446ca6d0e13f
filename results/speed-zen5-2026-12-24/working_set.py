"""The engine's arrays (state, neighbour list, simulation buffers) for the dense pile at each N, in MB.
usage: PYTHONPATH=. python results/speed-zen5-2026-12-24/working_set.py 20000 200000 (output: working_set.txt)"""
import sys, numpy as np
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
    sim.run(50)
    tot = {}
    for owner, name in ((sim.state, "state"), (sim.nlist, "nlist"), (sim, "sim")):
        tot[name] = sum(v.nbytes for v in vars(owner).values() if isinstance(v, np.ndarray))
    print(n, {k: round(v / 1e6, 1) for k, v in tot.items()}, "MB total", round(sum(tot.values()) / 1e6, 1))
