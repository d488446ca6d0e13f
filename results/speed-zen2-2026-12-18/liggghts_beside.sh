#!/bin/bash
# LIGGGHTS 3.8 (Debian's liggghts) beside reposelab on the whole 4,000-seed lifting-cylinder test,
# one script, back to back, nothing else running. Run from the repository root:
#   bash results/speed-zen2-2026-12-18/liggghts_beside.sh /tmp/liggghts-run
set -e
REPO=$(pwd); W=${1:-/tmp/liggghts-run}; OUT=$REPO/results/speed-zen2-2026-12-18/liggghts
mkdir -p "$W" "$OUT" && cd "$W"
cp /work/shared/peers/liggghts/in.aor /work/shared/peers/liggghts/aor_analysis.py .
python3 /work/shared/peers/liggghts/make_cylinder_stl.py cylinder.stl 0.010 0.0002 0.090 60 0.002
R=$REPO/.venv/bin/reposelab
{ /usr/bin/time -f "liggghts 1 rank wall %e s" liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt1 -log log1 > l1.out; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "reposelab 1 thread wall %e s" $R bench aor --n 4000 --threads 1 --rolling relative --json > "$OUT/r1.json"; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "liggghts 2 ranks wall %e s" mpirun --allow-run-as-root -np 2 liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt2 -log log2 > l2.out; } 2>> "$OUT/wall.txt"
{ /usr/bin/time -f "reposelab 2 threads wall %e s" $R bench aor --n 4000 --threads 2 --rolling relative --json > "$OUT/r2.json"; } 2>> "$OUT/wall.txt"
python3 aor_analysis.py final_cdt1.dump > "$OUT/liggghts_angle_1rank.txt" 2>&1 || true
grep -h "Loop time" log1 log2 > "$OUT/liggghts_loop_times.txt" || true
echo done >> "$OUT/wall.txt"
