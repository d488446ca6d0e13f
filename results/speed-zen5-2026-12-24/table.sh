#!/bin/bash
# The issue's speed figures on this machine (2026-12-24, AMD EPYC family 26 model 2, Zen 5, 2 cores):
# the Zen 3 script of 2026-12-21, its outputs written here. Run from the repository root:
#   bash results/speed-zen5-2026-12-24/table.sh /tmp/liggghts-run
OUT=$(pwd)/results/speed-zen5-2026-12-24 exec bash "$(dirname "$0")/../speed-zen3-2026-12-21/table.sh" "$@"
