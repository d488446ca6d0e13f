"""Mixtures: exact counts, reproducible draws, sizes within the laws, scale factors consistent."""
import numpy as np
import pytest

from shapes.assets import load_shape_data
from shapes.mixture import MixtureSpec, SizeDistribution, measured_ranges_uniform, sample_population

DATA = load_shape_data()


def spec(**over):
    sizes = measured_ranges_uniform(DATA)
    base = dict(
        component_fractions={"seed": 0.7, "cluster": 0.2, "stalk": 0.1},
        cluster_kind_fractions={"spheroid": 0.25, "cuboid": 0.25, "pyramid": 0.25, "ellipsoid": 0.25},
        cluster_size=sizes["cluster_size"], stalk_length=sizes["stalk_length"],
        stalk_diameter=sizes["stalk_diameter"], stalk_aspect_step=2.0,
    )
    base.update(over)
    return MixtureSpec(**base)


def test_counts_follow_fractions_and_draws_are_reproducible():
    a = sample_population(1000, spec(), rng_seed=42, data=DATA)
    b = sample_population(1000, spec(), rng_seed=42, data=DATA)
    c = sample_population(1000, spec(), rng_seed=43, data=DATA)
    assert a.counts["seed"] == 700
    assert sum(v for k, v in a.counts.items() if k.startswith("cluster/")) == 200
    assert all(a.counts[f"cluster/{k}"] == 50 for k in ("spheroid", "cuboid", "pyramid", "ellipsoid"))
    assert sum(v for k, v in a.counts.items() if k.startswith("stalk/")) == 100
    assert np.array_equal(a.keys, b.keys) and np.array_equal(a.scales, b.scales)
    assert not np.array_equal(a.scales, c.scales)


def test_scales_reproduce_the_sampled_sizes():
    pop = sample_population(2000, spec(), rng_seed=1, data=DATA)
    seed = pop.scales[pop.keys == "seed"] * 2 * DATA.seed_radius_m
    # equal-volume diameters of the measured seeds: mean (1.55*1.51*1.48)^(1/3) mm, tiny spread
    assert seed.mean() == pytest.approx((1.55 * 1.51 * 1.48) ** (1 / 3) * 1e-3, rel=2e-3)
    cl = np.concatenate([pop.scales[pop.keys == f"cluster/{k}"] for k in DATA.cluster_kinds]) * DATA.cluster_size_m
    assert cl.min() >= 3e-3 and cl.max() <= 13e-3
    stalk = np.char.startswith(pop.keys.astype(str), "stalk/")
    diameters = pop.scales[stalk] * 1e-3
    assert diameters.min() >= 1.53e-3 and diameters.max() <= 5.78e-3
    for key in set(pop.keys[stalk]):  # every stalk key has its reference (1 mm thick, L/D of the bin)
        ref = pop.references[key]
        assert ref["diameter_m"] == 1e-3 and ref["length_m"] / ref["diameter_m"] == float(key.split("=")[1])


def test_mass_fractions_use_scale_cubed():
    pop = sample_population(30, spec(component_fractions={"seed": 0.5, "cluster": 0.5, "stalk": 0.0},
                                     cluster_kind_fractions={"spheroid": 1.0},
                                     cluster_size=SizeDistribution("fixed", mean_m=4e-3)), rng_seed=0, data=DATA)
    templates = pop.build_templates(DATA)
    seed_mass = sum(templates["seed"].mass_kg * s**3 for s in pop.scales[pop.keys == "seed"])
    cluster_mass = 15 * 800.0 * np.pi / 6 * (4e-3) ** 3  # single equal-volume sphere of R_gm
    f = pop.mass_fractions(templates)
    assert f["stalk"] == 0.0
    assert f["cluster"] == pytest.approx(cluster_mass / (cluster_mass + seed_mass), rel=1e-2)


@pytest.mark.parametrize("over, match", [
    (dict(component_fractions={"seed": 0.5, "cluster": 0.2}), "sum to 1"),
    (dict(component_fractions={"seed": 1.0, "husk": 0.0}), "unknown component"),
    (dict(cluster_kind_fractions={"cone": 1.0}), "unknown cluster kind"),
])
def test_bad_fractions_are_refused(over, match):
    with pytest.raises(ValueError, match=match):
        sample_population(10, spec(**over), rng_seed=0, data=DATA)


def test_bad_size_laws_are_refused():
    with pytest.raises(ValueError, match="uniform"):
        SizeDistribution("uniform", low_m=5e-3, high_m=3e-3)
    with pytest.raises(ValueError, match="unknown size law"):
        SizeDistribution("weibull", mean_m=1e-3)
