"""The Simulation's contract: refused timesteps, divergence with the last good state kept,
save/load that resumes exactly, read-only observers."""
import numpy as np
import pytest

from dem.contact import ContactModel
from dem.simulation import Simulation, SimulationDiverged
from dem.state import spheres
from dem.walls import Plane
from tests.conftest import by_id

R = 0.75e-3


def _column(longgu31, n=60, seed=0):
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-2e-3, 2e-3, n), rng.uniform(-2e-3, 2e-3, n), 2.2 * R * np.arange(n) + R])
    return spheres(x, R, 1200.0, longgu31.index("seed"))


def test_unsafe_timestep_is_refused_with_the_limit(longgu31):
    with pytest.raises(ValueError, match="Rayleigh time"):
        Simulation(_column(longgu31), longgu31, ContactModel(), dt_fraction=0.5)
    sim = Simulation(_column(longgu31), longgu31, ContactModel(), dt_fraction=0.4)
    assert sim.dt == pytest.approx(0.4 * sim.t_rayleigh)


def test_a_speed_spike_between_the_periodic_checks_is_caught_at_a_rebuild(longgu31):
    # a seed thrown up at 0.6 m/s falls below the 0.5 m/s bound within 0.01 s, long before the
    # periodic check (every million steps) reads it; but it moves half a skin in a few steps,
    # and the rebuild that follows reads the bound
    st = spheres([[0.0, 0.0, 0.01]], R, 1200.0, longgu31.index("seed"), v=[[0.0, 0.0, 0.6]])
    sim = Simulation(st, longgu31, ContactModel(), max_speed_m_s=0.7, divergence_check_every=10**6)
    sim.max_speed_m_s = 0.5  # lowered after the set-up's own rebuild, so a rebuild of the run must catch it
    with pytest.raises(SimulationDiverged, match=r"by step \d{1,3}: a particle reached 0.59\d m/s, beyond the bound 0.5") as err:
        sim.run(5000)
    assert err.value.last_good_step == 0 and sim.step_count == 0  # rolled back to the start of the chunk
    assert err.value.last_good_state.v[0, 2] == pytest.approx(0.6)


def test_divergence_stops_the_run_and_keeps_the_last_good_state(longgu31):
    st = _column(longgu31)
    sim = Simulation(st, longgu31, ContactModel(), walls=[Plane([0, 0, 0], [0, 0, 1])], max_speed_m_s=0.5)
    sim.run(400)  # fine so far: falling below 0.5 m/s
    good_step = sim.step_count
    with pytest.raises(SimulationDiverged) as err:
        sim.run(20000)  # the column keeps falling: a seed passes 0.5 m/s
    assert "0.5 m/s" in str(err.value)
    kept = err.value.last_good_state
    assert err.value.last_good_step >= good_step
    assert np.sqrt((kept.v**2).sum(axis=1)).max() <= 0.5
    assert sim.step_count == err.value.last_good_step  # rolled back, ready to save or inspect
    assert np.array_equal(by_id(sim.state, sim.state.x), by_id(kept, kept.x))
    # it crosses from a worker process whole (a calibration's pool must report it, not break)
    import pickle
    back = pickle.loads(pickle.dumps(err.value))
    assert str(back) == str(err.value) and back.last_good_step == err.value.last_good_step
    assert np.array_equal(back.last_good_state.x, kept.x)


def test_save_and_load_resume_the_same_trajectory(longgu31, tmp_path):
    walls = [Plane([0, 0, 0], [0, 0, 1])]
    a = Simulation(_column(longgu31), longgu31, ContactModel(rolling="epsd"), walls=walls)
    a.run(3000)
    a.save(tmp_path / "state.npz")
    a.run(2000)
    b = Simulation(_column(longgu31, seed=5), longgu31, ContactModel(rolling="epsd"), walls=[Plane([0, 0, 0], [0, 0, 1])])
    b.load(tmp_path / "state.npz")
    assert b.step_count == 3000
    b.run(2000)
    assert np.allclose(by_id(a.state, a.state.x), by_id(b.state, b.state.x), rtol=0, atol=1e-12)
    assert np.allclose(by_id(a.state, a.state.w), by_id(b.state, b.state.w), rtol=0, atol=1e-9)


def test_observers_see_read_only_state(longgu31):
    sim = Simulation(_column(longgu31), longgu31, ContactModel())
    seen = []

    def observer(step, state):
        seen.append(step)
        with pytest.raises(ValueError):
            state.x[0, 0] = 1.0

    sim.add_observer(observer, every=10)
    sim.run(50)
    assert seen == [10, 20, 30, 40, 50]
    sim.state.x[0, 0] += 0.0  # writable again outside the callback


def test_the_engine_prefers_openmp_to_tbb_for_its_threads(longgu31):
    # a system TBB made numba pick it, 1.4x slower on 2 threads here (dem/__init__.py); an
    # explicit NUMBA_THREADING_LAYER(_PRIORITY) from the user still decides
    import os

    import numba

    import dem  # noqa: F401  (sets the priority on import)

    if "NUMBA_THREADING_LAYER_PRIORITY" in os.environ:
        pytest.skip("the user's NUMBA_THREADING_LAYER_PRIORITY decides")
    assert numba.config.THREADING_LAYER_PRIORITY[0] == "omp"
    if os.environ.get("NUMBA_THREADING_LAYER", "default") != "default":
        return
    Simulation(_column(longgu31, n=8), longgu31, ContactModel(), walls=[Plane([0, 0, 0], [0, 0, 1])], threads=1).run(2)
    try:
        from numba.np.ufunc import omppool  # noqa: F401
    except ImportError:
        return  # no OpenMP in this numba build: the next layer is fine
    assert numba.threading_layer() == "omp"


@pytest.mark.parametrize("wall", ["plane", "cylinder"])
def test_a_moving_wall_reaches_a_sphere_at_rest(longgu31, wall):
    """Each particle is checked only against the walls within reach at the last rebuild
    (dem.kernels.forces.wall_candidates), so a wall that moves must itself trigger rebuilds: a
    sphere at rest, five skins away, is met by a plate (or a tube's outer face) driven at
    0.1 m/s and leaves at (1 + e) v, a wall of infinite mass. Without the wall's travel in the
    rebuild rule the wall passes through it. 2% is the restitution tests' tolerance at 2% of
    the Rayleigh time."""
    v = 0.1
    st = spheres(np.array([[0.0, 0.0, 0.0]]), R, 1200.0, longgu31.index("seed"))
    skin = 0.3 * 2.0 * R
    gap = R + 5.0 * skin
    if wall == "plane":
        walls, axis = [Plane([0, 0, -gap], [0, 0, 1], velocity=[0, 0, v])], 2
    else:  # a vertical tube beside the sphere, its outer face a gap away, sliding towards it
        from dem.walls import Cylinder
        walls, axis = [Cylinder([-gap - 0.01, 0, -0.01], [0, 0, 1], 0.01, 0.02, velocity=[v, 0, 0])], 0
    sim = Simulation(st, longgu31, ContactModel(), walls=walls, gravity=(0.0, 0.0, 0.0), dt_fraction=0.02)
    sim.run(int(1.5 * (gap - R) / v / sim.dt) + 2000)
    e = longgu31.pair("seed", "steel").restitution
    assert sim.state.v[0, axis] == pytest.approx((1.0 + e) * v, rel=0.02)


def test_contact_history_is_as_wide_as_the_rolling_model_needs(longgu31):
    walls = [Plane([0, 0, 0], [0, 0, 1])]
    for rolling, width in (("off", 3), ("edem", 3), ("edem-hold", 3), ("relative", 3), ("epsd", 6)):
        model = ContactModel(rolling=rolling)
        sim = Simulation(_column(longgu31), longgu31, model, walls=walls)
        assert model.history_width == width
        assert sim.nlist.hist.shape[1] == sim.wall_hist.shape[1] == width


def test_a_model_that_needs_more_history_widens_it_and_keeps_the_springs(longgu31):
    # switched from edem to epsd between runs (results/seed-protocol-2026-12-21/creep_trace.py
    # does): the rolling-spring columns come in at zero beside the tangential springs, which
    # carry over; epsd then loads them. Without the widening its kernels would write past a row.
    from dem.bench import dense_pile

    state, walls = dense_pile(longgu31, 200, R)  # a box of spheres in contact from the start
    sim = Simulation(state, longgu31, ContactModel(), walls=walls)
    sim.run(500)
    pairs, wall = sim.nlist.hist.copy(), sim.wall_hist.copy()
    assert pairs.shape[1] == 3 and np.any(pairs != 0) and np.any(wall != 0)  # springs in use
    sim.model = ContactModel(rolling="epsd")
    assert sim.nlist.hist.shape[1] == sim.wall_hist.shape[1] == 6
    assert np.array_equal(sim.nlist.hist[:, :3], pairs) and not sim.nlist.hist[:, 3:].any()
    assert np.array_equal(sim.wall_hist[:, :3], wall) and not sim.wall_hist[:, 3:].any()
    sim.run(500)
    assert np.any(sim.nlist.hist[:, 3:] != 0) and np.any(sim.wall_hist[:, 3:] != 0)
    sim.model = ContactModel()  # a narrower model leaves the columns (epsd again finds its springs)
    assert sim.nlist.hist.shape[1] == 6


def test_a_saved_history_of_another_width_loads_into_the_model(longgu31, tmp_path):
    # files saved before history took its model's width hold 6 columns: an edem simulation
    # loads one and goes on bit for bit as from its own 3-column file; an epsd one loads a
    # 3-column file at its own width
    walls = [Plane([0, 0, 0], [0, 0, 1])]
    a = Simulation(_column(longgu31), longgu31, ContactModel(), walls=walls)
    a.run(3000)
    a.save(tmp_path / "narrow.npz")
    data = dict(np.load(tmp_path / "narrow.npz"))
    assert data["nl_hist"].shape[1] == data["wall_hist"].shape[1] == 3
    for key in ("nl_hist", "wall_hist"):
        data[key] = np.hstack([data[key], np.zeros_like(data[key])])
    np.savez(tmp_path / "wide.npz", **data)
    paths = []
    for name in ("narrow", "wide"):
        b = Simulation(_column(longgu31, seed=5), longgu31, ContactModel(), walls=walls)
        b.load(tmp_path / f"{name}.npz")
        assert b.nlist.hist.shape[1] == b.wall_hist.shape[1] == 3
        b.run(1000)
        paths.append(by_id(b.state, b.state.x))
    assert np.array_equal(paths[0], paths[1])
    c = Simulation(_column(longgu31, seed=5), longgu31, ContactModel(rolling="epsd"), walls=walls)
    c.load(tmp_path / "narrow.npz")
    assert c.nlist.hist.shape[1] == c.wall_hist.shape[1] == 6
    c.run(200)
    assert np.all(np.isfinite(c.state.x))
