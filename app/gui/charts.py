"""Pictures of a fitted response surface: a contour image (numpy only) with the target's level set,
and a 3D surface mesh with the level-set line for the scene. They draw `SurfaceSpec.grid` output.
"""
from __future__ import annotations

import numpy as np
import trimesh

# viridis-like anchors (low -> high)
_ANCHORS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float64)


def colour_map(t: np.ndarray) -> np.ndarray:
    """t in [0, 1] -> uint8 RGB."""
    t = np.clip(np.nan_to_num(t), 0.0, 1.0) * (len(_ANCHORS) - 1)
    i = np.minimum(t.astype(int), len(_ANCHORS) - 2)
    f = (t - i)[..., None]
    return ((1 - f) * _ANCHORS[i] + f * _ANCHORS[i + 1]).astype(np.uint8)


def level_segments(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, level: float) -> np.ndarray:
    """Marching squares: (m, 2, 2) line segments (x, y) where z crosses `level`."""
    segs = []
    d = z - level
    for i in range(len(ys) - 1):
        for j in range(len(xs) - 1):
            c = [(xs[j], ys[i], d[i, j]), (xs[j + 1], ys[i], d[i, j + 1]),
                 (xs[j + 1], ys[i + 1], d[i + 1, j + 1]), (xs[j], ys[i + 1], d[i + 1, j])]
            pts = []
            for k in range(4):
                (x0, y0, v0), (x1, y1, v1) = c[k], c[(k + 1) % 4]
                if (v0 < 0) != (v1 < 0):
                    s = v0 / (v0 - v1)
                    pts.append((x0 + s * (x1 - x0), y0 + s * (y1 - y0)))
            if len(pts) == 2:
                segs.append(pts)
            elif len(pts) == 4:
                segs += [pts[0:2], pts[2:4]]
    return np.array(segs, dtype=np.float64).reshape(-1, 2, 2)


def _stamp(img: np.ndarray, px: np.ndarray, py: np.ndarray, colour, radius: int) -> None:
    h, w = img.shape[:2]
    for dx in range(-radius, radius + 1):
        for dy in range(-radius, radius + 1):
            x = np.clip(px + dx, 0, w - 1)
            y = np.clip(py + dy, 0, h - 1)
            img[y, x] = colour


def contour_image(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, target: float | None, n_levels: int = 8,
                  size: int = 300, points: np.ndarray | None = None) -> np.ndarray:
    """A filled contour picture of z over coded [-1, 1]^2: colours by value, thin dark iso-lines,
    the target's level set thick red, design points as black dots. x right, y up."""
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    span = zmax - zmin or 1.0
    u = np.linspace(xs[0], xs[-1], size)
    v = np.linspace(ys[-1], ys[0], size)  # image rows top-down = y high -> low
    # bilinear sample of the grid
    fx = np.interp(u, xs, np.arange(len(xs)))
    fy = np.interp(v, ys, np.arange(len(ys)))
    j0 = np.minimum(fx.astype(int), len(xs) - 2)
    i0 = np.minimum(fy.astype(int), len(ys) - 2)
    tx = (fx - j0)[None, :]
    ty = (fy - i0)[:, None]
    zz = ((1 - ty) * ((1 - tx) * z[np.ix_(i0, j0)] + tx * z[np.ix_(i0, j0 + 1)])
          + ty * ((1 - tx) * z[np.ix_(i0 + 1, j0)] + tx * z[np.ix_(i0 + 1, j0 + 1)]))
    img = colour_map((zz - zmin) / span)
    band = np.floor((zz - zmin) / span * (n_levels + 1))
    edge = np.zeros_like(zz, dtype=bool)
    edge[:, 1:] |= band[:, 1:] != band[:, :-1]
    edge[1:, :] |= band[1:, :] != band[:-1, :]
    img[edge] = (40, 40, 40)
    to_px = lambda a, lo, hi: np.round((a - lo) / (hi - lo) * (size - 1)).astype(int)
    if target is not None and zmin < target < zmax:
        for seg in level_segments(xs, ys, z, target):
            t = np.linspace(0, 1, 12)
            x = seg[0, 0] + t * (seg[1, 0] - seg[0, 0])
            y = seg[0, 1] + t * (seg[1, 1] - seg[0, 1])
            _stamp(img, to_px(x, xs[0], xs[-1]), size - 1 - to_px(y, ys[0], ys[-1]), (230, 30, 30), 1)
    if points is not None and len(points):
        p = np.asarray(points, dtype=float)
        _stamp(img, to_px(p[:, 0], xs[0], xs[-1]), size - 1 - to_px(p[:, 1], ys[0], ys[-1]), (0, 0, 0), 2)
    return img


def surface_mesh(xs: np.ndarray, ys: np.ndarray, z: np.ndarray, width_m: float = 0.04, height_m: float = 0.02):
    """(trimesh with vertex colours, to_scene) for the scene: coded [-1,1]^2 -> width_m square,
    z range -> height_m. `to_scene(x, y, z)` maps values the same way."""
    zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
    span = zmax - zmin or 1.0

    def to_scene(x, y, zv):
        return np.stack([np.asarray(x) * 0.5 * width_m, np.asarray(y) * 0.5 * width_m,
                         (np.asarray(zv) - zmin) / span * height_m], axis=-1)

    gx, gy = np.meshgrid(xs, ys)
    verts = to_scene(gx.ravel(), gy.ravel(), z.ravel())
    nx = len(xs)
    faces = []
    for i in range(len(ys) - 1):
        for j in range(nx - 1):
            a, b, c, d = i * nx + j, i * nx + j + 1, (i + 1) * nx + j + 1, (i + 1) * nx + j
            faces += [[a, b, c], [a, c, d]]
    mesh = trimesh.Trimesh(vertices=verts, faces=np.array(faces), process=False)
    colours = colour_map((z.ravel() - zmin) / span)
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=np.column_stack([colours, np.full(len(colours), 255)]))
    return mesh, to_scene
