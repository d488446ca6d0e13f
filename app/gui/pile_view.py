"""Drawing the pile run in the viser scene: instanced bodies, the cylinder and plate, the fitted
generatrix lines. Shows frames; computes nothing about the physics.

Bodies are instanced: one batched mesh per particle template, in its body frame, placed per
body by position, orientation (wxyz) and scale. A sphere is the template "one unit sphere"
scaled by its radius; a rigid clump (cluster, stalk) is its template's spheres merged into one
mesh, placed by the body's quaternion — `BodyBatch(centres, radii)` takes either.
"""
from __future__ import annotations

import numpy as np
import trimesh

from app.gui.engine import Frame, Generatrix

SEED_COLOUR = (214, 168, 72)
MATERIAL_COLOURS = {"seed": SEED_COLOUR, "cluster": (140, 92, 48), "stalk": (196, 200, 120)}
STEEL_COLOUR = (150, 160, 175)
LINE_COLOUR = (220, 40, 40)


def material_colours(names: list[str]) -> np.ndarray:
    """(len(names), 3) uint8 colours by material name (seed colour for a name without one)."""
    return np.array([MATERIAL_COLOURS.get(n, SEED_COLOUR) for n in names], dtype=np.uint8).reshape(-1, 3)


def template_mesh(centres_m: np.ndarray, radii_m: np.ndarray, subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a union of spheres (body frame): one icosphere per sphere."""
    base = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v0, f0 = np.asarray(base.vertices, dtype=np.float32), np.asarray(base.faces, dtype=np.int32)
    centres = np.asarray(centres_m, dtype=np.float32).reshape(-1, 3)
    radii = np.asarray(radii_m, dtype=np.float32).reshape(-1)
    verts = np.concatenate([c + r * v0 for c, r in zip(centres, radii)])
    faces = np.concatenate([f0 + k * len(v0) for k in range(len(radii))])
    return verts, faces


class BodyBatch:
    """One instanced mesh for all bodies of one template."""

    def __init__(self, scene, name: str, centres_m=np.zeros((1, 3)), radii_m=np.ones(1), colour=SEED_COLOUR,
                 subdivisions: int = 1, shadows: bool = False):
        self.scene, self.name, self.colour, self.shadows = scene, name, colour, shadows
        self.vertices, self.faces = template_mesh(centres_m, radii_m, subdivisions)
        self.handle = None
        self.count = -1

    def show(self, positions: np.ndarray, scales: np.ndarray, wxyzs: np.ndarray | None = None,
             colours: np.ndarray | None = None) -> None:
        n = len(positions)
        colour = self.colour if colours is None else np.ascontiguousarray(colours, dtype=np.uint8)
        if wxyzs is None:
            wxyzs = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (n, 4))
        if self.handle is None or n != self.count:
            if self.handle is not None:
                self.handle.remove()
            self.handle = self.scene.add_batched_meshes_simple(
                self.name, self.vertices, self.faces, batched_wxyzs=np.ascontiguousarray(wxyzs, dtype=np.float32),
                batched_positions=np.ascontiguousarray(positions, dtype=np.float32),
                batched_scales=np.ascontiguousarray(scales, dtype=np.float32), batched_colors=colour, lod="off",
                cast_shadow=self.shadows, receive_shadow=self.shadows)
            self.count = n
            self._scales = np.array(scales, copy=True)
            self._colours = None if colours is None else np.array(colours, copy=True)
            return
        if colours is not None and (self._colours is None or not np.array_equal(self._colours, colours)):
            self.handle.batched_colors = colour
            self._colours = np.array(colours, copy=True)
        self.handle.batched_positions = np.ascontiguousarray(positions, dtype=np.float32)
        if not np.array_equal(self._scales, scales):
            self.handle.batched_scales = np.ascontiguousarray(scales, dtype=np.float32)
            self._scales = np.array(scales, copy=True)
        if not np.all(wxyzs[:, 0] == 1.0):
            self.handle.batched_wxyzs = np.ascontiguousarray(wxyzs, dtype=np.float32)

    def remove(self) -> None:
        if self.handle is not None:
            self.handle.remove()
            self.handle, self.count = None, -1


def tube_mesh(radius_m: float, length_m: float, sections: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """An open thin tube from z = 0 to z = length (the measuring cylinder's wall)."""
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    ring = np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.zeros_like(a)], axis=1)
    top = ring + np.array([0, 0, length_m])
    verts = np.concatenate([ring, top]).astype(np.float32)
    faces = []
    for i in range(sections):
        j = (i + 1) % sections
        faces += [[i, j, sections + j], [i, sections + j, sections + i]]
    return verts, np.array(faces, dtype=np.int32)


def disc_mesh(radius_m: float, sections: int = 64) -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    verts = np.concatenate([[[0.0, 0.0, 0.0]], np.stack([radius_m * np.cos(a), radius_m * np.sin(a),
                                                         np.zeros_like(a)], axis=1)]).astype(np.float32)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % sections] for i in range(sections)], dtype=np.int32)
    return verts, faces


class PileScene:
    """The rig and the particles under scene node `root`."""

    def __init__(self, scene, root: str = "/pile", plate_radius_m: float = 0.05, shadows: bool = False,
                 sphere_subdivisions: int = 1):
        """sphere_subdivisions: of the icosphere drawn per particle (0: 20 triangles, 1: 80)."""
        self.scene, self.root = scene, root
        self.frame_node = scene.add_frame(root, show_axes=False)
        v, f = disc_mesh(plate_radius_m)
        self.plate = scene.add_mesh_simple(f"{root}/plate", v, f, color=STEEL_COLOUR, side="double",
                                           cast_shadow=False, receive_shadow=False, position=(0.0, 0.0, -1e-5))
        self.cylinder = None
        self._cylinder_shape = None
        self.bodies = BodyBatch(scene, f"{root}/bodies", subdivisions=sphere_subdivisions, shadows=shadows)
        self.lines = None
        self.label = None
        self.shown_seq = -1
        self.material_names: list[str] = []

    def set_visible(self, visible: bool) -> None:
        self.frame_node.visible = visible

    def _ensure_cylinder(self, radius_m: float, length_m: float) -> None:
        if self._cylinder_shape == (radius_m, length_m):
            return
        if self.cylinder is not None:
            self.cylinder.remove()
        v, f = tube_mesh(radius_m, length_m)
        self.cylinder = self.scene.add_mesh_simple(f"{self.root}/cylinder", v, f, color=STEEL_COLOUR, opacity=0.35,
                                                   side="double", cast_shadow=False, receive_shadow=False)
        self._cylinder_shape = (radius_m, length_m)

    def show(self, frame: Frame) -> None:
        """Place everything as in `frame` (call inside server.atomic())."""
        self._ensure_cylinder(frame.cylinder_radius_m, frame.cylinder_length_m)
        self.cylinder.position = tuple(float(c) for c in frame.cylinder_base_m)
        if not self.cylinder.visible:  # hidden while a calibration pile was shown
            self.cylinder.visible = True
        colours = None
        if frame.material is not None and self.material_names and np.any(frame.material != frame.material[0]):
            colours = material_colours(self.material_names)[frame.material]
        self.bodies.show(frame.positions_m, frame.radii_m, frame.orientations_wxyz, colours)
        self.shown_seq = frame.seq

    def show_spheres(self, positions_m: np.ndarray, radii_m: np.ndarray, materials: np.ndarray | None = None) -> None:
        """A finished pile as its spheres (a clump's component spheres each), coloured by material
        name where `materials` gives one per sphere, without the rig's cylinder (call inside
        server.atomic())."""
        if self.cylinder is not None:
            self.cylinder.visible = False
        colours = None
        if materials is not None:
            names, index = np.unique(np.asarray(materials, dtype=str), return_inverse=True)
            colours = material_colours(list(names))[index]
        self.bodies.show(np.asarray(positions_m, np.float32), np.asarray(radii_m, np.float32), colours=colours)
        self.shown_seq = -1  # the live run's next frame replaces it

    def show_generatrices(self, sides: list[Generatrix], angle_deg: float, measured_deg: float | None) -> None:
        self.clear_generatrices()
        segs = [s for s in (g.segment() for g in sides) if s is not None]
        if segs:
            pts = np.stack(segs).astype(np.float32)
            self.lines = self.scene.add_line_segments(f"{self.root}/generatrix", pts, LINE_COLOUR, thickness=3.0,
                                                      thickness_units="screen")
            top = float(np.max(pts[:, :, 2]))
            text = f"angle {angle_deg:.2f}°" + (f"  (paper measured {measured_deg:.2f}°)" if measured_deg else "")
            self.label = self.scene.add_label(f"{self.root}/angle_label", text, position=(0.0, 0.0, top + 0.004))

    def clear_generatrices(self) -> None:
        for h in (self.lines, self.label):
            if h is not None:
                h.remove()
        self.lines = self.label = None

    def clear_bodies(self) -> None:
        self.bodies.remove()
        self.shown_seq = -1
