"""Time each kernel of a step on the dense settled pile (dem.bench.dense_pile), in isolation.

    N=20000 python results/speed-zen2-2026-12-18/breakdown.py THREADS

Runs on the engine before the wall candidate lists (commit 154e91e) and after them. The
gather and kick are timed on copies of v and w (the copies' cost is taken off), so the pile
does not move between repetitions; `step` is the whole step, timed over 1,000 real steps.
"""
import os
import sys
import time

import numpy as np

from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.kernels.forces import gather_walls_kick, kick_drift, pair_forces
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads

set_threads(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
mats = load_material_card()
n = int(os.environ.get("N", 20000))
state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
sim = Simulation(state, mats, ContactModel(), walls=walls)
sim.run(500)
s, nl, wl = sim.state, sim.nlist, sim.walls
mf, mt, mc = sim._mesh_out
candidates = (sim._wall_start, sim._wall_cand) if hasattr(sim, "_wall_start") else ()
K = 500


def per_call(fn):
    fn()
    t0 = time.perf_counter()
    for _ in range(K):
        fn()
    return (time.perf_counter() - t0) / K


def pair():
    pair_forces(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner,
                nl.hist, sim.table, sim.model.rolling_code, sim.dt, sim._own_f, sim._own_t, sim._own_c,
                nl.out_f, nl.out_tj, nl.out_c, nl.touching)


def gather():
    gather_walls_kick(s.x, s.v.copy(), s.w.copy(), sim._vp, sim._wp, s.f, s.t, s.radius, s.mass, s.moment,
                      s.material, s.locked, s.body, nl.rev_start, nl.rev_k, sim._own_f, sim._own_t, sim._own_c,
                      nl.out_f, nl.out_tj, nl.out_c, nl.touching, *candidates, wl.kind, wl.geom, wl.vel, wl.mat,
                      sim.wall_hist, sim.wall_touching, mf, mt, mc, sim.table, sim.model.rolling_code, sim.dt,
                      sim.gravity, sim._drag)


xc = s.x.copy()


def kick():
    kick_drift(xc, s.v.copy(), s.w.copy(), s.f, s.t, s.mass, s.moment, s.locked, s.body, sim._x_ref, sim.dt,
               0.5 * sim.skin, sim._vp, sim._wp, 1.0)


copies = per_call(lambda: (s.v.copy(), s.w.copy()))
t_pair, t_gather, t_kick = per_call(pair), per_call(gather) - copies, per_call(kick) - copies
builds = sim.nlist.builds
t0 = time.perf_counter()
sim.run(1000)
t_step = (time.perf_counter() - t0) / 1000
t0 = time.perf_counter()
for _ in range(20):
    sim._rebuild()
t_rebuild = (time.perf_counter() - t0) / 20
m = sim.nlist.partner.shape[0]
print(f"n {n}, listed pairs {m} ({m / n:.2f} a particle), {sim.nlist.builds - builds - 20} rebuilds in 1,000 steps")
print(f"step {t_step * 1e3:.3f} ms ({n / t_step / 1e6:.2f} M particle-steps/s); pair_forces {t_pair * 1e3:.3f}, "
      f"gather_walls_kick {t_gather * 1e3:.3f}, kick_drift {t_kick * 1e3:.3f}, one rebuild {t_rebuild * 1e3:.2f} ms")
