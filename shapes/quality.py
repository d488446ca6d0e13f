"""How well a template's union of spheres stands in for its mesh: volume, inertia, surface.

Surface deviation is the symmetric Hausdorff distance between the two surfaces, estimated on
samples: points on the exposed part of every sphere (Fibonacci spirals, density by area) and
points on the mesh (area-uniform, plus every vertex, where corners sit). Distances from union
samples to the mesh are exact; from mesh samples to the union they are exact outside the union
(distance to the nearest ball) and, inside it, the distance to the nearest union sample, an
overestimate by at most about the sample spacing, which the report states.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numba
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from shapes.distance import MeshDistance
from shapes.template import ParticleTemplate

DEFAULT_SURFACE_SAMPLES = 20_000


@dataclass(frozen=True)
class QualityReport:
    """Accuracy of a template against its reference mesh; lengths in mm, JSON-able via to_dict()."""

    name: str
    sphere_count: int
    density_kg_m3: float
    mass_kg: float
    union_volume_mm3: float
    mesh_volume_mm3: float | None
    volume_rel_error: float | None  # (union - mesh) / mesh
    principal_moments_kg_m2: list[float]  # of the union, ascending
    mesh_principal_moments_kg_m2: list[float] | None  # of the mesh at the same density
    principal_moment_rel_errors: list[float] | None
    centre_of_mass_offset_mm: float | None
    equivalent_diameter_mm: float  # of the mesh's volume (of the union's without a mesh)
    hausdorff_mm: float | None
    hausdorff_rel: float | None  # / equivalent diameter
    union_to_mesh_max_mm: float | None
    mesh_to_union_max_mm: float | None
    mean_surface_deviation_mm: float | None  # mean over both sample sets
    sample_spacing_mm: float | None
    mass_rel_error_estimate: float  # of the union integrals themselves
    build: dict

    def to_dict(self) -> dict:
        return _plain(asdict(self))

    def summary_rows(self) -> list[tuple[str, object]]:
        """(quantity, formatted value) rows for people: the CLI's text and the GUI's table."""
        r = self.to_dict()

        def pct(x):
            return "n/a" if x is None else f"{100 * x:+.2f}%"

        return [
            ("template", r["name"]),
            ("spheres", r["sphere_count"]),
            ("mass", f"{r['mass_kg'] * 1e6:.4g} mg"),
            ("union volume", f"{r['union_volume_mm3']:.4g} mm^3"),
            ("mesh volume", "n/a" if r["mesh_volume_mm3"] is None else f"{r['mesh_volume_mm3']:.4g} mm^3"),
            ("volume error", pct(r["volume_rel_error"])),
            ("principal moment errors", "n/a" if r["principal_moment_rel_errors"] is None
             else ", ".join(pct(x) for x in r["principal_moment_rel_errors"])),
            ("Hausdorff distance", "n/a" if r["hausdorff_mm"] is None
             else f"{r['hausdorff_mm']:.3f} mm ({pct(r['hausdorff_rel'])} of {r['equivalent_diameter_mm']:.3g} mm)"),
            ("mean surface deviation", "n/a" if r["mean_surface_deviation_mm"] is None
             else f"{r['mean_surface_deviation_mm']:.3f} mm (samples {r['sample_spacing_mm']:.3f} mm apart)"),
            ("mass integral error est.", f"{r['mass_rel_error_estimate']:.1e}"),
        ]


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def _fibonacci(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


@numba.njit(cache=True, parallel=True)
def _ball_gap(points, centres, radii, own):
    """min_j (|p - c_j| - r_j) over spheres j != own[p] (own < 0: all spheres)."""
    out = np.empty(points.shape[0])
    for i in numba.prange(points.shape[0]):
        best = np.inf
        for j in range(radii.shape[0]):
            if j == own[i]:
                continue
            d = np.sqrt((points[i, 0] - centres[j, 0]) ** 2 + (points[i, 1] - centres[j, 1]) ** 2
                        + (points[i, 2] - centres[j, 2]) ** 2) - radii[j]
            if d < best:
                best = d
        out[i] = best
    return out


def union_surface_samples(centres_m: np.ndarray, radii_m: np.ndarray, count: int) -> tuple[np.ndarray, float]:
    """Points on the exposed surface of a union of spheres, ~count in all, and their spacing (m)."""
    area = 4.0 * np.pi * radii_m**2
    per = np.maximum(np.ceil(count * area / area.sum()).astype(int), 24)
    pts = np.concatenate([c + r * _fibonacci(n) for c, r, n in zip(centres_m, radii_m, per)])
    own = np.repeat(np.arange(len(radii_m)), per)
    exposed = _ball_gap(pts, centres_m, radii_m, own) >= -1e-12 * radii_m.max()
    spacing = float(np.sqrt((area / per).max()))
    return pts[exposed], spacing


def quality_report(template: ParticleTemplate, surface_samples: int = DEFAULT_SURFACE_SAMPLES,
                   rng_seed: int = 0) -> QualityReport:
    """Quality of a template against its mesh (only sphere count and mass without a mesh)."""
    if surface_samples < 100:
        raise ValueError(f"surface_samples must be at least 100, got {surface_samples}")
    t = template
    base = dict(
        name=t.name, sphere_count=t.sphere_count, density_kg_m3=t.density_kg_m3, mass_kg=t.mass_kg,
        union_volume_mm3=t.volume_m3 * 1e9, principal_moments_kg_m2=t.principal_moments_kg_m2.tolist(),
        mass_rel_error_estimate=t.mass_rel_error_estimate, build=t.build,
    )
    if t.mesh is None:
        return QualityReport(
            **base, mesh_volume_mm3=None, volume_rel_error=None, mesh_principal_moments_kg_m2=None,
            principal_moment_rel_errors=None, centre_of_mass_offset_mm=None,
            equivalent_diameter_mm=(6.0 * t.volume_m3 / np.pi) ** (1 / 3) * 1e3, hausdorff_mm=None,
            hausdorff_rel=None, union_to_mesh_max_mm=None, mesh_to_union_max_mm=None,
            mean_surface_deviation_mm=None, sample_spacing_mm=None,
        )
    mesh: trimesh.Trimesh = t.mesh
    vol = float(mesh.volume)
    weighted = mesh.copy()
    weighted.density = t.density_kg_m3
    mesh_moments = np.sort(np.linalg.eigvalsh(weighted.moment_inertia))
    diameter = (6.0 * vol / np.pi) ** (1.0 / 3.0)

    union_pts, spacing = union_surface_samples(t.centres_m, t.radii_m, surface_samples)
    mesh_pts = np.asarray(trimesh.sample.sample_surface(mesh, surface_samples, seed=rng_seed)[0])
    vertices = np.asarray(mesh.vertices)
    if len(vertices) > surface_samples:
        vertices = vertices[np.random.default_rng(rng_seed).choice(len(vertices), surface_samples, replace=False)]
    mesh_pts = np.concatenate([mesh_pts, vertices])
    mesh_spacing = float(np.sqrt(mesh.area / surface_samples))

    to_mesh = np.abs(MeshDistance(mesh).signed(union_pts))
    gap = _ball_gap(mesh_pts, t.centres_m, t.radii_m, np.full(len(mesh_pts), -1))
    to_union = np.where(gap >= 0.0, gap, cKDTree(union_pts).query(mesh_pts)[0])
    h = max(float(to_mesh.max()), float(to_union.max()))
    return QualityReport(
        **base,
        mesh_volume_mm3=vol * 1e9,
        volume_rel_error=(t.volume_m3 - vol) / vol,
        mesh_principal_moments_kg_m2=mesh_moments.tolist(),
        principal_moment_rel_errors=((t.principal_moments_kg_m2 - mesh_moments) / mesh_moments).tolist(),
        centre_of_mass_offset_mm=float(np.linalg.norm(mesh.center_mass)) * 1e3,
        equivalent_diameter_mm=diameter * 1e3,
        hausdorff_mm=h * 1e3,
        hausdorff_rel=h / diameter,
        union_to_mesh_max_mm=float(to_mesh.max()) * 1e3,
        mesh_to_union_max_mm=float(to_union.max()) * 1e3,
        mean_surface_deviation_mm=float(np.concatenate([to_mesh, to_union]).mean()) * 1e3,
        sample_spacing_mm=max(spacing, mesh_spacing) * 1e3,
    )
