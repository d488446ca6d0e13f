#!/bin/bash
# Probe piles of the mixture rig in a 56 mm cylinder: the card's values, one seed after another,
# on one thread (the stalk calibration held the other two processes).
cd "$(dirname "$0")/../.."
for seed in "$@"; do
  NUMBA_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python results/mixture-narrow-2026-12-24/probe.py \
    results/mixture-narrow-2026-12-24/probe56.jsonl "$seed" \
    fill_packing=random fill_until_settled=true lift_until_clear=true \
    cylinder_inner_diameter_m=0.056 cylinder_height_m=0.44 fill_top_m=0.43
done
