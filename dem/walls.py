"""Walls: infinite planes, thin-walled finite cylinders and triangle meshes, each with a
material and a prescribed translational velocity (the lifting cylinder moves up at its lift
speed)."""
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


MAX_MESH_FACES = 200_000
MAX_MESH_EXTENT_M = 10.0


@dataclass
class TriangleMesh:
    """A triangle-mesh wall (e.g. a hopper or a drum) from a trimesh.Trimesh in metres.
    Both faces of each triangle push particles away; the mesh need not be closed."""
    mesh: object
    material: str = "steel"
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def triangles(self) -> np.ndarray:
        vertices = np.asarray(getattr(self.mesh, "vertices", []), dtype=np.float64)
        faces = np.asarray(getattr(self.mesh, "faces", []), dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1:] != (3,) or faces.ndim != 2 or len(faces) == 0:
            raise ValueError("a mesh wall needs vertices (n,3) and at least one triangular face")
        if len(faces) > MAX_MESH_FACES:
            raise ValueError(f"mesh wall has {len(faces)} faces; simplify it below {MAX_MESH_FACES}")
        if not np.isfinite(vertices).all():
            raise ValueError("mesh wall vertices must be finite numbers (metres)")
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise ValueError("mesh wall faces index vertices that do not exist")
        extent = float(np.ptp(vertices, axis=0).max())
        if extent > MAX_MESH_EXTENT_M:
            raise ValueError(f"mesh wall spans {extent:.3g} m: is it in millimetres? Scale it to metres")
        tri = vertices[faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if np.any(area <= 1e-18):
            raise ValueError(f"mesh wall has {int(np.sum(area <= 1e-18))} degenerate (zero-area) faces: repair the mesh")
        return tri


class WallSet:
    """Packed arrays of all walls for the kernels; positions advance with their velocities.
    Primitives (planes, cylinders) are indexed in the order given, meshes apart."""

    def __init__(self, walls, material_index):
        walls = list(walls)
        self.meshes = [w for w in walls if isinstance(w, TriangleMesh)]
        self.walls = [w for w in walls if not isinstance(w, TriangleMesh)]
        n = len(self.walls)
        self.kind = np.zeros(n, dtype=np.int64)
        self.geom = np.zeros((n, 8))
        self.vel = np.zeros((n, 3))
        self.mat = np.zeros(n, dtype=np.int64)
        for k, wall in enumerate(self.walls):
            self.kind[k], self.geom[k] = wall.row()
            self.vel[k] = np.asarray(wall.velocity, dtype=np.float64)
            self.mat[k] = material_index(wall.material)

        tris = [m.triangles() for m in self.meshes]
        self.tri = np.ascontiguousarray(np.concatenate(tris)) if tris else np.zeros((0, 3, 3))
        self.tri_mesh = np.concatenate([np.full(len(t), k, dtype=np.int64) for k, t in enumerate(tris)]) if tris \
            else np.zeros(0, dtype=np.int64)
        self.mesh_vel = np.array([np.asarray(m.velocity, dtype=np.float64) for m in self.meshes]).reshape(-1, 3)
        self.mesh_mat = np.array([material_index(m.material) for m in self.meshes], dtype=np.int64)
        self.mesh_travel = 0.0  # largest mesh displacement since the candidate lists were built
        self.travel = 0.0       # largest plane or cylinder displacement since then (the same role)

    def __len__(self):
        return len(self.walls)

    def set_velocity(self, k: int, velocity) -> None:
        self.vel[k] = np.asarray(velocity, dtype=np.float64)

    def set_mesh_velocity(self, k: int, velocity) -> None:
        self.mesh_vel[k] = np.asarray(velocity, dtype=np.float64)

    def advance(self, dt: float) -> None:
        self.geom[:, 0:3] += self.vel * dt
        if len(self.walls) and np.any(self.vel):
            self.travel += float(np.linalg.norm(self.vel, axis=1).max()) * dt
        if len(self.meshes) and np.any(self.mesh_vel):
            self.tri += (self.mesh_vel[self.tri_mesh] * dt)[:, None, :]
            self.mesh_travel += float(np.linalg.norm(self.mesh_vel, axis=1).max()) * dt
