"""Friction onset on an incline: sliding at atan(mu_s), rolling at atan(mu_r).

Criterion for rolling: a sphere on a plate has R* = R and lever arm R - delta (delta/R ~ 1e-3
under its own weight), so each constant-torque model's torque balance about the contact point
m g sin(a) (R - delta) = mu_r m g cos(a) R gives tan(a) = mu_r to 0.1%. 'Starts within 0.5
deg' is checked as: holds 0.5 deg below the theoretical onset, moves 0.5 deg above it."""
import math

import pytest

from dem.contact import ContactModel
from dem.rigs.incline import incline_hold

HALF_DEG = 0.5


@pytest.fixture(scope="module")
def seed_steel(longgu31):
    return longgu31.pair("seed", "steel")


def test_locked_sphere_slides_at_atan_mu_s(longgu31, seed_steel):
    onset = math.degrees(math.atan(seed_steel.static_friction))
    below = incline_hold(longgu31, ContactModel(), onset - HALF_DEG, rotation_locked=True)
    above = incline_hold(longgu31, ContactModel(), onset + HALF_DEG, rotation_locked=True)
    assert not below.moved and above.moved
    # above the onset it slides with a = g (sin a - mu cos a): travel 1/2 a t^2 over the hold
    a = 9.81 * (math.sin(math.radians(onset + HALF_DEG)) - seed_steel.static_friction * math.cos(math.radians(onset + HALF_DEG)))
    assert above.downslope_travel_m == pytest.approx(0.5 * a * 0.1**2, rel=0.25)


@pytest.mark.parametrize("rolling", ["edem", "relative", "epsd"])
def test_sphere_rolls_at_atan_mu_r(longgu31, seed_steel, rolling):
    onset = math.degrees(math.atan(seed_steel.rolling_friction))
    below = incline_hold(longgu31, ContactModel(rolling=rolling), onset - HALF_DEG)
    above = incline_hold(longgu31, ContactModel(rolling=rolling), onset + HALF_DEG)
    assert not below.moved, f"{rolling}: rolled {below.downslope_travel_m:.2e} m below the onset"
    assert above.moved
    # it rolls (no slip): travel = R * rotation
    assert above.downslope_travel_m == pytest.approx(above.radius_m * above.rotation_rad, rel=0.02)


def test_without_rolling_resistance_a_sphere_rolls_on_any_slope(longgu31):
    assert incline_hold(longgu31, ContactModel(rolling="off"), 1.0).moved


@pytest.mark.parametrize("dt_fraction", [0.3, 0.03])
def test_below_the_rolling_onset_an_edem_sphere_does_not_creep_at_any_timestep(longgu31, seed_steel, dt_fraction):
    # a constant rolling torque that only opposes the spin the particle already has lets a
    # steady drive turn it a little every step: 0.0099 rad in 0.5 s at 0.3 Rayleigh times, 10x
    # less at 0.03 (linear in dt). Resisting the spin the step would leave holds it still; 1e-9
    # rad over 0.5 s is a millionth of that creep and far above rounding (~1e-19 seen)
    angle = 0.7 * math.degrees(math.atan(seed_steel.rolling_friction))
    held = incline_hold(longgu31, ContactModel(rolling="edem"), angle, hold_s=0.5, dt_fraction=dt_fraction)
    assert abs(held.rotation_rad) < 1e-9 and abs(held.downslope_travel_m) < 1e-9


def test_below_the_rolling_onset_an_edem_clump_does_not_creep(longgu31):
    from shapes.builders import elongated_seed

    mu_r = longgu31.pair("seed", "steel").rolling_friction
    template = elongated_seed(0.75e-3, 1.5, longgu31.material("seed").density_kg_m3)
    held = incline_hold(longgu31, ContactModel(rolling="edem"), 0.5 * math.degrees(math.atan(mu_r)), hold_s=0.3,
                        dt_fraction=0.3, template=template)
    assert abs(held.rotation_rad) < 1e-9 and abs(held.downslope_travel_m) < 1e-9
