#!/bin/bash
# The peer's own flat cost on this machine: LIGGGHTS 3.8 on the dense settled pile (in.flat) at
# 2,028 / 20,412 / 201,840 seeds, one rank, sizes in turn (forward, then backward), about 10 M
# particle-steps timed at each after 300 settling steps; between LIGGGHTS rounds, reposelab's
# `bench flat` (2,000 / 20,000 / 200,000) on one thread. Run from the repository root:
#   bash results/speed-zen5-slow-2026-12-25/flat_liggghts.sh /tmp/liggghts-flat
set -e
REPO=$(pwd); W=${1:-/tmp/liggghts-flat}; OUT=$REPO/results/speed-zen5-slow-2026-12-25
mkdir -p "$W" && cp "$OUT/in.flat" "$W/" && cd "$W"
: > "$OUT/flat_liggghts.txt"
one() {  # side layers steps
  liggghts -in in.flat -var side $1 -var layers $2 -var settle 300 -var steps $3 -log log.$1 > /dev/null
  n=$(( $1 * $1 * $2 ))
  t=$(grep "Loop time" log.$1 | tail -1 | awk '{print $4}')
  echo "liggghts n $n steps $3 loop $t s rate $(python3 -c "print(round($n * $3 / $t / 1e6, 3))") M" >> "$OUT/flat_liggghts.txt"
}
for round in 1 2; do
  one 13 12 5000; one 27 28 500; one 58 60 50
  one 58 60 50; one 27 28 500; one 13 12 5000
  $REPO/.venv/bin/reposelab bench flat --threads 1 --rounds 5 --json > "$OUT/flat-1thread-beside-$round.json"
done
