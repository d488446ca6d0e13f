"""The battery of virtual lab tests (dem/rigs/battery.py): each rig reads back what the engine
was given where theory says what it must read, the bulk rigs give physical values, and the
battery's API keeps its promises (names, units, sds, determinism, clear errors).

Tolerances:
* incline: 0.3 deg of atan(mu) (the brief's); the continuous tilt reads within 0.005 deg.
* rebound h/H vs e^2: 2 %. The impact runs at 2 % of the Rayleigh time (>= 60 steps per contact
  at these speeds); its coarse-step error in e^2 measured over drop heights and step phases is
  within +-0.7 % (+-0.1 % at 0.5 %, 2-5 % at 10 %); gravity acting during the ~1e-4 s contact
  lowers h/H by <= 0.3 % at 1 m/s.
* collision: 1 % of the input e (no gravity, one contact).
* free fall: 0.5 % of sqrt(2h/g) in vacuum (the brief's); the same of the quadratic-drag
  solution in air.
"""
import math

import numpy as np
import pytest

from dem.effects import Air, ModelSpec, with_effect
from dem.rigs import battery, discharge, drop
from dem.rigs.incline import onset_angles



pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def spec(longgu31):
    return ModelSpec(longgu31)


def _deg_atan(x):
    return math.degrees(math.atan(x))


@pytest.mark.parametrize("rolling, mu_s, mu_r", [("edem", None, None), ("epsd", 0.45, 0.07)])
def test_incline_on_steel_reads_atan_mu(longgu31, rolling, mu_s, mu_r):
    from dem.contact import ContactModel

    m = longgu31
    if mu_s is not None:
        m = m.with_pair_value("seed", "steel", "static_friction", mu_s).with_pair_value(
            "seed", "steel", "rolling_friction", mu_r)
    pair = m.pair("seed", "steel")
    out = battery.TESTS["incline_steel"].run(ModelSpec(m, ContactModel(rolling=rolling)))
    assert out["sliding_angle_deg"] == pytest.approx(_deg_atan(pair.static_friction), abs=0.3)
    assert out["rolling_angle_deg"] == pytest.approx(_deg_atan(pair.rolling_friction), abs=0.3)


def test_a_seed_glued_by_cohesion_reads_the_end_stop(spec):
    """SJKR cohesion of 5e5 J/m^3 holds a seed on a vertical steel plate: the lab's plate stops
    at 90 deg, and so does the reading (a number, not nan, for the diagnosis)."""
    sliding, rolling = onset_angles(with_effect(spec, "cohesion", 5.0e5), "seed", "steel")
    assert sliding == 90.0 and rolling > 5.0


def test_profile_curvature_of_straight_and_curved_flanks():
    from dem.measure import PileAngle, SideProfile, profile_curvature

    r = (np.arange(30) + 0.5) * 1e-3
    for c in (0.0, 10.0, -10.0):
        h = 0.02 - 0.5 * r + c * r * r
        pile = PileAngle(0.0, [], 0.0, 0.0, 0.02, 0.03, sides=[SideProfile(0.0, r, h, 0.03, 0.0, 0.0, 0.0)] * 4)
        kappa = profile_curvature(pile)
        sel = (r >= 0.2 * 0.03) & (r <= 0.8 * 0.03)
        slope = -0.5 + 2.0 * c * float(np.mean(r[sel]))
        assert kappa == pytest.approx(2.0 * c / (1.0 + slope**2) ** 1.5, abs=1e-9)


def test_layer_is_glued_and_a_frictionless_probe_climbs_out_at_the_hollows_rim(longgu31):
    """On a close-packed glued layer a rotation-held probe without friction leaves its hollow
    when gravity leaves the cone of its contact normals: tan(theta) = 1 / (2 sqrt(2) cos a), a
    the angle between the slope and the nearest saddle (30 deg at phase 0: 22.21 deg; 60 deg at
    phase 0.5: 35.26 deg). A layer that moved with the probe would let it go at once."""
    m = longgu31.with_pair_value("seed", "seed", "static_friction", 0.0)
    for phase, saddle_deg in ((0.0, 30.0), (0.5, 60.0)):
        sliding, _ = onset_angles(ModelSpec(m), "seed", "layer", phase=phase)
        theory = math.degrees(math.atan(1.0 / (2.0 * math.sqrt(2.0) * math.cos(math.radians(saddle_deg)))))
        assert sliding == pytest.approx(theory, abs=0.3)
    # friction adds to the climb: the calibrated seed-seed mu reads far higher
    assert onset_angles(ModelSpec(longgu31), "seed", "layer", phase=0.0)[0] > 22.21 + 20.0


def test_a_seed_that_shifts_in_its_seat_before_its_onset_still_reads(longgu31):
    """An elongated seed (aspect 1.5) across the slope on the glued layer at phase 0.5118 shifts
    in its seat at 21.4-21.7 deg (its speed rises into the band, then dies out) and starts to
    roll at about 33 deg: the coarse tilt's rise through the band ends at 34.6 deg. Every fine
    tilt started from 2 to 8 deg below the coarse reading met the shift in its fast approach,
    and the reading was nan (the diagnosis lost that seed's glued-layer response). The fine
    tilts now start lower until one runs slowly through the shift: the reading is the onset,
    above the shift and below the end of the coarse rise."""
    from dem.contact import ContactModel

    spec = with_effect(ModelSpec(longgu31, ContactModel(rolling="edem", force_velocity="half-step")),
                       "elongation", 1.5)
    _, rolling = onset_angles(spec, "seed", "layer", phase=0.5118)
    assert 21.7 < rolling < 34.6


def test_rebound_ratio_is_e_squared(spec, longgu31):
    e = longgu31.pair("seed", "steel").restitution
    out = battery.TESTS["rebound"].run(spec)
    assert list(out) == ["ratio_50mm", "ratio_200mm", "ratio_500mm"]
    for value in out.values():
        assert value == pytest.approx(e * e, rel=0.02)


@pytest.mark.parametrize("e", [None, 0.6])
def test_collision_reads_the_input_restitution(longgu31, e):
    m = longgu31 if e is None else longgu31.with_pair_value("seed", "seed", "restitution", e)
    assert drop.collision_restitution(ModelSpec(m)) == pytest.approx(m.pair("seed", "seed").restitution, rel=0.01)


def test_free_fall_in_vacuum_and_in_air(spec, longgu31):
    assert battery.TESTS["free_fall"].run(spec)["time_1m_s"] == pytest.approx(math.sqrt(2.0 / 9.81), rel=0.005)
    cd = 0.47
    in_air = drop.free_fall_time(with_effect(spec, "air_drag", cd), "seed", 1.0)
    r = 0.75e-3
    mass = longgu31.material("seed").density_kg_m3 * 4.0 / 3.0 * math.pi * r**3
    vt = math.sqrt(2.0 * mass * 9.81 / (Air(cd).density_kg_m3 * cd * math.pi * r * r))
    t_theory = vt / 9.81 * math.acosh(math.exp(9.81 * 1.0 / vt**2))  # x(t) = vt^2/g ln cosh(g t / vt)
    assert in_air == pytest.approx(t_theory, rel=0.005)
    assert in_air > 1.02 * math.sqrt(2.0 / 9.81)


def test_poured_density_is_a_random_packing_and_differs_by_seed(longgu31):
    # Frictional spheres pack at random between the loose limit, 0.536 as friction grows without
    # bound (Song, Wang & Makse, Nature 453, 629, 2008), and random close packing, 0.64 (Scott &
    # Kilgour 1969: 0.637), which frictionless ones reach. The cup's central region is about four
    # diameters wide: over four seeds the frictionless solid fraction scattered by 0.014 (sd,
    # results/dense-pour-2026-12-22/test_size.txt), so the four-seed mean (sd 0.007) is held to
    # 0.64 within 0.03, about four of its sds.
    from dem.contact import ContactModel

    rho_s = longgu31.material("seed").density_kg_m3
    frictionless = longgu31
    for pair in (("seed", "seed"), ("seed", "steel")):
        for parameter in ("static_friction", "rolling_friction"):
            frictionless = frictionless.with_pair_value(*pair, parameter, 0.0)
    model = ContactModel(force_velocity="half-step")
    fraction = lambda materials, seed, fill="random": discharge.bulk_density(
        ModelSpec(materials, model), n=400, cup_diameter_m=0.012, seed=seed, fill=fill) / rho_s
    card = [fraction(longgu31, seed) for seed in range(2)]
    assert all(0.536 < phi < 0.64 for phi in card), card
    assert card[0] != card[1] and fraction(longgu31, 0) == card[0]  # seeded, deterministic
    smooth = np.mean([fraction(frictionless, seed) for seed in range(4)])
    assert smooth == pytest.approx(0.64, abs=0.03) and smooth > max(card)
    # the lattice fill, which a held cup never lets topple, is no pour: a column of stacked
    # seeds, looser than any random packing (a square lattice 2.1 radii wide, its layers
    # closed up, holds pi/6 (2/2.1)^2 = 0.475)
    assert fraction(longgu31, 0, fill="lattice") < 0.5
    with pytest.raises(ValueError, match="unknown fill"):
        fraction(longgu31, 0, fill="hexagonal")


def test_discharge_is_within_a_factor_two_of_beverloo(spec, longgu31):
    d = 1.5e-3
    rho_b = 0.62 * longgu31.material("seed").density_kg_m3
    rates = discharge.discharge_rates(spec, (6.0, 9.0), n=600, container_diameter_m=0.020, window_s=(0.03, 0.07))
    for orifice_d, w in zip((6.0, 9.0), rates):
        w_beverloo = discharge.beverloo_rate_kg_s(rho_b, orifice_d * d, d) * 1e3
        assert 0.5 < w / w_beverloo < 2.0, f"{orifice_d} d: {w:.2f} g/s against Beverloo's {w_beverloo:.2f} g/s"
    assert rates[1] > 2.0 * rates[0]


def test_responses_are_named_and_declared(spec):
    keys = [k for k, _ in battery.battery_responses()]
    assert len(keys) == len(set(keys)) and keys[0] == "incline_steel.sliding_angle_deg"
    for key, r in battery.battery_responses():
        assert r.unit and r.sd_source and r.real_sd > 0 and math.isfinite(r.real_sd), key
    for entry in battery.CALIBRATION_TESTS:
        assert entry in battery.TESTS or entry in keys
    out = battery.run_battery(spec, ["collision", "free_fall"])
    assert list(out) == [k for k, _ in battery.battery_responses(["collision", "free_fall"])]
    assert out == battery.run_battery(spec, ["collision", "free_fall"])  # deterministic
    # the cluster and the stalk have their own particles and their own lab spread
    stalk = battery.run_battery(spec, ["collision"], component="stalk")
    assert stalk["collision.restitution"] == pytest.approx(spec.materials.pair("stalk", "stalk").restitution, rel=0.01)
    sd = dict(battery.battery_responses(["collision"], component="stalk"))["collision.restitution"].real_sd
    assert sd == pytest.approx((0.45 - 0.30) / battery.D2_TEN)


def test_bad_arguments_are_refused_clearly(spec):
    with pytest.raises(ValueError, match="size"):
        battery.run_battery(spec, ["free_fall"], size="huge")
    with pytest.raises(ValueError, match="component"):
        battery.run_battery(spec, ["free_fall"], component="husk")
    with pytest.raises(ValueError, match="runs for seed"):
        battery.run_battery(spec, ["bulk_density"], component="stalk")
    with pytest.raises(ValueError, match="unknown battery tests"):
        battery.run_battery(spec, ["incline"])
    with pytest.raises(ValueError, match="size"):
        battery.TESTS["collision"].run(spec, size="medium")
    assert [k.split(".")[0] for k, _ in battery.battery_responses(component="stalk")][-1] == "free_fall"


def test_the_cluster_battery_has_the_cluster_calibrations_pile_with_its_own_lab_spread():
    # the seed's three set-ups and flank responses are not the cluster's: one pile, read by the chord
    cluster = dict(battery.battery_responses(component="cluster"))
    piles = [k for k in cluster if k.startswith("angle_of_repose.")]
    assert piles == ["angle_of_repose.paper_angle_deg", "angle_of_repose.paper_cone_deg", "angle_of_repose.paper_toe_mm"]
    assert cluster["angle_of_repose.paper_angle_deg"].real_sd == 1.6  # rough by a cluster radius, not a seed's
    assert cluster["angle_of_repose.paper_toe_mm"].unit == "mm"
    assert "angle_of_repose.paper_angle_deg" in battery.CALIBRATION_TESTS  # the paper's cluster angle calibrates
    assert not any(k.startswith("angle_of_repose") for k, _ in battery.battery_responses(component="stalk"))


def test_the_paper_cluster_data_is_its_measured_angle_and_the_cluster_ranges():
    from app.gap import GapLab

    table = GapLab(component="cluster", tests=("incline_steel", "angle_of_repose")).paper_measured()
    angle = table[table.test == "angle_of_repose"]
    assert angle.response.tolist() == ["paper_angle_deg"] and angle.value.tolist() == [30.93]  # Results, AoR
    assert angle.sd.tolist() == [1.6] and set(table.component) == {"cluster"}
    ranges = table[table.test != "angle_of_repose"].set_index("response")
    # Table 3's cluster-cluster rolling friction 0.01-0.09 as data: midpoint, half width / 2
    assert ranges.loc["cluster-cluster.rolling_friction", "value"] == pytest.approx(0.05)
    assert ranges.loc["cluster-cluster.rolling_friction", "sd"] == pytest.approx(0.02)
    assert len(ranges) == 6


def test_the_cluster_pile_runs_and_spreads_out_of_its_cylinder(spec):
    out = battery.run_battery(spec, ["angle_of_repose"], size="small", component="cluster")
    assert list(out) == [k for k, _ in battery.battery_responses(["angle_of_repose"], component="cluster")]
    # 250 clusters from a 60 mm cylinder: a heap (not a layer, not a standing column) whose edge
    # lies beyond the cylinder wall; the chord may find it too low to read (NaN), never a wrong number
    assert 10.0 < out["angle_of_repose.paper_cone_deg"] < 60.0
    assert out["angle_of_repose.paper_toe_mm"] > 30.0
    chord = out["angle_of_repose.paper_angle_deg"]
    assert math.isnan(chord) or 0.0 < chord < 60.0


def test_every_response_says_what_its_rig_can_read():
    bounds = dict((k, r.bounds) for k, r in battery.battery_responses())
    assert bounds["incline_steel.sliding_angle_deg"] == (0.0, 90.0)  # the plane stops at vertical
    assert bounds["rebound.ratio_200mm"] == (0.0, 1.0) and bounds["collision.restitution"] == (0.0, 1.0)
    assert bounds["angle_of_repose.paper_cone_deg"] == (0.0, 90.0)
    assert all(lo < hi for lo, hi in bounds.values())


def test_each_response_names_the_pile_it_is_read_from():
    # the three angle-of-repose set-ups are three piles of one run; every other test one run or bed
    piles = {k: battery.reading_pile(k) for k, _ in battery.battery_responses()}
    aor = {p for k, p in piles.items() if k.startswith("angle_of_repose.")}
    assert aor == {f"angle_of_repose.{name}" for name, *_ in battery.AOR_SETUPS}
    assert piles["angle_of_repose.wide_cone_deg"] == piles["angle_of_repose.wide_angle_deg"] != \
        piles["angle_of_repose.paper_angle_deg"]
    assert {p for k, p in piles.items() if not k.startswith("angle_of_repose.")} == \
        {k.split(".")[0] for k in piles if not k.startswith("angle_of_repose.")}
    cluster = {battery.reading_pile(k) for k, _ in battery.battery_responses(component="cluster")}
    assert len(cluster) == len({k.split(".")[0] for k, _ in battery.battery_responses(component="cluster")})


def test_battery_simulator_runs_on_its_own_thread_count_and_restores_the_callers(monkeypatch):
    # twins run in worker processes through BatterySimulator.run: each must keep to one thread
    import numba

    from dem.rigs.twin import BatterySimulator
    seen = []
    monkeypatch.setattr(battery, "run_battery", lambda *a, **k: seen.append(numba.get_num_threads()) or {"x.y": 1.0})
    before = numba.get_num_threads()
    assert BatterySimulator(threads=1).run({}, {}, 0) == {"x.y": 1.0}
    assert seen == [1] and numba.get_num_threads() == before


def test_a_dear_battery_can_simulate_fewer_strengths_than_the_library():
    from app.gap import GapLab
    from dem.rigs.twin import DEFAULT_STRENGTHS

    lab = GapLab(component="cluster", effects=("cohesion", "air_drag"), strengths={"cohesion": (2.5e4, 6.25e4)})
    got = {c.name: c.strengths for c in lab.candidates()}
    assert got == {"cohesion": (2.5e4, 6.25e4), "air_drag": DEFAULT_STRENGTHS["air_drag"]}


def test_the_baseline_steps_are_a_quarter_of_the_measured_ranges():
    from dem.rigs.twin import PARAMETER_STEPS, component_parameters

    cluster = {p.name: p for p in component_parameters("cluster")}
    rolling = cluster["cluster-cluster.rolling_friction"]
    assert rolling.measured_range == (0.01, 0.09) and rolling.step == pytest.approx(0.02)  # Table 3
    assert cluster["cluster-steel.static_friction"].step == pytest.approx(0.25 * (0.79 - 0.46))  # Table 2
    # the seed's are its quarter ranges rounded down, which its stored surrogate runs were made with
    assert {p.name.split(".")[1]: p.step for p in component_parameters("seed")} == PARAMETER_STEPS
