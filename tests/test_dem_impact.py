"""Normal impacts against Hertz theory: restitution and contact duration.

The timestep is 2% of the Rayleigh time so that a contact spans >100 steps: these tests check
the contact law, not the integrator's coarse-step error (see README for the default dt)."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dem.contact import FORCE_VELOCITIES, ContactModel, damping_ratio_from_restitution, effective_moduli
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane
from tests.conftest import by_id

R = 0.75e-3
DT_FRACTION = 0.02


def hertz_duration(m_star, r_star, e_star, v, e):
    """Hertz contact time with EDEM damping, from the non-dimensional equation of motion.

    m d'' = -k d^1.5 - c d^0.25 d', k = 4/3 E* sqrt(R*), c = -2 sqrt(5/6) beta sqrt(1.5 k m):
    scaling d by (m v^2/k)^(2/5) and t by d0/v leaves only beta. For e = 1 this is the
    classical 2.868 (m*^2 / (R* E*^2 v))^(1/5)."""
    beta = damping_ratio_from_restitution(e)
    c = -2 * math.sqrt(5 / 6) * beta * math.sqrt(1.5)

    def rhs(_t, y):
        d = max(y[0], 0.0)
        return [y[1], -(d**1.5 + c * d**0.25 * y[1])]

    end = lambda _t, y: y[0]
    end.terminal, end.direction = True, -1
    sol = solve_ivp(rhs, [0, 50], [1e-12, 1.0], events=end, rtol=1e-10, atol=1e-13, max_step=1e-3)
    tau = sol.t_events[0][0]
    k = 4 / 3 * e_star * math.sqrt(r_star)
    d0 = (m_star * v * v / k) ** 0.4
    return tau * d0 / v


def _with_e(materials, e):
    return (materials.with_pair_value("seed", "steel", "restitution", e)
            .with_pair_value("seed", "seed", "restitution", e))


def _overlap_steps(sim, overlap):
    steps_in_contact, started = 0, False
    for _ in range(200000):
        sim.step()
        if overlap(sim) > 0:
            steps_in_contact += 1
            started = True
        elif started:
            return steps_in_contact
    raise AssertionError("contact never ended")


@pytest.mark.parametrize("force_velocity", list(FORCE_VELOCITIES))
@pytest.mark.parametrize("e", [0.3, 0.45, 0.8])
def test_sphere_on_plate_restitution_and_duration(longgu31, e, force_velocity):
    mats = _with_e(longgu31, e)
    v0 = 0.5
    st = spheres([[0, 0, R + 1e-6]], R, 1200.0, mats.index("seed"), v=[[0, 0, -v0]])
    sim = Simulation(st, mats, ContactModel(rolling="off", force_velocity=force_velocity),
                     walls=[Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, 0), dt_fraction=DT_FRACTION)
    steps = _overlap_steps(sim, lambda s: R - s.state.x[0, 2])
    realized = sim.state.v[0, 2] / v0
    assert realized == pytest.approx(e, rel=0.02)
    seed, steel = mats.material("seed"), mats.material("steel")
    e_star, _ = effective_moduli(seed.poisson_ratio, seed.youngs_modulus_pa, steel.poisson_ratio, steel.youngs_modulus_pa)
    t_theory = hertz_duration(st.mass[0], R, e_star, v0, e)
    assert steps * sim.dt == pytest.approx(t_theory, rel=0.05)


@pytest.mark.parametrize("force_velocity", list(FORCE_VELOCITIES))
@pytest.mark.parametrize("e", [0.3, 0.45, 0.8])
def test_two_spheres_restitution_and_duration(longgu31, e, force_velocity):
    mats = _with_e(longgu31, e)
    v0 = 0.4  # each sphere; approach speed 2 v0
    st = spheres([[0, 0, R + 1e-6], [0, 0, -R - 1e-6]], R, 1200.0, mats.index("seed"), v=[[0, 0, -v0], [0, 0, v0]])
    sim = Simulation(st, mats, ContactModel(rolling="off", force_velocity=force_velocity), gravity=(0, 0, 0),
                     dt_fraction=DT_FRACTION)
    steps = _overlap_steps(sim, lambda s: 2 * R - abs(s.state.x[0, 2] - s.state.x[1, 2]))
    v = by_id(sim.state, sim.state.v)
    realized = (v[0, 2] - v[1, 2]) / (2 * v0)
    assert realized == pytest.approx(e, rel=0.02)
    seed = mats.material("seed")
    e_star, _ = effective_moduli(seed.poisson_ratio, seed.youngs_modulus_pa, seed.poisson_ratio, seed.youngs_modulus_pa)
    t_theory = hertz_duration(st.mass[0] / 2, R / 2, e_star, 2 * v0, e)
    assert steps * sim.dt == pytest.approx(t_theory, rel=0.05)
    # momentum is conserved exactly by the half list (Newton's third law per pair)
    assert np.sum(v[:, 2]) == pytest.approx(0.0, abs=1e-12)


def test_elastic_duration_matches_classical_formula(longgu31):
    # the ODE helper itself against the textbook constant 2.868 for e = 1
    m, r, es, v = 2.1e-6, 0.75e-3, 4.7e6, 1.0
    classical = 2.868 * (m * m / (r * es * es * v)) ** 0.2
    assert hertz_duration(m, r, es, v, 1.0) == pytest.approx(classical, rel=2e-3)
