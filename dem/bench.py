"""Throughput benchmarks of the engine (speed is measured here, never in tests)."""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.simulation import Simulation, set_threads
from dem.state import spheres
from dem.walls import Plane


@dataclass
class BenchResult:
    n: int
    steps: int
    threads: int
    wall_time_s: float
    particle_steps_per_s: float
    contacts_per_particle: float
    neighbour_builds: int
    compile_and_settle_s: float
    rolling_model: str

    def to_json(self) -> dict:
        return asdict(self)


def _box_walls(length: float):
    """Floor and four side walls of a square box of side `length` with a corner at the origin."""
    return [Plane([0, 0, 0], [0, 0, 1]), Plane([0, 0, 0], [1, 0, 0]), Plane([0, 0, 0], [0, 1, 0]),
            Plane([length, 0, 0], [-1, 0, 0]), Plane([0, length, 0], [0, -1, 0])]


def _contacts_per_particle(sim: Simulation) -> float:
    """Particle-particle contacts a particle, each touching pair counted at both its spheres."""
    touching = np.count_nonzero(sim.nlist.touching[: sim.nlist.partner.shape[0]])
    return 2.0 * float(touching) / sim.state.n


def _time_settled(sim: Simulation, settle_steps: int, steps: int, threads: int, setup_start: float) -> BenchResult:
    """Settle (compiling or loading numba's cache on the way), then time `steps` steps."""
    sim.run(settle_steps)
    settled = time.perf_counter()
    builds = sim.nlist.builds
    start = time.perf_counter()
    sim.run(steps)
    wall = time.perf_counter() - start
    n = sim.state.n
    return BenchResult(n=n, steps=steps, threads=threads, wall_time_s=wall, particle_steps_per_s=n * steps / wall,
                       contacts_per_particle=_contacts_per_particle(sim), neighbour_builds=sim.nlist.builds - builds,
                       compile_and_settle_s=settled - setup_start, rolling_model=sim.model.rolling)


def dense_pile(materials: MaterialSet, n: int, radius_m: float, component: str = "seed", seed: int = 0):
    """n spheres on a jittered simple-cubic lattice at contact spacing in a walled square box:
    under gravity every sphere touches its lattice neighbours (a dense, settled packing)."""
    side = max(2, int(round(n ** (1 / 3) * 1.0)))
    nz = int(np.ceil(n / side**2))
    a = 2.0 * radius_m * 0.999
    idx = np.arange(side * side * nz)[:n]
    x = np.column_stack([idx % side, (idx // side) % side, idx // (side * side)]).astype(np.float64) * a + radius_m
    rng = np.random.default_rng(seed)
    x[:, :2] += rng.uniform(-0.01, 0.01, (n, 2)) * radius_m
    mat = materials.material(component)
    return spheres(x, radius_m, mat.density_kg_m3, materials.index(component)), _box_walls(side * a + 0.002 * radius_m)


def bench_pile(materials: MaterialSet, n: int, steps: int, threads: int | None, radius_m: float,
               model: ContactModel = ContactModel(), settle_steps: int = 500) -> BenchResult:
    threads = set_threads(threads)
    state, walls = dense_pile(materials, n, radius_m)
    t0 = time.perf_counter()
    return _time_settled(Simulation(state, materials, model, walls=walls), settle_steps, steps, threads, t0)


@dataclass
class FlatResult:
    """Cost per particle-step against the pile's size, the sizes timed in turn within each round."""
    sizes: list[int]
    threads: int
    rounds: int
    chunk_particle_steps: int
    per_size: list[dict]
    largest_over_smallest: float
    rolling_model: str
    compile_and_settle_s: float

    def to_json(self) -> dict:
        return asdict(self)


def bench_flat(materials: MaterialSet, sizes, threads: int | None, radius_m: float, model: ContactModel = ContactModel(),
               rounds: int = 9, chunk_particle_steps: int = 2_000_000, settle_steps: int = 500) -> FlatResult:
    """How flat the cost per particle-step is from the smallest dense pile to the largest.

    Every size is built and settled first; then each round times one chunk of about
    chunk_particle_steps particle-steps at every size, in turn (forward in even rounds, backward
    in odd ones), stepping bare: a long run adds a rollback snapshot and a divergence check every
    divergence_check_every steps, 0.15% of a 200,000-sphere pile's time, but once a chunk they
    would be 6% of a 10-step one. A size's cost ratio is its cost per particle-step over the
    smallest size's in the same round, and the median over the rounds is reported: a shared or
    throttled VM whose speed drifts by tens of percent from one minute to the next slows
    neighbouring chunks alike, so the ratio holds where separate runs of each size do not."""
    sizes = sorted(int(n) for n in sizes)
    if len(sizes) < 2 or len(set(sizes)) != len(sizes) or sizes[0] < 8:
        raise ValueError(f"sizes {sizes}: give two or more different pile sizes of at least 8 spheres")
    if rounds < 1 or chunk_particle_steps < 1:
        raise ValueError(f"rounds ({rounds}) and chunk_particle_steps ({chunk_particle_steps}) must be at least 1")
    threads = set_threads(threads)
    t0 = time.perf_counter()
    sims = []
    for n in sizes:
        state, walls = dense_pile(materials, n, radius_m)
        sim = Simulation(state, materials, model, walls=walls)
        sim.run(settle_steps)
        sims.append(sim)
    setup = time.perf_counter() - t0
    steps = [max(1, round(chunk_particle_steps / n)) for n in sizes]
    cost = np.empty((rounds, len(sizes)))  # s per particle-step
    for r in range(rounds):
        turn = range(len(sizes)) if r % 2 == 0 else range(len(sizes) - 1, -1, -1)
        for k in turn:
            start = time.perf_counter()
            for _ in range(steps[k]):
                sims[k].step()  # not run(): its rollback snapshot (11 ms at 200,000) would weigh on short chunks
            cost[r, k] = (time.perf_counter() - start) / (sizes[k] * steps[k])
    ratio = cost / cost[:, :1]
    per_size = []
    for k, (n, sim) in enumerate(zip(sizes, sims)):
        q1, med, q3 = np.percentile(ratio[:, k], [25, 50, 75])
        per_size.append({"n": n, "steps_per_chunk": steps[k], "contacts_per_particle": _contacts_per_particle(sim),
                         "particle_steps_per_s_median": float(np.median(1.0 / cost[:, k])),
                         "particle_steps_per_s_best": float(np.max(1.0 / cost[:, k])),
                         "cost_ratio_median": float(med), "cost_ratio_quartiles": [float(q1), float(q3)],
                         "cost_s_per_particle_step": cost[:, k].tolist()})
    return FlatResult(sizes=sizes, threads=threads, rounds=rounds, chunk_particle_steps=int(chunk_particle_steps),
                      per_size=per_size, largest_over_smallest=per_size[-1]["cost_ratio_median"],
                      rolling_model=model.rolling, compile_and_settle_s=setup)


def bench_clumps(materials: MaterialSet, n_spheres: int, steps: int, threads: int | None, template,
                 component: str = "cluster", model: ContactModel = ContactModel(), settle_steps: int = 20000,
                 seed: int = 0) -> BenchResult:
    """Rigid clumps of `template` poured into a walled box and settled, then timed; the rate is
    per component sphere (`n` counts spheres), comparable with bench_pile at the same n."""
    from dem.clumps import clump_state, random_quaternions

    threads = set_threads(threads)
    k = len(template.radii_m)
    n_bodies = max(1, n_spheres // k)
    reach = float(np.max(np.linalg.norm(template.centres_m, axis=1) + template.radii_m))
    a = 2.05 * reach
    side = max(2, int(round(n_bodies ** (1 / 3))))
    nz = int(np.ceil(n_bodies / side**2))
    idx = np.arange(side * side * nz)[:n_bodies]
    x = np.column_stack([idx % side, (idx // side) % side, idx // (side * side)]).astype(np.float64) * a + 0.5 * a
    rng = np.random.default_rng(seed)
    state, bodies = clump_state([template], np.zeros(n_bodies, dtype=np.int64), x, random_quaternions(n_bodies, rng),
                                materials.index(component))
    t0 = time.perf_counter()
    sim = Simulation(state, materials, model, walls=_box_walls(side * a), bodies=bodies)
    return _time_settled(sim, settle_steps, steps, threads, t0)
