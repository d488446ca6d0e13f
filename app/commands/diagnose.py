"""`reposelab diagnose MEASURED.csv`: where the sim-to-real gap lies, which candidate effect
explains it, how far it shrinks (doe/diagnosis.py; the battery runs go to the run store)."""
from __future__ import annotations

import json
import sys
from pathlib import Path


from app.commands.twin import add_battery_arguments, battery_tests
from app.gap import GapLab
from doe.diagnosis import read_measured
from doe.executors import ProcessExecutor

NAME = "diagnose"
HELP = "diagnose the sim-to-real gap from a table of measured responses (test, component, response, value, sd)"


def add_arguments(parser) -> None:
    parser.add_argument("measured", help="CSV with columns test, component, response, value, sd; or `paper`: "
                        "what the paper measured (its angle of repose and the ranges of Tables 2-5)")
    add_battery_arguments(parser)
    parser.add_argument("--calibration-tests", default=None,
                        help="comma-separated tests (or test.response) the baseline is calibrated on "
                             "(default: the paper's angle of repose and single-particle tests)")
    parser.add_argument("--effects", default=None, help="comma-separated candidate effects (default: the library)")
    parser.add_argument("--strength", action="append", default=[], metavar="EFFECT=S1,S2,...",
                        help="strengths at which an effect's signature is simulated, instead of the library's "
                             "(repeat per effect): fewer where a battery run is dear, e.g. cohesion=2.5e4,6.25e4")
    parser.add_argument("--store", default="runs/diagnosis.sqlite", help="run store of the battery runs")
    parser.add_argument("--workers", type=int, default=1, help="battery runs side by side")
    parser.add_argument("--alpha", type=float, default=0.01, help="significance of the gap gate")
    parser.add_argument("--validation", type=int, default=GapLab.validation,
                        help="battery runs spread over the parameters' region that measure the linear "
                             "surrogate's own error and add it to every response's variance (default 0: off; "
                             "the table from --surrogate-csv shows it)")
    parser.add_argument("--step-seeds", type=int, default=GapLab.step_seeds, metavar="K",
                        help="seeds each parameter's finite-difference step is run at, averaged (1 to 3; default 1): "
                             "more where one run's DEM noise is as large as what a step moves, as for a cluster pile")
    parser.add_argument("--design-runs", type=int, default=None, metavar="N",
                        help="fit the sensitivities to an N-run Plackett-Burman design over the measured ranges "
                             "instead of one finite-difference step each (8, 12, 16, 20 or 24; 0: the steps; "
                             "default: 12 for the cluster, whose pile's DEM noise swamps a step, else 0)")
    parser.add_argument("--confirm", action="store_true", help="run the real DEM battery at the refit point")
    parser.add_argument("--confirm-replicates", type=int, default=1, metavar="N",
                        help="DEM seeds at the refit point, averaged (default 1): more where one run's noise is "
                             "as large as the gap, as for a cluster pile")
    parser.add_argument("--surrogate-csv", default=None, metavar="PATH",
                        help="also write the surrogate: per response its centre, DEM sd, sensitivities, and each "
                             "effect's change and DEM sd at each simulated strength")
    parser.add_argument("--json", action="store_true")


def parse_strengths(items) -> dict[str, tuple[float, ...]]:
    """{effect: strengths} from --strength EFFECT=S1,S2 entries."""
    out = {}
    for item in items or ():
        name, sep, values = item.partition("=")
        try:
            out[name.strip()] = tuple(float(v) for v in values.split(",") if v.strip())
        except ValueError:
            out[name.strip()] = ()
        if not sep or not name.strip() or not out[name.strip()]:
            raise ValueError(f"--strength {item!r}: write EFFECT=S1,S2,... with numbers, e.g. cohesion=2.5e4,6.25e4")
    return out


def lab_from_args(args, progress=None) -> GapLab:
    store = Path(args.store)
    store.parent.mkdir(parents=True, exist_ok=True)
    return GapLab(component=args.component, size=args.size, tests=battery_tests(args),
                  calibration_tests=tuple(args.calibration_tests.split(",")) if args.calibration_tests else None,
                  store=store, effects=tuple(args.effects.split(",")) if args.effects else None,
                  strengths=parse_strengths(getattr(args, "strength", None)) or None,
                  executor=ProcessExecutor(args.workers) if args.workers > 1 else None, progress=progress,
                  alpha=args.alpha, validation=args.validation, step_seeds=args.step_seeds,
                  design_runs=args.design_runs)


def run(args) -> int:
    if args.confirm_replicates < 1:
        raise ValueError(f"--confirm-replicates {args.confirm_replicates}: give 1 or more DEM runs")
    lab = lab_from_args(args, progress=lambda m: print(m, file=sys.stderr))
    measured = lab.paper_measured() if args.measured == "paper" else read_measured(args.measured, args.component)
    result = lab.diagnose(measured)
    if args.surrogate_csv:
        Path(args.surrogate_csv).parent.mkdir(parents=True, exist_ok=True)
        lab.surrogate().to_frame().to_csv(args.surrogate_csv, index=False)
    out = result.to_json()
    # what a quiet gate means: the power this table had against each candidate (doe/power.py)
    seen = lab.detectability(measured)
    out["detectability"] = json.loads(seen.to_json(orient="records"))
    if args.confirm:
        out["confirmation"] = lab.confirm(result, measured, replicates=args.confirm_replicates)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"verdict: {result.verdict}")
    g = result.gate
    print(f"gate: held-out chi2 {g['held_out_chi2']:.1f} on {g['held_out_dof']} (p {g['held_out_p']:.3g}), "
          f"calibration chi2 {g['calibration_chi2']:.1f} on {g['calibration_dof']:.1f} (p {g['calibration_p']:.3g})")
    print(result.residual_map[["key", "role", "measured", "predicted", "z"]].to_string(index=False))
    print(result.ranking.to_string(index=False))
    print(result.parameters.to_string(index=False))
    print("shrink:", json.dumps(result.shrink))
    print("what this table could see, for a material at the surrogate's centre (the gate's false-positive rate, "
          "then its power at each candidate's farthest simulated strength):")
    print(seen.to_string(index=False))
    if args.confirm:
        c = out["confirmation"]
        print(f"DEM at the refit point ({len(c['seeds'])} run(s)): held-out RMS z {c['held_out_rms_z']:.3f}, "
              f"largest |z| {c['max_abs_z']:.2f}; against the surrogate's prediction there, largest |z| "
              f"{c['surrogate_max_abs_z']:.2f}"
              + ("" if c["surrogate_holds"] else " -- the linear surrogate does not hold there: the answer above "
                 "does not stand"))
    return 0
