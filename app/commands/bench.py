"""`reposelab bench`: engine throughput on a dense pile, a whole angle-of-repose test, the
gap-diagnosis benchmark, or how much the GUI slows the engine."""
from __future__ import annotations

import json
import time

from app.commands.pile import add_material_arguments, contact_model_from_args, materials_from_args, seed_radius_m
from dem.bench import bench_clumps, bench_flat, bench_pile
from dem.rigs.lifting_cylinder import LiftingCylinderTest
from dem.simulation import set_threads

NAME = "bench"
HELP = ("measure engine speed: `bench pile` (dense settled pile), `bench flat` (its cost per particle-step "
        "against its size), `bench aor` (whole lifting-cylinder test), `bench gui` (the engine with and without "
        "the lab), `bench diagnose` (the blind gap diagnosis)")
DEFAULT_N = {"pile": 20000, "aor": 20000, "gui": 2000}
DEFAULT_STEPS = {"pile": 2000, "gui": 10000}
DEFAULT_ROUNDS = {"gui": 3, "flat": 9}
DEFAULT_SIZES = "2000,20000,200000"


def add_arguments(parser) -> None:
    parser.add_argument("what", choices=["pile", "flat", "aor", "gui", "diagnose"],
                        help="pile: dense settled pile; flat: the dense pile's cost per particle-step at "
                             "each of --sizes, relative to the smallest, the sizes timed in turn in each "
                             "round; aor: the whole angle-of-repose test; gui: steps/s of "
                             "one pile run bare, in the runner, in the lab streaming (app.gui.overhead); "
                             "diagnose: the blind gap-diagnosis benchmark (twins of every effect, null and "
                             "out-of-library cases)")
    parser.add_argument("--cases", type=int, default=20, help="diagnose: number of blind cases")
    parser.add_argument("--size", default="small", choices=["small", "real"], help="diagnose: battery size")
    parser.add_argument("--tests", default=None, help="diagnose: comma-separated battery tests (default: all)")
    parser.add_argument("--store", default="runs/bench-diagnose.sqlite", help="diagnose: run store")
    parser.add_argument("--workers", type=int, default=1, help="diagnose: battery runs side by side")
    parser.add_argument("--validation", type=int, default=None,
                        help="diagnose: validation runs of the linear surrogate (default: GapLab's)")
    parser.add_argument("--design-runs", type=int, default=None, metavar="N",
                        help="diagnose: fit the surrogate's sensitivities to an N-run Plackett-Burman design "
                             "(8-24; 0: one step a parameter; default: the component's, GapLab's)")
    parser.add_argument("--kinds", default=None,
                        help="diagnose: comma-separated case kinds among effect, null, out (default: all, "
                             "3:1:1); `null` alone measures the false-positive rate")
    parser.add_argument("--effects", default=None,
                        help="diagnose: comma-separated candidate effects, or `none` (default: the library); "
                             "a null's verdict rests on the baseline's gate, so null cases need none")
    parser.add_argument("--n", type=int, default=None, help="number of spheres (default 20000; gui: 2000)")
    parser.add_argument("--steps", type=int, default=None, help="timed steps (pile: 2000; gui: 10000, "
                        "counted from step 2000)")
    parser.add_argument("--rounds", type=int, default=None,
                        help="gui (3), flat (9): interleaved rounds (the median is reported)")
    parser.add_argument("--sizes", default=DEFAULT_SIZES, help=f"flat: pile sizes, comma-separated ({DEFAULT_SIZES})")
    parser.add_argument("--chunk", type=int, default=2_000_000,
                        help="flat: particle-steps in each timed chunk (2,000,000: 10 steps of 200,000 spheres)")
    parser.add_argument("--browser", action="store_true", help="gui: also with headless Chromium rendering it")
    parser.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--shape", choices=["sphere", "cluster", "stalk"], default="sphere",
                        help="pile: free spheres, or rigid clumps (an 8 mm cuboid cluster, a 20 x 3 mm stalk)")
    add_material_arguments(parser)
    parser.add_argument("--json", action="store_true")


def run(args) -> int:
    if args.what == "diagnose":
        return _bench_diagnose(args)
    args.rounds = args.rounds if args.rounds is not None else DEFAULT_ROUNDS.get(args.what, 1)
    if args.what == "flat":
        return _bench_flat(args)
    args.n = args.n if args.n is not None else DEFAULT_N[args.what]
    args.steps = args.steps if args.steps is not None else DEFAULT_STEPS.get(args.what)
    if args.what == "gui":
        from app.gui import overhead

        return overhead.main(["--particles", str(args.n), "--steps", str(args.steps), "--rounds", str(args.rounds)]
                             + (["--browser"] if args.browser else []) + (["--json"] if args.json else [])
                             + ([] if args.threads is None else ["--threads", str(args.threads)]))
    materials = materials_from_args(args)
    model = contact_model_from_args(args)
    radius = seed_radius_m(args.material)
    if args.what == "pile" and args.shape != "sphere":
        from shapes import cluster_template, stalk_template

        template = cluster_template("cuboid") if args.shape == "cluster" else stalk_template(0.02, 0.003)
        out = bench_clumps(materials, args.n, args.steps, args.threads, template, component=args.shape,
                           model=model).to_json()
        out["spheres_per_clump"] = len(template.radii_m)
    elif args.what == "pile":
        out = bench_pile(materials, args.n, args.steps, args.threads, radius, model).to_json()
    else:
        threads = set_threads(args.threads)
        t0 = time.perf_counter()
        test = LiftingCylinderTest(materials, model, n_particles=args.n, seed=args.seed, radius_m=radius)
        setup = time.perf_counter() - t0
        result = test.run()
        out = {"n": result.n_particles, "steps": result.steps, "threads": threads, "sim_time_s": result.sim_time_s,
               "wall_time_s": result.wall_time_s, "setup_s": setup,
               "particle_steps_per_s": result.n_particles * result.steps / result.wall_time_s,
               "angle_of_repose_deg": result.angle_of_repose_deg, "rolling_model": model.rolling}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in out.items()))
    return 0


def _bench_flat(args) -> int:
    try:
        sizes = [int(v) for v in args.sizes.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--sizes {args.sizes!r}: give whole numbers of spheres, comma-separated, e.g. "
                         f"{DEFAULT_SIZES}") from None
    out = bench_flat(materials_from_args(args), sizes, args.threads, seed_radius_m(args.material),
                     contact_model_from_args(args), rounds=args.rounds, chunk_particle_steps=args.chunk).to_json()
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for row in out["per_size"]:
        q1, q3 = row["cost_ratio_quartiles"]
        print(f"n={row['n']}: {row['particle_steps_per_s_median'] / 1e6:.2f} M particle-steps/s (median; best "
              f"{row['particle_steps_per_s_best'] / 1e6:.2f} M), cost per particle-step {row['cost_ratio_median']:.3f}x "
              f"the smallest's (quartiles {q1:.3f}-{q3:.3f}), {row['contacts_per_particle']:.2f} contacts a particle")
    print(f"threads={out['threads']}, rounds={out['rounds']}, largest/smallest={out['largest_over_smallest']:.3f}")
    return 0


def _bench_diagnose(args) -> int:
    import sys
    from pathlib import Path

    from app.gap import CASE_KINDS, GapLab, blind_benchmark
    from doe.executors import ProcessExecutor

    if args.cases < 1:
        raise ValueError("--cases must be at least 1")
    Path(args.store).parent.mkdir(parents=True, exist_ok=True)
    executor = ProcessExecutor(args.workers) if args.workers > 1 else None
    extra = {} if args.force_velocity is None else {"force_velocity": args.force_velocity}  # else the battery's
    if args.validation is not None:
        extra["validation"] = args.validation
    if args.design_runs is not None:
        extra["design_runs"] = args.design_runs
    if args.effects is not None:
        extra["effects"] = () if args.effects == "none" else tuple(e for e in args.effects.split(",") if e)
    kinds = tuple(args.kinds.split(",")) if args.kinds else CASE_KINDS
    lab = GapLab(size=args.size, tests=tuple(args.tests.split(",")) if args.tests else None, store=args.store,
                 executor=executor, progress=lambda m: print(m, file=sys.stderr), **extra)
    out = blind_benchmark(lab, args.cases, seed=args.seed, executor=executor,
                          progress=lambda m: print(m, file=sys.stderr), kinds=kinds)
    if args.json:
        print(json.dumps(out, indent=2, default=str))
    else:
        for k, v in out.items():
            if k != "case_rows":
                print(f"{k}: {v}")
    return 0
