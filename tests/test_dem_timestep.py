"""The stable step of damped contacts, against the step's algebra and against the engine.

dem.timestep.damped_step_limit gives the largest w dt at which the velocity Verlet stays
stable on a linear contact of damping ratio zeta, for either velocity the force pass can see
(dem.contact.FORCE_VELOCITIES). A sphere resting on a plate is such a contact once linearised
about its rest overlap, so the engine's own stepping must grow a small bounce just above that
limit and damp it just below."""
import math

import numpy as np
import pytest

from dem.contact import FORCE_VELOCITIES, P_BETA, P_ESTAR, ContactModel, build_pair_table
from dem.materials import load_material_card
from dem.simulation import Simulation, SimulationDiverged
from dem.state import spheres
from dem.timestep import damped_step_limit
from dem.walls import Plane

R = 0.75e-3


def amplification_matrix(omega_dt, zeta, prediction):
    """The step of dem.kernels.forces (kick_drift, the force pass, gather_walls_kick) on
    a = -w^2 x - 2 zeta w u, as the map of (x, v, a) in units of dt: v_half = v + a/2,
    u = v_half + prediction a/2, x' = x + v_half, a' from (x', u), v' = v_half + a'/2."""
    w2, c = omega_dt**2, 2.0 * zeta * omega_dt
    m = np.zeros((3, 3))
    for k, (x, v, a) in enumerate(np.eye(3)):
        v_half = v + 0.5 * a
        x1 = x + v_half
        a1 = -w2 * x1 - c * (v_half + 0.5 * prediction * a)
        m[:, k] = (x1, v_half + 0.5 * a1, a1)
    return m


def spectral_radius(omega_dt, zeta, prediction):
    return float(np.max(np.abs(np.linalg.eigvals(amplification_matrix(omega_dt, zeta, prediction)))))


@pytest.mark.parametrize("force_velocity", list(FORCE_VELOCITIES))
@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.26, 0.5, 1.0, 3.0, 10.0])
def test_the_limit_is_the_edge_of_the_steps_stability(force_velocity, zeta):
    limit = damped_step_limit(zeta, force_velocity)
    p = FORCE_VELOCITIES[force_velocity]
    # 1e-3 either side: the radius crosses 1 there (at zeta = 0 it stays 1 below the limit)
    assert spectral_radius(0.999 * limit, zeta, p) <= 1.0 + 1e-9
    assert spectral_radius(1.001 * limit, zeta, p) > 1.0 + 1e-6


def test_the_predicted_velocity_halves_the_stable_step_of_a_strongly_damped_contact():
    assert damped_step_limit(0.0, "predicted") == damped_step_limit(0.0, "half-step") == 2.0
    assert damped_step_limit(50.0, "predicted") == pytest.approx(1 / 100, rel=1e-3)
    assert damped_step_limit(50.0, "half-step") == pytest.approx(1 / 50, rel=1e-3)
    with pytest.raises(ValueError, match="damping ratio"):
        damped_step_limit(-0.1)
    with pytest.raises(ValueError, match="half-step"):
        damped_step_limit(0.5, "implicit")
    with pytest.raises(ValueError, match="force velocity"):
        ContactModel(force_velocity="implicit")


def _bounce_rate(longgu31, force_velocity, zeta, step_ratio, g=981.0):
    """A seed resting on the plate under gravity g, nudged 1e-9 of its rest overlap deeper, with
    the viscoelastic term set to give damping ratio `zeta` at the rest overlap, stepped at
    `step_ratio` times the limit: the per-step growth of the overlap's deviation (its envelope
    from steps 20-40 to steps 100-120, while the deviation is small enough to be linear), and
    the rate the linear step predicts (the amplification matrix's spectral radius).
    g is 100 times Earth's so that the contact is stiff enough for the step to pass the
    Rayleigh check; the limit in units of w dt does not depend on g."""
    mats = longgu31
    seed, steel = mats.index("seed"), mats.index("steel")
    table = build_pair_table(mats, ContactModel(rolling="off"))
    e_star, beta = table[seed, steel, P_ESTAR], table[seed, steel, P_BETA]
    m = 1200.0 * 4 / 3 * math.pi * R**3
    d0 = (3 * m * g / (4 * e_star * math.sqrt(R))) ** (2 / 3)  # Hertz: 4/3 E* sqrt(R) d^1.5 = m g
    omega = math.sqrt(2 * e_star * math.sqrt(R * d0) / m)       # S_n / m at the rest overlap
    zeta_edem = -math.sqrt(5 / 6) * beta
    a = 2 * (zeta - zeta_edem) / omega  # F_n^v = -A S_n v_n adds A w / 2 to the damping ratio
    mats = mats.with_pair_value("seed", "steel", "viscous_time_s", a)
    omega_dt = step_ratio * damped_step_limit(zeta, force_velocity)
    st = spheres([[0, 0, R - d0 * (1 + 1e-9)]], R, 1200.0, seed)
    sim = Simulation(st, mats, ContactModel(rolling="off", force_velocity=force_velocity),
                     walls=[Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, -g), dt=omega_dt / omega)
    deviation = []
    for _ in range(120):
        sim.step()
        deviation.append(abs(R - sim.state.x[0, 2] - d0))
    measured = (max(deviation[100:]) / max(deviation[20:40])) ** (1 / 80)
    return measured, spectral_radius(omega_dt, zeta, FORCE_VELOCITIES[force_velocity])


@pytest.mark.parametrize("force_velocity", list(FORCE_VELOCITIES))
def test_the_engine_is_stable_just_below_the_limit_and_not_just_above(longgu31, force_velocity):
    # zeta 3: a strongly damped contact, where the two velocities' limits differ twofold
    # (0.166 and 0.325 in w dt). Nudged by 1e-9 of the overlap, the deviation grows to at
    # most ~5e-3 of it by step 120 (1.14-1.21 a step at 1.1 of the limit), so the Hertz
    # contact is linear to a few parts in a thousand there and the engine's rate must be the
    # linear step's: 2% is asked (measured 2026-12-18: within 0.3%).
    for ratio in (0.9, 1.1):
        measured, theory = _bounce_rate(longgu31, force_velocity, 3.0, ratio)
        assert (measured < 1.0) == (ratio < 1.0), f"{force_velocity} at {ratio} of the limit: rate {measured:.4f}"
        assert measured == pytest.approx(theory, rel=0.02)


def test_a_diverging_damped_run_names_the_half_step_velocity(longgu31):
    mats = longgu31.with_pair_value("seed", "steel", "viscous_time_s", 1e-5)
    st = spheres([[0, 0, R - 1e-7]], R, 1200.0, mats.index("seed"))
    for force_velocity, hinted in (("predicted", True), ("half-step", False)):
        sim = Simulation(st.copy(), mats, ContactModel(rolling="off", force_velocity=force_velocity),
                         walls=[Plane([0, 0, 0], [0, 0, 1])], max_speed_m_s=1e-6, divergence_check_every=10)
        with pytest.raises(SimulationDiverged) as err:  # the overlap pushes it past 1 um/s at once
            sim.run(100)
        assert ("force_velocity='half-step'" in str(err.value)) == hinted


def test_the_viscoelastic_pour_that_diverged_with_the_predicted_velocity_runs_with_the_half_step_one():
    # the blind benchmark's failed twin (results/bench-diagnose-seed1.json, failed_cases): its
    # bulk-density pour diverged at 0.3 T_R by step 3,178 with the predicted velocity (README)
    from dem.effects import ModelSpec, with_effect
    from dem.rigs.discharge import bulk_density
    from dem.rigs.twin import apply_parameters

    theta = {"seed-seed.static_friction": 0.5339361666912668, "seed-seed.rolling_friction": 0.02389173615795228,
             "seed-seed.restitution": 0.3956391049585936, "seed-steel.static_friction": 0.5613497611860219,
             "seed-steel.rolling_friction": 0.03539038734964924, "seed-steel.restitution": 0.453704692666125}
    spec = ModelSpec(apply_parameters(load_material_card(), theta), ContactModel(force_velocity="half-step"))
    spec = with_effect(spec, "viscoelastic", 1.7819599178897653e-05)
    # that pour started on the lattice (protocol 2; the bulk rigs now fill at random)
    density = bulk_density(spec, n=700, cup_diameter_m=0.014, seed=2004, dt_fraction=0.3, fill="lattice")
    # a random loose packing of spheres (0.55-0.64) of the seed's 1,200 kg/m^3
    assert 0.55 * 1200 < density < 0.64 * 1200
