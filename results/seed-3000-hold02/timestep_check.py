"""Is the creep-free seed calibration's pile converged in the timestep? Its verification piles
(rows K ... of tables/verification_runs.csv, counted from 1, at the calibrated values of
summary.json) rerun at another dt_fraction, with the calibration's own settings otherwise.

usage: PYTHONPATH=. python timestep_check.py RUN_FOLDER DT_FRACTION K [K ...]   (one JSON line a pile)
"""
import json
import sys
from pathlib import Path

import pandas as pd

from dem.rigs.calibration import load_calibration_config


def main(folder, dt_fraction, rows):
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    config = load_calibration_config("seed", overrides={  # the run's command: --force-velocity half-step
        "calibration": {"rolling": summary["rolling"], "force_velocity": "half-step"},
        "geometry": {"fill_packing": summary["geometry"].get("fill_packing", "lattice")}})
    runs = pd.read_csv(folder / "tables" / "verification_runs.csv")
    for row in runs.iloc[[k - 1 for k in rows]].itertuples():
        pile = config.simulator.pile(summary["values"], int(row.seed), dt_fraction=dt_fraction)
        print(json.dumps({"seed": int(row.seed), "dt_fraction": dt_fraction,
                          "angle_of_repose_deg": pile.angle_of_repose_deg, "chord_angle_deg": pile.chord_angle_deg,
                          "pile_height_mm": 1e3 * pile.pile_height_m,
                          "at_calibration_dt": {"angle_of_repose_deg": row.angle_of_repose_deg,
                                                "chord_angle_deg": row.chord_angle_deg}}), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), [int(k) for k in sys.argv[3:]])
