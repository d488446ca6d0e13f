"""Where a 3,000-seed calibration pile spends its steps, and what ending the lift once the
cylinder has cleared the pile would change.

One run per seed with the shipped protocol (fill 0.4 s, lift 50 mm at 0.05 m/s, rest until the
kinetic-energy ratio < 1e-4), with the card's rolling model, timestep, force velocity and fill. An observer every 0.01 s records the kinetic-energy ratio, and
copies the pile at the first moment the cylinder's bottom edge is above every particle and the
ratio is below 1e-4 (what `lift_until_clear=True` would stop at, to within one 0.01 s chunk).
Both piles are read with the same reader. Up to that moment the two protocols are the same
trajectory, so the difference is what the extra time does to the pile, seed by seed.

usage: python early_stop.py CARD SEED [SEED ...]   (prints one JSON line per seed)
"""
import json
import sys

from dem.contact import ContactModel
from dem.materials import load_card_table, load_material_card
from dem.measure import measure_pile_angle
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest


def main(card, seeds):
    table = load_card_table(card)
    calib = table.get("calibration", {})
    dt_fraction = float(calib.get("dt_fraction", 0.1))
    force_velocity = calib.get("force_velocity", "predicted")
    materials = load_material_card(card, "calibrated")
    radius = float(table["shape"]["seed"]["model_radius_m"]["value"])
    geometry = LiftingCylinderGeometry(fill_packing=calib.get("geometry", {}).get("fill_packing", "lattice"))
    for seed in seeds:
        test = LiftingCylinderTest(materials, ContactModel(rolling=calib.get("rolling", "edem"),
                                                           force_velocity=force_velocity),
                                   n_particles=3000, seed=seed, radius_m=radius, dt_fraction=dt_fraction, geometry=geometry)
        sim = test.sim
        every = max(1, int(0.01 / sim.dt))
        trace, early = [], {}

        def observe(step, state):
            t = sim.time
            ratio = test.kinetic_energy_ratio()
            top = float((state.x[:, 2] + state.radius).max())
            clear = test.phase == "lift" and float(sim.walls.geom[1, 2]) > top
            trace.append((round(t, 4), test.phase, ratio, top))
            if clear and "clear_s" not in early:
                early["clear_s"] = t
            if "clear_s" in early and ratio < test.geometry.settle_ke_ratio and "x" not in early:
                early.update(stop_s=t, step=sim.step_count, x=state.x.copy(), r=state.radius.copy())

        result = test.run(observer=observe, observe_every=every)
        out = {"seed": seed, "steps": result.steps, "sim_time_s": result.sim_time_s,
               "phase_end_times_s": result.phase_end_times_s, "wall_time_s": result.wall_time_s,
               "angle_deg": result.angle_of_repose_deg, "chord_deg": result.chord_angle_deg,
               "height_mm": 1e3 * result.pile_height_m}
        if "x" in early:
            pile = measure_pile_angle(early["x"], early["r"], bin_m=test.particle_diameter_m, n_sides=test.n_sides)
            out |= {"clear_s": early["clear_s"], "early_stop_s": early["stop_s"], "early_steps": early["step"],
                    "early_angle_deg": pile.angle_deg, "early_chord_deg": pile.chord_angle_deg,
                    "early_height_mm": 1e3 * pile.height_m}
        out["fill_ratio_trace"] = [(t, r) for t, ph, r, _ in trace if ph == "fill"][::5]
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], [int(s) for s in sys.argv[2:]])
