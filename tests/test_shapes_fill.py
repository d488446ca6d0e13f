"""Automatic filling: spheres stay inside, the union converges to the mesh, EDEM-like trends."""
import numpy as np
import pytest
import trimesh

from shapes.assets import load_shape_data
from shapes.builders import cluster_template
from shapes.distance import MeshDistance
from shapes.filling import auto_fill
from shapes.meshes import box_dimensions, cluster_mesh

DATA = load_shape_data()
PAPER_SMOOTHING = {"cuboid": 10.0, "pyramid": 8.0, "ellipsoid": 6.0, "spheroid": 1.0}


def test_signed_distance_is_exact_for_a_box():
    box = trimesh.creation.box(extents=(2.0, 3.0, 4.0))
    p = np.random.default_rng(0).uniform(-3, 3, (5000, 3))
    q = np.abs(p) - [1.0, 1.5, 2.0]
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    np.testing.assert_allclose(MeshDistance(box).signed(p), exact, atol=1e-12)


def test_cluster_meshes_have_the_measured_aspect_at_8_mm():
    for name, kind in DATA.cluster_kinds.items():
        dims = box_dimensions(kind, DATA.cluster_size_m)
        assert np.prod(dims) ** (1 / 3) == pytest.approx(8e-3)  # R_gm: geometric-mean diameter
        l_max, w_max, h_max = kind.measured_max_mm
        assert dims[1] / dims[0] == pytest.approx(w_max / l_max, abs=1e-4)
        assert dims[2] / dims[0] == pytest.approx(h_max / l_max, abs=1e-4)
        mesh = cluster_mesh(kind, DATA.cluster_size_m, DATA.ellipsoid_subdivisions)
        np.testing.assert_allclose(mesh.extents, dims, rtol=1e-9)
        np.testing.assert_allclose(mesh.center_mass, 0.0, atol=1e-12)


@pytest.mark.parametrize("kind", ["cuboid", "pyramid", "ellipsoid"])
def test_spheres_stay_inside_and_honour_min_radius(kind):
    mesh = cluster_mesh(DATA.cluster_kinds[kind], DATA.cluster_size_m, DATA.ellipsoid_subdivisions)
    fill = auto_fill(mesh, 20, 2.0, min_radius_m=0.3e-3)
    depth = -MeshDistance(mesh).signed(fill.centres_m)
    assert np.all(fill.radii_m <= depth + 1e-12)  # every sphere inside the mesh
    assert fill.radii_m.min() >= 0.3e-3


@pytest.mark.parametrize("kind", ["spheroid", "cuboid", "pyramid", "ellipsoid"])
def test_union_volume_converges_to_mesh_volume(kind):
    """At the paper's smoothing (spheroid: auto-filled at smoothing 1) the volume deficit
    falls as the grid is refined; the union never exceeds the mesh."""
    errors = []
    for grid in (10, 20, 40):
        t = cluster_template(kind, grid_cells=grid, smoothing=PAPER_SMOOTHING[kind], data=DATA)
        errors.append((t.volume_m3 - float(t.mesh.volume)) / float(t.mesh.volume))
    assert all(e < 0 for e in errors)
    assert abs(errors[0]) > abs(errors[1]) > abs(errors[2])
    assert abs(errors[2]) < 0.6 * abs(errors[0])


def test_smoothing_trades_spheres_for_fidelity_like_edem():
    """EDEM's manual: smoothing 1, 2, 5, 10 -> 835, 263, 69, 22 spheres (fewer, larger)."""
    mesh = cluster_mesh(DATA.cluster_kinds["cuboid"], DATA.cluster_size_m, DATA.ellipsoid_subdivisions)
    fills = [auto_fill(mesh, 30, s) for s in (1.0, 2.0, 5.0, 10.0)]
    counts = [len(f.radii_m) for f in fills]
    smallest = [f.radii_m.min() for f in fills]
    assert counts == sorted(counts, reverse=True) and counts[0] > 10 * counts[-1]
    assert smallest == sorted(smallest)


def test_cuboid_filled_finely_approaches_box_mass_properties():
    """Smoothing 1: the deficit is first order in the cell size, so two grids extrapolate
    (Richardson, V(h) = V - a h) to the box's mass and principal moments within 1%."""
    kind = DATA.cluster_kinds["cuboid"]
    dims = box_dimensions(kind, DATA.cluster_size_m)
    rho = DATA.density_kg_m3["cluster"]
    mass = rho * np.prod(dims)
    l, w, h = dims
    box_moments = np.sort(mass / 12 * np.array([w * w + h * h, l * l + h * h, l * l + w * w]))
    coarse = cluster_template("cuboid", grid_cells=20, smoothing=1.0, data=DATA)
    fine = cluster_template("cuboid", grid_cells=40, smoothing=1.0, data=DATA)
    assert fine.mass_kg == pytest.approx(mass, rel=0.04)  # 40 cells: 3.2% light
    mass_limit = 2 * fine.mass_kg - coarse.mass_kg
    moments_limit = 2 * fine.principal_moments_kg_m2 - coarse.principal_moments_kg_m2
    assert mass_limit == pytest.approx(mass, rel=0.01)
    np.testing.assert_allclose(moments_limit, box_moments, rtol=0.01)


def test_spheroid_single_sphere_keeps_volume():
    t = cluster_template("spheroid", data=DATA)
    assert t.sphere_count == 1
    assert t.volume_m3 == pytest.approx(float(t.mesh.volume), rel=1e-12)
    assert 2 * t.radii_m[0] == pytest.approx(8e-3, rel=3e-3)  # equal-volume diameter = R_gm (mesh facets)


@pytest.mark.parametrize("kwargs, match", [
    (dict(grid_cells=1, smoothing=1.0), "grid_cells"),
    (dict(grid_cells=20, smoothing=0.5), "smoothing"),
    (dict(grid_cells=20, smoothing=1.0, min_radius_m=-1.0), "min_radius"),
    (dict(grid_cells=20, smoothing=1.0, min_radius_m=1.0), "no sphere"),
])
def test_bad_fill_settings_are_refused(kwargs, match):
    mesh = trimesh.creation.box(extents=(8e-3, 8e-3, 8e-3))
    with pytest.raises(ValueError, match=match):
        auto_fill(mesh, **kwargs)
