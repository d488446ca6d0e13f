"""The 800-stalk screening read three ways: the chord with its unread piles as 0 deg (what the
pipeline did), the chord with them left out, and the pile height, which every pile has.
Main effects (high minus low, coded -1/+1 from the design's own levels) and p-values by OLS.

usage: python screening_reread.py [STORE]   (default: the store kept beside this script)
"""
import json
import sqlite3
import sys
from pathlib import Path

import pandas as pd
import statsmodels.formula.api as smf


def main(store):
    con = sqlite3.connect(store)
    rows = con.execute("select inputs, outputs from runs where stage like '%/screening'").fetchall()
    runs = pd.DataFrame([json.loads(i) | json.loads(o) for i, o in rows])
    factors = [c for c in "ABCDEF" if c in runs]
    for c in factors:
        lo, hi = runs[c].min(), runs[c].max()
        runs[f"{c}_coded"] = (2 * runs[c] - lo - hi) / (hi - lo)
    terms = " + ".join(f"{c}_coded" for c in factors)
    readings = {
        "chord, unread = 0 deg": (runs, "chord_angle_deg"),
        "chord, unread left out": (runs[runs["chord_angle_deg"] > 0], "chord_angle_deg"),
        "pile height, mm": (runs, "pile_height_mm"),
    }
    for name, (data, response) in readings.items():
        fit = smf.ols(f"{response} ~ {terms}", data).fit()
        table = pd.DataFrame({"effect": 2 * fit.params, "p": fit.pvalues}).drop("Intercept")
        table.index = [i.removesuffix("_coded") for i in table.index]
        print(f"{name} ({len(data)} piles, {int(fit.df_resid)} residual df)")
        print(table.round(4).to_string(), end="\n\n")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).with_name("store.sqlite"))
