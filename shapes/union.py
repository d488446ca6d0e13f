"""Volume, centroid and second moments of a union of spheres, overlaps counted once.

Method (power-diagram decomposition, as in Edelsbrunner's union-of-balls volume): the union is
split, without overlap, into the pieces  ball_i ∩ cell_i  where cell_i is the power cell of
sphere i (points whose power |x-c_i|^2 - r_i^2 is smallest for i). Inside ball i each
overlapping neighbour j removes the cap beyond their radical plane, so

    piece_i = ball_i - (cap_i1 ∪ cap_i2 ∪ ...).

Ball and single caps have closed-form moments (slice integrals of a disc). When the caps of one
ball do not overlap each other — one or two spheres, a straight chain — the result is exact.
Where caps overlap, the correction  sum(caps) - union(caps)  is integrated in polar
coordinates around c_i: along each ray the radial integrals of t^2, t^3, t^4 are exact and only
the direction integral is a product Gauss-Legendre (cos theta) x trapezoid (phi) rule. The
correction is supported only on the directions where caps overlap, so its quadrature error is
a small fraction of a small term; where the caps remove most of a ball, the piece itself is
integrated instead (per sphere, whichever changes less when the rule is halved). That change,
summed, is reported as `relative_error_estimate`: in the tests the actual error stayed below
3x the estimate, and below 1e-3 (typically 1e-4) for every filled cluster template.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial import cKDTree

MIN_POLAR_NODES = 48  # 2*48^2 = 4608 directions per sphere with overlapping caps, at least
MAX_POLAR_NODES = 256
RAY_CAP_BUDGET = 4e7  # rays x caps per rule when polar_nodes is automatic (~0.1 s)


@dataclass(frozen=True)
class UnionMoments:
    """Geometric moments of a union of spheres (unit density), in the caller's frame."""

    volume_m3: float
    centroid_m: np.ndarray  # (3,)
    second_moment_m5: np.ndarray  # (3,3) integral of (x-c)(x-c)^T dV about the centroid
    relative_error_estimate: float  # |full - half-resolution quadrature| / value; 0 when exact
    exact: bool  # True when no two caps of one ball overlap (no quadrature was needed)


# ---------------------------------------------------------------------------------------
# closed forms: ball of radius R centred at 0, cap {z >= a}, -R <= a <= R
# ---------------------------------------------------------------------------------------
def _cap_moments(radius: np.ndarray, a: np.ndarray):
    """Volume, first moment along the cap axis, and second moments along / across the axis."""
    r, a = np.asarray(radius, float), np.clip(np.asarray(a, float), -radius, radius)
    vol = np.pi * (r**2 * (r - a) - (r**3 - a**3) / 3.0)
    m_axis = np.pi * (r**2 * (r**2 - a**2) / 2.0 - (r**4 - a**4) / 4.0)
    s_axis = np.pi * (r**2 * (r**3 - a**3) / 3.0 - (r**5 - a**5) / 5.0)
    s_across = 0.25 * np.pi * (r**4 * (r - a) - 2.0 * r**2 * (r**3 - a**3) / 3.0 + (r**5 - a**5) / 5.0)
    return vol, m_axis, s_axis, s_across


# ---------------------------------------------------------------------------------------
# quadrature of the overlap correction
# ---------------------------------------------------------------------------------------
def _directions(n_polar: int):
    mu, w_mu = np.polynomial.legendre.leggauss(n_polar)
    n_phi = 2 * n_polar
    phi = (np.arange(n_phi) + 0.5) * (2.0 * np.pi / n_phi)
    s = np.sqrt(1.0 - mu**2)
    u = np.stack(
        [np.outer(s, np.cos(phi)).ravel(), np.outer(s, np.sin(phi)).ravel(), np.repeat(mu, n_phi)], axis=1
    )
    w = np.repeat(w_mu, n_phi) * (2.0 * np.pi / n_phi)
    return u, w


def _random_rotations(k: int) -> np.ndarray:
    """Fixed pseudo-random rotation per sphere, so quadrature errors of different spheres
    do not line up (the rule is not rotation invariant)."""
    q = np.random.default_rng(12345).normal(size=(k, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


@numba.njit(cache=True, inline="always")
def _accumulate(out_v, out_m1, out_m2, i, m, c2, c3, c4, ux, uy, uz):
    out_v[i, m] += c2
    out_m1[i, m, 0] += c3 * ux
    out_m1[i, m, 1] += c3 * uy
    out_m1[i, m, 2] += c3 * uz
    out_m2[i, m, 0] += c4 * ux * ux
    out_m2[i, m, 1] += c4 * uy * uy
    out_m2[i, m, 2] += c4 * uz * uz
    out_m2[i, m, 3] += c4 * uy * uz
    out_m2[i, m, 4] += c4 * ux * uz
    out_m2[i, m, 5] += c4 * ux * uy


@numba.njit(cache=True, parallel=True)
def _ray_integrals(radii, cap_ptr, cap_normal, cap_offset, needs, rot, u, w, out_v, out_m1, out_m2):
    """Per sphere, two quadratures of moments (1, x, x x^T about its centre, in its rotated
    frame; second moments as xx, yy, zz, yz, xz, xy):
      m = 0: the correction  sum(caps) - union(caps),  added to the closed form;
      m = 1: the piece itself, the ray interval between the caps.
    The correction is small where caps barely meet; the piece is better where they remove
    most of the ball (a small difference of large terms otherwise). The caller keeps, per
    sphere, whichever changes less between this rule and one of half the resolution.

    Caps of sphere i are rows cap_ptr[i]:cap_ptr[i+1] (unit normal, plane offset a: the cap is
    x.n >= a). Along a ray t*u, t in [0, R], a cap is either [t0, R] (u.n > 0) or [0, t1]
    (the centre lies beyond the plane, a < 0), so the union of caps on a ray is [0, e]∪[s, R].
    """
    for i in numba.prange(radii.shape[0]):
        if not needs[i]:
            continue
        r = radii[i]
        p0, p1 = cap_ptr[i], cap_ptr[i + 1]
        ncap = p1 - p0
        nl = np.empty((ncap, 3))
        for c in range(ncap):  # cap normals into the sphere's rotated quadrature frame
            for a in range(3):
                nl[c, a] = rot[i, 0, a] * cap_normal[p0 + c, 0] + rot[i, 1, a] * cap_normal[p0 + c, 1] \
                    + rot[i, 2, a] * cap_normal[p0 + c, 2]
        for d in range(u.shape[0]):
            ux, uy, uz = u[d, 0], u[d, 1], u[d, 2]
            s_min = r
            e_max = 0.0
            nseg = 0
            sum2 = 0.0
            sum3 = 0.0
            sum4 = 0.0
            for c in range(ncap):
                g = ux * nl[c, 0] + uy * nl[c, 1] + uz * nl[c, 2]
                a = cap_offset[p0 + c]
                lo = 0.0
                hi = 0.0
                if g > 0.0:
                    t = a / g
                    if t < r:
                        lo = t if t > 0.0 else 0.0
                        hi = r
                        if lo < s_min:
                            s_min = lo
                elif a < 0.0:
                    t = a / g if g < 0.0 else r
                    hi = t if t < r else r
                    if hi > e_max:
                        e_max = hi
                if hi > lo:
                    nseg += 1
                    sum2 += (hi**3 - lo**3) / 3.0
                    sum3 += (hi**4 - lo**4) / 4.0
                    sum4 += (hi**5 - lo**5) / 5.0
            if e_max < s_min:
                _accumulate(out_v, out_m1, out_m2, i, 1, w[d] * (s_min**3 - e_max**3) / 3.0,
                            w[d] * (s_min**4 - e_max**4) / 4.0, w[d] * (s_min**5 - e_max**5) / 5.0, ux, uy, uz)
            if nseg < 2:
                continue  # at most one cap on this ray: the closed form has it exactly
            if e_max >= s_min:
                un2, un3, un4 = r**3 / 3.0, r**4 / 4.0, r**5 / 5.0
            else:
                un2 = (e_max**3 + r**3 - s_min**3) / 3.0
                un3 = (e_max**4 + r**4 - s_min**4) / 4.0
                un4 = (e_max**5 + r**5 - s_min**5) / 5.0
            _accumulate(out_v, out_m1, out_m2, i, 0, (sum2 - un2) * w[d], (sum3 - un3) * w[d],
                        (sum4 - un4) * w[d], ux, uy, uz)


@numba.njit(cache=True)
def _caps_overlap(ptr, normal, offset, radii):
    """True for spheres where two caps meet inside the ball: only those need the quadrature.
    Two caps x.n1 >= a1, x.n2 >= a2 meet inside |x| < R iff the nearest point of their
    intersection to the centre is closer than R."""
    out = np.zeros(radii.shape[0], np.bool_)
    for i in range(radii.shape[0]):
        r = radii[i]
        for p in range(ptr[i], ptr[i + 1]):
            for q in range(p + 1, ptr[i + 1]):
                a1, a2 = offset[p], offset[q]
                c = normal[p, 0] * normal[q, 0] + normal[p, 1] * normal[q, 1] + normal[p, 2] * normal[q, 2]
                if a1 <= 0.0 and a2 <= 0.0:
                    nearest = 0.0
                elif a1 > 0.0 and a1 * c >= a2:
                    nearest = a1
                elif a2 > 0.0 and a2 * c >= a1:
                    nearest = a2
                else:
                    det = 1.0 - c * c
                    if det < 1e-14:  # (anti)parallel planes: a slab, empty unless a1 + a2 < 0
                        nearest = 0.0 if (c > 0.0 or a1 + a2 < 0.0) else 2.0 * r
                    else:
                        al = (a1 - c * a2) / det
                        be = (a2 - c * a1) / det
                        nearest = np.sqrt(max(al * al + be * be + 2.0 * al * be * c, 0.0))
                if nearest < r:
                    out[i] = True
                    break
            if out[i]:
                break
    return out


# ---------------------------------------------------------------------------------------
# public
# ---------------------------------------------------------------------------------------
def _caps(centres: np.ndarray, radii: np.ndarray):
    """Radical-plane caps of every overlapping pair, and which spheres lie wholly inside another."""
    k = len(radii)
    dead = np.zeros(k, bool)
    if k == 1:
        return dead, np.zeros(2, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64)
    pairs = cKDTree(centres).query_pairs(2.0 * radii.max(), output_type="ndarray")
    i, j = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])
    e = centres[j] - centres[i]
    d = np.linalg.norm(e, axis=1)
    keep = d < radii[i] + radii[j]
    i, j, e, d = i[keep], j[keep], e[keep], d[keep]
    # coincident centres: the larger ball (or, for twins, the lower index) takes the whole piece
    same = d <= 1e-12 * (radii[i] + radii[j])
    loser = same & ((radii[j] > radii[i]) | ((radii[j] == radii[i]) & (j < i)))
    dead[i[loser]] = True
    i, j, e, d = i[~same], j[~same], e[~same], d[~same]
    a = (d**2 + radii[i] ** 2 - radii[j] ** 2) / (2.0 * d)
    dead[i[a <= -radii[i]]] = True  # ball i lies inside ball j
    keep = a < radii[i]  # otherwise the plane misses ball i (j is inside i: no cap)
    i, e, d, a = i[keep], e[keep], d[keep], a[keep]
    order = np.argsort(i, kind="stable")
    i, n, a = i[order], e[order] / d[order, None], a[order]
    ptr = np.cumsum(np.bincount(i + 1, minlength=k + 1))
    keep = _not_nested(ptr, n, a)  # a cap inside a parallel cap adds nothing (straight chains)
    i, n, a = i[keep], n[keep], a[keep]
    ptr = np.cumsum(np.bincount(i + 1, minlength=k + 1))
    return dead, ptr, n, a, i


@numba.njit(cache=True)
def _not_nested(ptr, normal, offset):
    keep = np.ones(offset.shape[0], np.bool_)
    for i in range(ptr.shape[0] - 1):
        for p in range(ptr[i], ptr[i + 1]):
            for q in range(ptr[i], ptr[i + 1]):
                if p == q or not keep[q]:
                    continue
                dot = normal[p, 0] * normal[q, 0] + normal[p, 1] * normal[q, 1] + normal[p, 2] * normal[q, 2]
                if dot > 1.0 - 1e-12 and (offset[p] > offset[q] or (offset[p] == offset[q] and p > q)):
                    keep[p] = False
                    break
    return keep


def _about_centroid(vol, m1, m2, c):
    """Sum per-sphere pieces (moments about their centres c) into volume, centroid and J."""
    total = vol.sum()
    centroid = (vol[:, None] * c + m1).sum(axis=0) / total
    second = (m2 + np.einsum("ia,ib->iab", c, m1) + np.einsum("ia,ib->iab", m1, c)
              + np.einsum("i,ia,ib->iab", vol, c, c)).sum(axis=0)
    second = second - total * np.outer(centroid, centroid)
    return total, centroid, 0.5 * (second + second.T)


def union_moments(centres_m: np.ndarray, radii_m: np.ndarray, polar_nodes: int | None = None) -> UnionMoments:
    """Volume, centroid and second-moment tensor of the union of spheres (unit density).

    Exact for one or two spheres and whenever no two caps of one ball overlap (e.g. a straight
    chain); otherwise the overlap correction uses 2*polar_nodes^2 directions per sphere.
    polar_nodes None: as many as a fixed work budget allows (few spheres get a finer rule),
    between MIN_POLAR_NODES and MAX_POLAR_NODES.
    """
    centres = np.asarray(centres_m, dtype=float)
    radii = np.asarray(radii_m, dtype=float)
    if centres.ndim != 2 or centres.shape[1] != 3 or len(centres) == 0:
        raise ValueError(f"sphere centres must be a non-empty (k, 3) array, got shape {centres.shape}")
    if radii.shape != (len(centres),):
        raise ValueError(f"radii must have shape ({len(centres)},) to match the centres, got {radii.shape}")
    if not (np.all(np.isfinite(centres)) and np.all(np.isfinite(radii))):
        raise ValueError("sphere centres and radii must be finite numbers")
    if np.any(radii <= 0.0):
        raise ValueError(f"sphere radii must be positive; smallest is {radii.min():g} m")
    if polar_nodes is not None and polar_nodes < 4:
        raise ValueError(f"polar_nodes must be at least 4, got {polar_nodes}")

    # work in units of the largest radius about the mean centre: well-scaled numbers
    ref = centres.mean(axis=0)
    scale = radii.max()
    c = (centres - ref) / scale
    r = radii / scale
    dead, ptr, normal, offset, owner = _caps(c, r)

    cv, cm, cs_axis, cs_across = _cap_moments(r[owner], offset)
    vol = 4.0 / 3.0 * np.pi * r**3
    m1 = np.zeros((len(r), 3))
    m2 = np.einsum("i,ab->iab", 4.0 * np.pi * r**5 / 15.0, np.eye(3))
    np.subtract.at(vol, owner, cv)
    np.subtract.at(m1, owner, cm[:, None] * normal)
    nn = np.einsum("pa,pb->pab", normal, normal)
    np.subtract.at(m2, owner, cs_axis[:, None, None] * nn + cs_across[:, None, None] * (np.eye(3) - nn))

    needs = _caps_overlap(ptr, normal, offset, r) & ~dead
    exact = not needs.any()
    err = 0.0
    if not exact:
        if polar_nodes is None:
            work = max(float(np.diff(ptr)[needs].sum()), 1.0)
            polar_nodes = int(np.clip(np.sqrt(RAY_CAP_BUDGET / (2.0 * work)), MIN_POLAR_NODES, MAX_POLAR_NODES))
        rot = _random_rotations(len(r))
        runs = []
        for n in (polar_nodes, max(2, polar_nodes // 2)):
            u, w = _directions(n)
            qv, qm1, q6 = np.zeros((len(r), 2)), np.zeros((len(r), 2, 3)), np.zeros((len(r), 2, 6))
            _ray_integrals(r, ptr, normal, offset, needs, rot, u, w, qv, qm1, q6)
            # back from each sphere's rotated frame: R m1, R m2 R^T
            qm2 = q6[..., [0, 5, 4, 5, 1, 3, 4, 3, 2]].reshape(len(r), 2, 3, 3)
            qm1 = np.einsum("iab,imb->ima", rot, qm1)
            qm2 = np.einsum("iap,impq,ibq->imab", rot, qm2, rot)
            runs.append((qv, qm1, qm2))
        (qv, qm1, qm2), (hv, hm1, hm2) = runs
        # per sphere, keep the formulation that moves less when the rule is halved
        scale_v = 4.0 / 3.0 * np.pi * r**3
        scale_m2 = 4.0 * np.pi * r**5 / 15.0
        change = np.abs(qv - hv) / scale_v[:, None] + np.abs(qm2 - hm2).max(axis=(2, 3)) / scale_m2[:, None]
        use_piece = needs & (change[:, 1] < change[:, 0])
        est = []
        for v_, m1_, m2_ in ((qv, qm1, qm2), (hv, hm1, hm2)):
            pv = np.where(use_piece, v_[:, 1], vol + v_[:, 0])
            pm1 = np.where(use_piece[:, None], m1_[:, 1], m1 + m1_[:, 0])
            pm2 = np.where(use_piece[:, None, None], m2_[:, 1], m2 + m2_[:, 0])
            est.append((pv, pm1, pm2))
        (vol, m1, m2), half = est
        live = ~dead
        j_full = _about_centroid(vol[live], m1[live], m2[live], c[live])[2]
        j_half = _about_centroid(half[0][live], half[1][live], half[2][live], c[live])[2]
        err = max(abs(vol[live].sum() - half[0][live].sum()) / vol[live].sum(),
                  np.abs(j_full - j_half).max() / np.abs(j_full).max())

    live = ~dead
    total, centroid, second = _about_centroid(vol[live], m1[live], m2[live], c[live])
    return UnionMoments(
        volume_m3=float(total * scale**3),
        centroid_m=centroid * scale + ref,
        second_moment_m5=second * scale**5,
        relative_error_estimate=float(err),
        exact=bool(exact),
    )


def inertia_from_second_moment(second_moment_m5: np.ndarray, density_kg_m3: float) -> np.ndarray:
    """Inertia tensor (kg m^2) of a uniform body: rho * (tr(J) I - J)."""
    j = np.asarray(second_moment_m5, float)
    return density_kg_m3 * (np.trace(j) * np.eye(3) - j)
