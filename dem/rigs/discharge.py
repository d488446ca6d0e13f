"""Bulk rigs under a model spec (dem.effects.ModelSpec): the poured bulk density in a cup and
the mass discharge rate through a circular orifice in a flat-bottomed container.

Both pour the spec's seeds (dem.effects.seed_pour: its size spread and elongation) from random
places in the container (dem.rigs.lifting_cylinder.random_pack_cylinder, a fill at a solid
fraction of 0.30), from which they fall and settle.

Why not the lattice the lifting cylinder fills by default: in a container that never lets go of
its fill, a lattice's seeds stand one on another and stay there. At the calibrated contact
parameters the cup's bed settled 0.008 seed diameters (median) away from the lattice it started
on, a column of stacks at a solid fraction of 0.48; it toppled into a packing at 0.57 only at
random, and only at low rolling friction (results/dense-pour-2026-12-22/). Dropped
from random places, the seeds pack as poured ones do, whatever the friction.
"""
from __future__ import annotations

import math

import numpy as np

from dem.effects import ModelSpec, seed_pour
from dem.rigs.lifting_cylinder import FILL_PACKINGS, build_particles, pack_cylinder, random_pack_cylinder
from dem.rigs.specimen import seed_radius_m, simulation
from dem.walls import Cylinder, Plane, TriangleMesh

G = 9.81
BEVERLOO_C, BEVERLOO_K = 0.58, 1.5


def beverloo_rate_kg_s(bulk_density_kg_m3: float, orifice_m: float, particle_m: float,
                       c: float = BEVERLOO_C, k: float = BEVERLOO_K) -> float:
    """Beverloo et al. (1961): W = C rho_b sqrt(g) (D - k d)^2.5, kg/s (0 when D <= k d)."""
    return c * bulk_density_kg_m3 * math.sqrt(G) * max(orifice_m - k * particle_m, 0.0) ** 2.5


def annulus_mesh(inner_radius_m: float, outer_radius_m: float, segments: int = 96):
    """A flat ring at z = 0 between the two radii (trimesh), the container's bottom round its
    orifice: two triangles per segment."""
    import trimesh

    if not (0 < inner_radius_m < outer_radius_m):
        raise ValueError(f"orifice radius {inner_radius_m} m must lie in (0, {outer_radius_m}) m")
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = lambda r: np.column_stack([r * np.cos(phi), r * np.sin(phi), np.zeros(segments)])
    vertices = np.vstack([ring(inner_radius_m), ring(outer_radius_m)])
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = np.vstack([np.column_stack([i, segments + i, segments + j]), np.column_stack([i, segments + j, j])])
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def pour_settle(spec: ModelSpec, n: int, container_radius_m: float, walls, seed: int, dt_fraction: float,
                settle_max_s: float = 0.3, settle_ke_ratio: float = 1e-3, bottom_m: float = 0.001,
                fill: str = "random"):
    """Pour n seeds of the spec into a cylinder of `container_radius_m` (walls given, the
    particles placed from `bottom_m` up: at random, or on the lattice with fill="lattice", kept
    to show why not) and run until their kinetic energy falls below `settle_ke_ratio` of the
    energy to lift them all by one diameter (at most settle_max_s): by then the bed is jammed;
    what still moves is a few seeds rolling on its surface."""
    if fill not in FILL_PACKINGS:  # the lifting cylinder's two fills
        raise ValueError(f"unknown fill {fill!r}; choose one of {', '.join(FILL_PACKINGS)}")
    rng = np.random.default_rng(seed)
    radius = seed_radius_m()
    pour = seed_pour(spec, n, radius, rng)
    place = random_pack_cylinder if fill == "random" else pack_cylinder
    centres = place(pour.bounding_radii(), container_radius_m, bottom_m, 10.0, rng)
    state, bodies = build_particles(pour, spec.materials, centres, rng)
    sim = simulation(spec, state, walls, bodies, dt_fraction=dt_fraction)
    mass = _masses(sim)
    energy_scale = float(mass.sum()) * G * 2.0 * radius
    block = max(1, int(0.01 / sim.dt))
    while sim.time < settle_max_s:
        sim.run(block)
        if sim.time > 0.05 and sim.kinetic_energy() < settle_ke_ratio * energy_scale:
            break
    return sim


def _masses(sim) -> np.ndarray:
    """Mass of every particle: free spheres, then clumps."""
    s, b = sim.state, sim.bodies
    return np.concatenate([s.mass[s.body < 0], b.mass])


def bulk_density(spec: ModelSpec, n: int = 700, cup_diameter_m: float = 0.014, seed: int = 0,
                 dt_fraction: float = 0.3, wall_margin_d: float = 2.0, fill: str = "random") -> float:
    """Poured bulk density (kg/m^3): seeds poured into a steel cup and settled; the density is
    the seed mass inside a central region over the region's volume: a cylinder `wall_margin_d`
    diameters in from the cup wall, from `wall_margin_d` diameters above the floor to as far
    below the bed's surface (the surface: the mean over the region of the highest particle top
    in each diameter-wide column). The region leaves out the loose
    layers at the wall, floor and surface, which a small virtual cup would otherwise weigh far
    more than the lab's cup (a levelled cup of ~100 ml is tens of diameters across)."""
    r_cup = 0.5 * cup_diameter_m
    walls = [Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], material="steel"),
             Cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], r_cup, 10.0, material="steel")]
    sim = pour_settle(spec, n, r_cup, walls, seed, dt_fraction, fill=fill)
    d = 2.0 * seed_radius_m()
    s = sim.state
    tops = s.x[:, 2] + s.radius
    r_in = r_cup - wall_margin_d * d
    if r_in < 2.0 * d:
        raise ValueError(f"a cup of {cup_diameter_m * 1e3:.1f} mm leaves no central region: use a wider cup")
    inner = np.hypot(s.x[:, 0], s.x[:, 1]) < r_in
    columns = {}
    for key, top in zip(map(tuple, np.floor(s.x[inner, :2] / d).astype(int)), tops[inner]):
        columns[key] = max(columns.get(key, -np.inf), top)
    surface = float(np.mean(list(columns.values())))
    z_lo, z_hi = wall_margin_d * d, surface - wall_margin_d * d
    if z_hi - z_lo < 2.0 * d:
        raise ValueError(f"the bed of {n} seeds is too shallow for a central region: pour more")
    inside = lambda p: (np.hypot(p[..., 0], p[..., 1]) < r_in) & (p[..., 2] > z_lo) & (p[..., 2] < z_hi)
    free = s.body < 0
    # free spheres by the part of their volume inside (a sphere cut by the region's boundary
    # counts in part: a count of centres would scatter by a few per cent at this size);
    # clumps, whose spheres overlap, by their centre of mass
    mass = float(np.sum(s.mass[free] * _fraction_inside(s.x[free], s.radius[free], inside)))
    if sim.bodies.n:
        mass += float(np.sum(sim.bodies.mass[inside(sim.bodies.x)]))
    return mass / (math.pi * r_in**2 * (z_hi - z_lo))


def _unit_ball_points(per_axis: int = 9) -> np.ndarray:
    """Centres of the cells of a per_axis^3 grid over [-1, 1]^3 that lie in the unit ball: equal
    volumes, so the share of them inside a region is the share of the ball's volume."""
    g = (np.arange(per_axis) + 0.5) / per_axis * 2.0 - 1.0
    p = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return p[np.linalg.norm(p, axis=1) <= 1.0]


def _fraction_inside(x: np.ndarray, radius: np.ndarray, inside) -> np.ndarray:
    """Per sphere, the fraction of its volume for which `inside(points)` holds."""
    pts = _unit_ball_points()
    out = np.zeros(len(x))
    for start in range(0, len(x), 256):
        xs, rs = x[start:start + 256], radius[start:start + 256]
        out[start:start + 256] = inside(xs[:, None, :] + rs[:, None, None] * pts[None]).mean(axis=1)
    return out


def discharge_rates(spec: ModelSpec, orifices_d=(6.0, 9.0), n: int = 1500, container_diameter_m: float = 0.024,
                    seed: int = 0, dt_fraction: float = 0.3, window_s: tuple[float, float] = (0.04, 0.16),
                    sample_s: float = 0.002, fill: str = "random") -> list[float]:
    """Mass discharge rates (g/s) through circular orifices of `orifices_d` seed diameters in the
    flat steel bottom of a cylindrical steel container, one run per orifice from the same bed.

    The seeds are poured onto a closed floor and settled once; each run starts that bed (a
    copy) on a bottom with the orifice, a triangle-mesh annulus (dem.walls.TriangleMesh), so
    the orifice opens at t = 0. The discharged mass M(t), the particles whose centres have
    passed one diameter below the bottom, is sampled every `sample_s`; the rate is the
    least-squares slope of M(t) over `window_s` after the opening (past the start-up of the
    flow), ending early once half the bed has left (the bed then stands lower than the orifice
    is wide, and the flow slows). Discharged particles are parked, fixed, beside the
    container, so the falling stream neither costs steps nor forces neighbour-list rebuilds.
    0 when the orifice jammed (an arch formed)."""
    d = 2.0 * seed_radius_m()
    r_c = 0.5 * container_diameter_m
    if not (0 <= window_s[0] < window_s[1]):
        raise ValueError(f"read window {window_s} s must be (start, end) with 0 <= start < end")
    for orifice_d in orifices_d:
        if not (0 < 0.5 * orifice_d * d < r_c - d):
            raise ValueError(f"an orifice of {orifice_d} diameters does not fit a {container_diameter_m * 1e3:.0f} mm "
                             "container with a rim of one diameter: use a wider container")
    container = lambda: Cylinder([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], r_c, 10.0, material="steel")
    bed = pour_settle(spec, n, r_c, [container(), Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], material="steel")],
                      seed, dt_fraction, bottom_m=0.5 * d, fill=fill)
    rates = []
    for orifice_d in orifices_d:
        walls = [container(), TriangleMesh(annulus_mesh(0.5 * orifice_d * d, r_c + d), material="steel")]
        sim = simulation(spec, bed.state.copy(), walls, bed.bodies.copy() if bed.bodies.n else None, dt=bed.dt)
        rates.append(_discharge(sim, d, r_c, window_s, sample_s))
    return rates


def _discharge(sim, d: float, r_c: float, window_s, sample_s: float) -> float:
    s, b = sim.state, sim.bodies
    free_mass = dict(zip(s.ids[s.body < 0].tolist(), s.mass[s.body < 0].tolist()))
    parked: dict[int, np.ndarray] = {}   # sphere id, or -1 - clump index -> its park site
    clumps: list[int] = []
    site = _park_sites(r_c + 3.0 * d, 2.5 * float(s.radius.max()) * (2.0 if b.n else 1.0))
    times, masses, out = [], [], 0.0
    half = 0.5 * float(np.sum(s.mass[s.body < 0]) + np.sum(b.mass))
    block = max(1, int(round(sample_s / sim.dt)))
    while sim.time < window_s[1] and out < half:
        sim.run(block)
        s, b = sim.state, sim.bodies
        for row in np.flatnonzero((s.body < 0) & (s.x[:, 2] < -d) & (s.locked != 2)):
            pid = int(s.ids[row])
            parked[pid] = next(site)
            out += free_mass[pid]
            s.x[row], s.v[row], s.w[row] = parked[pid], 0.0, 0.0
            s.locked[row] = 2
        for body in np.flatnonzero(b.x[:, 2] < -d):
            if -1 - int(body) not in parked:
                parked[-1 - int(body)] = next(site)
                clumps.append(int(body))
                out += float(b.mass[body])
        if clumps:  # a clump cannot be fixed: every parked one goes back to its site, at rest
            b.x[clumps] = [parked[-1 - c] for c in clumps]
            b.v[clumps] = 0.0
            b.L[clumps] = 0.0
        times.append(sim.time)
        masses.append(out)
    t, mt = np.array(times), np.array(masses)
    sel = (t >= window_s[0]) & (t <= window_s[1])
    if sel.sum() < 3 or np.ptp(mt[sel]) == 0.0:
        return 0.0
    return float(np.polyfit(t[sel], mt[sel], 1)[0] * 1e3)


def _park_sites(x0: float, spacing: float):
    """Endless lattice sites beside the container (x >= x0, z >= 0), `spacing` apart."""
    k = 0
    while True:
        i, j, l = k % 20, (k // 20) % 20, k // 400
        yield np.array([x0 + i * spacing, (j - 10) * spacing, l * spacing])
        k += 1
