"""`reposelab reproduce-paper`: recompute the reference paper's ANOVA tables, Eq. (8) and optimum from its own
tables, and list where they disagree."""
from __future__ import annotations

import json

from doe.reproduce import format_reproduction, reproduce_paper

NAME = "reproduce-paper"
HELP = "reproduce Tables 9 and 13, Eq. (8) and the optimum of the millet paper from Tables 7–12, with the anomalies"


def add_arguments(parser) -> None:
    parser.add_argument("--json", action="store_true", help="machine-readable report")


def run(args) -> int:
    report = reproduce_paper()
    if args.json:
        print(json.dumps(report, indent=2, ensure_ascii=False))
    else:
        print(format_reproduction(report))
    return 0
