#!/bin/bash
# LIGGGHTS 3.8 and reposelab on the whole 4,000-seed lifting-cylinder test, run in alternation, so
# that a VM whose speed drifts slows both engines of a pair alike: three pairs on 1 rank / thread
# (LIGGGHTS first, then reposelab first, then LIGGGHTS first), then two on 2. Each line of
# beside_interleaved.txt is one run; python3 beside_ratio.py (in this folder) pairs them.
# Run from the repository root:  bash results/speed-zen5-slow-2026-12-25/beside_interleaved.sh /tmp/liggghts-beside
set -e
REPO=$(pwd); W=${1:-/tmp/liggghts-beside}; OUT=$REPO/results/speed-zen5-slow-2026-12-25
R=$REPO/.venv/bin/reposelab
mkdir -p "$W" && cd "$W"
cp /work/shared/peers/liggghts/in.aor .
python3 /work/shared/peers/liggghts/make_cylinder_stl.py cylinder.stl 0.010 0.0002 0.090 60 0.002 > /dev/null
: > "$OUT/beside_interleaved.txt"
lig() {  # ranks pair
  if [ "$1" = 1 ]; then liggghts -in in.aor -var rf cdt -var N 4000 -var tag b$2 -log log.b$2 > /dev/null
  else mpirun --allow-run-as-root -np 2 liggghts -in in.aor -var rf cdt -var N 4000 -var tag b$2 -log log.b$2 > /dev/null; fi
  python3 - "$1" "$2" log.b$2 >> "$OUT/beside_interleaved.txt" <<'PY'
import re, sys
t = ps = 0.0
for line in open(sys.argv[3]):
    m = re.match(r"Loop time of (\S+) on \d+ procs for (\d+) steps with (\d+) atoms", line)
    if m:
        t += float(m.group(1)); ps += int(m.group(2)) * int(m.group(3))
print(f"pair {sys.argv[2]} threads {sys.argv[1]} liggghts loop {t:.1f} s rate {ps / t / 1e6:.3f} M")
PY
}
ours() {  # threads pair
  $R bench aor --n 4000 --threads $1 --rolling relative --json > r.json
  python3 -c "import json; d = json.load(open('r.json')); print(f\"pair $2 threads $1 reposelab wall {d['wall_time_s']:.1f} s rate {d['particle_steps_per_s'] / 1e6:.3f} M\")" >> "$OUT/beside_interleaved.txt"
}
lig 1 1; ours 1 1
ours 1 2; lig 1 2
lig 1 3; ours 1 3
lig 2 4; ours 2 4
ours 2 5; lig 2 5
