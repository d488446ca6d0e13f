"""ParticleTemplate: a rigid set of spheres in its principal body frame, with union mass properties.

Body frame: origin at the centre of mass of the union of the spheres, axes along its principal
axes of inertia, moments ascending. A point x_body maps to the frame the spheres were given
in (the "input" frame, e.g. the mesh's) as  x_input = rotation @ x_body + origin_m.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import trimesh

from shapes.union import inertia_from_second_moment, union_moments


@dataclass(frozen=True)
class ParticleTemplate:
    """A multi-sphere particle. Arrays are float64, SI units; frozen (treat arrays as read-only)."""

    name: str
    centres_m: np.ndarray  # (k,3) sphere centres in the body frame
    radii_m: np.ndarray  # (k,)
    density_kg_m3: float
    volume_m3: float  # of the union of the spheres, overlaps counted once
    mass_kg: float
    principal_moments_kg_m2: np.ndarray  # (3,) ascending; body-frame inertia is diag of these
    rotation: np.ndarray  # (3,3) columns: principal axes expressed in the input frame (det +1)
    origin_m: np.ndarray  # (3,) centre of mass in the input frame
    mass_rel_error_estimate: float  # quadrature error estimate of volume and inertia; 0 = exact
    mesh: trimesh.Trimesh | None = None  # boundary the spheres were filled from, in the body frame
    build: dict = field(default_factory=dict)  # how it was made (kind, size, fill settings, sources)

    @property
    def sphere_count(self) -> int:
        return int(len(self.radii_m))

    @property
    def inertia_body_kg_m2(self) -> np.ndarray:
        """Inertia tensor about the centre of mass in the body frame (diagonal)."""
        return np.diag(self.principal_moments_kg_m2)

    @property
    def inertia_input_kg_m2(self) -> np.ndarray:
        """Inertia tensor about the centre of mass in the input frame: R diag(I) R^T."""
        return self.rotation @ np.diag(self.principal_moments_kg_m2) @ self.rotation.T

    @property
    def centre_of_mass_m(self) -> np.ndarray:
        """Centre of mass in the body frame: the origin, by construction."""
        return np.zeros(3)

    def to_input_frame(self, points_body_m: np.ndarray) -> np.ndarray:
        """Map body-frame points (n,3) to the frame the spheres were given in."""
        return np.asarray(points_body_m) @ self.rotation.T + self.origin_m

    def scaled(self, factor: float) -> "ParticleTemplate":
        """The same shape scaled by `factor` (lengths x f, volume and mass x f^3, inertia x f^5)."""
        if not np.isfinite(factor) or factor <= 0.0:
            raise ValueError(f"scale factor must be positive, got {factor!r}")
        mesh = None
        if self.mesh is not None:
            mesh = self.mesh.copy()
            mesh.apply_scale(factor)
        return replace(
            self,
            centres_m=self.centres_m * factor, radii_m=self.radii_m * factor,
            volume_m3=self.volume_m3 * factor**3, mass_kg=self.mass_kg * factor**3,
            principal_moments_kg_m2=self.principal_moments_kg_m2 * factor**5,
            origin_m=self.origin_m * factor, mesh=mesh, build={**self.build, "scaled_by": float(factor)},
        )

    @classmethod
    def from_spheres(
        cls,
        name: str,
        centres_m: np.ndarray,
        radii_m: np.ndarray,
        density_kg_m3: float,
        mesh: trimesh.Trimesh | None = None,
        build: dict | None = None,
        polar_nodes: int | None = None,
    ) -> "ParticleTemplate":
        """Template from spheres (and optionally their mesh) given in any frame; both are moved
        into the principal body frame."""
        if not np.isfinite(density_kg_m3) or density_kg_m3 <= 0.0:
            raise ValueError(f"density must be a positive number in kg/m^3, got {density_kg_m3!r}")
        centres = np.asarray(centres_m, float).reshape(-1, 3) if np.size(centres_m) else np.zeros((0, 3))
        radii = np.asarray(radii_m, float).reshape(-1)
        moments = union_moments(centres, radii, polar_nodes=polar_nodes)
        inertia = inertia_from_second_moment(moments.second_moment_m5, density_kg_m3)
        principal, axes = _principal_axes(inertia)
        origin = moments.centroid_m
        body_centres = (centres - origin) @ axes
        body_mesh = None
        if mesh is not None:
            body_mesh = mesh.copy()
            to_body = np.eye(4)
            to_body[:3, :3] = axes.T
            to_body[:3, 3] = -axes.T @ origin
            body_mesh.apply_transform(to_body)
        return cls(
            name=name, centres_m=body_centres, radii_m=radii.copy(), density_kg_m3=float(density_kg_m3),
            volume_m3=moments.volume_m3, mass_kg=moments.volume_m3 * density_kg_m3,
            principal_moments_kg_m2=principal, rotation=axes, origin_m=origin,
            mass_rel_error_estimate=moments.relative_error_estimate, mesh=body_mesh, build=dict(build or {}),
        )


def _principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending principal moments and right-handed axes (columns), signs made deterministic.
    Moments equal to 1e-9 relative count as equal: such axes are set to the input axes
    (a sphere keeps the input frame rather than an arbitrary rotation)."""
    moments, axes = np.linalg.eigh(inertia)
    spread = moments.max() - moments.min()
    if spread <= 1e-9 * moments.max():
        return np.full(3, moments.mean()), np.eye(3)
    for a in range(3):  # largest component of each axis positive
        if axes[np.argmax(np.abs(axes[:, a])), a] < 0.0:
            axes[:, a] = -axes[:, a]
    if np.linalg.det(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    return moments, axes
