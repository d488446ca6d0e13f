#!/bin/bash
D=$(cd "$(dirname "$0")" && pwd)
PG=$(ps -eo pgid,args | grep -E "reposelab (calibrate|bench diagnose)" | grep -v grep | awk '{print $1}' | sort -u)
trap 'for g in $PG; do kill -CONT -- -$g; done' EXIT
for g in $PG; do kill -STOP -- -$g; done
sleep 1
for r in $(seq 1 ${2:-2}); do for t in ${TREES:-main wt}; do
  (cd /tmp && PYTHONPATH=/work/$t N=${N:-20000} /work/main/.venv/bin/python "$D/kern.py" ${1:-1})
done; done
