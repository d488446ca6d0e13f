"""The contact model: which part fills each slot, and the per-material-pair parameter table.

Slots, evaluated in this order on one contact record (dem/kernels/contact_laws.py):
normal -> cohesion -> tangential -> rolling, so the Coulomb cap sees the cohesive normal force.

normal     Hertz with the EDEM Hertz–Mindlin (no slip) viscous damping:
           F_n = 4/3 E* sqrt(R*) delta^1.5,  S_n = 2 E* sqrt(R* delta),
           F_n^d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n,  beta = ln e / sqrt(ln^2 e + pi^2).
           This damping gives the input restitution exactly (velocity independent) when the
           contact ends at zero overlap, which is what the kernel does (no force clipping).
cohesion   "off" (the slot exists; a later part adds surface energy).
tangential Mindlin no-slip: S_t = 8 G* sqrt(R* delta), F_t = -S_t xi (xi: the tangential spring,
           kept as history and rotated into the current tangent plane), damping
           -2 sqrt(5/6) beta sqrt(S_t m*) v_t, capped at mu_s |F_n| (Coulomb).
rolling    one of ROLLING_MODELS:
  "edem"     EDEM's standard rolling friction (default, the paper's engine):
             tau_i = -mu_r |F_n| R_i w_i/|w_i|, w_i particle i's own angular velocity,
             R_i the distance from its centre to the contact point. Each particle's summed
             rolling torque is limited so that in one step it cannot more than stop w_i
             (a constant torque otherwise flips w_i back and forth every step).
  "relative" Ai et al. (2011) type A, EDEM's RVD, LIGGGHTS's `cdt`: w_r = (w_i - w_j) projected
             on the tangent plane, tau_i = -mu_r F_n^el R* w_r/|w_r| = -tau_j, with the elastic
             Hertz force F_n^el as LIGGGHTS does.
  "epsd"     Ai et al. (2011) type C, elastic–plastic spring–dashpot (LIGGGHTS `epsd2`-like):
             k_r = 2.25 S_n mu_r^2 R*^2, M_k += -k_r w_r dt (history, kept in the tangent plane),
             |M_k| <= mu_r R* F_n^el, damping M_d = -2 eta_r sqrt(I_r k_r) w_r while the spring is
             not fully mobilised, I_r = 1/(1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2)).
  "off"      no rolling resistance.

Effective properties: 1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j,
1/G* = 2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j (EDEM's theory manual); R*, m* per contact.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.materials import MaterialSet

ROLLING_MODELS = {"off": 0, "edem": 1, "relative": 2, "epsd": 3}
COHESION_MODELS = {"off": 0}

# Column layout of the pair table (table[mat_i, mat_j, column]).
P_ESTAR, P_GSTAR, P_BETA, P_MU_S, P_MU_R, P_ETA_R, P_COHESION = range(7)
N_PAIR_COLUMNS = 7


def damping_ratio_from_restitution(e: float) -> float:
    """EDEM's beta = ln e / sqrt(ln^2 e + pi^2) (negative for e < 1; 0 for e = 1)."""
    if not (0.0 < e <= 1.0):
        raise ValueError(f"restitution {e} must lie in (0, 1]")
    if e == 1.0:
        return 0.0
    le = math.log(e)
    return le / math.sqrt(le * le + math.pi * math.pi)


def effective_moduli(nu_i: float, e_i: float, nu_j: float, e_j: float) -> tuple[float, float]:
    """(E*, G*) of a pair from Poisson's ratios and Young's moduli."""
    e_star = 1.0 / ((1 - nu_i**2) / e_i + (1 - nu_j**2) / e_j)
    g_star = 1.0 / (2 * (2 - nu_i) * (1 + nu_i) / e_i + 2 * (2 - nu_j) * (1 + nu_j) / e_j)
    return e_star, g_star


@dataclass(frozen=True)
class ContactModel:
    """Which part fills each slot; values live in the pair table, not here."""

    rolling: str = "edem"
    cohesion: str = "off"
    epsd_damping_ratio: float = 0.3  # eta_r of type C (Ai et al. 2011 recommend 0.3)

    def __post_init__(self):
        if self.rolling not in ROLLING_MODELS:
            raise ValueError(f"rolling model {self.rolling!r} unknown; choose one of {list(ROLLING_MODELS)}")
        if self.cohesion not in COHESION_MODELS:
            raise ValueError(f"cohesion model {self.cohesion!r} unknown; choose one of {list(COHESION_MODELS)}")
        if not (0.0 <= self.epsd_damping_ratio <= 1.0):
            raise ValueError(f"epsd damping ratio {self.epsd_damping_ratio} must lie in [0, 1]")

    @property
    def rolling_code(self) -> int:
        return ROLLING_MODELS[self.rolling]


def build_pair_table(materials: MaterialSet, model: ContactModel) -> np.ndarray:
    """table[i, j, column] for every pair of materials (walls included), symmetric in i, j.

    Pairs without parameters (e.g. steel–steel) get a zero row: they never touch.
    """
    n = len(materials.materials)
    table = np.zeros((n, n, N_PAIR_COLUMNS))
    for i, mi in enumerate(materials.materials):
        for j, mj in enumerate(materials.materials):
            key = tuple(sorted((mi.name, mj.name)))
            if key not in materials.pairs:
                continue
            p = materials.pairs[key]
            e_star, g_star = effective_moduli(mi.poisson_ratio, mi.youngs_modulus_pa,
                                              mj.poisson_ratio, mj.youngs_modulus_pa)
            table[i, j, P_ESTAR] = e_star
            table[i, j, P_GSTAR] = g_star
            table[i, j, P_BETA] = damping_ratio_from_restitution(p.restitution)
            table[i, j, P_MU_S] = p.static_friction
            table[i, j, P_MU_R] = p.rolling_friction
            table[i, j, P_ETA_R] = model.epsd_damping_ratio
    return table
