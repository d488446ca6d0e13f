"""The first T_STOP seconds of the 13th surface pile of the mixture closure run (C 0.3075,
G 0.775, seed 1446155734) at a given dt_fraction, watching for energy the system creates.

Usage: fill_energy.py DT_FRACTION T_STOP OUT.json -- calibrate ...(the resume command)
At every neighbour rebuild: total energy E = kinetic (translation + rotation, free spheres and
clumps) + gravitational; a dissipative pour never gains energy except by releasing elastic
energy stored in overlaps, which is small. Records the largest rise of E above its running
minimum, the fastest particle and the fastest-spinning clump."""
import json, sys, time
import numpy as np
import dem.simulation as S
import dem.rigs.calibration as C

frac, t_stop, out = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
argv = sys.argv[sys.argv.index("--") + 1:]
acc = {"dt_fraction": frac, "t_stop": t_stop, "rise_J": 0.0, "rise_at_s": None, "vmax": 0.0, "vmax_at_s": None,
       "spin_max": 0.0, "spin_at_s": None, "events_over_4p5": 0, "E_min": None, "E_first": None, "rebuilds": 0}
T0 = time.perf_counter()

class Stop(Exception):
    pass

_rebuild = S.Simulation._rebuild
def rebuild(self):
    _rebuild(self)
    s, B = self.state, self.bodies
    free = s.body < 0
    g = 9.81
    e = 0.5 * float(np.sum(s.mass[free] * np.sum(s.v[free] ** 2, axis=1)))
    e += 0.5 * float(np.sum(s.moment[free] * np.sum(s.w[free] ** 2, axis=1)))
    e += g * float(np.sum(s.mass[free] * s.x[free, 2]))
    if B.n:
        e += B.kinetic_energy() + g * float(np.sum(B.mass * B.x[:, 2]))
        spin = np.linalg.norm(B.angular_velocity(), axis=1)
        k = int(np.argmax(spin))
        if spin[k] > acc["spin_max"]:
            acc["spin_max"], acc["spin_at_s"] = float(spin[k]), self.time
    acc["rebuilds"] += 1
    if acc["E_first"] is None:
        acc["E_first"] = acc["E_min"] = e
    acc["E_min"] = min(acc["E_min"], e)
    if e - acc["E_min"] > acc["rise_J"]:
        acc["rise_J"], acc["rise_at_s"] = e - acc["E_min"], self.time
    v = float(np.sqrt((s.v ** 2).sum(axis=1).max()))
    if v > 4.5:
        acc["events_over_4p5"] += 1
    if v > acc["vmax"]:
        acc["vmax"], acc["vmax_at_s"] = v, self.time
    if self.time >= t_stop:
        acc["dt_s"] = self.dt
        acc["t_rayleigh_s"] = self.t_rayleigh
        acc["t_critical_s"] = getattr(self, "t_critical", self.t_rayleigh)
        acc["steps"] = self.step_count
        raise Stop
S.Simulation._rebuild = rebuild

_pile = C.PileSimulator.pile
def pile(self, values, seed, dt_fraction=None):
    try:
        _pile(self, values, seed, dt_fraction=frac)
    except Stop:
        acc["wall_s"] = round(time.perf_counter() - T0, 1)
        json.dump(acc, open(out, "w"), indent=1)
        print(json.dumps(acc), flush=True)
        raise SystemExit(0)
C.PileSimulator.pile = pile
from app.cli import main
main(argv)
