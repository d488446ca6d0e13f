"""Exact signed distance from points to a closed triangle mesh (negative inside).

The nearest point on each triangle follows Ericson, Real-Time Collision Detection, 5.1.5; the
sign comes from the angle-weighted pseudo-normal of the nearest feature (face, edge or
vertex), which is exact for a closed, consistently oriented mesh (Baerentzen & Aanaes 2005).
Triangles are sorted along a Morton curve into blocks of 16 with a bounding sphere, so most
blocks are rejected by one distance test (trimesh's own queries need rtree, not a dependency).
"""
from __future__ import annotations

import numba
import numpy as np
import trimesh

_BLOCK = 16


class MeshDistance:
    """Signed distance queries against one mesh; build once, query many point sets."""

    def __init__(self, mesh: trimesh.Trimesh):
        tri = np.asarray(mesh.triangles, dtype=float)
        faces = np.asarray(mesh.faces)
        order = _morton_order(tri.mean(axis=1))
        tri, faces = tri[order], faces[order]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        lengths = np.linalg.norm(normals, axis=1)
        normals = np.divide(normals, lengths[:, None], out=np.zeros_like(normals), where=lengths[:, None] > 0)

        # edge pseudo-normal: sum of the two adjacent face normals
        edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, inverse = np.unique(edges, axis=0, return_inverse=True)
        edge_sum = np.zeros((inverse.max() + 1, 3))
        np.add.at(edge_sum, inverse, np.repeat(normals, 3, axis=0))
        self._edge_normal = edge_sum[inverse].reshape(-1, 3, 3)  # [face, edge ab/bc/ca]

        # vertex pseudo-normal: face normals weighted by the incident angle
        angles = trimesh.triangles.angles(tri)
        vertex_sum = np.zeros((len(mesh.vertices), 3))
        for k in range(3):
            np.add.at(vertex_sum, faces[:, k], normals * angles[:, k : k + 1])
        self._vertex_normal = vertex_sum[faces]  # [face, corner a/b/c]

        self._tri = np.ascontiguousarray(tri)
        self._face_normal = normals
        nblock = (len(tri) + _BLOCK - 1) // _BLOCK
        pad = np.concatenate([tri, np.repeat(tri[-1:], nblock * _BLOCK - len(tri), axis=0)])
        blocks = pad.reshape(nblock, _BLOCK * 3, 3)
        lo, hi = blocks.min(axis=1), blocks.max(axis=1)
        self._block_centre = 0.5 * (lo + hi)
        self._block_radius = 0.5 * np.linalg.norm(hi - lo, axis=1)

    def signed(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of each point: negative inside the mesh, positive outside."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        out = np.empty(len(pts))
        _signed_distance(
            pts, self._tri, self._face_normal, self._edge_normal, self._vertex_normal,
            self._block_centre, self._block_radius, _BLOCK, out,
        )
        return out


def _morton_order(points: np.ndarray) -> np.ndarray:
    lo, hi = points.min(axis=0), points.max(axis=0)
    q = ((points - lo) / np.maximum(hi - lo, 1e-300) * 1023).astype(np.uint64)
    code = np.zeros(len(points), np.uint64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


@numba.njit(cache=True, inline="always")
def _closest_on_triangle(px, py, pz, t):
    """Nearest point on triangle t (3,3) and its feature: 0 face, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, 1
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return t[1, 0], t[1, 1], t[1, 2], 2
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, 4
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return t[2, 0], t[2, 1], t[2, 2], 3
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, 6
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (t[1, 0] + w * (t[2, 0] - t[1, 0]), t[1, 1] + w * (t[2, 1] - t[1, 1]),
                t[1, 2] + w * (t[2, 2] - t[1, 2]), 5)
    denom = va + vb + vc
    if denom <= 0.0:  # degenerate (zero-area) triangle: its edges already cover it
        return ax, ay, az, 1
    v = vb / denom
    w = vc / denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, 0


@numba.njit(cache=True, parallel=True)
def _signed_distance(pts, tri, fnorm, enorm, vnorm, bc, br, block, out):
    nb = bc.shape[0]
    nt = tri.shape[0]
    for i in numba.prange(pts.shape[0]):
        px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
        lb = np.empty(nb)
        first = 0
        for b in range(nb):
            d = np.sqrt((px - bc[b, 0]) ** 2 + (py - bc[b, 1]) ** 2 + (pz - bc[b, 2]) ** 2) - br[b]
            lb[b] = d if d > 0.0 else 0.0
            if lb[b] < lb[first]:
                first = b
        best = np.inf
        bt = 0
        bf = 0
        bqx = bqy = bqz = 0.0
        for sweep in range(2):
            for b in range(nb):
                if sweep == 0 and b != first:
                    continue
                if sweep == 1 and (b == first or lb[b] * lb[b] >= best):
                    continue
                for t in range(b * block, min((b + 1) * block, nt)):
                    qx, qy, qz, f = _closest_on_triangle(px, py, pz, tri[t])
                    d2 = (px - qx) ** 2 + (py - qy) ** 2 + (pz - qz) ** 2
                    if d2 < best:
                        best, bt, bf = d2, t, f
                        bqx, bqy, bqz = qx, qy, qz
        if bf == 0:
            nx, ny, nz = fnorm[bt, 0], fnorm[bt, 1], fnorm[bt, 2]
        elif bf <= 3:
            nx, ny, nz = vnorm[bt, bf - 1, 0], vnorm[bt, bf - 1, 1], vnorm[bt, bf - 1, 2]
        else:
            nx, ny, nz = enorm[bt, bf - 4, 0], enorm[bt, bf - 4, 1], enorm[bt, bf - 4, 2]
        side = (px - bqx) * nx + (py - bqy) * ny + (pz - bqz) * nz
        dist = np.sqrt(best)
        out[i] = -dist if side < 0.0 else dist
