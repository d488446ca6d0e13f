"""A battery of virtual lab tests for the sim-to-real gap diagnosis (issue 7).

Each `LabTest` runs one lab procedure on a model spec (dem.effects.ModelSpec: card, contact
model, air, seed shape) and returns named responses with units. Each `Response` states the
replicate sd of a REAL measurement of it and where that sd comes from, so the diagnosis
(doe/diagnosis.py via dem/rigs/twin.py) can weigh a simulated response against a measured one.

Where the sds come from. The paper prints an SD only for Poisson's ratio (Table 1; none of
these responses). For what it measured as single-particle tests it prints the range of the
readings (Tables 2-5: static and rolling friction, restitution): those give sd = range / d2,
d2 = 3.078 the expected range of ten normal readings (the paper ran ten replicates of each
test it counts), the friction ranges taken as angles atan(mu) since the lab reads an angle.
Everything else is an estimate from the reading method, stated with each response.

Tests (component "seed"; the free-fall and single-particle tests also "cluster" and "stalk",
see dem/rigs/specimen.py for their particles; the angle of repose also "cluster", on the cluster
calibration's rig):

| test            | family      | responses                                            |
|-----------------|-------------|------------------------------------------------------|
| incline_steel   | single      | sliding / rolling onset angle on steel (deg)         |
| incline_layer   | single      | the same on a glued layer of the particles (deg)     |
| rebound         | single      | h/H from 50, 200, 500 mm onto steel (-)              |
| collision       | single      | particle-particle restitution at 1 m/s (-)           |
| free_fall       | flight      | time to fall 1 m from rest (s)                       |
| angle_of_repose | bulk        | paper / slow-lift / wide cylinder: angle, cone angle (deg), flank curvature (1/m), toe radius (mm) |
| bulk_density    | bulk        | poured bulk density, central region (kg/m^3)         |
| discharge       | bulk        | mass flow through 6 d and 9 d orifices (g/s)         |

Sizes: "small" keeps the whole seed battery under two minutes on one core (the diagnosis runs it
tens of times), "real" uses realistic particle counts. Every run is deterministic in its seed;
the single-particle tests on steel, the rebound, the collision and the free fall have no random
input at all (the same for every seed), the layer test draws its layer's orientation, the bulk
tests their pour.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from dem.effects import ModelSpec, seed_pour
from dem.materials import load_card_table
from dem.measure import measure_pile_angle, profile_curvature
from dem.rigs import discharge as bulk
from dem.rigs import drop
from dem.rigs.incline import onset_angles
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest, lattice_fill_height
from dem.rigs.specimen import COMPONENTS, check_component, seed_radius_m

SIZES = ("small", "real")
D2_TEN = 3.078  # expected range of ten normal readings, in sds (Tippett; the d2 of control charts)


@dataclass(frozen=True)
class Response:
    name: str
    unit: str
    real_sd: float
    sd_source: str
    bounds: tuple[float, float] = (-math.inf, math.inf)  # what the rig can read at all (an incline stops at 90 deg)


@dataclass(frozen=True)
class LabTest:
    name: str
    family: str
    description: str
    responses: tuple[Response, ...]   # as for the seed (see responses_for)
    runner: Callable = field(repr=False, compare=False, default=None)
    components: tuple[str, ...] = ("seed",)
    by_component: Mapping[str, tuple[Response, ...]] = field(repr=False, compare=False, default_factory=dict)

    def responses_for(self, component: str = "seed") -> tuple[Response, ...]:
        """The responses with the real sd of `component` (the lab's spread differs by component)."""
        return self.by_component.get(component, self.responses)

    def run(self, spec: ModelSpec, seed: int = 0, size: str = "small", component: str = "seed") -> dict[str, float]:
        """{response name: value} of one virtual run (deterministic in `seed`)."""
        check_size(size)
        check_component(component)
        if component not in self.components:
            raise ValueError(f"test {self.name} runs for {', '.join(self.components)}, not {component!r}")
        out = self.runner(spec, int(seed), size, component)
        names = [r.name for r in self.responses_for(component)]
        if list(out) != names:
            raise AssertionError(f"test {self.name} returned {list(out)}, declared {names}")
        return {k: float(v) for k, v in out.items()}


def check_size(size: str) -> str:
    if size not in SIZES:
        raise ValueError(f"unknown battery size {size!r}; choose one of {', '.join(SIZES)}")
    return size


# --------------------------------------------------------------------------------------------
# real sds
# --------------------------------------------------------------------------------------------
_TABLES = {"static_friction": "Table 2", "rolling_friction": "Table 3"}


def _measured_range(parameter: str, a: str, b: str) -> tuple[float, float]:
    ranges = load_card_table().get("measured_range", {}).get(parameter, {})
    r = ranges.get(f"{a}-{b}") or ranges.get(f"{b}-{a}")
    if r is None:
        raise KeyError(f"the card has no measured range of {a}-{b} {parameter}")
    return float(r[0]), float(r[1])


def _angle_sd(parameter: str, a: str, b: str) -> tuple[float, str]:
    lo, hi = _measured_range(parameter, a, b)
    alo, ahi = math.degrees(math.atan(lo)), math.degrees(math.atan(hi))
    sd = (ahi - alo) / D2_TEN
    return sd, (f"paper {_TABLES[parameter]}: {a}-{b} {parameter.replace('_', ' ')} {lo:g}-{hi:g}, as angles "
                f"atan(mu) {alo:.2f}-{ahi:.2f} deg; sd = range / {D2_TEN}, the expected range of ten readings "
                f"(the count of the paper's other tests; Table {_TABLES[parameter][-1]} gives none)")


def _restitution_sd(a: str, b: str, squared: bool = False, height_m: float | None = None) -> tuple[float, str]:
    lo, hi = _measured_range("restitution", a, b)
    table = "Table 5" if "steel" in (a, b) else "Table 4"
    if not squared:
        return (hi - lo) / D2_TEN, (f"paper {table}: {a}-{b} restitution {lo:g}-{hi:g}; sd = range / {D2_TEN}, the "
                                    f"expected range of ten readings (assumed: {table} gives no count)")
    sd_e2 = (hi * hi - lo * lo) / D2_TEN
    reading = READ_HEIGHT_SD_M / height_m
    sd = math.hypot(sd_e2, reading)
    return sd, (f"paper {table}: {a}-{b} restitution {lo:g}-{hi:g}, so h/H = e^2 {lo * lo:.3f}-{hi * hi:.3f}, "
                f"sd {sd_e2:.4f} (range / {D2_TEN}, ten readings assumed); with a video reading of h to {READ_HEIGHT_SD_M * 1e3:g} mm "
                f"(estimate: high-speed video against a backdrop) at H = {height_m * 1e3:g} mm, {reading:.4f}")


READ_HEIGHT_SD_M = 0.001


def _responses(pairs, bounds=(-math.inf, math.inf)) -> tuple[Response, ...]:
    return tuple(Response(name, unit, float(sd), src, bounds) for name, unit, (sd, src) in pairs)


# --------------------------------------------------------------------------------------------
# the tests
# --------------------------------------------------------------------------------------------
LAYER_ORIENTATIONS = {"small": 2, "real": 6}


def _incline(surface: str):
    def run(spec, seed, size, component):
        n = LAYER_ORIENTATIONS[size] if surface == "layer" else 1
        sliding, rolling = onset_angles(spec, component, surface, seed=seed, orientations=n)
        return {"sliding_angle_deg": sliding, "rolling_angle_deg": rolling}
    return run


def _incline_responses(surface: str, component: str):
    other = "steel" if surface == "steel" else component
    return _responses([("sliding_angle_deg", "deg", _angle_sd("static_friction", component, other)),
                       ("rolling_angle_deg", "deg", _angle_sd("rolling_friction", component, other))],
                      bounds=(0.0, 90.0))  # the plane tilts to vertical and stops


DROP_HEIGHTS_M = (0.05, 0.2, 0.5)


def _rebound_name(h: float) -> str:
    return f"ratio_{round(h * 1e3):d}mm"


def _rebound(spec, seed, size, component):
    return {_rebound_name(h): drop.rebound_ratio(spec, component, h) for h in DROP_HEIGHTS_M}


def _rebound_responses(component: str):
    return _responses([(_rebound_name(h), "-", _restitution_sd(component, "steel", True, h)) for h in DROP_HEIGHTS_M],
                      bounds=(0.0, 1.0))


def _collision(spec, seed, size, component):
    return {"restitution": drop.collision_restitution(spec, component)}


def _free_fall(spec, seed, size, component):
    return {"time_1m_s": drop.free_fall_time(spec, component, 1.0)}


FREE_FALL_SD = (0.002, "estimate: release and landing each read to +-1 frame of a 500 frame/s high-speed video "
                       "(the paper films its drop test) plus the jitter of a hand release; about 2 ms")

# the angle-of-repose set-ups: (name, cylinder inner diameter m, lift speed m/s, seeds small, seeds real)
AOR_SETUPS = (("paper", 0.020, 0.05, 1200, 3000),   # the paper's test (the LIGGGHTS peer run's geometry)
              ("slow", 0.020, 0.01, 1200, 3000),    # the same lifted five times slower
              ("wide", 0.040, 0.05, 2400, 6000))    # a cylinder twice as wide, twice the seeds
# The bulk tests step at 0.2 T_R with the half-step force velocity (BatterySimulator's default).
# Cohesive specs step at 0.1 (ModelSpec.dt_fraction). (Under protocol 2 the central set's bulk
# density read 576 / 584 kg/m^3 at 0.2 and 720 / 732 with the predicted velocity at 0.3: README,
# "The velocity the damping sees". Both were the lattice fill, standing or toppled; protocol 3
# fills at random: README, "The bulk rigs measured a lattice".)
BULK_DT_FRACTION = 0.2
AOR_RUN = {"small": dict(fill_time_s=0.12, rest_max_s=0.20), "real": dict(fill_time_s=0.40, rest_max_s=0.50)}
# The pile is read as dem.measure reads it, on 8 sides, but with its toe where the surface stands
# 1.5 diameters above the plate rather than 2: the model's piles are flat (~10 deg, 3-5 diameters
# high at these sizes), and at 2 diameters a side's toe falls inside the plateau left by the
# cylinder (the reading then swings by +-10 deg between sides); 1.5 still leaves out the monolayer
# of run-away seeds (tops at 1 diameter).
AOR_TOE_DIAMETERS = 1.5


def _angle_of_repose(spec, seed, size, component):
    if component == "cluster":
        return _cluster_pile(spec, seed, size)
    out = {}
    run = AOR_RUN[size]
    for k, (name, diameter, speed, n_small, n_real) in enumerate(AOR_SETUPS):
        n = n_small if size == "small" else n_real
        rng = np.random.default_rng([seed, k])
        pour = seed_pour(spec, n, seed_radius_m(), rng)
        geometry = LiftingCylinderGeometry(cylinder_inner_diameter_m=diameter, lift_speed_m_s=speed, lift_height_m=0.0,
                                           fill_time_s=run["fill_time_s"], rest_max_s=run["rest_max_s"],
                                           lift_until_clear=True)
        # a draw of large seeds (elongated, and polydisperse: the lattice cell is the largest's)
        # gets a taller cylinder rather than an error; every other draw keeps the rig as it is
        geometry = geometry.holding(lattice_fill_height(pour.bounding_radii(), 0.5 * diameter))
        test = LiftingCylinderTest(spec.materials, spec.model, seed=seed, geometry=geometry, pour=pour,
                                   dt_fraction=spec.dt_fraction(BULK_DT_FRACTION), air=spec.air)
        result = test.run()
        pile = measure_pile_angle(result.positions_m, result.radii_m, bin_m=test.particle_diameter_m, n_sides=8,
                                  toe_height_diameters=AOR_TOE_DIAMETERS)
        out[f"{name}_angle_deg"] = pile.angle_deg
        out[f"{name}_cone_deg"] = pile.cone_angle_deg
        out[f"{name}_curvature_1_m"] = profile_curvature(pile)
        out[f"{name}_toe_mm"] = pile.toe_radius_m * 1e3
    return out


AOR_SD = {
    "angle_deg": (1.0, "estimate (the paper prints the mean of ten tests, 27.34 deg, without an SD): an angle gauge "
                       "laid on a flank about 20 mm long that is rough by a seed radius reads within +-atan(0.75/20) "
                       "= +-2.1 deg (sd 1.2 deg), read on both flanks: about 1 deg"),
    "cone_deg": (1.4, "estimate: atan(H / R) from a pile about 15 mm high and 30 mm in toe radius, H read to 0.5 mm "
                      "and R to 1.5 mm: 1.4 deg"),
    "curvature_1_m": (10.0, "estimate: a quadratic through 20 profile points (one per mm of a photograph) over the "
                            "18 mm flank window of a real seed pile, the surface rough by a seed radius (0.75 mm): "
                            "sd(h'') = 2 sigma sqrt(180) / (sqrt(20) L^2) = 14 1/m, curvature 14 / (1 + tan^2 27 "
                            "deg)^1.5 = 10 1/m"),
    "toe_mm": (1.5, "estimate: the pile's edge read with a ruler to +-1 mm, ragged by about a seed diameter"),
}
AOR_UNITS = {"angle_deg": "deg", "cone_deg": "deg", "curvature_1_m": "1/m", "toe_mm": "mm"}
AOR_BOUNDS = {"angle_deg": (-90.0, 90.0), "cone_deg": (0.0, 90.0), "toe_mm": (0.0, math.inf)}


def _aor_responses():
    return tuple(Response(f"{name}_{key}", AOR_UNITS[key], *AOR_SD[key], AOR_BOUNDS.get(key, (-math.inf, math.inf)))
                 for name, *_ in AOR_SETUPS for key in AOR_SD)


# The cluster pile: the rig of the cluster calibration (assets/calibration/cluster.toml: the four
# kinds at the 8 mm representative size, EDEM rolling, a 100 mm cylinder; the paper gives none for
# clusters) with both early ends of the seed protocol study (the lift ends once the cylinder is
# clear, the fill once the bed is at rest). It is read by the chord, the reading validated for
# clump piles, which needs a pile about 4.5 cluster sizes high: 1,000 clusters ("real"; the
# calibration's). "small" (CI) pours 250 into a 60 mm cylinder: a pile about 3-4 sizes high, which
# the chord often cannot read (a NaN), so it checks the plumbing, not the angle.
CLUSTER_PILE_RUN = {"small": dict(n_particles=250, cylinder_inner_diameter_m=0.060),
                    "real": dict(n_particles=None, cylinder_inner_diameter_m=None)}
CLUSTER_PILE_SD = {
    "angle_deg": (1.6, "estimate: an angle gauge laid on a flank about 60 mm long that is rough by a cluster radius "
                       "(4 mm) reads within +-atan(4/60) = +-3.8 deg (sd 2.2 deg), read on both flanks: 1.6 deg"),
    "cone_deg": (1.9, "estimate: atan(H / R) from a pile about 40 mm high and 70 mm in toe radius, H read to 2 mm and "
                      "R to 4 mm (the surface is rough by a cluster radius): 1.9 deg"),
    "toe_mm": (8.0, "estimate: the pile's edge read with a ruler, ragged by about a cluster size (8 mm)"),
}


def _cluster_pile(spec, seed, size):
    from dem.rigs.calibration import load_calibration_config  # the calibration rig, reused as it is

    run = CLUSTER_PILE_RUN[size]
    overrides = {"calibration": {"n_particles": run["n_particles"]} if run["n_particles"] else {},
                 "geometry": {"lift_until_clear": True, "fill_until_settled": True}
                 | ({"cylinder_inner_diameter_m": run["cylinder_inner_diameter_m"]}
                    if run["cylinder_inner_diameter_m"] else {})}
    sim = load_calibration_config("cluster", overrides=overrides).simulator
    test = LiftingCylinderTest(spec.materials, spec.model, seed=seed, geometry=sim.geometry, pour=sim.pour(seed),
                               dt_fraction=spec.dt_fraction(sim.dt_fraction), air=spec.air)
    pile = test.run().pile
    return {"paper_angle_deg": pile.chord_angle_deg, "paper_cone_deg": pile.cone_angle_deg,
            "paper_toe_mm": pile.toe_radius_m * 1e3}


def _cluster_pile_responses():
    return tuple(Response(f"paper_{key}", AOR_UNITS[key], *CLUSTER_PILE_SD[key], AOR_BOUNDS[key])
                 for key in CLUSTER_PILE_SD)


DENSITY_RUN = {"small": dict(n=700, cup_diameter_m=0.014), "real": dict(n=4000, cup_diameter_m=0.030)}


def _bulk_density(spec, seed, size, component):
    return {"density_kg_m3": bulk.bulk_density(spec, seed=seed, dt_fraction=spec.dt_fraction(BULK_DT_FRACTION),
                                              **DENSITY_RUN[size])}


DENSITY_SD = (4.0, "estimate: a levelled 100 ml cup weighed to 0.01 g, the levelling repeatable to about 0.5 % of "
                   "~750 kg/m^3")

ORIFICES_D = (6.0, 9.0)
DISCHARGE_RUN = {"small": dict(n=1500, container_diameter_m=0.024, window_s=(0.04, 0.16)),
                 "real": dict(n=8000, container_diameter_m=0.040, window_s=(0.05, 0.30))}


def _discharge_name(orifice_d: float) -> str:
    return f"rate_{orifice_d:g}d_g_s"


def _discharge(spec, seed, size, component):
    rates = bulk.discharge_rates(spec, ORIFICES_D, seed=seed, dt_fraction=spec.dt_fraction(BULK_DT_FRACTION),
                                 **DISCHARGE_RUN[size])
    return {_discharge_name(o): w for o, w in zip(ORIFICES_D, rates)}


def _discharge_responses():
    d = 2.0 * seed_radius_m()
    rho_b = 0.62 * float(load_card_table()["materials"]["seed"]["density_kg_m3"]["value"])  # random packing
    out = []
    for o in ORIFICES_D:
        w = bulk.beverloo_rate_kg_s(rho_b, o * d, d) * 1e3
        out.append(Response(_discharge_name(o), "g/s", round(0.02 * w, 3),
                            f"estimate: 2 % of the rate (mass collected over a timed interval, weighed to 0.01 g, "
                            f"timed to ~1 %, plus run-to-run scatter); Beverloo's {w:.1f} g/s at "
                            f"rho_b = {rho_b:.0f} kg/m^3", (0.0, math.inf)))
    return tuple(out)


def _build_tests() -> dict[str, LabTest]:
    single = COMPONENTS
    tests = [
        LabTest("incline_steel", "single",
                "Incline on the 45-steel plate (paper Eqs. 4-5), tilted continuously until the particle moves: "
                "sliding onset of a rotation-held seed (a chain along the slope) and rolling onset of a free one "
                "(a chain across the slope), deg.",
                _incline_responses("steel", "seed"), _incline("steel"), single,
                {c: _incline_responses("steel", c) for c in single}),
        LabTest("incline_layer", "single",
                "The same on the plate covered by a glued monolayer of the particles (fixed in space), as the paper "
                "measures particle-particle friction; the reading includes climbing out of the layer's hollows "
                "(~30 deg for spheres), mean over the layer's orientation (dem.rigs.incline.onset_angles), deg.",
                _incline_responses("layer", "seed"), _incline("layer"), single,
                {c: _incline_responses("layer", c) for c in single}),
        LabTest("rebound", "single",
                "Drop onto the steel plate from rest (paper Eq. 7): rebound height over drop height h/H from "
                "50, 200 and 500 mm, which shows a velocity-dependent restitution and air drag.",
                _rebound_responses("seed"), _rebound, single, {c: _rebound_responses(c) for c in single}),
        LabTest("collision", "single",
                f"Head-on collision of two particles without gravity (paper Eq. 6, the air track), one at "
                f"{drop.COLLISION_SPEED_M_S:g} m/s onto one at rest: normal restitution (-).",
                _responses([("restitution", "-", _restitution_sd("seed", "seed"))], (0.0, 1.0)), _collision, single,
                {c: _responses([("restitution", "-", _restitution_sd(c, c))], (0.0, 1.0)) for c in single}),
        LabTest("free_fall", "flight", "Time to fall 1.0 m from rest (s): sqrt(2 h / g) = 0.4515 s in vacuum; "
                "air drag shows here.",
                _responses([("time_1m_s", "s", FREE_FALL_SD)], (0.0, math.inf)), _free_fall, single),
        LabTest("angle_of_repose", "bulk",
                "Lifting-cylinder angle of repose (dem.rigs.lifting_cylinder) in three set-ups: the paper's "
                "(20 mm cylinder lifted at 0.05 m/s), lifted at 0.01 m/s, and a 40 mm cylinder at 0.05 m/s with "
                "twice the seeds; per set-up the flank-fit angle and the cone angle atan(H / toe) (deg), the "
                "flank's curvature from a quadratic profile fit (1/m, dem.measure.profile_curvature) and the toe "
                "radius (mm). Clusters: the cluster calibration's pile (1,000 clusters, 100 mm cylinder), read by "
                "the chord from toe to apex, its cone angle and its toe radius.",
                _aor_responses(), _angle_of_repose, ("seed", "cluster"), {"cluster": _cluster_pile_responses()}),
        LabTest("bulk_density", "bulk",
                "Poured bulk density (kg/m^3): seeds poured into a steel cup and settled; the seed mass inside a "
                "central region (two diameters clear of the wall, floor and surface) over its volume "
                "(dem.rigs.discharge.bulk_density).",
                _responses([("density_kg_m3", "kg/m^3", DENSITY_SD)], (0.0, math.inf)), _bulk_density),
        LabTest("discharge", "bulk",
                "Mass discharge rate (g/s) through circular orifices of 6 and 9 seed diameters in the flat bottom "
                "of a steel container (a triangle-mesh annulus), the slope of the discharged mass over the steady "
                "part of the flow (dem.rigs.discharge.discharge_rates); Beverloo's law predicts it.",
                _discharge_responses(), _discharge),
    ]
    return {t.name: t for t in tests}


TESTS: dict[str, LabTest] = _build_tests()
# The battery's protocol version: part of every stored run's stage (app/gap.py), so a store
# filled under an earlier protocol is not mixed with new runs. Bump it when a rig's protocol
# changes what a run returns. 2: half-step force velocity, bulk tests at 0.2 T_R (was 0.3).
# 3: the bulk tests fill their containers at random, not on the lattice (dem/rigs/discharge.py).
PROTOCOL = 3
# the paper's calibration evidence: its angle of repose and its single-particle tests
# (the paper's drop test used one height, which it does not give: the middle one here; the other
# heights are held out, where a speed-dependent restitution shows)
CALIBRATION_TESTS: tuple[str, ...] = ("angle_of_repose.paper_angle_deg", "incline_steel", "incline_layer",
                                      "rebound.ratio_200mm", "collision")


def _select(tests, component: str) -> list[LabTest]:
    if tests is None:
        return [t for t in TESTS.values() if component in t.components]
    if isinstance(tests, str):
        tests = [tests]
    unknown = [t for t in tests if t not in TESTS]
    if unknown:
        raise ValueError(f"unknown battery tests {unknown}; the battery has {', '.join(TESTS)}")
    return [TESTS[t] for t in tests]


def battery_responses(tests=None, component: str = "seed") -> list[tuple[str, Response]]:
    """("test.response", Response) of the tests (default: every test of `component`) in the
    battery's order, with the real sds of `component`."""
    check_component(component)
    return [(f"{t.name}.{r.name}", r) for t in _select(tests, component) for r in t.responses_for(component)]


def reading_pile(key: str) -> str:
    """The simulation a battery response is read from: each angle-of-repose set-up its own pile
    (one seed, three piles, their own random draws), every other test one run or bed (a cluster
    pile's angle, cone and toe; the two orifices of one settled bed). Readings of one pile share
    its noise, in DEM and in the lab."""
    test, response = key.split(".", 1)
    if test == "angle_of_repose":
        setup = response.split("_", 1)[0]
        if setup in {name for name, *_ in AOR_SETUPS}:
            return f"{test}.{setup}"
    return test


def run_battery(spec: ModelSpec, tests=None, seed: int = 0, size: str = "small", component: str = "seed",
                progress: Callable[[str], None] | None = None) -> dict[str, float]:
    """{"test.response": value} of the tests (default: every test of `component`), in the order
    of battery_responses; `progress(message)` after each test."""
    check_size(size)
    check_component(component)
    chosen = _select(tests, component)
    for t in chosen:
        if component not in t.components:
            raise ValueError(f"test {t.name} runs for {', '.join(t.components)}, not {component!r}")
    out = {}
    for i, t in enumerate(chosen):
        start = time.perf_counter()
        for name, value in t.run(spec, seed, size, component).items():
            out[f"{t.name}.{name}"] = value
        if progress is not None:
            progress(f"{t.name} done ({i + 1}/{len(chosen)}, {time.perf_counter() - start:.1f} s)")
    return out
