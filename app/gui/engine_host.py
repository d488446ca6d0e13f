"""Where a pile run executes, apart from the GUI: the engine loop and the two hosts it runs in.

    PileEngine    the loop around LiftingCylinderTest.run: its observer turns the state into
                  frames and kinetic-energy points, its should_stop (between chunks of ~0.01 s
                  simulated) drains the commands (pair table, pause, resume, stop); all it tells
                  the GUI side goes out as events through one `emit` callable
    ThreadHost    the loop in a thread of this process (headless scripts, tests)
    ProcessHost   the loop in a worker process of its own, events back through a socket (the lab)

Why a process for the lab: numba's OpenMP layer (GNU libgomp) gives every thread that launches a
parallel kernel a thread team of its own, and once a process holds more OpenMP threads than it
has cores, libgomp cuts every team's spin-wait to a few hundred iterations. Each of the many
parallel loops of a step then waits for a futex wake-up. Measured on this project's 2-core
machine with `reposelab bench gui` (2,000 seeds, 2 threads): 5,045 steps/s on the main thread,
2,455 on a thread of a process whose main thread had launched kernels, 4,900 in a worker
process. A one-off script (2026-12-18) showed a fresh thread alone as fast as the main thread
(6,747 and 6,851 steps/s). The lab's own process launches kernels (building the test, templates,
calibration stages, the gap diagnosis), so the engine gets a process of its own, with its own GIL
as well.

Events, (kind, payload), in the order the engine makes them:
    frame     (Frame, to_mailbox, to_recording)
    ke        (time_s, kinetic_energy_j)
    progress  (step, time_s, phase, steps_per_s, mean_steps_per_s)   at most 10 per second
    chunk     (perf_counter, step)                                   every chunk boundary
    state     "paused" | "running"
    table     the pair table the simulation now holds (a copy)
    end       (state "done" | "stopped" | "error", PileResult | None, error text | None)
Nothing here imports viser.
"""
from __future__ import annotations

import os
import queue
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from dem.contact import ContactModel
from dem.materials import MaterialSet
from dem.rigs.lifting_cylinder import LiftingCylinderTest, Pour

PROGRESS_EVERY_S = 0.1  # wall-clock seconds between progress events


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


@dataclass(frozen=True)
class RunSpec:
    """Everything a host needs to build and run one pile test (picklable: it crosses to the worker)."""

    materials: MaterialSet
    model: ContactModel
    settings: Any                 # app.gui.engine.PileSettings, validated by the caller
    radius_m: float
    stop_at_step: int | None
    pour: Pour | None
    frame_hz: float
    observe_every: int
    record_every_s: float | None
    ke_every_s: float

    def build(self) -> LiftingCylinderTest:
        return build_test(self.materials, self.model, self.settings, self.radius_m, self.pour)


def build_test(materials: MaterialSet, model: ContactModel, settings, radius_m: float,
               pour: Pour | None = None) -> LiftingCylinderTest:
    """The lifting-cylinder test a PileSettings describes (bad settings raise ValueError)."""
    s = settings
    test = LiftingCylinderTest(materials, model, n_particles=int(s.n_particles), seed=int(s.seed),
                               component=s.component, radius_m=float(radius_m),
                               radius_sd_m=float(s.radius_sd_mm) * 1e-3, geometry=s.geometry(),
                               dt_fraction=float(s.dt_fraction), pour=pour)
    if s.threads:
        test.sim.threads = int(s.threads)  # Simulation's own thread-count setting
    return test


def run_info(test: LiftingCylinderTest) -> dict:
    """What a host tells the runner when a run has started."""
    return {"n": int(test.sim.state.n), "phase": test.phase}


def _in_id_order(ids: np.ndarray, values: np.ndarray, dtype) -> np.ndarray:
    """Per-row values in particle-id order (the engine re-sorts rows spatially). ids are 0..n-1
    unless particles were removed: then sort them."""
    if ids.max() == len(ids) - 1:
        out = np.empty(values.shape, dtype=dtype)
        out[ids] = values
        return out
    return values[np.argsort(ids)].astype(dtype)


class PileEngine:
    """Runs one built test to its end and reports through `emit`; `commands` is queue-like
    (get_nowait and get(timeout), both raising queue.Empty)."""

    def __init__(self, test: LiftingCylinderTest, spec: RunSpec, emit: Callable[[str, Any], None], commands):
        self.test, self.spec, self.emit, self.commands = test, spec, emit, commands
        self.paused = False
        self._seq = 0
        self._rate = float("nan")
        self._mean_rate = float("nan")
        self._active_wall = 0.0
        self._last_frame = -1.0
        self._last_progress = -1.0
        self._next_rec_t = 0.0
        self._next_ke_t = 0.0
        self._step0 = test.sim.step_count
        self._radii = self._mat = None

    # ---- observer: state -> events ------------------------------------------------------------
    def publish(self, step, state, force: bool = False) -> None:
        sim, spec = self.test.sim, self.spec
        now = time.perf_counter()
        t = sim.time
        if force or now - self._last_progress >= PROGRESS_EVERY_S:
            self._progress(now)
        want_frame = force or (now - self._last_frame) >= 1.0 / spec.frame_hz
        want_rec = spec.record_every_s is not None and (force or t >= self._next_rec_t)
        want_ke = force or t >= self._next_ke_t
        if not (want_frame or want_rec or want_ke):
            return
        ke = sim.kinetic_energy()  # spheres and clump bodies
        if want_ke:
            self._next_ke_t = t + spec.ke_every_s
            self.emit("ke", (t, ke))
        if not (want_frame or want_rec):
            return
        # clump spheres are drawn as the spheres they are, at the positions the body layer gave
        # them this step
        pos = _in_id_order(state.ids, state.x, np.float32)
        if self._radii is None or force:
            self._radii = _in_id_order(state.ids, state.radius, np.float32)
            self._mat = _in_id_order(state.ids, state.material, np.int8)
        self._seq += 1
        frame = Frame(seq=self._seq, step=int(step), time_s=float(t), phase=self.test.phase, positions_m=pos,
                      radii_m=self._radii, cylinder_base_m=sim.walls.geom[1, 0:3].copy(),
                      cylinder_radius_m=float(sim.walls.geom[1, 6]), cylinder_length_m=float(sim.walls.geom[1, 7]),
                      kinetic_energy_j=ke, steps_per_s=self._rate, material=self._mat)
        if want_frame:
            self._last_frame = now
        if want_rec:
            self._next_rec_t = t + spec.record_every_s
        self.emit("frame", (frame, want_frame, want_rec))

    def _progress(self, now: float) -> None:
        self._last_progress = now
        sim = self.test.sim
        self.emit("progress", (int(sim.step_count), float(sim.time), self.test.phase, self._rate, self._mean_rate))

    # ---- commands -----------------------------------------------------------------------------
    def _apply(self, cmd, arg) -> bool:
        """Apply one command; True if the run should stop."""
        sim = self.test.sim
        if cmd == "table":
            sim.set_pair_table(arg)
            self.emit("table", np.array(sim.table, copy=True))
        elif cmd == "pause" and not self.paused:
            self.paused = True
            self.publish(sim.step_count, sim.state, force=True)  # show where it stopped, then say so
            self.emit("state", "paused")
        elif cmd == "resume" and self.paused:
            self.paused = False
            self.emit("state", "running")
        elif cmd == "stop":
            return True
        return False

    # ---- the run ------------------------------------------------------------------------------
    def run(self) -> None:
        test, sim = self.test, self.test.sim
        stop = False
        mark = {"wall": time.perf_counter(), "t0": time.perf_counter(), "s0": sim.step_count}

        def should_stop() -> bool:
            nonlocal stop
            now = time.perf_counter()
            self.emit("chunk", (now, int(sim.step_count)))
            self._active_wall += now - mark["wall"]
            if now - mark["t0"] >= 0.25:
                self._rate = (sim.step_count - mark["s0"]) / (now - mark["t0"])
                mark["t0"], mark["s0"] = now, sim.step_count
            if self._active_wall > 0:
                self._mean_rate = (sim.step_count - self._step0) / self._active_wall
            while True:
                try:
                    cmd, arg = self.commands.get_nowait()
                except queue.Empty:
                    break
                stop = self._apply(cmd, arg) or stop
            while self.paused and not stop:
                try:
                    cmd, arg = self.commands.get(timeout=0.05)
                except queue.Empty:
                    continue
                stop = self._apply(cmd, arg) or stop
            if self.spec.stop_at_step is not None and sim.step_count >= self.spec.stop_at_step:
                stop = True
            mark["wall"] = time.perf_counter()
            if mark["t0"] < mark["wall"] - 0.5:  # after a pause, restart the rate window
                mark["t0"], mark["s0"] = mark["wall"], sim.step_count
            self._progress(mark["wall"])
            return stop

        self.publish(sim.step_count, sim.state, force=True)
        try:
            result = test.run(observer=self.publish, observe_every=self.spec.observe_every, should_stop=should_stop)
            self._active_wall += time.perf_counter() - mark["wall"]
            if self._active_wall > 0:
                self._mean_rate = (sim.step_count - self._step0) / self._active_wall
            self.publish(sim.step_count, sim.state, force=True)
            self.emit("end", ("stopped", None, None) if stop else ("done", result, None))
        except Exception as err:  # shown to the user; the settings and the recording so far stay
            self.emit("end", ("error", None, explain(err)))


def explain(err: Exception) -> str:
    text = str(err) or type(err).__name__
    if isinstance(err, ValueError) or type(err).__name__ == "SimulationDiverged":
        return text
    return f"{type(err).__name__}: {text} (a bug: please report it with the settings used)"


# ---- hosts ---------------------------------------------------------------------------------------
class ThreadHost:
    """The engine loop in a daemon thread of this process; `test` is the live test (in-process)."""

    def __init__(self):
        self.test: LiftingCylinderTest | None = None
        self._commands: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None

    def prepare(self) -> None:
        pass  # a thread starts with its run

    def start(self, spec: RunSpec, on_event: Callable[[str, Any], None]) -> dict:
        test = spec.build()  # bad settings raise here, before anything changes
        self.test, self._commands = test, queue.Queue()
        engine = PileEngine(test, spec, on_event, self._commands)
        self._thread = threading.Thread(target=engine.run, name="reposelab-pile-engine", daemon=True)
        self._thread.start()
        return run_info(test)

    def send(self, cmd: str, arg=None) -> None:
        self._commands.put((cmd, arg))

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout)

    def close(self) -> None:
        pass


class _PipeCommands:
    """The worker's command source: the pipe, read without blocking the loop. The GUI side going
    away (EOF) or asking the worker to quit stops the run."""

    def __init__(self, conn):
        self.conn, self.quit = conn, False

    def _read(self, timeout: float):
        if self.quit:
            return ("stop", None)
        try:
            if not self.conn.poll(timeout):
                raise queue.Empty
            cmd, arg = self.conn.recv()
        except (EOFError, OSError):
            cmd, arg = "quit", None
        if cmd == "quit":
            self.quit = True
            return ("stop", None)
        if cmd == "start":  # the GUI side never sends one during a run; refuse it loudly if it does
            raise RuntimeError("a second run was started while one runs in the engine process")
        return (cmd, arg)

    def get_nowait(self):
        return self._read(0.0)

    def get(self, timeout: float = 0.05):
        return self._read(timeout)


def _worker(conn) -> None:
    """The engine process: one run at a time, until told to quit or the GUI side goes away."""
    commands = _PipeCommands(conn)

    def emit(kind, payload):
        try:
            conn.send((kind, payload))
        except (BrokenPipeError, OSError):
            commands.quit = True  # nobody listens any more: stop at the next chunk

    while not commands.quit:
        try:
            kind, arg = conn.recv()
        except (EOFError, OSError):
            return
        if kind == "quit":
            return
        if kind != "start":
            continue  # a late pause/stop/table for a run that has ended
        try:
            test = arg.build()
        except Exception as err:
            emit("failed", explain(err))
            continue
        emit("started", run_info(test))
        PileEngine(test, arg, emit, commands).run()


def serve(fd: int) -> None:
    """Entry point of the engine process: `fd` is its end of the socket pair."""
    from multiprocessing.connection import Connection

    _worker(Connection(fd))


class ProcessHost:
    """The engine loop in a worker process: a fresh interpreter, so neither numba's OpenMP teams
    nor the GIL are shared with the GUI. It is started with subprocess (not multiprocessing's
    spawn, which re-runs the caller's main script: an unguarded user script would start
    itself again) and talks over a socket pair. The worker is started on first use (or by
    `prepare`) and reused run after run; if it dies, the run ends in an error and the next start
    makes a new one. A reader thread here turns what the worker sends into events."""

    test = None  # the live test lives in the worker; the GUI side sees only events

    def __init__(self, start_timeout_s: float = 600.0):
        self.start_timeout_s = float(start_timeout_s)
        self._proc: subprocess.Popen | None = None
        self._conn = None
        self._reader: threading.Thread | None = None
        self._replies: queue.Queue = queue.Queue()
        self._on_event: Callable[[str, Any], None] | None = None
        self._running = False
        self._lock = threading.Lock()

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def prepare(self) -> None:
        """Start the worker now, so the first run does not wait for a new interpreter."""
        from multiprocessing.connection import Connection

        with self._lock:
            if self._proc is not None and self._proc.poll() is None:
                return
            here, there = socket.socketpair()
            root = str(Path(__file__).resolve().parents[2])  # the folder holding app/ and dem/
            env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
            proc = subprocess.Popen([sys.executable, "-c", "import sys; from app.gui.engine_host import serve; "
                                     "serve(int(sys.argv[1]))", str(there.fileno())],
                                    pass_fds=[there.fileno()], env=env, stdin=subprocess.DEVNULL)
            there.close()
            conn = Connection(here.detach())
            self._proc, self._conn, self._replies = proc, conn, queue.Queue()
            self._reader = threading.Thread(target=self._read, args=(proc, conn, self._replies),
                                            name="reposelab-pile-events", daemon=True)
            self._reader.start()

    def start(self, spec: RunSpec, on_event: Callable[[str, Any], None]) -> dict:
        self.prepare()
        self._on_event = on_event
        self.send("start", spec)
        try:
            kind, payload = self._replies.get(timeout=self.start_timeout_s)
        except queue.Empty:
            self.close()
            raise RuntimeError(f"the engine process did not answer within {self.start_timeout_s:.0f} s") from None
        if kind == "failed":
            raise ValueError(payload)
        if kind == "died":
            raise RuntimeError(payload)
        self._running = True
        return payload

    def send(self, cmd: str, arg=None) -> None:
        try:
            self._conn.send((cmd, arg))
        except (BrokenPipeError, OSError, AttributeError):
            pass  # the worker has gone; the reader reports it

    def join(self, timeout: float | None = None) -> None:
        pass  # the runner waits on its own end-of-run event

    def _read(self, proc: subprocess.Popen, conn, replies: queue.Queue) -> None:
        while True:
            try:
                kind, payload = conn.recv()
            except (EOFError, OSError):
                break
            if kind in ("started", "failed"):
                replies.put((kind, payload))
                continue
            if kind == "end":
                self._running = False
            if self._on_event is not None:
                self._on_event(kind, payload)
        try:
            code = proc.wait(5)
        except subprocess.TimeoutExpired:
            code = "none yet"
        text = (f"the engine process ended unexpectedly (exit code {code}); your settings are kept: "
                "press Run to start a new one")
        replies.put(("died", text))
        if self._running and self._on_event is not None:
            self._running = False
            self._on_event("end", ("error", None, text))

    def close(self) -> None:
        """Ask the worker to quit (it stops a run at the next chunk), then make sure it has."""
        with self._lock:
            proc, conn = self._proc, self._conn
            self._proc = self._conn = None
        if proc is None:
            return
        try:
            conn.send(("quit", None))
        except (BrokenPipeError, OSError):
            pass
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
        conn.close()


def make_host(kind: str):
    if kind == "thread":
        return ThreadHost()
    if kind == "process":
        return ProcessHost()
    raise ValueError(f"engine host {kind!r}: choose 'process' (the engine in its own process) or 'thread'")

