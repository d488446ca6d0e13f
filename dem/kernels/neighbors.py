"""Cell lists, spatial sorting and the half Verlet list with contact history matched by id.

Each pair is listed once, under the particle with the smaller id (ids are stable, positions
are not: the list is rebuilt after a spatial sort). The list is CSR: partners of i are
nb_j[nb_start[i]:nb_start[i+1]]. The reverse CSR (rev_start, rev_k) gives, for each
particle, the list entries where it is the partner, so forces are gathered per particle
without any two threads writing the same element.

The per-entry arrays nb_j and rev_k are int32: half the bytes a step streams through them. They
index up to 2**31 - 1 entries (build_half_list refuses more), which would take about 190 GB of
history and step buffers (89 bytes an entry); the row pointers (nb_start, rev_start) stay int64.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True)
def cell_grid(x, cell_size, max_cells):
    """Grid origin, dims and cell size over the particles' bounding box (cells capped)."""
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = x[:, d].min()
        hi[d] = x[:, d].max()
    h = cell_size
    while True:
        nx = int((hi[0] - lo[0]) / h) + 1
        ny = int((hi[1] - lo[1]) / h) + 1
        nz = int((hi[2] - lo[2]) / h) + 1
        if nx * ny * nz <= max_cells:
            break
        h *= 1.26  # a runaway particle stretches the box: coarser cells, still correct
    dims = np.array([nx, ny, nz], dtype=np.int64)
    return lo, dims, h


@njit(cache=True, nogil=True)
def sort_by_cell(x, lo, dims, h):
    """Counting sort by cell: returns (order, cell_start) with particles of cell c at
    order[cell_start[c]:cell_start[c+1]]."""
    n = x.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx = min(int((x[i, 0] - lo[0]) / h), dims[0] - 1)
        cy = min(int((x[i, 1] - lo[1]) / h), dims[1] - 1)
        cz = min(int((x[i, 2] - lo[2]) / h), dims[2] - 1)
        cell[i] = (cz * dims[1] + cy) * dims[0] + cx
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return order, start


@njit(cache=True, parallel=True, nogil=True)
def _pair_pass(x, radius, ids, body, lo, dims, h, cell_start, skin, nb_start, nb_j, counting):
    n = x.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in prange(n):
        cx = min(int((x[i, 0] - lo[0]) / h), dims[0] - 1)
        cy = min(int((x[i, 1] - lo[1]) / h), dims[1] - 1)
        cz = min(int((x[i, 2] - lo[2]) / h), dims[2] - 1)
        c = 0
        slot = 0 if counting else nb_start[i]
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    xx = cx + dx
                    if xx < 0 or xx >= dims[0]:
                        continue
                    cell = (z * dims[1] + y) * dims[0] + xx
                    for j in range(cell_start[cell], cell_start[cell + 1]):
                        if ids[j] <= ids[i] or (body[i] >= 0 and body[j] == body[i]):
                            continue
                        rx = x[i, 0] - x[j, 0]
                        ry = x[i, 1] - x[j, 1]
                        rz = x[i, 2] - x[j, 2]
                        cut = radius[i] + radius[j] + skin
                        if rx * rx + ry * ry + rz * rz < cut * cut:
                            if not counting:
                                nb_j[slot + c] = j
                            c += 1
        counts[i] = c
    return counts


@njit(cache=True, nogil=True)
def build_half_list(x, radius, ids, body, lo, dims, h, cell_start, skin):
    """Half Verlet list (CSR) of pairs closer than r_i + r_j + skin, spheres of one clump
    excluded; x must be cell-sorted."""
    n = x.shape[0]
    dummy = np.empty(0, dtype=np.int64)
    counts = _pair_pass(x, radius, ids, body, lo, dims, h, cell_start, skin, dummy, dummy, True)
    nb_start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        nb_start[i + 1] = nb_start[i] + counts[i]
    if nb_start[n] > 2**31 - 1:
        raise ValueError("the neighbour list would hold more than 2**31 - 1 pairs (int32 entries): fewer particles")
    nb_j = np.empty(nb_start[n], dtype=np.int32)
    _pair_pass(x, radius, ids, body, lo, dims, h, cell_start, skin, nb_start, nb_j, False)
    return nb_start, nb_j


@njit(cache=True, nogil=True)
def build_reverse(n, nb_start, nb_j):
    """For each particle, the flat list entries in which it is the partner."""
    rev_start = np.zeros(n + 1, dtype=np.int64)
    for k in range(nb_j.shape[0]):
        rev_start[nb_j[k] + 1] += 1
    for i in range(n):
        rev_start[i + 1] += rev_start[i]
    fill = rev_start[:-1].copy()
    rev_k = np.empty(nb_j.shape[0], dtype=np.int32)
    for i in range(n):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            rev_k[fill[j]] = k
            fill[j] += 1
    return rev_start, rev_k


@njit(cache=True, parallel=True, nogil=True)
def match_history(ids, start, partner_key, old_ids, old_start, old_partner_key, old_hist, new_hist):
    """Copy each entry's history from the old list by (owner id, partner key); the key is the
    partner's id for particle pairs and the triangle index for mesh contacts. Entries absent
    from the old list start with zero history."""
    max_id = 0
    for i in range(old_ids.shape[0]):
        max_id = max(max_id, old_ids[i])
    for i in range(ids.shape[0]):
        max_id = max(max_id, ids[i])
    old_pos = np.full(max_id + 1, -1, dtype=np.int64)
    for i in range(old_ids.shape[0]):
        old_pos[old_ids[i]] = i
    width = new_hist.shape[1]
    for i in prange(ids.shape[0]):
        oi = old_pos[ids[i]]
        for k in range(start[i], start[i + 1]):
            for c in range(width):
                new_hist[k, c] = 0.0
            if oi < 0:
                continue
            for ko in range(old_start[oi], old_start[oi + 1]):
                if old_partner_key[ko] == partner_key[k]:
                    for c in range(width):
                        new_hist[k, c] = old_hist[ko, c]
                    break


@njit(cache=True, nogil=True)
def body_rows_csr(body, n_bodies):
    """For each clump, the sphere rows that belong to it (rows move with every sort)."""
    start = np.zeros(n_bodies + 1, dtype=np.int64)
    for i in range(body.shape[0]):
        if body[i] >= 0:
            start[body[i] + 1] += 1
    for b in range(n_bodies):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    rows = np.empty(start[n_bodies], dtype=np.int64)
    for i in range(body.shape[0]):
        if body[i] >= 0:
            rows[fill[body[i]]] = i
            fill[body[i]] += 1
    return start, rows
