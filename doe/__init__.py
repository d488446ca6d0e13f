"""Design of experiments for DEM calibration: designs, checks, ANOVA, inverse calibration, the
staged pipeline, its run store and executors.

`doe` never imports `dem` or `app`: every stage takes an injected `simulate(runs) -> responses`.
Import from the submodules (`doe.plackett_burman`, `doe.anova`, `doe.pipeline`, ...); each holds
one idea.
"""
