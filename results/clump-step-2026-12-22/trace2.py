"""As trace.py, but at every rebuild with a particle faster than free fall from the fill top
(4.2 m/s), log which particle: free sphere or clump, its body's v, omega, inertia, template."""
import json, sys, time
import numpy as np
import dem.simulation as S

log = open(sys.argv[1], "w")
_rebuild = S.Simulation._rebuild
T0 = time.perf_counter()

def rebuild(self):
    _rebuild(self)
    s = self.state
    v2 = (s.v ** 2).sum(axis=1)
    k = int(np.argmax(v2))
    if v2[k] < 4.2 ** 2:
        return
    rec = {"wall": round(time.perf_counter() - T0, 2), "t": round(self.time, 5), "id": int(s.ids[k]), "row_z": round(float(s.x[k, 2]), 4),
           "v": s.v[k].round(3).tolist(), "r_mm": round(float(s.radius[k]) * 1e3, 3), "material": int(s.material[k]), "body": int(s.body[k]),
           "n_fast": int((v2 > 4.2 ** 2).sum()), "top_z": round(float(s.x[:, 2].max()), 4)}
    b = int(s.body[k])
    if b >= 0:
        B = self.bodies
        w = B.angular_velocity()[b]
        rec.update(body_v=B.v[b].round(3).tolist(), body_w=w.round(1).tolist(), inertia=B.inertia[b].tolist(), mass=float(B.mass[b]),
                   template=int(B.template[b]), spheres=int((s.body == b).sum()), ke_trans=0.5 * B.mass[b] * float(B.v[b] @ B.v[b]),
                   ke_rot=0.5 * float(np.sum(B.inertia[b] * (np.linalg.norm(w) ** 0))) )
    log.write(json.dumps(rec) + "\n")
    log.flush()

S.Simulation._rebuild = rebuild
from app.cli import main
sys.exit(main(sys.argv[2:]))
