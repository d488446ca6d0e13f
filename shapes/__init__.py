"""Particle templates for reposelab: seeds, panicle clusters, short stalks, user meshes.

Interface for the engine (dem/)
-------------------------------
A `ParticleTemplate` t is a rigid body made of spheres, in SI units:

    t.centres_m                (k,3)  sphere centres in the BODY frame
    t.radii_m                  (k,)   sphere radii
    t.mass_kg                  float  density x volume of the UNION of the spheres
    t.principal_moments_kg_m2  (3,)   ascending; the body-frame inertia is diag(these)

The body frame has its origin at the centre of mass and its axes along the principal axes, so
for a body at position x (m) with orientation R (body -> world, e.g. from its quaternion):

    sphere_world_i = x + R @ t.centres_m[i]
    I_world        = R @ diag(t.principal_moments_kg_m2) @ R.T

A particle of scale s (see shapes.mixture) has centres and radii x s, mass x s^3, inertia x s^5
(`t.scaled(s)`). `t.rotation` / `t.origin_m` map the body frame back to the frame the spheres
were built in (the mesh's): x_input = rotation @ x_body + origin_m; the engine does not need them.

Modules
-------
assets     shape numbers from assets/ (material card, assets/shapes/*.toml), with sources
union      volume, centroid, second moments of a union of spheres (exact closed forms + quadrature)
template   ParticleTemplate and its principal-frame constructor
distance   exact signed distance from points to a closed triangle mesh
meshes     cluster-kind boundary meshes, stalk cylinder, loading and checking user meshes
filling    automatic sphere filling with EDEM's settings (grid cells, min radius, smoothing)
chain      cylinder as a chain of equal spheres with bounded ridge depth
builders   seed / cluster / stalk / mesh templates from the assets
quality    quality report: sphere count, volume, inertia and surface (Hausdorff) errors
mixture    reproducible populations: template keys, scale factors, counts
"""
from shapes.assets import CLUSTER_KINDS, ShapeData, load_shape_data
from shapes.builders import cluster_template, mesh_template, sample_seed_axes, seed_template, stalk_template
from shapes.filling import FillResult, auto_fill, single_sphere_fill
from shapes.meshes import check_mesh, cluster_mesh, load_mesh
from shapes.mixture import MixtureSpec, Population, SizeDistribution, measured_ranges_uniform, sample_population
from shapes.quality import QualityReport, quality_report
from shapes.template import ParticleTemplate
from shapes.union import UnionMoments, union_moments

__all__ = [
    "CLUSTER_KINDS", "ShapeData", "load_shape_data",
    "cluster_template", "mesh_template", "sample_seed_axes", "seed_template", "stalk_template",
    "FillResult", "auto_fill", "single_sphere_fill",
    "check_mesh", "cluster_mesh", "load_mesh",
    "MixtureSpec", "Population", "SizeDistribution", "measured_ranges_uniform", "sample_population",
    "QualityReport", "quality_report",
    "ParticleTemplate",
    "UnionMoments", "union_moments",
]
