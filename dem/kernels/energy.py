"""Energy stored in the Hertz normal springs (for energy-conservation checks and readouts)."""
from __future__ import annotations

import math

from numba import njit

from dem.contact import P_ESTAR
from dem.kernels.forces import _wall_contact


@njit(cache=True, nogil=True)
def hertz_elastic_energy(x, radius, material, nb_start, nb_j, table,
                         wall_kind, wall_geom, wall_mat):
    """Sum of 8/15 E* sqrt(R*) delta^2.5 over touching pairs and wall contacts, J."""
    total = 0.0
    n = x.shape[0]
    for i in range(n):
        for k in range(nb_start[i], nb_start[i + 1]):
            j = nb_j[k]
            d = math.sqrt((x[i, 0] - x[j, 0]) ** 2 + (x[i, 1] - x[j, 1]) ** 2 + (x[i, 2] - x[j, 2]) ** 2)
            rsum = radius[i] + radius[j]
            if d < rsum:
                r_star = radius[i] * radius[j] / rsum
                total += 8.0 / 15.0 * table[material[i], material[j], P_ESTAR] * math.sqrt(r_star) * (rsum - d) ** 2.5
        for wk in range(wall_kind.shape[0]):
            delta, _nx, _ny, _nz = _wall_contact(i, wk, x, radius, wall_kind, wall_geom)
            if delta > 0.0:
                total += 8.0 / 15.0 * table[material[i], wall_mat[wk], P_ESTAR] * math.sqrt(radius[i]) * delta ** 2.5
    return total
