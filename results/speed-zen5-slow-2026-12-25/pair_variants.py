"""Three variants of the pair pass against the engine's `pair_forces`, on the same settled dense
piles, one thread, the variants and sizes interleaved (order reversed every other round):
  packed    one (n, 11) row a sphere [x, vp, wp, radius, mass] instead of five arrays (bit-identical)
  slots     the packed rows, and a pair's results in one (slots, 7) row instead of three arrays
  fastmath  the engine's kernel compiled with numba's fastmath (not bit-identical)
usage (repository root): python results/speed-zen5-slow-2026-12-25/pair_variants.py 2000 20000 200000
prints per size the median ns a sphere of each, and each variant's median ratio to the engine's."""
import sys, time, math
import numpy as np
from numba import njit, prange
sys.path.insert(0, '.')
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.kernels.forces import pair_forces
from dem.kernels.laws import ROLL_EPSD, contact_law
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads

# The two packed-row kernels differ only in where a pair's results go: one source, two instances.
PACKED_PAIR_PASS = """
def {name}(pk, moment, material, locked, nb_start, nb_j, hist, table, rolling, dt,
                own_f, own_t, own_c, {slot_args}, touching):
    n = pk.shape[0]
    for i in prange(n):
        sfx = sfy = sfz = stx = sty = stz = sc = 0.0
        fixed_i = locked[i] == 2
        ri = pk[i, 9]
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            rx = pk[i, 0] - pk[j, 0]
            ry = pk[i, 1] - pk[j, 1]
            rz = pk[i, 2] - pk[j, 2]
            d2 = rx * rx + ry * ry + rz * rz
            rj = pk[j, 9]
            rsum = ri + rj
            if d2 >= rsum * rsum or d2 == 0.0 or (fixed_i and locked[j] == 2):
                if touching[k]:
                    touching[k] = 0
                    for c in range(hist.shape[1]):
                        hist[k, c] = 0.0
                continue
            touching[k] = 1
            d = math.sqrt(d2)
            inv_d = 1.0 / d
            nx, ny, nz = rx * inv_d, ry * inv_d, rz * inv_d
            delta = rsum - d
            a_i = ri - 0.5 * delta
            a_j = rj - 0.5 * delta
            r_star = ri * rj / rsum
            mi, mj = pk[i, 10], pk[j, 10]
            ir_i = ir_j = 0.0
            if rolling == ROLL_EPSD:
                ir_i = moment[i] + mi * a_i * a_i
                ir_j = moment[j] + mj * a_j * a_j
            if locked[j] == 2:
                m_star = mi
                ir_j = -1.0
            elif fixed_i:
                m_star = mj
                ir_i = -1.0
            else:
                m_star = mi * mj / (mi + mj)
            sx = a_i * pk[i, 6] + a_j * pk[j, 6]
            sy = a_i * pk[i, 7] + a_j * pk[j, 7]
            sz = a_i * pk[i, 8] + a_j * pk[j, 8]
            vx = pk[i, 3] - pk[j, 3] - (sy * nz - sz * ny)
            vy = pk[i, 4] - pk[j, 4] - (sz * nx - sx * nz)
            vz = pk[i, 5] - pk[j, 5] - (sx * ny - sy * nx)
            fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, ci, cj = contact_law(
                nx, ny, nz, delta, a_i, a_j, r_star, m_star, vx, vy, vz,
                pk[i, 6], pk[i, 7], pk[i, 8], pk[j, 6], pk[j, 7], pk[j, 8],
                ir_i, ir_j, hist, k, table, material[i], material[j], rolling, dt)
            sfx += fx; sfy += fy; sfz += fz
            stx += tix; sty += tiy; stz += tiz
            sc += ci
{store}
        own_f[i, 0] = sfx; own_f[i, 1] = sfy; own_f[i, 2] = sfz
        own_t[i, 0] = stx; own_t[i, 1] = sty; own_t[i, 2] = stz
        own_c[i] = sc
"""
STORE_THREE = """\
            out_f[k, 0] = fx; out_f[k, 1] = fy; out_f[k, 2] = fz
            out_tj[k, 0] = tjx; out_tj[k, 1] = tjy; out_tj[k, 2] = tjz
            out_c[k] = cj"""
STORE_ROW = """\
            out[k, 0] = fx; out[k, 1] = fy; out[k, 2] = fz
            out[k, 3] = tjx; out[k, 4] = tjy; out[k, 5] = tjz
            out[k, 6] = cj"""


def packed_kernel(name, slot_args, store):
    namespace = dict(math=math, prange=prange, ROLL_EPSD=ROLL_EPSD, contact_law=contact_law)
    exec(PACKED_PAIR_PASS.format(name=name, slot_args=slot_args, store=store), namespace)
    return njit(cache=False, parallel=True, nogil=True)(namespace[name])


pair_packed = packed_kernel("pair_packed", "out_f, out_tj, out_c", STORE_THREE)  # packed rows, three slot arrays
pair_slots = packed_kernel("pair_slots", "out", STORE_ROW)  # packed rows, one (slots, 7) slot row

pair_fast = njit(parallel=True, nogil=True, fastmath=True)(pair_forces.py_func)
set_threads(1)
mats = load_material_card()
sizes = [int(a) for a in sys.argv[1:]]
names = ("engine", "packed", "slots", "fastmath")
def make_case(n):
    """The four kernels on one settled pile of n spheres, each with its own output and history arrays."""
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(300)
    s, nl = sim.state, sim.nlist
    pk = np.ascontiguousarray(np.column_stack([s.x, sim._vp, sim._wp, s.radius, s.mass]))
    args = (sim.table, sim.model.rolling_code, sim.dt)
    own = lambda: [sim._own_f.copy(), sim._own_t.copy(), sim._own_c.copy()]
    o = {k: own() for k in names}
    slots3 = {k: [nl.out_f.copy(), nl.out_tj.copy(), nl.out_c.copy()] for k in ("engine", "packed", "fastmath")}
    out7 = np.zeros((nl.out_f.shape[0], 7))
    h = {k: (nl.hist.copy(), nl.touching.copy()) for k in names}
    fns = {
        "engine": lambda: pair_forces(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start,
                                      nl.partner, h["engine"][0], *args, *o["engine"], *slots3["engine"], h["engine"][1]),
        "packed": lambda: pair_packed(pk, s.moment, s.material, s.locked, nl.start, nl.partner, h["packed"][0], *args,
                                      *o["packed"], *slots3["packed"], h["packed"][1]),
        "slots": lambda: pair_slots(pk, s.moment, s.material, s.locked, nl.start, nl.partner, h["slots"][0], *args,
                                    *o["slots"], out7, h["slots"][1]),
        "fastmath": lambda: pair_fast(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start,
                                      nl.partner, h["fastmath"][0], *args, *o["fastmath"], *slots3["fastmath"], h["fastmath"][1]),
    }
    for f in fns.values():
        f()
    same = lambda k: all(np.array_equal(a, b) for a, b in zip(o["engine"], o[k])) and np.array_equal(h["engine"][0], h[k][0])
    m = np.flatnonzero(h["engine"][1][: nl.partner.shape[0]])  # the touching pairs' slots (no others are written)
    print(n, "bit-identical to the engine after one pass:", {k: same(k) for k in names[1:]},
          "slot rows:", np.array_equal(out7[m, :3], slots3["engine"][0][m])
          and np.array_equal(out7[m, 3:6], slots3["engine"][1][m]) and np.array_equal(out7[m, 6], slots3["engine"][2][m]),
          "largest relative difference of fastmath's results:",
          max(float(np.max(np.abs(a - b)) / np.max(np.abs(a))) for a, b in zip(o["engine"], o["fastmath"])), flush=True)
    return fns


cases = {n: make_case(n) for n in sizes}
res = {n: {k: [] for k in names} for n in sizes}
for r in range(10):
    for n in sizes:
        reps = max(3, 600_000 // n)
        for k in (names if r % 2 == 0 else names[::-1]):
            fn = cases[n][k]
            t0 = time.perf_counter()
            for _ in range(reps):
                fn()
            res[n][k].append((time.perf_counter() - t0) / reps / n * 1e9)
for n in sizes:
    base = np.array(res[n]["engine"])
    print(n, "ns a sphere:", {k: round(float(np.median(v)), 1) for k, v in res[n].items()},
          "median ratio to engine:", {k: round(float(np.median(np.array(res[n][k]) / base)), 3) for k in names[1:]}, flush=True)
