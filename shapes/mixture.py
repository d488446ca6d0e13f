"""Size and shape mixtures: a reproducible population of template keys and scale factors.

A population is n particles, each a template key and a scale factor: the particle is the
key's reference template scaled by the factor (lengths x s, mass x s^3, inertia x s^5), so a
whole size distribution needs one template per shape. Keys and references:

  "seed"            the 0.75 mm model sphere; scale = sampled equal-volume diameter / 1.5 mm
  "cluster/<kind>"  the kind at the representative 8 mm; scale = sampled size / 8 mm
  "stalk/ld=<a>"    a stalk of length/diameter a (binned by aspect_step) at 1 mm diameter;
                    scale = sampled diameter / 1 mm (the length is then a * diameter, within
                    half a bin of the sampled one)

Counts per component and per cluster kind follow the fractions exactly (largest remainder),
in shuffled order; sizes are drawn from the given laws. The same rng_seed gives the same
population.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shapes.assets import CLUSTER_KINDS, ShapeData, load_shape_data
from shapes.builders import cluster_template, sample_seed_axes, seed_template, stalk_template
from shapes.template import ParticleTemplate

COMPONENTS = ("seed", "cluster", "stalk")
STALK_REFERENCE_DIAMETER_M = 1e-3  # a unit of scale, not a material number
LAWS = ("fixed", "uniform", "normal")


@dataclass(frozen=True)
class SizeDistribution:
    """A length distribution (m): fixed, uniform on [low, high], or normal(mean, sd) cut to [low, high]."""

    law: str
    mean_m: float = 0.0
    sd_m: float = 0.0
    low_m: float = 0.0
    high_m: float = np.inf

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"unknown size law {self.law!r}; use one of {', '.join(LAWS)}")
        if self.law == "fixed" and not self.mean_m > 0.0:
            raise ValueError(f"a fixed size needs mean_m > 0, got {self.mean_m}")
        if self.law == "uniform" and not (0.0 < self.low_m < self.high_m < np.inf):
            raise ValueError(f"a uniform size needs 0 < low_m < high_m (finite), got [{self.low_m}, {self.high_m}]")
        if self.law == "normal" and not (self.mean_m > 0.0 and self.sd_m >= 0.0 and self.low_m < self.high_m
                                         and self.low_m <= self.mean_m <= self.high_m):
            raise ValueError("a normal size needs mean_m > 0, sd_m >= 0 and low_m <= mean_m <= high_m")

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        if self.law == "fixed":
            return np.full(count, self.mean_m)
        if self.law == "uniform":
            return rng.uniform(self.low_m, self.high_m, count)
        out = rng.normal(self.mean_m, self.sd_m, count)
        for _ in range(1000):  # redraw what falls outside [low, high]
            bad = (out < self.low_m) | (out > self.high_m) | (out <= 0.0)
            if not bad.any():
                return out
            out[bad] = rng.normal(self.mean_m, self.sd_m, int(bad.sum()))
        raise ValueError("the normal size law puts almost no mass inside [low_m, high_m]; widen the bounds")


def measured_ranges_uniform(data: ShapeData | None = None) -> dict[str, SizeDistribution]:
    """Cluster size and stalk length/diameter uniform over the paper's measured ranges.
    The ranges are measured; the uniform law is an assumption (Fig. 6 is not tabulated)."""
    d = data if data is not None else load_shape_data()
    return {
        "cluster_size": SizeDistribution("uniform", low_m=d.cluster_size_range_m[0], high_m=d.cluster_size_range_m[1]),
        "stalk_length": SizeDistribution("uniform", low_m=d.stalk_length_range_m[0], high_m=d.stalk_length_range_m[1]),
        "stalk_diameter": SizeDistribution("uniform", low_m=d.stalk_diameter_range_m[0], high_m=d.stalk_diameter_range_m[1]),
    }


@dataclass(frozen=True)
class MixtureSpec:
    """What to sample. Fractions are by number and must each sum to 1.
    seed_diameter None: equal-volume diameters of seeds drawn from the measured L, W, H laws."""

    component_fractions: dict[str, float]
    cluster_kind_fractions: dict[str, float]
    cluster_size: SizeDistribution
    stalk_length: SizeDistribution
    stalk_diameter: SizeDistribution
    seed_diameter: SizeDistribution | None = None
    stalk_aspect_step: float = 1.0


@dataclass(frozen=True)
class Population:
    """n particles: keys[i] names the reference template, scales[i] its scale factor."""

    keys: np.ndarray  # (n,) str
    scales: np.ndarray  # (n,) float
    counts: dict[str, int]
    references: dict[str, dict] = field(default_factory=dict)  # key -> how to build its template

    def build_templates(self, data: ShapeData | None = None) -> dict[str, ParticleTemplate]:
        """One reference template per key (paper fill settings)."""
        d = data if data is not None else load_shape_data()
        out = {}
        for key, ref in self.references.items():
            if ref["component"] == "seed":
                out[key] = seed_template(data=d)
            elif ref["component"] == "cluster":
                out[key] = cluster_template(ref["kind"], data=d)
            else:
                out[key] = stalk_template(ref["length_m"], ref["diameter_m"], data=d)
        return out

    def mass_fractions(self, templates: dict[str, ParticleTemplate]) -> dict[str, float]:
        """Mass fraction of each component, from the templates' masses times scale^3."""
        missing = set(self.counts) - set(templates)
        if missing:
            raise ValueError(f"templates missing for keys {sorted(missing)}; build them with build_templates()")
        mass = np.array([templates[k].mass_kg for k in self.keys]) * self.scales**3
        comp = np.array([k.split("/")[0] for k in self.keys])
        total = mass.sum()
        return {c: float(mass[comp == c].sum() / total) for c in COMPONENTS}


def _allocate(n: int, fractions: dict[str, float], names: tuple[str, ...], what: str) -> dict[str, int]:
    unknown = set(fractions) - set(names)
    if unknown:
        raise ValueError(f"unknown {what} {sorted(unknown)}; use {', '.join(names)}")
    f = np.array([float(fractions.get(k, 0.0)) for k in names])
    if np.any(~np.isfinite(f)) or np.any(f < 0.0) or abs(f.sum() - 1.0) > 1e-6:
        raise ValueError(f"{what} fractions must be >= 0 and sum to 1 (number fractions); got {dict(fractions)}")
    exact = n * f
    counts = np.floor(exact).astype(int)
    counts[np.argsort(-(exact - counts), kind="stable")[: n - counts.sum()]] += 1
    return {k: int(c) for k, c in zip(names, counts)}


def sample_population(n_particles: int, spec: MixtureSpec, rng_seed: int, data: ShapeData | None = None) -> Population:
    """Draw a population of n_particles from spec; identical for identical rng_seed."""
    if isinstance(n_particles, bool) or not isinstance(n_particles, (int, np.integer)) or n_particles < 0:
        raise ValueError(f"n_particles must be a non-negative integer, got {n_particles!r}")
    if not spec.stalk_aspect_step > 0.0:
        raise ValueError(f"stalk_aspect_step must be positive, got {spec.stalk_aspect_step}")
    d = data if data is not None else load_shape_data()
    rng = np.random.default_rng(rng_seed)
    per_component = _allocate(int(n_particles), spec.component_fractions, COMPONENTS, "component")
    keys, scales, refs = [], [], {}

    n = per_component["seed"]
    if n:
        if spec.seed_diameter is None:
            diam = np.prod(sample_seed_axes(n, int(rng.integers(2**63)), d), axis=1) ** (1.0 / 3.0)
        else:
            diam = spec.seed_diameter.sample(n, rng)
        keys += ["seed"] * n
        scales.append(diam / (2.0 * d.seed_radius_m))
        refs["seed"] = {"component": "seed", "radius_m": d.seed_radius_m}

    n = per_component["cluster"]
    if n:
        kinds = _allocate(n, spec.cluster_kind_fractions, CLUSTER_KINDS, "cluster kind")
        for kind, m in kinds.items():
            if m:
                keys += [f"cluster/{kind}"] * m
                scales.append(spec.cluster_size.sample(m, rng) / d.cluster_size_m)
                refs[f"cluster/{kind}"] = {"component": "cluster", "kind": kind, "size_m": d.cluster_size_m}

    n = per_component["stalk"]
    if n:
        length = spec.stalk_length.sample(n, rng)
        diameter = spec.stalk_diameter.sample(n, rng)
        step = spec.stalk_aspect_step
        aspect = np.maximum(np.round(length / diameter / step) * step, 1.0)  # a chain needs L >= D
        for a in np.unique(aspect):
            key = f"stalk/ld={a:g}"
            refs[key] = {"component": "stalk", "length_m": a * STALK_REFERENCE_DIAMETER_M,
                         "diameter_m": STALK_REFERENCE_DIAMETER_M}
        keys += [f"stalk/ld={a:g}" for a in aspect]
        scales.append(diameter / STALK_REFERENCE_DIAMETER_M)

    keys_arr = np.array(keys, dtype=object)
    scales_arr = np.concatenate(scales) if scales else np.zeros(0)
    order = rng.permutation(len(keys_arr))
    keys_arr, scales_arr = keys_arr[order], scales_arr[order]
    uniq, cnt = np.unique(keys_arr.astype(str), return_counts=True) if len(keys_arr) else ([], [])
    return Population(keys=keys_arr.astype(str), scales=scales_arr,
                      counts={str(k): int(c) for k, c in zip(uniq, cnt)}, references=refs)
