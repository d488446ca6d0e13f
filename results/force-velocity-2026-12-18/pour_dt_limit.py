"""Largest stable timestep of the blind benchmark's failed viscoelastic twin's bulk-density pour
(results/bench-diagnose-seed1.json, failed_cases) against the viscoelastic strength A, for one
force velocity: a 5-step bisection of dt_fraction in [0.1, 0.4] per pour seed (0.4 is the
engine's cap; ">0.4" when 0.4 itself runs). Divergence is not monotone in dt near the edge, so a
bisection gives one stable fraction near it, not the edge itself.
Usage: NUMBA_NUM_THREADS=1 python pour_dt_limit.py predicted|half-step"""
import json
import sys
from pathlib import Path

from dem.contact import ContactModel
from dem.effects import ModelSpec, with_effect
from dem.materials import load_material_card
from dem.rigs.discharge import bulk_density
from dem.rigs.twin import apply_parameters

case = json.loads((Path(__file__).parents[1] / "bench-diagnose-seed1.json").read_text())["failed_cases"][0]["case"]
force_velocity = sys.argv[1]


def runs(a, frac, seed):
    spec = ModelSpec(apply_parameters(load_material_card(), case["theta"]), ContactModel(force_velocity=force_velocity))
    if a > 0:
        spec = with_effect(spec, "viscoelastic", a)
    try:
        bulk_density(spec, seed=seed, n=700, cup_diameter_m=0.014, dt_fraction=frac)
        return True
    except Exception as e:
        if "diverged" not in str(e):
            raise
        return False


for a in [0, 5e-6, 1e-5, 1.5e-5, 1.78e-5, 1.875e-5]:
    found = []
    for seed in (2004, 2005, 2006):
        if runs(a, 0.4, seed):
            found.append(">0.4")
            continue
        lo, hi = 0.1, 0.4
        for _ in range(5):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if runs(a, mid, seed) else (lo, mid)
        found.append(f"{lo:.3f}")
    print(force_velocity, f"A={a:.3g}", "seeds 2004-2006:", found, "| at 0.3:",
          ["runs" if runs(a, 0.3, s) else "diverges" for s in (2004, 2005, 2006)], flush=True)
