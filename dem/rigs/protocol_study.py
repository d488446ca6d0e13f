"""What separates the paper's 27.3 deg from the open-engine pile: one change at a time.

Each variant changes one protocol or modelling choice of the lifting-cylinder test against the
baseline (the paper's calibrated seed set, EDEM rolling friction, 20 mm cylinder on a plate,
lift 0.05 m/s, monodisperse 0.75 mm seeds). Reading variants re-read the baseline pile.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.measure import measure_pile_angle
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest


@dataclass(frozen=True)
class Variant:
    name: str
    what: str
    rolling: str = "edem"
    geometry: dict | None = None
    radius_sd_fraction: float = 0.0
    set_pairs: tuple = ()


VARIANTS = (
    Variant("baseline", "paper's seed set, EDEM rolling, plate, 0.05 m/s"),
    Variant("rolling-relative", "rolling model: relative (type A / LIGGGHTS cdt)", rolling="relative"),
    Variant("rolling-epsd", "rolling model: elastic-plastic spring-dashpot (type C)", rolling="epsd"),
    Variant("lift-0.01", "lift speed 0.01 m/s", geometry={"lift_speed_m_s": 0.01}),
    Variant("lift-0.20", "lift speed 0.20 m/s", geometry={"lift_speed_m_s": 0.20}),
    Variant("lift-0.005", "lift speed 0.005 m/s", geometry={"lift_speed_m_s": 0.005}),
    Variant("size-spread-10", "seed radius sd 10% of the mean", radius_sd_fraction=0.10),
    Variant("fixed-base-20", "fixed base: a 20 mm disc instead of a plate", geometry={"base_diameter_m": 0.020}),
    Variant("tall-pour", "pour from 40 mm (column drops onto the plate)", geometry={"fill_bottom_m": 0.040}),
    Variant("mu_r-x3", "rolling friction x3 (0.09 seed-seed, 0.12 seed-steel)",
            set_pairs=(("seed", "seed", "rolling_friction", 0.09), ("seed", "steel", "rolling_friction", 0.12))),
    Variant("mu_r-x10", "rolling friction x10 (0.30, 0.40)",
            set_pairs=(("seed", "seed", "rolling_friction", 0.30), ("seed", "steel", "rolling_friction", 0.40))),
)

READINGS = (
    ("fit 20-80% of toe (default)", {}),
    ("fit 10-50% of toe (upper flank)", {"fit_lo": 0.1, "fit_hi": 0.5}),
    ("fit 40-90% of toe (lower flank)", {"fit_lo": 0.4, "fit_hi": 0.9}),
    ("toe at 1 diameter", {"toe_height_diameters": 1.0}),
    ("toe at 3 diameters", {"toe_height_diameters": 3.0}),
)


def run_variant(materials: MaterialSet, variant: Variant, n_particles: int, seed: int, radius_m: float,
                schedule: LiftingCylinderGeometry = LiftingCylinderGeometry()) -> dict:
    for a, b, parameter, value in variant.set_pairs:
        materials = materials.with_pair_value(a, b, parameter, value)
    geometry = replace(schedule, **(variant.geometry or {}))
    test = LiftingCylinderTest(materials, ContactModel(rolling=variant.rolling), n_particles=n_particles, seed=seed,
                               radius_m=radius_m, radius_sd_m=variant.radius_sd_fraction * radius_m, geometry=geometry)
    result = test.run()
    row = {"variant": variant.name, "what": variant.what, "seed": seed, "angle_deg": result.angle_of_repose_deg,
           "side_sd_deg": result.angle_sd_deg, "cone_angle_deg": result.cone_angle_deg,
           "height_mm": result.pile_height_m * 1e3, "toe_radius_mm": result.toe_radius_m * 1e3,
           "wall_time_s": result.wall_time_s}
    if variant.name == "baseline":
        row["readings"] = {label: measure_pile_angle(result.positions_m, result.radii_m, **kw).angle_deg
                           for label, kw in READINGS}
    return row
