"""Candidate unmodelled effects: physics the calibrated baseline model leaves out, each a part
that can be switched on with its own parameter.

A `ModelSpec` is everything a rig needs to build its simulation besides the geometry: the
material card, the contact model, the surrounding air and the particle-shape modifiers of the
seed. The baseline is `ModelSpec(materials)`; `with_effect(spec, name, value)` returns a spec
with one effect switched on at strength `value` (in the effect's own unit). The diagnosis
(doe.diagnosis via the battery in dem/rigs/battery.py) and users (`reposelab twin`, the
`--effect` options) switch effects on only through this module, so each is written once.

| name             | parameter (unit)                         | off at | what it changes in the engine            |
|------------------|------------------------------------------|--------|------------------------------------------|
| cohesion         | SJKR cohesion energy density k (J/m^3)   | 0      | F_n -= k * pi * R* delta (dem/kernels/laws.py) |
| polydispersity   | seed radius sd / mean radius (-)         | 0      | radii drawn N(1, sd), truncated at 2 sd  |
| elongation       | seed aspect ratio length/width (-)       | 1      | two-sphere clump of the seed's volume    |
| rolling_type_c   | 1 = EPSD (type C) instead of the model's | 0      | ContactModel(rolling="epsd")             |
| viscoelastic     | Brilliantov dissipative time A (s)       | 0      | F_n -= A S_n v_n: e falls with impact speed |
| air_drag         | drag coefficient C_d of still air (-)    | 0      | F = -1/2 rho_air C_d pi r^2 |v| v        |
| soft_clusters    | cluster shear-modulus factor (-)         | 1      | G_cluster *= factor (porous, softer)     |
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dem.contact import ContactModel
from dem.materials import MaterialSet

AIR_DENSITY_KG_M3 = 1.205  # dry air at 20 degC, 101.325 kPa


@dataclass(frozen=True)
class Air:
    """Still air around the particles: quadratic (Newton-regime) drag on every free sphere and
    every clump body, F = -1/2 rho C_d A |v| v with A the frontal area of the sphere, or of the
    volume-equivalent sphere of a clump."""

    drag_coefficient: float
    density_kg_m3: float = AIR_DENSITY_KG_M3

    def __post_init__(self):
        if not (self.drag_coefficient >= 0 and math.isfinite(self.drag_coefficient)):
            raise ValueError(f"drag coefficient {self.drag_coefficient} must be a finite number >= 0")
        if not (self.density_kg_m3 > 0 and math.isfinite(self.density_kg_m3)):
            raise ValueError(f"air density {self.density_kg_m3} kg/m3 must be > 0")


@dataclass(frozen=True)
class ModelSpec:
    materials: MaterialSet
    model: ContactModel = ContactModel()
    air: Air | None = None
    radius_sd_fraction: float = 0.0   # seed size spread (PSD width), sd / mean
    aspect_ratio: float = 1.0         # seed elongation: 1 is the sphere
    effects: tuple[tuple[str, float], ...] = ()  # what was switched on, in order

    @property
    def cohesive(self) -> bool:
        return self.model.cohesion != "off" and any(p.cohesion_energy_density > 0 for p in self.materials.pairs.values())

    def dt_fraction(self, requested: float) -> float:
        """The timestep (in Rayleigh times) a rig should use: the Rayleigh bound ignores the
        cohesive pull, which presses contacts far deeper (7.5 um instead of 0.24 um for a seed at
        rest at k = 2e5) and stiffer; at 0.3 a tilted cohesive seed spins up (dem/rigs/battery.py
        found it), at 0.1 it holds up to k = 5e5 J/m3. Caveat, measured 2026-12-18: the bulk
        tests' responses depend on the timestep (EDEM rolling creeps in proportion to it,
        dem/contact.py; README "Rolling friction creeps"), so a cohesive spec's bulk responses
        differ from the baseline's by the timestep change as well as by the cohesion."""
        return min(requested, 0.1) if self.cohesive else requested

    def label(self) -> str:
        return "baseline" if not self.effects else " + ".join(f"{n}={v:g}" for n, v in self.effects)


@dataclass(frozen=True)
class Effect:
    name: str
    parameter: str
    unit: str
    off: float                # the value at which the effect is absent (the baseline)
    typical: float            # a strength that matters for millet (the twin's default)
    bounds: tuple[float, float]
    description: str

    def check(self, value: float) -> float:
        lo, hi = self.bounds
        if not (lo <= value <= hi and math.isfinite(value)):
            raise ValueError(f"effect {self.name}: {self.parameter} = {value} {self.unit} is outside "
                             f"[{lo}, {hi}]; choose a value in that range")
        return float(value)


EFFECTS: dict[str, Effect] = {e.name: e for e in (
    # k = 7e4 J/m3 pulls a resting seed off with about its own weight (Bond number ~1)
    Effect("cohesion", "cohesion_energy_density", "J/m3", 0.0, 5.0e4, (0.0, 2.0e6),
           "moisture bridges as simplified JKR (SJKR): a pull k * contact area on every contact"),
    Effect("polydispersity", "radius_sd_fraction", "-", 0.0, 0.10, (0.0, 0.30),
           "seed radii spread about the mean (the model uses one size)"),
    Effect("elongation", "aspect_ratio", "-", 1.0, 1.4, (1.0, 2.0),
           "seeds elongated: a two-sphere clump of the seed's volume instead of a sphere"),
    Effect("rolling_type_c", "epsd", "-", 0.0, 1.0, (0.0, 1.0),
           "rolling resistance as an elastic-plastic spring-dashpot (type C) instead of a constant torque"),
    # A = 1e-5 s takes the seed-steel restitution 0.45 to 0.32 / 0.30 / 0.27 at 0.3 / 1 / 3 m/s
    Effect("viscoelastic", "viscous_time_s", "s", 0.0, 1.0e-5, (0.0, 1.0e-4),
           "velocity-dependent restitution of viscoelastic spheres (Brilliantov et al. 1996)"),
    Effect("air_drag", "drag_coefficient", "-", 0.0, 0.47, (0.0, 5.0),
           "quadratic air drag, strongest on the light components (stalks 300 kg/m3, clusters 800 kg/m3)"),
    Effect("soft_clusters", "shear_modulus_factor", "-", 1.0, 0.1, (1e-3, 1.0),
           "porous panicle clusters softer than the card's modulus"),
)}


def effect(name: str) -> Effect:
    if name not in EFFECTS:
        raise ValueError(f"unknown effect {name!r}; choose one of {', '.join(EFFECTS)}")
    return EFFECTS[name]


def with_effect(spec: ModelSpec, name: str, value: float) -> ModelSpec:
    """`spec` with effect `name` switched on at strength `value` (its off value switches nothing)."""
    e = effect(name)
    value = e.check(value)
    effects = spec.effects + ((name, value),)
    if name == "cohesion":
        return replace(spec, materials=spec.materials.with_particle_pairs_value("cohesion_energy_density", value),
                       model=replace(spec.model, cohesion="sjkr" if value > 0 else spec.model.cohesion),
                       effects=effects)
    if name == "polydispersity":
        return replace(spec, radius_sd_fraction=value, effects=effects)
    if name == "elongation":
        return replace(spec, aspect_ratio=value, effects=effects)
    if name == "rolling_type_c":
        if value not in (0.0, 1.0):
            raise ValueError("effect rolling_type_c is a switch: give 0 (off) or 1 (EPSD rolling)")
        return replace(spec, model=replace(spec.model, rolling="epsd") if value else spec.model, effects=effects)
    if name == "viscoelastic":
        return replace(spec, materials=spec.materials.with_particle_pairs_value("viscous_time_s", value),
                       effects=effects)
    if name == "air_drag":
        return replace(spec, air=Air(value) if value > 0 else None, effects=effects)
    if name == "soft_clusters":
        m = spec.materials.material("cluster")
        return replace(spec, materials=spec.materials.with_material_value(
            "cluster", "shear_modulus_pa", m.shear_modulus_pa * value), effects=effects)
    raise AssertionError(name)


def with_effects(spec: ModelSpec, effects: dict[str, float]) -> ModelSpec:
    for name, value in effects.items():
        spec = with_effect(spec, name, value)
    return spec


def seed_pour(spec: ModelSpec, n: int, radius_m: float, rng: np.random.Generator, component: str = "seed"):
    """A dem.rigs.lifting_cylinder.Pour of n seeds of `component` with the spec's shape modifiers:
    radii spread by spec.radius_sd_fraction (normal, truncated at 2 sd, as Pour.spheres) and,
    for spec.aspect_ratio > 1, clumps of shapes.builders.elongated_seed (the volume of the
    sphere of radius_m) scaled per seed by the same spread."""
    from dem.rigs.lifting_cylinder import Pour  # the rigs import the engine: keep this module below them
    from shapes.builders import elongated_seed

    density = spec.materials.material(component).density_kg_m3
    spheres = Pour.spheres(n, radius_m, component, density, spec.radius_sd_fraction * radius_m, rng)
    if spec.aspect_ratio == 1.0:
        return spheres
    template = elongated_seed(radius_m, spec.aspect_ratio, density)
    return Pour(spheres.keys, spheres.scales, {component: template}, dict(spheres.materials))


def make_simulation(spec: ModelSpec, state, walls, **kw):
    """The Simulation of `state` and `walls` under the spec's card, contact model and air."""
    from dem.simulation import Simulation

    return Simulation(state, spec.materials, spec.model, walls, air=spec.air, **kw)
