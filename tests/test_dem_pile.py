"""The lifting-cylinder angle-of-repose rig with the paper's calibrated seed parameters.

3,000 seeds in the 20 mm cylinder (the LIGGGHTS peer's geometry), a shortened schedule (fill
0.25 s, the cylinder lifted just clear of the column). Sides are 4 azimuthal quadrants. The
numbers are results, not targets: the open-engine pile is a low mound (see README)."""
import numpy as np
import pytest

from dem.contact import ContactModel
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest
from dem.measure import measure_pile_angle

N = 3000
SCHEDULE = LiftingCylinderGeometry(fill_time_s=0.25, lift_height_m=0.0, rest_max_s=0.3)


def _pile(longgu31, rolling, seed):
    result = LiftingCylinderTest(longgu31, ContactModel(rolling=rolling), n_particles=N, seed=seed,
                                 radius_m=0.75e-3, geometry=SCHEDULE).run()
    quadrants = measure_pile_angle(result.positions_m, result.radii_m, n_sides=4)
    return result, quadrants


@pytest.fixture(scope="module", params=["edem", "relative", "epsd"])
def piles(request, longgu31):
    return request.param, _pile(longgu31, request.param, 1), _pile(longgu31, request.param, 2)


def test_sides_agree_and_seeds_agree(piles):
    rolling, (first, sides1), (_, sides2) = piles
    for sides in (sides1, sides2):
        angles = np.array(sides.angles_by_side_deg)
        assert np.isfinite(angles).all()
        assert np.abs(angles - angles.mean()).max() < 3.0, f"{rolling}: quadrants {angles}"
    assert abs(sides1.angle_deg - sides2.angle_deg) < 1.5
    # every seed is on the plate and at rest: a pile, not a flow
    assert first.n_particles == N
    assert first.final_kinetic_energy_j < 1e-4 * N * first.pile_height_m * 9.81 * 2.1e-6


def test_open_engine_pile_is_far_below_the_paper_angle(piles, longgu31):
    # the finding the README discusses: the paper's own numbers give a low mound here
    rolling, (_, sides1), (_, sides2) = piles
    from dem.materials import load_card_table
    paper = load_card_table()["angle_of_repose_deg"]["simulated_by_paper"]["seed"]
    assert max(sides1.angle_deg, sides2.angle_deg) < paper - 10.0
