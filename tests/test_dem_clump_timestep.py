"""The stable step of a rigid clump, against the step's algebra and against the engine.

A clump sphere's contact damps with the whole body's mass (m* = body mass, as EDEM), while a
rigid mode of the body can be turned by many contacts at once: a stalk lying on the plate spins
about its own axis against a small moment through every sphere's contact. The dashpots add up,
the moment does not, and the explicit step goes unstable well below the Rayleigh criterion's
step (the mixture pile's runaway stalk, README "Clumps need a shorter step").
dem.timestep.verlet_step_limit linearises the step on the body's six rigid modes."""
import math

import numpy as np
import pytest

from dem.clumps import clump_state
from dem.contact import ContactModel, damping_ratio_from_restitution, effective_moduli
from dem.simulation import Simulation
from dem.timestep import (clump_step_ratio, damped_step_limit, exposed_contact_points, rigid_contact_matrices,
                          verlet_step_limit)
from dem.walls import Plane
from shapes import stalk_template


@pytest.mark.parametrize("force_velocity", ["predicted", "half-step"])
@pytest.mark.parametrize("zeta", [0.0, 0.3, 1.0, 3.0])
def test_on_one_contact_the_step_limit_is_the_damped_contacts(force_velocity, zeta):
    m, k = 2.0e-6, 50.0
    limit = verlet_step_limit(np.array([m]), np.array([[k]]), np.array([[2 * zeta * math.sqrt(k * m)]]), force_velocity)
    assert limit * math.sqrt(k / m) == pytest.approx(damped_step_limit(zeta, force_velocity), rel=1e-5)


def test_a_free_motion_beside_a_contact_leaves_the_contacts_limit():
    # a second body with no spring (a rolling or drifting mode) gives the step a defective unit
    # eigenvalue; the limit must still be the sprung body's own
    m, k, zeta = 1.0, 4.0, 0.5
    stiffness = np.diag([k, 0.0])
    damping = np.diag([2 * zeta * math.sqrt(k * m), 0.0])
    limit = verlet_step_limit(np.array([m, 3.0]), stiffness, damping, "half-step")
    assert limit * math.sqrt(k / m) == pytest.approx(damped_step_limit(zeta, "half-step"), rel=1e-5)
    with pytest.raises(ValueError, match="no stiffness"):
        verlet_step_limit(np.array([m]), np.zeros((1, 1)), np.zeros((1, 1)))


def _stalk_against(longgu31, partner="steel"):
    """(E*, G*, beta) of the stalk's pair with `partner`, as the pair table has them."""
    stalk, other = longgu31.material("stalk"), longgu31.material(partner)
    e_star, g_star = effective_moduli(stalk.poisson_ratio, stalk.youngs_modulus_pa, other.poisson_ratio,
                                      other.youngs_modulus_pa)
    return e_star, g_star, damping_ratio_from_restitution(longgu31.pair("stalk", partner).restitution)


def _pressed_stalk(longgu31, g):
    """A 12 x 1.5 mm stalk (24 spheres) lying along x on the steel plate under gravity g, every
    sphere at the Hertz overlap of its share of the weight; and the linearised step limit of its
    six rigid modes on those 24 contacts (m* = the body's mass, the half-kicked velocity that
    clump spheres see: dem/kernels/rigid.py)."""
    e_star, g_star, beta = _stalk_against(longgu31)
    t = stalk_template(12e-3, 1.5e-3)
    n, r = len(t.radii_m), float(t.radii_m[0])
    delta = (3 * t.mass_kg * g / n / (4 * e_star * math.sqrt(r))) ** (2 / 3)
    k_n = 2 * e_star * math.sqrt(r * delta)
    points = t.centres_m + np.array([0.0, 0.0, -(r - delta)])
    stiffness, damping = rigid_contact_matrices(points, np.tile([0.0, 0.0, -1.0], (n, 1)), np.full(n, k_n),
                                                4 * g_star / e_star, t.mass_kg, beta)
    limit = verlet_step_limit(np.r_[np.full(3, t.mass_kg), t.principal_moments_kg_m2], stiffness, damping, "half-step")
    return t, r - delta, limit


def _spin_energy(longgu31, g, step_ratio, steps=2000):
    """Kinetic energy `steps` after a 1 rad/s spin about the stalk's own axis, over its start.
    Stable, the spin turns into rolling, and a solid cylinder rolls on with I / (I + m r^2) =
    1/3 of it; unstable, the contacts feed it until the spring slips and the stalk rolls off
    faster (rolling friction is off, so nothing brakes a roll)."""
    t, height, limit = _pressed_stalk(longgu31, g)
    st, bodies = clump_state([t], [0], [[0.0, 0.0, height]], [[1.0, 0.0, 0.0, 0.0]], longgu31.index("stalk"))
    bodies.L[0] = np.array([t.principal_moments_kg_m2[0], 0.0, 0.0])
    sim = Simulation(st, longgu31, ContactModel(rolling="off"), walls=[Plane([0, 0, 0], [0, 0, 1])],
                     gravity=(0, 0, -g), dt=step_ratio * limit, bodies=bodies, max_speed_m_s=1e3)
    e0 = sim.bodies.kinetic_energy()
    sim.run(steps)
    return sim.bodies.kinetic_energy() / e0


def test_a_stalk_pressed_on_the_plate_goes_unstable_where_its_linearised_step_says(longgu31):
    # g 1e5 m/s^2 presses 29 um (3.9% of the radius) into the plate, as a pile's weight would;
    # the limit is then 0.12 of the stalk's Rayleigh time. Measured 2026-12-22: at 0.9 of the
    # limit 0.342 of the energy is left (the roll's 1/3, plus the Hertz spring's nonlinearity),
    # at 1.1 of it the energy grows 147-fold, at 1.2 329-fold; at g 8,000 and 20,000 likewise
    # (16 and 108-fold at 1.1). So the linearisation places the engine's edge within 10%.
    assert _spin_energy(longgu31, 1e5, 0.9) == pytest.approx(1 / 3, abs=0.02)
    assert _spin_energy(longgu31, 1e5, 1.1) > 10.0
    # and the limit is a clump's: a lone sphere of the stalk's size on the same plate, pressed to
    # the same overlap, is stable at more than twice it
    _, _, limit = _pressed_stalk(longgu31, 1e5)
    assert limit < 0.5 * _sphere_limit_at_same_overlap(longgu31, 1e5)


def _sphere_limit_at_same_overlap(longgu31, g):
    t, height, _ = _pressed_stalk(longgu31, g)
    r = float(t.radii_m[0])
    e_star, g_star, beta = _stalk_against(longgu31)
    m = longgu31.material("stalk").density_kg_m3 * 4 / 3 * math.pi * r**3
    k_n = 2 * e_star * math.sqrt(r * (r - height))
    stiffness, damping = rigid_contact_matrices([[0.0, 0.0, -height]], [[0.0, 0.0, -1.0]], [k_n], 4 * g_star / e_star,
                                                m, beta)
    return verlet_step_limit(np.r_[np.full(3, m), np.full(3, 0.4 * m * r * r)], stiffness, damping, "predicted")


def test_a_chain_is_touched_around_its_spheres_but_not_where_they_overlap():
    t = stalk_template(6e-3, 1.5e-3)
    points, normals, owners = exposed_contact_points(t.centres_m, t.radii_m)
    n = len(t.radii_m)
    # four sides of every sphere, and the two ends along the axis, on the two end spheres
    assert len(points) == 4 * n + 2
    ends = np.abs(normals[:, 0]) == 1
    assert sorted(owners[ends]) == [0, n - 1]
    assert np.allclose(np.linalg.norm(points - t.centres_m[owners], axis=1), t.radii_m[owners])


def test_a_one_sphere_clump_needs_a_free_spheres_step_and_longer_stalks_need_less(longgu31):
    e_star, g_star, beta = _stalk_against(longgu31)
    r, rho = 0.75e-3, longgu31.material("stalk").density_kg_m3
    m = rho * 4 / 3 * math.pi * r**3
    one = clump_step_ratio(np.zeros((1, 3)), [r], m, np.full(3, 0.4 * m * r * r), rho, beta, 4 * g_star / e_star,
                           force_velocity="half-step")
    assert one == pytest.approx(1.0, rel=1e-5)
    ratios = []
    for length in (3e-3, 6e-3, 12e-3):
        t = stalk_template(length, 2 * r)
        ratios.append(clump_step_ratio(t.centres_m, t.radii_m, t.mass_kg, t.principal_moments_kg_m2, rho, beta,
                                       4 * g_star / e_star))
        # scaling a clump scales its step as it scales its sphere's: the ratio is a shape's
        scaled = clump_step_ratio(2 * t.centres_m, 2 * t.radii_m, 8 * t.mass_kg, 32 * t.principal_moments_kg_m2, rho,
                                  beta, 4 * g_star / e_star)
        assert scaled == pytest.approx(ratios[-1], rel=1e-4)
    assert ratios[0] > ratios[1] > ratios[2]
    assert ratios[2] < 0.5


def _stalks_and_seeds(longgu31, lengths_m):
    """Stalks of these lengths (1.5 mm thick) in a row above the plate, and a few seeds."""
    from dem.clumps import merge_states
    from dem.state import spheres

    templates = [stalk_template(length, 1.5e-3) for length in lengths_m]
    centres = [[0.0, 4e-3 * k, 2e-3] for k in range(len(templates))]
    clumped, bodies = clump_state(templates, np.arange(len(templates)), centres, [[1.0, 0, 0, 0]] * len(templates),
                                  longgu31.index("stalk"))
    seeds = spheres([[0.02, 0.0, 2e-3], [0.02, 0.0, 4e-3]], 0.75e-3, 1200.0, longgu31.index("seed"))
    return merge_states(seeds, clumped), bodies, templates


def test_a_pile_with_stalks_counts_its_step_in_the_longest_stalks_critical_time(longgu31):
    from dem.state import spheres
    from dem.timestep import rayleigh_time

    plate = [Plane([0, 0, 0], [0, 0, 1])]
    seeds = spheres([[0.0, 0.0, 2e-3], [0.0, 0.0, 4e-3]], 0.75e-3, 1200.0, longgu31.index("seed"))
    free = Simulation(seeds, longgu31, ContactModel(), walls=plate)
    assert free.t_critical == free.t_rayleigh  # no clumps, no change: seed piles keep their step
    state, bodies, templates = _stalks_and_seeds(longgu31, [3e-3, 12e-3, 6e-3])
    sim = Simulation(state, longgu31, ContactModel(), walls=plate, bodies=bodies)
    # the 12 mm stalk sets it, damped as against its most dissipative partner: the steel plate
    # (e 0.41), the seeds (stalk-seed e 0.36) or another stalk (0.39)
    own = {}
    for partner in ("steel", "seed", "stalk"):
        e_star, g_star, beta = _stalk_against(longgu31, partner)
        t = templates[1]
        own[partner] = clump_step_ratio(t.centres_m, t.radii_m, t.mass_kg, t.principal_moments_kg_m2,
                                        t.density_kg_m3, beta, 4 * g_star / e_star)
    expected = min(own.values()) * rayleigh_time(0.75e-3, longgu31.material("stalk"))
    assert sim.t_critical == pytest.approx(min(expected, sim.t_rayleigh), rel=1e-6)
    assert sim.t_critical < 0.5 * sim.t_rayleigh
    assert sim.dt == pytest.approx(0.2 * sim.t_critical)
    # an explicit step past 40% of it is refused, and the message says why
    with pytest.raises(ValueError, match="critical time of the clumps"):
        Simulation(state.copy(), longgu31, ContactModel(), walls=plate, bodies=bodies.copy(),
                   dt=0.3 * sim.t_rayleigh)
