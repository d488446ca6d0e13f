"""The elongation effect's timestep against the sphere battery's: dt at 0.2 of the critical time for 50 seeds of
each aspect ratio (two-sphere clumps of the seed's volume), and the critical time over the Rayleigh time.
usage: NUMBA_NUM_THREADS=1 python elongation_step.py > elongation_step.txt"""
from dem.rigs.twin import BatterySimulator
from dem.effects import with_effect, seed_pour
from dem.rigs.specimen import seed_radius_m, simulation
from dem.rigs.lifting_cylinder import build_particles, random_pack_cylinder
from dem.walls import Plane
import numpy as np
for a in (1.0, 1.2, 1.5, 1.625):
    spec = BatterySimulator().spec({})
    if a > 1: spec = with_effect(spec, "elongation", a)
    rng = np.random.default_rng(0)
    pour = seed_pour(spec, 50, seed_radius_m(), rng)
    c = random_pack_cylinder(pour.bounding_radii(), 0.01, 0.001, 1.0, rng)
    st, b = build_particles(pour, spec.materials, c, rng)
    sim = simulation(spec, st, [Plane([0,0,0],[0,0,1], material="steel")], b, dt_fraction=0.2)
    print(a, "t_critical/t_rayleigh", sim.t_critical / sim.t_rayleigh, "dt", sim.dt)
