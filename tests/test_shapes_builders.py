"""Seed, stalk and mesh templates, mesh checks, and the quality report against analytic cases."""
import json

import numpy as np
import pytest
import trimesh

from shapes.assets import load_shape_data
from shapes.builders import mesh_template, seed_template, stalk_template
from shapes.chain import chain_spheres, ridge_depth
from shapes.meshes import MAX_FACES, check_mesh, load_mesh
from shapes.quality import quality_report

DATA = load_shape_data()


def test_seed_is_the_papers_sphere():
    t = seed_template(data=DATA)
    r = 0.75e-3
    assert t.radii_m.tolist() == [r]
    assert t.mass_kg == pytest.approx(1200.0 * 4 / 3 * np.pi * r**3, rel=1e-12)
    q = quality_report(t)
    # sphere vs the concentric ellipsoid of the mean measured axes: Hausdorff = max(a - r, r - c)
    a, c = 1.55e-3 / 2, 1.48e-3 / 2
    assert q.hausdorff_mm == pytest.approx(max(a - r, r - c) * 1e3, abs=2e-3)
    assert q.volume_rel_error == pytest.approx(r**3 / (a * 1.51e-3 / 2 * c) - 1, abs=3e-3)


def test_sampled_seed_is_reproducible_and_equal_volume():
    a, b = seed_template(rng_seed=5, data=DATA), seed_template(rng_seed=5, data=DATA)
    assert a.radii_m[0] == b.radii_m[0]
    axes = np.array(a.build["sampled_axes_mm"]) * 1e-3
    assert a.volume_m3 == pytest.approx(np.pi / 6 * np.prod(axes), rel=1e-12)
    assert seed_template(rng_seed=6, data=DATA).radii_m[0] != a.radii_m[0]


@pytest.mark.parametrize("length_mm, diameter_mm", [(7.11, 5.78), (40.0, 3.0), (128.77, 1.53)])
def test_stalk_chain_bounds_the_ridge_and_matches_the_capsule(length_mm, diameter_mm):
    length, diameter = length_mm * 1e-3, diameter_mm * 1e-3
    r = diameter / 2
    t = stalk_template(length, diameter, data=DATA)
    spacing = t.build["spacing_mm"] * 1e-3
    assert ridge_depth(r, spacing) <= 0.05 * r + 1e-15  # the assets' 5% bound
    extent = t.centres_m[:, 0].max() - t.centres_m[:, 0].min() + diameter  # chain along the long axis
    assert extent == pytest.approx(length, rel=1e-12)
    # union of the chain lies within the ridge allowance below the analytic capsule
    h = length - diameter
    capsule = np.pi * r**2 * h + 4 / 3 * np.pi * r**3
    assert capsule * (1 - 2 * 0.05) < t.volume_m3 <= capsule * (1 + 1e-12)
    q = quality_report(t)
    # the chain's round end misses the cylinder's rim by r (sqrt 2 - 1)
    assert q.hausdorff_mm == pytest.approx(r * (np.sqrt(2) - 1) * 1e3, rel=0.02)


def test_stalk_shorter_than_its_diameter_is_refused():
    with pytest.raises(ValueError, match="shorter than its diameter"):
        chain_spheres(2e-3, 3e-3, 1e-4)


def test_report_is_json_and_complete():
    t = stalk_template(20e-3, 3e-3, data=DATA)
    report = json.loads(json.dumps(quality_report(t).to_dict()))
    for key in ("sphere_count", "volume_rel_error", "principal_moment_rel_errors", "hausdorff_mm", "hausdorff_rel"):
        assert report[key] is not None
    assert report["sphere_count"] == t.sphere_count


def _stl_bytes(mesh):
    return trimesh.exchange.stl.export_stl(mesh)


def test_user_mesh_from_stl_bytes_in_mm():
    box = trimesh.creation.box(extents=(6.0, 4.0, 3.0))  # mm
    mesh = load_mesh(_stl_bytes(box), file_type="stl", units="mm")
    np.testing.assert_allclose(mesh.extents, [6e-3, 4e-3, 3e-3])
    t = mesh_template(mesh, 800.0, grid_cells=16, data=DATA)
    q = quality_report(t)
    assert -0.15 < q.volume_rel_error < 0.0
    assert t.principal_moments_kg_m2[0] < t.principal_moments_kg_m2[2]


def test_user_mesh_from_file(tmp_path):
    path = tmp_path / "grain.ply"
    trimesh.creation.icosphere(2, radius=2.0).export(path)
    mesh = load_mesh(path, units="mm")
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 2e-3**3, rel=0.05)


def test_empty_mesh_is_refused():
    with pytest.raises(ValueError, match="empty"):
        check_mesh(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))


def test_open_mesh_is_refused():
    box = trimesh.creation.box(extents=(4e-3, 4e-3, 4e-3))
    with pytest.raises(ValueError, match=r"not watertight \(3 open edges\)"):
        check_mesh(trimesh.Trimesh(box.vertices, box.faces[:-1], process=False))


def test_inside_out_mesh_is_refused():
    box = trimesh.creation.box(extents=(4e-3, 4e-3, 4e-3))
    box.invert()
    with pytest.raises(ValueError, match="inside out"):
        check_mesh(box)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # trimesh divides by the zero volume
def test_flat_mesh_is_refused():
    box = trimesh.creation.box(extents=(4e-3, 4e-3, 4e-3))
    flat = trimesh.Trimesh(box.vertices * [1, 1, 0], box.faces, process=False)
    with pytest.raises(ValueError, match="degenerate"):
        check_mesh(flat)


def test_absurdly_large_mesh_is_refused_with_a_unit_hint():
    box = trimesh.creation.box(extents=(8.0, 8.0, 8.0))  # 8 m: an 8 mm grain written in mm, read as m
    with pytest.raises(ValueError, match="millimetres"):
        load_mesh(_stl_bytes(box), file_type="stl", units="m")


def test_too_many_faces_is_refused():
    big = trimesh.creation.icosphere(7, radius=1e-3)  # 327680 faces
    assert len(big.faces) > MAX_FACES
    with pytest.raises(ValueError, match="simplify"):
        check_mesh(big)


@pytest.mark.parametrize("source, file_type, match", [
    (b"solid junk\nendsolid", "stl", "empty|could not be read|no triangle"),
    (b"\x00\x01", "step", "not supported"),
    (b"solid x", None, "file_type"),
    ("/no/such/grain.stl", None, "does not exist"),
])
def test_unreadable_mesh_sources_are_refused(source, file_type, match):
    with pytest.raises(ValueError, match=match):
        load_mesh(source, file_type=file_type)
