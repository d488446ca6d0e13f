"""Critical timestep of Hertzian contacts: the Rayleigh-wave time and the safety check."""
from __future__ import annotations

import math

import numpy as np

from dem.materials import Material

# Above this fraction of the Rayleigh time a run is refused (EDEM's guidance is 20-40 %).
MAX_RAYLEIGH_FRACTION = 0.4


def rayleigh_time(radius_m: float, material: Material) -> float:
    """T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (Li et al. 2005), seconds."""
    nu = material.poisson_ratio
    return math.pi * radius_m * math.sqrt(material.density_kg_m3 / material.shear_modulus_pa) / (0.1631 * nu + 0.8766)


def critical_rayleigh_time(radius: np.ndarray, material_index: np.ndarray, materials: list[Material]) -> float:
    """Smallest Rayleigh time over the particles' materials and radii."""
    best = math.inf
    for m in np.unique(material_index):
        r_min = float(radius[material_index == m].min())
        best = min(best, rayleigh_time(r_min, materials[int(m)]))
    return best


def check_timestep(dt: float, t_rayleigh: float) -> None:
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"timestep {dt} s must be a positive number")
    if dt > MAX_RAYLEIGH_FRACTION * t_rayleigh:
        raise ValueError(
            f"timestep {dt:.3g} s is unsafe: it exceeds {MAX_RAYLEIGH_FRACTION:.0%} of the Rayleigh time "
            f"{t_rayleigh:.3g} s of the softest/smallest particle (limit {MAX_RAYLEIGH_FRACTION * t_rayleigh:.3g} s); "
            f"use a smaller dt or dt_fraction <= {MAX_RAYLEIGH_FRACTION}")



def damped_step_limit(zeta: float, force_velocity: str = "predicted") -> float:
    """Largest w dt at which the engine's velocity Verlet is stable on a linear contact of
    frequency w and damping ratio zeta >= 0 (a = -w^2 x - 2 zeta w u, u the velocity the force
    pass sees): 2 (sqrt(1 + z^2) - z) with z = zeta for the half-step velocity (the classical
    bound) and z = 2 zeta for the predicted one, whose extrapolated velocity acts like twice
    the damping. Derived from the step's amplification matrix (tests/test_dem_timestep.py)."""
    from dem.contact import FORCE_VELOCITIES

    if not (zeta >= 0 and math.isfinite(zeta)):
        raise ValueError(f"damping ratio {zeta} must be a finite number >= 0")
    if force_velocity not in FORCE_VELOCITIES:
        raise ValueError(f"force velocity {force_velocity!r} unknown; choose one of {list(FORCE_VELOCITIES)}")
    z = (1.0 + FORCE_VELOCITIES[force_velocity]) * zeta
    return 2.0 * (math.sqrt(1.0 + z * z) - z)
