"""The creep traces side by side: the readings when the shipped protocol reads the pile (1.41 s),
0.5, 1.0 and 2.0 s later, and the drift of the chord and the height over the rest (least squares
over every reading from the end of the lift on).

usage: python creep_table.py TRACE.jsonl [...]
"""
import json
import sys

import numpy as np


def main(paths):
    print("trace | reading | 1.40 s | 1.90 s | 2.40 s | 3.40 s | drift over the rest")
    for path in paths:
        rows = [json.loads(line) for line in open(path)]
        rows = [r for r in rows if "angle_deg" in r and "final" not in r]
        t = np.array([r["t_s"] for r in rows])
        for key, unit in (("chord_deg", "deg"), ("angle_deg", "deg"), ("height_mm", "mm")):
            y = np.array([r[key] for r in rows])
            at = [y[np.argmin(abs(t - s))] for s in (1.40, 1.90, 2.40, 3.40)]
            rest = t >= 1.40
            slope = np.polyfit(t[rest], y[rest], 1)[0]
            print(f"{path} | {key} | " + " | ".join(f"{v:.2f}" for v in at) + f" | {slope:+.2f} {unit}/s")


if __name__ == "__main__":
    main(sys.argv[1:])
