"""The contact model: which part fills each slot, and the per-material-pair parameter table.

Slots, evaluated in this order on one contact record (dem/kernels/laws.py):
normal -> cohesion -> tangential -> rolling.

normal     Hertz with the EDEM Hertz–Mindlin (no slip) viscous damping:
           F_n = 4/3 E* sqrt(R*) delta^1.5,  S_n = 2 E* sqrt(R* delta),
           F_n^d = -2 sqrt(5/6) beta sqrt(S_n m*) v_n,  beta = ln e / sqrt(ln^2 e + pi^2).
           This damping gives the input restitution exactly (velocity independent) when the
           contact ends at zero overlap, which is what the kernel does (no force clipping).
           Plus, where the pair's dissipative time A > 0 (column P_VISCOUS_TIME), the
           viscoelastic term of Brilliantov et al. (1996, Phys. Rev. E 53, 5382):
           F_n^v = -A S_n v_n  (v_n < 0 approaching; A S_n = 3/2 A k sqrt(delta), with
           k = 4/3 E* sqrt(R*)), on top of EDEM's damping. Its relative size grows with
           A / contact time, and the contact time falls as v^-1/5, so e falls with impact speed.
           A = 0 leaves the law as it was.
cohesion   one of COHESION_MODELS:
  "off"      no cohesion (the pair's cohesion energy density must then be 0).
  "sjkr"     simplified JKR as in LIGGGHTS `cohesion sjkr`: while the spheres overlap,
             F_n -= k A_c, k the pair's cohesion energy density (J/m^3, column P_COHESION),
             A_c = pi a^2 = pi R* delta the Hertz contact area (a^2 = R* delta). LIGGGHTS
             takes the geometric intersection circle instead, ~ 2 pi R* delta at small
             overlap, so its cohesionEnergyDensity k_L gives the pull of k = 2 k_L here.
             Static overlap d under a load W: 4/3 E* sqrt(R*) d^1.5 - k pi R* d = W. The pull
             vanishes at delta = 0 (no long-range force, no extra history) and depends on delta
             only, so it is conservative: a contact is captured only when the damping removes
             the energy gained in the cohesive well, of depth k pi R* d_0^2 / 10 at
             d_0 = (3 pi k / (4 E*))^2 R*.
           The Coulomb cap and the rolling torques see the repulsive normal force only
           (Hertz + damping, before the pull). The tangential strength of an adhesive contact
           follows its contact area, which the repulsive part measures; with the net force, a
           cohesive contact resting at its equilibrium overlap (net force ~ 0) would have no
           friction at all while it is held together hardest.
tangential Mindlin no-slip: S_t = 8 G* sqrt(R* delta), F_t = -S_t xi (xi: the tangential spring,
           kept as history and rotated into the current tangent plane), damping
           -2 sqrt(5/6) beta sqrt(S_t m*) v_t, capped at mu_s F_n^rep (Coulomb; F_n^rep the
           positive part of Hertz + damping).
rolling    one of ROLLING_MODELS:
  "edem"     EDEM's standard rolling friction (default, the paper's engine):
             tau_i = -mu_r F_n^rep R_i w_i/|w_i|, w_i particle i's own angular velocity,
             R_i the distance from its centre to the contact point. Each particle's summed
             rolling torque C is limited so that in one step it cannot more than stop w_i
             (a constant torque otherwise flips w_i back and forth every step). As written,
             the torque resists only the spin a particle already has: a particle at rest gets
             none in the step a drive spins it up, so under a steady drive below the rolling
             onset it creeps, at a mean spin ~ |tau_drive| dt / (2 I) that grows with dt. A
             seed held at 70% of its rolling onset on steel turned 0.0099 / 0.0033 / 0.00099
             rad in 0.5 s at 0.3 / 0.1 / 0.03 of the Rayleigh time (tests/test_dem_incline.py),
             and piles flatten more the larger the step (README).
  "edem-hold" the same torque against the spin its other torques leave after the step,
             u = w_i + dt tau_other / I_i (clumps: their angular momentum), limited to what
             stops u: |tau_r| = min(C, I_i |u| / dt). Below the onset a particle at rest stays
             at rest (1e-19 rad in the test above), at any dt. A sphere balanced on another
             stays too: start such runs from a random fill, not the lifting cylinder's lattice
             (README, "The fill decides whether a held pile stands").
  "relative" Ai et al. (2011) type A, EDEM's RVD, LIGGGHTS's `cdt`: w_r = (w_i - w_j) projected
             on the tangent plane, tau_i = -mu_r F_n^el R* w_r/|w_r| = -tau_j, with the elastic
             Hertz force F_n^el as LIGGGHTS does.
  "epsd"     Ai et al. (2011) type C, elastic–plastic spring–dashpot (LIGGGHTS `epsd2`-like):
             k_r = 2.25 S_n mu_r^2 R*^2, M_k += -k_r w_r dt (history, kept in the tangent plane),
             |M_k| <= mu_r R* F_n^el, damping M_d = -2 eta_r sqrt(I_r k_r) w_r while the spring is
             not fully mobilised, I_r = 1/(1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2)).
  "off"      no rolling resistance.

force velocity, the velocity every velocity-dependent term sees (damping, the tangential
           spring's increment, the rolling direction, air drag), one of FORCE_VELOCITIES:
  "predicted"  (default) the half-kicked velocity plus another dt/2 a: at the positions' time, so the
             damping is second-order accurate. On a linear contact of frequency w and damping
             ratio zeta the step is stable for w dt < 2 (sqrt(1 + 4 zeta^2) - 2 zeta): the
             extrapolated velocity acts like twice the damping (dem.timestep.damped_step_limit).
  "half-step" the half-kicked velocity, as LIGGGHTS/LAMMPS's velocity Verlet: first order in
             the damping, stable for w dt < 2 (sqrt(1 + zeta^2) - zeta). The wider limit matters
             for strongly damped contacts (the viscoelastic term; README "The velocity the
             damping sees").
           Clump spheres always see their body's half-step velocity.

A fixed sphere (State.locked == 2) and a wall are partners of infinite mass: m* and I_r are
then the free side's.

Effective properties: 1/E* = (1-nu_i^2)/E_i + (1-nu_j^2)/E_j,
1/G* = 2(2-nu_i)(1+nu_i)/E_i + 2(2-nu_j)(1+nu_j)/E_j (EDEM's theory manual); R*, m* per contact.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.materials import MaterialSet

ROLLING_MODELS = {"off": 0, "edem": 1, "relative": 2, "epsd": 3, "edem-hold": 4}
COHESION_MODELS = {"off": 0, "sjkr": 1}
FORCE_VELOCITIES = {"predicted": 1.0, "half-step": 0.0}  # the share of dt/2 a added to the half-kicked v

# Column layout of the pair table (table[mat_i, mat_j, column]). P_COHESION: SJKR k (J/m^3,
# 0 unless the model's cohesion is "sjkr"); P_VISCOUS_TIME: Brilliantov A (s); P_TANGENT_ROOT:
# sqrt(S_t / S_n) = sqrt(4 G* / E*), derived from E* and G*, so the tangential damping is the
# normal one times a constant and the kernel takes one square root fewer per contact. New
# columns go last: numba's cache of a kernel that inlines the contact law (dem/kernels/mesh.py)
# is not invalidated when another file's constants change, so existing indices keep their meaning.
P_ESTAR, P_GSTAR, P_BETA, P_MU_S, P_MU_R, P_ETA_R, P_COHESION, P_VISCOUS_TIME, P_TANGENT_ROOT = range(9)
N_PAIR_COLUMNS = 9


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
    force_velocity: str = "predicted"

    def __post_init__(self):
        if self.rolling not in ROLLING_MODELS:
            raise ValueError(f"rolling model {self.rolling!r} unknown; choose one of {list(ROLLING_MODELS)}")
        if self.cohesion not in COHESION_MODELS:
            raise ValueError(f"cohesion model {self.cohesion!r} unknown; choose one of {list(COHESION_MODELS)}")
        if not (0.0 <= self.epsd_damping_ratio <= 1.0):
            raise ValueError(f"epsd damping ratio {self.epsd_damping_ratio} must lie in [0, 1]")
        if self.force_velocity not in FORCE_VELOCITIES:
            raise ValueError(f"force velocity {self.force_velocity!r} unknown; choose one of {list(FORCE_VELOCITIES)}")

    @property
    def rolling_code(self) -> int:
        return ROLLING_MODELS[self.rolling]

    @property
    def force_prediction(self) -> float:
        return FORCE_VELOCITIES[self.force_velocity]

    @property
    def history_width(self) -> int:
        """Columns of history a contact keeps: the tangential spring (0:3), then the EPSD rolling
        spring moment (3:6) under "epsd" only. The other models keep no rolling history, and a
        contact's history is read and written every step: unused columns are memory traffic."""
        return 6 if self.rolling == "epsd" else 3


def build_pair_table(materials: MaterialSet, model: ContactModel) -> np.ndarray:
    """table[i, j, column] for every pair of materials (walls included), symmetric in i, j.

    Pairs without parameters (e.g. steel–steel) get a zero row: they never touch. A cohesion
    energy density on the card with the model's cohesion "off" is refused rather than ignored.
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
            table[i, j, P_TANGENT_ROOT] = math.sqrt(4.0 * g_star / e_star)
            table[i, j, P_BETA] = damping_ratio_from_restitution(p.restitution)
            table[i, j, P_MU_S] = p.static_friction
            table[i, j, P_MU_R] = p.rolling_friction
            table[i, j, P_ETA_R] = model.epsd_damping_ratio
            if p.cohesion_energy_density > 0.0 and model.cohesion == "off":
                raise ValueError(f"pair {key[0]}-{key[1]} has cohesion_energy_density = {p.cohesion_energy_density} "
                                 f"J/m3 but the contact model's cohesion is 'off': use ContactModel(cohesion='sjkr') "
                                 f"or set the energy density to 0")
            table[i, j, P_COHESION] = p.cohesion_energy_density if model.cohesion == "sjkr" else 0.0
            table[i, j, P_VISCOUS_TIME] = p.viscous_time_s
    return table
