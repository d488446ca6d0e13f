"""A stalk lying on the steel plate under gravity g, at rest at its Hertz overlap, nudged into a
spin about its own axis: does the engine's step grow or damp it, against the linearised limit?"""
import math, sys
import numpy as np
from dem.clumps import clump_state
from dem.contact import ContactModel, damping_ratio_from_restitution, effective_moduli
from dem.materials import load_material_card
from dem.simulation import Simulation, SimulationDiverged
from dem.timestep import rigid_contact_matrices, verlet_step_limit
from dem.walls import Plane
from shapes import stalk_template

mats = load_material_card()
stalk, steel = mats.material("stalk"), mats.material("steel")
pair = mats.pair("stalk", "steel")
E, G = effective_moduli(stalk.poisson_ratio, stalk.youngs_modulus_pa, steel.poisson_ratio, steel.youngs_modulus_pa)
beta = damping_ratio_from_restitution(pair.restitution)
t = stalk_template(float(sys.argv[1]) * 1e-3, float(sys.argv[2]) * 1e-3)
g = float(sys.argv[3])
n = len(t.radii_m); r = float(t.radii_m[0])
# equal overlap under every sphere: m g / n = 4/3 E* sqrt(r) delta^1.5
delta = (3 * t.mass_kg * g / n / (4 * E * math.sqrt(r))) ** (2 / 3)
k_n = 2 * E * math.sqrt(r * delta)
points = t.centres_m + np.array([0, 0, -(r - delta)])
K, C = rigid_contact_matrices(points, np.tile([0, 0, -1.0], (n, 1)), np.full(n, k_n), 4 * G / E, t.mass_kg, beta)
M = np.r_[np.full(3, t.mass_kg), t.principal_moments_kg_m2]
limit = verlet_step_limit(M, K, C, "half-step")  # clump spheres see the half-kicked velocity (dem/kernels/rigid.py)
print(f"{n} spheres r {r*1e3:.3f} mm, delta {delta*1e6:.2f} um, limit {limit*1e6:.3f} us")
for factor in [float(f) for f in sys.argv[4:]]:
    st, bodies = clump_state([t], [0], [[0, 0, r - delta]], [[1, 0, 0, 0]], mats.index("stalk"))
    bodies.L[0] = np.array([1.0, 0.0, 0.0]) * t.principal_moments_kg_m2[0] * 1.0  # 1 rad/s about the axis
    sim = Simulation(st, mats, ContactModel(rolling="off"), walls=[Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, -g),
                     dt=factor * limit, bodies=bodies, max_speed_m_s=1e3)
    e0 = sim.bodies.kinetic_energy() + 1e-300
    try:
        sim.run(12000)
        growth = sim.bodies.kinetic_energy() / e0
    except SimulationDiverged as err:
        growth = math.inf
    print(f"  dt = {factor:.2f} x limit ({sim.dt/sim.t_rayleigh:.3f} T_R): kinetic energy x {growth:.3g} after 12000 steps")
