"""Executors: where the runs of a stage are evaluated, behind one interface.

`map_unordered(function, items)` yields (index, function(items[index])) as each finishes, so the
caller can commit every run the moment it completes. `progress(done, total)`, if given, is called
after each. SerialExecutor runs in this process (for simulate functions that cannot be pickled),
ProcessExecutor (the default) in local worker processes, DaskExecutor on a Dask distributed cluster.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from typing import Callable, Iterator, Protocol, Sequence

ProgressCallback = Callable[[int, int], None]


class Executor(Protocol):
    progress: ProgressCallback | None

    def map_unordered(self, function: Callable, items: Sequence) -> Iterator[tuple[int, object]]:
        ...


class SerialExecutor:
    def __init__(self, progress: ProgressCallback | None = None):
        self.progress = progress

    def map_unordered(self, function: Callable, items: Sequence) -> Iterator[tuple[int, object]]:
        for i, item in enumerate(items):
            result = function(item)
            if self.progress is not None:
                self.progress(i + 1, len(items))
            yield i, result


class ProcessExecutor:
    """Local worker processes (concurrent.futures). `function` and items must be picklable.

    Workers start by "spawn" unless told otherwise: a fork copies a parent that may already run
    thread pools (an OpenMP team that ran a simulation), and such a child can hang or be killed
    (GNU OpenMP terminates it: "fork() called from a process already using GNU OpenMP")."""

    def __init__(self, max_workers: int | None = None, progress: ProgressCallback | None = None,
                 start_method: str | None = "spawn"):
        if max_workers is not None and max_workers < 1:
            raise ValueError(f"max_workers must be at least 1, got {max_workers}")
        self.max_workers = max_workers or max(1, (os.cpu_count() or 2) - 1)
        self.progress = progress
        self.start_method = start_method

    def map_unordered(self, function: Callable, items: Sequence) -> Iterator[tuple[int, object]]:
        if not items:
            return
        ctx = multiprocessing.get_context(self.start_method) if self.start_method else None
        with cf.ProcessPoolExecutor(max_workers=min(self.max_workers, len(items)), mp_context=ctx) as pool:
            futures = {pool.submit(function, item): i for i, item in enumerate(items)}
            try:
                for done, future in enumerate(cf.as_completed(futures), start=1):
                    result = future.result()
                    if self.progress is not None:
                        self.progress(done, len(items))
                    yield futures[future], result
            finally:
                for f in futures:
                    f.cancel()


class DaskExecutor:
    """A Dask distributed cluster reached through `client` (a distributed.Client)."""

    def __init__(self, client, progress: ProgressCallback | None = None):
        if not hasattr(client, "submit"):
            raise ValueError("DaskExecutor needs a distributed.Client, e.g. Client(LocalCluster()) "
                             "or Client('tcp://scheduler:8786')")
        self.client = client
        self.progress = progress

    def map_unordered(self, function: Callable, items: Sequence) -> Iterator[tuple[int, object]]:
        from distributed import as_completed  # optional dependency: only needed here

        if not items:
            return
        futures = [self.client.submit(function, item, pure=False) for item in items]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for done, future in enumerate(as_completed(futures), start=1):
                result = future.result()
                if self.progress is not None:
                    self.progress(done, len(items))
                yield index[future.key], result
        finally:
            for f in futures:
                f.cancel()
