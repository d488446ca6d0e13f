"""The bridge from the test battery to a gap diagnosis, and the digital twin that plays "real".

* `BatterySimulator`: the `simulate(point) -> responses` a diagnosis calls (doe.diagnosis): it
  sets the point's contact parameters on the base card, switches its effect on (dem.effects)
  and runs the battery (dem/rigs/battery.py) with the point's seed. Plain data only, so it
  pickles to worker processes.
* `component_parameters`: the baseline parameters of a component (its particle-particle and
  particle-steel static friction, rolling friction, restitution) with the paper's calibrated
  values as the centre and Tables 2-5's measured ranges.
* `DEFAULT_STRENGTHS`: the strengths at which each candidate effect's signature is simulated.
* `TWIN_RANGES`: the strengths the blind benchmark's twins are drawn from (app/gap.py), inside
  the simulated ones so that no drawn twin needs the surrogate to extrapolate.
* `twin_measurement`: a "real" material with an effect switched on, measured by the battery
  with a lab's replicate noise; the truth is returned separately (the diagnosis never sees it).

dem does not import doe: app/gap.py joins this module to doe.diagnosis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dem.contact import ContactModel
from dem.effects import EFFECTS, ModelSpec, with_effect
from dem.materials import DEFAULT_MATERIAL_CARD, PAIR_PARAMETERS, load_card_table, load_material_card
from dem.rigs import battery

# Finite-difference steps of the baseline parameters: about a quarter of the measured ranges
# of Tables 2-5 for the seed (static 0.48-0.72, rolling 0.01-0.07, restitution 0.38-0.48).
PARAMETER_STEPS = {"static_friction": 0.05, "rolling_friction": 0.01, "restitution": 0.02}

# Strengths twins are drawn from (low, high), per continuous effect: what millet could plausibly
# show (dem/effects.py gives each effect's unit). The first blind benchmarks drew off + 0.5 to
# 1.25 x (largest simulated strength - off); these are those ranges, fixed here so that adding
# simulated strengths no longer moves them. soft_clusters (off 1.0, simulated 0.3 and 0.1) would
# have been drawn down to -0.125, below any modulus: its range is set by hand inside (0, 1).
TWIN_RANGES = {
    "cohesion": (2.5e4, 6.25e4),
    "polydispersity": (0.075, 0.1875),
    "elongation": (1.25, 1.625),
    "viscoelastic": (7.5e-6, 1.875e-5),
    "air_drag": (0.5, 1.25),
    "soft_clusters": (0.1, 0.55),
}

# Strengths at which each effect's signature is simulated (the response is quadratic through the
# nearest three points, with the off value; the diagnosis' profile extrapolates up to 1.25 x the
# largest). Each reaches the top of its TWIN_RANGES, so a drawn twin is always interpolated.
DEFAULT_STRENGTHS = {
    # more points: the incline reading saturates at its 90 deg stop near 4e4 and the pile turns
    # from a heap into a standing column between 1e4 and 2e4 (a quadratic through two points
    # missed the first: the first blind benchmark called every cohesion twin unexplained)
    "cohesion": (1.0e4, 2.5e4, 4.0e4, 5.0e4, 6.25e4),
    "polydispersity": (0.05, 0.15, 0.1875),
    "elongation": (1.2, 1.5, 1.625),
    "rolling_type_c": (1.0,),
    "viscoelastic": (5.0e-6, 1.5e-5, 1.875e-5),
    "air_drag": (0.5, 1.0, 1.25),
    "soft_clusters": (0.3, 0.1),
}
# Effects that do nothing to a component's battery (soft_clusters changes only the cluster card).
INERT = {"seed": ("soft_clusters",), "stalk": ("soft_clusters", "polydispersity", "elongation"),
         "cluster": ("polydispersity", "elongation")}


def candidate_effects(component: str) -> list[str]:
    return [e for e in EFFECTS if e not in INERT.get(component, ())]


@dataclass(frozen=True)
class ParameterRow:
    name: str             # "seed-steel.static_friction"
    nominal: float
    step: float
    measured_range: tuple[float, float] | None


def _step(component: str, parameter: str, measured_range) -> float:
    """The finite-difference step of a baseline parameter: a quarter of its measured range. The
    seed keeps PARAMETER_STEPS, the quarter ranges rounded down, which its stored surrogate runs
    were made with. For the cluster it matters: its pile's chord scatters by 0.4-2.1 deg (sd) between
    seeds (the cluster calibration's centre piles; the battery's, README), and a step of 0.01 in
    cluster-cluster mu_r (an eighth of its 0.01-0.09) moves it about 0.5 deg (the screening)."""
    if component == "seed" or not measured_range:
        return PARAMETER_STEPS[parameter]
    return 0.25 * (float(measured_range[1]) - float(measured_range[0]))


def component_parameters(component: str = "seed", card: str | Path = DEFAULT_MATERIAL_CARD,
                         contact_set: str = "calibrated") -> list[ParameterRow]:
    materials = load_material_card(card, contact_set)
    table = load_card_table(card)
    ranges = table.get("measured_range", {})
    rows = []
    for other in (component, "steel"):
        pair = materials.pair(component, other)
        label = f"{component}-{other}"
        for p in PAIR_PARAMETERS:
            r = ranges.get(p, {}).get(label) or ranges.get(p, {}).get(f"{other}-{component}")
            rows.append(ParameterRow(f"{label}.{p}", float(getattr(pair, p)), _step(component, p, r),
                                     (float(r[0]), float(r[1])) if r else None))
    return rows


def apply_parameters(materials, theta: dict):
    for name, value in theta.items():
        pair, parameter = name.split(".")
        a, b = pair.split("-")
        materials = materials.with_pair_value(a, b, parameter, value)
    return materials


@dataclass(frozen=True)
class BatterySimulator:
    """simulate(point) -> {"test.response": value} for doe.diagnosis (see the module docstring)."""

    component: str = "seed"
    tests: tuple[str, ...] | None = None
    size: str = "small"
    card: str = str(DEFAULT_MATERIAL_CARD)
    contact_set: str = "calibrated"
    rolling: str = "edem"
    threads: int = 1
    # the half-step velocity: stable under the viscoelastic twins' damping at the battery's steps,
    # and its bulk responses nearer the converged ones (dem/rigs/battery.py, BULK_DT_FRACTION)
    force_velocity: str = "half-step"

    def spec(self, theta: dict, effects: dict | None = None) -> ModelSpec:
        materials = apply_parameters(load_material_card(self.card, self.contact_set), theta)
        spec = ModelSpec(materials, ContactModel(rolling=self.rolling, force_velocity=self.force_velocity))
        for name, value in (effects or {}).items():
            spec = with_effect(spec, name, value)
        return spec

    def keys(self) -> list[str]:
        return [k for k, _ in battery.battery_responses(self.tests, self.component)]

    def real_sd(self) -> dict[str, float]:
        return {k: r.real_sd for k, r in battery.battery_responses(self.tests, self.component)}

    def bounds(self) -> dict[str, tuple[float, float]]:
        """What each rig can read at all (an incline stops at 90 deg, a ratio lies in [0, 1])."""
        return {k: r.bounds for k, r in battery.battery_responses(self.tests, self.component)}

    def piles(self) -> dict[str, str]:
        """The simulation each response is read from (battery.reading_pile)."""
        return {k: battery.reading_pile(k) for k in self.keys()}

    def __call__(self, point: dict) -> dict[str, float]:
        effects = {point["effect"]: point["strength"]} if point.get("effect") else {}
        return self.run(point["theta"], effects, int(point["seed"]))

    def run(self, theta: dict, effects: dict, seed: int) -> dict[str, float]:
        """One battery on `threads` numba threads (restored afterwards): runs side by side in
        worker processes must not each start a thread per core, or every parallel region waits
        for a descheduled thread (twins on two workers ran over 11 min each without finishing,
        where a small battery takes about a minute on one thread)."""
        from dem.simulation import threads_for

        with threads_for(self.threads):
            out = battery.run_battery(self.spec(theta, effects), self.tests, seed=seed, size=self.size,
                                      component=self.component)
        return {k: float(v) for k, v in out.items()}


@dataclass
class TwinCase:
    """A simulated "real" material: what a lab would measure, and (separately) the truth."""

    measured: list[dict]          # rows: test, component, response, value, sd
    truth: dict = field(default_factory=dict)


def twin_measurement(sim: BatterySimulator, effects: dict[str, float], seed: int,
                     theta: dict | None = None, dem_seed_offset: int = 1000, clean: dict | None = None) -> TwinCase:
    """Run the battery with `effects` switched on (DEM seed `dem_seed_offset + seed`, never a
    surrogate seed) and add each response's real replicate noise (rng seeded with `seed`).
    `clean`: the noise-free responses of that run when already computed (a run store).
    A response the rig could not read (not finite) is left out of the measured table, as a lab
    would leave a failed reading out, and named in the truth."""
    params = component_parameters(sim.component, sim.card, sim.contact_set)
    theta = {p.name: p.nominal for p in params} | dict(theta or {})
    if clean is None:
        clean = sim.run(theta, effects, dem_seed_offset + seed)
    rng = np.random.default_rng(seed)
    rows, missing = [], []
    for key, response in battery.battery_responses(sim.tests, sim.component):
        test, name = key.split(".", 1)
        value = clean[key] + rng.normal(0.0, response.real_sd)
        if not math.isfinite(value):
            missing.append(key)
            continue
        rows.append({"test": test, "component": sim.component, "response": name, "value": float(value),
                     "sd": float(response.real_sd)})
    truth = {"effects": dict(effects), "seed": int(seed), "dem_seed": dem_seed_offset + int(seed),
             "theta": theta, "noise_free": clean, "component": sim.component, "size": sim.size, "missing": missing}
    return TwinCase(rows, truth)
