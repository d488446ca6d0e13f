"""The gather's reverse loop on the dense 200,000-sphere pile's real pairs, under three particle
orders: the engine's cell order (z, y, x), a Morton (Z-curve) order of the same cells, and a random
order (the worst case). Each pair is listed under its lower-index sphere in every order, so only the
access pattern differs."""
import sys, time, numpy as np
from numba import njit
sys.path.insert(0, ".")  # run from the checkout
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
set_threads(1)
N = int(sys.argv[1]) if len(sys.argv) > 1 else 200000
mats = load_material_card()
state, walls = dense_pile(mats, N, seed_radius_m(DEFAULT_MATERIAL_CARD))
sim = Simulation(state, mats, ContactModel(), walls=walls)
sim.run(20)
nl, x = sim.nlist, sim.state.x
n = x.shape[0]
i_of = np.repeat(np.arange(n), np.diff(nl.start)); j_of = nl.partner.astype(np.int64)

def spread(v):
    v = v.astype(np.uint64) & np.uint64(0x1FFFFF); out = np.zeros_like(v)
    for b in range(21):
        out |= ((v >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b)
    return out

h = 2.2 * float(sim.state.radius.max())
c = np.floor((x - x.min(0)) / h).astype(np.int64)
orders = {"cell (engine's z,y,x)": np.lexsort((c[:, 0], c[:, 1], c[:, 2])),
          "morton": np.argsort(spread(c[:, 0]) | (spread(c[:, 1]) << np.uint64(1)) | (spread(c[:, 2]) << np.uint64(2)), kind="stable"),
          "engine as is": np.arange(n)}

def csr(order):
    new = np.empty(n, np.int64); new[order] = np.arange(n)
    a, b = new[i_of], new[j_of]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    k = np.lexsort((hi, lo)); lo, hi = lo[k], hi[k]
    start = np.zeros(n + 1, np.int64); np.add.at(start, lo + 1, 1); start = np.cumsum(start)
    rk = np.argsort(hi, kind="stable"); rs = np.zeros(n + 1, np.int64); np.add.at(rs, hi + 1, 1); rs = np.cumsum(rs)
    return start, hi, rs, rk

@njit
def g_sep(rs, rk, of, ot, oc, to, res):
    for i in range(rs.shape[0] - 1):
        a = b = c = d = e = f = g = 0.0
        for r in range(rs[i], rs[i + 1]):
            k = rk[r]
            if to[k]:
                a -= of[k, 0]; b -= of[k, 1]; c -= of[k, 2]; d += ot[k, 0]; e += ot[k, 1]; f += ot[k, 2]; g += oc[k]
        res[i, 0] = a + b + c; res[i, 1] = d + e + f + g

m = j_of.shape[0]; rng = np.random.default_rng(0)
of = rng.random((m, 3)); ot = rng.random((m, 3)); oc = rng.random(m); to = np.ones(m, np.uint8); res = np.zeros((n, 2))
def t(rs, rk):
    g_sep(rs, rk, of, ot, oc, to, res); t0 = time.perf_counter()
    for _ in range(30): g_sep(rs, rk, of, ot, oc, to, res)
    return (time.perf_counter() - t0) / 30 * 1e3
built = {name: csr(o) for name, o in orders.items()}
for name, (start, hi, rs, rk) in built.items():
    span = np.abs(np.repeat(np.arange(n), np.diff(start)) - hi)
    print(f"{name:24s} median |i-j| {np.median(span):7.0f}  90% {np.percentile(span, 90):7.0f}")
for rnd in range(3):
    print(" ".join(f"{name}: {t(rs, rk):.2f} ms" for name, (start, hi, rs, rk) in built.items()))
