"""Step-by-step record of clump 39 (a 24-sphere stalk) around its blow-up at t = 0.2328 s."""
import json, sys
import numpy as np
import dem.simulation as S

log = open(sys.argv[1], "w")
BODY, T_A, T_B = 39, 0.2315, 0.23295
_step = S.Simulation._step

def step(self):
    _step(self)
    if not (T_A <= self.time <= T_B) or self.bodies.n <= BODY:
        if self.time > T_B + 0.001:
            log.close(); sys.exit(0)
        return
    s, B = self.state, self.bodies
    rows = np.flatnonzero(s.body == BODY)
    w = B.angular_velocity()[BODY]
    wl = self.walls
    log.write(json.dumps({
        "step": self.step_count, "t": self.time, "w": w.tolist(), "L": B.L[BODY].tolist(), "v": B.v[BODY].tolist(),
        "torque": B.t[BODY].tolist(), "force": B.f[BODY].tolist(), "x": B.x[BODY].tolist(), "q": B.q[BODY].tolist(),
        "zmin_gap_mm": float((s.x[rows, 2] - s.radius[rows]).min() * 1e3),
        "sphere_f": np.abs(s.f[rows]).max(axis=0).tolist(), "sphere_t": np.abs(s.t[rows]).max(axis=0).tolist(),
        "ids": s.ids[rows].tolist() if self.step_count % 50 == 0 else None}) + "\n")

S.Simulation._step = step
from app.cli import main
sys.exit(main(sys.argv[2:]))
