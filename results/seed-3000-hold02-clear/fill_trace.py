"""How long the random fill of a 3,000-seed calibration pile takes to come to rest: the
kinetic-energy ratio (over lifting every seed one diameter) and the highest seed top every
0.01 s of the fill phase, under the card's protocol (CardProtocol).

usage: python fill_trace.py CARD SEED [SEED ...]   (one JSON line per seed)
"""
import json
import sys

from dem.materials import load_card_table, load_material_card
from dem.rigs.card_protocol import CardProtocol
from dem.rigs.lifting_cylinder import LiftingCylinderTest


def main(card, seeds):
    protocol = CardProtocol.of_path(card)
    materials = load_material_card(card, "calibrated")
    radius = float(load_card_table(card)["shape"]["seed"]["model_radius_m"]["value"])
    for seed in seeds:
        test = LiftingCylinderTest(materials, protocol.contact_model(), n_particles=3000, seed=seed, radius_m=radius,
                                   dt_fraction=protocol.dt_fraction, geometry=protocol.geometry)
        sim, chunk = test.sim, max(1, int(round(0.01 / test.sim.dt)))
        trace = []
        while sim.time < protocol.geometry.fill_time_s - 0.5 * sim.dt:
            sim.run(chunk)
            s = sim.state
            trace.append((round(sim.time, 3), test.kinetic_energy_ratio(), float((s.x[:, 2] + s.radius).max())))
        print(json.dumps({"seed": seed, "dt_s": sim.dt, "trace": trace}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], [int(s) for s in sys.argv[2:]])
