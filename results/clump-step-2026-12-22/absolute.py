"""Absolute stable steps (in Rayleigh times) at a relative overlap eps, every exposed axis point in
contact against steel (m* = body mass): a free sphere of each material, and the pour's clumps."""
import math, sys
import numpy as np
from dem.contact import damping_ratio_from_restitution, effective_moduli
from dem.materials import load_material_card
from dem.timestep import exposed_contact_points, rigid_contact_matrices, verlet_step_limit, rayleigh_time
from shapes import stalk_template

mats = load_material_card()
steel = mats.material("steel")

def limit(centres, radii, m, moments, name, eps, fv):
    mat = mats.material(name)
    E, G = effective_moduli(mat.poisson_ratio, mat.youngs_modulus_pa, steel.poisson_ratio, steel.youngs_modulus_pa)
    beta = damping_ratio_from_restitution(mats.pair(name, "steel").restitution)
    pts, nrm, owner = exposed_contact_points(centres, radii)
    k = 2 * E * np.sqrt(radii[owner] ** 2 * eps)
    K, C = rigid_contact_matrices(pts, nrm, k, 4 * G / E, m, beta)
    return verlet_step_limit(np.r_[m, m, m, moments], K, C, fv) / rayleigh_time(float(radii.min()), mat)

for eps in (0.001, 0.01, 0.05):
    for name in ("seed", "stalk"):
        mat = mats.material(name); r = 0.75e-3; m = mat.density_kg_m3 * 4 / 3 * math.pi * r**3
        print(f"eps {eps}: free {name} sphere, 6 contacts, predicted v: {limit(np.zeros((1, 3)), np.array([r]), m, np.full(3, 0.4*m*r*r), name, eps, 'predicted'):.3f} T_R")
    for L in (3, 7.5, 12):
        t = stalk_template(L * 1e-3, 1.5e-3)
        print(f"eps {eps}: stalk {L} x 1.5 mm ({len(t.radii_m)} spheres), half-step v: "
              f"{limit(t.centres_m, t.radii_m, t.mass_kg, t.principal_moments_kg_m2, 'stalk', eps, 'half-step'):.3f} T_R")
