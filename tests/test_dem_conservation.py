"""Energy conservation without dissipation, and contact history across rebuilds and reorders."""
import math

import numpy as np
import pytest

from dem.contact import ContactModel
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane

R = 0.75e-3


def _lossless(materials):
    for pair in (("seed", "seed"), ("seed", "steel")):
        for name, value in (("restitution", 1.0), ("static_friction", 0.0), ("rolling_friction", 0.0)):
            materials = materials.with_pair_value(*pair, name, value)
    return materials


def test_energy_is_conserved_in_a_dense_elastic_settling_box(longgu31):
    mats = _lossless(longgu31)
    rng = np.random.default_rng(1)
    side = 6 * 2.2 * R
    x = np.mgrid[0:6, 0:6, 0:12].reshape(3, -1).T * 2.2 * R + np.array([1.1 * R, 1.1 * R, 1.2 * R])
    x += rng.uniform(-0.05 * R, 0.05 * R, x.shape)
    walls = [Plane([0, 0, 0], [0, 0, 1]), Plane([0, 0, 0], [1, 0, 0]), Plane([0, 0, 0], [0, 1, 0]),
             Plane([side, 0, 0], [-1, 0, 0]), Plane([0, side, 0], [0, -1, 0])]
    st = spheres(x, R, 1200.0, mats.index("seed"), v=rng.normal(0, 0.05, x.shape))
    sim = Simulation(st, mats, ContactModel(rolling="off"), walls=walls)  # default dt (20% Rayleigh)
    floor = float(np.sum(st.mass) * 9.81 * R)  # energy at rest on the floor: the reference level

    def energy():
        return sim.state.kinetic_energy() + sim.potential_energy() + sim.elastic_energy() - floor

    e0 = energy()
    drift = []
    collisions_before = sim.nlist.builds
    for _ in range(20):
        sim.run(int(0.01 / sim.dt))
        drift.append(abs(energy() - e0) / e0)
    assert max(drift) < 0.005
    # it was a dense run full of collisions: the column collapsed and kinetic energy cycles
    assert sim.nlist.builds - collisions_before > 50


def _sphere_on_sphere(materials, angle_deg):
    """A rotation-locked sphere resting on a heavy locked sphere on the plate, gravity tilted:
    static friction (the tangential spring) holds it; 40 bystanders make reordering real."""
    rng = np.random.default_rng(3)
    bystanders = np.column_stack([rng.uniform(0.01, 0.03, 40), rng.uniform(0.01, 0.03, 40), np.full(40, R)])
    bystanders = bystanders[np.argsort(bystanders[:, 0])]
    keep = np.r_[True, np.diff(bystanders[:, 0]) > 2.5 * R]
    x = np.vstack([[[0, 0, R], [0, 0, 3 * R - 1e-7]], bystanders[keep]])
    density = np.full(len(x), 1200.0)
    density[0] = 1.2e6  # the base sphere barely moves
    st = spheres(x, R, density, materials.index("seed"), ids=rng.permutation(len(x)))
    st.locked[:] = 1
    a = math.radians(angle_deg)
    return Simulation(st, materials, ContactModel(rolling="off"), walls=[Plane([0, 0, 0], [0, 0, 1])],
                      gravity=(9.81 * math.sin(a), 0, -9.81 * math.cos(a)))


def _top_offset(sim, top_id, base_id):
    """Position of the top sphere relative to the base sphere."""
    row = lambda i: np.flatnonzero(sim.state.ids == i)[0]
    return sim.state.x[row(top_id)] - sim.state.x[row(base_id)]


@pytest.mark.parametrize("wipe", [False, True])
def test_history_survives_rebuilds_and_reordering(longgu31, wipe):
    reference = _sphere_on_sphere(longgu31, 20.0)
    base_id, top_id = int(reference.state.ids[0]), int(reference.state.ids[1])
    shuffled = _sphere_on_sphere(longgu31, 20.0)
    settle, steps = 1500, 3000
    for sim in (reference, shuffled):  # the landing transient may slip a little: not measured
        sim.run(settle)
    held_reference = _top_offset(reference, top_id, base_id)
    held = _top_offset(shuffled, top_id, base_id)
    rng = np.random.default_rng(7)
    builds = shuffled.nlist.builds
    for k in range(steps):
        reference.step()
        shuffled.step()
        if k % 25 == 0:
            shuffled.reorder(rng.permutation(shuffled.state.n))
            if wipe:  # what a history lost at each rebuild would do
                shuffled.nlist.hist[:] = 0.0
    slip_reference = np.linalg.norm(_top_offset(reference, top_id, base_id) - held_reference)
    slip = np.linalg.norm(_top_offset(shuffled, top_id, base_id) - held)
    assert shuffled.nlist.builds - builds >= steps // 25
    assert slip_reference < 1e-3 * R  # static friction holds the top sphere
    if wipe:
        assert slip > 0.01 * R  # losing the spring lets it slip: the test can tell
    else:
        assert slip < 1e-3 * R
        assert np.allclose(_top_offset(shuffled, top_id, base_id), _top_offset(reference, top_id, base_id), rtol=0, atol=1e-9 * R)
