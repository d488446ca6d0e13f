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


# ------------------------------------------------------------------------------------------
# Continuous tilt (the lab's procedure: the plate is raised slowly until the sample moves)
# ------------------------------------------------------------------------------------------
TILT_RATE_DEG_S = 120.0  # the coarse tilt and the approach of the fine one (see tilt_onset)
FINE_RATE_DEG_S = 10.0   # the fine tilt through the onset
FINE_MARGIN_DEG = 2.0    # the fine tilt starts this far below the coarse reading
MAX_TILT_DEG = 90.0     # the plate's end stop: a sample still held there reads 90 deg
LONG_CHAIN_SPHERES = 4  # a chain of this many spheres or more (a stalk) is glued as parallel chains
ONSET_SPEEDS = (0.01, 0.04)  # the rise read, as fractions of sqrt(g r) (see tilt_onset)


def tilt_onset(build, size_m: float = 0.75e-3, rate_deg_s: float = TILT_RATE_DEG_S,
               fine_rate_deg_s: float = FINE_RATE_DEG_S, margin_deg: float = FINE_MARGIN_DEG,
               max_deg: float = MAX_TILT_DEG, settle_s: float = 0.01, speeds=ONSET_SPEEDS) -> float:
    """The incline angle (deg) at which a sample starts to move, read in a coarse and a fine
    continuous tilt (the lab raises its plate slowly until the sample moves).

    `build()` returns a fresh (sim, downslope_speed, speed) with the sample on its level plate;
    gravity then turns about the y axis (downslope is +x). The coarse tilt runs at `rate_deg_s`
    from level; the fine one on a fresh build at `rate_deg_s` up to `margin_deg` below the
    coarse reading and at `fine_rate_deg_s` from there. Past the onset the net downslope force
    grows from zero in proportion to the further tilt, so the speed rises as
    v = c + A (theta - theta0)^2; a tilt reads theta0, the vertex of the parabola fitted to
    v(theta) while v rises through the band speeds x sqrt(g size_m) (0.9 to 3.4 mm/s for a
    seed). Nothing reaches the band before the onset: the EDEM rolling limiter lets a held
    sphere creep at ~2.5 g sin(theta) dt (3e-4 m/s at 35 deg and 30 % of the Rayleigh time), the
    type-A torque chatters at ~3e-5 m/s, and the type-C rolling spring winds up at a speed
    proportional to the tilt rate (~2 mm/s for a cluster at 120 deg/s: what the fine tilt is
    for); a threshold crossing alone would read late by sqrt(2 v w / g'). The fine tilt reads a
    sphere's onset on steel within 0.005 deg of atan(mu) and its escape from a frictionless
    glued hollow within 0.25 deg of the geometry's (a probe climbing out is not a probe on a
    plane: its rise is parabolic only at the start). A sample that has not moved by `max_deg`
    (cohesion can hold a seed on a vertical plate) reads `max_deg`, as the lab's end stop would.
    A sample may also shift in its seat before its onset: a brief rise into the band that dies
    out (an elongated seed rocking on the glued layer at 21 deg, its onset at 33). The coarse
    tilt passes over it; a fine tilt whose fast approach meets it stops, and the next one starts
    `margin_deg` lower, down to level if need be, so the fine part runs slowly through it.
    nan only when no fine tilt, from level included, sees the onset the coarse one saw."""
    if not (0 < fine_rate_deg_s <= rate_deg_s <= 360 and size_m > 0 and 0 < max_deg <= 90 and margin_deg > 0):
        raise ValueError("tilt rates must satisfy 0 < fine <= coarse <= 360 deg/s, the sample size be > 0, max angle "
                         "lie in (0, 90] deg and the margin be > 0")
    coarse = _tilt(build, size_m, rate_deg_s, rate_deg_s, max_deg, max_deg, settle_s, speeds)
    if math.isnan(coarse):
        return float(max_deg)
    if not math.isfinite(coarse):
        return float("nan")
    start = coarse
    while True:  # each failed fine tilt starts margin_deg lower; the one from level is the last
        start = max(0.0, start - margin_deg)
        fine = _tilt(build, size_m, rate_deg_s, fine_rate_deg_s, start, max_deg, settle_s, speeds)
        if not math.isnan(fine) or start == 0.0:
            return fine if math.isnan(fine) else max(0.0, fine)  # rolling on a level plate reads 0


def _tilt(build, size_m, rate_deg_s, fine_rate_deg_s, fine_from_deg, max_deg, settle_s, speeds) -> float:
    """One tilt: fast to `fine_from_deg`, then at the fine rate; the vertex of the rise. nan
    when it moved already before the fine part (start it lower) or not at all."""
    sim, downslope_speed, speed = build()
    g = float(np.linalg.norm(sim.gravity))
    v_lo, v_hi = (f * math.sqrt(g * size_m) for f in speeds)
    sim.gravity[:] = (0.0, 0.0, -g)
    sim.run(max(1, int(settle_s / sim.dt)))
    quiet, block = 0, max(1, int(0.001 / sim.dt))
    while quiet < 5 and sim.time < 0.5:  # the sample at rest: below 1 % of the band for 5 ms
        sim.run(block)
        quiet = quiet + 1 if speed() < 0.01 * v_lo else 0
    fast, slow = math.radians(rate_deg_s) * sim.dt, math.radians(fine_rate_deg_s) * sim.dt
    theta, switch, limit = 0.0, math.radians(fine_from_deg), math.radians(max_deg)
    rise: list[tuple[float, float]] = []
    while theta < limit:
        theta += fast if theta < switch else slow
        sim.gravity[0] = g * math.sin(theta)
        sim.gravity[2] = -g * math.cos(theta)
        sim.step()
        v = downslope_speed()
        if v < v_lo:
            rise.clear()  # not (yet) the rise: a dip below the band restarts it
            continue
        if theta < switch and fine_from_deg < max_deg:
            return float("nan")  # moving before the fine part
        rise.append((theta, v))
        if v >= v_hi:
            return math.degrees(_vertex(rise))
    return float("nan")


def _vertex(rise) -> float:
    """Vertex of the least-squares parabola through (theta, v); the first sample's angle when
    the samples are too few or do not curve upwards."""
    th = np.array([p[0] for p in rise])
    v = np.array([p[1] for p in rise])
    if len(th) >= 4:
        p2, p1, _ = np.polyfit(th - th[0], v, 2)
        if p2 > 0:
            vertex = th[0] - p1 / (2.0 * p2)
            if th[0] - math.radians(5.0) <= vertex <= th[-1]:
                return float(vertex)
    return float(th[0])


def hex_layer(radius_m: float, extent_m: float, yaw_rad: float = 0.0) -> np.ndarray:
    """Centres of a close-packed monolayer of touching spheres on the plate z = 0 (centres at
    z = radius) within `extent_m` of the z axis, turned by `yaw_rad`, with a three-sphere
    hollow at the origin (where a probe sits)."""
    a = 2.0 * radius_m
    k = int(extent_m / a) + 2
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    x = a * (i + 0.5 * j) - radius_m
    y = a * (math.sqrt(3.0) / 2.0) * j - radius_m / math.sqrt(3.0)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    xy = np.column_stack([c * x.ravel() - s * y.ravel(), s * x.ravel() + c * y.ravel()])
    xy = xy[np.hypot(xy[:, 0], xy[:, 1]) <= extent_m]
    return np.column_stack([xy, np.full(len(xy), radius_m)])


def chain_layer(offsets_x_m: np.ndarray, radius_m: float, extent_m: float, shift_x_m: float = 0.0) -> np.ndarray:
    """Centres of a monolayer of parallel chains (elongated seeds, stalks) glued along x on the
    plate: chains of spheres at `offsets_x_m` laid end to end in rows touching side by side,
    the rows at y = +-r, +-3r, ... (a groove on the x axis), shifted along x by `shift_x_m` and
    row by row by a further 0.618 chain lengths (the joints between chains, dips about a radius
    deep, do not line up across the rows as they would not in a glued layer)."""
    offsets = np.asarray(offsets_x_m, dtype=np.float64)
    length = float(offsets.max() - offsets.min()) + 2.0 * radius_m
    n_rows = int(extent_m / (2.0 * radius_m)) + 1
    n_along = int(extent_m / length) + 2
    rows = []
    for k in range(-n_rows, n_rows):
        shift = (shift_x_m + 0.618034 * length * k) % length
        xs = np.concatenate([offsets + length * m + shift for m in range(-n_along, n_along + 1)])
        xs = xs[np.abs(xs) <= extent_m]
        rows.append(np.column_stack([xs, np.full(len(xs), (2.0 * k + 1.0) * radius_m), np.full(len(xs), radius_m)]))
    return np.vstack(rows)


def onset_angles(spec, component: str = "seed", surface: str = "steel", seed: int = 0,
                 rate_deg_s: float = TILT_RATE_DEG_S, dt_fractions=None, orientations: int = 1,
                 phase: float | None = None) -> tuple[float, float]:
    """(sliding, rolling) onset angles (deg) of the component's particle under a model spec
    (dem.effects.ModelSpec), each read in one continuous tilt (tilt_onset).

    surface "steel": the bare 45-steel plate. "layer": the plate covered by a glued monolayer of
    the same particles (State.locked = 2, fixed in space), as the paper measures particle-particle
    friction. A sphere probe sits in a three-sphere hollow of a close-packed layer; a short chain
    (the elongated seed) settles on a close-packed layer of spheres of its volume (glued short
    chains in rows leave joints and channels a probe of their own length rocks in, reading
    nothing reproducible); a stalk lies on a layer of parallel stalks along the slope (in the
    groove between two when sliding, across them when rolling). Such a reading is not atan(mu):
    the probe must also climb out of its hollow, which a frictionless sphere does at
    atan(1 / (2 sqrt(2) cos a)) with a the angle between the slope and the nearest saddle
    (19.5 deg for a saddle straight downslope, 35.3 deg for a sphere straight ahead). The lab
    does not control how the glued layer lies to the slope, and the reading depends on it, so
    the layer reading is the mean over `orientations` turns of the lattice spaced evenly over
    its 60 deg period (of the chain layer: shifts along the chain), starting at `phase` (a
    fraction of the period; default drawn from `seed`); at phase 0 the nearest saddle lies
    30 deg off the slope. On steel nothing is random.
    Sliding: a sphere has its rotation held (locked = 1: the lab's seed lies on its flat side); a
    chain lies along the slope (it cannot roll). Rolling: a free sphere; a chain across the slope.
    dt_fractions: (sliding, rolling) timesteps in Rayleigh times (the readings agree within
    0.02 deg at 0.1 and 0.3); default 0.3, but 0.1 when the spec has cohesion: the pull holds
    a resting contact at a large overlap (46 um, 6 % of a seed's radius, at 5e5 J/m^3), whose
    stiffer tangential spring sets a sphere spinning at 30 % of the Rayleigh time (it then
    reads ~0 deg; at 0.1 it holds up to 5e5 J/m^3 with EDEM rolling)."""
    from dem.rigs.specimen import is_chain, is_sphere, template

    if surface not in ("steel", "layer"):
        raise ValueError(f"incline surface {surface!r} unknown; choose 'steel' or 'layer'")
    if orientations < 1:
        raise ValueError(f"orientations = {orientations}: read the layer in at least one orientation")
    t = template(spec, component)
    if not (is_sphere(t) or is_chain(t)):
        raise ValueError(f"the incline rig needs a sphere or a chain, not the {component} template")
    if dt_fractions is None:
        dt_fractions = (spec.dt_fraction(0.3),) * 2
    if surface == "steel":
        return tuple(_onset(spec, t, mode, None, rate_deg_s, dt_fractions) for mode in ("sliding", "rolling"))
    start = float(np.random.default_rng(seed).random()) if phase is None else float(phase)
    readings = np.array([[_onset(spec, t, mode, (start + k / orientations) % 1.0, rate_deg_s, dt_fractions)
                          for mode in ("sliding", "rolling")] for k in range(orientations)])
    return float(np.mean(readings[:, 0])), float(np.mean(readings[:, 1]))


def _onset(spec, t, mode: str, layer_phase: float | None, rate_deg_s: float, dt_fractions) -> float:
    """One tilt: the probe on steel (layer_phase None) or on a glued layer at that phase."""
    from dem.clumps import merge_states
    from dem.rigs.specimen import Probe, is_sphere, place, simulation, volume_equivalent_radius_m

    r = float(np.max(t.radii_m))
    sphere = is_sphere(t)
    # the glued layer: spheres close-packed, except under a long chain (a stalk): parallel chains
    hexagonal = sphere or len(t.radii_m) < LONG_CHAIN_SPHERES
    r_layer = volume_equivalent_radius_m(t) if hexagonal and not sphere else r
    if layer_phase is None:
        z = r
    elif sphere:
        z = r + 2.0 * r * math.sqrt(2.0 / 3.0)   # on three touching spheres of its size
    elif hexagonal:
        z = 2.0 * r_layer + r                    # above the layer's tops: it settles into place
    else:
        z = r + (math.sqrt(3.0) if mode == "sliding" else 2.0) * r  # in a groove / across the rows
    st, bodies = place(spec, t, [0.0, 0.0, z * (1.0 + 1e-4)], yaw_rad=0.0 if mode == "sliding" else 0.5 * math.pi)
    if sphere:
        st.locked[:] = 1 if mode == "sliding" else 0
    if layer_phase is not None:
        if hexagonal:
            centres = hex_layer(r_layer, 5.0 * r_layer + float(np.ptp(t.centres_m[:, 0])), layer_phase * math.pi / 3.0)
        else:
            length = float(np.ptp(t.centres_m[:, 0])) + 2.0 * r
            centres = chain_layer(t.centres_m[:, 0], r, 1.5 * length, layer_phase * length)
        glued = spheres(centres, r_layer, t.density_kg_m3, spec.materials.index(t.component))
        glued.locked[:] = 2
        st = merge_states(glued, st) if bodies is not None else _append(st, glued)
    walls = [Plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], material="steel")]
    dt_fraction = dt_fractions[0 if mode == "sliding" else 1]

    def build():
        sim = simulation(spec, st.copy(), walls, bodies.copy() if bodies is not None else None, dt_fraction=dt_fraction)
        probe = Probe(sim, 0)
        return sim, lambda: float(probe.v()[0]), lambda: float(np.linalg.norm(probe.v()))

    return tilt_onset(build, size_m=r, rate_deg_s=rate_deg_s)


def _append(first, second):
    """Free spheres of `second` after those of `first`, ids continued."""
    from dataclasses import fields

    from dem.state import State

    parts = {f.name: np.concatenate([getattr(first, f.name), getattr(second, f.name)]) for f in fields(State)}
    parts["ids"] = np.concatenate([first.ids, second.ids + int(first.ids.max()) + 1])
    return State(**parts)
