"""Hash a run's end state: the same engine arithmetic gives the same digest."""
import hashlib
import sys

import numpy as np

from app.commands.pile import seed_radius_m
from dem.bench import dense_pile
from dem.contact import ContactModel
from dem.materials import DEFAULT_MATERIAL_CARD, load_material_card
from dem.simulation import Simulation, set_threads
from dem.walls import Cylinder

set_threads(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
mats = load_material_card()
for rolling in ("edem", "edem-hold", "relative", "epsd"):
    state, walls = dense_pile(mats, 2000, seed_radius_m(DEFAULT_MATERIAL_CARD))
    r = seed_radius_m(DEFAULT_MATERIAL_CARD)
    tube = Cylinder(base=[0.006, 0.006, 0.0], axis=[0, 0, 1], radius=0.005, length=0.02,
                    velocity=[0, 0, 0.05]) if rolling == "relative" else None
    sim = Simulation(state, mats, ContactModel(rolling=rolling), walls=walls + ([tube] if tube else []))
    sim.run(1500)
    h = hashlib.sha256()
    for a in (sim.state.ids, sim.state.x, sim.state.v, sim.state.w, sim.nlist.hist, sim.wall_hist):
        h.update(np.ascontiguousarray(a).tobytes())
    print(rolling, sim.nlist.builds, h.hexdigest()[:16])
