#!/bin/bash
# The per-core and flat-cost figures on this machine, back to back, nothing else running.
# Run from the repository root: bash results/speed-flat-zen5-night-2026-12-24/table.sh
OUT=results/speed-flat-zen5-night-2026-12-24
date -u > $OUT/table.log
for r in 1 2; do
  .venv/bin/reposelab bench flat --threads 1 --json > $OUT/flat-1thread-$r.json
  .venv/bin/reposelab bench pile --n 20000 --threads 1 --json > $OUT/pile-20000-1thread-$r.json
  .venv/bin/reposelab bench pile --n 20000 --threads 2 --json > $OUT/pile-20000-2threads-$r.json
done
.venv/bin/reposelab bench flat --threads 2 --json > $OUT/flat-2threads.json
date -u >> $OUT/table.log
