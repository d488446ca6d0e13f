#!/bin/bash
# Five fresh seeds at the calibrated card's values, independent of the verification rounds' stopping rule.
cd /work/main
seq 9001 9005 | xargs -P 2 -I{} sh -c '.venv/bin/reposelab pile --material results/seed-3000-dt01/seed_calibrated.toml --n 3000 --seed {} --threads 1 --json > /tmp/confirm_{}.json'
echo CONFIRMDONE
