#!/bin/bash
cd /tmp/speed
/usr/bin/time -f "liggghts1b wall %e s" liggghts -in in.aor -var rf cdt -var N 4000 -var tag cdt1b -log log1b > l1b.out
/usr/bin/time -f "reposelab1b wall %e s" /work/main/.venv/bin/reposelab bench aor --n 4000 --threads 1 --rolling relative --json > r1b.json
echo ALLDONE
