"""Triangle-mesh walls: candidate triangles per particle and their contacts.

At each neighbour rebuild every particle collects the triangles within r + skin (all of them
are tested: O(n T), fine for the few thousand faces of a hopper or a drum). Each step, the
closest point of each candidate triangle is found (Ericson, Real-Time Collision Detection,
5.1.5). A contact inside a face is always taken; one on an edge or a vertex only when no
contact already taken points within 1 degree of the same direction, so a sphere rolling over
the shared edge of a flat patch feels one contact, not two. History per (particle, triangle)
is kept in the candidate list and matched by particle id and triangle index on rebuild.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from dem.kernels.laws import wall_contact_law

_SAME_DIRECTION = math.cos(math.radians(1.0))
MAX_MESH_CONTACTS = 8


@njit(cache=True, inline="always")
def closest_point_on_triangle(px, py, pz, tri, t):
    """Closest point of triangle t to p, and whether it lies inside the face (not on an edge)."""
    ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
    bx, by, bz = tri[t, 1, 0], tri[t, 1, 1], tri[t, 1, 2]
    cx, cy, cz = tri[t, 2, 0], tri[t, 2, 1], tri[t, 2, 2]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az, False
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bx, by, bz, False
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz, False
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cx, cy, cz, False
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz, False
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz), False
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w, True


@njit(cache=True, parallel=True, nogil=True)
def _candidate_pass(x, radius, tri, skin, start, out, counting):
    n = x.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        c = 0
        reach = radius[i] + skin
        slot = 0 if counting else start[i]
        for t in range(tri.shape[0]):
            qx, qy, qz, _inside = closest_point_on_triangle(x[i, 0], x[i, 1], x[i, 2], tri, t)
            if (x[i, 0] - qx) ** 2 + (x[i, 1] - qy) ** 2 + (x[i, 2] - qz) ** 2 < reach * reach:
                if not counting:
                    out[slot + c] = t
                c += 1
        counts[i] = c
    return counts


@njit(cache=True, nogil=True)
def build_candidates(x, radius, tri, skin):
    """CSR (start, triangle) of the triangles within r + skin of each particle."""
    n = x.shape[0]
    dummy = np.empty(0, dtype=np.int64)
    counts = _candidate_pass(x, radius, tri, skin, dummy, dummy, True)
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        start[i + 1] = start[i] + counts[i]
    out = np.empty(start[n], dtype=np.int64)
    _candidate_pass(x, radius, tri, skin, start, out, False)
    return start, out


@njit(cache=True, parallel=True, nogil=True)
def mesh_forces(x, vp, wp, radius, mass, moment, material, start, tri_idx, hist, tri, tri_mesh,
                mesh_vel, mesh_mat, table, rolling, dt, out_f, out_t, out_c):
    """Per particle: the summed force, torque and EDEM rolling magnitude of its mesh contacts."""
    n = x.shape[0]
    for i in prange(n):
        fx = fy = fz = tx = ty = tz = c_roll = 0.0
        taken = np.empty((MAX_MESH_CONTACTS, 3))
        n_taken = 0
        for face_pass in range(2):  # face contacts first, then edges and vertices
            for k in range(start[i], start[i + 1]):
                tr = tri_idx[k]
                qx, qy, qz, inside = closest_point_on_triangle(x[i, 0], x[i, 1], x[i, 2], tri, tr)
                if inside != (face_pass == 0):
                    continue
                ex, ey, ez = x[i, 0] - qx, x[i, 1] - qy, x[i, 2] - qz
                dist = math.sqrt(ex * ex + ey * ey + ez * ez)
                delta = radius[i] - dist
                if delta <= 0.0 or dist == 0.0:
                    for c in range(hist.shape[1]):
                        hist[k, c] = 0.0
                    continue
                nx, ny, nz = ex / dist, ey / dist, ez / dist
                duplicate = False
                for a in range(n_taken):
                    if taken[a, 0] * nx + taken[a, 1] * ny + taken[a, 2] * nz > _SAME_DIRECTION:
                        duplicate = True
                if duplicate or n_taken == MAX_MESH_CONTACTS:
                    for c in range(hist.shape[1]):
                        hist[k, c] = 0.0
                    continue
                taken[n_taken, 0], taken[n_taken, 1], taken[n_taken, 2] = nx, ny, nz
                n_taken += 1
                mk = tri_mesh[tr]
                cfx, cfy, cfz, tix, tiy, tiz, ci = wall_contact_law(
                    i, nx, ny, nz, delta, mesh_vel[mk, 0], mesh_vel[mk, 1], mesh_vel[mk, 2], vp, wp, radius, mass,
                    moment, material, mesh_mat[mk], hist, k, table, rolling, dt)
                fx += cfx
                fy += cfy
                fz += cfz
                tx += tix
                ty += tiy
                tz += tiz
                c_roll += ci
        out_f[i, 0], out_f[i, 1], out_f[i, 2] = fx, fy, fz
        out_t[i, 0], out_t[i, 1], out_t[i, 2] = tx, ty, tz
        out_c[i] = c_roll
