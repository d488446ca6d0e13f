"""Two engine trees in one process, the same dense pile in each, timed in alternating chunks.
usage: python abpair.py TREE_A TREE_B ROLLING N [N ...]  -> per N: median rate A, B (M p-s/s), median B/A of pairs"""
import sys, time, json, importlib
import numpy as np

def load(tree):
    for k in [k for k in sys.modules if k.split('.')[0] in ('dem', 'shapes', 'app', 'doe')]:
        del sys.modules[k]
    sys.path.insert(0, tree)
    mods = {name: importlib.import_module(name) for name in
            ('app.commands.pile', 'dem.bench', 'dem.contact', 'dem.materials', 'dem.simulation')}
    sys.path.pop(0)
    return mods

A, B = load(sys.argv[1]), load(sys.argv[2])
rolling = sys.argv[3]
A['dem.simulation'].set_threads(1)
for n in map(int, sys.argv[4:]):
    sims = []
    for m in (A, B):
        mats = m['dem.materials'].load_material_card()
        r = m['app.commands.pile'].seed_radius_m(m['dem.materials'].DEFAULT_MATERIAL_CARD)
        state, walls = m['dem.bench'].dense_pile(mats, n, r)
        sim = m['dem.simulation'].Simulation(state, mats, m['dem.contact'].ContactModel(rolling=rolling), walls=walls)
        sim.run(300)
        sims.append(sim)
    chunk = max(20, 1_000_000 // n)
    ra, rb = [], []
    for _ in range(16):
        for sim, rates in ((sims[0], ra), (sims[1], rb)):
            t0 = time.perf_counter(); sim.run(chunk); rates.append(n * chunk / (time.perf_counter() - t0) / 1e6)
    same = bool(np.array_equal(sims[0].state.x[np.argsort(sims[0].state.ids)], sims[1].state.x[np.argsort(sims[1].state.ids)]))
    ratio = np.array(rb) / np.array(ra)
    print(n, "A", round(float(np.median(ra)), 2), "max", round(max(ra), 2), "| B", round(float(np.median(rb)), 2),
          "max", round(max(rb), 2), "| B/A median", round(float(np.median(ratio)), 3), "iqr",
          np.round(np.percentile(ratio, [25, 75]), 3).tolist(), "| same x:", same, flush=True)
