"""Deposits whose angle is known by construction, to check the pile reader (dem.measure) against.

`carved_cone`: centres of a random packing kept below a cone. The packing is Poisson-disk
sampled (scipy.stats.qmc, minimum spacing 0.98 diameters, packing fraction about 0.33), one
16-diameter cube tiled as often as the cone needs, so its surface is irregular the way a
poured pile's is, not terraced like a lattice's. Centres (not sphere tops) are cut at the cone,
so sphere tops stand up to a radius above it: a uniform offset, which the chord reading ignores.
"""
from __future__ import annotations

import math

import numpy as np

from dem.measure import measure_pile_angle

_TILE_DIAMETERS = 16


def carved_cone(angle_deg: float, height_d: float, seed: int, diameter_m: float = 1.5e-3) -> np.ndarray:
    """(n, 3) sphere centres filling the cone z <= H - r tan(angle), H = height_d diameters,
    above the plate z = 0 (every centre at least a radius up)."""
    if not (0.0 < angle_deg < 90.0) or height_d <= 0.0:
        raise ValueError(f"a cone needs 0 < angle < 90 deg and a positive height (got {angle_deg}, {height_d})")
    from scipy.stats import qmc

    t = math.tan(math.radians(angle_deg))
    h = height_d * diameter_m
    side = _TILE_DIAMETERS * diameter_m
    tile = qmc.PoissonDisk(d=3, radius=0.98 / _TILE_DIAMETERS, seed=seed).fill_space() * side
    n = int(math.ceil(2.0 * (h / t + 2.0 * diameter_m) / side))
    nz = int(math.ceil(h / side))
    p = np.concatenate([tile + side * np.array([i, j, k]) for i in range(n) for j in range(n) for k in range(nz)])
    p[:, :2] -= n * side / 2.0
    r = np.hypot(p[:, 0], p[:, 1])
    return p[(p[:, 2] >= 0.5 * diameter_m) & (p[:, 2] <= h - r * t)]


def reader_accuracy(angles_deg=(15.0, 25.0, 35.0), heights_d=(4.0, 5.0, 6.0, 10.0), packings: int = 4,
                    diameter_m: float = 1.5e-3) -> list[dict]:
    """Every reading of dem.measure on carved cones: one row per (height, angle), the mean and
    sd over `packings` random packings of the flank fit, the cone cross-check and the chord, with
    the number of sides and piles each could read."""
    rows = []
    for h in heights_d:
        for a in angles_deg:
            reads = {"flank": [], "cone": [], "chord": []}
            sides, n_spheres = [], []
            for seed in range(packings):
                x = carved_cone(a, h, seed, diameter_m)
                pile = measure_pile_angle(x, np.full(len(x), 0.5 * diameter_m))
                reads["flank"].append(pile.angle_deg)
                reads["cone"].append(pile.cone_angle_deg)
                reads["chord"].append(pile.chord_angle_deg)
                sides.append(int(np.isfinite(pile.angles_by_side_deg).sum()))
                n_spheres.append(len(x))
            row = {"height_d": h, "angle_deg": a, "spheres": int(np.mean(n_spheres)), "mean_sides_read": float(np.mean(sides))}
            for name, v in reads.items():
                v = np.asarray(v, float)
                ok = v[np.isfinite(v)]
                row[f"{name}_deg"] = float(ok.mean()) if len(ok) else None
                row[f"{name}_sd_deg"] = float(ok.std(ddof=1)) if len(ok) > 1 else None
                row[f"{name}_piles_read"] = int(len(ok))
            rows.append(row)
    return rows
