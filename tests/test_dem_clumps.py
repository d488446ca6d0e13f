"""Rigid clumps: free rotation, a dumbbell's bounce, a stalk sliding on an incline."""
import math
import types

import numpy as np
import pytest

from dem.clumps import clump_state
from dem.materials import load_material_card
from dem.contact import ContactModel
from dem.kernels.rigid import rotate
from dem.rigs.incline import incline_hold
from dem.simulation import Simulation
from dem.walls import Plane
from shapes import stalk_template

R = 0.75e-3


def _top(moments):
    """A free body of given principal moments (the dynamics reads only mass and moments)."""
    return types.SimpleNamespace(centres_m=np.zeros((1, 3)), radii_m=np.array([R]), mass_kg=2e-6,
                                 principal_moments_kg_m2=np.asarray(moments))


def _spin(longgu31, axis, periods=40):
    moments = np.array([1.0, 2.0, 3.0]) * 1e-13
    st, bodies = clump_state([_top(moments)], [0], [[0, 0, 0.01]], [[1, 0, 0, 0]], longgu31.index("seed"))
    omega = 2 * np.pi * 20.0  # rad/s about the chosen axis, plus a 0.1% nudge on the others
    L = np.full(3, 1e-3 * omega) * moments
    L[axis] = omega * moments[axis]
    bodies.L[0] = L
    # no contacts, so the largest step allowed: the clumps' critical time (dem.timestep.clump_step_ratio)
    # assumes contacts this body never has
    sim = Simulation(st, longgu31, ContactModel(), gravity=(0, 0, 0), bodies=bodies, dt_fraction=0.4)
    e0, l0 = bodies.kinetic_energy(), np.linalg.norm(bodies.L[0])
    steps_per_period = int(2 * np.pi / omega / sim.dt)
    energies, body_l = [], []
    for _ in range(periods):
        sim.run(steps_per_period)
        q = sim.bodies.q[0]
        energies.append(sim.bodies.kinetic_energy())
        body_l.append(rotate(q[0], -q[1], -q[2], -q[3], *sim.bodies.L[0])[axis])
    return np.array(energies) / e0 - 1, np.linalg.norm(sim.bodies.L[0]) / l0 - 1, np.array(body_l) / L[axis]


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_torque_free_top_conserves_energy_and_momentum(longgu31, axis):
    energy, momentum, along_axis = _spin(longgu31, axis)
    assert np.abs(energy).max() < 1e-3
    assert abs(momentum) < 1e-3
    if axis == 1:  # the intermediate axis is unstable: the body flips (Dzhanibekov effect)
        assert along_axis.min() < -0.9
    else:  # rotation about the smallest and largest axes is stable
        assert along_axis.min() > 0.99


def test_dumbbell_bounces_and_comes_to_rest_without_gaining_energy(longgu31):
    dumbbell = types.SimpleNamespace(centres_m=np.array([[-R, 0, 0], [R, 0, 0.0]]), radii_m=np.array([R, R]),
                                     mass_kg=2 * 1200 * 4 / 3 * np.pi * R**3,
                                     principal_moments_kg_m2=None)
    m1 = dumbbell.mass_kg / 2
    i_sphere = 0.4 * m1 * R**2
    dumbbell.principal_moments_kg_m2 = np.array([2 * i_sphere, 2 * i_sphere + 2 * m1 * R**2, 2 * i_sphere + 2 * m1 * R**2])
    tilt = np.array([math.cos(0.15), 0, math.sin(0.15), 0])  # 17 deg about y: one end lands first
    st, bodies = clump_state([dumbbell], [0], [[0, 0, 0.01]], [tilt], longgu31.index("seed"))
    sim = Simulation(st, longgu31, ContactModel(), walls=[Plane([0, 0, 0], [0, 0, 1])], bodies=bodies)

    def energy():
        return sim.kinetic_energy() + sim.potential_energy() + sim.elastic_energy()

    e0 = energy()
    history, bounces, was_touching = [], 0, False
    for _ in range(400):
        sim.run(int(0.001 / sim.dt))
        history.append(energy())
        touching = sim.state.x[:, 2].min() < R
        bounces += touching and not was_touching
        was_touching = touching
    history = np.array(history)
    # no energy gain (beyond the integrator's 1e-4 of the drop energy) at any time
    drop = e0 - history[-1]
    assert np.max(np.diff(history)) < 1e-4 * drop
    assert bounces >= 2
    assert sim.kinetic_energy() < 1e-4 * drop  # at rest
    assert sim.bodies.x[0, 2] == pytest.approx(R, rel=0.02)  # lying flat on both spheres


def test_stalk_on_incline_slides_at_atan_mu_s(longgu31):
    stalk = stalk_template(length_m=0.02, diameter_m=0.003)
    mu_s = longgu31.pair("stalk", "steel").static_friction
    onset = math.degrees(math.atan(mu_s))
    below = incline_hold(longgu31, ContactModel(), onset - 1.0, component="stalk", template=stalk)
    above = incline_hold(longgu31, ContactModel(), onset + 1.0, component="stalk", template=stalk)
    assert not below.moved and above.moved


def test_edem_rolling_friction_holds_a_clump_until_atan_mu_r():
    """EDEM's rolling torque acts on a clump through its body (the sum of its spheres' mu_r F_n R_i
    against the body's spin): a stalk chain lying across the slope starts to roll at
    tan(theta) = mu_r, as a cylinder of the chain's radius would. Tolerance 0.3 deg: the tilt
    rig's reading error (tests/test_dem_battery.py)."""
    import math

    from dem.effects import ModelSpec
    from dem.rigs import battery

    materials = load_material_card()
    out = battery.run_battery(ModelSpec(materials), ["incline_steel"], component="stalk")
    mu_r = materials.pair("stalk", "steel").rolling_friction
    assert out["incline_steel.rolling_angle_deg"] == pytest.approx(math.degrees(math.atan(mu_r)), abs=0.3)


def test_lying_orientations_lay_the_long_axis_horizontal():
    from dem.clumps import lying_quaternions
    rng = np.random.default_rng(0)
    axes = np.vstack([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0], rng.normal(size=(50, 3))])
    q = lying_quaternions(axes, rng)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    world = np.array([rotate(*qi, *(a / np.linalg.norm(a))) for qi, a in zip(q, axes)])
    assert np.allclose(world[:, 2], 0.0, atol=1e-12) and np.allclose(np.linalg.norm(world, axis=1), 1.0)
    azimuth = np.arctan2(world[3:, 1], world[3:, 0])
    assert np.ptp(azimuth) > 5.0  # spread round the circle, not one direction


def test_stalks_laid_flat_start_apart_inside_the_cylinder_in_thin_layers(longgu31):
    # layers one stalk thickness apart instead of one stalk length: the same 120 stalks fit a
    # fill region less than half as tall, every sphere clear of every other stalk's
    from scipy.spatial import cKDTree
    from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest, Pour
    stalk = stalk_template(0.015, 0.003)
    pour = Pour(np.array(["stalk/15"] * 120), np.ones(120), {"stalk/15": stalk}, {"stalk/15": "stalk"})
    tops = {}
    for flat in (False, True):
        g = LiftingCylinderGeometry(cylinder_inner_diameter_m=0.06, cylinder_height_m=0.5, fill_top_m=0.49, lay_flat=flat)
        s = LiftingCylinderTest(longgu31, pour=pour, geometry=g, seed=3).sim.state
        pairs = np.array(sorted(cKDTree(s.x).query_pairs(2 * float(s.radius.max()))))
        other = pairs[s.body[pairs[:, 0]] != s.body[pairs[:, 1]]]
        gap = np.linalg.norm(s.x[other[:, 0]] - s.x[other[:, 1]], axis=1) - s.radius[other].sum(axis=1)
        assert len(other) == 0 or gap.min() > 0.0
        assert np.all(np.hypot(s.x[:, 0], s.x[:, 1]) + s.radius < 0.03)
        tops[flat] = float((s.x[:, 2] + s.radius).max())
    assert tops[True] < 0.5 * tops[False]
