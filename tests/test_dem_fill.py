"""Where the lifting cylinder's particles start: the jittered lattice and the random fill.

The lattice stands its spheres one on top of another; a fill whose rotation is held keeps such
stacks (README, "The fill decides whether a held pile stands"). The random fill places them by
random sequential addition, so a sphere has nothing right beneath it to balance on."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from dem.rigs.lifting_cylinder import (RANDOM_FILL_FRACTION, LiftingCylinderGeometry, lattice_fill_height,
                                       pack_cylinder, random_pack_cylinder)

R_CYL, Z0, Z1 = 0.010, 0.002, 0.086


def _stacked_share(centres, radii):
    """Share of spheres whose nearest lower neighbour in contact range lies within 6% of a
    radius of straight below (the lattice's jitter gives at most 2% per axis on each sphere)."""
    tree = cKDTree(centres)
    stacked = 0
    for i, c in enumerate(centres):
        for j in tree.query_ball_point(c, 2.3 * radii.max()):
            d = c - centres[j]
            if j != i and d[2] > 0 and np.hypot(d[0], d[1]) < 0.06 * radii[i]:
                stacked += 1
                break
    return stacked / len(centres)


@pytest.mark.parametrize("spread", [0.0, 0.15])
def test_random_fill_places_every_particle_apart_inside_the_cylinder(spread):
    rng = np.random.default_rng(3)
    radii = 0.75e-3 * np.clip(rng.normal(1.0, spread, 2000), 1 - 2 * spread, 1 + 2 * spread)
    c = random_pack_cylinder(radii, R_CYL, Z0, Z1, np.random.default_rng(4))
    pairs = cKDTree(c).query_pairs(2.5 * radii.max(), output_type="ndarray")
    gaps = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1) - radii[pairs].sum(axis=1)
    assert gaps.min() >= 0.02 * radii[pairs].sum(axis=1).min() * 0.999  # the 2% clearance it keeps
    assert (np.hypot(c[:, 0], c[:, 1]) + radii <= R_CYL).all() and (c[:, 2] - radii >= Z0).all()
    # the occupied height holds the particles at the stated solid fraction
    height = (c[:, 2] + radii).max() - Z0
    reach = R_CYL - 1.02 * radii.max()
    fraction = (4 / 3 * np.pi * radii ** 3).sum() / (np.pi * reach ** 2 * height)
    assert RANDOM_FILL_FRACTION * 0.95 < fraction < RANDOM_FILL_FRACTION * 1.1


def test_the_lattice_stacks_its_spheres_and_the_random_fill_does_not():
    radii = np.full(1500, 0.75e-3)
    lattice = pack_cylinder(radii, R_CYL, Z0, Z1, np.random.default_rng(1))
    rand = random_pack_cylinder(radii, R_CYL, Z0, Z1, np.random.default_rng(1))
    assert _stacked_share(lattice, radii) > 0.8
    assert _stacked_share(rand, radii) < 0.01


def test_a_random_fill_that_does_not_fit_or_an_unknown_packing_is_refused():
    with pytest.raises(ValueError, match="fill region ends"):
        random_pack_cylinder(np.full(6000, 0.75e-3), R_CYL, Z0, Z1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="fill_packing must be one of"):
        LiftingCylinderGeometry(fill_packing="poured").validate()
    with pytest.raises(ValueError, match="needs fill_packing 'lattice'"):
        LiftingCylinderGeometry(fill_packing="random", lay_flat=True).validate()


def test_with_rotation_held_the_lattice_fill_stands_and_the_random_fill_spreads(longgu31):
    # the paper's seed set with `edem-hold` (no rolling creep): 600 seeds, the cylinder lifted clear
    from dem.contact import ContactModel
    from dem.rigs.lifting_cylinder import LiftingCylinderTest

    heights = {}
    for packing in ("lattice", "random"):
        g = LiftingCylinderGeometry(fill_time_s=0.3, lift_height_m=0.0, rest_max_s=0.3, fill_packing=packing)
        test = LiftingCylinderTest(longgu31, ContactModel(rolling="edem-hold"), n_particles=600, seed=1,
                                   radius_m=0.75e-3, geometry=g)
        top = float((test.sim.state.x[:, 2] + test.sim.state.radius).max()) - g.fill_bottom_m  # once on the plate
        heights[packing] = (test.run().pile_height_m, top)
    # the lattice's six layers of stacks (9.45 mm) land on the plate and do not move when the wall
    # goes (9.0 mm measured); a random fill
    # of the same seeds, dropped from higher, spreads to a mound about three diameters high
    column, lattice_top = heights["lattice"]
    assert column > 0.9 * lattice_top
    assert heights["random"][0] < 0.6 * column


def test_the_lattice_height_is_what_pack_cylinder_fills_and_a_rig_grows_only_where_it_must():
    rng = np.random.default_rng(2)
    radii = 0.75e-3 * np.clip(rng.normal(1.0, 0.15, 1500), 0.7, 1.3)
    need = lattice_fill_height(radii, R_CYL)
    c = pack_cylinder(radii, R_CYL, Z0, Z0 + need, np.random.default_rng(0))  # exactly enough: it fits
    top_layer_centre = Z0 + need - 0.5 * 2.1 * radii.max()  # layers one cell (2.1 largest radii) apart
    assert np.isclose(c[:, 2].max(), top_layer_centre, atol=0.02 * radii.max())
    with pytest.raises(ValueError, match="fill region ends"):
        pack_cylinder(radii, R_CYL, Z0, Z0 + need - 1e-4, np.random.default_rng(0))
    g = LiftingCylinderGeometry()
    assert g.holding(g.fill_top_m - g.fill_bottom_m) is g  # a fill that fits keeps the rig as it is
    taller = g.holding(0.100)
    assert taller.fill_top_m >= g.fill_bottom_m + 0.100 and taller.fill_top_m <= g.fill_bottom_m + 0.1002
    # the cylinder rises with the fill top; the fill waits for the top layer's longer fall
    assert np.isclose(taller.cylinder_height_m - taller.fill_top_m, g.cylinder_height_m - g.fill_top_m)
    fall = np.sqrt(2 * taller.fill_top_m / 9.81) - np.sqrt(2 * g.fill_top_m / 9.81)
    assert np.isclose(taller.fill_time_s - g.fill_time_s, fall)
    taller.validate()


def test_the_batterys_largest_draws_fit_its_lifting_cylinder():
    # the blind draw's two-effect twin (README, seed 8) that overflowed the 86 mm fill: elongation
    # 1.58 with polydispersity 0.14 needed 87 mm in the wide cylinder's 6,000 seeds
    from dem.effects import seed_pour
    from dem.rigs.battery import AOR_SETUPS
    from dem.rigs.specimen import seed_radius_m
    from dem.rigs.twin import BatterySimulator

    spec = BatterySimulator().spec({}, {"elongation": 1.5842620326434913, "polydispersity": 0.14262513753901263})
    name, diameter, _, _, n_real = AOR_SETUPS[2]
    pour = seed_pour(spec, n_real, seed_radius_m(), np.random.default_rng([8009, 2]))
    g = LiftingCylinderGeometry()
    with pytest.raises(ValueError, match="fill region ends"):
        pack_cylinder(pour.bounding_radii(), 0.5 * diameter, g.fill_bottom_m, g.fill_top_m, np.random.default_rng(0))
    grown = g.holding(lattice_fill_height(pour.bounding_radii(), 0.5 * diameter))
    assert grown.fill_top_m > g.fill_top_m
    c = pack_cylinder(pour.bounding_radii(), 0.5 * diameter, grown.fill_bottom_m, grown.fill_top_m,
                      np.random.default_rng(0))
    assert len(c) == n_real
