"""Why soft clusters (cluster G x 0.1) stood as 56-deg columns in 2 of 3 battery piles
(results/diagnose-paper-cluster-2026-12-22/store-runs.txt): the cluster battery's pile rerun at
its seed with each phase's end time and kinetic-energy ratio, read as the battery reads it, then
run on for more settling time and read again at each mark.

usage: NUMBA_NUM_THREADS=1 PYTHONPATH=. python rest_longer.py FACTOR SEED [EXTRA_S ...]"""
import json
import sys

from dem.rigs.calibration import load_calibration_config
from dem.measure import measure_pile_angle
from dem.rigs.lifting_cylinder import LiftingCylinderTest
from dem.rigs.twin import BatterySimulator, component_parameters

factor, seed = float(sys.argv[1]), int(sys.argv[2])
extra = [float(s) for s in sys.argv[3:]] or [0.5, 1.0, 2.0]
sim_b = BatterySimulator("cluster", ("angle_of_repose",), "real")
theta = {p.name: p.nominal for p in component_parameters("cluster")}
spec = sim_b.spec(theta, {"soft_clusters": factor} if factor != 1.0 else {})
cfg = load_calibration_config("cluster", overrides={"geometry": {"lift_until_clear": True, "fill_until_settled": True}})
rig = cfg.simulator
test = LiftingCylinderTest(spec.materials, spec.model, seed=seed, geometry=rig.geometry, pour=rig.pour(seed),
                           dt_fraction=spec.dt_fraction(rig.dt_fraction), air=spec.air)
res = test.run()
out = {"factor": factor, "seed": seed, "dt_s": res.dt_s, "phase_end_times_s": res.phase_end_times_s,
       "ke_ratio_at_read": test.kinetic_energy_ratio(), "settle_ke_ratio": rig.geometry.settle_ke_ratio,
       "rest_max_s": rig.geometry.rest_max_s, "reads": []}
p = res.pile
out["reads"].append({"t_s": res.sim_time_s, "chord_deg": p.chord_angle_deg, "cone_deg": p.cone_angle_deg,
                     "height_mm": p.height_m * 1e3, "toe_mm": p.toe_radius_m * 1e3})
print(json.dumps(out), flush=True)
sim, done = test.sim, 0.0
for t in extra:
    sim.run(int(round((t - done) / sim.dt)))
    done = t
    s = sim.state
    on = s.x[:, 2] > -s.radius
    p = measure_pile_angle(s.x[on], s.radius[on], bin_m=test.particle_diameter_m, n_sides=test.n_sides)
    print(json.dumps({"t_s": sim.time, "after_read_s": t, "ke_ratio": test.kinetic_energy_ratio(),
                      "chord_deg": p.chord_angle_deg, "cone_deg": p.cone_angle_deg, "height_mm": p.height_m * 1e3,
                      "toe_mm": p.toe_radius_m * 1e3}), flush=True)
