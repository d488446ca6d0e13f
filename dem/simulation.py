"""The Simulation: owns state, contact model, walls, neighbour list and timestep.

One step, always in this order:
  1. kick_drift       v += dt/2 a, w += dt/2 alpha, x += dt v   (velocity Verlet, first half)
     body_kick_drift  the same for clumps (NO_SQUISH rotation); their sphere rows are placed
  2. walls advance    moving walls translate by their velocity times dt
  3. rebuild?         when a particle, a wall or a mesh moved more than skin/2 since the last
                      list: sort by cell, rebuild the half list (history matched by particle
                      id) and each particle's walls within reach
  4. pair_forces      every listed pair's contact (history updated in place)
  5. gather_walls_kick  per particle: sum pair results, walls within reach, gravity, air drag;
                        second half kick
     body_gather_kick   per clump: sum its spheres' forces and torques, gravity, air drag; second
                        half kick
  6. observers        read-only callbacks `(step, state)` every `every` steps
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numba
import numpy as np

from dem.contact import P_BETA, P_TANGENT_ROOT, P_VISCOUS_TIME, ContactModel, build_pair_table
from dem.effects import Air
from dem.kernels.energy import hertz_elastic_energy
from dem.kernels.forces import gather_walls_kick, kick_drift, pair_forces, wall_candidates
from dem.clumps import Bodies
from dem.kernels.neighbors import (body_rows_csr, build_half_list, build_reverse, cell_grid, match_history,
                                   sort_by_cell)
from dem.kernels.mesh import build_candidates, mesh_forces
from dem.kernels.rigid import body_gather_kick, body_kick_drift
from dem.materials import MaterialSet
from dem.state import State
from dem.timestep import check_timestep, clump_step_ratio, critical_rayleigh_time, rayleigh_time
from dem.walls import WallSet

SERIAL_BELOW = 1500  # spheres: below this a step is too short for starting threads to pay (a chosen bound)


class SimulationDiverged(RuntimeError):
    """The run produced NaN or runaway speeds; `last_good_state` holds the last checked state."""

    def __init__(self, message: str, last_good_state: State, last_good_step: int):
        super().__init__(message)
        self.last_good_state = last_good_state
        self.last_good_step = last_good_step

    def __reduce__(self):
        # an exception is pickled as its class and args; this one needs all three to come back
        # whole from a worker process (else the pool breaks and the message is lost)
        return (type(self), (str(self), self.last_good_state, self.last_good_step))


@dataclass
class _Observer:
    callback: Callable[[int, State], None]
    every: int


@dataclass
class NeighbourList:
    start: np.ndarray
    partner: np.ndarray
    rev_start: np.ndarray
    rev_k: np.ndarray
    hist: np.ndarray
    ids: np.ndarray       # particle ids of the rows the list indexes (history is matched by them)
    builds: int = 0
    out_f: np.ndarray = field(default=None)    # per pair: force on the owner (partner gets -)
    out_tj: np.ndarray = field(default=None)   # per pair: torque on the partner
    out_c: np.ndarray = field(default=None)    # per pair: partner's EDEM rolling magnitude
    touching: np.ndarray = field(default=None)


class Simulation:
    def __init__(self, state: State, materials: MaterialSet, model: ContactModel = ContactModel(),
                 walls=(), gravity=(0.0, 0.0, -9.81), dt: float | None = None,
                 dt_fraction: float = 0.2, skin: float | None = None,
                 max_speed_m_s: float = 50.0, divergence_check_every: int = 200, bodies: Bodies | None = None,
                 threads: int | None = None, air: Air | None = None, body_volumes_m3=None):
        """threads: numba threads for this simulation's run(); default all cores, but one for
        systems under SERIAL_BELOW spheres, where starting threads costs more than it saves.
        air: still air giving every free sphere and clump quadratic drag (None: vacuum).
        body_volumes_m3: (n_bodies,) clump volumes for their drag area; default mass over the
        density of the clump's material (right when the template was built at that density)."""
        if state.n == 0:
            raise ValueError("the simulation needs at least one particle")
        n_bodies = int(state.body.max()) + 1 if state.n else 0
        if n_bodies > 0 and (bodies is None or bodies.n != n_bodies):
            raise ValueError(f"the state has spheres of {n_bodies} clumps: pass their Bodies (dem.clumps.clump_state)")
        _check_locked(state)
        if air is not None and not isinstance(air, Air):
            raise ValueError(f"air must be a dem.effects.Air (or None for vacuum), got {type(air).__name__}")
        self.air = air
        self.bodies = bodies if bodies is not None else _no_bodies()
        materials.validate()
        self.materials = materials
        self.model = model
        self.state = state
        self.walls = WallSet(walls, materials.index)
        self.gravity = np.asarray(gravity, dtype=np.float64)
        self.table = build_pair_table(materials, model)
        self._check_pairs()
        self.t_rayleigh = critical_rayleigh_time(state.radius, state.material, materials.materials)
        # the critical time dt_fraction counts in: the Rayleigh time, shortened where a clump's
        # rigid modes need less than its smallest sphere's (dem.timestep.clump_step_ratio)
        self.t_critical = min(self.t_rayleigh, self._clump_critical_time())
        if dt is None:
            if not (0 < dt_fraction <= 1):
                raise ValueError(f"dt_fraction {dt_fraction} must lie in (0, 1]")
            dt = dt_fraction * self.t_critical
        check_timestep(dt, self.t_critical, clumps=self.t_critical < self.t_rayleigh)
        self.dt = float(dt)
        self.skin = float(skin) if skin is not None else 0.3 * 2.0 * float(state.radius.min())
        if self.skin <= 0:
            raise ValueError(f"neighbour skin {self.skin} m must be > 0")
        if threads is not None and not (1 <= threads <= numba.config.NUMBA_NUM_THREADS):
            raise ValueError(f"threads must lie in 1..{numba.config.NUMBA_NUM_THREADS}")
        self.threads = threads if threads is not None else (1 if state.n < SERIAL_BELOW else None)
        self.max_speed_m_s = float(max_speed_m_s)
        self.divergence_check_every = int(divergence_check_every)
        self.step_count = 0
        self.time = 0.0
        self.wall_hist = np.zeros((state.n * max(len(self.walls), 1), self._hist_width))
        self._observers: list[_Observer] = []
        self.nlist: NeighbourList | None = None
        self._x_ref = None
        self._body_volumes_m3 = body_volumes_m3
        self._set_body_drag()
        self._rebuild()

    @property
    def model(self) -> ContactModel:
        return self._model

    @model.setter
    def model(self, model: ContactModel) -> None:
        """A model may be swapped between steps (the kernels read it every step). One that keeps
        more contact history than the arrays hold (ContactModel.history_width) widens them with
        zero columns: its rolling springs start unloaded, as a new contact's do."""
        self._model = model
        if model.history_width > getattr(self, "_hist_width", 0):
            self._hist_width = model.history_width
            if getattr(self, "nlist", None) is not None:
                self.wall_hist = _with_width(self.wall_hist, self._hist_width)
                self.nlist.hist = _with_width(self.nlist.hist, self._hist_width)
                if getattr(self, "_mesh_cand", None) is not None:
                    start, tri, hist = self._mesh_cand
                    self._mesh_cand = (start, tri, _with_width(hist, self._hist_width))

    # ---- set-up checks -------------------------------------------------------------------
    def _materials_present(self) -> tuple[list[int], list[int]]:
        """Material indices of the particles, and of the walls and meshes."""
        used = sorted(set(int(m) for m in np.unique(self.state.material)))
        walls = sorted(set(int(m) for m in self.walls.mat) | set(int(m) for m in self.walls.mesh_mat))
        return used, walls

    def _check_pairs(self):
        names = [m.name for m in self.materials.materials]
        used, wall_mats = self._materials_present()
        if max(used) >= len(names) or min(used) < 0:
            raise ValueError(f"particle material index out of range 0..{len(names) - 1}")
        for a in used:
            for b in used + wall_mats:
                if self.table[a, b, 0] == 0.0:
                    raise ValueError(f"no contact parameters for pair {names[a]}-{names[b]}: add them to the material card")

    def _clump_critical_time(self) -> float:
        """Smallest T_R(material, smallest sphere) x clump_step_ratio over the clumps, damped as
        against the most dissipative partner present (inf without clumps). Ratios are a shape's,
        so each shape (up to scale) is analysed once."""
        s, b = self.state, self.bodies
        if not b.n:
            return math.inf
        partners = sorted(set().union(*self._materials_present()))
        order = np.argsort(s.body, kind="stable")
        first = np.searchsorted(s.body[order], np.arange(b.n + 1))
        ratios: dict = {}
        best = math.inf
        for body in range(b.n):
            rows = order[first[body]:first[body + 1]]
            i = int(s.material[rows[0]])
            mat = self.materials.materials[i]
            r_max = float(s.radius[rows].max())
            rho = mat.density_kg_m3
            key = (i, np.round(s.offset[rows] / r_max, 9).tobytes(), np.round(s.radius[rows] / r_max, 9).tobytes(),
                   round(b.mass[body] / (rho * r_max**3), 9), np.round(b.inertia[body] / (rho * r_max**5), 9).tobytes())
            if key not in ratios:
                ratios[key] = min(clump_step_ratio(s.offset[rows], s.radius[rows], b.mass[body], b.inertia[body], rho,
                                                   self.table[i, j, P_BETA], self.table[i, j, P_TANGENT_ROOT] ** 2,
                                                   self.model.force_velocity) for j in partners)
            best = min(best, ratios[key] * rayleigh_time(float(s.radius[rows].min()), mat))
        return best

    # ---- air drag ----------------------------------------------------------------------
    def _half_rho_cd(self) -> float:
        return 0.0 if self.air is None else 0.5 * self.air.density_kg_m3 * self.air.drag_coefficient

    def _set_sphere_drag(self) -> None:
        """Per-row drag coefficient 1/2 rho C_d pi r^2 (kg/m) of the free, unfixed spheres,
        recomputed after each re-sort (rows move); empty without air (the kernel skips it)."""
        s = self.state
        if self._half_rho_cd() == 0.0:
            self._drag = np.zeros(0)
            return
        moving = (s.body < 0) & (s.locked != 2)
        self._drag = np.where(moving, self._half_rho_cd() * math.pi * s.radius**2, 0.0)

    def _set_body_drag(self) -> None:
        """Per-clump 1/2 rho C_d pi r_eq^2, r_eq the radius of the sphere of the clump's volume."""
        b, s = self.bodies, self.state
        if self._half_rho_cd() == 0.0 or not b.n:
            self._body_drag = np.zeros(0)
            return
        if self._body_volumes_m3 is not None:
            volume = np.asarray(self._body_volumes_m3, dtype=np.float64).reshape(-1)
            if volume.shape != (b.n,) or not np.all(volume > 0) or not np.all(np.isfinite(volume)):
                raise ValueError(f"body_volumes_m3 must hold {b.n} positive volumes (m^3), one per clump")
        else:
            bodies_of_rows, first_row = np.unique(s.body[s.body >= 0], return_index=True)
            material = s.material[s.body >= 0][first_row]
            density = np.array([self.materials.materials[int(m)].density_kg_m3 for m in material])
            volume = np.empty(b.n)
            volume[bodies_of_rows] = b.mass[bodies_of_rows] / density
        r_eq = (3.0 * volume / (4.0 * math.pi)) ** (1.0 / 3.0)
        self._body_drag = self._half_rho_cd() * math.pi * r_eq**2

    def set_pair_table(self, table: np.ndarray) -> None:
        """Swap in new pair parameters (same shape) without rebuilding anything (calibration, GUI)."""
        if table.shape != self.table.shape:
            raise ValueError(f"pair table shape {table.shape} differs from {self.table.shape}")
        self.table = np.ascontiguousarray(table)

    # ---- neighbour list ------------------------------------------------------------------
    def _rebuild(self):
        s = self.state
        cell = 2.0 * float(s.radius.max()) + self.skin
        lo, dims, h = cell_grid(s.x, cell, max(64, 4 * s.n))
        order, cell_start = sort_by_cell(s.x, lo, dims, h)
        old = self.nlist
        s.permute(order)
        self._permute_wall_history(order)
        width = self._hist_width  # (the old list's history may have another width)
        start, partner = build_half_list(s.x, s.radius, s.ids, s.body, lo, dims, h, cell_start, self.skin)
        self._body_start, self._body_rows = body_rows_csr(s.body, self.bodies.n)
        self._rebuild_mesh_candidates(old)
        rev_start, rev_k = build_reverse(s.n, start, partner)
        m = partner.shape[0]
        hist = np.zeros((m, width))
        if old is not None:
            match_history(s.ids, start, s.ids[partner], old.ids, old.start, old.ids[old.partner],
                          _with_width(old.hist, width), hist)
        nl = NeighbourList(start, partner, rev_start, rev_k, hist, s.ids.copy(), builds=(old.builds + 1 if old else 1))
        if old is not None and old.out_tj is not None and old.out_f.shape[0] >= m:  # (a loaded list has none)
            nl.out_f, nl.out_tj, nl.out_c, nl.touching = old.out_f, old.out_tj, old.out_c, old.touching
        else:
            cap = int(1.25 * m) + 16
            nl.out_f = np.zeros((cap, 3))
            nl.out_tj = np.zeros((cap, 3))
            nl.out_c = np.zeros(cap)
            nl.touching = np.zeros(cap, dtype=np.uint8)
        if getattr(self, "_own_f", None) is None or self._own_f.shape[0] != s.n:
            self._own_f, self._own_t, self._own_c = np.zeros((s.n, 3)), np.zeros((s.n, 3)), np.zeros(s.n)
            self._vp, self._wp = np.zeros((s.n, 3)), np.zeros((s.n, 3))
        # "touching" everywhere: the first force pass clears the history of every entry that is
        # not in contact, so no stale history survives a rebuild (flags then track contacts)
        nl.touching[:] = 1
        self.wall_touching = np.ones(self.wall_hist.shape[0], dtype=np.uint8)
        wl = self.walls
        self._wall_start, self._wall_cand = wall_candidates(s.x, s.radius, wl.kind, wl.geom, self.skin,
                                                            self.wall_hist, self.wall_touching)
        wl.travel = 0.0
        self.nlist = nl
        self._x_ref = s.x.copy()
        self._set_sphere_drag()
        # a runaway makes the list rebuild every few steps: read the bound at each rebuild too,
        # so a spike shorter than divergence_check_every is not missed (a clump's blow-up once
        # lasted 50 steps; README "Clumps need a shorter step")
        v2 = float(np.einsum("ij,ij->i", s.v, s.v).max())
        self._runaway = "" if v2 <= self.max_speed_m_s**2 else self._divergence()  # (NaN fails <= too)

    def _rebuild_mesh_candidates(self, old) -> None:
        s, wl = self.state, self.walls
        if not wl.tri.shape[0]:
            self._mesh_out = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
            return
        start, tri = build_candidates(s.x, s.radius, wl.tri, self.skin)
        hist = np.zeros((tri.shape[0], self._hist_width))
        previous = getattr(self, "_mesh_cand", None)
        if previous is not None and old is not None:
            match_history(s.ids, start, tri, old.ids, previous[0], previous[1], _with_width(previous[2], hist.shape[1]),
                          hist)
        self._mesh_cand = (start, tri, hist)
        self._mesh_out = (np.zeros((s.n, 3)), np.zeros((s.n, 3)), np.zeros(s.n))
        wl.mesh_travel = 0.0

    def rebuild_neighbours(self) -> None:
        """Force a neighbour-list rebuild (with spatial re-sort); history is kept by id."""
        self._rebuild()

    def reorder(self, order: np.ndarray) -> None:
        """Permute the particle rows (with their wall history), then rebuild; pair history
        follows the ids."""
        order = np.asarray(order, dtype=np.int64)
        n = self.state.n
        if order.shape != (n,) or not np.array_equal(np.sort(order), np.arange(n)):
            raise ValueError(f"order must be a permutation of 0..{n - 1}")
        self._permute_wall_history(order)
        self.state.permute(order)
        self._rebuild()

    def _permute_wall_history(self, order: np.ndarray) -> None:
        """Each particle's block of wall history moves with its row; the result has the model's
        width (a loaded or restored array may have another)."""
        n, nw = self.state.n, max(len(self.walls), 1)
        self.wall_hist = _with_width(self.wall_hist.reshape(n, nw, -1)[order].reshape(n * nw, -1), self._hist_width)

    # ---- stepping ------------------------------------------------------------------------
    def add_observer(self, callback: Callable[[int, State], None], every: int = 1) -> None:
        """Call `callback(step, state)` every `every` steps; the state arrays are read-only then."""
        if every < 1:
            raise ValueError("observer period must be >= 1 step")
        self._observers.append(_Observer(callback, int(every)))

    def step(self) -> None:
        """One step, on this simulation's thread count (see __init__)."""
        if self.threads is None:
            self._step()
            return
        previous = numba.get_num_threads()
        numba.set_num_threads(min(self.threads, previous))
        try:
            self._step()
        finally:
            numba.set_num_threads(previous)

    def _step(self) -> None:
        s, nl, wl, b = self.state, self.nlist, self.walls, self.bodies
        moved = kick_drift(s.x, s.v, s.w, s.f, s.t, s.mass, s.moment, s.locked, s.body, self._x_ref, self.dt,
                           0.5 * self.skin, self._vp, self._wp, self.model.force_prediction)
        if b.n:
            moved += body_kick_drift(b.x, b.v, b.L, b.q, b.f, b.t, b.mass, b.inertia, self.dt, self._body_start,
                                     self._body_rows, s.offset, s.x, s.v, s.w, self._x_ref, 0.5 * self.skin,
                                     self._vp, self._wp)
        if len(wl) or wl.meshes:
            wl.advance(self.dt)
        if moved or wl.mesh_travel > 0.5 * self.skin or wl.travel > 0.5 * self.skin:
            self._rebuild()
            nl = self.nlist
        pair_forces(s.x, self._vp, self._wp, s.radius, s.mass, s.moment, s.material, s.locked, nl.start, nl.partner,
                    nl.hist,
                    self.table, self.model.rolling_code, self.dt, self._own_f, self._own_t, self._own_c,
                    nl.out_f, nl.out_tj, nl.out_c, nl.touching)
        mf, mt, mc = self._mesh_out
        if wl.tri.shape[0]:
            cs, ct, ch = self._mesh_cand
            mesh_forces(s.x, self._vp, self._wp, s.radius, s.mass, s.moment, s.material, cs, ct, ch, wl.tri,
                        wl.tri_mesh, wl.mesh_vel, wl.mesh_mat, self.table, self.model.rolling_code, self.dt, mf, mt, mc)
        gather_walls_kick(s.x, s.v, s.w, self._vp, self._wp, s.f, s.t, s.radius, s.mass, s.moment, s.material,
                          s.locked, s.body, nl.rev_start, nl.rev_k, self._own_f, self._own_t, self._own_c,
                          nl.out_f, nl.out_tj, nl.out_c, nl.touching, self._wall_start, self._wall_cand,
                          wl.kind, wl.geom, wl.vel, wl.mat, self.wall_hist, self.wall_touching, mf, mt, mc,
                          self.table, self.model.rolling_code, self.dt, self.gravity, self._drag)
        if b.n:
            body_gather_kick(b.x, b.v, b.L, b.q, b.f, b.t, b.mass, b.inertia, self.dt, self.gravity, self._body_start,
                             self._body_rows, s.offset, s.x, s.v, s.w, s.f, s.t, self._vp, self._wp, self._body_drag,
                             self._own_c, self.model.rolling_code)
        self.step_count += 1
        self.time += self.dt
        for ob in self._observers:
            if self.step_count % ob.every == 0:
                self._notify(ob)

    def _notify(self, ob: _Observer) -> None:
        arrays = self.state.as_arrays().values()
        for a in arrays:
            a.flags.writeable = False
        try:
            ob.callback(self.step_count, self.state)
        finally:
            for a in arrays:
                a.flags.writeable = True

    def _snapshot(self):
        nl = self.nlist
        return (self.state.copy(), self.bodies.copy(), self.wall_hist.copy(), self.walls.geom.copy(), self.step_count,
                self.time, NeighbourList(nl.start, nl.partner, nl.rev_start, nl.rev_k, nl.hist.copy(), nl.ids, nl.builds,
                                         out_f=np.zeros((0, 3))))

    def _restore(self, snap) -> None:
        state, bodies, wall_hist, wall_geom, step, time, nlist = snap
        self.state, self.bodies, self.wall_hist = state.copy(), bodies.copy(), wall_hist.copy()
        self.step_count, self.time, self.nlist = step, time, nlist
        self.walls.geom[:] = wall_geom
        self._mesh_cand = None  # mesh-contact history indexes rows of the abandoned state: restart it
        self._rebuild()

    def run(self, n_steps: int, until: Callable[["Simulation"], bool] | None = None, check_every: int | None = None) -> int:
        """Advance up to n_steps (stopping early when `until(sim)` is true at a check);
        returns the steps taken. Raises SimulationDiverged, keeping the last good state:
        the simulation is rolled back to it and it is attached to the error."""
        check_every = check_every or self.divergence_check_every
        previous_threads = numba.get_num_threads()
        if self.threads is not None:
            numba.set_num_threads(min(self.threads, previous_threads))
        try:
            return self._run(n_steps, until, check_every)
        finally:
            numba.set_num_threads(previous_threads)

    def _run(self, n_steps, until, check_every) -> int:
        good = self._snapshot()
        done = 0
        while done < n_steps:
            chunk = min(check_every, n_steps - done)
            taken = 0
            while taken < chunk and not self._runaway:
                self._step()
                taken += 1
            done += taken
            problem = self._runaway or self._divergence()
            if problem:
                bad_step = self.step_count
                self._restore(good)
                raise SimulationDiverged(
                    f"run diverged by step {bad_step}: {problem}. Rolled back to the last good state (step "
                    f"{self.step_count}). Reduce dt_fraction (dt now {self.dt:.3g} s, {self.dt / self.t_critical:.0%} of "
                    f"the critical time{self._critical_time_note()}) or check the material moduli and initial "
                    f"overlaps.{self._damping_hint()}",
                    self.state.copy(), self.step_count)
            good = self._snapshot()
            if until is not None and until(self):
                break
        return done

    def _critical_time_note(self) -> str:
        return " (the Rayleigh time, shortened for clumps)" if self.t_critical < self.t_rayleigh else ""

    def _damping_hint(self) -> str:
        """Strong viscous damping narrows the stable step, twice as much with the predicted
        velocity (dem.timestep.damped_step_limit): say so when the pair table has it."""
        if self.model.force_velocity != "predicted" or not np.any(self.table[:, :, P_VISCOUS_TIME] > 0):
            return ""
        return (" The viscoelastic term damps contacts strongly; with ContactModel(force_velocity='half-step') "
                "the step's stable limit under damping is wider (README, 'The velocity the damping sees').")

    def _divergence(self) -> str:
        s = self.state
        if not (np.isfinite(s.x).all() and np.isfinite(s.v).all() and np.isfinite(s.w).all()):
            return "positions or velocities became NaN/inf"
        if self.bodies.n and not (np.isfinite(self.bodies.x).all() and np.isfinite(self.bodies.L).all()):
            return "clump positions or momenta became NaN/inf"
        vmax = float(np.sqrt((s.v**2).sum(axis=1).max()))
        if vmax > self.max_speed_m_s:
            return f"a particle reached {vmax:.3g} m/s, beyond the bound {self.max_speed_m_s} m/s"
        return ""

    # ---- energy --------------------------------------------------------------------------
    def elastic_energy(self) -> float:
        """Energy stored in the Hertz normal springs of pairs and wall contacts, J."""
        s, nl, wl = self.state, self.nlist, self.walls
        return float(hertz_elastic_energy(s.x, s.radius, s.material, nl.start, nl.partner, self.table,
                                          wl.kind, wl.geom, wl.mat))

    def potential_energy(self) -> float:
        """Gravitational potential energy relative to the origin, J."""
        s, b = self.state, self.bodies
        free = s.body < 0
        return float(-np.sum(s.mass[free] * (s.x[free] @ self.gravity)) - np.sum(b.mass * (b.x @ self.gravity)))

    def kinetic_energy(self) -> float:
        """Kinetic energy of free spheres and clumps, J."""
        return self.state.kinetic_energy() + (self.bodies.kinetic_energy() if self.bodies.n else 0.0)

    # ---- save / load ---------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """State, contact history (by id), walls, step and time into one .npz.

        Saving rebuilds the neighbour list first, as loading does, so this run and one resumed
        from the file continue bit for bit alike (a different list order would change float
        summation order, and a granular packing amplifies that)."""
        self._rebuild()
        s, nl = self.state, self.nlist
        np.savez_compressed(
            path, **{f"state_{k}": v for k, v in s.as_arrays().items()},
            **{f"bodies_{k}": v for k, v in self.bodies.as_arrays().items()},
            nl_start=nl.start, nl_partner=nl.partner, nl_hist=nl.hist, wall_hist=self.wall_hist,
            wall_geom=self.walls.geom, wall_vel=self.walls.vel, step=self.step_count, time=self.time, dt=self.dt)

    def load(self, path: str | Path) -> None:
        """Resume from `save` output; the simulation must have the same walls and materials."""
        data = np.load(path)
        s = State(**{k[len("state_"):]: data[k].copy() for k in data.files if k.startswith("state_")})
        if data["wall_geom"].shape != self.walls.geom.shape:
            raise ValueError(f"{path} holds {data['wall_geom'].shape[0]} walls; this simulation has {len(self.walls)}")
        _check_locked(s)
        self.state = s
        self.bodies = Bodies(**{k[len("bodies_"):]: data[k].copy() for k in data.files if k.startswith("bodies_")})
        if self._body_volumes_m3 is not None and len(self._body_volumes_m3) != self.bodies.n:
            self._body_volumes_m3 = None  # another set of clumps: their volumes from mass and density
        self._set_body_drag()
        self.walls.geom[:] = data["wall_geom"]
        self.walls.vel[:] = data["wall_vel"]
        self.step_count = int(data["step"])
        self.time = float(data["time"])
        self.dt = float(data["dt"])
        self.wall_hist = data["wall_hist"].copy()
        self._mesh_cand = None  # mesh-contact history is not saved: it restarts
        self.nlist = NeighbourList(data["nl_start"], data["nl_partner"], np.zeros(1, np.int64), np.zeros(0, np.int64),
                                   data["nl_hist"].copy(), s.ids.copy(), out_f=np.zeros((0, 3)))
        self._rebuild()


def set_threads(threads: int | None) -> int:
    """Set numba's thread count (None: all cores); returns the count in use."""
    if threads is not None:
        if not (1 <= threads <= numba.config.NUMBA_NUM_THREADS):
            raise ValueError(f"threads must lie in 1..{numba.config.NUMBA_NUM_THREADS}")
        numba.set_num_threads(int(threads))
    return numba.get_num_threads()


@contextmanager
def threads_for(threads: int | None):
    """numba on `threads` threads inside the block (None: leave it), the caller's count after."""
    before = set_threads(None)
    set_threads(threads)
    try:
        yield
    finally:
        set_threads(before)


def _with_width(hist: np.ndarray, width: int) -> np.ndarray:
    """History with `width` columns: zero columns added on the right, or trailing ones dropped
    (those a narrower model never reads), C-contiguous."""
    if hist.shape[1] == width:
        return np.ascontiguousarray(hist)
    out = np.zeros((hist.shape[0], width))
    keep = min(width, hist.shape[1])
    out[:, :keep] = hist[:, :keep]
    return out


def _check_locked(state: State) -> None:
    """locked: 0 free, 1 rotation held, 2 fixed in space; only free spheres can be fixed."""
    bad = ~np.isin(state.locked, (0, 1, 2))
    if bad.any():
        raise ValueError(f"State.locked holds {sorted(set(state.locked[bad].tolist()))}: use 0 (free), "
                         f"1 (rotation held at zero) or 2 (fixed in space)")
    if np.any((state.locked == 2) & (state.body >= 0)):
        raise ValueError("only free spheres can be fixed in space (locked = 2); a clump's spheres move with "
                         "their body: fix the clump by leaving it out, or glue free spheres instead")


def _no_bodies() -> Bodies:
    z3 = np.zeros((0, 3))
    return Bodies(x=z3, v=z3.copy(), L=z3.copy(), q=np.zeros((0, 4)), f=z3.copy(), t=z3.copy(),
                  mass=np.zeros(0), inertia=z3.copy(), template=np.zeros(0, dtype=np.int64))
