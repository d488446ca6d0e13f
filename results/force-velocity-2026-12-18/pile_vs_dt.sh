# The calibrated seed card on a random fill, pour seed 9001, one thread, at each dt fraction given.
# Usage (from the repository root): bash results/force-velocity-2026-12-18/pile_vs_dt.sh predicted|half-step 0.1 0.05 0.025

FV=$1; shift
for F in "$@"; do
  NUMBA_NUM_THREADS=1 .venv/bin/reposelab pile --material results/seed-3000-dt01/seed_calibrated.toml --n 3000 --seed 9001 --threads 1 --json --dt-fraction $F --fill-packing random --force-velocity $FV > results/force-velocity-2026-12-18/random_${FV}_$F.json
done
