"""Does the calibration's pile stop moving? A 3,000-seed pile at a calibrated card's values, run
with the shipped fill and lift and then left to rest for REST seconds with no early stop; every
0.05 s the kinetic-energy ratio (the rig's settle measure: kinetic energy over the energy to lift
every seed one diameter) and the pile's readings are printed, one JSON line each.

With ROLLING_AT_REST (optional), the rolling model is switched to it at the first reading after
the rest begins: the pile built by one model, left to rest under another.

usage: python creep_trace.py CARD SEED ROLLING DT_FRACTION REST_S [ROLLING_AT_REST]
"""
import json
import sys
from dataclasses import replace

from dem.contact import ContactModel
from dem.materials import load_card_table, load_material_card
from dem.measure import measure_pile_angle
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest


def main(card, seed, rolling, dt_fraction, rest_s, rolling_at_rest=None):
    table = load_card_table(card)
    calib = table.get("calibration", {})
    geometry = LiftingCylinderGeometry(**calib.get("geometry", {}))
    geometry = replace(geometry, rest_max_s=rest_s, settle_ke_ratio=0.0)  # never stop early
    test = LiftingCylinderTest(load_material_card(card, "calibrated"),
                               ContactModel(rolling=rolling, force_velocity=calib.get("force_velocity", "predicted")),
                               n_particles=3000, seed=seed, dt_fraction=dt_fraction, geometry=geometry,
                               radius_m=float(table["shape"]["seed"]["model_radius_m"]["value"]))
    sim = test.sim

    def observe(step, state):
        if test.phase != "rest" and sim.time < 0.75:
            return
        if rolling_at_rest and test.phase == "rest" and sim.model.rolling != rolling_at_rest:
            sim.model = replace(sim.model, rolling=rolling_at_rest)  # read by the kernels every step
            print(json.dumps({"t_s": round(sim.time, 4), "rolling_from_now": rolling_at_rest}), flush=True)
        pile = measure_pile_angle(state.x, state.radius, bin_m=test.particle_diameter_m, n_sides=test.n_sides)
        print(json.dumps({"t_s": round(sim.time, 4), "phase": test.phase, "ke_ratio": test.kinetic_energy_ratio(),
                          "angle_deg": pile.angle_deg, "chord_deg": pile.chord_angle_deg,
                          "height_mm": 1e3 * pile.height_m, "toe_mm": 1e3 * pile.toe_radius_m}), flush=True)

    result = test.run(observer=observe, observe_every=max(1, int(round(0.05 / sim.dt))))
    print(json.dumps({"final": True, "steps": result.steps, "wall_time_s": result.wall_time_s,
                      "angle_deg": result.angle_of_repose_deg, "chord_deg": result.chord_angle_deg}), flush=True)


if __name__ == "__main__":
    a = sys.argv[1:]
    main(a[0], int(a[1]), a[2], float(a[3]), float(a[4]), a[5] if len(a) > 5 else None)
