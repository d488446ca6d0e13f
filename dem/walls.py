"""Walls: infinite planes and thin-walled finite cylinders, each with a material and a
prescribed translational velocity (the lifting cylinder moves up at its lift speed)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dem.kernels.forces import WALL_CYLINDER, WALL_PLANE


def _unit(vec, what):
    vec = np.asarray(vec, dtype=np.float64)
    norm = np.linalg.norm(vec)
    if vec.shape != (3,) or not np.isfinite(norm) or norm == 0:
        raise ValueError(f"{what} must be a non-zero 3-vector, got {vec!r}")
    return vec / norm


@dataclass
class Plane:
    """Infinite one-sided plane through `point` with unit `normal` pointing to the particles."""
    point: np.ndarray
    normal: np.ndarray
    material: str = "steel"
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def row(self):
        g = np.zeros(8)
        g[0:3] = self.point
        g[3:6] = _unit(self.normal, "plane normal")
        return WALL_PLANE, g


@dataclass
class Cylinder:
    """Thin-walled tube of `radius` from `base` along `axis` for `length`: particles touch its
    inner and outer faces and its rims (the closest point of the shell)."""
    base: np.ndarray
    axis: np.ndarray
    radius: float
    length: float
    material: str = "steel"
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def row(self):
        if not (self.radius > 0 and self.length > 0):
            raise ValueError(f"cylinder radius {self.radius} m and length {self.length} m must be > 0")
        g = np.zeros(8)
        g[0:3] = self.base
        g[3:6] = _unit(self.axis, "cylinder axis")
        g[6] = self.radius
        g[7] = self.length
        return WALL_CYLINDER, g


class WallSet:
    """Packed arrays of all walls for the kernels; positions advance with their velocities."""

    def __init__(self, walls, material_index):
        self.walls = list(walls)
        n = len(self.walls)
        self.kind = np.zeros(n, dtype=np.int64)
        self.geom = np.zeros((n, 8))
        self.vel = np.zeros((n, 3))
        self.mat = np.zeros(n, dtype=np.int64)
        for k, wall in enumerate(self.walls):
            self.kind[k], self.geom[k] = wall.row()
            self.vel[k] = np.asarray(wall.velocity, dtype=np.float64)
            self.mat[k] = material_index(wall.material)

    def __len__(self):
        return len(self.walls)

    def set_velocity(self, k: int, velocity) -> None:
        self.vel[k] = np.asarray(velocity, dtype=np.float64)

    def advance(self, dt: float) -> None:
        self.geom[:, 0:3] += self.vel * dt
