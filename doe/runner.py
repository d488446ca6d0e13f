"""Evaluate a table of runs with an injected simulate function, through an executor, committing
each completed run to the run store and reusing those already there.

`simulate(runs) -> responses` receives a one-row table (the factor columns in actual units and a
`seed` column) and returns a Series (one response) or a one-row DataFrame (several responses).
"""
from __future__ import annotations

import zlib
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from doe.executors import Executor, ProcessExecutor
from doe.runstore import RunStore, run_key, utc_now

Simulate = Callable[[pd.DataFrame], object]


def run_seed(base_seed: int, stage: str, run_number: int, replicate: int) -> int:
    """A distinct, reproducible seed per (stage, run, replicate): replicates differ only in it."""
    ss = np.random.SeedSequence([int(base_seed) & 0xFFFFFFFF, zlib.crc32(stage.encode()), int(run_number), int(replicate)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def responses_as_dict(result, where: str) -> dict[str, float]:
    """Normalise what simulate returned for one run into {response name: value}."""
    if isinstance(result, pd.DataFrame):
        if len(result) != 1:
            raise ValueError(f"{where}: simulate returned {len(result)} rows for one run; return one row")
        out = {str(k): v for k, v in result.iloc[0].items()}
    elif isinstance(result, pd.Series):
        if len(result) != 1:
            raise ValueError(f"{where}: simulate returned {len(result)} values for one run; return one")
        out = {str(result.name if result.name is not None else "response"): result.iloc[0]}
    elif isinstance(result, dict):
        out = {str(k): v for k, v in result.items()}
    elif np.isscalar(result):
        out = {"response": result}
    else:
        raise ValueError(f"{where}: simulate must return a Series or DataFrame of responses, got {type(result).__name__}")
    try:
        out = {k: float(v) for k, v in out.items()}
    except (TypeError, ValueError):
        raise ValueError(f"{where}: simulate returned non-numeric responses {out}") from None
    bad = [k for k, v in out.items() if not np.isfinite(v)]
    if bad:
        raise ValueError(f"{where}: simulate returned non-finite responses for {bad}: {out}")
    return out


def evaluate_one(task: tuple) -> tuple[dict, str, str]:
    """Worker entry point: (simulate, one-row table, label) -> (responses, started, finished)."""
    simulate, row, label = task
    started = utc_now()
    result = simulate(row)
    return responses_as_dict(result, label), started, utc_now()


def run_table(runs: pd.DataFrame, simulate: Simulate, stage: str, input_columns: Sequence[str],
              store: RunStore | None = None, executor: Executor | None = None) -> pd.DataFrame:
    """`runs` plus one column per response, in the same row order.

    runs: must hold `input_columns` (actual units) and `seed`.
    stage: the run-store namespace, e.g. "my-calibration/screening".
    executor: default ProcessExecutor(); pass SerialExecutor() for simulate functions that cannot
        be pickled.
    """
    cols = list(input_columns)
    missing = [c for c in cols + ["seed"] if c not in runs.columns]
    if missing:
        raise ValueError(f"the runs table lacks columns {missing}; it has {list(runs.columns)}")
    executor = ProcessExecutor() if executor is None else executor
    results: list[dict | None] = [None] * len(runs)
    keys, todo, tasks = [], [], []
    for pos, (_, row) in enumerate(runs.iterrows()):
        inputs = {c: float(row[c]) for c in cols}
        key = run_key(stage, inputs, int(row["seed"]))
        keys.append((key, inputs, int(row["seed"])))
        cached = None if store is None else store.get(key)
        if cached is not None:
            results[pos] = cached
        else:
            todo.append(pos)
            one = pd.DataFrame([{**inputs, "seed": int(row["seed"])}])
            tasks.append((simulate, one, f"{stage} run {pos + 1}"))
    for i, (outputs, started, finished) in executor.map_unordered(evaluate_one, tasks):
        pos = todo[i]
        key, inputs, seed = keys[pos]
        if store is not None:
            store.commit_run(key, stage, inputs, seed, outputs, started, finished)
        results[pos] = outputs
    out = pd.DataFrame(results, index=runs.index)
    clash = [c for c in out.columns if c in runs.columns]
    if clash:
        raise ValueError(f"simulate returned responses named like input columns {clash}; rename them")
    return pd.concat([runs, out], axis=1)
