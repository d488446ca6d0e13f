"""clump_step_ratio of every clump template of the 13th surface pile's mixture pour (seed
1446155734), damped as against the steel plate (the pair's restitution; m* = the body's mass)."""
import math
import numpy as np
from dem.rigs.calibration import load_calibration_config
from dem.contact import damping_ratio_from_restitution, effective_moduli
from dem.timestep import clump_step_ratio

cfg = load_calibration_config("mixture", "results/mixture-probe-2026-12-22/mixture-closure.toml")
sim = cfg.simulator
pour = sim.pour(1446155734)
mats = sim.materials()
steel = mats.material("steel")
for key, t in sorted(pour.templates.items()):
    if len(t.radii_m) == 1:
        continue
    name = key.split("/")[0]
    m = mats.material(name)
    e = mats.pair(name, "steel").restitution
    E, G = effective_moduli(m.poisson_ratio, m.youngs_modulus_pa, steel.poisson_ratio, steel.youngs_modulus_pa)
    ratio = clump_step_ratio(t.centres_m, t.radii_m, t.mass_kg, t.principal_moments_kg_m2, t.density_kg_m3,
                             damping_ratio_from_restitution(e), 4 * G / E)
    print(f"{key:40s} spheres {len(t.radii_m):3d}  r {t.radii_m.min()*1e3:.3f}-{t.radii_m.max()*1e3:.3f} mm  e {e:.2f}  ratio {ratio:.3f}")
