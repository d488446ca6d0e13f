#!/bin/bash
# The dense settled pile before (commit 154e91e, checked out in a worktree at $BEFORE) and after
# this session's engine changes (this tree), interleaved, nothing else running.
#   BEFORE=/work/before bash results/speed-zen2-2026-12-18/before_after.sh
set -e
AFTER=$(pwd)
fmt=results/speed-zen2-2026-12-18/fmt.py
run() {  # tree n steps threads
  (cd "$1" && PYTHONPATH="$1" "$AFTER/.venv/bin/reposelab" bench pile --n "$2" --steps "$3" --threads "$4" --json)
}
for rep in 1 2; do
  for cfg in "20000 2000 1" "20000 2000 2" "2000 20000 1" "200000 300 1"; do
    set -- $cfg
    for tree in "$BEFORE" "$AFTER"; do
      label=$([ "$tree" = "$BEFORE" ] && echo before || echo after)
      echo "$label n=$1 steps=$2 threads=$3 rep=$rep $(run "$tree" "$1" "$2" "$3" | python3 $fmt)"
    done
  done
done
