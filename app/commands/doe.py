"""`reposelab doe`: analyse a design table (checks, ANOVA, printed-ANOVA reconciliation) or list a run store."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from doe.analyze import analyze_table, format_analysis
from doe.report import json_safe, records, text_table
from doe.runstore import RunStore

NAME = "doe"
HELP = ("design of experiments: `doe analyze TABLE.csv --design pb|bbd --response COLUMN` prints the ANOVA and "
        "the table's anomalies; `doe runs STORE.sqlite` lists a calibration run store")


def add_arguments(parser) -> None:
    parser.add_argument("action", choices=["analyze", "runs"], help="analyze: a coded design table; runs: a run store")
    parser.add_argument("path", help="the CSV table (analyze) or the SQLite run store (runs)")
    parser.add_argument("--design", choices=["pb", "bbd"], help="pb: Plackett–Burman, main effects; bbd: Box–Behnken, quadratic")
    parser.add_argument("--response", help="response column (exact name, or a unique part of it, e.g. 'angle')")
    parser.add_argument("--factors", help="comma-separated coded factor columns (default: every -1/0/+1 column)")
    parser.add_argument("--index", default="Number", help="run-label column, if present (default: Number)")
    parser.add_argument("--published", help="CSV of the printed ANOVA to reconcile with (Source, Sum of Squares, ...)")
    parser.add_argument("--calibration", help="runs: show this calibration's stage tables")
    parser.add_argument("--json", action="store_true", help="machine-readable output")


def _read_csv(path: str) -> pd.DataFrame:
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"no such file: {path}")
    return pd.read_csv(p, dtype=str, keep_default_na=False, encoding="utf-8")


def run(args) -> int:
    if args.action == "runs":
        return _runs(args)
    if not args.design or not args.response:
        raise ValueError("analyze needs --design pb|bbd and --response COLUMN")
    table = _read_csv(args.path)
    if args.index in table.columns:
        table = table.set_index(args.index)
        try:  # printed run numbers: report them as numbers
            table.index = table.index.astype(int)
        except ValueError:
            pass
    factors = None if not args.factors else [c.strip() for c in args.factors.split(",") if c.strip()]
    published = _read_csv(args.published) if args.published else None
    analysis = analyze_table(table, args.design, args.response, factors, printed_anova=published)
    if args.json:
        print(json.dumps(analysis.to_dict(), indent=2, ensure_ascii=False))
    else:
        print(format_analysis(analysis))
    return 0


def _runs(args) -> int:
    if not Path(args.path).is_file():
        raise ValueError(f"no run store at {args.path}")
    with RunStore(args.path) as store:
        if args.calibration:
            names = store.table_names(args.calibration)
            out = {n: store.table(args.calibration, n) for n in names}
            if args.json:
                print(json.dumps(json_safe(out), indent=2, ensure_ascii=False))
            else:
                for n, t in out.items():
                    print(f"== {n} ==\n{text_table(t)}\n")
            return 0
        cal, runs = store.calibrations(), store.runs()
        if args.json:
            print(json.dumps({"calibrations": records(cal), "runs": len(runs)}, indent=2))
        else:
            print(text_table(cal) if not cal.empty else "no calibrations")
            print(f"{len(runs)} completed runs")
    return 0
