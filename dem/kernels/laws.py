"""Pair laws of one contact, as numba functions of scalars (formulas in dem/contact.py).

`contact_law` composes the slots in the documented order: normal -> cohesion -> tangential ->
rolling. The normal n points from partner j to particle i; (vx, vy, vz) is the velocity of
i's contact point relative to j's; ir_i, ir_j are I + m R^2 of each side about the contact
point (a negative one marks a wall or a fixed sphere, of infinite inertia). History per contact:
hist[k, 0:3] the tangential spring (m), hist[k, 3:6] the EPSD rolling spring moment (N m), columns
that only "epsd" keeps (ContactModel.history_width).
The viscoelastic and cohesive terms are table columns that are 0 when off, so they cost a
multiply-add each and no history.

Returned: force on i (3), torque on i (3), torque on j (3), and the magnitudes c_i, c_j of
EDEM-model rolling torques, which the gather applies against each particle's own spin.
"""
from __future__ import annotations

import math

from numba import njit

from dem.contact import (P_BETA, P_COHESION, P_ESTAR, P_ETA_R, P_GSTAR, P_MU_R, P_MU_S, P_TANGENT_ROOT,
                          P_VISCOUS_TIME)

ROLL_OFF, ROLL_EDEM, ROLL_RELATIVE, ROLL_EPSD, ROLL_EDEM_HOLD = 0, 1, 2, 3, 4
_SQRT_5_6 = math.sqrt(5.0 / 6.0)


@njit(cache=True, inline="always")
def _project_keep_length(hx, hy, hz, nx, ny, nz):
    """Rotate a history vector into the plane normal to n, keeping its length."""
    old2 = hx * hx + hy * hy + hz * hz
    if old2 == 0.0:
        return 0.0, 0.0, 0.0
    dot = hx * nx + hy * ny + hz * nz
    px, py, pz = hx - dot * nx, hy - dot * ny, hz - dot * nz
    new2 = px * px + py * py + pz * pz
    if new2 == 0.0:
        return 0.0, 0.0, 0.0
    s = math.sqrt(old2 / new2)
    return px * s, py * s, pz * s


@njit(cache=True, inline="always")
def contact_law(nx, ny, nz, delta, a_i, a_j, r_star, m_star,
                vx, vy, vz, wix, wiy, wiz, wjx, wjy, wjz,
                ir_i, ir_j, hist, k, table, mi, mj, rolling, dt):
    e_star = table[mi, mj, P_ESTAR]
    g_star = table[mi, mj, P_GSTAR]
    beta = table[mi, mj, P_BETA]

    # --- normal: Hertz + EDEM viscous damping + Brilliantov's A S_n (no clipping: the contact
    # ends at zero overlap)
    sqrt_rd = math.sqrt(r_star * delta)
    fn_el = (4.0 / 3.0) * e_star * sqrt_rd * delta
    s_n = 2.0 * e_star * sqrt_rd
    vn = vx * nx + vy * ny + vz * nz
    damping = -2.0 * _SQRT_5_6 * beta * math.sqrt(s_n * m_star)  # EDEM's, of the normal stiffness
    gamma_n = damping + table[mi, mj, P_VISCOUS_TIME] * s_n
    fn = fn_el - gamma_n * vn
    fn_pos = fn if fn > 0.0 else 0.0  # the repulsive force: what the Coulomb cap and rolling see

    # --- cohesion: SJKR pull k pi R* delta (k = 0 unless the model's cohesion is "sjkr")
    fn -= table[mi, mj, P_COHESION] * math.pi * r_star * delta

    # --- tangential: Mindlin spring with history, damping, Coulomb cap
    vtx, vty, vtz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    hx, hy, hz = _project_keep_length(hist[k, 0], hist[k, 1], hist[k, 2], nx, ny, nz)
    hx += vtx * dt
    hy += vty * dt
    hz += vtz * dt
    s_t = 8.0 * g_star * sqrt_rd
    gamma_t = damping * table[mi, mj, P_TANGENT_ROOT]  # -2 sqrt(5/6) beta sqrt(S_t m*)
    ftx = -s_t * hx - gamma_t * vtx
    fty = -s_t * hy - gamma_t * vty
    ftz = -s_t * hz - gamma_t * vtz
    cap = table[mi, mj, P_MU_S] * fn_pos
    ft2 = ftx * ftx + fty * fty + ftz * ftz
    if ft2 > cap * cap:
        scale = cap / math.sqrt(ft2)
        ftx *= scale
        fty *= scale
        ftz *= scale
        if s_t > 0.0:  # the spring holds what the capped force implies (sliding)
            hx = -(ftx + gamma_t * vtx) / s_t
            hy = -(fty + gamma_t * vty) / s_t
            hz = -(ftz + gamma_t * vtz) / s_t
    hist[k, 0] = hx
    hist[k, 1] = hy
    hist[k, 2] = hz

    fx = fn * nx + ftx
    fy = fn * ny + fty
    fz = fn * nz + ftz
    # torques of the tangential force: contact point at -a_i n from i, +a_j n from j
    cx = ny * ftz - nz * fty
    cy = nz * ftx - nx * ftz
    cz = nx * fty - ny * ftx
    tix, tiy, tiz = -a_i * cx, -a_i * cy, -a_i * cz
    tjx, tjy, tjz = -a_j * cx, -a_j * cy, -a_j * cz

    # --- rolling
    c_i = 0.0
    c_j = 0.0
    mu_r = table[mi, mj, P_MU_R]
    if rolling == ROLL_EDEM or rolling == ROLL_EDEM_HOLD:
        c_i = mu_r * fn_pos * a_i
        c_j = mu_r * fn_pos * a_j
    elif rolling == ROLL_RELATIVE or rolling == ROLL_EPSD:
        rx, ry, rz = wix - wjx, wiy - wjy, wiz - wjz
        rn = rx * nx + ry * ny + rz * nz
        rx -= rn * nx
        ry -= rn * ny
        rz -= rn * nz
        if rolling == ROLL_RELATIVE:
            wr = math.sqrt(rx * rx + ry * ry + rz * rz)
            if wr > 0.0:
                m = mu_r * fn_el * r_star / wr
                tix -= m * rx
                tiy -= m * ry
                tiz -= m * rz
                tjx += m * rx
                tjy += m * ry
                tjz += m * rz
        else:
            k_r = 2.25 * s_n * mu_r * mu_r * r_star * r_star
            mx, my, mz = _project_keep_length(hist[k, 3], hist[k, 4], hist[k, 5], nx, ny, nz)
            mx -= k_r * rx * dt
            my -= k_r * ry * dt
            mz -= k_r * rz * dt
            m_max = mu_r * r_star * fn_el
            m2 = mx * mx + my * my + mz * mz
            dx = dy = dz = 0.0
            if m2 > m_max * m_max:  # fully mobilised: plastic, no damping
                s = m_max / math.sqrt(m2)
                mx *= s
                my *= s
                mz *= s
            else:
                # rolling inertia 1/I_r = 1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2); a wall or a
                # fixed sphere (ir < 0) adds 0
                inv_ir = (1.0 / ir_i if ir_i > 0.0 else 0.0) + (1.0 / ir_j if ir_j > 0.0 else 0.0)
                if k_r > 0.0 and inv_ir > 0.0:
                    c_r = 2.0 * table[mi, mj, P_ETA_R] * math.sqrt(k_r / inv_ir)
                    dx, dy, dz = -c_r * rx, -c_r * ry, -c_r * rz
            hist[k, 3] = mx
            hist[k, 4] = my
            hist[k, 5] = mz
            tix += mx + dx
            tiy += my + dy
            tiz += mz + dz
            tjx -= mx + dx
            tjy -= my + dy
            tjz -= mz + dz
    return fx, fy, fz, tix, tiy, tiz, tjx, tjy, tjz, c_i, c_j


@njit(cache=True, inline="always")
def wall_contact_law(i, nx, ny, nz, delta, wall_vx, wall_vy, wall_vz, vp, wp, radius, mass, moment, material,
                     wall_material, hist, k, table, rolling, dt):
    """contact_law for particle i against a wall of infinite mass moving at wall_v: R* = R_i,
    m* = m_i, lever arm R_i - delta. Returns force (3), torque (3) on i and its EDEM c_i."""
    a_i = radius[i] - delta
    vx = vp[i, 0] - wall_vx - a_i * (wp[i, 1] * nz - wp[i, 2] * ny)
    vy = vp[i, 1] - wall_vy - a_i * (wp[i, 2] * nx - wp[i, 0] * nz)
    vz = vp[i, 2] - wall_vz - a_i * (wp[i, 0] * ny - wp[i, 1] * nx)
    fx, fy, fz, tx, ty, tz, _tjx, _tjy, _tjz, c_i, _cj = contact_law(
        nx, ny, nz, delta, a_i, 0.0, radius[i], mass[i], vx, vy, vz,
        wp[i, 0], wp[i, 1], wp[i, 2], 0.0, 0.0, 0.0,
        moment[i] + mass[i] * a_i * a_i, -1.0, hist, k, table, material[i], wall_material, rolling, dt)
    return fx, fy, fz, tx, ty, tz, c_i
