"""A straight cylinder as a chain of overlapping equal spheres (the short-stalk model).

n spheres of the cylinder's radius r sit on its axis, the end centres r in from the ends, so
the chain is exactly as long as the cylinder, with rounded ends. Between two neighbours at
spacing s the surface dips to a ridge of depth  r - sqrt(r^2 - s^2/4);  bounding that depth
by e gives  s <= 2 sqrt(2 r e - e^2),  and n is the fewest spheres that respect it.
"""
from __future__ import annotations

import numpy as np


def ridge_depth(radius_m: float, spacing_m: float) -> float:
    """Depth of the groove between two equal spheres at this centre spacing."""
    return float(radius_m - np.sqrt(max(radius_m**2 - 0.25 * spacing_m**2, 0.0)))


def chain_spheres(length_m: float, diameter_m: float, max_ridge_depth_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n,3) along x, centred at the origin, and radii (n,) of the chain for a cylinder."""
    if not (np.isfinite(length_m) and np.isfinite(diameter_m)) or length_m <= 0.0 or diameter_m <= 0.0:
        raise ValueError(f"stalk length and diameter must be positive, got {length_m!r} m and {diameter_m!r} m")
    r = 0.5 * diameter_m
    if length_m < diameter_m:
        raise ValueError(
            f"a stalk {length_m * 1e3:.3g} mm long and {diameter_m * 1e3:.3g} mm thick is shorter than its "
            "diameter: a sphere chain cannot model it; use a cluster or mesh template instead"
        )
    if not 0.0 < max_ridge_depth_m < r:
        raise ValueError(f"max ridge depth must be between 0 and the radius {r * 1e3:g} mm, got {max_ridge_depth_m * 1e3:g} mm")
    span = length_m - 2.0 * r  # between the end centres
    max_spacing = 2.0 * np.sqrt(2.0 * r * max_ridge_depth_m - max_ridge_depth_m**2)
    n = int(np.ceil(span / max_spacing - 1e-12)) + 1
    x = np.linspace(-0.5 * span, 0.5 * span, n) if n > 1 else np.zeros(1)
    centres = np.zeros((n, 3))
    centres[:, 0] = x
    return centres, np.full(n, r)
