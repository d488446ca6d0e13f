"""Force kernels: the pair pass over the half list and the per-particle gather with walls.

Step order inside a step (dem/simulation.py): kick_drift -> pair_forces -> gather_walls_kick.
pair_forces writes each contact's result into its own list slot; gather_walls_kick then sums,
per particle, its own slots, the slots where it is the partner (with Newton's third law), its
wall contacts, gravity and air drag, applies the EDEM rolling limiter, and finishes the
velocity-Verlet kick. No thread writes another particle's data.

locked: 0 free, 1 rotation held at zero, 2 fixed in space (no motion at all; it still pushes on
its partners, as a partner of infinite mass, and its f reports the load it carries). Two
fixed spheres do not interact.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from dem.kernels.laws import ROLL_EDEM, ROLL_EDEM_HOLD, ROLL_EPSD, contact_law, wall_contact_law

WALL_PLANE, WALL_CYLINDER = 0, 1
# wall geometry row: plane    -> point (0:3), unit normal (3:6)
#                    cylinder -> base centre (0:3), unit axis (3:6), radius (6), length (7)


@njit(cache=True, parallel=True, nogil=True)
def pair_forces(x, vp, wp, radius, mass, moment, material, locked, nb_start, nb_j, hist, table, rolling, dt,
                own_f, own_t, own_c, out_f, out_tj, out_c, touching):
    """Every listed pair's contact. The owner's share is summed into own_* (its own row);
    the partner's (-force, torque, rolling magnitude) goes to the pair's slot for the gather.
    vp, wp: velocities predicted to the positions' time (v lags x by half a step)."""
    n = x.shape[0]
    for i in prange(n):
        sfx = sfy = sfz = stx = sty = stz = sc = 0.0
        fixed_i = locked[i] == 2
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            rx = x[i, 0] - x[j, 0]
            ry = x[i, 1] - x[j, 1]
            rz = x[i, 2] - x[j, 2]
            d2 = rx * rx + ry * ry + rz * rz
            rsum = radius[i] + radius[j]
            if d2 >= rsum * rsum or d2 == 0.0 or (fixed_i and locked[j] == 2):
                if touching[k]:  # the contact just ended: its history goes
                    touching[k] = 0
                    for c in range(hist.shape[1]):
                        hist[k, c] = 0.0
                continue
            touching[k] = 1
            d = math.sqrt(d2)
            inv_d = 1.0 / d
            nx, ny, nz = rx * inv_d, ry * inv_d, rz * inv_d
            delta = rsum - d
            a_i = radius[i] - 0.5 * delta
            a_j = radius[j] - 0.5 * delta
            r_star = radius[i] * radius[j] / rsum
            ir_i = ir_j = 0.0  # only the EPSD damping reads them: not worth moment[j]'s load elsewhere
            if rolling == ROLL_EPSD:
                ir_i = moment[i] + mass[i] * a_i * a_i
                ir_j = moment[j] + mass[j] * a_j * a_j
            if locked[j] == 2:  # a fixed partner has infinite mass and inertia, like a wall
                m_star = mass[i]
                ir_j = -1.0
            elif fixed_i:
                m_star = mass[j]
                ir_i = -1.0
            else:
                m_star = mass[i] * mass[j] / (mass[i] + mass[j])
            # contact-point velocity of i relative to j: v_i - v_j - (a_i w_i + a_j w_j) x n
            sx = a_i * wp[i, 0] + a_j * wp[j, 0]
            sy = a_i * wp[i, 1] + a_j * wp[j, 1]
            sz = a_i * wp[i, 2] + a_j * wp[j, 2]
            vx = vp[i, 0] - vp[j, 0] - (sy * nz - sz * ny)
            vy = vp[i, 1] - vp[j, 1] - (sz * nx - sx * nz)
            vz = vp[i, 2] - vp[j, 2] - (sx * ny - sy * nx)
            fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, ci, cj = contact_law(
                nx, ny, nz, delta, a_i, a_j, r_star, m_star, vx, vy, vz,
                wp[i, 0], wp[i, 1], wp[i, 2], wp[j, 0], wp[j, 1], wp[j, 2],
                ir_i, ir_j, hist, k, table, material[i], material[j], rolling, dt)
            sfx += fx
            sfy += fy
            sfz += fz
            stx += tix
            sty += tiy
            stz += tiz
            sc += ci
            out_f[k, 0] = fx
            out_f[k, 1] = fy
            out_f[k, 2] = fz
            out_tj[k, 0] = tjx
            out_tj[k, 1] = tjy
            out_tj[k, 2] = tjz
            out_c[k] = cj
        own_f[i, 0] = sfx
        own_f[i, 1] = sfy
        own_f[i, 2] = sfz
        own_t[i, 0] = stx
        own_t[i, 1] = sty
        own_t[i, 2] = stz
        own_c[i] = sc


@njit(cache=True, inline="always")
def _plane_height(i, x, g):
    """Signed distance of particle i's centre from the plane of geometry row g (+ on its side)."""
    return (x[i, 0] - g[0]) * g[3] + (x[i, 1] - g[1]) * g[4] + (x[i, 2] - g[2]) * g[5]


@njit(cache=True, inline="always")
def _wall_contact(i, wk, x, radius, wall_kind, wall_geom):
    """(overlap, normal from wall to particle); overlap <= 0 means no contact."""
    g = wall_geom[wk]
    if wall_kind[wk] == WALL_PLANE:
        s = _plane_height(i, x, g)
        if s <= 0.0:  # behind the plane: not a contact (the plane is one-sided)
            return -1.0, 0.0, 0.0, 0.0
        return radius[i] - s, g[3], g[4], g[5]
    # thin-walled finite cylinder: closest point of the shell r = R, 0 <= t <= L
    px, py, pz = x[i, 0] - g[0], x[i, 1] - g[1], x[i, 2] - g[2]
    t = px * g[3] + py * g[4] + pz * g[5]
    qx, qy, qz = px - t * g[3], py - t * g[4], pz - t * g[5]
    r = math.sqrt(qx * qx + qy * qy + qz * qz)
    if r == 0.0:
        return -1.0, 0.0, 0.0, 0.0
    tc = min(max(t, 0.0), g[7])
    dr = r - g[6]
    dt_ = t - tc
    ex = dr * qx / r + dt_ * g[3]
    ey = dr * qy / r + dt_ * g[4]
    ez = dr * qz / r + dt_ * g[5]
    dist = math.sqrt(ex * ex + ey * ey + ez * ez)
    if dist == 0.0:
        return -1.0, 0.0, 0.0, 0.0
    return radius[i] - dist, ex / dist, ey / dist, ez / dist


@njit(cache=True, nogil=True)
def wall_candidates(x, radius, wall_kind, wall_geom, skin, wall_hist, wall_touching):
    """For each particle, the walls it could touch before the next rebuild (CSR: walls of i are
    cand[start[i]:start[i+1]], ascending). A rebuild comes before a particle or a wall has moved
    skin/2, so a particle farther than r + skin from a wall (or more than skin behind a plane)
    cannot reach it; the gather evaluates only the candidates, in the order it evaluated all
    walls, so the sums are the same. The history of every other (particle, wall) entry is
    cleared here: it cannot be in contact."""
    n = x.shape[0]
    nw = wall_kind.shape[0]
    near = np.zeros(n * nw, dtype=np.uint8)
    for i in range(n):
        for wk in range(nw):
            if wall_kind[wk] == WALL_PLANE:
                s = _plane_height(i, x, wall_geom[wk])
                reach = -skin < s < radius[i] + skin
            else:
                delta, _nx, _ny, _nz = _wall_contact(i, wk, x, radius, wall_kind, wall_geom)
                # delta = r - dist; -1 also marks the points where the normal is undefined (on
                # the axis, on the shell itself): those are kept, which costs nothing
                reach = delta > -skin or delta == -1.0
            hk = i * nw + wk
            if reach:
                near[hk] = 1
            else:
                wall_touching[hk] = 0
                for c in range(wall_hist.shape[1]):
                    wall_hist[hk, c] = 0.0
    start = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        c = 0
        for wk in range(nw):
            c += near[i * nw + wk]
        start[i + 1] = start[i] + c
    cand = np.empty(start[n], dtype=np.int64)
    for i in range(n):
        r = start[i]
        for wk in range(nw):
            if near[i * nw + wk]:
                cand[r] = wk
                r += 1
    return start, cand


@njit(cache=True, parallel=True, nogil=True)
def gather_walls_kick(x, v, w, vp, wp, f, t, radius, mass, moment, material, locked, body,
                      rev_start, rev_k, own_f, own_t, own_c, out_f, out_tj, out_c, touching,
                      wall_start, wall_cand, wall_kind, wall_geom, wall_vel, wall_mat, wall_hist, wall_touching,
                      mesh_f, mesh_t, mesh_c, table, rolling, dt, gravity, drag):
    """On return own_c[i] of a clump sphere holds its summed EDEM rolling magnitude (pairs,
    walls, meshes), which body_gather_kick applies against the body's spin.
    drag: per sphere 1/2 rho_air C_d pi r^2 (kg/m), 0 for clump and fixed spheres (a body
    has its own); empty without air, which skips it. The drag -drag |vp| vp uses the velocity
    the contacts see."""
    n = x.shape[0]
    nw = wall_kind.shape[0]
    air = drag.shape[0] != 0
    for i in prange(n):
        free = body[i] < 0  # a clump sphere's gravity and kick belong to its body
        fx = own_f[i, 0] + (mass[i] * gravity[0] if free else 0.0)
        fy = own_f[i, 1] + (mass[i] * gravity[1] if free else 0.0)
        fz = own_f[i, 2] + (mass[i] * gravity[2] if free else 0.0)
        tx, ty, tz = own_t[i, 0], own_t[i, 1], own_t[i, 2]
        c_roll = own_c[i]
        for r in range(rev_start[i], rev_start[i + 1]):
            k = rev_k[r]
            if touching[k]:
                fx -= out_f[k, 0]
                fy -= out_f[k, 1]
                fz -= out_f[k, 2]
                tx += out_tj[k, 0]
                ty += out_tj[k, 1]
                tz += out_tj[k, 2]
                c_roll += out_c[k]
        for r in range(wall_start[i], wall_start[i + 1]):  # the walls within reach (wall_candidates)
            wk = wall_cand[r]
            delta, nx, ny, nz = _wall_contact(i, wk, x, radius, wall_kind, wall_geom)
            hk = i * nw + wk
            if delta <= 0.0:
                if wall_touching[hk]:  # the contact just ended: its history goes
                    wall_touching[hk] = 0
                    for c in range(wall_hist.shape[1]):
                        wall_hist[hk, c] = 0.0
                continue
            wall_touching[hk] = 1
            wfx, wfy, wfz, tix, tiy, tiz, ci = wall_contact_law(
                i, nx, ny, nz, delta, wall_vel[wk, 0], wall_vel[wk, 1], wall_vel[wk, 2], vp, wp, radius, mass,
                moment, material, wall_mat[wk], wall_hist, hk, table, rolling, dt)
            fx += wfx
            fy += wfy
            fz += wfz
            tx += tix
            ty += tiy
            tz += tiz
            c_roll += ci
        if mesh_f.shape[0]:  # triangle-mesh contacts, summed per particle by mesh_forces
            fx += mesh_f[i, 0]
            fy += mesh_f[i, 1]
            fz += mesh_f[i, 2]
            tx += mesh_t[i, 0]
            ty += mesh_t[i, 1]
            tz += mesh_t[i, 2]
            c_roll += mesh_c[i]
        if air:  # quadratic drag of still air
            s = drag[i] * math.sqrt(vp[i, 0] ** 2 + vp[i, 1] ** 2 + vp[i, 2] ** 2)
            fx -= s * vp[i, 0]
            fy -= s * vp[i, 1]
            fz -= s * vp[i, 2]
        if not free:  # a clump's EDEM rolling torque acts against its body's spin: body_gather_kick
            own_c[i] = c_roll
        elif (rolling == ROLL_EDEM or rolling == ROLL_EDEM_HOLD) and c_roll > 0.0:
            # edem: against the spin w the particle has (EDEM's formula), never more than stops it
            # in one step (else it flips every step). edem-hold: against the spin its other
            # torques leave after this step's kicks (w is the half-step spin, the torque acts on
            # it over dt), so a particle held below its rolling onset stays at rest; against w
            # alone it gets no resistance in the step a drive spins it up and creeps at a rate
            # that grows with dt (dem/contact.py)
            ux, uy, uz = w[i, 0], w[i, 1], w[i, 2]
            if rolling == ROLL_EDEM_HOLD:
                ux += dt * tx / moment[i]
                uy += dt * ty / moment[i]
                uz += dt * tz / moment[i]
            um = math.sqrt(ux * ux + uy * uy + uz * uz)
            if um > 0.0:
                c = min(c_roll, moment[i] * um / dt)
                tx -= c * ux / um
                ty -= c * uy / um
                tz -= c * uz / um
        if locked[i]:  # a held rotation has no torque to predict a spin from
            tx = ty = tz = 0.0
        f[i, 0] = fx
        f[i, 1] = fy
        f[i, 2] = fz
        t[i, 0] = tx
        t[i, 1] = ty
        t[i, 2] = tz
        if not free or locked[i] == 2:
            continue
        h = 0.5 * dt / mass[i]
        v[i, 0] += h * fx
        v[i, 1] += h * fy
        v[i, 2] += h * fz
        if locked[i]:
            w[i, 0] = w[i, 1] = w[i, 2] = 0.0
        else:
            hr = 0.5 * dt / moment[i]
            w[i, 0] += hr * tx
            w[i, 1] += hr * ty
            w[i, 2] += hr * tz


@njit(cache=True, parallel=True, nogil=True)
def kick_drift(x, v, w, f, t, mass, moment, locked, body, x_ref, dt, half_skin, vp, wp, predict):
    """First half kick and drift of the free spheres (clump spheres follow their bodies; fixed
    ones stay put at zero velocity), and the velocities the force pass sees: predicted to the
    new positions' time (predict = 1) or the half-step ones (predict = 0, dem.contact
    FORCE_VELOCITIES); returns how many moved > skin/2 since the list was built."""
    n = x.shape[0]
    moved = 0
    lim2 = half_skin * half_skin
    for i in prange(n):
        if body[i] >= 0:
            continue
        if locked[i] == 2:
            for d in range(3):
                v[i, d] = w[i, d] = vp[i, d] = wp[i, d] = 0.0
            continue
        h = 0.5 * dt / mass[i]
        v[i, 0] += h * f[i, 0]
        v[i, 1] += h * f[i, 1]
        v[i, 2] += h * f[i, 2]
        hp = predict * h
        vp[i, 0] = v[i, 0] + hp * f[i, 0]
        vp[i, 1] = v[i, 1] + hp * f[i, 1]
        vp[i, 2] = v[i, 2] + hp * f[i, 2]
        if locked[i]:
            w[i, 0] = w[i, 1] = w[i, 2] = 0.0
            wp[i, 0] = wp[i, 1] = wp[i, 2] = 0.0
        else:
            hr = 0.5 * dt / moment[i]
            w[i, 0] += hr * t[i, 0]
            w[i, 1] += hr * t[i, 1]
            w[i, 2] += hr * t[i, 2]
            hrp = predict * hr
            wp[i, 0] = w[i, 0] + hrp * t[i, 0]
            wp[i, 1] = w[i, 1] + hrp * t[i, 1]
            wp[i, 2] = w[i, 2] + hrp * t[i, 2]
        x[i, 0] += dt * v[i, 0]
        x[i, 1] += dt * v[i, 1]
        x[i, 2] += dt * v[i, 2]
        dx = x[i, 0] - x_ref[i, 0]
        dy = x[i, 1] - x_ref[i, 1]
        dz = x[i, 2] - x_ref[i, 2]
        if dx * dx + dy * dy + dz * dz > lim2:
            moved += 1
    return moved
