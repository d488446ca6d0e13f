"""The height a rig's fill needs for each pour (the random fill: random_pack_cylinder's formula;
the lattice: lattice_fill_height), over many seeds' draws: whether the shipped fill top holds
every draw. Seeds are one size, so their fill does not vary; the other components draw theirs.

usage: .venv/bin/python results/mixture-narrow-2026-12-24/fill_heights.py COMPONENT [CONFIG.toml] [N]"""
import sys, time
import numpy as np
sys.path.insert(0, ".")
from dem.rigs.calibration import load_calibration_config
from dem.rigs.lifting_cylinder import RANDOM_FILL_FRACTION, lattice_fill_height

component = sys.argv[1]
config = sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] != "-" else None
n = int(sys.argv[3]) if len(sys.argv) > 3 else 200
cfg = load_calibration_config(component, config)
sim, g = cfg.simulator, cfg.simulator.geometry
r_cyl = 0.5 * g.cylinder_inner_diameter_m
t0 = time.perf_counter()
h = []
for seed in np.random.default_rng(12345).integers(0, 2**32, n):
    pour = sim.pour(int(seed))
    r = pour.bounding_radii()
    if g.fill_packing == "random":
        reach = r_cyl - 1.02 * r.max()
        h.append(np.sum(4 / 3 * np.pi * r**3) / (RANDOM_FILL_FRACTION * np.pi * reach**2) + 2.04 * r.max())
    else:
        h.append(lattice_fill_height(r, r_cyl, pour.long_axes()[1] if g.lay_flat else None))
h = np.array(h) * 1e3
print(f"{component}: {n} pours, {g.fill_packing} fill, cylinder {g.cylinder_inner_diameter_m * 1e3:.0f} mm, "
      f"fill {g.fill_bottom_m * 1e3:.0f}-{g.fill_top_m * 1e3:.0f} mm: needed height {h.min():.0f}-{h.max():.0f} mm, "
      f"median {np.median(h):.0f}, 99th percentile {np.percentile(h, 99):.0f}; "
      f"{np.mean(g.fill_bottom_m * 1e3 + h > g.fill_top_m * 1e3) * 100:.1f}% do not fit ({time.perf_counter() - t0:.0f} s)")
