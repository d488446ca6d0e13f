"""`reposelab twin`: a "real" material with an effect switched on, measured by the test battery.

Writes the measured responses (test, component, response, value, sd) with each response's
replicate noise of a real lab measurement, and, separately, the truth (effects, strengths,
parameters, DEM seed, noise-free responses). `reposelab diagnose` reads only the former.
"""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from app.gap import GapLab
from app.io import check_output_path
from dem.effects import EFFECTS

NAME = "twin"
HELP = "simulate a 'real' material with an unmodelled effect switched on and write its measured responses"


def add_battery_arguments(parser) -> None:
    parser.add_argument("--component", default="seed", choices=["seed", "cluster", "stalk"])
    parser.add_argument("--size", default="small", choices=["small", "real"],
                        help="particle counts of the bulk tests (small: a few hundred; real: thousands)")
    parser.add_argument("--tests", default=None, help="comma-separated battery tests (default: all)")


def battery_tests(args):
    return tuple(t.strip() for t in args.tests.split(",")) if args.tests else None


def parse_effects(effect: str, strength: float | None, also: list[str]) -> dict[str, float]:
    effects = {}
    if effect != "none":
        if effect not in EFFECTS:
            raise ValueError(f"unknown effect {effect!r}; choose none or one of {', '.join(EFFECTS)}")
        effects[effect] = EFFECTS[effect].typical if strength is None else float(strength)
    for item in also:
        try:
            name, value = item.split("=")
            effects[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"cannot read --also {item!r}: write NAME=STRENGTH, e.g. air_drag=0.5") from None
    return effects


def add_arguments(parser) -> None:
    parser.add_argument("--effect", required=True, help=f"none, or one of {', '.join(EFFECTS)}")
    parser.add_argument("--strength", type=float, default=None, help="the effect's strength in its unit "
                        "(default: its typical value, dem/effects.py)")
    parser.add_argument("--also", action="append", default=[], metavar="NAME=STRENGTH",
                        help="switch on a further effect (repeatable): two effects at once")
    parser.add_argument("--seed", type=int, default=0, help="noise and DEM seed of the twin")
    parser.add_argument("--set", action="append", default=[], metavar="PAIR.PARAM=VALUE",
                        help="the twin's true contact parameter (default: the paper's calibrated value)")
    add_battery_arguments(parser)
    parser.add_argument("--out", required=True, help="measured responses, CSV")
    parser.add_argument("--truth", required=True, help="the truth, JSON (never read by diagnose)")
    parser.add_argument("--json", action="store_true")


def run(args) -> int:
    check_output_path(args.out, "--out")  # now, not after the battery has run
    check_output_path(args.truth, "--truth")
    effects = parse_effects(args.effect, args.strength, args.also)
    theta = {}
    for item in args.set:
        try:
            name, value = item.split("=")
            theta[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"cannot read --set {item!r}: write PAIR.PARAM=VALUE") from None
    lab = GapLab(component=args.component, size=args.size, tests=battery_tests(args))
    known = {p.name for p in lab.parameters()}
    if set(theta) - known:
        raise ValueError(f"--set names {sorted(set(theta) - known)}; the twin's parameters are {sorted(known)}")
    case = lab.twin(effects, args.seed, theta)
    pd.DataFrame(case.measured).to_csv(args.out, index=False)
    Path(args.truth).write_text(json.dumps(case.truth, indent=2))
    if args.json:
        print(json.dumps({"measured": args.out, "truth": args.truth, "rows": len(case.measured)}, indent=2))
    else:
        print(f"wrote {len(case.measured)} measured responses to {args.out}, the truth to {args.truth}")
    return 0
