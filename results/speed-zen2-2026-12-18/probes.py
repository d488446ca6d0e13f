"""Where the pair kernel's time goes: variants of dem.kernels.forces.pair_forces, each with one
part of the contact law removed or rewritten, timed against the unchanged kernel on the same
settled pile. The removals are not physics, only cost attribution.

Run from the repository root at commit 154e91e (before the kernel changes of this session):

    git worktree add /tmp/probe 154e91e && cd /tmp/probe
    N=20000 python results/speed-zen2-2026-12-18/probes.py     # (copy the script there first)
    N=20000 python results/speed-zen2-2026-12-18/probes.py --count-sliding

The kernels are cut out of dem/kernels/forces.py and laws.py as text, edited and compiled
from a temporary module, so nothing here duplicates them.
"""
import importlib.util
import os
import sys
import tempfile
import time

import numpy as np

from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads

CAP = """    if ft2 > cap * cap:
        scale = cap / math.sqrt(ft2)"""
VARIANTS = {
    "no history projection": [("hx, hy, hz = _project_keep_length(hist[k, 0], hist[k, 1], hist[k, 2], nx, ny, nz)",
                               "hx, hy, hz = hist[k, 0], hist[k, 1], hist[k, 2]")],
    "no sqrt in the tangential damping": [("gamma_t = -2.0 * _SQRT_5_6 * beta * math.sqrt(s_t * m_star)",
                                           "gamma_t = gamma_n")],
    "no Coulomb cap": [("    if ft2 > cap * cap:", "    if ft2 > 1e300:")],
    "cap without its sqrt and division": [(CAP, "    if ft2 > cap * cap:\n        scale = 0.5")],
    "error_model numpy": [('@njit(parallel=True, nogil=True)\ndef pair_forces',
                           '@njit(parallel=True, nogil=True, error_model="numpy")\ndef pair_forces')],
}


def kernel_source() -> str:
    forces = open("dem/kernels/forces.py").read()
    laws = open("dem/kernels/laws.py").read()
    pf = forces[forces.index("@njit(cache=True, parallel=True, nogil=True)\ndef pair_forces"):
                forces.index('@njit(cache=True, inline="always")\ndef _wall_contact')]
    law = laws[laws.index("ROLL_OFF"):laws.index('@njit(cache=True, inline="always")\ndef wall_contact_law')]
    head = ("import math\nfrom numba import njit, prange\nfrom dem.contact import P_BETA, P_COHESION, P_ESTAR, "
            "P_ETA_R, P_GSTAR, P_MU_R, P_MU_S, P_VISCOUS_TIME\n")
    return (head + law + pf).replace("cache=True, ", "")


def load(name: str, source: str, folder: str):
    path = os.path.join(folder, name + ".py")
    with open(path, "w") as f:
        f.write(source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main():
    set_threads(1)
    mats = load_material_card()
    n = int(os.environ.get("N", 20000))
    state, walls = dense_pile(mats, n, seed_radius_m(DEFAULT_MATERIAL_CARD))
    sim = Simulation(state, mats, ContactModel(), walls=walls)
    sim.run(500)
    s, nl = sim.state, sim.nlist

    def timed(module, repeats=300):
        args = (s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner,
                nl.hist.copy(), sim.table, sim.model.rolling_code, sim.dt, np.zeros((n, 3)), np.zeros((n, 3)),
                np.zeros(n), np.zeros_like(nl.out_f), np.zeros_like(nl.out_tj), np.zeros_like(nl.out_c),
                nl.touching.copy())
        module.pair_forces(*args)
        t0 = time.perf_counter()
        for _ in range(repeats):
            module.pair_forces(*args)
        return (time.perf_counter() - t0) / repeats * 1e3

    base = kernel_source()
    if "--count-sliding" in sys.argv:  # the partner's rolling magnitude slot carries 1 where the cap binds
        source = base.replace(CAP, "    slid = 0.0\n    if ft2 > cap * cap:\n        slid = 1.0\n"
                                   "        scale = cap / math.sqrt(ft2)")
        source = source.replace("return fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, c_i, c_j",
                                "return fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, c_i, slid")
        with tempfile.TemporaryDirectory() as folder:
            counter = load("counter", source, folder)
            out_c = np.zeros_like(nl.out_c)
            counter.pair_forces(s.x, sim._vp, sim._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start,
                                nl.partner, nl.hist.copy(), sim.table, sim.model.rolling_code, sim.dt, np.zeros((n, 3)),
                                np.zeros((n, 3)), np.zeros(n), np.zeros_like(nl.out_f), np.zeros_like(nl.out_tj), out_c,
                                nl.touching.copy())
        m = nl.partner.shape[0]
        print(f"{int(out_c[:m].sum())} of {m} listed pairs slide (at the Coulomb cap)")
        return
    with tempfile.TemporaryDirectory() as folder:
        reference = load("reference", base, folder)
        for label, edits in VARIANTS.items():
            source = base
            for old, new in edits:
                if old not in source:
                    sys.exit(f"{label}: the kernel no longer has {old!r} (run at commit 154e91e)")
                source = source.replace(old, new)
            variant = load("variant_" + str(abs(hash(label))), source, folder)
            t_ref, t_var = timed(reference), timed(variant)
            print(f"{label:38s} reference {t_ref:.3f} ms, variant {t_var:.3f} ms, saves {t_ref - t_var:+.3f} ms")
    m = nl.partner.shape[0]
    print(f"n {n}, {m} listed pairs")


if __name__ == "__main__":
    main()
