"""Piles of clusters, of stalks and of the three-component mixture form on the lifting-cylinder
rig through each component's calibration set-up (small and quick: fifty to a hundred clumps)."""
import math

import numpy as np
import pytest

from dem.rigs.calibration import load_calibration_config

QUICK = {"fill_time_s": 0.25, "lift_speed_m_s": 0.05, "lift_height_m": 0.0, "rest_max_s": 0.3}  # lift: just clear the fill
CASES = {"cluster": (100, {"cylinder_inner_diameter_m": 0.07, "cylinder_height_m": 0.16, "fill_top_m": 0.15}),
         "stalk": (50, {"cylinder_inner_diameter_m": 0.08, "cylinder_height_m": 0.16, "fill_top_m": 0.15}),
         "mixture": (300, {"cylinder_inner_diameter_m": 0.08, "cylinder_height_m": 0.16, "fill_top_m": 0.15})}


def poured_pile(component):
    n, geometry = CASES[component]
    cfg = load_calibration_config(component, overrides={
        "calibration": {"n_particles": n, "target": 30.0}, "geometry": QUICK | geometry})
    values = {r.name: 0.5 * (r.low + r.high) for r in cfg.factors.itertuples()}
    result = cfg.simulator.pile(values, seed=3)
    pour = cfg.simulator.pour(3)  # the same draw the pile was poured from
    x, r = result.positions_m, result.radii_m
    assert len(x) == sum(len(pour.templates[k].radii_m) for k in pour.keys)  # every sphere is in the pile
    assert np.all(x[:, 2] - r > -0.1 * r.min())  # on the plate, none through it
    assert result.final_kinetic_energy_j < 1e-5  # at rest
    return result, pour


def test_a_cluster_pile_forms_and_its_angles_are_reported(one_thread):
    # a hundred clusters make a heap about 2.4 sizes high: too low for the flank's four bins or
    # the chord's floor (they report nan), read by the cone cross-check; the 1,000-cluster piles
    # of the cluster calibration are read by the chord (README). The heap's width is one draw of
    # a chaotic pour. Changes of the engine at the level of rounding moved its toe from 2.50
    # sizes to 2.25 (2026-12-18: the tangential damping computed from the normal one) and to 1.75
    # (that, and the rebuilds a moving wall now triggers, which re-sort the sums), and its height
    # from 2.46 to 2.43 and 2.35 sizes. So a mound is asked for: stacked at least two high, with a
    # flank at least one size out. Not a width.
    result, _ = poured_pile("cluster")
    d = result.pile.bin_m  # the volume-equivalent diameter the pile is read on
    assert result.pile_height_m > 2.0 * d and result.toe_radius_m > d  # a mound: above the toe height, with a toe
    assert 0.0 < result.cone_angle_deg < 90.0
    read = [a for a in result.angles_by_side_deg + [result.chord_angle_deg] if math.isfinite(a)]
    assert all(0.0 < a < 60.0 for a in read)


@pytest.mark.parametrize("component", ["stalk", "mixture"])
def test_stalk_and_mixture_pours_come_to_rest_on_the_plate(component, one_thread):
    # fifty stalks lifted from an 80 mm cylinder spread into one layer, and 300 particles of
    # the mixture into a low mound: they settle, whole, but are too low to read (reported as nan)
    result, pour = poured_pile(component)
    if component == "mixture":
        assert {k.split("/")[0] for k in pour.keys} == {"seed", "cluster", "stalk"}
        # every sphere carries its material's name (what a viewer colours a snapshot by)
        per_particle = [k.split("/")[0] for k in pour.keys for _ in pour.templates[k].radii_m]
        assert sorted(result.sphere_materials) == sorted(per_particle)
    assert len(result.angles_by_side_deg) == 8 and math.isfinite(result.pile_height_m)
