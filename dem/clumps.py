"""Rigid multi-sphere bodies (clumps) built from particle templates (shapes.ParticleTemplate).

`Bodies` holds one row per clump; its component spheres are rows of the sphere `State` with
`body` set to the clump's row and `offset` to the sphere's centre in the body frame. A clump
sphere's `mass` is the whole body's mass (so contact damping sees the body's effective mass,
as EDEM does) and its `moment` the body's smallest principal moment (used only by the rolling
limiter). Spheres of one body never touch each other.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dem.kernels.rigid import rotate
from dem.state import State


@dataclass
class Bodies:
    x: np.ndarray         # (nb,3) m, centre of mass
    v: np.ndarray         # (nb,3) m/s
    L: np.ndarray         # (nb,3) kg m^2/s, angular momentum in the world frame
    q: np.ndarray         # (nb,4) orientation, unit quaternion (w,x,y,z), body -> world
    f: np.ndarray         # (nb,3) N, force of the last step
    t: np.ndarray         # (nb,3) N m, torque about the centre of mass, last step
    mass: np.ndarray      # (nb,) kg
    inertia: np.ndarray   # (nb,3) kg m^2, principal moments (body frame = principal axes)
    template: np.ndarray  # (nb,) int64, index into the list of templates used

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def copy(self) -> "Bodies":
        return Bodies(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def angular_velocity(self) -> np.ndarray:
        """(nb,3) rad/s in the world frame: R I^-1 R^T L."""
        out = np.empty_like(self.L)
        for b in range(self.n):
            qw, qx, qy, qz = self.q[b]
            p = rotate(qw, -qx, -qy, -qz, *self.L[b])
            out[b] = rotate(qw, qx, qy, qz, *(np.asarray(p) / self.inertia[b]))
        return out

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy of all bodies, J."""
        w = self.angular_velocity()
        return float(0.5 * np.sum(self.mass * np.sum(self.v**2, axis=1)) + 0.5 * np.sum(w * self.L))


def random_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed orientations (Shoemake's method)."""
    u1, u2, u3 = rng.random((3, n))
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    return np.column_stack([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                            b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)])


def lying_quaternions(long_axes_body: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Orientations (wxyz, body to world) that lay each body's long axis (unit vectors in its
    body frame) horizontal at a uniformly random azimuth, with a uniformly random roll about it:
    how elongated particles are laid in a pour before they fall."""
    u = np.asarray(long_axes_body, dtype=np.float64).reshape(-1, 3)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    n = len(u)
    phi, roll = 2 * np.pi * rng.random(n), 2 * np.pi * rng.random(n)
    w = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n)])
    out = np.empty((n, 4))
    for i in range(n):
        c = float(u[i] @ w[i])
        if c < -1.0 + 1e-12:  # opposite: half a turn about any axis perpendicular to u
            perp = np.cross(u[i], [0.0, 0.0, 1.0] if abs(u[i, 2]) < 0.9 else [1.0, 0.0, 0.0])
            align = np.r_[0.0, perp / np.linalg.norm(perp)]
        else:
            align = np.r_[1.0 + c, np.cross(u[i], w[i])]
            align /= np.linalg.norm(align)
        spin = np.r_[math.cos(0.5 * roll[i]), math.sin(0.5 * roll[i]) * w[i]]
        out[i] = _quaternion_product(spin, align)
    return out


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a b (wxyz): the rotation b, then a."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return np.r_[aw * bw - av @ bv, aw * bv + bw * av + np.cross(av, bv)]


def clump_state(templates, template_index, positions_m, orientations, material, velocities=None,
                first_id: int = 0) -> tuple[State, Bodies]:
    """Sphere rows and body rows for clumps of the given templates at the given poses.

    templates: sequence of objects with centres_m (k,3), radii_m (k,), mass_kg and
    principal_moments_kg_m2 (3,) in their principal body frame (shapes.ParticleTemplate)."""
    template_index = np.asarray(template_index, dtype=np.int64)
    positions = np.asarray(positions_m, dtype=np.float64).reshape(-1, 3)
    q = np.asarray(orientations, dtype=np.float64).reshape(-1, 4)
    nb = len(template_index)
    if positions.shape[0] != nb or q.shape[0] != nb:
        raise ValueError("one position and one orientation per clump are needed")
    if nb and (template_index.min() < 0 or template_index.max() >= len(templates)):
        raise ValueError(f"template index out of range 0..{len(templates) - 1}")
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    material = np.broadcast_to(np.asarray(material, dtype=np.int64), (nb,))
    mass = np.array([templates[k].mass_kg for k in template_index], dtype=np.float64)
    inertia = np.array([templates[k].principal_moments_kg_m2 for k in template_index], dtype=np.float64).reshape(nb, 3)
    if np.any(mass <= 0) or np.any(inertia <= 0):
        raise ValueError("every clump template needs a positive mass and positive principal moments")
    counts = np.array([len(templates[k].radii_m) for k in template_index], dtype=np.int64)
    body = np.repeat(np.arange(nb), counts)
    offset = np.vstack([np.asarray(templates[k].centres_m, dtype=np.float64) for k in template_index]) if nb else np.zeros((0, 3))
    radius = np.concatenate([np.asarray(templates[k].radii_m, dtype=np.float64) for k in template_index]) if nb else np.zeros(0)
    x = np.empty_like(offset)
    for s in range(len(body)):
        b = body[s]
        x[s] = positions[b] + np.asarray(rotate(*q[b], *offset[s]))
    v_body = np.zeros((nb, 3)) if velocities is None else np.asarray(velocities, dtype=np.float64).reshape(nb, 3)
    n = len(body)
    state = State(x=x, v=v_body[body].copy(), w=np.zeros((n, 3)), f=np.zeros((n, 3)), t=np.zeros((n, 3)),
                  radius=radius, mass=mass[body].copy(), moment=inertia.min(axis=1)[body].copy(),
                  material=material[body].copy(), ids=np.arange(first_id, first_id + n, dtype=np.int64),
                  locked=np.zeros(n, dtype=np.uint8), body=body, offset=offset)
    bodies = Bodies(x=positions.copy(), v=v_body.copy(), L=np.zeros((nb, 3)), q=q, f=np.zeros((nb, 3)),
                    t=np.zeros((nb, 3)), mass=mass, inertia=inertia, template=template_index.copy())
    return state, bodies


def merge_states(free: State, clumped: State) -> State:
    """Free spheres followed by clump spheres, ids made unique (clump ids shifted)."""
    shift = int(free.ids.max()) + 1 if free.n else 0
    parts = {}
    for f in fields(State):
        a, b = getattr(free, f.name), getattr(clumped, f.name)
        if f.name == "ids":
            b = b - b.min() + shift if len(b) else b
        parts[f.name] = np.concatenate([a, b])
    return State(**parts)
