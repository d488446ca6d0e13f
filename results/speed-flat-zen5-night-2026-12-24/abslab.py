"""One tree, the same dense pile under several slab_rows, timed in alternating chunks (one thread).
usage: python abslab.py ROLLING N SLAB [SLAB ...]   (first SLAB is the reference)"""
import sys, time
import numpy as np
sys.path.insert(0, '.')
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
threads = int(__import__('os').environ.get('T', 1))
set_threads(threads)
mats = load_material_card()
rolling, n = sys.argv[1], int(sys.argv[2])
slabs = [int(a) for a in sys.argv[3:]]
sims = []
for sr in slabs:
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(rolling=rolling), walls=walls, slab_rows=sr)
    sim.run(300)
    sims.append(sim)
chunk = max(20, 1_000_000 // n)
rates = [[] for _ in sims]
for _ in range(int(__import__('os').environ.get('R', 14))):
    for sim, r in zip(sims, rates):
        t0 = time.perf_counter(); sim.run(chunk); r.append(n * chunk / (time.perf_counter() - t0) / 1e6)
ref = np.array(rates[0])
x0 = sims[0].state.x[np.argsort(sims[0].state.ids)]
for sr, sim, r in zip(slabs, sims, rates):
    same = bool(np.array_equal(sim.state.x[np.argsort(sim.state.ids)], x0))
    print(f"n {n} threads {threads} slab_rows {sr:>10} slabs {len(sim._slabs) - 1:>3}: median {np.median(r):.2f} max {max(r):.2f} M/s;"
          f" ratio to first, median of pairs {np.median(np.array(r) / ref):.3f} iqr {np.round(np.percentile(np.array(r) / ref, [25, 75]), 3).tolist()}; same x {same}", flush=True)
