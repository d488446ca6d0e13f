"""The numba DEM engine (see dem/simulation.py for the step order)."""
import os

import numba

# Prefer OpenMP over TBB for numba's parallel kernels. A system TBB (Debian's libtbb12, pulled in
# by liggghts, for one) makes numba pick TBB by default, and on this project's 2-core machines
# TBB ran the 4,000-seed lifting-cylinder test on 2 threads in 70 s against OpenMP's 50 s, and
# let a second thread launching kernels (the GUI's engine thread after the main one) fall to
# 50 steps/s (README, Speed). NUMBA_THREADING_LAYER or NUMBA_THREADING_LAYER_PRIORITY still decide.
if "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
