"""Rigid multi-sphere clumps: velocity Verlet for bodies with NO_SQUISH rotation.

A body carries its centre of mass X, velocity V, world-frame angular momentum L, orientation q
(unit quaternion w,x,y,z mapping body to world) and principal moments I (body frame = principal
axes). The drift splits the free-rotor motion into exact rotations about the principal axes,
axis 3 (h/2), 2 (h/2), 1 (h), 2 (h/2), 3 (h/2) (Miller et al., J. Chem. Phys. 116, 8649, 2002,
'NO_SQUISH'): symplectic and time reversible, it keeps |L| exactly and the energy to second order.
Component spheres are then placed from the body (x = X + R offset, v = V + w x r, w), so the
contact kernels treat them as ordinary spheres; their forces are summed back per body.
"""
from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, inline="always")
def rotate(qw, qx, qy, qz, vx, vy, vz):
    """R(q) v for a unit quaternion."""
    # t = 2 q_vec x v ; v' = v + qw t + q_vec x t
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (vx + qw * tx + (qy * tz - qz * ty),
            vy + qw * ty + (qz * tx - qx * tz),
            vz + qw * tz + (qx * ty - qy * tx))


@njit(cache=True, inline="always")
def _free_rotation(q, b, p, axis, inertia, h):
    """Rotate body b by its own principal `axis` for time h; p is its body-frame momentum."""
    theta = h * p[axis] / inertia[b, axis]
    c, s = math.cos(0.5 * theta), math.sin(0.5 * theta)
    qw, qx, qy, qz = q[b, 0], q[b, 1], q[b, 2], q[b, 3]
    # q <- q (x) (c, s e_axis)
    if axis == 0:
        q[b, 0], q[b, 1], q[b, 2], q[b, 3] = qw * c - qx * s, qx * c + qw * s, qy * c + qz * s, qz * c - qy * s
    elif axis == 1:
        q[b, 0], q[b, 1], q[b, 2], q[b, 3] = qw * c - qy * s, qx * c - qz * s, qy * c + qw * s, qz * c + qx * s
    else:
        q[b, 0], q[b, 1], q[b, 2], q[b, 3] = qw * c - qz * s, qx * c + qy * s, qy * c - qx * s, qz * c + qw * s
    # body components of the fixed world L turn the other way: p <- R_axis(theta)^T p
    ct, st = math.cos(theta), math.sin(theta)
    a1, a2 = (axis + 1) % 3, (axis + 2) % 3
    u, w = p[a1], p[a2]
    p[a1] = ct * u + st * w
    p[a2] = -st * u + ct * w


@njit(cache=True, inline="always")
def _place_spheres(b, X, V, L, q, inertia, body_start, body_rows, offset, x, v, w, vp, wp):
    """Body-frame momentum -> world angular velocity; set the body's sphere rows."""
    qw, qx, qy, qz = q[b, 0], q[b, 1], q[b, 2], q[b, 3]
    # p = R^T L (rotate by the conjugate)
    px, py, pz = rotate(qw, -qx, -qy, -qz, L[b, 0], L[b, 1], L[b, 2])
    wx, wy, wz = rotate(qw, qx, qy, qz, px / inertia[b, 0], py / inertia[b, 1], pz / inertia[b, 2])
    for r in range(body_start[b], body_start[b + 1]):
        s = body_rows[r]
        ox, oy, oz = rotate(qw, qx, qy, qz, offset[s, 0], offset[s, 1], offset[s, 2])
        x[s, 0] = X[b, 0] + ox
        x[s, 1] = X[b, 1] + oy
        x[s, 2] = X[b, 2] + oz
        v[s, 0] = V[b, 0] + wy * oz - wz * oy
        v[s, 1] = V[b, 1] + wz * ox - wx * oz
        v[s, 2] = V[b, 2] + wx * oy - wy * ox
        w[s, 0] = wx
        w[s, 1] = wy
        w[s, 2] = wz
        for d in range(3):  # the force pass reads these (no prediction for clump spheres)
            vp[s, d] = v[s, d]
            wp[s, d] = w[s, d]


@njit(cache=True, parallel=True, nogil=True)
def body_kick_drift(X, V, L, q, F, T, mass, inertia, dt, body_start, body_rows, offset, x, v, w,
                    x_ref, half_skin, vp, wp):
    """First half kick and drift of every body; returns how many spheres moved > skin/2."""
    nb = X.shape[0]
    moved = 0
    lim2 = half_skin * half_skin
    for b in prange(nb):
        h = 0.5 * dt / mass[b]
        for d in range(3):
            V[b, d] += h * F[b, d]
            L[b, d] += 0.5 * dt * T[b, d]
            X[b, d] += dt * V[b, d]
        p = rotate(q[b, 0], -q[b, 1], -q[b, 2], -q[b, 3], L[b, 0], L[b, 1], L[b, 2])
        pb = [p[0], p[1], p[2]]
        _free_rotation(q, b, pb, 2, inertia, 0.5 * dt)
        _free_rotation(q, b, pb, 1, inertia, 0.5 * dt)
        _free_rotation(q, b, pb, 0, inertia, dt)
        _free_rotation(q, b, pb, 1, inertia, 0.5 * dt)
        _free_rotation(q, b, pb, 2, inertia, 0.5 * dt)
        norm = math.sqrt(q[b, 0] ** 2 + q[b, 1] ** 2 + q[b, 2] ** 2 + q[b, 3] ** 2)
        for d in range(4):
            q[b, d] /= norm
        _place_spheres(b, X, V, L, q, inertia, body_start, body_rows, offset, x, v, w, vp, wp)
        for r in range(body_start[b], body_start[b + 1]):
            s = body_rows[r]
            dx = x[s, 0] - x_ref[s, 0]
            dy = x[s, 1] - x_ref[s, 1]
            dz = x[s, 2] - x_ref[s, 2]
            if dx * dx + dy * dy + dz * dz > lim2:
                moved += 1
    return moved


@njit(cache=True, parallel=True, nogil=True)
def body_gather_kick(X, V, L, q, F, T, mass, inertia, dt, gravity, body_start, body_rows, offset,
                     x, v, w, f, t, vp, wp, drag, roll_c, rolling):
    """Sum the component spheres' forces and torques about the centre of mass (plus gravity and
    air drag), second half kick, and refresh the sphere velocities. drag: per body
    1/2 rho_air C_d A (kg/m), A the frontal area of the volume-equivalent sphere, applied at the
    centre of mass (no torque) with V, the velocity its spheres' contacts were computed with;
    empty without air. roll_c: per sphere its EDEM rolling magnitude (gather_walls_kick's own_c);
    with rolling == 1 (edem) their sum acts against the body's own spin w, limited so that one
    step never more than stops it (the component of L along w, over dt), as for a sphere; with
    rolling == 4 (edem-hold) against the angular momentum the body would have after this step's
    kicks, limited to what stops it."""
    nb = X.shape[0]
    air = drag.shape[0] != 0
    for b in prange(nb):
        fx, fy, fz = mass[b] * gravity[0], mass[b] * gravity[1], mass[b] * gravity[2]
        if air:
            s = drag[b] * math.sqrt(V[b, 0] ** 2 + V[b, 1] ** 2 + V[b, 2] ** 2)
            fx -= s * V[b, 0]
            fy -= s * V[b, 1]
            fz -= s * V[b, 2]
        tx = ty = tz = 0.0
        for r in range(body_start[b], body_start[b + 1]):
            k = body_rows[r]
            rx, ry, rz = x[k, 0] - X[b, 0], x[k, 1] - X[b, 1], x[k, 2] - X[b, 2]
            fx += f[k, 0]
            fy += f[k, 1]
            fz += f[k, 2]
            tx += t[k, 0] + ry * f[k, 2] - rz * f[k, 1]
            ty += t[k, 1] + rz * f[k, 0] - rx * f[k, 2]
            tz += t[k, 2] + rx * f[k, 1] - ry * f[k, 0]
        if rolling == 1 or rolling == 4:  # edem, edem-hold (dem/kernels/laws.py codes)
            c_roll = 0.0
            for r in range(body_start[b], body_start[b + 1]):
                c_roll += roll_c[body_rows[r]]
            if rolling == 1:  # against the body's own spin w: stop at most the part of L along it
                k0 = body_rows[body_start[b]]
                wm = math.sqrt(w[k0, 0] ** 2 + w[k0, 1] ** 2 + w[k0, 2] ** 2)
                if c_roll > 0.0 and wm > 0.0:
                    ux, uy, uz = w[k0, 0] / wm, w[k0, 1] / wm, w[k0, 2] / wm
                    c = min(c_roll, max(L[b, 0] * ux + L[b, 1] * uy + L[b, 2] * uz, 0.0) / dt)
                    tx -= c * ux
                    ty -= c * uy
                    tz -= c * uz
            else:  # against the angular momentum the other torques leave after this step's kicks
                lx, ly, lz = L[b, 0] + dt * tx, L[b, 1] + dt * ty, L[b, 2] + dt * tz
                lm = math.sqrt(lx * lx + ly * ly + lz * lz)
                if c_roll > 0.0 and lm > 0.0:
                    c = min(c_roll, lm / dt)
                    tx -= c * lx / lm
                    ty -= c * ly / lm
                    tz -= c * lz / lm
        F[b, 0], F[b, 1], F[b, 2] = fx, fy, fz
        T[b, 0], T[b, 1], T[b, 2] = tx, ty, tz
        h = 0.5 * dt / mass[b]
        for d in range(3):
            V[b, d] += h * F[b, d]
            L[b, d] += 0.5 * dt * T[b, d]
        _place_spheres(b, X, V, L, q, inertia, body_start, body_rows, offset, x, v, w, vp, wp)
