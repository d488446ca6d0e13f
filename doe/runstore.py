"""The run store: an SQLite file holding every completed simulation run and every stage table.

A run is committed in its own transaction the moment it completes (WAL journal, synchronous=FULL),
so a calibration killed at any point, even by SIGKILL, loses at most the runs in flight; rerunning
the same calibration finds the committed runs by key and computes only the rest.
A run's key is the SHA-256 of its stage, its inputs (rounded to 12 significant digits, so the same
design point always gives the same key) and its seed. Stage tables are stored under
(calibration, name) so a finished calibration can be listed, inspected and replayed.
"""
from __future__ import annotations

import hashlib
import json
import sqlite3
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    stage TEXT NOT NULL,
    inputs TEXT NOT NULL,        -- JSON object: factor -> actual value
    seed INTEGER NOT NULL,
    outputs TEXT NOT NULL,       -- JSON object: response -> value
    code_version TEXT NOT NULL,
    started_at TEXT NOT NULL,    -- ISO 8601, UTC
    finished_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS stage_tables (
    calibration TEXT NOT NULL,
    name TEXT NOT NULL,
    content TEXT NOT NULL,       -- JSON: columns, index, data, dtypes
    code_version TEXT NOT NULL,
    written_at TEXT NOT NULL,
    PRIMARY KEY (calibration, name)
);
"""


def code_version() -> str:
    """`git describe --always --dirty` of the checkout holding doe, else the installed package version."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty", "--tags"], cwd=here,
                             capture_output=True, text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return "reposelab " + metadata.version("reposelab")
    except metadata.PackageNotFoundError:
        return "unknown"


def canonical_inputs(inputs: Mapping[str, float]) -> dict[str, float]:
    return {str(k): float(f"{float(v):.12g}") for k, v in sorted(inputs.items())}


def run_key(stage: str, inputs: Mapping[str, float], seed: int) -> str:
    payload = json.dumps({"stage": stage, "inputs": canonical_inputs(inputs), "seed": int(seed)}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def _json_default(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (pd.Timestamp, datetime)):
        return v.isoformat()
    raise TypeError(f"cannot store {type(v).__name__} {v!r} in the run store")


class RunStore:
    """SQLite run store at `path` (created if absent). Use as a context manager or call close()."""

    def __init__(self, path, version: str | None = None):
        self.path = Path(path)
        if self.path.parent and not self.path.parent.exists():
            raise ValueError(f"the run store's folder {self.path.parent} does not exist; create it first")
        self.code_version = code_version() if version is None else str(version)
        self._db = sqlite3.connect(str(self.path), timeout=60, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")  # a committed run survives a crash, not only a kill
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, traceback):
        self.close()

    # runs -----------------------------------------------------------------------------------
    def get(self, key: str) -> dict | None:
        """The outputs of the run with this key, or None if it was never completed."""
        row = self._db.execute("SELECT outputs FROM runs WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    def commit_run(self, key: str, stage: str, inputs: Mapping[str, float], seed: int,
                   outputs: Mapping[str, float], started_at: str, finished_at: str,
                   code_version: str | None = None) -> None:
        """Write one completed run in its own transaction (a repeated key keeps the first).
        `code_version`: the code that computed it, where that is not this store's (an import)."""
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._db.execute(
                "INSERT OR IGNORE INTO runs VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (key, stage, json.dumps(canonical_inputs(inputs)), int(seed),
                 json.dumps(dict(outputs), default=_json_default),
                 self.code_version if code_version is None else str(code_version), started_at, finished_at))
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def amend_outputs(self, key: str, changes: Mapping[str, float]) -> dict:
        """Overwrite some outputs of a completed run (e.g. its pile re-read by a corrected reader)
        and return the previous values of those outputs. Its inputs, seed, times and code version
        (the simulation's) are kept."""
        row = self._db.execute("SELECT outputs FROM runs WHERE key = ?", (key,)).fetchone()
        if row is None:
            raise KeyError(f"no completed run with key {key} in {self.path}")
        outputs = json.loads(row[0])
        before = {k: outputs.get(k) for k in changes}
        outputs.update({k: float(v) for k, v in changes.items()})
        self._db.execute("UPDATE runs SET outputs = ? WHERE key = ?",  # one statement: atomic
                         (json.dumps(outputs, default=_json_default), key))
        return before

    def count(self, stage: str | None = None) -> int:
        if stage is None:
            return int(self._db.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        return int(self._db.execute("SELECT COUNT(*) FROM runs WHERE stage = ?", (stage,)).fetchone()[0])

    def runs(self, stage_prefix: str | None = None) -> pd.DataFrame:
        """Completed runs (oldest first): key, stage, seed, code_version, started_at, finished_at,
        then one column per input and per output."""
        q = "SELECT key, stage, inputs, seed, outputs, code_version, started_at, finished_at FROM runs"
        args: tuple = ()
        if stage_prefix is not None:
            q += " WHERE stage LIKE ? ESCAPE '\\'"
            args = (stage_prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%",)
        rows = self._db.execute(q + " ORDER BY finished_at, rowid", args).fetchall()
        base = pd.DataFrame(rows, columns=["key", "stage", "inputs", "seed", "outputs", "code_version",
                                           "started_at", "finished_at"])
        if base.empty:
            return base.drop(columns=["inputs", "outputs"])
        inputs = pd.DataFrame([json.loads(s) for s in base["inputs"]])
        outputs = pd.DataFrame([json.loads(s) for s in base["outputs"]])
        return pd.concat([base.drop(columns=["inputs", "outputs"]), inputs, outputs], axis=1)

    # stage tables ---------------------------------------------------------------------------
    def put_table(self, calibration: str, name: str, table: pd.DataFrame) -> None:
        content = {
            "columns": [str(c) for c in table.columns],
            "index": [i.item() if hasattr(i, "item") else i for i in table.index],
            "index_name": table.index.name,
            "dtypes": [str(t) for t in table.dtypes],
            "data": table.astype(object).where(table.notna(), None).to_numpy().tolist(),
        }
        self._db.execute("BEGIN IMMEDIATE")
        try:
            self._db.execute("INSERT OR REPLACE INTO stage_tables VALUES (?, ?, ?, ?, ?)",
                             (calibration, name, json.dumps(content, default=_json_default),
                              self.code_version, utc_now()))
            self._db.execute("COMMIT")
        except BaseException:
            self._db.execute("ROLLBACK")
            raise

    def table(self, calibration: str, name: str) -> pd.DataFrame:
        row = self._db.execute("SELECT content FROM stage_tables WHERE calibration = ? AND name = ?",
                               (calibration, name)).fetchone()
        if row is None:
            raise ValueError(f"no table {name!r} for calibration {calibration!r}; "
                             f"it has {self.table_names(calibration)}")
        c = json.loads(row[0])
        df = pd.DataFrame(c["data"], columns=c["columns"], index=pd.Index(c["index"], name=c["index_name"]))
        for col, dtype in zip(c["columns"], c["dtypes"]):
            if dtype != "object":
                try:
                    df[col] = df[col].astype(dtype)
                except (ValueError, TypeError):
                    pass  # e.g. a float column holding None stays object
        return df

    def table_names(self, calibration: str) -> list[str]:
        rows = self._db.execute("SELECT name FROM stage_tables WHERE calibration = ? ORDER BY written_at, rowid",
                                (calibration,)).fetchall()
        return [r[0] for r in rows]

    def calibrations(self) -> pd.DataFrame:
        """One row per calibration: its name, number of stage tables and of completed runs, last write."""
        rows = self._db.execute(
            "SELECT calibration, COUNT(*), MAX(written_at) FROM stage_tables GROUP BY calibration").fetchall()
        out = pd.DataFrame(rows, columns=["calibration", "tables", "last_written"])
        out["runs"] = [self._count_prefix(c + "/") for c in out["calibration"]]
        return out

    def _count_prefix(self, prefix: str) -> int:
        like = prefix.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_") + "%"
        return int(self._db.execute("SELECT COUNT(*) FROM runs WHERE stage LIKE ? ESCAPE '\\'", (like,)).fetchone()[0])
