"""`reposelab intrinsic`: reduce lab readings to intrinsic parameters by the paper's Eqs. (1)-(7)."""
from __future__ import annotations

import json

from doe.intrinsic import REQUIRED, TESTS, reduce_file
from doe.report import text_table

NAME = "intrinsic"
HELP = ("reduce raw lab readings (CSV) to Poisson's ratio, elastic/shear modulus, static and rolling friction or "
        "restitution by the paper's Eqs. (1)-(7), with mean, SD and SE")

COLUMNS_HELP = "; ".join(f"{t}: {', '.join(c)}" for t, c in REQUIRED.items())


def add_arguments(parser) -> None:
    parser.add_argument("table", help="CSV of readings, one row per test (printed Mean/SD/SE rows are compared, "
                                      "not used)")
    parser.add_argument("--test", choices=TESTS, required=True,
                        help=f"which reduction; raw columns (units: mm, N, mm^2, deg, m/s): {COLUMNS_HELP}. "
                             "modulus also takes strain (or B1, B2) and nu; rolling takes r (mm). "
                             "A table of already reduced values (one numeric column per group, like Table 1) "
                             "is summarised as it is")
    parser.add_argument("--group", help="column whose values split the readings into groups (e.g. component)")
    parser.add_argument("--poisson", type=float, help="Poisson's ratio for G = E/(2(1+nu)) (modulus test)")
    parser.add_argument("--index", help="run-label column (default: the first column if named like Number/Test)")
    parser.add_argument("--readings", action="store_true", help="also print every reduced reading")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def run(args) -> int:
    r = reduce_file(args.table, args.test, group=args.group, poisson=args.poisson, index=args.index)
    if args.json:
        out = r.to_dict()
        if not args.readings:
            out.pop("per_reading")
        print(json.dumps(out, indent=2, ensure_ascii=False))
        return 0
    print(text_table(r.summary))
    if len(r.printed):
        print("\nprinted vs computed")
        print(text_table(r.printed))
    if args.readings:
        print()
        print(text_table(r.per_reading))
    for n in r.notes:
        print(f"- {n}")
    return 0
