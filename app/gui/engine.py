"""The pile run in its own thread, apart from the GUI (DESIGN.md, "GUI apart from engine").

    engine thread:  LiftingCylinderTest.run(observer, should_stop)
                      observer (every `observe_every` steps, read-only state): copies positions
                        into the one-slot LatestFrame mailbox (at most `frame_hz` times per
                        wall-clock second), appends the kinetic energy to the history and, at
                        a reduced rate in simulated time, a frame to the recording
                      should_stop (between chunks of ~0.01 s simulated): drains the command
                        queue (pair table, pause, resume, stop); while paused it waits there
    GUI thread:     reads the mailbox at <= 30 Hz and draws; sends commands through the queue

The GUI never touches the state arrays and never waits on the engine; the engine never waits
on the GUI. Nothing here imports viser.
"""
from __future__ import annotations

import io
import math
import queue
import threading
import time
import zipfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from app.gui.browser import wait_until
from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.rigs.lifting_cylinder import LiftingCylinderGeometry, LiftingCylinderTest, PileResult, Pour

STATES = ("idle", "running", "paused", "done", "stopped", "error")
MAX_RECORDING_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class PileSettings:
    """What the Pile tab sets for one run (geometry defaults: dem's LiftingCylinderGeometry)."""

    n_particles: int = 1500
    seed: int = 0
    component: str = "seed"
    radius_sd_mm: float = 0.0
    fill_time_s: float = LiftingCylinderGeometry.fill_time_s
    lift_speed_m_s: float = LiftingCylinderGeometry.lift_speed_m_s
    lift_height_mm: float = LiftingCylinderGeometry.lift_height_m * 1e3
    rest_max_s: float = LiftingCylinderGeometry.rest_max_s
    dt_fraction: float = 0.2
    cylinder_diameter_mm: float = LiftingCylinderGeometry.cylinder_inner_diameter_m * 1e3
    threads: int | None = None   # numba threads of the engine; None: dem's choice (serial for small piles)

    def geometry(self) -> LiftingCylinderGeometry:
        return replace(LiftingCylinderGeometry(), cylinder_inner_diameter_m=float(self.cylinder_diameter_mm) * 1e-3,
                       fill_time_s=float(self.fill_time_s),
                       lift_speed_m_s=float(self.lift_speed_m_s), lift_height_m=float(self.lift_height_mm) * 1e-3,
                       rest_max_s=float(self.rest_max_s))

    def validate(self) -> None:
        if not (10 <= int(self.n_particles) <= 200_000):
            raise ValueError(f"particles: {self.n_particles}; choose between 10 and 200000")
        if self.component != "seed":
            raise ValueError(f"the pile test runs seeds for now ({self.component!r} needs rigid clumps in dem); "
                             "choose component 'seed'")
        if self.threads is not None and not 1 <= int(self.threads) <= 256:
            raise ValueError(f"engine threads {self.threads}: choose 1 or more (or leave it to the engine)")
        if not 0 < self.dt_fraction <= 0.5:
            raise ValueError(f"timestep fraction {self.dt_fraction} of the Rayleigh time: choose 0 < f <= 0.5")
        self.geometry().validate()


@dataclass(frozen=True)
class Frame:
    """One picture of the run. Rows are in particle-id order (stable between frames)."""

    seq: int
    step: int
    time_s: float
    phase: str
    positions_m: np.ndarray                 # (n,3) float32, body (sphere) centres
    radii_m: np.ndarray                     # (n,) float32
    cylinder_base_m: np.ndarray             # (3,) bottom centre of the cylinder (moves up in the lift)
    cylinder_radius_m: float
    cylinder_length_m: float
    kinetic_energy_j: float
    steps_per_s: float
    orientations_wxyz: np.ndarray | None = None   # (n,4) per body for a per-template view; None: spheres
    material: np.ndarray | None = None            # (n,) int8, row of the pair table (colours)


class LatestFrame:
    """One-slot mailbox: the engine replaces the frame, the GUI takes the newest one."""

    def __init__(self):
        self._lock = threading.Lock()
        self._frame: Frame | None = None

    def put(self, frame: Frame) -> None:
        with self._lock:
            self._frame = frame

    def newest(self, after_seq: int = -1) -> Frame | None:
        with self._lock:
            f = self._frame
        return f if f is not None and f.seq > after_seq else None

    def clear(self) -> None:
        with self._lock:
            self._frame = None


@dataclass
class Generatrix:
    """The fitted flank line of one side of the pile: h = intercept + slope r along `azimuth_deg`."""

    azimuth_deg: float
    toe_radius_m: float
    intercept_m: float
    slope: float
    angle_deg: float

    def segment(self, fit_lo: float = 0.0, fit_hi: float = 1.0) -> np.ndarray | None:
        """(2,3) end points of the line drawn from fit_lo to fit_hi of the toe radius."""
        if not (math.isfinite(self.slope) and math.isfinite(self.intercept_m)):
            return None
        a = math.radians(self.azimuth_deg)
        r = np.array([fit_lo, fit_hi]) * self.toe_radius_m
        h = self.intercept_m + self.slope * r
        return np.stack([r * math.cos(a), r * math.sin(a), h], axis=1)


def generatrices(result: PileResult) -> list[Generatrix]:
    if result is None or result.pile is None:
        return []
    return pile_generatrices(result.pile)


def pile_generatrices(pile) -> list[Generatrix]:
    """The fitted flank line of every side of a dem.measure.PileAngle."""
    return [Generatrix(s.azimuth_deg, s.toe_radius_m, s.fit_intercept_m, s.fit_slope, s.angle_deg)
            for s in pile.sides]


@dataclass
class PileRecording:
    """Frames of a run at a reduced rate in simulated time, with the measured angle: replayable
    in the browser without recomputing (.npz, float32 positions)."""

    times_s: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    phases: list = field(default_factory=list)
    positions: list = field(default_factory=list)
    cylinder_base: list = field(default_factory=list)
    kinetic_energy: list = field(default_factory=list)
    radii_m: np.ndarray | None = None
    material: np.ndarray | None = None
    cylinder_radius_m: float = 0.0
    cylinder_length_m: float = 0.0
    angle_deg: float = float("nan")
    sides: list[Generatrix] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.times_s)

    def add(self, frame: Frame) -> None:
        if self.radii_m is None:
            self.radii_m = frame.radii_m.copy()
            self.material = None if frame.material is None else frame.material.copy()
            self.cylinder_radius_m, self.cylinder_length_m = frame.cylinder_radius_m, frame.cylinder_length_m
        self.times_s.append(frame.time_s)
        self.steps.append(frame.step)
        self.phases.append(frame.phase)
        self.positions.append(frame.positions_m)
        self.cylinder_base.append(np.asarray(frame.cylinder_base_m, dtype=np.float64))
        self.kinetic_energy.append(frame.kinetic_energy_j)

    def frame(self, i: int) -> Frame:
        if not len(self):
            raise ValueError("the recording holds no frames; run a pile with recording on first")
        i = int(min(max(i, 0), len(self) - 1))
        return Frame(seq=i, step=int(self.steps[i]), time_s=float(self.times_s[i]), phase=str(self.phases[i]),
                     positions_m=self.positions[i], radii_m=self.radii_m,
                     cylinder_base_m=self.cylinder_base[i], cylinder_radius_m=self.cylinder_radius_m,
                     cylinder_length_m=self.cylinder_length_m, kinetic_energy_j=float(self.kinetic_energy[i]),
                     steps_per_s=float("nan"), material=self.material)

    def to_bytes(self) -> bytes:
        buf = io.BytesIO()
        np.savez_compressed(buf, **self._arrays())
        return buf.getvalue()

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise ValueError(f"save a pile recording as a .npz file, not {path.name}")
        path.write_bytes(self.to_bytes())
        return path

    def _arrays(self) -> dict:
        if not len(self):
            raise ValueError("the recording holds no frames; run a pile with recording on first")
        sides = np.array([[g.azimuth_deg, g.toe_radius_m, g.intercept_m, g.slope, g.angle_deg] for g in self.sides],
                         dtype=np.float64).reshape(-1, 5)
        return dict(format=np.array("reposelab-pile-recording-1"), times_s=np.array(self.times_s),
                    steps=np.array(self.steps, dtype=np.int64), phases=np.array(self.phases, dtype="U8"),
                    positions_m=np.stack(self.positions).astype(np.float32), radii_m=self.radii_m.astype(np.float32),
                    cylinder_base_m=np.stack(self.cylinder_base), kinetic_energy_j=np.array(self.kinetic_energy),
                    material=(np.zeros(len(self.radii_m), np.int8) if self.material is None
                              else self.material.astype(np.int8)),
                    cylinder=np.array([self.cylinder_radius_m, self.cylinder_length_m]),
                    angle_deg=np.array(self.angle_deg), sides=sides,
                    meta_keys=np.array(list(self.meta), dtype="U64"),
                    meta_values=np.array([str(v) for v in self.meta.values()], dtype="U256"))

    @classmethod
    def from_bytes(cls, content: bytes, name: str = "recording") -> "PileRecording":
        if len(content) > MAX_RECORDING_BYTES:
            raise ValueError(f"{name} is {len(content) >> 20} MiB; a pile recording is at most "
                             f"{MAX_RECORDING_BYTES >> 20} MiB (record fewer frames or particles)")
        try:
            data = np.load(io.BytesIO(content), allow_pickle=False)
            if str(data["format"]) != "reposelab-pile-recording-1":
                raise KeyError("format")
            x = data["positions_m"]
            radii = data["radii_m"]
            k = len(data["times_s"])
            ok = (x.ndim == 3 and x.shape[0] == k and x.shape[2] == 3 and radii.shape == (x.shape[1],)
                  and data["cylinder_base_m"].shape == (k, 3) and len(data["steps"]) == k and len(data["phases"]) == k
                  and len(data["kinetic_energy_j"]) == k and np.isfinite(x).all())
            if not ok:
                raise ValueError("inconsistent array shapes")
        except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
            raise ValueError(f"{name} is not a reposelab pile recording (.npz saved by the Pile tab): {err}") from None
        rec = cls(times_s=[float(t) for t in data["times_s"]], steps=[int(s) for s in data["steps"]],
                  phases=[str(p) for p in data["phases"]], positions=list(x.astype(np.float32)),
                  cylinder_base=list(data["cylinder_base_m"]), kinetic_energy=[float(e) for e in data["kinetic_energy_j"]],
                  radii_m=radii.astype(np.float32),
                  material=data["material"].astype(np.int8) if "material" in data.files else None,
                  cylinder_radius_m=float(data["cylinder"][0]),
                  cylinder_length_m=float(data["cylinder"][1]), angle_deg=float(data["angle_deg"]),
                  sides=[Generatrix(*map(float, row)) for row in data["sides"]],
                  meta=dict(zip([str(k) for k in data["meta_keys"]], [str(v) for v in data["meta_values"]])))
        return rec

    @classmethod
    def load(cls, path: str | Path) -> "PileRecording":
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"recording {path} does not exist")
        return cls.from_bytes(path.read_bytes(), path.name)


@dataclass(frozen=True)
class RunStatus:
    state: str
    phase: str
    step: int
    time_s: float
    steps_per_s: float          # over the last ~0.25 s of running (pauses excluded)
    mean_steps_per_s: float     # over the whole run so far (pauses excluded)
    error: str | None
    n_particles: int


class PileRunner:
    """Starts, pauses, stops one lifting-cylinder run at a time and publishes its frames.

    frame_hz: most frames per wall-clock second copied into the mailbox.
    record_every_s: simulated seconds between recorded frames (None: no recording).
    """

    def __init__(self, frame_hz: float = 30.0, observe_every: int = 50, record_every_s: float | None = 0.01,
                 ke_every_s: float = 0.002):
        if frame_hz <= 0 or observe_every < 1:
            raise ValueError("frame_hz must be > 0 and observe_every >= 1")
        self.frame_hz, self.observe_every = float(frame_hz), int(observe_every)
        self.record_every_s, self.ke_every_s = record_every_s, float(ke_every_s)
        self.mailbox = LatestFrame()
        self._commands: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._state = "idle"
        self._seq = 0
        self.test: LiftingCylinderTest | None = None
        self.result: PileResult | None = None
        self.error: str | None = None
        self.recording: PileRecording | None = None
        self.settings: PileSettings | None = None
        self.ke_history: tuple[list, list] = ([], [])
        self.stop_at_step: int | None = None
        self.pair_tables_applied = 0
        self.chunk_times: list[tuple[float, int]] = []  # (perf_counter, step) at every chunk boundary
        self._reset_meters()

    def _reset_meters(self):
        self._active_wall = 0.0
        self._rate = float("nan")
        self._mean_rate = float("nan")
        self._last_pub = -1.0
        self._next_rec_t = 0.0
        self._next_ke_t = 0.0
        self._step0 = 0

    # ---- control (GUI side) ----------------------------------------------------------------
    @property
    def state(self) -> str:
        return self._state

    @property
    def busy(self) -> bool:
        return self._state in ("running", "paused")

    def start(self, materials: MaterialSet, model: ContactModel, settings: PileSettings, radius_m: float,
              stop_at_step: int | None = None, pour: Pour | None = None) -> None:
        """Build the test here (bad settings raise ValueError at once), then run it in a thread.
        pour: what to pour instead of seed spheres (a mixture: dem's Pour.population); its
        clusters and stalks become rigid clumps."""
        if self.busy:
            raise ValueError("a pile run is in progress; pause or reset it first")
        if pour is None:
            settings.validate()
        else:
            replace(settings, component="seed").validate()
        test = LiftingCylinderTest(materials, model, n_particles=int(settings.n_particles), seed=int(settings.seed),
                                   component=settings.component, radius_m=float(radius_m),
                                   radius_sd_m=float(settings.radius_sd_mm) * 1e-3, geometry=settings.geometry(),
                                   dt_fraction=float(settings.dt_fraction), pour=pour)
        if settings.threads:
            test.sim.threads = int(settings.threads)  # Simulation's own thread-count setting
        self._commands = queue.Queue()
        self.test, self.settings, self.result, self.error = test, settings, None, None
        self.stop_at_step = stop_at_step
        self.recording = PileRecording(meta={"n_particles": settings.n_particles, "seed": settings.seed,
                                             "rolling": model.rolling, "materials": materials.source}) \
            if self.record_every_s else None
        self.ke_history = ([], [])
        self.pair_tables_applied = 0
        self.chunk_times = []
        self._reset_meters()
        self.mailbox.clear()
        self._state = "running"
        self._publish(test.sim.step_count, test.sim.state, force=True)
        self._thread = threading.Thread(target=self._work, name="reposelab-pile-engine", daemon=True)
        self._thread.start()

    def pause(self) -> None:
        if self._state == "running":
            self._commands.put(("pause", None))

    def resume(self) -> None:
        if self._state == "paused":
            self._commands.put(("resume", None))

    def stop(self, wait: bool = True) -> None:
        if self.busy:
            self._commands.put(("stop", None))
            if wait and self._thread is not None:
                self._thread.join(timeout=30)

    def set_pair_table(self, table: np.ndarray) -> None:
        """New pair parameters for the running simulation (applied between chunks)."""
        if self.busy:
            self._commands.put(("table", np.array(table, dtype=np.float64, copy=True)))

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the run thread ends; True if it has."""
        if self._thread is None:
            return True
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def wait_for(self, predicate, timeout: float = 10.0, poll_s: float = 0.01) -> bool:
        return wait_until(predicate, timeout, poll_s)

    def status(self) -> RunStatus:
        t = self.test
        if t is None:
            return RunStatus(self._state, "ready", 0, 0.0, float("nan"), float("nan"), self.error, 0)
        return RunStatus(self._state, t.phase, int(t.sim.step_count), float(t.sim.time), self._rate,
                         self._mean_rate, self.error, int(t.sim.state.n))

    # ---- engine thread ---------------------------------------------------------------------
    def _publish(self, step, state, force=False) -> None:
        sim, test = self.test.sim, self.test
        now = time.perf_counter()
        t = sim.time
        want_frame = force or (now - self._last_pub) >= 1.0 / self.frame_hz
        want_rec = self.recording is not None and (force or t >= self._next_rec_t)
        want_ke = force or t >= self._next_ke_t
        if not (want_frame or want_rec or want_ke):
            return
        ke = sim.kinetic_energy()  # spheres and clump bodies
        if want_ke:
            self._next_ke_t = t + self.ke_every_s
            self.ke_history[0].append(t)
            self.ke_history[1].append(ke)
        if not (want_frame or want_rec):
            return
        # rows in id order (the engine re-sorts rows spatially); clump spheres are drawn as the
        # spheres they are, at the positions the body layer gave them this step
        if state.ids.max() == state.n - 1:
            order = None
            pos = np.empty((state.n, 3), dtype=np.float32)
            pos[state.ids] = state.x
        else:
            order = np.argsort(state.ids)
            pos = state.x[order].astype(np.float32)
        if self._seq == 0 or force:
            take = (lambda a: a[order]) if order is not None else None
            self._radii = np.empty(state.n, dtype=np.float32)
            self._mat = np.empty(state.n, dtype=np.int8)
            if take is None:
                self._radii[state.ids] = state.radius
                self._mat[state.ids] = state.material
            else:
                self._radii[:], self._mat[:] = take(state.radius), take(state.material)
        self._seq += 1
        frame = Frame(seq=self._seq, step=int(step), time_s=float(t), phase=test.phase, positions_m=pos,
                      radii_m=self._radii, cylinder_base_m=sim.walls.geom[1, 0:3].copy(),
                      cylinder_radius_m=float(sim.walls.geom[1, 6]), cylinder_length_m=float(sim.walls.geom[1, 7]),
                      kinetic_energy_j=ke, steps_per_s=self._rate, material=self._mat)
        if want_frame:
            self._last_pub = now
            self.mailbox.put(frame)
        if want_rec:
            self._next_rec_t = t + self.record_every_s
            self.recording.add(frame)

    def _apply(self, cmd, arg) -> bool:
        """Apply one command; True if the run should stop."""
        if cmd == "table":
            self.test.sim.set_pair_table(arg)
            self.pair_tables_applied += 1
        elif cmd == "pause":
            self._state = "paused"
            self._publish(self.test.sim.step_count, self.test.sim.state, force=True)  # show where it stopped
        elif cmd == "resume":
            self._state = "running"
        elif cmd == "stop":
            return True
        return False

    def _work(self) -> None:
        test, sim = self.test, self.test.sim
        stop = False
        mark = {"wall": time.perf_counter(), "step": sim.step_count, "t0": time.perf_counter(), "s0": sim.step_count}

        def should_stop() -> bool:
            nonlocal stop
            now = time.perf_counter()
            self.chunk_times.append((now, sim.step_count))
            self._active_wall += now - mark["wall"]
            if now - mark["t0"] >= 0.25:
                self._rate = (sim.step_count - mark["s0"]) / (now - mark["t0"])
                mark["t0"], mark["s0"] = now, sim.step_count
            if self._active_wall > 0:
                self._mean_rate = (sim.step_count - self._step0) / self._active_wall
            while True:
                try:
                    cmd, arg = self._commands.get_nowait()
                except queue.Empty:
                    break
                stop = self._apply(cmd, arg) or stop
            while self._state == "paused" and not stop:
                try:
                    cmd, arg = self._commands.get(timeout=0.05)
                except queue.Empty:
                    continue
                stop = self._apply(cmd, arg) or stop
            if self.stop_at_step is not None and sim.step_count >= self.stop_at_step:
                stop = True
            mark["wall"] = time.perf_counter()
            if mark["t0"] < mark["wall"] - 0.5:  # after a pause, restart the rate window
                mark["t0"], mark["s0"] = mark["wall"], sim.step_count
            return stop

        try:
            result = test.run(observer=self._publish, observe_every=self.observe_every, should_stop=should_stop)
            self._active_wall += time.perf_counter() - mark["wall"]
            if self._active_wall > 0:
                self._mean_rate = (sim.step_count - self._step0) / self._active_wall
            if stop:
                self._publish(sim.step_count, sim.state, force=True)
                self._state = "stopped"
                return
            self.result = result
            if self.recording is not None:
                self.recording.angle_deg = float(result.angle_of_repose_deg)
                self.recording.sides = generatrices(result)
            self._publish(sim.step_count, sim.state, force=True)
            self._state = "done"
        except Exception as err:  # shown to the user; the settings and the recording so far stay
            self.error = _explain(err)
            self._state = "error"


def _explain(err: Exception) -> str:
    text = str(err) or type(err).__name__
    if isinstance(err, ValueError) or type(err).__name__ == "SimulationDiverged":
        return text
    return f"{type(err).__name__}: {text} (a bug: please report it with the settings used)"


def result_summary(result: PileResult | None, measured_deg: float | None) -> dict:
    """The numbers the Pile tab prints when a run ends."""
    if result is None:
        return {}
    out = {k: v for k, v in asdict(result).items() if k not in ("pile", "positions_m", "radii_m", "geometry")}
    out["measured_deg"] = measured_deg
    if measured_deg:
        out["deviation_percent"] = 100.0 * (result.angle_of_repose_deg - measured_deg) / measured_deg
    return out
