"""Critical timestep of Hertzian contacts: the Rayleigh-wave time and the safety check."""
from __future__ import annotations

import math

import numpy as np

from dem.materials import Material

# Above this fraction of the Rayleigh time a run is refused (EDEM's guidance is 20-40 %).
MAX_RAYLEIGH_FRACTION = 0.4


def rayleigh_time(radius_m: float, material: Material) -> float:
    """T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) (Li et al. 2005), seconds."""
    nu = material.poisson_ratio
    return math.pi * radius_m * math.sqrt(material.density_kg_m3 / material.shear_modulus_pa) / (0.1631 * nu + 0.8766)


def critical_rayleigh_time(radius: np.ndarray, material_index: np.ndarray, materials: list[Material]) -> float:
    """Smallest Rayleigh time over the particles' materials and radii."""
    best = math.inf
    for m in np.unique(material_index):
        r_min = float(radius[material_index == m].min())
        best = min(best, rayleigh_time(r_min, materials[int(m)]))
    return best


def check_timestep(dt: float, t_critical: float, clumps: bool = False) -> None:
    """Refuse a step above MAX_RAYLEIGH_FRACTION of the critical time: the Rayleigh time of the
    softest/smallest particle, or, where `clumps`, the shorter one a clump's rigid modes need."""
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"timestep {dt} s must be a positive number")
    if dt > MAX_RAYLEIGH_FRACTION * t_critical:
        what = ("critical time of the clumps (their smallest sphere's Rayleigh time times "
                "dem.timestep.clump_step_ratio)" if clumps else "Rayleigh time")
        raise ValueError(
            f"timestep {dt:.3g} s is unsafe: it exceeds {MAX_RAYLEIGH_FRACTION:.0%} of the {what} "
            f"{t_critical:.3g} s (limit {MAX_RAYLEIGH_FRACTION * t_critical:.3g} s); "
            f"use a smaller dt or dt_fraction <= {MAX_RAYLEIGH_FRACTION}")


def damped_step_limit(zeta: float, force_velocity: str = "predicted") -> float:
    """Largest w dt at which the engine's velocity Verlet is stable on a linear contact of
    frequency w and damping ratio zeta >= 0 (a = -w^2 x - 2 zeta w u, u the velocity the force
    pass sees): 2 (sqrt(1 + z^2) - z) with z = zeta for the half-step velocity (the classical
    bound) and z = 2 zeta for the predicted one, whose extrapolated velocity acts like twice
    the damping. Derived from the step's amplification matrix (tests/test_dem_timestep.py)."""
    from dem.contact import FORCE_VELOCITIES

    if not (zeta >= 0 and math.isfinite(zeta)):
        raise ValueError(f"damping ratio {zeta} must be a finite number >= 0")
    if force_velocity not in FORCE_VELOCITIES:
        raise ValueError(f"force velocity {force_velocity!r} unknown; choose one of {list(FORCE_VELOCITIES)}")
    z = (1.0 + FORCE_VELOCITIES[force_velocity]) * zeta
    return 2.0 * (math.sqrt(1.0 + z * z) - z)


# ---- rigid clumps --------------------------------------------------------------------------
# The Rayleigh time is a free sphere's criterion. A clump sphere's contacts damp with the whole
# body's mass (m* = body mass, as EDEM), while a rigid mode of the body — a slender stalk's spin
# about its own axis above all — is turned by many contacts at once against a small moment. The
# summed dashpots then exceed what the explicit step can integrate: the mixture and stalk piles'
# runaway spins (README, "Clumps need a shorter step"). The linearised step below measures it.

def verlet_step_limit(mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                      force_velocity: str = "predicted", rel_tol: float = 1e-6) -> float:
    """Largest dt at which the engine's velocity Verlet is stable on the linear system
    M q'' = -K q - C u (M diagonal (n,), K and C (n,n) symmetric), u the velocity the force pass
    sees: the step's (q, v, a) map has spectral radius <= 1. Found by bisection below the
    undamped limit 2 / w_max. For n = 1 it is damped_step_limit(zeta) / w."""
    from dem.contact import FORCE_VELOCITIES

    if force_velocity not in FORCE_VELOCITIES:
        raise ValueError(f"force velocity {force_velocity!r} unknown; choose one of {list(FORCE_VELOCITIES)}")
    # mass-weighted coordinates y = M^(1/2) q; the free motions (no stiffness: rolling, a drift)
    # are dropped, as springs and dashpots act along the same directions and so share a null
    # space: the step moves them at constant velocity, and the defective unit eigenvalue they
    # give would blur the stability test
    root = 1.0 / np.sqrt(np.asarray(mass, dtype=np.float64))
    k_w = root[:, None] * np.asarray(stiffness, dtype=np.float64) * root[None, :]
    c_w = root[:, None] * np.asarray(damping, dtype=np.float64) * root[None, :]
    lam, vec = np.linalg.eigh(0.5 * (k_w + k_w.T))
    if lam.max() <= 0.0:
        raise ValueError("the system has no stiffness: every step is stable")
    keep = vec[:, lam > 1e-10 * lam.max()]
    a_k = -keep.T @ k_w @ keep
    a_c = -keep.T @ c_w @ keep
    p = FORCE_VELOCITIES[force_velocity]
    eye = np.eye(keep.shape[1])

    def radius(dt):
        # the step (kick_drift, force pass, gather_walls_kick) as a linear map of (q, v, a)
        a_q = a_k
        a_v = dt * a_k + a_c
        a_a = 0.5 * dt * dt * a_k + 0.5 * (1.0 + p) * dt * a_c
        step = np.block([[eye, dt * eye, 0.5 * dt * dt * eye],
                         [0.5 * dt * a_q, eye + 0.5 * dt * a_v, 0.5 * dt * eye + 0.5 * dt * a_a],
                         [a_q, a_v, a_a]])
        return float(np.max(np.abs(np.linalg.eigvals(step))))

    w_max = math.sqrt(float(lam.max()))
    lo, hi = 0.0, 2.0 / w_max
    if radius(hi * (1 - 1e-9)) <= 1.0 + 1e-9:
        return hi
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(mid) <= 1.0 + 1e-9 else (lo, mid)
    return lo


def rigid_contact_matrices(points_m: np.ndarray, normals: np.ndarray, k_normal: np.ndarray, tangent_ratio: float,
                           m_star_kg: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Generalised stiffness and damping (6,6) of a rigid body (q = translation, rotation about
    its centre of mass) held by linear contacts at `points_m` (k,3, from the centre of mass) with
    outward `normals` (k,3): normal stiffness k_normal (k,), tangential tangent_ratio * k_normal
    (S_t / S_n = 4 G* / E*), and the engine's dashpots 2 sqrt(5/6) |beta| sqrt(S m*) of each."""
    pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
    nrm = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    kn = np.broadcast_to(np.asarray(k_normal, dtype=np.float64), (pts.shape[0],))
    stiff, damp = np.zeros((6, 6)), np.zeros((6, 6))
    g = 2.0 * math.sqrt(5.0 / 6.0) * abs(beta)
    for p, d, k in zip(pts, nrm, kn):
        d = d / np.linalg.norm(d)
        along = np.outer(d, d)
        across = np.eye(3) - along
        # contact-point velocity v + w x p = J qdot, J = [I, -[p]x]
        cross = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        jac = np.hstack([np.eye(3), -cross])
        kt = tangent_ratio * k
        spring = k * along + kt * across
        dashpot = g * math.sqrt(k * m_star_kg) * along + g * math.sqrt(kt * m_star_kg) * across
        stiff += jac.T @ spring @ jac
        damp += jac.T @ dashpot @ jac
    return stiff, damp


def exposed_contact_points(centres_m: np.ndarray, radii_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points c_i + r_i d (d = +-x, +-y, +-z of the body frame) that lie outside every other
    sphere of the clump: where a neighbour or a wall can touch it. Returns the points, their
    normals d and the index i of the sphere each lies on."""
    c = np.asarray(centres_m, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii_m, dtype=np.float64).reshape(-1)
    dirs = np.vstack([np.eye(3), -np.eye(3)])
    points, normals, owners = [], [], []
    for i in range(c.shape[0]):
        for d in dirs:
            p = c[i] + r[i] * d
            gap = np.linalg.norm(c - p, axis=1) - r
            gap[i] = np.inf
            if np.all(gap > -1e-9 * r[i]):
                points.append(p)
                normals.append(d)
                owners.append(i)
    return np.array(points), np.array(normals), np.array(owners, dtype=np.int64)


def clump_step_ratio(centres_m: np.ndarray, radii_m: np.ndarray, mass_kg: float, principal_moments_kg_m2,
                     density_kg_m3: float, beta: float, tangent_ratio: float,
                     force_velocity: str = "predicted") -> float:
    """The clump's stable step over that of a free sphere of its smallest radius and density
    (the sphere its Rayleigh time is computed for), each held by a contact at every exposed
    point of the six body axes (Hertz stiffness at one relative overlap: S_n proportional to r,
    so E*, G* and the overlap cancel from the ratio) and damped with m* = its own mass, as
    against a wall. The sphere's force pass sees `force_velocity`, a clump's the half-kicked
    velocity (dem/kernels/rigid.py). Below 1, the clump needs that fraction of the sphere's step
    for the same margin. centres_m in the principal frame, about the centre of mass."""
    c = np.asarray(centres_m, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii_m, dtype=np.float64).reshape(-1)
    moments = np.asarray(principal_moments_kg_m2, dtype=np.float64).reshape(3)
    if not (mass_kg > 0 and np.all(moments > 0) and density_kg_m3 > 0 and np.all(r > 0)):
        raise ValueError("a clump needs a positive mass, moments, density and radii")

    def limit(centres, radii, m, moment3, velocity):
        pts, nrm, owner = exposed_contact_points(centres, radii)
        stiff, damp = rigid_contact_matrices(pts, nrm, radii[owner], tangent_ratio, m, beta)
        return verlet_step_limit(np.r_[m, m, m, moment3], stiff, damp, velocity)

    r0 = float(r.min())
    m0 = density_kg_m3 * 4.0 / 3.0 * math.pi * r0**3
    sphere = limit(np.zeros((1, 3)), np.array([r0]), m0, np.full(3, 0.4 * m0 * r0**2), force_velocity)
    return limit(c, r, float(mass_kg), moments, "half-step") / sphere
