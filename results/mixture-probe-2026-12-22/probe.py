"""What one pile of the default mixture calibration (assets/calibration/mixture.toml: 2,000
particles, 90% seeds, 5% clusters, 5% stalks, an 80 mm cylinder) would cost: its spheres, its
timestep and steps, and the wall time of 2,000 steps of its fill on one thread, with the lattice
fill the config names and with the random fill.

usage: python probe.py   (prints one JSON line per fill)
"""
import json
import math
import time
from dataclasses import replace

from dem.rigs.calibration import load_calibration_config
from dem.rigs.lifting_cylinder import LiftingCylinderTest
from dem.simulation import threads_for

cfg = load_calibration_config("mixture", overrides={"calibration": {"target": {"value": 27.0, "source": "probe"}}})
sim0 = cfg.simulator
centre = {r.name: 0.5 * (r.low + r.high) for r in cfg.factors.itertuples()}  # the design centre
for packing in ("lattice", "random"):
    sim = replace(sim0, geometry=replace(sim0.geometry, fill_packing=packing))
    g = sim.geometry
    t0 = time.perf_counter()
    test = LiftingCylinderTest(sim.materials(centre), sim.contact_model(), n_particles=sim.n_particles, seed=1,
                               component="seed", radius_m=None, geometry=g, pour=sim.pour(1),
                               dt_fraction=sim.dt_fraction)
    setup = time.perf_counter() - t0
    s = test.sim.state
    with threads_for(1):
        test.sim.run(200)  # compile and warm
        t0 = time.perf_counter()
        test.sim.run(2000)
        per_step = (time.perf_counter() - t0) / 2000
    lift_s = max(g.lift_height_m, float((s.x[:, 2] + s.radius).max()) + 0.002) / g.lift_speed_m_s
    protocol_s = g.fill_time_s + lift_s + g.rest_max_s  # the longest a pile can take
    steps = protocol_s / test.sim.dt
    print(json.dumps({"fill": packing, "particles": len(test.pour.keys), "spheres": int(len(s.radius)),
                      "fill_top_of_particles_m": float((s.x[:, 2] + s.radius).max()), "dt_s": test.sim.dt,
                      "setup_s": setup, "wall_per_step_s": per_step, "protocol_s_at_most": protocol_s,
                      "steps_at_most": steps, "pile_wall_at_most_min": steps * per_step / 60}), flush=True)
