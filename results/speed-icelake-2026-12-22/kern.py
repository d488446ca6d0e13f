"""Kernel times on the dense settled pile, for the engine on PYTHONPATH (old or slot layout)."""
import os, sys, time
import numpy as np
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
import dem.kernels.forces as F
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
slots = hasattr(F, "SLOT_WIDTH")

def per_call(fn, blocks=15, each=20):
    """The fastest of `blocks` blocks: the least disturbed by the host."""
    fn()
    best = float("inf")
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(each):
            fn()
        best = min(best, (time.perf_counter() - t0) / each)
    return best

if slots:
    tail_p = (nl.rev_slot, nl.slots, nl.touching)
    import inspect
    mid_g = ((nl.rev_start, nl.rev_slot) if "rev_slot" in inspect.signature(F.gather_walls_kick.py_func).parameters
             else (nl.rev_start,)) + (sim._own_f, sim._own_t, sim._own_c, nl.slots)
else:
    tail_p = (nl.out_f, nl.out_tj, nl.out_c, nl.touching)
    mid_g = (nl.rev_start, nl.rev_k, sim._own_f, sim._own_t, sim._own_c, nl.out_f, nl.out_tj, nl.out_c, nl.touching)

def pair():
    F.pair_forces(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner,
                  nl.hist, sim.table, sim.model.rolling_code, sim.dt, sim._own_f, sim._own_t, sim._own_c, *tail_p)

vc, wc = s.v.copy(), s.w.copy()
def gather():
    F.gather_walls_kick(s.x, vc, wc, sim._vp, sim._wp, s.f, s.t, s.radius, s.mass, s.moment,
                        s.material, s.locked, s.body, *mid_g, sim._wall_start, sim._wall_cand, wl.kind, wl.geom,
                        wl.vel, wl.mat, sim.wall_hist, sim.wall_touching, mf, mt, mc, sim.table,
                        sim.model.rolling_code, sim.dt, sim.gravity, sim._drag)

t_pair, t_gather = per_call(pair), per_call(gather)
t0 = time.perf_counter(); sim.run(1000); t_step = (time.perf_counter() - t0) / 1000
print(f"{'slots' if slots else 'old  '} pair {t_pair*1e3:.3f} gather {t_gather*1e3:.3f} step {t_step*1e3:.3f} ms "
      f"({n / t_step / 1e6:.2f} M) pairs {nl.partner.shape[0]}")
