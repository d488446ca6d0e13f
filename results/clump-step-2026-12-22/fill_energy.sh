#!/bin/bash
# each run resumes on its own copy of the committed store, so the pile it runs is the 13th surface pile
cd /work/main
for f in "$@"; do
  .venv/bin/python -c "
import sqlite3
s=sqlite3.connect('results/mixture-probe-2026-12-22/calib-mixture.sqlite'); d=sqlite3.connect('runs/slowpile/calib-$f.sqlite'); s.backup(d); d.close()"
  NUMBA_NUM_THREADS=1 .venv/bin/python results/clump-step-2026-12-22/fill_energy.py $f 0.45 runs/slowpile/fill-energy-$f.json -- calibrate --component mixture \
    --config results/mixture-probe-2026-12-22/mixture-closure.toml --executor serial --threads 1 --store runs/slowpile/calib-$f.sqlite --out runs/slowpile/out-$f --json
done
