#!/bin/bash
# The issue's speed figures on this machine (2026-12-21, AMD EPYC family 25 model 1, Zen 3, 2 cores),
# one script, back to back, nothing else running: the dense settled pile at 2,000 / 20,000 / 200,000
# spheres, then LIGGGHTS 3.8 (Debian's liggghts) beside reposelab on the whole 4,000-seed test
# (`cdt` against `relative`), 1 rank / thread and 2. Run from the repository root:
#   bash results/speed-zen3-2026-12-21/table.sh /tmp/liggghts-run
set -e
REPO=$(pwd); W=${1:-/tmp/liggghts-run}; OUT=${OUT:-$REPO/results/speed-zen3-2026-12-21}  # where the outputs go
R=$REPO/.venv/bin/reposelab; fmt=$REPO/results/speed-zen2-2026-12-18/fmt.py
$R bench pile --n 2000 --steps 200 --threads 1 --json > /dev/null   # compile, if the cache is cold
for rep in 1 2; do
  for cfg in "20000 2000 1" "20000 2000 2" "2000 20000 1" "200000 300 1"; do
    set -- $cfg
    echo "pile n=$1 steps=$2 threads=$3 rep=$rep $($R bench pile --n "$1" --steps "$2" --threads "$3" --json | python3 $fmt)"
  done
done > "$OUT/pile.txt"
mkdir -p "$W" && cd "$W"
cp /work/shared/peers/liggghts/in.aor /work/shared/peers/liggghts/aor_analysis.py .
python3 /work/shared/peers/liggghts/make_cylinder_stl.py cylinder.stl 0.010 0.0002 0.090 60 0.002
: > "$OUT/wall.txt"
{ /usr/bin/time -f "liggghts 1 rank wall %e s" liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt1 -log log1 > l1.out; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "reposelab 1 thread wall %e s" $R bench aor --n 4000 --threads 1 --rolling relative --json > "$OUT/r1.json"; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "liggghts 2 ranks wall %e s" mpirun --allow-run-as-root -np 2 liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt2 -log log2 > l2.out; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "reposelab 2 threads wall %e s" $R bench aor --n 4000 --threads 2 --rolling relative --json > "$OUT/r2.json"; } 2>> "$OUT/wall.txt"
grep -h "Loop time" log1 log2 > "$OUT/liggghts_loop_times.txt" || true
python3 aor_analysis.py final_cdt1.dump > "$OUT/liggghts_angle_1rank.txt" 2>&1 || true
echo done >> "$OUT/wall.txt"
