"""The pile reader (dem/measure.py) on synthetic deposits whose angle is known by construction."""
import math

import numpy as np
import pytest

from dem.measure import measure_pile_angle
from dem.synthetic_piles import carved_cone

R = 0.75e-3
D = 2 * R


def cone(angle_deg: float, height_m: float, rng) -> np.ndarray:
    """Spheres on a jittered cubic lattice filling the cone z + R <= H - r tan(angle)."""
    t = math.tan(math.radians(angle_deg))
    toe = height_m / t
    g = np.arange(-toe, toe + D, D)
    x, y, z = np.meshgrid(g, g, np.arange(R, height_m, D), indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    p[:, :2] += rng.uniform(-0.25 * D, 0.25 * D, size=(len(p), 2))
    r = np.hypot(p[:, 0], p[:, 1])
    return p[p[:, 2] + R <= height_m - r * t]


def layer(radius_m: float, rng) -> np.ndarray:
    """A flat deposit two to three seeds thick (the screening's lowest-friction corners)."""
    g = np.arange(-radius_m, radius_m, D)
    x, y = np.meshgrid(g, g, indexing="ij")
    keep = np.hypot(x, y).ravel() < radius_m
    base = np.stack([x.ravel()[keep], y.ravel()[keep]], axis=1)
    layers = []
    for k in range(3):
        n = len(base) if k < 2 else len(base) // 2
        pick = base[rng.choice(len(base), n, replace=False)] + rng.uniform(-0.2 * D, 0.2 * D, (n, 2))
        layers.append(np.column_stack([pick, R + k * D * 0.87 + rng.uniform(-0.25 * D, 0.25 * D, n)]))
    return np.concatenate(layers)


@pytest.mark.parametrize("angle", [10.0, 30.0])
def test_cone_angle_is_read_within_one_degree(angle):
    # a side's fit runs through ~20 bins, whose quantisation alone gives it a slope error of
    # ~0.01 (0.5 deg); the mean of 8 sides should be well inside 1 deg of the cone's angle
    rng = np.random.default_rng(1)
    x = cone(angle, 20 * D, rng)
    pile = measure_pile_angle(x, np.full(len(x), R))
    assert pile.angle_deg == pytest.approx(angle, abs=1.0)
    assert all(math.isfinite(a) for a in pile.angles_by_side_deg)


def test_flat_layer_reads_no_steep_or_negative_flank():
    # the toe of a 2-3 seed layer falls a few bins out at random; fits through <= 3 bins read
    # -60..+20 deg there. With >= 4 bins the quantisation error is 0.13 in slope (7.4 deg):
    # every side read stays within 3 of those of the true 0 deg
    worst_read, worst_loose = 0.0, 0.0
    for seed in range(6):
        x = layer(25 * D, np.random.default_rng(seed))
        radius = np.full(len(x), R)
        read = measure_pile_angle(x, radius).angles_by_side_deg
        loose = measure_pile_angle(x, radius, min_fit_bins=2).angles_by_side_deg
        worst_read = max([worst_read] + [abs(a) for a in read if math.isfinite(a)])
        worst_loose = max([worst_loose] + [abs(a) for a in loose if math.isfinite(a)])
    assert worst_read < 3 * 7.4
    assert worst_loose > 3 * 7.4  # two-bin fits: the defect the bin minimum removes


def test_reader_rejects_a_fit_without_two_bins():
    x = cone(30.0, 10 * D, np.random.default_rng(0))
    with pytest.raises(ValueError, match="min_fit_bins"):
        measure_pile_angle(x, np.full(len(x), R), min_fit_bins=1)


def test_a_pile_of_clumps_is_read_on_the_volume_equivalent_diameter():
    # a stalk lies one thickness high however long it is: the bounding diameter (its length)
    # would put the toe threshold above most of a stalk pile
    from dem.rigs.lifting_cylinder import Pour
    from shapes.builders import stalk_template
    stalk = stalk_template(0.015, 0.0036)
    pour = Pour(np.array(["stalk", "stalk"]), np.array([1.0, 2.0]), {"stalk": stalk}, {"stalk": "stalk"})
    d_v = (6.0 * stalk.volume_m3 / math.pi) ** (1.0 / 3.0)
    assert np.allclose(pour.equivalent_diameters(), [d_v, 2.0 * d_v], rtol=1e-12)
    assert 2 * pour.bounding_radii()[0] > 2 * d_v  # 15 mm long, about 6 mm equivalent
    seeds = Pour.spheres(3, R, "seed", 1200.0, 0.0, np.random.default_rng(0))
    assert np.allclose(seeds.equivalent_diameters(), 2 * seeds.bounding_radii())


def column(radius_m: float, height_m: float, rng) -> np.ndarray:
    """A standing column (a cohesive fill that kept the lifted cylinder's shape) with a few
    seeds spilled on the plate around it."""
    g = np.arange(-radius_m + R, radius_m, D)
    x, y, z = np.meshgrid(g, g, np.arange(R, height_m - R, 0.87 * D), indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    p = p[np.hypot(p[:, 0], p[:, 1]) <= radius_m - R]
    p[:, :2] += rng.uniform(-0.1 * D, 0.1 * D, size=(len(p), 2))
    phi = rng.uniform(0, 2 * np.pi, 30)
    spill = np.column_stack([(radius_m + 3 * D) * np.cos(phi), (radius_m + 3 * D) * np.sin(phi), np.full(30, R)])
    return np.concatenate([p, spill])


def test_a_standing_column_reads_as_a_wall_not_its_flat_top():
    # the radius window lies on the column's flat top (a line through it reads ~0 deg, or below
    # on a noisy top); its flank is the vertical wall, read from the silhouette. The wall's
    # outer extent is jittered by 0.1 d over 20 d of height: within 5 deg of vertical
    x = column(10e-3, 30 * D, np.random.default_rng(4))
    pile = measure_pile_angle(x, np.full(len(x), R))
    assert all(a > 85.0 for a in pile.angles_by_side_deg)
    assert pile.cone_angle_deg > 70.0


@pytest.mark.parametrize("angle", [15.0, 25.0, 35.0])
def test_chord_reads_a_low_random_cone(angle):
    # a pile 6 diameters high: the apex is one sphere top, uncertain by about +-D/2 (sd D/sqrt(12))
    # against a rise of about 4 D, a 7% error in tan t, i.e. sd 0.07 sin(2t)/2 rad (0.5-1.9 deg over
    # these angles); the mean of 3 packings (sd <= 1.1 deg) is held to 2.5 deg
    chords, flanks = [], []
    for seed in range(3):
        x = carved_cone(angle, 6.0, seed)
        pile = measure_pile_angle(x, np.full(len(x), R))
        chords.append(pile.chord_angle_deg)
        flanks.append(pile.angle_deg)
    assert np.mean(chords) == pytest.approx(angle, abs=2.5)
    if angle == 35.0:  # the flank window reads the under-filled apex: the bias the chord avoids
        assert np.mean(flanks) < angle - 5.0


def test_chord_declines_a_pile_four_diameters_high():
    x = carved_cone(25.0, 4.0, 0)  # the chord read 31-41 deg on such piles of 25-35 deg cones
    assert math.isnan(measure_pile_angle(x, np.full(len(x), R)).chord_angle_deg)
