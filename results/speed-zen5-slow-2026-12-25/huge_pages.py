"""Does backing every engine array with transparent huge pages speed up a 200,000-sphere pile?
The settled dense pile is timed in chunks of about 2 M particle-steps, three chunks a block; after
the second block every array of the state, the neighbour list and the step buffers larger than
64 KiB is advised MADV_HUGEPAGE and MADV_COLLAPSE (Linux 6.1+), then two more blocks are timed.
Prints the process's resident and huge-page memory (kB) before each block and the chunks' rates.
usage (repository root): NUMBA_NUM_THREADS=1 python results/speed-zen5-slow-2026-12-25/huge_pages.py 200000"""
import ctypes
import re
import sys
import time

import numpy as np

sys.path.insert(0, '.')
from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads

MADV_HUGEPAGE, MADV_COLLAPSE = 14, 25
libc = ctypes.CDLL(None, use_errno=True)
libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]


def memory_kb():
    text = open('/proc/self/smaps_rollup').read()
    return {k: int(v) for k, v in re.findall(r'^(Rss|AnonHugePages):\s+(\d+)', text, re.M)}


def advise(a):
    """madvise the pages an array spans; returns the two calls' results (0 = done) and errno."""
    p = a.__array_interface__['data'][0]
    lo, hi = (p // 4096) * 4096, -(-(p + a.nbytes) // 4096) * 4096
    return libc.madvise(lo, hi - lo, MADV_HUGEPAGE), libc.madvise(lo, hi - lo, MADV_COLLAPSE), ctypes.get_errno()


set_threads(1)
mats = load_material_card()
n = int(sys.argv[1])
state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
sim = Simulation(state, mats, ContactModel(), walls=walls)
sim.run(300)
steps = max(10, 2_000_000 // n)


def rate():
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    return round(n * steps / (time.perf_counter() - t0) / 1e6, 2)


for block in range(4):
    before = memory_kb()
    print('block', block, before, 'M particle-steps/s', [rate() for _ in range(3)], flush=True)
    if block == 1:
        arrays = [(k, a) for o in (sim.state, sim.nlist, sim) for k, a in vars(o).items()
                  if isinstance(a, np.ndarray) and a.nbytes > 64 << 10]
        print('advised:', {k: advise(a) for k, a in arrays})
        print('after advice', memory_kb(), flush=True)
