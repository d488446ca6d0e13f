#!/bin/bash
# Confirmation piles of the half-step card, outside the procedure: seeds 9001-9005 at the card's
# timestep (0.1 T_R) and seeds 9001, 9002 at half of it (0.05 T_R), two at a time.
cd "$(dirname "$0")/../../.."
CARD=results/seed-3000-hs01/seed_calibrated.toml
OUT=results/seed-3000-hs01/confirmation
{ for s in 9001 9002; do echo "0.05 $s"; done; for s in 9001 9002 9003 9004 9005; do echo "0.1 $s"; done; } | \
  xargs -P 2 -L 1 bash -c '.venv/bin/reposelab pile --material '$CARD' --n 3000 --seed $1 --threads 1 --dt-fraction $0 --json > '$OUT'/pile-dt$0-seed$1.json'
