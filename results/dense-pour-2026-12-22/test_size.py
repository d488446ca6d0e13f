"""Solid fraction of the bulk-density pour at the test suite's size (400 seeds, 12 mm cup): the card's
seeds from the lattice and from the random fill, and frictionless seeds (static and rolling friction 0
on every pair) from the random fill, which should pack near random close packing (0.64).
usage: NUMBA_NUM_THREADS=1 python test_size.py > test_size.txt"""
import time
from dem.contact import ContactModel
from dem.effects import ModelSpec
from dem.materials import load_material_card
from dem.rigs.discharge import bulk_density

card = load_material_card()
rho_s = card.material("seed").density_kg_m3
frictionless = card
for a, b in (("seed", "seed"), ("seed", "steel")):
    for p in ("static_friction", "rolling_friction"):
        frictionless = frictionless.with_pair_value(a, b, p, 0.0)
for name, mats, fill in (("card", card, "lattice"), ("card", card, "random"), ("frictionless", frictionless, "random")):
    spec = ModelSpec(mats, ContactModel(force_velocity="half-step"))
    for seed in range(4):
        t0 = time.perf_counter()
        rho = bulk_density(spec, n=400, cup_diameter_m=0.012, seed=seed, fill=fill)
        print(f"{name} {fill} seed {seed}: {rho:.1f} kg/m^3, solid fraction {rho / rho_s:.4f} ({time.perf_counter() - t0:.1f} s)", flush=True)
