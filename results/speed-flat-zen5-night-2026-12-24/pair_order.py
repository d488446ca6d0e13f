"""pair_forces (the engine's kernel) on a settled dense pile under two row orders: the engine's
cell order (z, y, x) and a Morton (Z-curve) order of the same cells. Each pair keeps its owner
particle; only the rows are renumbered, so the kernel does the same arithmetic on the same pairs.
usage: NUMBA_NUM_THREADS=1 python pair_order.py N [N ...]   (ns a sphere, median of rounds)"""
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


def spread(v):
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
    out = np.zeros_like(v)
    for b in range(21):
        out |= ((v >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b)
    return out


for n in map(int, sys.argv[1:]):
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(300)
    s, nl = sim.state, sim.nlist
    m = nl.partner.shape[0]
    i_of = np.repeat(np.arange(n), np.diff(nl.start))
    j_of = nl.partner.astype(np.int64)
    h = 2.0 * float(s.radius.max()) + sim.skin
    c = np.floor((s.x - s.x.min(0)) / h).astype(np.int64)
    orders = {"engine": np.arange(n),
              "morton": np.argsort(spread(c[:, 0]) | (spread(c[:, 1]) << np.uint64(1)) | (spread(c[:, 2]) << np.uint64(2)),
                                   kind="stable")}
    cases = {}
    for name, order in orders.items():
        new = np.empty(n, np.int64)
        new[order] = np.arange(n)
        a, b = new[i_of], new[j_of]
        k = np.argsort(a, kind="stable")  # owners' pairs together, each row's pairs in the engine's order
        start = np.zeros(n + 1, np.int64)
        np.add.at(start, a + 1, 1)
        start = np.cumsum(start)
        arrays = dict(x=s.x[order].copy(), vp=sim._vp[order].copy(), wp=sim._wp[order].copy(), radius=s.radius[order].copy(),
                      mass=s.mass[order].copy(), moment=s.moment[order].copy(), material=s.material[order].copy(),
                      locked=s.locked[order].copy(), start=start, nb_j=b[k].astype(np.int32), hist=nl.hist[k].copy(),
                      own_f=np.zeros((n, 3)), own_t=np.zeros((n, 3)), own_c=np.zeros(n), out_f=np.zeros((m, 3)),
                      out_tj=np.zeros((m, 3)), out_c=np.zeros(m), touching=nl.touching[:m][k].copy())
        span = np.abs(np.repeat(np.arange(n), np.diff(start)) - b[k])
        cases[name] = (arrays, np.median(span), np.percentile(span, 90))

    def call(A):
        pair_forces(A["x"], A["vp"], A["wp"], A["radius"], A["mass"], A["moment"], A["material"], A["locked"], A["start"],
                    A["nb_j"], A["hist"], sim.table, sim.model.rolling_code, sim.dt, A["own_f"], A["own_t"], A["own_c"],
                    A["out_f"], A["out_tj"], A["out_c"], A["touching"])
    times = {name: [] for name in cases}
    reps = max(3, 400_000 // n)
    for _ in range(10):
        for name, (A, _, _) in cases.items():
            call(A)
            t0 = time.perf_counter()
            for _ in range(reps):
                call(A)
            times[name].append((time.perf_counter() - t0) / reps / n * 1e9)
    ratio = np.array(times["morton"]) / np.array(times["engine"])
    for name, (A, med, p90) in cases.items():
        print(f"n {n:>7} {name:7s} median |i-j| {med:6.0f} 90% {p90:6.0f}: pair_forces {np.median(times[name]):6.1f} ns a sphere "
              f"(min {min(times[name]):.1f})", flush=True)
    print(f"n {n:>7} morton/engine time, median of rounds {np.median(ratio):.3f} quartiles {np.round(np.percentile(ratio, [25, 75]), 3).tolist()}", flush=True)
