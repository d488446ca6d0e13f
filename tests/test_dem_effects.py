"""Candidate unmodelled effects (dem/effects.py) against theory: SJKR cohesion, Brilliantov
viscoelastic restitution, quadratic air drag, fixed spheres and the elongated seed.

Tolerances: contact laws are checked at dt = 2% of the Rayleigh time (>80 steps per contact),
where velocity Verlet's error in a restitution is ~0.2%, so 1% is a test of the law, not of
the integrator; static overlaps are exact equilibria once the damping has settled (1e-6 seen),
1% leaves room for slower settling. Drag is a smooth force, integrated to O(dt^2) ~ 1e-4, so
0.5% is tight enough to catch a wrong area or a factor of 2."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from dem.clumps import clump_state
from dem.contact import (P_COHESION, P_VISCOUS_TIME, ContactModel, build_pair_table, damping_ratio_from_restitution,
                         effective_moduli)
from dem.effects import Air, ModelSpec, make_simulation, seed_pour, with_effect
from dem.materials import EFFECT_PAIR_PARAMETERS, PAIR_PARAMETERS, Material, MaterialSet, PairParameters
from dem.rigs.lifting_cylinder import Pour
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane
from shapes.builders import elongated_seed
from tests.conftest import by_id

R = 0.75e-3
G = 9.81


def _e_star(mats, a, b):
    ma, mb = mats.material(a), mats.material(b)
    return effective_moduli(ma.poisson_ratio, ma.youngs_modulus_pa, mb.poisson_ratio, mb.youngs_modulus_pa)[0]


def _row(state, particle_id):
    return int(np.flatnonzero(state.ids == particle_id)[0])


# ---- material card -------------------------------------------------------------------------
def test_card_fields_default_off_and_setters(longgu31):
    assert all(p.cohesion_energy_density == 0.0 and p.viscous_time_s == 0.0 for p in longgu31.pairs.values())
    assert PAIR_PARAMETERS == ("static_friction", "rolling_friction", "restitution")
    m = longgu31.with_particle_pairs_value("viscous_time_s", 2e-6)
    assert all(p.viscous_time_s == 2e-6 for p in m.pairs.values()) and ("seed", "steel") in m.pairs
    assert longgu31.pair("seed", "steel").viscous_time_s == 0.0  # a copy, the card is untouched
    m = longgu31.with_pair_value("seed", "steel", "cohesion_energy_density", 1e5)
    assert m.pair("seed", "steel").cohesion_energy_density == 1e5 and m.pair("seed", "seed").cohesion_energy_density == 0
    for parameter in EFFECT_PAIR_PARAMETERS:
        for bad in (-1.0, float("nan"), float("inf"), 1e12):
            with pytest.raises(ValueError, match=parameter):
                longgu31.with_particle_pairs_value(parameter, bad)
    with pytest.raises(ValueError, match="unknown pair parameter"):
        longgu31.with_particle_pairs_value("surface_energy", 1.0)
    soft = longgu31.with_material_value("cluster", "shear_modulus_pa", 4.2e4)
    assert soft.material("cluster").shear_modulus_pa == 4.2e4 and longgu31.material("cluster").shear_modulus_pa == 0.42e6
    with pytest.raises(ValueError, match="shear modulus"):
        longgu31.with_material_value("cluster", "shear_modulus_pa", -1.0)
    with pytest.raises(ValueError, match="unknown material property"):
        longgu31.with_material_value("cluster", "youngs_modulus_pa", 1e6)


def test_pair_table_columns_and_cohesion_switch(longgu31):
    spec = with_effect(with_effect(ModelSpec(longgu31), "cohesion", 2e5), "viscoelastic", 1e-6)
    table = build_pair_table(spec.materials, spec.model)
    i, j = longgu31.index("seed"), longgu31.index("steel")
    assert table[i, j, P_COHESION] == 2e5 and table[i, j, P_VISCOUS_TIME] == 1e-6
    assert np.all(build_pair_table(longgu31, ContactModel())[..., [P_COHESION, P_VISCOUS_TIME]] == 0.0)
    with pytest.raises(ValueError, match="cohesion='sjkr'"):  # a card's k is never silently dropped
        build_pair_table(spec.materials, ContactModel())


# ---- SJKR cohesion ------------------------------------------------------------------------
@pytest.mark.parametrize("partner", ["plate", "fixed_sphere"])
@pytest.mark.parametrize("k", [0.0, 5e4, 2e5])
def test_sjkr_static_overlap(longgu31, partner, k):
    """At rest the load m g balances Hertz less the pull: 4/3 E* sqrt(R*) d^1.5 - k pi R* d = m g
    (one positive root: the left side falls, then rises monotonically). k = 0 is Hertz."""
    spec = with_effect(ModelSpec(longgu31), "cohesion", k)
    mats, seed = spec.materials, spec.materials.index("seed")
    if partner == "plate":
        st, walls, r_star, e_star = spheres([[0, 0, R]], R, 1200.0, seed), [Plane([0, 0, 0], [0, 0, 1])], R, _e_star(mats, "seed", "steel")
    else:  # a seed resting on a glued seed, exactly above it (no tangential force by symmetry)
        st, walls, r_star, e_star = spheres([[0, 0, 0], [0, 0, 2 * R]], R, 1200.0, seed), [], R / 2, _e_star(mats, "seed", "seed")
        st.locked[0] = 2
    top = int(st.ids[-1])
    sim = make_simulation(spec, st, walls)
    sim.run(int(0.01 / sim.dt))
    z = sim.state.x[_row(sim.state, top), 2]
    overlap = R - z if partner == "plate" else 2 * R - z
    weight = st.mass[-1] * G
    theory = brentq(lambda d: 4 / 3 * e_star * math.sqrt(r_star) * d**1.5 - k * math.pi * r_star * d - weight, 1e-12, R)
    assert overlap == pytest.approx(theory, rel=0.01)
    if k == 0.0:
        assert theory == pytest.approx((3 * weight / (4 * e_star * math.sqrt(r_star))) ** (2 / 3), rel=1e-9)


def _contact_lost(sim, steps):
    touched = False
    for _ in range(steps):
        sim.step()
        if R - sim.state.x[0, 2] > 0:
            touched = True
        elif touched:
            return True
    assert touched, "the sphere never reached the plate"
    return False


def test_sjkr_captures_a_slow_sphere(longgu31):
    """The pull is conservative, so capture needs the damping: a seed at 0.05 m/s brings
    m v^2 / 2 = 2.7e-9 J, while with k = 2e5 J/m3 the cohesive well alone is
    k pi R d_0^2 / 10 = 2.4e-9 J deep and the damped oscillation in it loses more than that.
    Without cohesion it rebounds (e = 0.45)."""
    def drop(k):
        spec = with_effect(ModelSpec(longgu31), "cohesion", k)
        st = spheres([[0, 0, R + 1e-7]], R, 1200.0, spec.materials.index("seed"), v=[[0, 0, -0.05]])
        sim = make_simulation(spec, st, [Plane([0, 0, 0], [0, 0, 1])])
        return _contact_lost(sim, int(0.02 / sim.dt))

    assert drop(0.0)
    assert not drop(2e5)


def test_sjkr_without_damping_returns_the_impact_energy(longgu31):
    """With e = 1 nothing dissipates and the pull (a function of the overlap only) gives back
    what it took: the cohesive sphere leaves at its impact speed (Verlet: ~1e-3)."""
    spec = with_effect(ModelSpec(longgu31.with_pair_value("seed", "steel", "restitution", 1.0)), "cohesion", 2e5)
    v0 = 0.3
    st = spheres([[0, 0, R + 1e-7]], R, 1200.0, spec.materials.index("seed"), v=[[0, 0, -v0]])
    sim = make_simulation(spec, st, [Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, 0), dt_fraction=0.02)
    assert _contact_lost(sim, 5000)
    assert sim.state.v[0, 2] == pytest.approx(v0, rel=0.01)


# ---- viscoelastic restitution -------------------------------------------------------------------
def _ode_restitution(m, r, e_star, e, a_visc, v0):
    """e of m d'' = -(4/3 E* sqrt(R) d^1.5 + (gamma_EDEM(d) + A S_n(d)) d'), from d = 0 at v0
    to d = 0 again; gamma_EDEM = -2 sqrt(5/6) beta sqrt(S_n m), S_n = 2 E* sqrt(R d)."""
    beta = damping_ratio_from_restitution(e)
    k = 4 / 3 * e_star * math.sqrt(r)

    def rhs(_t, y):
        d = max(y[0], 0.0)
        s_n = 2 * e_star * math.sqrt(r * d)
        gamma = -2 * math.sqrt(5 / 6) * beta * math.sqrt(s_n * m) + a_visc * s_n
        return [y[1], -(k * d**1.5 + gamma * y[1]) / m]

    end = lambda _t, y: y[0]
    end.terminal, end.direction = True, -1
    t_c = 3.0 * (m * m / (r * e_star**2 * v0)) ** 0.2  # ~ the Hertz contact time
    sol = solve_ivp(rhs, [0, 10 * t_c], [1e-15, v0], events=end, method="DOP853", rtol=1e-11, atol=1e-18,
                    max_step=t_c / 2000)
    return -sol.y_events[0][0][1] / v0


def _plate_restitution(mats, v0):
    st = spheres([[0, 0, R + 1e-7]], R, 1200.0, mats.index("seed"), v=[[0, 0, -v0]])
    sim = Simulation(st, mats, ContactModel(rolling="off"), walls=[Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, 0),
                     dt_fraction=0.02)
    assert _contact_lost(sim, 20000)
    return sim.state.v[0, 2] / v0, st.mass[0]


@pytest.mark.parametrize("a_visc", [0.0, 2e-6, 1e-5])
def test_viscoelastic_restitution_falls_with_speed(longgu31, a_visc):
    mats = with_effect(ModelSpec(longgu31), "viscoelastic", a_visc).materials
    e_card = mats.pair("seed", "steel").restitution
    realized = []
    for v0 in (0.3, 1.0, 3.0):
        e, m = _plate_restitution(mats, v0)
        assert e == pytest.approx(_ode_restitution(m, R, _e_star(mats, "seed", "steel"), e_card, a_visc, v0), rel=0.01)
        realized.append(e)
    if a_visc == 0.0:  # EDEM's damping alone: the card's e at every speed
        assert realized == pytest.approx([e_card] * 3, rel=0.01)
    else:
        assert e_card > realized[0] > realized[1] > realized[2]


def test_viscoelastic_pair_contact(longgu31):
    """The same law between two free seeds: m* = m/2, R* = R/2, approach speed 1 m/s."""
    mats = with_effect(ModelSpec(longgu31), "viscoelastic", 1e-5).materials
    v0 = 0.5
    st = spheres([[0, 0, R + 1e-7], [0, 0, -R - 1e-7]], R, 1200.0, mats.index("seed"), v=[[0, 0, -v0], [0, 0, v0]])
    sim = Simulation(st, mats, ContactModel(rolling="off"), gravity=(0, 0, 0), dt_fraction=0.02)
    sim.run(2000)
    v = by_id(sim.state, sim.state.v)
    theory = _ode_restitution(st.mass[0] / 2, R / 2, _e_star(mats, "seed", "seed"), mats.pair("seed", "seed").restitution,
                              1e-5, 2 * v0)
    assert (v[0, 2] - v[1, 2]) / (2 * v0) == pytest.approx(theory, rel=0.01)


# ---- air drag --------------------------------------------------------------------------------
FOAM_R, FOAM_RHO = 5e-3, 50.0  # a light, soft sphere: terminal speed in ~1 s at dt ~ 1.5e-4 s


def _foam():
    return MaterialSet([Material("foam", 0.3, 1e5, FOAM_RHO)], {("foam", "foam"): PairParameters(0.5, 0.0, 0.5)})


def _terminal_speed(mass, radius, air):
    return math.sqrt(2 * mass * G / (air.density_kg_m3 * air.drag_coefficient * math.pi * radius**2))


def test_drag_fall_time_and_terminal_velocity():
    """From rest, z(t) = (v_t^2/g) ln cosh(g t / v_t): a drop h takes (v_t/g) arccosh(exp(g h / v_t^2));
    after 6 v_t/g the speed is v_t to 1e-5."""
    air = Air(0.47)
    sim = Simulation(spheres([[0, 0, 0]], FOAM_R, FOAM_RHO, 0), _foam(), air=air, dt_fraction=0.4)
    v_t = _terminal_speed(sim.state.mass[0], FOAM_R, air)
    h = 1.0
    z_prev = t_prev = 0.0
    while sim.state.x[0, 2] > -h:
        z_prev, t_prev = sim.state.x[0, 2], sim.time
        sim.step()
    t_h = t_prev + (sim.time - t_prev) * (-h - z_prev) / (sim.state.x[0, 2] - z_prev)
    assert t_h == pytest.approx(v_t / G * math.acosh(math.exp(G * h / v_t**2)), rel=0.005)
    sim.run(int(6 * v_t / G / sim.dt))
    assert -sim.state.v[0, 2] == pytest.approx(v_t, rel=0.005)
    # C_d = 0 is vacuum, bit for bit (z = -g t (t - dt) / 2: the first kick has no force yet)
    a, b = (Simulation(spheres([[0, 0, 0]], FOAM_R, FOAM_RHO, 0), _foam(), air=x, dt_fraction=0.4) for x in (None, Air(0.0)))
    a.run(500), b.run(500)
    assert np.array_equal(a.state.x, b.state.x)
    assert a.state.x[0, 2] == pytest.approx(-0.5 * G * a.time * (a.time - a.dt), rel=1e-9)


def test_drag_on_a_clump_uses_its_volume_equivalent_sphere():
    """An elongated clump of the foam sphere's volume falls at the sphere's terminal speed,
    without spinning (the drag acts at the centre of mass)."""
    air = Air(0.47)
    template = elongated_seed(FOAM_R, 1.6, FOAM_RHO)
    st, bodies = clump_state([template], [0], [[0, 0, 0]], [[0.9, 0.3, 0.2, 0.1]], 0)
    sim = Simulation(st, _foam(), air=air, dt_fraction=0.4, bodies=bodies)
    v_t = _terminal_speed(template.mass_kg, FOAM_R, air)
    sim.run(int(6 * v_t / G / sim.dt))
    assert -sim.bodies.v[0, 2] == pytest.approx(v_t, rel=0.005)
    assert np.all(sim.bodies.L == 0.0)


def test_save_and_load_keep_the_drag(tmp_path):
    """A run resumed from its file continues bit for bit (contacts, floor bounce and drag)."""
    x = [[0, 0, 0], [1.99 * FOAM_R, 0, 0], [FOAM_R, 0, 1.7 * FOAM_R], [0.1, 0, 0]]  # three pushing apart, one alone

    def make(air):
        return Simulation(spheres(x, FOAM_R, FOAM_RHO, 0), _foam(), walls=[Plane([0, 0, -0.05], [0, 0, 1], material="foam")],
                          air=air, dt_fraction=0.4)

    sim = make(Air(1.0))
    sim.run(400)
    sim.save(tmp_path / "run.npz")
    resumed = make(Air(1.0))
    resumed.load(tmp_path / "run.npz")
    sim.run(400), resumed.run(400)
    assert np.array_equal(by_id(sim.state, sim.state.x), by_id(resumed.state, resumed.state.x))
    vacuum = make(None)
    vacuum.run(800)
    assert not np.array_equal(by_id(vacuum.state, vacuum.state.x), by_id(resumed.state, resumed.state.x))


# ---- fixed spheres ---------------------------------------------------------------------------
@pytest.mark.parametrize("rolling", ["edem", "epsd"])
def test_fixed_sphere_stays_put_while_a_seed_slides_off(longgu31, rolling):
    """Two overlapping glued seeds (they do not push each other) and a seed dropped off-centre
    on one: the glued ones keep their positions bit for bit, the free one is pushed aside."""
    seed = longgu31.index("seed")
    st = spheres([[0, 0, 0], [1.5 * R, 0, 0], [-0.3 * R, 0, 2 * R + 1e-5]], R, 1200.0, seed)
    st.locked[:2] = 2
    fixed_x = st.x[:2].copy()
    sim = Simulation(st, longgu31, ContactModel(rolling=rolling))
    pushed = 0.0
    for _ in range(50):  # 0.07 s: it rolls and slides off the glued seed and falls free
        sim.run(100)
        pushed = max(pushed, float(np.abs(sim.state.f[_row(sim.state, 2), 0])))
    s = sim.state
    rows = [_row(s, 0), _row(s, 1)]
    assert np.array_equal(s.x[rows], fixed_x)
    assert np.all(s.v[rows] == 0.0) and np.all(s.w[rows] == 0.0)
    free = _row(s, 2)
    assert pushed > 0.0 and s.x[free, 0] < -2 * R and s.v[free, 2] < 0.0  # pushed to -x, falls
    assert np.linalg.norm(s.x[free] - s.x[rows[0]]) > 2 * R  # and has left
    assert np.array_equal(s.f[rows], np.outer(s.mass[rows], [0, 0, -G]))  # the glued pair exerts nothing


@pytest.mark.parametrize("fixed_id", [0, 1])
def test_restitution_on_a_fixed_sphere_is_the_cards(longgu31, fixed_id):
    """A fixed partner has infinite mass (m* = m of the free seed), so the card's e holds for a
    seed bouncing on a glued one, whichever side of the pair list it is on."""
    v0 = 0.5
    free_id = 1 - fixed_id
    st = spheres([[0, 0, 0], [0, 0, 2 * R + 1e-7]], R, 1200.0, longgu31.index("seed"), v=[[0, 0, 0], [0, 0, -v0]],
                 ids=[fixed_id, free_id])
    st.locked[0] = 2
    sim = Simulation(st, longgu31, ContactModel(rolling="off"), gravity=(0, 0, 0), dt_fraction=0.02)
    sim.run(2000)
    assert sim.state.v[_row(sim.state, free_id), 2] == pytest.approx(v0 * longgu31.pair("seed", "seed").restitution,
                                                                   rel=0.01)
    assert sim.state.x[_row(sim.state, fixed_id), 2] == 0.0


def test_locked_values_are_checked(longgu31):
    st = spheres([[0, 0, 0]], R, 1200.0, 0)
    st.locked[0] = 3
    with pytest.raises(ValueError, match="locked"):
        Simulation(st, longgu31)
    cst, bodies = clump_state([elongated_seed(R, 1.5, 1200.0)], [0], [[0, 0, 0]], [[1, 0, 0, 0]], 0)
    cst.locked[:] = 2
    with pytest.raises(ValueError, match="only free spheres"):
        Simulation(cst, longgu31, bodies=bodies)


# ---- elongated seed and the seed pour -----------------------------------------------------------------
@pytest.mark.parametrize("aspect", [1.0, 1.3, 1.6, 2.0])
def test_elongated_seed_keeps_volume_and_aspect(aspect):
    t = elongated_seed(R, aspect, 1200.0)
    assert t.volume_m3 == pytest.approx(4 / 3 * math.pi * R**3, rel=0.005)  # union moments, exact for 2 spheres
    assert t.mass_kg == pytest.approx(1200.0 * t.volume_m3, rel=1e-12)
    length = 2 * float(np.max(np.abs(t.centres_m[:, 0]) + t.radii_m))
    assert length / (2 * t.radii_m.max()) == pytest.approx(aspect, rel=0.005)
    assert t.sphere_count == (1 if aspect == 1.0 else 2)
    with pytest.raises(ValueError, match="aspect ratio"):
        elongated_seed(R, 2.5, 1200.0)


def test_seed_pour_and_make_simulation(longgu31):
    spec = with_effect(with_effect(ModelSpec(longgu31), "polydispersity", 0.1), "elongation", 1.4)
    pour = seed_pour(spec, 200, R, np.random.default_rng(3))
    same = Pour.spheres(200, R, "seed", 1200.0, 0.1 * R, np.random.default_rng(3))
    assert np.array_equal(pour.scales, same.scales) and 0.07 < np.std(pour.scales) < 0.1  # truncated at 2 sd
    assert pour.templates["seed"].sphere_count == 2 and pour.materials == {"seed": "seed"}
    round_ = seed_pour(ModelSpec(longgu31), 10, R, np.random.default_rng(0))
    assert np.all(round_.scales == 1.0) and round_.templates["seed"].radii_m[0] == R
    spec = with_effect(spec, "air_drag", 0.47)
    sim = make_simulation(spec, spheres([[0, 0, 0]], R, 1200.0, 0), [], dt_fraction=0.1)
    assert sim.air == Air(0.47) and sim._drag[0] == pytest.approx(0.5 * 1.205 * 0.47 * math.pi * R**2)

