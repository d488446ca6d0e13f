#!/bin/bash
# The issue's speed figures on this machine (2026-12-25, AMD EPYC family 26 model 2, Zen 5 VM, 2 cores):
# the Zen 3 script of 2026-12-21 (piles, LIGGGHTS 3.8 beside reposelab on the whole 4,000-seed test),
# then `reposelab bench flat` on one thread, twice. Run from the repository root:
#   bash results/speed-zen5-slow-2026-12-25/table.sh /tmp/liggghts-run
set -e
OUT=$(pwd)/results/speed-zen5-slow-2026-12-25
date -u > $OUT/table.log
OUT=$OUT bash "$(dirname "$0")/../speed-zen3-2026-12-21/table.sh" "$@"
for r in 1 2; do
  .venv/bin/reposelab bench flat --threads 1 --json > $OUT/flat-1thread-$r.json
done
date -u >> $OUT/table.log
