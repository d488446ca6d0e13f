"""Triangle-mesh walls behave like the analytic plane they tessellate."""
import math

import numpy as np
import pytest
import trimesh

from dem.contact import ContactModel
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane, TriangleMesh

R = 0.75e-3


def _square(half=0.01, z=0.0):
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    return trimesh.Trimesh(vertices=v, faces=[[0, 1, 2], [0, 2, 3]], process=False)


def _drop(longgu31, wall, x0):
    st = spheres([[x0, x0, R + 1e-6]], R, 1200.0, longgu31.index("seed"), v=[[0, 0, -0.5]])
    sim = Simulation(st, longgu31, ContactModel(rolling="off"), walls=[wall], gravity=(0, 0, 0), dt_fraction=0.02)
    sim.run(int(0.003 / sim.dt))
    return sim.state.v[0, 2] / 0.5


@pytest.mark.parametrize("x0", [0.003, 0.0])  # inside a face; exactly on the shared diagonal edge
def test_mesh_rebound_equals_plane_rebound(longgu31, x0):
    e = longgu31.pair("seed", "steel").restitution
    plane = _drop(longgu31, Plane([0, 0, 0], [0, 0, 1]), x0)
    mesh = _drop(longgu31, TriangleMesh(_square()), x0)
    assert plane == pytest.approx(e, rel=0.02)
    assert mesh == pytest.approx(plane, rel=1e-6)  # the edge contact is counted once


def test_sphere_rests_on_mesh_edge_with_its_weight(longgu31):
    st = spheres([[0.0, 0.0, R]], R, 1200.0, longgu31.index("seed"))
    sim = Simulation(st, longgu31, ContactModel(), walls=[TriangleMesh(_square())])
    sim.run(int(0.05 / sim.dt))
    # resting on the diagonal edge shared by both faces: one contact carrying m g
    assert sim.state.v[0, 2] == pytest.approx(0.0, abs=1e-6)
    weight = st.mass[0] * 9.81
    overlap = R - sim.state.x[0, 2]
    seed, steel = longgu31.material("seed"), longgu31.material("steel")
    e_star = 1 / ((1 - seed.poisson_ratio**2) / seed.youngs_modulus_pa + (1 - steel.poisson_ratio**2) / steel.youngs_modulus_pa)
    hertz = 4 / 3 * e_star * math.sqrt(R) * overlap**1.5
    assert hertz == pytest.approx(weight, rel=0.01)


def test_moving_mesh_carries_particles(longgu31):
    st = spheres([[0.0, 0.003, R]], R, 1200.0, longgu31.index("seed"))
    belt = TriangleMesh(_square(half=0.05), velocity=np.array([0.02, 0.0, 0.0]))
    sim = Simulation(st, longgu31, ContactModel(), walls=[belt, Plane([0, 0, -0.001], [0, 0, 1])])
    sim.run(int(0.2 / sim.dt))
    # a seed on a moving steel sheet rides with it (rolling resistance stops the spin)
    assert sim.state.v[0, 0] == pytest.approx(0.02, rel=0.05)


def test_bad_mesh_walls_are_refused(longgu31):
    st = spheres([[0, 0, R]], R, 1200.0, longgu31.index("seed"))
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1e-3, 0, 0], [2e-3, 0, 0]], faces=[[0, 1, 2]], process=False)
    with pytest.raises(ValueError, match="degenerate"):
        Simulation(st, longgu31, ContactModel(), walls=[TriangleMesh(flat)])
    huge = _square(half=50.0)
    with pytest.raises(ValueError, match="millimetres"):
        Simulation(st, longgu31, ContactModel(), walls=[TriangleMesh(huge)])
