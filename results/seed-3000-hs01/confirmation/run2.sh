#!/bin/bash
# Seeds 9003-9005 at half the card's timestep (0.05 T_R), after run.sh, two at a time.
cd "$(dirname "$0")/../../.."
CARD=results/seed-3000-hs01/seed_calibrated.toml
OUT=results/seed-3000-hs01/confirmation
while pgrep -f "confirmation/run.sh" >/dev/null; do sleep 5; done
printf "0.05 9003\n0.05 9004\n0.05 9005\n" | \
  xargs -P 2 -L 1 bash -c '.venv/bin/reposelab pile --material '$CARD' --n 3000 --seed $1 --threads 1 --dt-fraction $0 --json > '$OUT'/pile-dt$0-seed$1.json'
