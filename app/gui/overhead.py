"""How much the GUI slows the engine: steps/s of the same pile run (same particles, same seed,
same step window) with and without the GUI, measured headless.

    reposelab bench gui --n 2000 --rounds 3 [--browser] [--threads N] [--json]
    python -m app.gui.overhead --particles 2000 --steps 12000 --rounds 3 [--browser]   (the same)

Configurations, interleaved round by round (so a busy machine hurts all alike), median per
configuration over the rounds:
  bare        LiftingCylinderTest.run, no observer (the engine alone)
  runner      PileRunner as the lab runs it: the engine in its own process, frames, kinetic
              energy and the recording sent back to this process's mailbox (no server)
  runner-thread  the same with the engine in a thread of this process, which has launched
              numba kernels itself ("bare" did): the OpenMP penalty engine_host describes
  lab         the viser lab streaming: GUI loop at 30 Hz drawing into the scene, no client
  lab+browser (--browser) the same with headless Chromium rendering it (on a small machine the
              browser's software rendering competes with the engine for the CPU cores)

Steps/s is counted between the first chunk boundary past `--warmup` steps and the last one, so
numba's loading and the first neighbour build are left out.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numba

from app.gui.contacts import ContactsModel
from app.gui.engine import PileRunner, PileSettings
from app.gui.engine_host import build_test


def _rate(times: list[tuple[float, int]], warmup: int) -> float:
    pts = [(t, s) for t, s in times if s >= warmup]
    if len(pts) < 2:
        raise ValueError("too few chunks measured: raise --steps")
    (t0, s0), (t1, s1) = pts[0], pts[-1]
    return (s1 - s0) / (t1 - t0)


def bare(c: ContactsModel, settings: PileSettings, steps: int, warmup: int) -> float:
    test = build_test(c.materials, c.contact_model(), settings, c.seed_radius_m())  # as the runner builds it
    times = []

    def should_stop():
        times.append((time.perf_counter(), test.sim.step_count))
        return test.sim.step_count >= steps

    test.run(should_stop=should_stop)
    return _rate(times, warmup)


def with_runner(runner: PileRunner, c: ContactsModel, settings: PileSettings, steps: int, warmup: int) -> float:
    runner.start(c.materials, c.contact_model(), settings, c.seed_radius_m(), stop_at_step=steps)
    runner.wait()
    if runner.error:
        raise RuntimeError(runner.error)
    return _rate(runner.chunk_times, warmup)


def measure(particles: int = 2000, steps: int = 12000, warmup: int = 2000, rounds: int = 3,
            browser: bool = False, log=None, threads: int | None = None) -> dict:
    from app.gui.lab import start_lab, stop_lab

    c = ContactsModel()
    settings = PileSettings(n_particles=particles, threads=threads)
    lab = start_lab(port=0, light_rendering=True, pile_settings=settings)
    lab.wait_ready(120)
    names = ["bare", "runner", "runner-thread", "lab"] + (["lab+browser"] if browser else [])
    process_runner = PileRunner(host="process")
    rates = {n: [] for n in names}
    say = log or (lambda text: None)

    def add(name, value):
        rates[name].append(value)
        say(f"round {len(rates[name])}: {name:<12} {value:9.0f} steps/s")
    try:
        bare(c, settings, warmup + 1000, warmup)  # numba warm-up, not counted
        for _ in range(rounds):
            add("bare", bare(c, settings, steps, warmup))
            add("runner", with_runner(process_runner, c, settings, steps, warmup))
            add("runner-thread", with_runner(PileRunner(host="thread"), c, settings, steps, warmup))
            add("lab", with_runner(lab.runner, c, settings, steps, warmup))
            if browser:
                from app.gui.browser import browser_page
                with browser_page(lab.url) as page:
                    page.get_by_role("tab", name="Pile").click()
                    page.wait_for_timeout(2000)
                    add("lab+browser", with_runner(lab.runner, c, settings, steps, warmup))
    finally:
        process_runner.close()
        stop_lab(lab)
    med = {n: statistics.median(v) for n, v in rates.items()}
    import sys
    return {"gil_switch_interval_ms": sys.getswitchinterval() * 1e3, "particles": particles, "steps": steps, "warmup_steps": warmup, "rounds": rounds,
            "numba_threads": threads or numba.get_num_threads(), "steps_per_s_median": med,
            "steps_per_s_all": rates, "slowdown_vs_bare_percent": {n: 100 * (1 - med[n] / med["bare"]) for n in names}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=12000)
    ap.add_argument("--warmup", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--browser", action="store_true", help="also with headless Chromium rendering the stream")
    ap.add_argument("--threads", type=int, default=None, help="engine threads in every configuration (default: all)")
    ap.add_argument("--switch-interval-ms", type=float, default=None,
                    help="Python's GIL switch interval (default: what the lab sets)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import sys
    if args.switch_interval_ms is not None:
        from app.gui import lab as lab_module
        lab_module.GIL_SWITCH_INTERVAL_S = args.switch_interval_ms * 1e-3
    import contextlib
    # viser prints its banner and "Server stopped" on stdout: keep stdout for the result
    with contextlib.redirect_stdout(sys.stderr):
        out = measure(args.particles, args.steps, args.warmup, args.rounds, args.browser,
                      log=lambda text: print(text, file=sys.stderr, flush=True), threads=args.threads)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['particles']} particles, steps {out['warmup_steps']}–{out['steps']}, {out['rounds']} rounds, "
              f"{out['numba_threads']} numba threads, GIL switch interval {out['gil_switch_interval_ms']:g} ms")
        for n, r in out["steps_per_s_median"].items():
            print(f"  {n:<12} {r:10.0f} steps/s  ({out['slowdown_vs_bare_percent'][n]:+.1f} % slower than bare)   "
                  + " ".join(f"{x:.0f}" for x in out["steps_per_s_all"][n]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
