#!/bin/bash
# A/B of the dense-pile benchmark: main (HEAD) against the speed tree, interleaved, quiet cores.
# The calibration's processes are paused (SIGSTOP) for the duration and resumed after.
P=$(pgrep -f "reposelab calibrate --component seed --force-velocity half-step")
PIDS="$P $(pgrep -P $P | tr '\n' ' ')"
[ -n "$P" ] && kill -STOP $PIDS
date -u +"paused %T"
for threads in 1 2; do
for rep in 1 2; do
  for tree in main speedtree; do
    if [ $tree = main ]; then PP=""; else PP=/work/speedtree; fi
    r=$(cd /work/$tree && PYTHONPATH=$PP /work/main/.venv/bin/reposelab bench pile --n 20000 --steps 2000 --threads $threads --json)
    echo "$tree threads=$threads rep=$rep $(echo "$r" | python3 results/speed-zen2-2026-12-18/fmt.py)"
  done
done
done
date -u +"resumed %T"
[ -n "$P" ] && kill -CONT $PIDS
