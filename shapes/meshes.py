"""Boundary meshes: the cluster kinds, the stalk cylinder, the seed ellipsoid, and user meshes.

User meshes are checked before any filling: closed, consistently wound, outward, of real
volume, of particle size, and of a face count the distance queries handle quickly.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import trimesh

from shapes.assets import ClusterKind

MAX_BOUNDING_SIZE_M = 1.0  # a particle larger than 1 m is a unit mistake, not a grain
MIN_BOUNDING_SIZE_M = 1e-6
MAX_FACES = 200_000
MESH_FILE_TYPES = ("stl", "obj", "ply")
LENGTH_UNITS_M = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "um": 1e-6}


def box_dimensions(kind: ClusterKind, size_m: float) -> np.ndarray:
    """(length, width, height) of the boundary box whose geometric mean is size_m."""
    aspect = np.array([1.0, kind.width_over_length, kind.height_over_length])
    return size_m * aspect / np.prod(aspect) ** (1.0 / 3.0)


def ellipsoid_mesh(axes_m: np.ndarray, subdivisions: int) -> trimesh.Trimesh:
    """Ellipsoid with full axis lengths axes_m, centred at the origin."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    mesh.apply_scale(0.5 * np.asarray(axes_m, float))
    return mesh


def frustum_mesh(length_m: float, width_m: float, height_m: float, top_fraction: float) -> trimesh.Trimesh:
    """Rectangular frustum: length x width base at z=0, scaled by top_fraction at z=height."""
    if not 0.0 < top_fraction <= 1.0:
        raise ValueError(f"frustum top_fraction must be in (0, 1], got {top_fraction}")
    hl, hw, tl, tw = 0.5 * length_m, 0.5 * width_m, 0.5 * length_m * top_fraction, 0.5 * width_m * top_fraction
    v = np.array([[-hl, -hw, 0], [hl, -hw, 0], [hl, hw, 0], [-hl, hw, 0],
                  [-tl, -tw, height_m], [tl, -tw, height_m], [tl, tw, height_m], [-tl, tw, height_m]])
    f = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7],
         [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=True)
    mesh.apply_translation(-mesh.center_mass)
    return mesh


def cluster_mesh(kind: ClusterKind, size_m: float, ellipsoid_subdivisions: int) -> trimesh.Trimesh:
    """Boundary mesh of a cluster kind at geometric-mean size size_m, centred at its centre of mass."""
    if not np.isfinite(size_m) or size_m <= 0.0:
        raise ValueError(f"cluster size must be a positive length in m, got {size_m}")
    length, width, height = box_dimensions(kind, size_m)
    if kind.shape == "ellipsoid":
        return ellipsoid_mesh(np.array([length, width, height]), ellipsoid_subdivisions)
    if kind.shape == "box":
        return trimesh.creation.box(extents=(length, width, height))
    if kind.shape == "frustum":
        return frustum_mesh(length, width, height, kind.top_fraction if kind.top_fraction is not None else 1.0)
    raise ValueError(f"cluster kind {kind.name!r} has unknown shape {kind.shape!r}; use ellipsoid, box or frustum")


def cylinder_mesh(length_m: float, diameter_m: float, sections: int) -> trimesh.Trimesh:
    """Closed cylinder along x, centred at the origin."""
    mesh = trimesh.creation.cylinder(radius=0.5 * diameter_m, height=length_m, sections=sections)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return mesh


def load_mesh(source: str | Path | bytes, file_type: str | None = None, units: str = "mm") -> trimesh.Trimesh:
    """Read an STL/OBJ/PLY mesh from a path or from the file's bytes, scale it to metres, check it.

    units: the length unit the file's coordinates are in ("mm" by default: particle CAD is
    drawn in millimetres; STL carries no unit of its own).
    """
    if units not in LENGTH_UNITS_M:
        raise ValueError(f"unknown mesh unit {units!r}; use one of {', '.join(LENGTH_UNITS_M)}")
    if isinstance(source, (bytes, bytearray)):
        if file_type is None:
            raise ValueError("mesh given as bytes: say its file_type (stl, obj or ply)")
        obj, name = io.BytesIO(bytes(source)), f"<{file_type} bytes>"
    else:
        path = Path(source)
        if not path.is_file():
            raise ValueError(f"mesh file {path} does not exist")
        file_type = file_type or path.suffix.lstrip(".")
        obj, name = str(path), str(path)
    file_type = (file_type or "").lower()
    if file_type not in MESH_FILE_TYPES:
        raise ValueError(f"mesh {name}: file type {file_type!r} not supported; use {', '.join(MESH_FILE_TYPES)}")
    try:
        mesh = trimesh.load(obj, file_type=file_type, force="mesh", process=True)
    except Exception as err:  # trimesh raises many kinds on malformed files
        raise ValueError(f"mesh {name} could not be read as {file_type}: {err}") from None
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"mesh {name} holds no triangle mesh")
    if len(mesh.vertices):
        mesh.apply_scale(LENGTH_UNITS_M[units])
    check_mesh(mesh, name=name, units=units)
    return mesh


def check_mesh(mesh: trimesh.Trimesh, name: str = "mesh", units: str = "m") -> None:
    """Raise ValueError unless the mesh is a closed, outward, non-degenerate particle boundary in m."""
    if len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise ValueError(f"{name} is empty (no triangles)")
    if len(mesh.faces) > MAX_FACES:
        raise ValueError(
            f"{name} has {len(mesh.faces)} faces, more than {MAX_FACES}; simplify it (e.g. quadric "
            "decimation): the sphere filling does not resolve finer detail than its grid anyway"
        )
    if not np.all(np.isfinite(mesh.vertices)):
        raise ValueError(f"{name} has non-finite vertex coordinates")
    size = float(np.max(mesh.extents))
    if size > MAX_BOUNDING_SIZE_M:
        hint = " (is it in millimetres? pass units='mm')" if units == "m" else ""
        raise ValueError(f"{name} is {size:.3g} m across, larger than {MAX_BOUNDING_SIZE_M:g} m{hint}; "
                         "check the length unit of the file")
    if size < MIN_BOUNDING_SIZE_M:
        raise ValueError(f"{name} is {size:.3g} m across; check the length unit of the file")
    if not mesh.is_watertight:
        open_edges = int(np.sum(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1).shape[0]))
        raise ValueError(f"{name} is not watertight ({open_edges} open edges): close its holes "
                         "(e.g. trimesh.repair.fill_holes) so it bounds a volume")
    if not mesh.is_winding_consistent:
        raise ValueError(f"{name} has inconsistent face winding; fix the normals (trimesh.repair.fix_normals)")
    volume = float(mesh.volume)
    if abs(volume) <= 1e-9 * size**3:
        raise ValueError(f"{name} is degenerate: it encloses no volume (flat or collapsed)")
    if volume < 0.0:
        raise ValueError(f"{name} is inside out (negative volume): its normals point inwards; "
                         "invert it (mesh.invert()) or fix the normals")
