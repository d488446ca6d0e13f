"""Evaluate a table of runs with an injected simulate function, through an executor, committing
each completed run to the run store and reusing those already there.

`simulate(runs) -> responses` receives a one-row table (the factor columns in actual units and a
`seed` column) and returns a Series (one response) or a one-row DataFrame (several responses).
"""
from __future__ import annotations

import traceback
import zlib
from dataclasses import dataclass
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


@dataclass
class RunFailure:
    """What a `Guarded` function returns where it raised: the error itself (it pickles back from a
    worker as a raised one would) and its traceback as text, which does not."""
    error: Exception
    traceback: str


@dataclass(frozen=True)
class Guarded:
    """`function`, returning a RunFailure where it would raise. A failure is returned, not raised,
    so that an executor keeps handing back a stage's other runs and the caller stores each of them
    before it reports the failure. Picklable to a worker wherever `function` is."""
    function: Callable

    def __call__(self, item):
        try:
            return self.function(item)
        except Exception as err:
            return RunFailure(err, traceback.format_exc())


@dataclass(frozen=True)
class Timed:
    """`function`, returning (its result, started, finished): UTC times read where it runs, so
    that each stored run carries its own, whichever worker ran it. Picklable where `function` is."""
    function: Callable

    def __call__(self, item):
        started = utc_now()
        return self.function(item), started, utc_now()


def _responses(task: tuple) -> dict:
    simulate, row, label = task
    return responses_as_dict(simulate(row), label)


evaluate_one = Guarded(Timed(_responses))
"""Worker entry point: (simulate, one-row table, label) -> (responses, started, finished), or a
RunFailure."""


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
    failed: list[tuple[int, RunFailure]] = []
    for i, result in executor.map_unordered(evaluate_one, tasks):
        pos = todo[i]
        if isinstance(result, RunFailure):
            failed.append((pos, result))
            continue
        outputs, started, finished = result
        key, inputs, seed = keys[pos]
        if store is not None:
            store.commit_run(key, stage, inputs, seed, outputs, started, finished)
        results[pos] = outputs
    if failed:
        raise stage_failure(stage, failed, done=sum(r is not None for r in results), total=len(runs),
                            stored=store is not None)
    out = pd.DataFrame(results, index=runs.index)
    clash = [c for c in out.columns if c in runs.columns]
    if clash:
        raise ValueError(f"simulate returned responses named like input columns {clash}; rename them")
    return pd.concat([runs, out], axis=1)


def stage_failure(stage: str, failed: list[tuple[int, RunFailure]], done: int, total: int,
                  stored: bool) -> Exception:
    """The first failed run's own error (its type and message unchanged, so callers still catch
    what they expect), with notes on which runs failed and what was kept."""
    pos, first = min(failed, key=lambda f: f[0])
    err = first.error
    runs = ", ".join(str(p + 1) for p, _ in sorted(failed, key=lambda f: f[0]))
    kept = "stored in the run store: a rerun reuses them" if stored else "not stored (no run store)"
    err.add_note(f"{stage}: run {runs} of {total} failed; {done} finished and are {kept}")
    if not isinstance(err, ValueError):  # a bug, not bad input: keep where it happened
        err.add_note(f"run {pos + 1} traceback:\n{first.traceback}")
    return err
