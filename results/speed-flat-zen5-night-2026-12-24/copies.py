"""pair_forces on the simulation's own arrays against fresh copies of the same arrays (same rows,
same values), interleaved: does where the arrays lie in memory change the cost?"""
import sys, time
import numpy as np
sys.path.insert(0, ".")
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.kernels.forces import pair_forces
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
set_threads(1)
mats = load_material_card()
for n in map(int, sys.argv[1:]):
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(300)
    s, nl = sim.state, sim.nlist
    own = [s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner, nl.hist,
           sim._own_f, sim._own_t, sim._own_c, nl.out_f, nl.out_tj, nl.out_c, nl.touching]
    names = "x vp wp radius mass moment material locked start partner hist own_f own_t own_c out_f out_tj out_c touching".split()
    cop = [a.copy() for a in own]
    for nm, a, b in zip(names, own, cop):
        print(nm, a.dtype, a.shape, "own addr mod 4096:", a.ctypes.data % 4096, "copy:", b.ctypes.data % 4096, "C" if a.flags.c_contiguous else "notC")
    def call(A):
        pair_forces(*A[:11], sim.table, sim.model.rolling_code, sim.dt, *A[11:])
    t = {"own": [], "copy": []}
    reps = max(3, 400_000 // n)
    for _ in range(10):
        for name, A in (("own", own), ("copy", cop)):
            call(A); t0 = time.perf_counter()
            for _ in range(reps):
                call(A)
            t[name].append((time.perf_counter() - t0) / reps / n * 1e9)
    print(n, {k: round(float(np.median(v)), 1) for k, v in t.items()}, "ratio own/copy", round(float(np.median(np.array(t["own"]) / np.array(t["copy"]))), 3), flush=True)
