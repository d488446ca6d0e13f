#!/bin/bash
cd /work/main
while ! grep -q CONFIRMDONE /tmp/confirm.out; do sleep 5; done
printf "9001\n9002\n" | xargs -P 2 -I{} sh -c '.venv/bin/reposelab pile --material results/seed-3000-dt01/seed_calibrated.toml --n 3000 --seed {} --threads 1 --dt-fraction 0.05 --json > /tmp/dt005_{}.json'
echo DT005DONE
