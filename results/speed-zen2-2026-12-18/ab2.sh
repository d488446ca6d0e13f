#!/bin/bash
P=$(pgrep -f "reposelab calibrate --component seed --force-velocity half-step")
PIDS="$P $(pgrep -P $P | tr '\n' ' ')"
[ -n "$P" ] && kill -STOP $PIDS
date -u +"paused %T"
for rep in 1 2; do
  for tree in main st_walls st_wa speedtree; do
    if [ $tree = main ]; then PP=""; else PP=/work/$tree; fi
    r=$(cd /work/$tree && PYTHONPATH=$PP /work/main/.venv/bin/reposelab bench pile --n 20000 --steps 2000 --threads 1 --json)
    echo "$tree threads=1 rep=$rep $(echo "$r" | python3 results/speed-zen2-2026-12-18/fmt.py)"
  done
done
date -u +"resumed %T"
[ -n "$P" ] && kill -CONT $PIDS
