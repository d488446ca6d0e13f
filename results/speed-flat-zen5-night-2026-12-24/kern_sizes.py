"""Per-kernel cost per sphere (ns) at several N, interleaved in one process, one thread."""
import sys, time
import numpy as np
sys.path.insert(0, '.')
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.kernels.forces import gather_walls_kick, kick_drift, pair_forces
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
set_threads(1)
mats = load_material_card()
sizes = [int(a) for a in sys.argv[1:]]
cases = {}
for n in sizes:
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(300)
    s, nl, wl = sim.state, sim.nlist, sim.walls
    mf, mt, mc = sim._mesh_out
    v0, w0, x0 = s.v.copy(), s.w.copy(), s.x.copy()
    vv, ww, xx = s.v.copy(), s.w.copy(), s.x.copy()
    def pair(s=s, nl=nl, sim=sim):
        pair_forces(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner,
                    nl.hist, sim.table, sim.model.rolling_code, sim.dt, sim._own_f, sim._own_t, sim._own_c,
                    nl.out_f, nl.out_tj, nl.out_c, nl.touching)
    def gather(s=s, nl=nl, sim=sim, wl=wl, mf=mf, mt=mt, mc=mc, vv=vv, ww=ww):
        gather_walls_kick(s.x, vv, ww, sim._vp, sim._wp, s.f, s.t, s.radius, s.mass, s.moment,
                          s.material, s.locked, s.body, nl.rev_start, nl.rev_k, sim._own_f, sim._own_t, sim._own_c,
                          nl.out_f, nl.out_tj, nl.out_c, nl.touching, sim._wall_start, sim._wall_cand,
                          wl.kind, wl.geom, wl.vel, wl.mat, sim.wall_hist, sim.wall_touching, mf, mt, mc, sim.table,
                          sim.model.rolling_code, sim.dt, sim.gravity, sim._drag)
    def kick(s=s, sim=sim, vv=vv, ww=ww, xx=xx):
        kick_drift(xx, vv, ww, s.f, s.t, s.mass, s.moment, s.locked, s.body, sim._x_ref, sim.dt,
                   0.5 * sim.skin, sim._vp, sim._wp, 1.0)
    cases[n] = dict(pair=pair, gather=gather, kick=kick, step=lambda sim=sim: sim._step(), slots=nl.partner.shape[0] / n)
res = {n: {k: [] for k in ("pair", "gather", "kick", "step")} for n in sizes}
for _ in range(8):
    for n in sizes:
        reps = max(3, 600_000 // n)
        for k in ("pair", "gather", "kick", "step"):
            fn = cases[n][k]; fn()
            t0 = time.perf_counter()
            for _ in range(reps):
                fn()
            res[n][k].append((time.perf_counter() - t0) / reps / n * 1e9)
for n in sizes:
    print(f"n {n:>7} slots/sphere {cases[n]['slots']:.2f}: " + ", ".join(f"{k} {np.median(v):.1f} (min {min(v):.1f})" for k, v in res[n].items()), "ns/sphere", flush=True)
