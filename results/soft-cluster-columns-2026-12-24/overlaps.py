"""The cluster battery's pile (as rest_longer.py builds it) at a soft-cluster factor and seed:
its reading, then the overlaps of the spheres of different clusters in the final pile (delta
over the smaller sphere radius: mean, median, 95th percentile, largest) and the contacts a
cluster has with other clusters. A tenth of the modulus lets lobes sink about 10^(2/3) = 4.6x
deeper into each other (Hertz: delta ~ (F / E*)^(2/3)), which could lock clusters together.

usage: NUMBA_NUM_THREADS=1 PYTHONPATH=. python overlaps.py FACTOR SEED"""
import json
import sys

import numpy as np
from scipy.spatial import cKDTree

from dem.rigs.calibration import load_calibration_config
from dem.rigs.lifting_cylinder import LiftingCylinderTest
from dem.rigs.twin import BatterySimulator, component_parameters

factor, seed = float(sys.argv[1]), int(sys.argv[2])
theta = {p.name: p.nominal for p in component_parameters("cluster")}
spec = BatterySimulator("cluster", ("angle_of_repose",), "real").spec(
    theta, {"soft_clusters": factor} if factor != 1.0 else {})
rig = load_calibration_config("cluster", overrides={"geometry": {"lift_until_clear": True,
                                                                 "fill_until_settled": True}}).simulator
test = LiftingCylinderTest(spec.materials, spec.model, seed=seed, geometry=rig.geometry, pour=rig.pour(seed),
                           dt_fraction=spec.dt_fraction(rig.dt_fraction), air=spec.air)
res = test.run()
s = test.sim.state
# a free sphere (body -1) is a body of its own
body = np.where(s.body >= 0, s.body, s.body.max() + 1 + np.arange(len(s.body)))
pairs = cKDTree(s.x).query_pairs(2.0 * float(s.radius.max()), output_type="ndarray")
i, j = pairs[:, 0], pairs[:, 1]
other = body[i] != body[j]
i, j = i[other], j[other]
d = np.linalg.norm(s.x[i] - s.x[j], axis=1)
delta = s.radius[i] + s.radius[j] - d
touch = delta > 0
ratio = delta[touch] / np.minimum(s.radius[i], s.radius[j])[touch]
bodies = np.unique(body)
contacts = np.bincount(np.r_[body[i][touch], body[j][touch]], minlength=int(bodies.max()) + 1)[bodies]
print(json.dumps({"factor": factor, "seed": seed, "dt_s": res.dt_s, "chord_deg": res.pile.chord_angle_deg,
                  "cone_deg": res.pile.cone_angle_deg, "height_mm": res.pile.height_m * 1e3,
                  "sphere_contacts": int(touch.sum()), "overlap_over_r_mean": float(ratio.mean()),
                  "overlap_over_r_median": float(np.median(ratio)),
                  "overlap_over_r_p95": float(np.percentile(ratio, 95)), "overlap_over_r_max": float(ratio.max()),
                  "cluster_contacts_mean": float(contacts.mean()), "clusters": int(len(bodies))}))
