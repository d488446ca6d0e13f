"""Realized restitution of a seed hitting the steel plate head-on, relative error against the
input e, for both force velocities, at 0.02-0.3 Rayleigh times and 0.5 / 3 m/s.
Usage: NUMBA_NUM_THREADS=1 python restitution_vs_dt.py"""
from dem.contact import FORCE_VELOCITIES, ContactModel
from dem.materials import load_material_card
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane

R = 0.75e-3
card = load_material_card()
for force_velocity in FORCE_VELOCITIES:
    for e in (0.3, 0.45, 0.8):
        mats = card.with_pair_value("seed", "steel", "restitution", e)
        row = []
        for frac in (0.02, 0.1, 0.2, 0.3):
            for v0 in (0.5, 3.0):
                st = spheres([[0, 0, R + 1e-6]], R, 1200.0, mats.index("seed"), v=[[0, 0, -v0]])
                sim = Simulation(st, mats, ContactModel(rolling="off", force_velocity=force_velocity),
                                 walls=[Plane([0, 0, 0], [0, 0, 1])], gravity=(0, 0, 0), dt_fraction=frac)
                started = False
                while True:
                    sim.step()
                    if R - sim.state.x[0, 2] > 0:
                        started = True
                    elif started:
                        break
                row.append(f"{frac}/{v0}: {sim.state.v[0, 2] / v0 / e - 1:+.2%}")
        print(f"{force_velocity:9s} e={e}", "  ".join(row), flush=True)
