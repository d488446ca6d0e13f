"""Friction onset on an incline: sliding at atan(mu_s), rolling at atan(mu_r).

Criterion for rolling: a sphere on a plate has R* = R and lever arm R - delta (delta/R ~ 1e-3
under its own weight), so each constant-torque model's torque balance about the contact point
m g sin(a) (R - delta) = mu_r m g cos(a) R gives tan(a) = mu_r to 0.1%. 'Starts within 0.5
deg' is checked as: holds 0.5 deg below the theoretical onset, moves 0.5 deg above it."""
import math

import pytest

from dem.contact import ContactModel
from dem.rigs.incline import incline_hold
from dem.timestep import rayleigh_time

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
def test_below_the_rolling_onset_edem_creeps_in_proportion_to_dt_and_edem_hold_does_not(longgu31, seed_steel,
                                                                                         dt_fraction):
    # EDEM's formula resists only the spin a particle has: each step the torque stops the spin
    # the last step's drive gave, while this step's drive (the contact's friction force m g sin a
    # at lever arm R about the centre, I = 2/5 m R^2) adds as much again. The sphere keeps the
    # spin g sin(a) dt / (0.4 R) and turns that times the hold; 10% covers the ramp into the hold
    # and the spring's response. "edem-hold" resists the spin the step would leave: 1e-9 rad is a
    # millionth of the creep at 0.3 and far above rounding (~1e-19 seen)
    angle = 0.7 * math.degrees(math.atan(seed_steel.rolling_friction))
    hold = 0.5
    creeping = incline_hold(longgu31, ContactModel(rolling="edem"), angle, hold_s=hold, dt_fraction=dt_fraction)
    held = incline_hold(longgu31, ContactModel(rolling="edem-hold"), angle, hold_s=hold, dt_fraction=dt_fraction)
    assert not creeping.moved
    dt = dt_fraction * rayleigh_time(creeping.radius_m, longgu31.material("seed"))
    expected = 9.81 * math.sin(math.radians(angle)) * dt / (0.4 * creeping.radius_m) * hold
    assert abs(creeping.rotation_rad) == pytest.approx(expected, rel=0.1)
    assert abs(held.rotation_rad) < 1e-9 and abs(held.downslope_travel_m) < 1e-9


def test_below_the_rolling_onset_an_edem_hold_clump_does_not_creep(longgu31):
    from shapes.builders import elongated_seed

    mu_r = longgu31.pair("seed", "steel").rolling_friction
    template = elongated_seed(0.75e-3, 1.5, longgu31.material("seed").density_kg_m3)
    held = incline_hold(longgu31, ContactModel(rolling="edem-hold"), 0.5 * math.degrees(math.atan(mu_r)),
                        hold_s=0.3, dt_fraction=0.3, template=template)
    assert abs(held.rotation_rad) < 1e-9 and abs(held.downslope_travel_m) < 1e-9
