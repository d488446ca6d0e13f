"""Automatic sphere filling of a closed mesh, with the three settings EDEM exposes.

EDEM's "Generate Particle from Template" puts a grid of `grid_cells` per axis on the mesh's
bounding box, generates spheres, then "optimisation is performed to remove unnecessary
spheres": a smoothing value above 1 lowers fidelity and the sphere count (its manual's example:
smoothing 1, 2, 5, 10 -> 835, 263, 69, 22 spheres), and a minimum radius bars tiny spheres.
EDEM does not publish the algorithm; reposelab's reading, stated so results can be compared:

1. Grid: grid_cells cells along each axis of the bounding box (cells need not be cubes).
   Every cell centre inside the mesh is a *target*; its exact distance to the surface is the
   radius of the largest sphere centred there that stays inside the mesh.
2. Candidates: those inscribed spheres at cell centres, radius >= min_radius.
3. Smoothing s >= 1 is a coverage tolerance  tol = (s - 1) * h / 2  with h the smallest cell
   size: a target counts as covered by a sphere when it lies within radius + tol of its centre.
   s = 1 asks every cell centre to be inside the union; larger s lets a sphere stand in for
   the cells within tol of its surface, so fewer, larger spheres cover the shape and its
   surface recedes by up to about tol.
4. Greedy set cover (lazy evaluation): repeatedly take the candidate covering the most
   uncovered targets (ties: the larger sphere), until every coverable target is covered;
   then drop, last-chosen first, spheres whose targets are all covered by others.

Spheres never leave the mesh (radius = exact distance), so the union is always inside it and
its volume error is a deficit that shrinks with h (and with tol) as the grid is refined.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import trimesh

from shapes.distance import MeshDistance

MAX_GRID_CELLS = 200
COUNT_SAMPLES_PER_RADIUS = 8


@dataclass(frozen=True)
class FillResult:
    """Spheres filling a mesh, in the mesh's frame, and the settings that produced them."""

    centres_m: np.ndarray  # (k,3)
    radii_m: np.ndarray  # (k,)
    method: str  # "auto" | "single_sphere"
    grid_cells: int | None
    smoothing: float | None
    min_radius_m: float | None
    cell_size_m: tuple[float, float, float] | None
    tolerance_m: float | None  # coverage tolerance derived from smoothing
    uncovered_fraction: float  # inside cells no sphere >= min_radius could cover (thin parts)


def smoothing_tolerance(smoothing: float, cell_size_m: np.ndarray) -> float:
    """Coverage tolerance (m) of a smoothing value: (s - 1) * smallest cell size / 2."""
    return 0.5 * (smoothing - 1.0) * float(np.min(cell_size_m))


def single_sphere_fill(mesh: trimesh.Trimesh) -> FillResult:
    """One sphere of the mesh's volume at its centre of mass (the paper's spheroid model)."""
    radius = (3.0 * float(mesh.volume) / (4.0 * np.pi)) ** (1.0 / 3.0)
    return FillResult(
        centres_m=np.asarray(mesh.center_mass, float).reshape(1, 3), radii_m=np.array([radius]),
        method="single_sphere", grid_cells=None, smoothing=None, min_radius_m=None,
        cell_size_m=None, tolerance_m=None, uncovered_fraction=0.0,
    )


def auto_fill(
    mesh: trimesh.Trimesh,
    grid_cells: int,
    smoothing: float,
    min_radius_m: float = 0.0,
    max_spheres: int | None = None,
) -> FillResult:
    """Fill a closed mesh (in m) with inscribed spheres; see the module doc for the method."""
    if isinstance(grid_cells, bool) or not isinstance(grid_cells, (int, np.integer)) or not 2 <= grid_cells <= MAX_GRID_CELLS:
        raise ValueError(f"grid_cells must be an integer from 2 to {MAX_GRID_CELLS} (the paper uses 30), got {grid_cells!r}")
    if not np.isfinite(smoothing) or smoothing < 1.0:
        raise ValueError(f"smoothing must be a number >= 1 (1 = most faithful; the paper uses 6-10), got {smoothing!r}")
    if not np.isfinite(min_radius_m) or min_radius_m < 0.0:
        raise ValueError(f"min_radius_m must be >= 0 m, got {min_radius_m!r}")
    if max_spheres is not None and max_spheres < 1:
        raise ValueError(f"max_spheres must be at least 1 or None, got {max_spheres!r}")

    lo, hi = mesh.bounds
    n = int(grid_cells)
    cell = (hi - lo) / n
    axes = [lo[a] + (np.arange(n) + 0.5) * cell[a] for a in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    depth = -MeshDistance(mesh).signed(points)  # > 0 inside
    target = depth > 0.0
    candidate = target & (depth >= max(min_radius_m, 1e-6 * float(np.min(cell))))
    if not candidate.any():
        raise ValueError(
            f"no sphere of radius >= {min_radius_m * 1e3:g} mm fits on a {n}-cell grid of this mesh; "
            "lower min_radius_m or refine the grid"
        )
    tol = smoothing_tolerance(smoothing, cell)
    chosen, covered = _greedy_cover(
        depth, target, candidate, n, cell[0], cell[1], cell[2], tol,
        -1 if max_spheres is None else int(max_spheres),
    )
    return FillResult(
        centres_m=points[chosen], radii_m=depth[chosen], method="auto", grid_cells=n,
        smoothing=float(smoothing), min_radius_m=float(min_radius_m),
        cell_size_m=tuple(float(c) for c in cell), tolerance_m=float(tol),
        uncovered_fraction=float(1.0 - covered / max(int(target.sum()), 1)),
    )


# ---------------------------------------------------------------------------------------
# kernels: grid index g = (i*n + j)*n + k
# ---------------------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _start(centre, reach_cells, stride):
    """First index >= max(centre - reach, 0) on the lattice centre + m * stride."""
    lo = max(centre - reach_cells, 0)
    return centre - ((centre - lo) // stride) * stride


@numba.njit(cache=True)
def _ball(g, reach, n, hx, hy, hz, target, covered, mult, mode):
    """Over target cells within `reach` of cell g: mode 0 counts uncovered ones, 1 marks them
    covered (multiplicity +1), 2 says whether all have multiplicity >= 2, 3 decrements.
    Mode 0 only ranks candidates, so in a big ball it counts every s-th cell per axis and
    scales by s^3 (at most ~COUNT_SAMPLES_PER_RADIUS cells per radius): the cost of a count
    stays bounded however fine the grid; marking and clean-up visit every cell."""
    i0, j0, k0 = g // (n * n), (g // n) % n, g % n
    ri, rj, rk = int(reach / hx), int(reach / hy), int(reach / hz)
    si = sj = sk = 1
    if mode == 0:
        si = max(1, ri // COUNT_SAMPLES_PER_RADIUS)
        sj = max(1, rj // COUNT_SAMPLES_PER_RADIUS)
        sk = max(1, rk // COUNT_SAMPLES_PER_RADIUS)
    r2 = reach * reach
    count = 0
    for i in range(_start(i0, ri, si), min(i0 + ri + 1, n), si):
        dx2 = ((i - i0) * hx) ** 2
        for j in range(_start(j0, rj, sj), min(j0 + rj + 1, n), sj):
            dxy2 = dx2 + ((j - j0) * hy) ** 2
            if dxy2 > r2:
                continue
            base = (i * n + j) * n
            for k in range(_start(k0, rk, sk), min(k0 + rk + 1, n), sk):
                if dxy2 + ((k - k0) * hz) ** 2 > r2:
                    continue
                q = base + k
                if not target[q]:
                    continue
                if mode == 0:
                    if not covered[q]:
                        count += 1
                elif mode == 1:
                    if not covered[q]:
                        covered[q] = True
                        count += 1
                    mult[q] += 1
                elif mode == 2:
                    if mult[q] < 2:
                        return 0
                else:
                    mult[q] -= 1
    return 1 if mode == 2 else count * si * sj * sk


@numba.njit(cache=True)
def _heap_push(keys, items, size, key, item):
    pos = size
    keys[pos], items[pos] = key, item
    while pos > 0:
        parent = (pos - 1) // 2
        if keys[parent] >= keys[pos]:
            break
        keys[parent], keys[pos] = keys[pos], keys[parent]
        items[parent], items[pos] = items[pos], items[parent]
        pos = parent
    return size + 1


@numba.njit(cache=True)
def _heap_pop(keys, items, size):
    key, item = keys[0], items[0]
    size -= 1
    keys[0], items[0] = keys[size], items[size]
    pos = 0
    while True:
        left, right, top = 2 * pos + 1, 2 * pos + 2, pos
        if left < size and keys[left] > keys[top]:
            top = left
        if right < size and keys[right] > keys[top]:
            top = right
        if top == pos:
            break
        keys[top], keys[pos] = keys[pos], keys[top]
        items[top], items[pos] = items[pos], items[top]
        pos = top
    return key, item, size


@numba.njit(cache=True)
def _greedy_cover(depth, target, candidate, n, hx, hy, hz, tol, max_spheres):
    cells = depth.shape[0]
    covered = np.zeros(cells, np.bool_)
    mult = np.zeros(cells, np.int32)
    cand = np.nonzero(candidate)[0]
    rmax = depth[cand].max()
    keys = np.empty(cand.shape[0])
    items = np.empty(cand.shape[0], np.int64)
    size = 0
    half_diag = 0.5 * np.sqrt(hx * hx + hy * hy + hz * hz)
    for g in cand:  # upper bound: lattice points in the ball fit in the ball grown by half a cell
        reach = depth[g] + tol + half_diag
        bound = 4.0 / 3.0 * np.pi * reach**3 / (hx * hy * hz)
        size = _heap_push(keys, items, size, bound + 0.5 * depth[g] / rmax, g)
    chosen = np.empty(cand.shape[0], np.int64)
    nchosen = 0
    ncovered = 0
    while size > 0 and (max_spheres < 0 or nchosen < max_spheres):
        key, g, size = _heap_pop(keys, items, size)
        c = _ball(g, depth[g] + tol, n, hx, hy, hz, target, covered, mult, 0)
        if c == 0:
            continue
        exact = c + 0.5 * depth[g] / rmax
        if size > 0 and exact < keys[0]:
            size = _heap_push(keys, items, size, exact, g)  # stale bound: re-queue, lazy greedy
            continue
        ncovered += _ball(g, depth[g] + tol, n, hx, hy, hz, target, covered, mult, 1)
        chosen[nchosen] = g
        nchosen += 1
    keep = np.ones(nchosen, np.bool_)
    for s in range(nchosen - 1, -1, -1):  # drop spheres whose every target another covers
        g = chosen[s]
        if _ball(g, depth[g] + tol, n, hx, hy, hz, target, covered, mult, 2) == 1:
            _ball(g, depth[g] + tol, n, hx, hy, hz, target, covered, mult, 3)
            keep[s] = False
    return chosen[:nchosen][keep], ncovered
