"""`reposelab study-reader`: the pile reader's readings on cones of known angle and height."""
from __future__ import annotations

import json

from dem.synthetic_piles import reader_accuracy

NAME = "study-reader"
HELP = "how well the flank, cone and chord readings recover the angle of low random-packed cones"


def add_arguments(parser) -> None:
    parser.add_argument("--angles", type=float, nargs="+", default=[15.0, 25.0, 35.0], help="cone angles, deg")
    parser.add_argument("--heights", type=float, nargs="+", default=[4.0, 5.0, 6.0, 10.0],
                        help="cone heights in particle diameters")
    parser.add_argument("--packings", type=int, default=4, help="random packings per cone")
    parser.add_argument("--json", action="store_true")


def run(args) -> int:
    rows = reader_accuracy(args.angles, args.heights, args.packings)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'H/d':>5} {'true':>5} {'spheres':>8} {'flank':>12} {'cone':>6} {'chord':>12}")
    for r in rows:
        def show(name):
            v, sd = r[f"{name}_deg"], r[f"{name}_sd_deg"]
            return "-" if v is None else (f"{v:.1f}" + (f" ± {sd:.1f}" if sd is not None else ""))
        print(f"{r['height_d']:5.1f} {r['angle_deg']:5.1f} {r['spheres']:8d} {show('flank'):>12} {show('cone'):>6} {show('chord'):>12}")
    return 0
