"""Incline rig: does a particle resting on a tilted steel plate stay, slide or roll?

The plate stays horizontal and gravity tilts by the incline angle (the same mechanics, no
moving geometry). The particle first settles under the normal component of gravity; the
downslope component is then ramped in slowly (no dynamic overshoot of the tangential spring)
and held; the result is how far the particle travelled downslope during the hold.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.clumps import clump_state
from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.simulation import Simulation
from dem.state import spheres
from dem.walls import Plane

G = 9.81


@dataclass(frozen=True)
class InclineResult:
    angle_deg: float
    downslope_travel_m: float   # during the hold
    rotation_rad: float         # during the hold, about the cross-slope axis
    radius_m: float

    @property
    def moved(self) -> bool:
        """True when the particle travelled more than 5% of its radius during the hold."""
        return self.downslope_travel_m > 0.05 * self.radius_m


def incline_hold(materials: MaterialSet, model: ContactModel, angle_deg: float, component: str = "seed",
                 radius_m: float = 0.75e-3, wall: str = "steel", rotation_locked: bool = False,
                 settle_s: float = 0.02, ramp_s: float = 0.05, hold_s: float = 0.1,
                 dt_fraction: float = 0.1, template=None) -> InclineResult:
    """`template` (a shapes.ParticleTemplate) puts a rigid clump on the plate instead of a
    sphere, its body x axis (the long axis of a stalk) pointing downslope."""
    if not (0.0 <= angle_deg < 90.0):
        raise ValueError(f"incline angle {angle_deg} deg must lie in [0, 90)")
    theta = math.radians(angle_deg)
    normal = -G * math.cos(theta)
    bodies = None
    if template is None:
        mat = materials.material(component)
        st = spheres([[0.0, 0.0, radius_m]], radius_m, mat.density_kg_m3, materials.index(component))
        st.locked[:] = 1 if rotation_locked else 0
    else:
        lowest = float(np.max(template.radii_m - template.centres_m[:, 2]))
        st, bodies = clump_state([template], [0], [[0.0, 0.0, lowest]], [[1.0, 0.0, 0.0, 0.0]],
                                 materials.index(component))
        radius_m = float(np.max(template.radii_m))
    sim = Simulation(st, materials, model, walls=[Plane([0, 0, 0], [0, 0, 1], material=wall)],
                     gravity=(0.0, 0.0, normal), dt_fraction=dt_fraction, bodies=bodies)
    position = (lambda: sim.bodies.x[0, 0]) if bodies is not None else (lambda: sim.state.x[0, 0])
    spin = (lambda: sim.bodies.angular_velocity()[0, 1]) if bodies is not None else (lambda: sim.state.w[0, 1])
    sim.run(int(settle_s / sim.dt))
    n_ramp = max(1, int(ramp_s / sim.dt))
    for k in range(n_ramp):
        sim.gravity[0] = G * math.sin(theta) * (k + 1) / n_ramp
        sim.step()
    x0 = position()
    rot = 0.0
    for _ in range(int(hold_s / sim.dt)):
        sim.step()
        rot += spin() * sim.dt
    return InclineResult(angle_deg, float(position() - x0), float(rot), radius_m)


def onset_angle(materials: MaterialSet, model: ContactModel, lo_deg: float, hi_deg: float,
                tol_deg: float = 0.1, **rig) -> float:
    """Bisection for the smallest angle at which the particle moves (lo holds, hi moves)."""
    if incline_hold(materials, model, lo_deg, **rig).moved or not incline_hold(materials, model, hi_deg, **rig).moved:
        raise ValueError(f"the onset is not bracketed by [{lo_deg}, {hi_deg}] deg")
    while hi_deg - lo_deg > tol_deg:
        mid = 0.5 * (lo_deg + hi_deg)
        if incline_hold(materials, model, mid, **rig).moved:
            hi_deg = mid
        else:
            lo_deg = mid
    return 0.5 * (lo_deg + hi_deg)
