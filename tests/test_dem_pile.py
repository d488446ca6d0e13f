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
    test = LiftingCylinderTest(longgu31, ContactModel(rolling=rolling), n_particles=N, seed=seed,
                               radius_m=0.75e-3, geometry=SCHEDULE)
    result = test.run()
    quadrants = measure_pile_angle(result.positions_m, result.radii_m, n_sides=4)
    return result, quadrants, test.kinetic_energy_ratio()


@pytest.fixture(scope="module", params=["edem", "relative", "epsd"])
def piles(request, longgu31):
    return request.param, _pile(longgu31, request.param, 1), _pile(longgu31, request.param, 2)


def test_sides_agree_and_seeds_agree(piles):
    rolling, (first, sides1, rest1), (_, sides2, rest2) = piles
    for sides in (sides1, sides2):
        angles = np.array(sides.angles_by_side_deg)
        assert np.isfinite(angles).all()
        assert np.abs(angles - angles.mean()).max() < 3.0, f"{rolling}: quadrants {angles}"
    assert abs(sides1.angle_deg - sides2.angle_deg) < 1.5
    # at rest when read: kinetic energy below 0.1% of lifting every seed by one diameter
    assert max(rest1, rest2) < 1e-3
    # it spread out of the cylinder: the toe lies well beyond the cylinder wall (a column left
    # standing, as `edem-hold` leaves one, has its toe at the wall, 0.5 D + 0.5 d)
    assert first.toe_radius_m > 0.5 * SCHEDULE.cylinder_inner_diameter_m + 4 * 1.5e-3
