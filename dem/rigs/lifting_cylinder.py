"""The paper's angle-of-repose test: a measuring cylinder on a 45-steel plate is filled,
lifted slowly, the pile settles, and the angle of its generatrix is read (dem/measure.py).

Default geometry and schedule are those of the LIGGGHTS peer run (shared/peers/liggghts/in.aor),
so both engines run the same test: steel cylinder of 20 mm inner diameter and 90 mm height
with its bottom edge 0.2 mm above an infinite steel plate; particles placed without overlap on
a jittered lattice inside the cylinder (up to 86 mm), fall and settle for 0.40 s; the cylinder
rises at 0.05 m/s by 50 mm (1 s); the pile then rests up to 0.5 s, ending early once its
kinetic energy falls below `settle_ke_ratio` of the energy to lift every particle by one
diameter.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.measure import PileAngle, measure_pile_angle
from dem.simulation import Simulation
from dem.state import State, spheres
from dem.walls import Cylinder, Plane


@dataclass(frozen=True)
class LiftingCylinderGeometry:
    cylinder_inner_diameter_m: float = 0.020
    cylinder_height_m: float = 0.090
    cylinder_gap_m: float = 0.0002          # bottom edge above the plate
    fill_top_m: float = 0.086               # insertion region top
    fill_time_s: float = 0.40
    lift_speed_m_s: float = 0.05
    lift_height_m: float = 0.050
    rest_max_s: float = 0.50
    settle_ke_ratio: float = 1e-4

    def validate(self) -> None:
        for name, value in asdict(self).items():
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"geometry {name} = {value} must be a finite number >= 0")
        if self.cylinder_inner_diameter_m <= 0 or self.cylinder_height_m <= 0 or self.lift_speed_m_s <= 0:
            raise ValueError("cylinder diameter, height and lift speed must be > 0")
        if self.fill_top_m > self.cylinder_height_m + self.cylinder_gap_m:
            raise ValueError(f"fill top {self.fill_top_m} m is above the cylinder top "
                             f"{self.cylinder_height_m + self.cylinder_gap_m} m")


@dataclass
class PileResult:
    angle_of_repose_deg: float
    angles_by_side_deg: list[float]
    angle_sd_deg: float
    cone_angle_deg: float
    pile_height_m: float
    toe_radius_m: float
    n_particles: int
    steps: int
    sim_time_s: float
    wall_time_s: float
    dt_s: float
    phase_end_times_s: dict[str, float]
    final_kinetic_energy_j: float
    rolling_model: str
    seed: int
    geometry: dict
    pile: PileAngle = field(repr=False, default=None)
    positions_m: np.ndarray = field(repr=False, default=None)
    radii_m: np.ndarray = field(repr=False, default=None)

    def to_json(self) -> dict:
        out = {k: v for k, v in asdict(self).items() if k not in ("pile", "positions_m", "radii_m")}
        return _finite_or_none(out)


def _finite_or_none(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    return obj


def lattice_fill(n: int, radius: np.ndarray, inner_radius_m: float, z_bottom_m: float, z_top_m: float,
                 rng: np.random.Generator) -> np.ndarray:
    """n non-overlapping centres inside a cylinder: a cubic lattice of spacing 2.1 r_max with
    a jitter that keeps every gap open, filled from the bottom, in random lattice order."""
    r_max = float(radius.max())
    a = 2.1 * r_max
    jitter = 0.04 * r_max
    reach = inner_radius_m - r_max - jitter - 1e-6
    if reach <= 0:
        raise ValueError(f"particles of radius {r_max} m do not fit in a cylinder of radius {inner_radius_m} m")
    k = int(reach / a)
    gx, gy = np.meshgrid(np.arange(-k, k + 1) * a, np.arange(-k, k + 1) * a)
    ring = np.hypot(gx, gy) <= reach
    layer = np.column_stack([gx[ring], gy[ring]])
    n_layers = int(math.ceil(n / len(layer)))
    z0 = z_bottom_m + r_max + jitter
    if z0 + (n_layers - 1) * a > z_top_m - r_max:
        raise ValueError(f"{n} particles need {n_layers} lattice layers ({n_layers * a * 1e3:.0f} mm) but the fill "
                         f"region is {(z_top_m - z_bottom_m) * 1e3:.0f} mm tall: use fewer particles or a taller cylinder")
    pts = np.vstack([np.column_stack([layer, np.full(len(layer), z0 + i * a)]) for i in range(n_layers)])
    # the lowest layers first, each shuffled, so the column is filled from the bottom
    per = len(layer)
    order = np.concatenate([rng.permutation(per) + i * per for i in range(n_layers)])[:n]
    return pts[order] + rng.uniform(-jitter, jitter, (n, 3))


class LiftingCylinderTest:
    """One angle-of-repose run. `run()` executes fill -> lift -> rest and reads the angle;
    `phase` and `sim` may be read by a GUI thread while it runs."""

    PHASES = ("fill", "lift", "rest")

    def __init__(self, materials: MaterialSet, model: ContactModel = ContactModel(), n_particles: int = 4000,
                 seed: int = 0, component: str = "seed", radius_m: float | None = None, radius_sd_m: float = 0.0,
                 geometry: LiftingCylinderGeometry = LiftingCylinderGeometry(), dt_fraction: float = 0.2,
                 wall_material: str = "steel"):
        geometry.validate()
        if n_particles < 10:
            raise ValueError(f"n_particles = {n_particles}: a pile needs at least 10 particles")
        if radius_m is None:
            raise ValueError("give the particle radius (the seed's model radius is in the material card, "
                             "[shape.seed] model_radius_m)")
        if radius_m <= 0 or radius_sd_m < 0 or radius_sd_m > 0.3 * radius_m:
            raise ValueError("radius must be > 0 and its spread between 0 and 30% of it")
        self.materials, self.model, self.geometry = materials, model, geometry
        self.seed, self.component = int(seed), component
        rng = np.random.default_rng(seed)
        radius = np.full(n_particles, radius_m)
        if radius_sd_m > 0:
            radius = np.clip(rng.normal(radius_m, radius_sd_m, n_particles), 0.5 * radius_m, 1.5 * radius_m)
        mat = materials.material(component)
        r_cyl = 0.5 * geometry.cylinder_inner_diameter_m
        x = lattice_fill(n_particles, radius, r_cyl, 0.002, geometry.fill_top_m, rng)
        v = np.zeros_like(x)
        v[:, 2] = -rng.uniform(0.0, 0.1, n_particles)
        state = spheres(x, radius, mat.density_kg_m3, materials.index(component), v=v)
        self.cylinder = Cylinder(base=np.array([0.0, 0.0, geometry.cylinder_gap_m]), axis=np.array([0.0, 0.0, 1.0]),
                                 radius=r_cyl, length=geometry.cylinder_height_m, material=wall_material)
        self.plate = Plane(point=np.zeros(3), normal=np.array([0.0, 0.0, 1.0]), material=wall_material)
        self.sim = Simulation(state, materials, model, walls=[self.plate, self.cylinder], dt_fraction=dt_fraction)
        self.phase = "ready"
        self.phase_end_times: dict[str, float] = {}

    def kinetic_energy_ratio(self) -> float:
        """Kinetic energy over the energy to raise every particle by one diameter."""
        s = self.sim.state
        scale = float(np.sum(s.mass) * 9.81 * 2.0 * np.mean(s.radius))
        return s.kinetic_energy() / scale

    def run(self, observer: Callable[[int, State], None] | None = None, observe_every: int = 200,
            should_stop: Callable[[], bool] | None = None) -> PileResult:
        g, sim = self.geometry, self.sim
        if observer is not None:
            sim.add_observer(observer, observe_every)
        start = time.perf_counter()
        chunk = max(1, int(0.01 / sim.dt))
        stop = should_stop or (lambda: False)

        def advance(seconds, until=None):
            steps = int(round(seconds / sim.dt))
            done = 0
            while done < steps and not stop():
                done += sim.run(min(chunk, steps - done))
                if until is not None and until():
                    break

        self.phase = "fill"
        advance(g.fill_time_s)
        self.phase_end_times["fill"] = sim.time
        self.phase = "lift"
        lift_height = max(g.lift_height_m, float((sim.state.x[:, 2] + sim.state.radius).max()) + 0.002)
        sim.walls.set_velocity(1, (0.0, 0.0, g.lift_speed_m_s))
        advance(lift_height / g.lift_speed_m_s)
        sim.walls.set_velocity(1, (0.0, 0.0, 0.0))
        self.phase_end_times["lift"] = sim.time
        self.phase = "rest"
        advance(g.rest_max_s, until=lambda: self.kinetic_energy_ratio() < g.settle_ke_ratio)
        self.phase_end_times["rest"] = sim.time
        self.phase = "done"
        wall = time.perf_counter() - start
        s = sim.state
        pile = measure_pile_angle(s.x, s.radius)
        return PileResult(
            angle_of_repose_deg=pile.angle_deg, angles_by_side_deg=pile.angles_by_side_deg, angle_sd_deg=pile.sd_deg,
            cone_angle_deg=pile.cone_angle_deg, pile_height_m=pile.height_m, toe_radius_m=pile.toe_radius_m,
            n_particles=s.n, steps=sim.step_count, sim_time_s=sim.time, wall_time_s=wall, dt_s=sim.dt,
            phase_end_times_s=dict(self.phase_end_times), final_kinetic_energy_j=s.kinetic_energy(),
            rolling_model=self.model.rolling, seed=self.seed, geometry=asdict(g), pile=pile,
            positions_m=s.x.copy(), radii_m=s.radius.copy())


def run(materials: MaterialSet, model: ContactModel, geometry: LiftingCylinderGeometry, seed: int,
        n_particles: int, radius_m: float, component: str = "seed", radius_sd_m: float = 0.0) -> PileResult:
    """run(material, contact parameters, geometry, seed) -> result: one whole test."""
    return LiftingCylinderTest(materials, model, n_particles=n_particles, seed=seed, component=component,
                               radius_m=radius_m, radius_sd_m=radius_sd_m, geometry=geometry).run()
